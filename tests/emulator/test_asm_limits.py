"""Assembler limits: sizes checked against the 24-bit address space before anything is allocated,
linear `.if` handling with a nesting limit, `.include` and expression nesting limits, source size
limit, and control characters escaped in messages."""
from __future__ import annotations

import sys
import tracemalloc

import pytest

from emulator.asm import assemble, assemble_file
from emulator.asm import assembler as asm_mod
from emulator.asm.errors import printable
from emulator.asm.expr import MAX_EXPR_NESTING
from emulator.bus import ADDRESS_MASK

SPACE = f"24-bit address space ({ADDRESS_MASK + 1} words)"


def _errors_with_peak(src: str, name: str = "big.asm"):
    tracemalloc.start()
    try:
        r = assemble(src, name)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return r.errors, peak


def test_section_limit_is_the_address_space():
    assert asm_mod.MAX_SECTION_WORDS == ADDRESS_MASK + 1 == 1 << 24


@pytest.mark.parametrize("src, line, start", [
    ("\t.space 0x7fffffff\n", 1, "'.space' of 2147483647 words would make section '.text'"),
    ("\tnop\n\t.align 0x40000000\n", 2, "'.align' boundary 1073741824 is larger than the"),
    ("\tnop\n\t.space 0x1000000\n", 2, "'.space' of 16777216 words would make section '.text' "
                                       "16777217"),
    ("x .usect \"buf\", 0x7fffffff\n", 1, "'.usect' of 2147483647 words would make section"),
    ("\t.bss x, 0x1000001\n", 1, "'.bss' of 16777217 words would make section '.bss'"),
])
def test_oversized_section_rejected_before_allocation(src, line, start):
    errs, peak = _errors_with_peak(src)
    assert len(errs) == 1, errs
    assert errs[0].startswith(f"big.asm:{line}: {start}"), errs
    assert SPACE in errs[0]
    assert peak < 32 << 20, f"{peak} bytes allocated"      # before: 16.8 GB for .space


def test_all_sections_together_limited():
    errs, peak = _errors_with_peak("\t.bss x, 0xffffff\n\t.data\n\t.word 1, 2\n")
    assert errs == [f"big.asm:3: a statement of 2 words would make all sections together "
                    f"16777217 words; they cannot exceed the {SPACE}"]
    assert peak < 32 << 20


def test_largest_align_is_accepted():
    r = assemble(f"\t.align {ADDRESS_MASK + 1}\n\t.word 5\n", "a.asm")
    assert r.errors == [] and r.image.sections[0].words == [5]


def _nested_if(depth: int) -> str:
    return "\t.if 1\n" * depth + "\t.word 7\n" + "\t.endif\n" * depth + "\t.word 9\n"


def test_if_nesting_up_to_the_limit_is_accepted():
    r = assemble(_nested_if(asm_mod.MAX_IF_DEPTH), "n.asm")
    assert r.errors == []
    assert r.image.sections[0].words == [7, 9]


def test_if_nesting_past_the_limit_reports_once_and_recovers():
    depth = asm_mod.MAX_IF_DEPTH + 10
    r = assemble(_nested_if(depth), "n.asm")
    assert r.errors == [f"n.asm:{asm_mod.MAX_IF_DEPTH + 1}: '.if' nested deeper than "
                        f"{asm_mod.MAX_IF_DEPTH} (MAX_IF_DEPTH); this block is skipped up to "
                        f"its .endif"]
    # one error only: the .endif lines of the skipped blocks are matched, not reported, and
    # the .word after them is assembled (it is in the listing with its word)
    assert "00000009" in r.listing.splitlines()[-1]


def test_if_nesting_unterminated_past_the_limit():
    depth = asm_mod.MAX_IF_DEPTH + 3
    r = assemble("\t.if 1\n" * depth, "u.asm")
    assert f"u.asm:{asm_mod.MAX_IF_DEPTH + 1}: unterminated .if (no .endif before the end of " \
           f"u.asm)" in r.errors


def _line_events(fn) -> int:
    """Python lines executed by fn() (a count, not a time: the machine's load cannot change it)."""
    count = 0

    def tracer(frame, event, arg):
        nonlocal count
        if event == "line":
            count += 1
        return tracer
    sys.settrace(tracer)
    try:
        fn()
    finally:
        sys.settrace(None)
    return count


def test_deep_if_nesting_is_linear_time():
    # before: 20k nested .if took 20 s and 40k 57 s (every line rescanned the .if stack: five
    # times the lines, 25 times the work).  The work counted as Python lines executed, at two
    # sizes a factor 5 apart: linear gives about 5, the old rescanning about 25
    work = []
    for n in (1_000, 5_000):
        def run(n=n):
            r = assemble(_nested_if(n), "deep.asm")
            assert len(r.errors) == 1 and "MAX_IF_DEPTH" in r.errors[0]
        work.append(_line_events(run))
    assert work[1] < 6 * work[0], work


def test_many_if_blocks_at_the_limit_are_fast():
    # inside the limit every line costs the same whatever the depth
    # (counted as Python lines executed: the lines inside MAX_IF_DEPTH .ifs cost what they cost
    # inside one, within the .if lines' own share)
    def work(depth):
        src = "\t.if 1\n" * depth + "\tnop\n" * 2_000 + "\t.endif\n" * depth

        def run():
            r = assemble(src, "wide.asm")
            assert r.errors == [] and len(r.image.sections[0].words) == 2_000
        return _line_events(run)
    assert work(asm_mod.MAX_IF_DEPTH) < 1.5 * work(1)


def test_include_nesting_limit(tmp_path):
    n = asm_mod.MAX_INCLUDE_DEPTH + 5
    for i in range(n):
        (tmp_path / f"f{i}.asm").write_text(f'\t.include "f{i + 1}.asm"\n')
    (tmp_path / f"f{n}.asm").write_text("\tnop\n")
    r = assemble_file(tmp_path / "f0.asm")
    last = asm_mod.MAX_INCLUDE_DEPTH - 1           # the main source counts as the first file
    assert r.errors == [f"{tmp_path / f'f{last}.asm'}:1: '.include' of 'f{last + 1}.asm': files "
                        f"nested deeper than {asm_mod.MAX_INCLUDE_DEPTH} (MAX_INCLUDE_DEPTH)"]


def test_copy_nesting_limit_counts_copy_too(tmp_path):
    n = asm_mod.MAX_INCLUDE_DEPTH
    for i in range(n):
        (tmp_path / f"c{i}.asm").write_text(f'\t.copy "c{i + 1}.asm"\n')
    (tmp_path / f"c{n}.asm").write_text("\tnop\n")
    r = assemble_file(tmp_path / "c0.asm")
    assert len(r.errors) == 1 and "'.copy' of 'c32.asm': files nested deeper" in r.errors[0]


@pytest.mark.parametrize("expr", ["(" * 5000 + "1" + ")" * 5000, "-" * 40 + "1",
                                  "(-" * 20 + "1" + ")" * 20])
def test_deep_expression_is_an_error_not_a_crash(expr):
    r = assemble(f"\t.space {expr}\n\t.word {expr}\n", "e.asm")
    msg = f"expression nested deeper than {MAX_EXPR_NESTING} (MAX_EXPR_NESTING)"
    assert r.errors == [f"e.asm:1: {msg}", f"e.asm:2: {msg}"]


def test_expression_operator_limit():
    from emulator.asm.expr import MAX_EXPR_OPERATORS
    ok = "1" + "+1" * MAX_EXPR_OPERATORS
    assert assemble(f"\t.word {ok}\n", "o.asm").image.sections[0].words == [MAX_EXPR_OPERATORS + 1]
    r = assemble(f"\t.word {ok}+1\n", "o.asm")
    assert r.errors == [f"o.asm:1: expression has {MAX_EXPR_OPERATORS + 1} operators; at most "
                        f"{MAX_EXPR_OPERATORS} (MAX_EXPR_OPERATORS)"]


def _chain(n: int, bottom: str = "a0 .set 1\n") -> str:
    """a{n} .set a{n-1}+1 ... a1 .set a0+1, each referring forward to the next line, then
    `bottom`, then a word holding a{n}."""
    return "".join(f"a{i} .set a{i - 1}+1\n" for i in range(n, 0, -1)) + bottom + f"\t.word a{n}\n"


def test_long_chain_of_set_symbols_has_its_value():
    # a0 = 1 and each link adds 1: a5000 = 5001 (by hand).  Before, the chain walked Python's
    # recursion limit again for every symbol and ended as "nested too deeply" errors (6 s)
    r = assemble(_chain(5000), "c.asm")
    assert r.errors == []
    assert r.image.words() == {0: 5001}


def test_long_chain_of_set_symbols_is_linear_work():
    # Python lines executed at two lengths a factor 5 apart: linear gives about 5 (before: the
    # recursion limit hit from every symbol, the error at each of them)
    work = []
    for n in (400, 2_000):
        def run(n=n):
            assert assemble(_chain(n), "c.asm").errors == []
        work.append(_line_events(run))
    assert work[1] < 6 * work[0], work


def test_long_chain_ending_undefined_names_the_missing_symbol_at_every_link():
    r = assemble(_chain(3000, bottom=""), "c.asm")
    # every .set line (3000 of them) and the .word line
    assert r.errors[:2] == ["c.asm:1: undefined symbol 'a0'", "c.asm:2: undefined symbol 'a0'"]
    assert len(r.errors) == 3001
    assert r.errors[2999] == "c.asm:3000: undefined symbol 'a0'"


def test_long_circular_chain_is_one_circular_error_and_no_values():
    # a3000 -> a2999 -> ... -> a0 -> a3000: pass 2 checks a3000 (line 1) first and comes back to
    # it; the others then use a symbol known to have no value
    r = assemble(_chain(3000, bottom="a0 .set a3000\n"), "c.asm")
    assert r.errors[0] == "c.asm:1: circular definition of symbol 'a3000'"
    assert r.errors[1:3] == [f"c.asm:{k}: symbol 'a3000' has no value (see its definition at "
                             f"c.asm:1)" for k in (2, 3)]
    assert len(r.errors) == 3002


def test_set_symbols_in_an_expression_keep_the_order_of_its_errors():
    # the left operand's error comes first, as its evaluation reaches it first
    r = assemble("x .set u + y\ny .set z\nz .set y\n\t.word x\n", "o.asm")
    assert r.errors[:2] == ["o.asm:1: undefined symbol 'u'",
                            "o.asm:2: circular definition of symbol 'y'"]
    r = assemble("x .set y / 0 + z\ny .set 3\nz .set q\n\t.word x\n", "d.asm")
    assert r.errors[:2] == ["d.asm:1: division by zero", "d.asm:3: undefined symbol 'q'"]


def test_source_size_limit(tmp_path, monkeypatch):
    monkeypatch.setattr(asm_mod, "MAX_SOURCE_BYTES", 100)
    big = tmp_path / "big.asm"
    big.write_text("\tnop\n" * 30)
    r = assemble_file(big)
    assert r.errors == [f"{big}:0: '{big}' is too large: an assembler source is at most 0 MiB "
                        f"(MAX_SOURCE_BYTES)"]
    (tmp_path / "ok.asm").write_text("\tnop\n" * 10)
    assert assemble_file(tmp_path / "ok.asm").errors == []


def test_source_size_limit_value():
    assert asm_mod.MAX_SOURCE_BYTES == 64 << 20


# -- control characters --------------------------------------------------------------------------
def test_printable_escapes_controls():
    assert printable("a\x1b[31mb\x07\x9b\u202e\x7f") == "a\\x1b[31mb\\x07\\x9b\\u202e\\x7f"
    assert printable("plain\ttab é") == "plain\ttab é"


def test_messages_quoting_source_escape_controls(tmp_path, capsys):
    from emulator.asm import main
    src = tmp_path / "esc.asm"
    raw = "\tfoo\x1b[2J\n\t.byte \x1b]0;owned\x07\n\t.sect \"\x1b[31m\"\n\t.bss \x1b, 1\n"
    src.write_text(raw)
    r = assemble_file(src)
    assert r.errors == [f"{src}:1: unknown mnemonic 'foo'",
                        f"{src}:2: unexpected character '\\x1b' in expression",
                        f"{src}:4: bad symbol name '\\x1b'"]
    assert all("\x1b" not in e and "\x07" not in e for e in r.errors), r.errors
    lst = tmp_path / "esc.lst"
    assert main([str(src), "-o", str(tmp_path / "o.out"), "--listing", str(lst)]) == 2
    err = capsys.readouterr().err
    assert "\x1b" not in err and "\x07" not in err and "\\x1b" in err
    assert "\tfoo\x1b[2J" in lst.read_text()          # the listing file keeps the source exactly
