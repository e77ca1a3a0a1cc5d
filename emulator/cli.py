"""`python -m emulator COMMAND ...`: one entry point, each command implemented by its own module.

  asm    assemble TI-syntax source            (emulator.asm.main)
  dis    disassemble an image                 (emulator.disasm.main)
  run    run an image: --bare on flat memory, or on the board   (emulator.run.main)
  golden check/record golden traces           (frontend.golden.main)
  bench  benchmarks                           (emulator.bench.main)
  batch  many board runs, one report          (frontend.batch.main)
  debug  the debugger                         (frontend.debug.main)
"""
from __future__ import annotations

import importlib
import sys

COMMANDS = {
    "asm": ("emulator.asm", "assemble TI-syntax C3x source"),
    "dis": ("emulator.disasm", "disassemble a COFF, Intel HEX or raw image"),
    "run": ("emulator.run", "run an image (--bare, or on the IMU board)"),
    "golden": ("frontend.golden", "check or record the golden traces"),
    "bench": ("emulator.bench", "print emulator speed figures"),
    "batch": ("frontend.batch", "many board runs (traces x boards x programs x draws), one report"),
    "debug": ("frontend.debug", "debug firmware on the board (gdb's commands; --batch -x FILE)"),
}


def usage() -> str:
    lines = ["usage: python -m emulator COMMAND [ARGS]", "", "commands:"]
    lines += [f"  {name:7s} {desc}" for name, (_, desc) in COMMANDS.items()]
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        return 0 if argv else 2
    cmd, rest = argv[0], argv[1:]
    if cmd not in COMMANDS:
        print(f"error: unknown command {cmd!r}\n\n{usage()}", file=sys.stderr)
        return 2
    module = importlib.import_module(COMMANDS[cmd][0])
    try:
        return int(module.main(rest) or 0)
    except BrokenPipeError:          # output piped into head & co.: not an error of ours
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
