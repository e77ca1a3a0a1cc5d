"""The two-pass TI-syntax assembler driver: directives, sections, symbols, listing and map.

Pass 1 reads the source (following `.include`/`.copy`, deciding `.if` blocks, expanding `.asg`
symbols), gives every statement its section and offset (every C3x instruction is one word, so
no encoder is needed) and defines the labels.  Then the sections are placed.  Pass 2 evaluates
every expression with the final addresses and asks `emulator.encode` for the instruction words.

Values that decide sizes or placement in pass 1 (`.space`, `.align`, `.bss`/`.usect` sizes,
`.if` conditions) must be absolute and use only symbols defined above them; everything else may
refer forward.  `.set`/`.equ` symbols are evaluated when used, so they may refer forward too.

Settings (documentation silent or unreachable; see the comment at each):
  DEFAULT_ALIGN_WORDS, ALIGN_FILL_WORD, STRING_PACKING, ENTRY_SYMBOLS, DOLLAR_IN_DATA,
  DP_PAGE_WORDS (the .bss/.usect blocking check).
Limits (our choices, generous for any real program): MAX_IF_DEPTH, MAX_INCLUDE_DEPTH,
MAX_SOURCE_BYTES; MAX_SECTION_WORDS is the C3x address space itself.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass

from emulator.bus import ADDRESS_MASK
from emulator.image import ADDRESS_SPACE_WORDS, WORD_MASK, Image, Section, Symbol, ZeroWords

from .errors import ExprError, StatementError, printable
from .expr import IDENT_RE, NONLINEAR, Value, evaluate, parse_expr, symbols_used
from .lexer import (find_parallel_bar, parse_string_literal, split_fields, split_operands,
                    strip_comment, substitute)
from .operand_parser import REGISTERS, parse_operand

#: the section assembled into before any section directive (TI: .text is the default section)
DEFAULT_SECTION = ".text"
#: `.align` without an operand.  SPRU035 could not be consulted; the C3x cache works in 32-word
#: segments (SPRU031 4.4), and GNU tic4x also defaults to 32 - chosen: 32 words.
DEFAULT_ALIGN_WORDS = 32
#: the word that fills the gap made by `.align` (documentation silent; chosen: 0)
ALIGN_FILL_WORD = 0
#: `.string` puts four 8-bit characters in each 32-bit word (zero-padded at the end).  Which byte
#: comes first could not be confirmed in SPRU035; chosen "msb_first" (TI's packed-string
#: directives fill words from the most significant byte); "lsb_first" is GNU tic4x's order.
STRING_PACKING = "msb_first"
#: the entry point is the first of these labels that is defined; else the start of .text, else
#: the lowest initialized address (TI's linker uses _c_int00 by default).
ENTRY_SYMBOLS = ("_c_int00", "_start", "start")
#: what `$` means inside a .word/.int/.long list: "statement" (the address of the directive's
#: first word, chosen; documentation silent) or "word" (the address of the word being written)
DOLLAR_IN_DATA = "statement"
#: a `.bss`/`.usect` with a nonzero blocking flag must not cross a data page: direct addressing
#: reaches DP << 16 | 16-bit offset (SPRU031 5.x), so a page is 64K words.  The assembler cannot
#: move a block (placement comes later), so a crossing is reported as an error.
DP_PAGE_WORDS = 1 << 16
#: words one section (and all sections together) can hold: the 24-bit C3x address space.
#: Sizes are checked against it before any word is allocated.
MAX_SECTION_WORDS = ADDRESS_MASK + 1
#: `.include`/`.copy` files open at once, the main source included (our choice)
MAX_INCLUDE_DEPTH = 32
#: `.if` blocks open at once (our choice: far beyond any real program)
MAX_IF_DEPTH = 256
#: the largest source file read (our choice: 64 MiB, far beyond any real source; it also keeps
#: an endless input such as a device from being read without end)
MAX_SOURCE_BYTES = 64 << 20

_INT_DIRECTIVES = (".word", ".int", ".long")
_FLOAT_DIRECTIVES = (".float", ".single")


# --------------------------------------------------------------------------------------------------
# Records
# --------------------------------------------------------------------------------------------------
@dataclass
class SrcLine:
    file: str
    lineno: int
    text: str
    seq: int
    skipped: bool = False          # inside a false .if block

    @property
    def where(self) -> str:
        return f"{self.file}:{self.lineno}"


@dataclass
class Stmt:
    line: SrcLine
    kind: str                      # insn word float byte string space reserve set label
    section: str | None
    offset: int
    size: int
    args: list
    words: list[int] | None = None
    value: int | float | None = None      # .set: the value, for the listing


@dataclass
class SymDef:
    name: str
    kind: str                      # "label" | "set" | "define"
    line: SrcLine | None
    section: str | None = None
    offset: int = 0
    expr: object = None
    ctx: tuple = (None, 0)         # (section, offset) of `$` where a .set was written
    value: int | float | None = None      # "define": its value


@dataclass
class SectState:
    name: str
    bss: bool
    order: int
    line: SrcLine | None
    size: int = 0
    align: int = 1
    base: int = 0
    placed: bool = False


@dataclass
class AsmResult:
    """What `assemble()` returns.  `image` is None when `errors` is not empty."""
    image: object
    listing: str
    map: str
    errors: list[str]


class _Stop(Exception):
    """`.end` seen: stop reading the source."""


# --------------------------------------------------------------------------------------------------
# Evaluation environment
# --------------------------------------------------------------------------------------------------
def _circular(name: str) -> ExprError:
    return ExprError(f"circular definition of symbol '{name}'")


class _Env:
    def __init__(self, asm: "_Assembler", pass_no: int, section: str | None, offset: int):
        self.asm = asm
        self.pass_no = pass_no
        self.section = section
        self.offset = offset

    def lookup(self, name: str) -> Value:
        return self.asm.value_of(name, self.pass_no)

    def dollar(self) -> Value:
        return self.asm.location_value(self.section, self.offset, self.pass_no)


# --------------------------------------------------------------------------------------------------
# The assembler
# --------------------------------------------------------------------------------------------------
class _Assembler:
    def __init__(self, filename: str, sections: dict | None, include_dirs, defines: dict | None):
        self.filename = filename
        self.placements = dict(sections or {})
        self.include_dirs = list(include_dirs or ())
        self.errors: list[tuple[int, int, str]] = []       # (seq, order, text)
        self.lines: list[SrcLine] = []
        self.stmts: list[Stmt] = []
        self.by_line: dict[int, list[Stmt]] = {}
        self.symbols: dict[str, SymDef] = {}
        self.globals: dict[str, tuple[str, SrcLine]] = {}
        self.sects: dict[str, SectState] = {}
        self.subst: dict[str, str] = {}
        self.cur = DEFAULT_SECTION
        self.cond: list[dict] = []
        self.last_insn: Stmt | None = None
        self.include_stack: list[str] = []
        self.set_cache: dict[tuple[str, int], Value] = {}
        self.set_busy: set[str] = set()
        self.set_failed: dict[str, SrcLine] = {}
        self.set_errors: dict[str, str] = {}      # pass 2: .set symbols' messages (_settle)
        self.blocked: list[tuple[SrcLine, str, str, int, int]] = []   # .bss/.usect with blocking
        self.entry = 0
        self.total_words = 0                                 # all sections' sizes, summed
        self.cond_excess = 0              # .if blocks open beyond MAX_IF_DEPTH (skipped whole)
        self.cond_excess_line: SrcLine | None = None
        for name, value in (defines or {}).items():
            if not IDENT_RE.match(name) or name.lower() in REGISTERS:
                self.error_at(None, f"bad symbol name '{name}' in defines")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                self.error_at(None, f"define '{name}' must be a number, not {value!r}")
                continue
            self.symbols[name] = SymDef(name, "define", None, value=value)

    # -- errors ---------------------------------------------------------------------------------
    def error_at(self, line: SrcLine | None, msg: str) -> None:
        msg = printable(msg)               # source text quoted in a message: escape controls
        if line is None:
            self.errors.append((-1, len(self.errors), f"<command line>: {msg}"))
        else:
            self.errors.append((line.seq, len(self.errors), f"{printable(line.where)}: {msg}"))

    # -- symbols --------------------------------------------------------------------------------
    def location_value(self, section: str | None, offset: int, pass_no: int) -> Value:
        if section is None:
            return Value(offset)
        if pass_no == 1:
            return Value(offset, section)
        return Value(self.sects[section].base + offset, section)

    def value_of(self, name: str, pass_no: int) -> Value:
        sym = self.symbols.get(name)
        if sym is None:
            if pass_no == 1:
                raise ExprError(f"'{name}' is not defined above this line (this value is needed "
                                f"before addresses are known)")
            raise ExprError(f"undefined symbol '{name}'")
        if sym.kind == "define":
            return Value(sym.value)
        if sym.kind == "label":
            return self.location_value(sym.section, sym.offset, pass_no)
        # .set symbol: evaluated on use, once per pass
        key = (name, pass_no)
        if key in self.set_cache:
            return self.set_cache[key]
        if pass_no == 2 and name in self.set_failed:
            raise ExprError(f"symbol '{name}' has no value (see its definition at "
                            f"{self.set_failed[name].where})")
        err = self.set_errors.get(name) if pass_no == 2 else None
        if err is not None:
            raise ExprError(err)
        if name in self.set_busy:
            raise _circular(name)
        if not self.set_busy:
            self._settle(name, pass_no)
        self.set_busy.add(name)
        try:
            v = evaluate(sym.expr, _Env(self, pass_no, sym.ctx[0], sym.ctx[1]))
        finally:
            self.set_busy.discard(name)
        self.set_cache[key] = v
        return v

    def _settle(self, name: str, pass_no: int) -> None:
        """Evaluate the .set symbols that `name` depends on, the deepest first and in the order
        its evaluation looks them up, so that its own evaluation recurses one symbol deep: a chain
        of N symbols costs N evaluations, not N times Python's recursion limit.  In pass 2 (every
        symbol known) a symbol that does not evaluate keeps its message for those that use it, and
        a circular definition is raised here; in pass 1 the walk stops at either and the recursive
        evaluation reports as it always has."""
        symbols = self.symbols
        cache = self.set_cache
        failed = self.set_failed
        errors = self.set_errors
        stack = [(name, iter(symbols_used(symbols[name].expr)))]
        walking = {name}
        while stack:
            cur, deps = stack[-1]
            deeper = None
            for d in deps:
                sd = symbols.get(d)
                if pass_no == 2 and (sd is None or d in failed or d in errors):
                    break                               # cur's evaluation stops at d
                if sd is None or sd.kind != "set" or (d, pass_no) in cache:
                    continue
                if d in walking:
                    if pass_no == 2:
                        raise _circular(d)
                    return
                deeper = d
                break
            if deeper is not None:
                walking.add(deeper)
                stack.append((deeper, iter(symbols_used(symbols[deeper].expr))))
                continue
            stack.pop()
            walking.discard(cur)
            if not stack:
                return                                  # `name` itself: the caller's
            try:
                self.value_of(cur, pass_no)
            except ExprError as e:
                if pass_no == 1:
                    return
                errors[cur] = str(e)

    def check_symbol_name(self, name: str) -> None:
        if not IDENT_RE.match(name):
            raise StatementError(f"bad symbol name '{name}'")
        if name.lower() in REGISTERS:
            raise StatementError(f"'{name}' is a register name and cannot be a symbol")

    def define(self, sym: SymDef) -> None:
        self.check_symbol_name(sym.name)
        old = self.symbols.get(sym.name)
        if old is not None:
            where = old.line.where if old.line else "the command line"
            raise StatementError(f"duplicate symbol '{sym.name}' (first defined at {where})")
        self.symbols[sym.name] = sym

    def define_label(self, name: str, line: SrcLine, section: str | None = None,
                     offset: int | None = None) -> None:
        if section is None:
            section = self.cur
            self.section(section, False, line)
            offset = self.sects[section].size
        self.define(SymDef(name, "label", line, section=section, offset=offset))

    # -- sections -------------------------------------------------------------------------------
    def section(self, name: str, bss: bool, line: SrcLine) -> SectState:
        s = self.sects.get(name)
        if s is None:
            s = SectState(name, bss, len(self.sects), line)
            self.sects[name] = s
        elif s.bss != bss:
            if s.bss:
                raise StatementError(f"section '{name}' is uninitialized (.bss/.usect); code and "
                                     f"data cannot be assembled into it")
            raise StatementError(f"section '{name}' holds code or data; .bss/.usect cannot "
                                 f"reserve space in it")
        return s

    def grow(self, s: SectState, size: int, what: str) -> None:
        """Check that `size` more words fit section `s` and the address space; raises before
        anything of that size is allocated.  The caller adds `size` to `s.size`."""
        if s.size + size > MAX_SECTION_WORDS:
            raise StatementError(f"{what} of {size} words would make section '{s.name}' "
                                 f"{s.size + size} words; a section cannot exceed the 24-bit "
                                 f"address space ({MAX_SECTION_WORDS} words)")
        if self.total_words + size > MAX_SECTION_WORDS:
            raise StatementError(f"{what} of {size} words would make all sections together "
                                 f"{self.total_words + size} words; they cannot exceed the "
                                 f"24-bit address space ({MAX_SECTION_WORDS} words)")
        self.total_words += size

    def emit(self, line: SrcLine, kind: str, size: int, args: list, what: str = "") -> Stmt:
        s = self.section(self.cur, False, line)
        self.grow(s, size, what or "a statement")
        st = Stmt(line, kind, self.cur, s.size, size, args)
        s.size += size
        self.stmts.append(st)
        self.by_line.setdefault(line.seq, []).append(st)
        return st

    def note(self, line: SrcLine, kind: str, section: str | None, offset: int, size: int = 0,
             args: list | None = None) -> Stmt:
        """A listing-only record (reservations, .set values)."""
        st = Stmt(line, kind, section, offset, size, args or [])
        self.by_line.setdefault(line.seq, []).append(st)
        return st

    # -- pass 1 helpers -------------------------------------------------------------------------
    def pass1_int(self, text: str, what: str, minimum: int | None = 0) -> int:
        v = evaluate(parse_expr(text), _Env(self, 1, self.cur, self.cur_offset()))
        if v.relocatable:
            raise StatementError(f"{what} must be an absolute number (it depends on where a "
                                 f"section is placed)")
        if v.is_float:
            raise StatementError(f"{what} must be an integer, not {v.num}")
        if minimum is not None and v.num < minimum:
            raise StatementError(f"{what} must be at least {minimum}, not {v.num}")
        return v.num

    def cur_offset(self) -> int:
        s = self.sects.get(self.cur)
        return s.size if s else 0

    # -- reading the source ---------------------------------------------------------------------
    def read_text(self, text: str, filename: str) -> None:
        self.include_stack.append(filename)
        depth_at_entry = len(self.cond)
        excess_at_entry = self.cond_excess
        try:
            for lineno, raw in enumerate(source_lines(text), 1):
                line = SrcLine(filename, lineno, raw, len(self.lines))
                self.lines.append(line)
                try:
                    self.do_line(line)
                except StatementError as e:
                    self.error_at(line, str(e))
        finally:
            # .if blocks opened in this file must close in it
            if self.cond_excess > excess_at_entry:
                self.error_at(self.cond_excess_line, "unterminated .if (no .endif before the "
                                                     f"end of {filename})")
                self.cond_excess = excess_at_entry
            while len(self.cond) > depth_at_entry:
                c = self.cond.pop()
                self.error_at(c["line"], "unterminated .if (no .endif before the end of "
                                         f"{filename})")
            self.include_stack.pop()

    def active(self) -> bool:
        # each block's "active" already includes its parent's, so the innermost one decides
        # (constant time per line: nesting depth does not make the source slower to read)
        if self.cond_excess:
            return False
        return self.cond[-1]["active"] if self.cond else True

    def do_conditional(self, op: str, f, line: SrcLine) -> None:
        if f.label:                        # reported, but the conditional still counts
            self.error_at(line, f"a label is not allowed on '{op}'")
        if self.cond_excess:
            # inside a block opened past MAX_IF_DEPTH: only the nesting is followed
            if op == ".if":
                self.cond_excess += 1
            elif op == ".endif":
                self.cond_excess -= 1
            return
        if op == ".if":
            if len(self.cond) >= MAX_IF_DEPTH:
                self.cond_excess = 1           # skipped up to its .endif; reported once
                self.cond_excess_line = line
                raise StatementError(f"'.if' nested deeper than {MAX_IF_DEPTH} (MAX_IF_DEPTH); "
                                     f"this block is skipped up to its .endif")
            parent = self.active()
            entry = {"line": line, "parent": parent, "taken": False, "active": False,
                     "else": False}
            self.cond.append(entry)
            if parent:
                entry["active"] = entry["taken"] = self.cond_value(f.operands, op)
            return
        if not self.cond:
            raise StatementError(f"'{op}' without .if")
        c = self.cond[-1]
        if op == ".endif":
            if f.operands:
                raise StatementError("'.endif' takes no operands")
            self.cond.pop()
            return
        if c["else"]:
            raise StatementError(f"'{op}' after .else")
        if op == ".else":
            if f.operands:
                raise StatementError("'.else' takes no operands")
            c["else"] = True
            c["active"] = c["parent"] and not c["taken"]
            c["taken"] = True
            return
        # .elseif
        if c["parent"] and not c["taken"]:
            c["active"] = c["taken"] = self.cond_value(f.operands, op)
        else:
            c["active"] = False

    def cond_value(self, text: str, op: str) -> bool:
        if not text:
            raise StatementError(f"'{op}' needs an expression")
        text = substitute(text, self.subst) if self.subst else text
        v = evaluate(parse_expr(text), _Env(self, 1, self.cur, self.cur_offset()))
        if v.relocatable:
            raise StatementError(f"'{op}' condition must be absolute")
        return bool(v.num)

    def do_line(self, line: SrcLine) -> None:
        text = strip_comment(line.text)
        if not text.strip():
            return
        f = split_fields(text)
        op = f.op.lower() if f.op else None
        if op in (".if", ".elseif", ".else", ".endif"):
            self.do_conditional(op, f, line)
            return
        if not self.active():
            line.skipped = True
            return
        if self.subst and op != ".asg" and f.op is not None:
            rest = f.op + " " + f.operands
            try:
                new = substitute(rest, self.subst)
            except ValueError as e:
                raise StatementError(str(e)) from None
            if new != rest:
                g = split_fields(" " + new)
                f.op, f.operands = g.op, g.operands
                f.parallel = f.parallel or g.parallel
                op = f.op.lower() if f.op else None
        if f.parallel:
            self.parallel_line(f, line)
            return
        if op is None:
            if f.label:
                self.last_insn = None
                self.define_label(f.label, line)
            return
        if op.startswith("."):
            self.last_insn = None
            self.directive(op, f, line)
            return
        # an instruction
        if f.label:
            enc = _encoder()
            if enc is not None and f.label.lower() in enc[2] and f.op.lower() not in enc[2]:
                raise StatementError(f"'{f.label}' in column 1 is read as a label; indent the "
                                     f"instruction")
            self.define_label(f.label, line)
        full = f.op + (" " + f.operands if f.operands else "")
        bar = find_parallel_bar(full)
        if bar >= 0:
            left, right = full[:bar].strip(), full[bar + 2:].strip()
            if not right:
                raise StatementError("'||' must be followed by an instruction")
            parts = [self.split_insn(left, line), self.split_insn(right, line)]
            self.last_insn = None
            self.emit(line, "insn", 1, parts)
            return
        st = self.emit(line, "insn", 1, [self.split_insn(full, line)])
        self.last_insn = st

    @staticmethod
    def split_insn(text: str, line: SrcLine) -> tuple[str, str, SrcLine]:
        g = split_fields(" " + text)
        if g.op is None or g.parallel:
            raise StatementError(f"bad instruction '{text}'")
        return (g.op, g.operands, line)

    def parallel_line(self, f, line: SrcLine) -> None:
        if f.label:
            raise StatementError("a label is not allowed on the '||' line of a parallel "
                                 "instruction")
        prev = self.last_insn
        if prev is None or prev.section != self.cur:
            raise StatementError("'||' must follow an instruction (the first half of the "
                                 "parallel pair)")
        if f.op is None or f.op.startswith("."):
            raise StatementError("'||' must be followed by an instruction")
        prev.args.append((f.op, f.operands, line))
        self.last_insn = None
        self.by_line.setdefault(line.seq, [])

    # -- directives (pass 1) --------------------------------------------------------------------
    def directive(self, op: str, f, line: SrcLine) -> None:
        args_text = f.operands
        label = f.label
        if op in (".set", ".equ"):
            self.do_set(op, f, line)
            return
        if op == ".usect":
            self.do_usect(f, line)
            return
        if op == ".asg":
            self.do_asg(f, line)
            return
        if op not in _DIRECTIVES:
            raise StatementError(f"unknown directive '{f.op}'")
        if label:
            self.define_label(label, line)
        if op in (".text", ".data"):
            if args_text:
                raise StatementError(f"'{op}' takes no operands")
            self.cur = op
            self.section(op, False, line)
        elif op == ".sect":
            name = parse_string_literal(args_text)
            if name is None and IDENT_RE.match(args_text.lstrip(".")):
                name = args_text
            if not name:
                raise StatementError("'.sect' needs a section name in quotes, e.g. "
                                     ".sect \".vectors\"")
            self.section(name, False, line)
            self.cur = name
        elif op == ".bss":
            args = split_operands(args_text)
            if len(args) not in (2, 3):
                raise StatementError("'.bss' needs: symbol, size in words [, blocking flag]")
            size = self.pass1_int(args[1], "'.bss' size")
            s = self.section(".bss", True, line)
            if len(args) == 3 and self.pass1_int(args[2], "'.bss' blocking flag"):
                self.blocked.append((line, args[0], ".bss", s.size, size))
            self.grow(s, size, "'.bss'")
            self.define_label(args[0], line, ".bss", s.size)
            self.note(line, "reserve", ".bss", s.size, size)
            s.size += size
        elif op in _INT_DIRECTIVES or op in _FLOAT_DIRECTIVES:
            args = split_operands(args_text)
            if not args:
                raise StatementError(f"'{op}' needs at least one value")
            self.emit(line, "float" if op in _FLOAT_DIRECTIVES else "word", len(args),
                      [op, args])
        elif op == ".byte":
            args = split_operands(args_text)
            if not args:
                raise StatementError("'.byte' needs at least one value")
            n = 0
            for a in args:
                s = parse_string_literal(a)
                n += 1 if s is None else len(s)
            self.emit(line, "byte", n, [op, args])
        elif op == ".string":
            args = split_operands(args_text)
            if not args:
                raise StatementError("'.string' needs at least one string or value")
            nbytes = 0
            for a in args:
                s = parse_string_literal(a)
                nbytes += 1 if s is None else len(s)
            self.emit(line, "string", (nbytes + 3) // 4, [op, args])
        elif op == ".space":
            if not args_text:
                raise StatementError("'.space' needs a size in words")
            n = self.pass1_int(args_text, "'.space' size")
            self.emit(line, "space", n, [0], "'.space'")
        elif op == ".align":
            n = DEFAULT_ALIGN_WORDS
            if args_text:
                n = self.pass1_int(args_text, "'.align' boundary", 1)
                if n & (n - 1):
                    raise StatementError(f"'.align' boundary must be a power of 2, not {n}")
                if n > MAX_SECTION_WORDS:
                    raise StatementError(f"'.align' boundary {n} is larger than the 24-bit "
                                         f"address space ({MAX_SECTION_WORDS} words)")
            s = self.section(self.cur, False, line)
            s.align = max(s.align, n)
            pad = -s.size % n
            self.emit(line, "space", pad, [ALIGN_FILL_WORD], "'.align' padding")
        elif op in (".global", ".def", ".ref", ".globl"):
            names = split_operands(args_text)
            if not names:
                raise StatementError(f"'{op}' needs at least one symbol name")
            for name in names:
                self.check_symbol_name(name)
                kind = ".def" if op == ".def" else ".global"
                if name not in self.globals or kind == ".def":
                    self.globals[name] = (kind, line)
        elif op in (".include", ".copy"):
            self.do_include(op, args_text, line)
        elif op == ".end":
            if args_text:
                raise StatementError("'.end' takes no operands")
            raise _Stop()

    def do_set(self, op: str, f, line: SrcLine) -> None:
        name, text = f.label, f.operands
        if name is None:
            parts = split_operands(text)          # GNU style: .set name, expr
            if len(parts) != 2:
                raise StatementError(f"'{op}' needs a label: name {op} expression")
            name, text = parts
        if not text:
            raise StatementError(f"'{op}' needs an expression")
        node = parse_expr(text)
        ctx = (None, 0)
        if _uses_dollar(node):
            self.section(self.cur, False, line)    # `$` in the expression is in this section
            ctx = (self.cur, self.cur_offset())
        self.define(SymDef(name, "set", line, expr=node, ctx=ctx))
        self.note(line, "set", None, 0, args=[name])

    def do_usect(self, f, line: SrcLine) -> None:
        if not f.label:
            raise StatementError("'.usect' needs a label: name .usect \"section\", size")
        args = split_operands(f.operands)
        if len(args) not in (2, 3):
            raise StatementError("'.usect' needs: \"section name\", size in words "
                                 "[, blocking flag]")
        sname = parse_string_literal(args[0])
        if not sname:
            raise StatementError("'.usect' needs a section name in quotes")
        size = self.pass1_int(args[1], "'.usect' size")
        s = self.section(sname, True, line)
        if len(args) == 3 and self.pass1_int(args[2], "'.usect' blocking flag"):
            self.blocked.append((line, f.label, sname, s.size, size))
        self.grow(s, size, "'.usect'")
        self.define_label(f.label, line, sname, s.size)
        self.note(line, "reserve", sname, s.size, size)
        s.size += size

    def do_asg(self, f, line: SrcLine) -> None:
        if f.label:
            raise StatementError("a label is not allowed on '.asg'")
        args = split_operands(f.operands)
        if len(args) != 2:
            raise StatementError("'.asg' needs: \"character string\", substitution symbol")
        s = parse_string_literal(args[0])
        if s is None:
            s = args[0]
        if not IDENT_RE.match(args[1]):
            raise StatementError(f"bad substitution symbol name '{args[1]}'")
        self.subst[args[1]] = s

    def do_include(self, op: str, args_text: str, line: SrcLine) -> None:
        name = parse_string_literal(args_text)
        if name is None:
            name = args_text.strip()
        if not name:
            raise StatementError(f"'{op}' needs a file name")
        base_dir = os.path.dirname(line.file) if not line.file.startswith("<") else ""
        candidates = [os.path.join(base_dir, name)] if not os.path.isabs(name) else [name]
        if not os.path.isabs(name):
            candidates += [os.path.join(d, name) for d in self.include_dirs]
        path = next((c for c in candidates if os.path.isfile(c)), None)
        if path is None:
            searched = ", ".join(os.path.dirname(c) or "." for c in candidates)
            raise StatementError(f"include file '{name}' not found (searched {searched})")
        norm = os.path.normpath(path)
        if norm in (os.path.normpath(p) for p in self.include_stack):
            raise StatementError(f"'{name}' includes itself")
        if len(self.include_stack) >= MAX_INCLUDE_DEPTH:
            raise StatementError(f"'{op}' of '{name}': files nested deeper than "
                                 f"{MAX_INCLUDE_DEPTH} (MAX_INCLUDE_DEPTH)")
        text, err = read_source(path)
        if err:
            raise StatementError(err)
        self.read_text(text, norm)

    # -- placement ------------------------------------------------------------------------------
    def place(self) -> None:
        top = 0
        for name, addr in self.placements.items():
            if isinstance(addr, bool) or not isinstance(addr, int) or not \
                    0 <= addr < ADDRESS_SPACE_WORDS:
                self.error_at(None, f"section {name}: address {addr!r} out of range "
                                    f"0..0x{ADDRESS_SPACE_WORDS - 1:X}")
                continue
            s = self.sects.get(name)
            if s is None:
                continue                  # placing a section the source does not have: ignored
            s.base, s.placed = addr, True
            top = max(top, addr + s.size)
            if addr % s.align:
                self.error_at(s.line, f"section '{name}' is placed at 0x{addr:06X}, which is not "
                                      f"a multiple of its .align {s.align}")
        for s in sorted(self.sects.values(), key=lambda s: s.order):
            if not s.placed:
                top += -top % s.align
                s.base = top
                top += s.size
        used = sorted((s for s in self.sects.values() if s.size),
                      key=lambda s: (s.base, s.order))
        for s in used:
            if s.base + s.size > ADDRESS_SPACE_WORDS:
                self.error_at(s.line, f"section '{s.name}' (0x{s.base:X}, {s.size} words) runs "
                                      f"past the end of the 24-bit address space")
        for line, name, sect, offset, size in self.blocked:
            first = self.sects[sect].base + offset
            last = first + size - 1
            if size and size <= DP_PAGE_WORDS and first // DP_PAGE_WORDS != last // DP_PAGE_WORDS:
                self.error_at(line, f"blocked '{name}' (0x{first:06X}-0x{last:06X}) crosses a "
                                    f"64K-word data page boundary; place section '{sect}' so it "
                                    f"does not")
        for a, b in zip(used, used[1:]):
            if b.base < a.base + a.size:
                self.error_at(b.line, f"section '{b.name}' (0x{b.base:06X}-"
                                      f"0x{b.base + b.size - 1:06X}) overlaps section '{a.name}' "
                                      f"(0x{a.base:06X}-0x{a.base + a.size - 1:06X})")

    # -- pass 2 ---------------------------------------------------------------------------------
    def pass2(self) -> None:
        for sym in self.symbols.values():            # every .set gets checked once, at its line
            if sym.kind == "set":
                try:
                    self.value_of(sym.name, 2)
                except StatementError as e:
                    self.error_at(sym.line, str(e))
                    self.set_failed[sym.name] = sym.line
        for name, (kind, line) in self.globals.items():
            if kind == ".def" and name not in self.symbols:
                self.error_at(line, f"symbol '{name}' is declared with .def but never defined")
        enc = _encoder()
        for st in self.stmts:
            try:
                st.words = self.words_of(st, enc)
            except StatementError as e:
                self.error_at(st.line, str(e))
                st.words = [0] * st.size
            except Exception as e:           # an encoder bug must not become a traceback
                self.error_at(st.line, f"internal error: {type(e).__name__}: {e}")
                st.words = [0] * st.size
            if len(st.words) != st.size:     # pragma: no cover - pass 1 and 2 disagree
                self.error_at(st.line, "internal error: size changed between passes")
                st.words = (st.words + [0] * st.size)[:st.size]

    def words_of(self, st: Stmt, enc) -> list[int]:
        addr = self.sects[st.section].base + st.offset
        env = _Env(self, 2, st.section, st.offset)
        if st.kind == "insn":
            return [self.encode_insn(st, addr, env, enc)]
        if st.kind == "space":
            return [st.args[0]] * st.size
        directive, args = st.args
        if st.kind == "word":
            out = []
            for i, a in enumerate(args):
                if parse_string_literal(a) is not None:
                    raise StatementError(f"a string is not allowed in '{directive}' (use .string "
                                         f"or .byte)")
                if DOLLAR_IN_DATA == "word":
                    env = _Env(self, 2, st.section, st.offset + i)
                v = self.eval2(a, env)
                if v.is_float:
                    raise StatementError(f"'{directive}' needs integers; {a} is a float (use "
                                         f".float)")
                if not -(1 << 31) <= v.num <= WORD_MASK:
                    raise StatementError(f"value {v.num} out of range for a 32-bit word")
                out.append(v.num & WORD_MASK)
            return out
        if st.kind == "float":
            d2s, range_error = _fpu()
            out = []
            for a in args:
                v = self.eval2(a, env)
                if v.relocatable:
                    raise StatementError(f"'{directive}' needs a number, not an address ({a})")
                try:
                    out.append(d2s(float(v.num)) & WORD_MASK)
                except range_error as e:
                    raise StatementError(f"value {a} out of range for a C3x float: {e}") from None
            return out
        # .byte / .string: 8-bit values (the assembler truncates larger values)
        data: list[int] = []
        for a in args:
            s = parse_string_literal(a)
            if s is not None:
                data.extend(ord(c) & 0xFF for c in s)
                continue
            v = self.eval2(a, env)
            if v.is_float:
                raise StatementError(f"'{directive}' needs integers or strings; {a} is a float")
            data.append(v.num & 0xFF)
        if st.kind == "byte":
            return data
        return pack_string(data)

    def eval2(self, text: str, env: _Env) -> Value:
        if not text:
            raise StatementError("empty value")
        return evaluate(parse_expr(text), env)

    def encode_insn(self, st: Stmt, addr: int, env: _Env, enc) -> int:
        if enc is None:
            raise StatementError("the instruction encoder (emulator.encode) is not available")
        encode, encode_parallel, mnemonics, encode_error = enc
        halves = []
        for m, optext, line in st.args:
            ml = m.lower()
            if ml not in mnemonics:
                raise StatementError(f"unknown mnemonic '{m}'")
            ops = []
            for t in split_operands(optext):
                ops.append(parse_operand(t, env))
            halves.append((ml, ops))
        try:
            if len(halves) == 1:
                return encode(halves[0][0], halves[0][1], addr) & WORD_MASK
            return encode_parallel(halves[0][0], halves[0][1], halves[1][0], halves[1][1],
                                   addr) & WORD_MASK
        except encode_error as e:
            raise StatementError(str(e)) from None

    # -- results --------------------------------------------------------------------------------
    def pick_entry(self) -> int:
        for name in ENTRY_SYMBOLS:
            sym = self.symbols.get(name)
            if sym is not None and sym.kind == "label":
                return self.sects[sym.section].base + sym.offset
        text = self.sects.get(".text")
        if text is not None and text.size:
            return text.base
        init = [s.base for s in self.sects.values() if s.size and not s.bss]
        return min(init) if init else 0

    def section_words(self) -> dict[str, list[int]]:
        words = {name: [0] * s.size for name, s in self.sects.items() if not s.bss}
        for st in self.stmts:
            if st.words:
                words[st.section][st.offset:st.offset + st.size] = st.words
        return words

    def symbol_rows(self) -> list[tuple[str, int | float, str | None, bool]]:
        """(name, value, section or None for absolute, global) for labels and .set symbols."""
        rows = []
        for name, sym in self.symbols.items():
            if sym.kind == "define":
                continue
            is_global = name in self.globals
            if sym.kind == "label":
                rows.append((name, self.sects[sym.section].base + sym.offset, sym.section,
                             is_global))
            else:
                v = self.set_cache.get((name, 2))
                if v is None:
                    continue
                sect = v.reloc if v.reloc not in (None, NONLINEAR) else None
                rows.append((name, v.num, sect, is_global))
        return rows

    def sorted_errors(self) -> list[str]:
        return [e[2] for e in sorted(self.errors, key=lambda e: (e[0], e[1]))]


# --------------------------------------------------------------------------------------------------
_DIRECTIVES = frozenset({
    ".text", ".data", ".sect", ".bss", ".usect", ".word", ".int", ".long", ".float", ".single",
    ".space", ".align", ".set", ".equ", ".global", ".globl", ".def", ".ref", ".include", ".copy",
    ".if", ".elseif", ".else", ".endif", ".end", ".asg", ".string", ".byte"})


def _uses_dollar(node) -> bool:
    if node[0] == "dollar":
        return True
    if node[0] == "un":
        return _uses_dollar(node[2])
    if node[0] == "bin":
        return _uses_dollar(node[2]) or _uses_dollar(node[3])
    return False


def pack_string(data: list[int]) -> list[int]:
    """Four 8-bit characters per word, the last word zero-padded, in STRING_PACKING order."""
    out = []
    for i in range(0, len(data), 4):
        chunk = (data[i:i + 4] + [0, 0, 0])[:4]
        if STRING_PACKING == "lsb_first":
            chunk = chunk[::-1]
        out.append(chunk[0] << 24 | chunk[1] << 16 | chunk[2] << 8 | chunk[3])
    return out


_LINE_BREAK = re.compile(r"\r\n?|\n")


def source_lines(text: str) -> list[str]:
    """The lines of a source: they end at LF, CR LF or CR (what editors count), not at the other
    characters str.splitlines also breaks at (\\v, \\f, \\x1c-\\x1e, \\x85, \\u2028, \\u2029),
    so that the line numbers in messages are the ones an editor shows."""
    lines = _LINE_BREAK.split(text)
    if lines and lines[-1] == "":          # a final line break ends the last line
        lines.pop()
    return lines


def read_source(path: str) -> tuple[str, str | None]:
    """(text, None) or ("", error message).  UTF-8, falling back to Latin-1 (old sources).
    At most MAX_SOURCE_BYTES are read: a larger file (or an endless one) is an error."""
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_SOURCE_BYTES + 1)
    except OSError as e:
        return "", f"cannot read '{path}': {e.strerror or e}"
    if len(raw) > MAX_SOURCE_BYTES:
        return "", (f"'{path}' is too large: an assembler source is at most "
                    f"{MAX_SOURCE_BYTES >> 20} MiB (MAX_SOURCE_BYTES)")
    try:
        return raw.decode("utf-8"), None
    except UnicodeDecodeError:
        return raw.decode("latin-1"), None


def _encoder():
    """(encode, encode_parallel, MNEMONICS, EncodeError) or None while emulator.encode is absent."""
    try:
        from emulator.encode import MNEMONICS, EncodeError, encode, encode_parallel
    except ImportError:
        return None
    return encode, encode_parallel, MNEMONICS, EncodeError


def _fpu():
    from emulator.fpu import FloatRangeError, double_to_single
    return double_to_single, FloatRangeError


# --------------------------------------------------------------------------------------------------
# Entry points
# --------------------------------------------------------------------------------------------------
def assemble(source_text: str, filename: str = "<source>", *,
             sections: dict[str, int] | None = None, include_dirs=(),
             defines: dict[str, int] | None = None) -> AsmResult:
    """Assemble TI-syntax C3x source into an absolute image.

    sections: NAME -> word address for sections to place; the others follow the placed ones in
    source order (from address 0 when nothing is placed).  include_dirs: searched for
    .include/.copy files after the directory of the including file.  defines: absolute symbols
    defined before the first line.  Every problem is returned in `errors` as "file:line: message"
    (the image is then None); nothing is raised for a user error."""
    from .report import listing_text, map_text

    asm = _Assembler(filename, sections, include_dirs, defines)
    try:
        asm.read_text(source_text, filename)
    except _Stop:
        pass
    asm.place()
    asm.pass2()
    errors = asm.sorted_errors()
    image = None
    if not errors:
        image = build_image(asm)
    return AsmResult(image, listing_text(asm), map_text(asm), errors)


def assemble_file(path, *, sections: dict[str, int] | None = None, include_dirs=(),
                  defines: dict[str, int] | None = None) -> AsmResult:
    """`assemble()` on the contents of `path` (errors name the path as given)."""
    path = os.fspath(path)
    text, err = read_source(path)
    if err:
        return AsmResult(None, "", "", [printable(f"{path}:0: {err}")])
    return assemble(text, path, sections=sections, include_dirs=include_dirs, defines=defines)


def build_image(asm: _Assembler) -> Image:
    words = asm.section_words()
    symbols = {}
    for name, value, sect, is_global in sorted(asm.symbol_rows()):
        if isinstance(value, float):
            continue                       # a float .set constant has no place in a symbol table
        symbols[name] = Symbol(name, value, sect, is_global)
    with_symbols = {sym.section for sym in symbols.values()}
    secs = []
    for s in sorted(asm.sects.values(), key=lambda s: (s.base, s.order)):
        if s.size or s.name in with_symbols:      # an empty section only when a label is in it
            secs.append(Section(s.name, s.base, ZeroWords(s.size) if s.bss else words[s.name],
                                s.bss))
    return Image(secs, symbols, asm.pick_entry(), asm.filename)
