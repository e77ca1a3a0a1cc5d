"""`python -m emulator asm SOURCE.asm -o OUT [options]`: the assembler's command line.

Exit status: 0 on success; 2 for bad command line arguments, a source that cannot be read (or
is larger than MAX_SOURCE_BYTES), a source with errors (each printed to stderr as
`file:line: message`, then a one-line summary) or an output file that cannot be written (the
same status as `python -m emulator run` gives a bad input).  Messages quote source text with
control characters escaped (`errors.printable`), so they are safe to show on a terminal.
The listing and map are written when asked for, even when the source has errors (they show how
far the assembler got); the image only when there are none.
"""
from __future__ import annotations

import argparse
import sys

from .errors import AsmError, printable
from .expr import IDENT_RE, parse_int_literal

FORMATS = ("coff", "bin", "hex")
#: exit status for every failure (bad arguments, bad input, an output that cannot be written)
EXIT_ERROR = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message):              # no SystemExit: main() reports and returns 2
        raise AsmError(f"asm: {message}")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="python -m emulator asm",
                description="Assemble TI-syntax TMS320C3x source into an absolute image.")
    p.add_argument("source", help="assembly source file")
    p.add_argument("-o", "--output", required=True, help="output image file")
    p.add_argument("--format", choices=FORMATS, default="coff",
                   help="output format: absolute TI COFF (default), raw little-endian binary "
                        "from the lowest loaded address, or Intel HEX")
    p.add_argument("--listing", metavar="FILE", help="write the listing here")
    p.add_argument("--map", metavar="FILE", help="write the symbol and section map here")
    p.add_argument("--section", action="append", default=[], metavar="NAME=ADDR",
                   help="place section NAME at word address ADDR (repeatable)")
    p.add_argument("-I", dest="include_dirs", action="append", default=[], metavar="DIR",
                   help="search DIR for .include/.copy files (repeatable)")
    p.add_argument("-D", dest="defines", action="append", default=[], metavar="NAME[=VALUE]",
                   help="define an absolute symbol (value 1 when omitted; repeatable)")
    return p


def _number(text: str, what: str) -> int:
    t = text.strip()
    neg = t.startswith("-")
    v = parse_int_literal(t[1:] if neg else t)
    if v is None:
        raise AsmError(f"asm: {what}: '{text}' is not a number (decimal, 0x.. or ..h)")
    return -v if neg else v


def _placements(items: list[str]) -> dict[str, int]:
    out: dict[str, int] = {}
    for item in items:
        name, sep, addr = item.partition("=")
        name = name.strip()
        if not sep or not name or not addr.strip():
            raise AsmError(f"asm: --section {item!r}: expected NAME=ADDR, e.g. .text=0x40")
        if name in out:
            raise AsmError(f"asm: --section {name} given twice")
        out[name] = _number(addr, f"--section {name}")
    return out


def _defines(items: list[str]) -> dict[str, int]:
    out: dict[str, int] = {}
    for item in items:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not IDENT_RE.match(name):
            raise AsmError(f"asm: -D {item!r}: '{name}' is not a symbol name")
        out[name] = _number(value, f"-D {name}") if sep else 1
    return out


def _write_text(path: str, text: str) -> None:
    try:
        with open(path, "w", encoding="utf-8", newline="\n") as fh:
            if fh.isatty():                # shown on a terminal: escape the source's controls
                text = "\n".join(printable(ln) for ln in text.split("\n"))
            fh.write(text)                 # a file: the source text exactly as written
    except OSError as e:
        raise AsmError(f"{path}: cannot write file: {e.strerror or e}") from None


def _report(message) -> int:
    print(printable(str(message)), file=sys.stderr)
    return EXIT_ERROR


def main(argv: list[str]) -> int:
    from emulator.image import ImageError, write_bin
    from emulator.imagefile import write_coff, write_hex

    from .assembler import assemble_file

    try:
        args = _parser().parse_args(argv)
        placements = _placements(args.section)
        defines = _defines(args.defines)
    except AsmError as e:
        return _report(e)
    except SystemExit as e:                 # --help
        return int(e.code or 0)
    try:
        result = assemble_file(args.source, sections=placements, include_dirs=args.include_dirs,
                               defines=defines)
    except (MemoryError, RecursionError) as e:     # a guard: the limits should prevent these
        return _report(f"{args.source}: too large or too deeply nested to assemble "
                       f"({type(e).__name__})")
    try:
        if args.listing and result.listing:
            _write_text(args.listing, result.listing)
        if args.map and result.map:
            _write_text(args.map, result.map)
        if result.errors:
            for e in result.errors:
                print(printable(e), file=sys.stderr)
            n = len(result.errors)
            return _report(f"{args.source}: {n} error{'s' if n != 1 else ''}, no output written")
        writer = {"coff": write_coff, "bin": write_bin, "hex": write_hex}[args.format]
        try:
            writer(result.image, args.output)
        except ImageError as e:
            raise AsmError(str(e)) from None
    except AsmError as e:
        return _report(e)
    return 0
