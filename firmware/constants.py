"""The reader of firmware/constants.asm (and the enhanced estimator's constants): the firmware's
settings and float constants by name, for the model, the frame decoder and the budget report
(a module of its own so that firmware.frames and firmware.model need not import each other)."""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

CONSTANTS_PATH = Path(__file__).with_name("constants.asm")
#: the firmware's roll/pitch estimators, by name: the value of the assembler define ESTIMATOR
#: (imu.asm `.if ESTIMATOR`); the paper's is the default
ESTIMATORS = {"paper": 0, "enhanced": 1}
DEFAULT_ESTIMATOR = "paper"


class ConstantsError(ValueError):
    """firmware/constants.asm has a line the reader does not accept (message names file:line)."""


_SET_RE = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)[ \t]+\.set[ \t]+(-?[0-9]+)[ \t]*(;.*)?$")
_NUMBER = r"[-+]?(?:[0-9]+\.[0-9]*|\.[0-9]+|[0-9]+)(?:[eE][-+]?[0-9]+)?"
_FLOAT_RE = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*):[ \t]*\.float[ \t]+(" + _NUMBER
                       + r")[ \t]*(;.*)?$")
_SECT_RE = re.compile(r'^[ \t]+\.sect[ \t]+"\.const"[ \t]*(;.*)?$')


@dataclass(frozen=True)
class Constants:
    """What constants.asm defines: integer settings and float constants, by name."""
    ints: dict
    floats: dict
    path: str

    def __getitem__(self, name: str):
        if name in self.ints:
            return self.ints[name]
        if name in self.floats:
            return self.floats[name]
        raise KeyError(f"{self.path}: no constant named {name}")


def read_constants(path: str | Path | None = None) -> Constants:
    """Parse constants.asm: `NAME .set int` and `label: .float value` lines (floats only after the
    `.sect ".const"` line), blank lines and comments; anything else raises ConstantsError."""
    path = Path(path) if path is not None else CONSTANTS_PATH
    try:
        text = path.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConstantsError(f"{path}: cannot read: {exc}") from None
    ints: dict = {}
    floats: dict = {}
    in_const = False
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.rstrip()
        stripped = line.strip()
        where = f"{path}:{lineno}"
        if not stripped or stripped.startswith(";") or line.startswith("*"):
            continue
        m = _SET_RE.match(line)
        if m:
            name = m.group(1)
            if name in ints or name in floats:
                raise ConstantsError(f"{where}: {name} defined twice")
            ints[name] = int(m.group(2))
            continue
        m = _FLOAT_RE.match(line)
        if m:
            name = m.group(1)
            if not in_const:
                raise ConstantsError(f"{where}: .float {name} before the .sect \".const\" line")
            if name in ints or name in floats:
                raise ConstantsError(f"{where}: {name} defined twice")
            floats[name] = float(m.group(2))
            continue
        if _SECT_RE.match(line):
            in_const = True
            continue
        raise ConstantsError(f"{where}: not a constant line (expected 'NAME .set integer', "
                             f"'label: .float number', '.sect \".const\"' or a comment): "
                             f"{stripped!r}")
    return Constants(ints=ints, floats=floats, path=str(path))
