"""Error types of the assembler front end.

`assemble()` never raises for a user mistake in the source: every problem becomes one
"file:line: message" string in `AsmResult.errors`.  Inside the front end a problem with one
statement is raised as `StatementError` (expression and operand parsers raise its subclasses) and
caught by the driver, which adds the location.  `AsmError` is what the command line helper exits
with (bad arguments, unreadable files, a source with errors).
"""
from __future__ import annotations


class AsmError(Exception):
    """A user error seen by the command line front end; the message is complete (it names the file
    and line, or the argument) and is printed without a traceback."""


class StatementError(Exception):
    """A problem with one statement; the message has no location (the driver adds `file:line: `)."""


class ExprError(StatementError):
    """A malformed expression, or one that cannot be evaluated (undefined symbol, division by 0)."""


class OperandError(StatementError):
    """Operand text that is not a register, indirect, direct or immediate operand."""


#: characters shown as they are in a message: tab is harmless on a terminal (our choice)
_KEPT_CONTROLS = frozenset("\t")


def printable(text: str) -> str:
    """`text` with every control or format character (C0/C1 controls such as ESC, DEL, bidi
    overrides, line separators) replaced by its repr-style escape (`\\x1b`, `\\u202e`), so a
    message quoting source text cannot drive the terminal it is printed on."""
    import unicodedata  # noqa: PLC0415
    if text.isprintable():
        return text
    out = []
    for c in text:
        if c in _KEPT_CONTROLS or c == " " or unicodedata.category(c) not in ("Cc", "Cf", "Zl",
                                                                              "Zp", "Cs"):
            out.append(c)
        else:
            out.append(repr(c)[1:-1])
    return "".join(out)
