"""Expressions of the TI assembler syntax: literals, symbols, `$`, operators with C precedence.

Literals (TI assembly tools, "Constants"):
  decimal `123`; hexadecimal `0x1F` or `1Fh` / `0FFh` (an h-suffixed constant must start with a
  digit); binary `1010b` or `0b1010`; octal `17q`; character `'a'` (its code); floating point
  `3.5`, `3.`, `.5`, `1.5e-3`, `2e10`.  GNU objdump's `3.500000` is an ordinary float.
Operators, loosest first (as in C): `|`, `^`, `&`, `== !=` (also TI's `=`), `< <= > >=`,
  `<< >>`, `+ -`, `* / %`, unary `+ - ~ !`.  Comparisons give 1 or 0.
Integers are evaluated exactly (Python ints, unbounded); the place that stores a value checks its
range.  `/` and `%` truncate toward zero as in C.  Floats allow `+ - * /`, unary `+ -` and
comparisons; an operation mixing int and float gives a float.

Relocation.  A label's value is an address inside a section whose base is decided only after
pass 1, so every value carries `reloc`: None for an absolute number, the section name for
"section base + constant", or NONLINEAR when it depends on a section base in any other way (a
label shifted, masked, added to another label, ...).  `label - label` in one section is absolute.
The parser uses this to set `Imm.symbolic`, and pass 1 uses it to refuse values it cannot know yet.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Protocol

from .errors import ExprError

NONLINEAR = "<nonlinear>"     # reloc marker: depends on section addresses, not as base + constant

# the largest shift count accepted (a guard against absurd values, far above any 32-bit use)
MAX_SHIFT = 1024
#: parentheses and unary operators nested in one expression, and operators in one expression
#: (our choices, far beyond real expressions; they bound the parser's and evaluator's recursion)
MAX_EXPR_NESTING = 32
MAX_EXPR_OPERATORS = 256


@dataclass(frozen=True, slots=True)
class Value:
    num: int | float
    reloc: str | None = None

    @property
    def is_float(self) -> bool:
        return isinstance(self.num, float)

    @property
    def relocatable(self) -> bool:
        return self.reloc is not None


class Env(Protocol):
    """What an expression can see: symbol values and the current address."""

    def lookup(self, name: str) -> Value: ...      # raises ExprError if undefined

    def dollar(self) -> Value: ...


# --------------------------------------------------------------------------------------------------
# Tokens
# --------------------------------------------------------------------------------------------------
_HEX0X = re.compile(r"0[xX][0-9A-Fa-f]+(?![\w$.])")
_FLOAT = re.compile(r"(?:\d+\.\d*|\.\d+)(?:[eE][+-]?\d+)?(?![\w$.])|\d+[eE][+-]?\d+(?![\w$.])")
_ALNUM = re.compile(r"\d[\w$]*")
_IDENT = re.compile(r"[A-Za-z_$][\w$]*")
_OPS = ("<<", ">>", "<=", ">=", "==", "!=", "+", "-", "*", "/", "%", "&", "|", "^", "~", "!",
        "<", ">", "=", "(", ")")

IDENT_RE = re.compile(r"[A-Za-z_$][\w$]*\Z")     # a whole symbol name


def parse_int_literal(text: str) -> int | None:
    """The value of an integer constant written as `text` (any of the forms above but floats and
    characters), or None if it is not one."""
    t = text
    if _HEX0X.fullmatch(t):
        return int(t[2:], 16)
    if not t or not t[0].isdigit():
        return None
    low = t.lower()
    if low.endswith("h") and re.fullmatch(r"[0-9a-f]+", low[:-1]):
        return int(low[:-1], 16)
    if low.endswith("b") and re.fullmatch(r"[01]+", low[:-1]):
        return int(low[:-1], 2)
    if low.startswith("0b") and re.fullmatch(r"[01]+", low[2:]):
        return int(low[2:], 2)
    if low.endswith("q") and re.fullmatch(r"[0-7]+", low[:-1]):
        return int(low[:-1], 8)
    if low.isdigit():
        return int(low, 10)
    return None


def tokenize(text: str) -> list[tuple[str, object]]:
    """Split an expression into (kind, value) tokens: num, float, ident, op; raises ExprError."""
    toks: list[tuple[str, object]] = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c.isspace():
            i += 1
            continue
        m = _HEX0X.match(text, i)
        if m:
            toks.append(("num", int(m.group()[2:], 16)))
            i = m.end()
            continue
        m = _FLOAT.match(text, i)
        if m:
            toks.append(("float", float(m.group())))
            i = m.end()
            continue
        if c.isdigit():
            m = _ALNUM.match(text, i)
            v = parse_int_literal(m.group())
            if v is None:
                raise ExprError(f"bad number '{m.group()}'")
            toks.append(("num", v))
            i = m.end()
            continue
        if c == "'":
            # 'c' (TI character constant); '''' is a quote character
            if text.startswith("''''", i):
                toks.append(("num", ord("'")))
                i += 4
                continue
            if i + 2 < n and text[i + 2] == "'":
                toks.append(("num", ord(text[i + 1])))
                i += 3
                continue
            raise ExprError(f"bad character constant at '{text[i:i + 4]}'")
        m = _IDENT.match(text, i)
        if m:
            toks.append(("ident", m.group()))
            i = m.end()
            continue
        for op in _OPS:
            if text.startswith(op, i):
                toks.append(("op", op))
                i += len(op)
                break
        else:
            raise ExprError(f"unexpected character '{c}' in expression")
    return toks


# --------------------------------------------------------------------------------------------------
# Parser: precedence climbing into a small tuple AST
#   ("num", value) ("sym", name) ("dollar",) ("un", op, a) ("bin", op, a, b)
# --------------------------------------------------------------------------------------------------
_BINARY_LEVELS = (
    ("|",),
    ("^",),
    ("&",),
    ("==", "!=", "="),
    ("<", "<=", ">", ">="),
    ("<<", ">>"),
    ("+", "-"),
    ("*", "/", "%"),
)
_PREC = {op: lvl for lvl, ops in enumerate(_BINARY_LEVELS) for op in ops}


class _Parser:
    def __init__(self, text: str):
        self.text = text
        self.toks = tokenize(text)
        self.i = 0
        self.depth = 0
        ops = sum(1 for kind, val in self.toks if kind == "op" and val not in ("(", ")"))
        if ops > MAX_EXPR_OPERATORS:
            raise ExprError(f"expression has {ops} operators; at most {MAX_EXPR_OPERATORS} "
                            f"(MAX_EXPR_OPERATORS)")

    def nest(self):
        self.depth += 1
        if self.depth > MAX_EXPR_NESTING:
            raise ExprError(f"expression nested deeper than {MAX_EXPR_NESTING} "
                            f"(MAX_EXPR_NESTING)")

    def peek(self):
        return self.toks[self.i] if self.i < len(self.toks) else (None, None)

    def take(self):
        t = self.peek()
        self.i += 1
        return t

    def parse(self):
        if not self.toks:
            raise ExprError("missing expression")
        node = self.binary(0)
        if self.i != len(self.toks):
            kind, val = self.peek()
            raise ExprError(f"unexpected '{val}' in expression '{self.text.strip()}'")
        return node

    def binary(self, level: int):
        if level == len(_BINARY_LEVELS):
            return self.unary()
        left = self.binary(level + 1)
        while True:
            kind, val = self.peek()
            if kind == "op" and val in _BINARY_LEVELS[level]:
                self.take()
                right = self.binary(level + 1)
                left = ("bin", "==" if val == "=" else val, left, right)
            else:
                return left

    def unary(self):
        kind, val = self.peek()
        if kind == "op" and val in ("+", "-", "~", "!"):
            self.take()
            self.nest()
            node = ("un", val, self.unary())
            self.depth -= 1
            return node
        return self.primary()

    def primary(self):
        kind, val = self.take()
        if kind == "num":
            return ("num", val)
        if kind == "float":
            return ("num", val)
        if kind == "ident":
            if val == "$":
                return ("dollar",)
            return ("sym", val)
        if kind == "op" and val == "(":
            self.nest()
            node = self.binary(0)
            self.depth -= 1
            k2, v2 = self.take()
            if (k2, v2) != ("op", ")"):
                raise ExprError(f"missing ')' in expression '{self.text.strip()}'")
            return node
        if kind is None:
            raise ExprError(f"expression '{self.text.strip()}' ends too early")
        raise ExprError(f"unexpected '{val}' in expression '{self.text.strip()}'")


def parse_expr(text: str):
    """Parse expression text into an AST; raises ExprError."""
    return _Parser(text).parse()


# --------------------------------------------------------------------------------------------------
# Evaluation
# --------------------------------------------------------------------------------------------------
def _c_div(a: int, b: int) -> int:
    q = abs(a) // abs(b)
    return q if (a < 0) == (b < 0) else -q


def _reloc_un(op: str, a: Value) -> str | None:
    if a.reloc is None:
        return None
    return a.reloc if op == "+" else NONLINEAR


def _reloc_bin(op: str, a: Value, b: Value) -> str | None:
    ra, rb = a.reloc, b.reloc
    if ra is None and rb is None:
        return None
    if op == "+":
        if ra is None or rb is None:
            r = ra or rb
            return r
        return NONLINEAR
    if op == "-":
        if rb is None:
            return ra
        if ra == rb and ra != NONLINEAR:
            return None                     # label - label in one section: a plain number
        return NONLINEAR
    return NONLINEAR


def evaluate(node, env: Env) -> Value:
    """Evaluate an AST; raises ExprError."""
    try:
        return _evaluate(node, env)
    except RecursionError:              # symbols defined through a very long chain of others
        raise ExprError("expression (or the chain of symbols it uses) nested too deeply") \
            from None


def _evaluate(node, env: Env) -> Value:
    kind = node[0]
    if kind == "num":
        return Value(node[1])
    if kind == "sym":
        return env.lookup(node[1])
    if kind == "dollar":
        return env.dollar()
    if kind == "un":
        op = node[1]
        a = _evaluate(node[2], env)
        x = a.num
        if op == "+":
            r = x
        elif op == "-":
            r = -x
        else:
            if isinstance(x, float):
                raise ExprError(f"operator '{op}' needs an integer operand")
            r = ~x if op == "~" else int(not x)
        return Value(r, _reloc_un(op, a))
    # binary
    op = node[1]
    a = _evaluate(node[2], env)
    b = _evaluate(node[3], env)
    x, y = a.num, b.num
    flt = isinstance(x, float) or isinstance(y, float)
    if op in ("==", "!=", "<", "<=", ">", ">="):
        r = int({"==": x == y, "!=": x != y, "<": x < y, "<=": x <= y,
                 ">": x > y, ">=": x >= y}[op])
        return Value(r, None if a.reloc is None and b.reloc is None else NONLINEAR)
    if flt and op not in ("+", "-", "*", "/"):
        raise ExprError(f"operator '{op}' needs integer operands")
    if op == "+":
        r = x + y
    elif op == "-":
        r = x - y
    elif op == "*":
        r = x * y
    elif op in ("/", "%"):
        if y == 0:
            raise ExprError("division by zero")
        if flt:
            r = x / y
        elif op == "/":
            r = _c_div(x, y)
        else:
            r = x - y * _c_div(x, y)
    elif op in ("<<", ">>"):
        if y < 0 or y > MAX_SHIFT:
            raise ExprError(f"shift count {y} out of range 0..{MAX_SHIFT}")
        r = x << y if op == "<<" else x >> y
    elif op == "&":
        r = x & y
    elif op == "|":
        r = x | y
    elif op == "^":
        r = x ^ y
    else:                                   # pragma: no cover - the parser makes no other ops
        raise ExprError(f"unknown operator '{op}'")
    return Value(r, _reloc_bin(op, a, b))


def symbols_used(node) -> list[str]:
    """The symbols an AST names, in the order evaluate() looks them up (left operand first)."""
    out = []
    todo = [node]
    while todo:
        n = todo.pop()
        kind = n[0]
        if kind == "sym":
            out.append(n[1])
        elif kind == "un":
            todo.append(n[2])
        elif kind == "bin":
            todo.append(n[3])
            todo.append(n[2])
    return out


def eval_text(text: str, env: Env) -> Value:
    return evaluate(parse_expr(text), env)
