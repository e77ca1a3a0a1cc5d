"""Decoded instruction -> TI-syntax text, and the `python -m emulator dis` command.

Text conventions (the same as GNU objdump's for tic4x, so the shared vectors compare directly):
lower case; operands separated by `,`; a parallel pair on one line joined by ` || `; direct
addresses and branch/call targets as `0x` hex (or a symbol where one is known); displacements and
integer immediates in decimal; short floats in the shortest decimal that assembles back to the same
bits.  An illegal word prints as `.word 0x...` with the reason as a comment.

The command exits 0, or 2 with one line on stderr for bad arguments or a bad image (unreadable,
malformed, or larger than emulator.image's read limits allow), the same status
as `python -m emulator run`.  Symbol names and messages from the file are printed with control
characters escaped.
"""
from __future__ import annotations

import argparse
import sys

from .asm.errors import printable
from .asm.operands import Direct, Imm, Indirect, Reg
from .decode import Decoded, ShortFloat, Target, decode
from .isa import INDIRECT_MODES


#: exit status for bad arguments and bad input files
EXIT_ERROR = 2


def fmt_short_float(bits: int) -> str:
    """Shortest decimal that converts back to exactly `bits` (C3x 16-bit float)."""
    from .fpu import FloatRangeError, double_to_short, short_to_double
    v = short_to_double(bits)
    for digits in range(1, 18):
        s = f"{v:.{digits}g}"
        try:
            if double_to_short(float(s)) == bits:
                break
        except FloatRangeError:            # 255.94 to one digit is 3e+02: beyond the format
            continue
    if "e" not in s and "." not in s:
        s += ".0"
    return s


def fmt_indirect(op: Indirect) -> str:
    kind, d = INDIRECT_MODES[op.mode]
    ar = f"ar{op.ar}"
    if kind == "*":
        return f"*{ar}"
    if kind == "b":
        return f"*{ar}++(ir0)b"
    disp = str(op.disp) if d == "d" else d
    return {"+": f"*+{ar}({disp})", "-": f"*-{ar}({disp})", "++pre": f"*++{ar}({disp})",
            "--pre": f"*--{ar}({disp})", "++": f"*{ar}++({disp})", "--": f"*{ar}--({disp})",
            "++%": f"*{ar}++({disp})%", "--%": f"*{ar}--({disp})%"}[kind]


def fmt_operand(op, symbols=None) -> str:
    if isinstance(op, Reg):
        return op.name
    if isinstance(op, Indirect):
        return fmt_indirect(op)
    if isinstance(op, Direct):
        return f"@0x{op.address:x}"
    if isinstance(op, Target):
        if symbols and op.address in symbols:
            return symbols[op.address]
        return f"0x{op.address:x}"
    if isinstance(op, ShortFloat):
        return fmt_short_float(op.bits)
    if isinstance(op, Imm):
        return str(op.value)
    raise TypeError(op)


def text(d: Decoded, symbols: dict[int, str] | None = None) -> str:
    """TI-syntax text of one decoded word (without address)."""
    if d.illegal:
        return f".word 0x{d.word:08x}    ; illegal: {d.illegal}"
    form = d.form
    ops = [fmt_operand(o, symbols) for o in d.ops]
    if form.parallel:
        m1, m2 = form.name.split("||")
        m1, m2 = m1.rstrip("3"), m2.rstrip("3")
        a, b = ops[:form.split], ops[form.split:]
        return f"{m1} {','.join(a)} || {m2} {','.join(b)}"
    name = d.mnemonic
    if form.group == "3op" and not (len(d.ops) == 2 and isinstance(d.ops[1], Reg)):
        # GNU prints addi3 as addi (the operand count tells them apart); CMPF3/CMPI3/TSTB3 with a
        # register second operand keep the 3, since `cmpi ar2,ar1` is the 2-operand CMPI
        name = name[:-1]
    return f"{name} {','.join(ops)}" if ops else name


def disassemble(word: int, address: int = 0, symbols=None) -> str:
    return text(decode(word, address), symbols)


def listing_lines(words: dict[int, int], start=None, count=None, symbols=None, code=None):
    """`ADDRESS: WORD  TEXT` lines for the words at addresses from `start` (all if None).
    `code(address) -> bool` says which words are instructions; the others print as `.word`."""
    addrs = sorted(a for a in words if start is None or a >= start)
    if count is not None:
        addrs = addrs[:count]
    labels = symbols or {}
    for a in addrs:
        if a in labels:
            yield f"{labels[a]}:"
        w = words[a]
        txt = disassemble(w, a, labels) if code is None or code(a) else f".word 0x{w:08x}"
        yield f"{a:06x}: {w:08x}  {txt}"


def code_predicate(image, everything: bool):
    """Which addresses hold code: sections named .text* and the section holding the entry point,
    unless `everything`.  (COFF marks code by section name in practice; data sections such as the
    vector table hold addresses, not instructions.)"""
    if everything:
        return None
    spans = [(s.address, s.address + len(s.words)) for s in image.sections
             if not s.bss and (s.name.startswith(".text") or
                               (image.entry is not None and
                                s.address <= image.entry < s.address + len(s.words)))]
    return lambda a: any(lo <= a < hi for lo, hi in spans)


class _ArgError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):              # one line, status 2 (argparse would print usage too)
        raise _ArgError(message)


def _int(text: str) -> int:
    return int(text, 0)


def main(argv: list[str]) -> int:
    from .image import ImageError
    from .imagefile import load_image
    p = _Parser(prog="python -m emulator dis",
                description="Disassemble a C3x image (COFF, Intel HEX or raw binary)")
    p.add_argument("image")
    p.add_argument("--base", type=_int, default=None,
                   help="word address of a raw binary's first word (default 0)")
    p.add_argument("--start", type=_int, default=None)
    p.add_argument("--count", type=int, default=None)
    p.add_argument("--format", choices=("coff", "hex", "bin"), default=None)
    p.add_argument("--all", action="store_true",
                   help="disassemble data sections too (default: code sections only)")
    try:
        args = p.parse_args(argv)
    except _ArgError as e:
        print(f"error: dis: {e}", file=sys.stderr)
        return EXIT_ERROR
    except SystemExit as e:                # --help
        return int(e.code or 0)
    try:
        image = load_image(args.image, fmt=args.format, base=args.base)
        words = image.words()
    except (ImageError, OSError) as e:
        print(printable(f"error: {e}"), file=sys.stderr)
        return EXIT_ERROR
    symbols = {a: image.symbol_at(a) for a in {s.value for s in image.symbols.values()}}
    symbols = {a: printable(n) for a, n in symbols.items() if n}
    has_code = any(s.name.startswith(".text") for s in image.sections) or image.entry is not None
    code = code_predicate(image, args.all or not has_code)
    for line in listing_lines(words, args.start, args.count, symbols, code):
        print(line)
    return 0
