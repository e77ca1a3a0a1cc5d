"""The firmware source is plain TI syntax: GNU as for tic4x (an independent C3x assembler)
assembles firmware/imu.asm (with constants.asm, math.asm and the generated board.inc) to the same
words as ours, once linked at the same section addresses.  Skipped when GNU as is absent (see
tests/emulator/test_gnu_differential.py for where it is looked for).

One known encoding choice differs: GNU as writes `*+ARn(0)` as `*ARn` (indirect mode 11000b
instead of 00000b with displacement 0; the same address, no modification, SPRU031 table 5-x).
The firmware reaches UART 1's data register as *+AR7(IO_UART1_DATA) with IO_UART1_DATA = 0 from
the board file; those words are compared with that one substitution and nothing else.

And one GNU as defect: it converts `.float 0.00244140625` (ADC_LSB_V, exactly 5 x 2^-11, so
1.25 x 2^-9 = F7200000h) to F71FFFFFh, one unit below (its decimal conversion truncates; 1.25 and
0.009765625 come out exact).  A .const word may differ only by one unit in the last place, and
then ours must be the nearest single to the decimal written in the source (checked exactly with
fractions)."""
import re
import subprocess
from fractions import Fraction

import pytest

from emulator.fpu import single_to_double
from emulator.imagefile import load_image
from firmware import build as fb
from tests.emulator.test_gnu_differential import GNU_AS

pytestmark = pytest.mark.skipif(GNU_AS is None, reason="GNU tic4x as not installed")


def zero_displacement_twins(ours: int, gnu: int) -> bool:
    """A 2-operand instruction with an indirect operand (G = 10, bits 22-21) whose only difference
    is *+ARn(0) (mod 00000, disp 0) in ours against *ARn (mod 11000, disp 0) in GNU's."""
    indirect = (ours >> 29) == 0 and (ours >> 21) & 3 == 2
    return (indirect and ours & ~0xFFFF == gnu & ~0xFFFF and ours & 0xF8FF == 0
            and gnu & 0xF8FF == 0xC000 and ours & 0x0700 == gnu & 0x0700)


def test_zero_displacement_twins_by_hand():
    # STI R1, *+AR7(0) = 15410700h (ours) and STI R1, *AR7 = 1541C700h (GNU): twins
    assert zero_displacement_twins(0x15410700, 0x1541C700)
    assert not zero_displacement_twins(0x15410701, 0x1541C700)      # displacement 1
    assert not zero_displacement_twins(0x15410600, 0x1541C700)      # another AR
    assert not zero_displacement_twins(0x15410700, 0x1541C701)


def source_floats() -> dict:
    """label -> the exact decimal (Fraction) of every `label: .float decimal` in the sources."""
    out = {}
    for f in ("constants.asm", "math.asm"):
        for m in re.finditer(r"^(\w+):\s*\.float\s+([-+0-9.eE]+)",
                             (fb.FIRMWARE_DIR / f).read_text(), re.M):
            out[m.group(1)] = Fraction(m.group(2))
    return out


def ours_is_the_nearest(image, address: int, ours: int, gnu: int, exact: dict) -> bool:
    label = image.symbol_at(address)
    if label not in exact or abs(ours - gnu) != 1:
        return False
    want = exact[label]
    return abs(Fraction(single_to_double(ours)) - want) < abs(Fraction(single_to_double(gnu))
                                                              - want)


def test_gnu_as_gives_the_same_words(tmp_path):
    ours_path = fb.build(force=True, out=tmp_path / "imu.out")
    ours = load_image(ours_path)
    addr = {s.name: s.address for s in ours.sections}
    obj = tmp_path / "imu.o"
    p = subprocess.run([GNU_AS, "-m31", "-I", str(fb.FIRMWARE_DIR), "-I", str(tmp_path),
                        "--defsym", f"ESTIMATOR={fb.ESTIMATORS[fb.DEFAULT_ESTIMATOR]}",
                        "-o", str(obj), str(fb.MAIN_SOURCE)], capture_output=True, text=True)
    assert p.returncode == 0 and not p.stderr.strip(), p.stderr[:3000]
    script = tmp_path / "imu.ld"
    script.write_text("SECTIONS {\n" + "".join(
        f"  {name} 0x{addr[name]:X} {'(NOLOAD) ' if name == '.bss' else ''}: {{ *({name}) }}\n"
        for name in ("vectors", ".text", ".const", ".bss")) + "}\n")
    out = tmp_path / "gnu.out"
    ld = GNU_AS[:-2] + "ld"
    p = subprocess.run([ld, "-T", str(script), "-e", "0x40", "-o", str(out), str(obj)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[:3000]
    gnu = {s.name: s for s in load_image(out).sections}
    for s in ours.sections:
        if s.bss:
            assert gnu[".bss"].address == s.address and len(gnu[".bss"].words) == len(s.words)
            continue
        g = gnu[s.name]
        assert g.address == s.address, s.name
        assert len(g.words) == len(s.words), s.name
        exact = source_floats()
        diffs = [(s.address + i, f"{a:08x}", f"{b:08x}")
                 for i, (a, b) in enumerate(zip(s.words, g.words))
                 if a != b and not (s.name == ".text" and zero_displacement_twins(a, b))
                 and not (s.name == ".const" and ours_is_the_nearest(ours, s.address + i, a, b,
                                                                     exact))]
        assert not diffs, (s.name, diffs[:10])
