"""`python -m frontend.pgo`: rebuild the compiled core with GCC's profile-guided optimisation.

`make` runs it after `pip install -e .` has built the plain extension (emulator/_c31*.so):
  1. the extension is compiled again, instrumented (-fprofile-generate), into build/pgo/;
  2. the training workload runs on it in a child process: the firmware on the paper's board
     with the timing model and the budget log (the default run's work), the same without the
     timing model, and the bench kernels;
  3. it is compiled a third time with the profile (-fprofile-use);
  4. the check: the workload's results (cycles, instructions, registers, the budget log and
     profile, RAM, the host's serial bytes) on the new module and on the plain one must be the
     same bytes (a digest), or the plain one stays;
  5. the new module replaces the plain one.
The profile changes only how the compiler lays out and inlines the code, never what it computes
(the sources are the same: the module's source hash is the same).  On this kind of machine it ran
the board 4-9 % faster in process time (alternating runs) before the run loops were specialised
by hand, about 2 % after (and 2.4 % fewer host instructions on the 5 s board).  It is an
optimisation: without GCC (another compiler, or none), or when any step fails, it says so in one
line and leaves the plain module, exit status 0.
`--workload [MODULE]` runs the workload alone (on MODULE, a built extension file, when given) and
prints its digest."""
from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import stat
import subprocess
import sys
import sysconfig
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: the scratch folder of the instrumented and the optimised builds and the profile
WORK = ROOT / "build" / "pgo"
#: the training workload's emulated seconds: the board with the timing model, without it (our
#: choice: a few seconds of host time instrumented; the firmware's calibration, its loop, the
#: serial traffic and the compass all run in them)
TRAIN_TIMED_S = 10.0
TRAIN_UNTIMED_S = 3.0
#: the bench kernels' integer-loop iterations in the workload
TRAIN_ITERATIONS = 20_000
#: a step of the workload may take this long before the build gives up (s)
STEP_TIMEOUT_S = 600


def workload() -> str:
    """Run the training workload on the compiled core; the hex digest of its results."""
    from emulator import ccore
    if ccore.extension() is None:
        raise RuntimeError(ccore.unavailable_reason())
    from emulator.bench import kernel
    from emulator.bus import RAM0_START
    from emulator.imagefile import load_image
    from firmware.build import build
    from peripherals.board import Board
    from peripherals.boardspec import DEFAULT_BOARD, load_board
    from traces import DEFAULT_TRACE
    h = hashlib.sha256()

    def add(*values):
        h.update(repr(values).encode())
    image = load_image(str(build()))
    for timing, seconds in ((True, TRAIN_TIMED_S), (False, TRAIN_UNTIMED_S)):
        board = Board(load_board(DEFAULT_BOARD), trace=DEFAULT_TRACE, core="c", timing=timing)
        board.load(image)
        board.cpu.enable_budget_log()
        res = board.run(seconds)
        add(res.cycles, res.instructions, list(board.cpu.r), board.cpu.pc,
            board.cpu.take_log(), sorted(board.cpu.take_profile().items()),
            [board.bus.peek(a) for a in range(RAM0_START, RAM0_START + 0x800)],
            {n: (s.data(), list(s.times)) for n, s in res.serial.items()})
    for kind in ("int", "float"):
        for timing, waits in ((False, 0), (True, 0), (True, 2)):
            n = TRAIN_ITERATIONS if kind == "int" else TRAIN_ITERATIONS // 6
            cpu = kernel(kind, n, timing, waits, "c")
            add(cpu.run(None), cpu.cycles, cpu.instructions, list(cpu.r))
    return h.hexdigest()


def _load_module(path: str) -> None:
    """Make `path` (a built extension file) the emulator._c31 the package imports."""
    import importlib.machinery
    import importlib.util

    import emulator
    loader = importlib.machinery.ExtensionFileLoader("emulator._c31", path)
    spec = importlib.util.spec_from_file_location("emulator._c31", path, loader=loader)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    sys.modules["emulator._c31"] = mod
    emulator._c31 = mod


def _child_workload(module: Path | None) -> str:
    """The workload's digest, run in a child process (on `module` when given)."""
    cmd = [sys.executable, "-m", "frontend.pgo", "--workload"] + ([str(module)] if module else [])
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=STEP_TIMEOUT_S,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    if r.returncode != 0:
        raise RuntimeError("the workload failed: " + (r.stderr.strip().splitlines() or ["?"])[-1])
    return r.stdout.strip()


def _compile(flags: str) -> Path:
    """setup.py build_ext with `flags` added to CFLAGS, into WORK; the built module's path."""
    lib = WORK / "lib"
    shutil.rmtree(lib, ignore_errors=True)
    env = {**os.environ, "CFLAGS": (os.environ.get("CFLAGS", "") + " " + flags).strip()}
    r = subprocess.run([sys.executable, "setup.py", "-q", "build_ext", "--force",
                        "--build-lib", str(lib), "--build-temp", str(WORK / "temp")],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=STEP_TIMEOUT_S)
    built = sorted(lib.glob("emulator/_c31*" + (sysconfig.get_config_var("EXT_SUFFIX") or ".so")))
    if r.returncode != 0 or not built or "could not be built" in r.stderr:
        raise RuntimeError("the compile failed: " +
                           (r.stderr.strip().splitlines() or ["?"])[-1])
    return built[0]


def _compiler() -> str:
    """The C compiler setuptools runs (CC, else Python's own)."""
    cc = (os.environ.get("CC") or sysconfig.get_config_var("CC") or "").split()
    return cc[0] if cc else ""


def _is_gcc(cc: str) -> bool:
    try:
        r = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.SubprocessError):
        return False
    first = (r.stdout.splitlines() or [""])[0]
    return r.returncode == 0 and ("gcc" in first.lower() or "GCC" in first) and \
        "clang" not in first.lower()


def build() -> str:
    """Steps 1-5; returns the line to print."""
    from emulator import ccore
    if ccore.extension() is None:
        return f"no profile-guided build: {ccore.unavailable_reason()}"
    installed = Path(ccore.extension().__file__)
    cc = _compiler()
    if not cc or not _is_gcc(cc):
        return f"no profile-guided build: it needs GCC (the compiler is {cc or 'unknown'})"
    profile = WORK / "profile"
    shutil.rmtree(profile, ignore_errors=True)
    profile.mkdir(parents=True)
    instrumented = _compile(f"-fprofile-generate -fprofile-dir={profile}")
    staged = WORK / "instrumented" / instrumented.name
    staged.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy2(instrumented, staged)
    _child_workload(staged)                          # writes the profile (.gcda) at its exit
    if not any(profile.rglob("*.gcda")):
        raise RuntimeError("the training run wrote no profile")
    optimised = _compile(f"-fprofile-use -fprofile-dir={profile} -fprofile-correction "
                         "-Wno-missing-profile")
    plain, new = _child_workload(None), _child_workload(optimised)
    if plain != new:
        raise RuntimeError(f"the optimised module's results differ from the plain one's "
                           f"({new[:12]} != {plain[:12]})")
    from emulator.files import replacing
    with replacing(installed, stat.S_IMODE(os.stat(optimised).st_mode)) as f:
        f.write(optimised.read_bytes())
    return (f"profile-guided build of the compiled core installed ({installed.name}; "
            f"results the same)")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m frontend.pgo", description=__doc__.split("\n")[0])
    p.add_argument("--workload", nargs="?", const="", default=None, metavar="MODULE",
                   help="run the training workload only (on MODULE when given); print its digest")
    args = p.parse_args(argv)
    if args.workload is not None:
        if args.workload:
            _load_module(args.workload)
        print(workload())
        return 0
    try:
        line = build()
    except (RuntimeError, OSError, subprocess.SubprocessError) as e:
        line = f"no profile-guided build ({e}); the plain compiled core stays"
    print(f"c31-imu: {line}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
