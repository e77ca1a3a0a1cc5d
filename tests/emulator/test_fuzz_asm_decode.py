"""Property-based fuzzing of the assembler (emulator.asm.assemble) and the decoder/disassembler
(emulator.decode.decode, emulator.disasm.text).

Assembler inputs: arbitrary text; mutations of the project's real sources (firmware/imu.asm with
its includes, firmware/math.asm, firmware/constants.asm, examples/*.asm, tests/frontend/programs/
*.asm with the defines their tests pass): lines deleted, duplicated, swapped, truncated or
inserted (directives and instructions at and beyond the limits), tokens replaced by huge,
negative, float, register, symbol or string tokens, characters changed.  Properties: assemble
returns an AsmResult whose `errors` is a list of "file:line: message" strings (a line the file
has) and whose image is usable when there are none, never another exception; each example within
the hypothesis deadline and traced memory under MEMORY_LIMIT.

Decoder inputs: any 32-bit word at any address, and random words of each form of emulator.isa
FORMS (its fixed bits under its mask, the other bits random).  Properties: decode never raises
and gives a Decoded, illegal words with a reason; every legal word's text re-assembles with the
project's assembler, at the same address, to the same word.  The one exception is not a text
ambiguity but don't-care bits: a short float immediate with exponent -8 is zero whatever its sign
and fraction bits, prints as 0.0 and assembles to the canonical zero (those bits clear).

Runs are reproducible (derandomize=True, no example database).  The default profile takes a few
seconds; FUZZ_EXAMPLES=20000 (examples per test) selects a long run for manual use.
"""
from __future__ import annotations

import os
import random
import re
import tempfile
import time
import tracemalloc
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings

from hypothesis import strategies as st

from tests.fuzzing import line_op, pick_line

from emulator.asm import AsmResult, assemble
from emulator.decode import Decoded, ShortFloat, decode
from emulator.disasm import text as dis_text
from emulator.isa import FORMS

ROOT = Path(__file__).resolve().parents[2]
MEMORY_LIMIT = 200 << 20                  # traced bytes per example
DEADLINE_MS = 2000                        # per example (imu.asm alone assembles in about 0.2 s)
EXAMPLES = int(os.environ.get("FUZZ_EXAMPLES", "0") or 0)

settings.register_profile(
    "asm-decode-ci", max_examples=100, derandomize=True, database=None,
    deadline=DEADLINE_MS, suppress_health_check=[HealthCheck.too_slow,
                                                 HealthCheck.data_too_large])
settings.register_profile(
    "asm-decode-long", max_examples=max(EXAMPLES, 1), derandomize=True, database=None,
    deadline=DEADLINE_MS, suppress_health_check=list(HealthCheck))
PROFILE = settings.get_profile("asm-decode-long" if EXAMPLES else "asm-decode-ci")
#: the large source (imu.asm) gets fewer examples in the default profile, and no deadline: an
#: example of it took 2.5 s on a shared 2-core machine at load 5 (1.4 s when run again); the
#: memory limit still holds
FEW = settings(PROFILE, max_examples=EXAMPLES or 6, deadline=None)
#: the decoder is fast: more examples
MANY = settings(PROFILE, max_examples=EXAMPLES or 1000)
#: random words per form in the plain sweep
SWEEP_PER_FORM = max(EXAMPLES // 10, 120)


# -- assembler --------------------------------------------------------------------------------

def _include_dir() -> str:
    """firmware/build's board.inc is generated: write the default board's into a temp dir."""
    from firmware.build import board_include
    d = tempfile.mkdtemp(prefix="fuzz-asm-")
    Path(d, "board.inc").write_text(board_include())
    return d


INC = _include_dir()
FRONTEND_DEFINES = {"standin.asm": {"SETTLE": 20, "BAUDDIV": 16},
                    "tick.asm": {"PERIOD": 1000, "NOPS": 10},
                    "imu.asm": {"ESTIMATOR": 0}}      # the paper's (firmware/constants.py ESTIMATORS)
SMALL_SOURCES = sorted([ROOT / "firmware" / "math.asm", ROOT / "firmware" / "constants.asm",
                        *(ROOT / "examples").glob("*.asm"),
                        *(ROOT / "tests" / "frontend" / "programs").glob("*.asm")])
BIG_SOURCE = ROOT / "firmware" / "imu.asm"
TEXTS = {p: p.read_text(encoding="utf-8") for p in [*SMALL_SOURCES, BIG_SOURCE]}
_ERROR = re.compile(r"(.*?):(\d+): \S")


def check_asm(src: str, path: Path) -> AsmResult:
    """The properties, for one source text given the name `path`."""
    name = str(path)
    tracemalloc.start()
    try:
        res = assemble(src, name, include_dirs=[INC], defines=FRONTEND_DEFINES.get(path.name),
                       sections={".text": 0x40, ".bss": 0x809800} if path.name != "constants.asm"
                       else None)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < MEMORY_LIMIT, f"assembling took {peak} bytes"
    assert isinstance(res, AsmResult)
    assert isinstance(res.errors, list)
    lines = len(re.split(r"\r\n?|\n", src))        # lines end at LF, CR LF or CR
    for e in res.errors:
        assert isinstance(e, str)
        m = _ERROR.match(e)
        assert m, e
        if m.group(1) == name:                       # a line of this file (0: the file itself)
            assert 0 <= int(m.group(2)) <= lines, e
        else:                                        # an included file
            assert m.group(1).endswith((".asm", ".inc")) or "/" in m.group(1), e
    if not res.errors:
        assert res.image is not None
        res.image.words()
    else:
        assert res.image is None
    assert isinstance(res.listing, str) and isinstance(res.map, str)
    return res


ASM_LINES = [
    "\t.space 0x7fffffff", "\t.space -1", "\t.align 0x40000000", "\t.align 0", "\t.align 3",
    "\t.word " + "1" * 5000, "\t.word 1<<100000", "\t.word 1<<1024", "\t.word " + "-" * 400 + "1",
    "\t.word " + "(" * 40 + "1" + ")" * 40, "\t.word " + "+".join(["1"] * 400),
    "\t.float 1e400", "\t.float -1e-400", "\t.float nan", "\t.float 1e38, -1e38, 0.0",
    '\t.string "' + "a" * 1000 + '"', "\t.string \"", "\t.byte 256, -129",
    "\t.if 1", "\t.if 0", "\t.elseif 1", "\t.else", "\t.endif", "\t.if x", "\t.if 1/0",
    '\t.asg "x x", x', "\t.asg x, x", '\t.asg ":x:", x', '\t.asg "r0", ar9',
    '\t.include "imu.asm"', '\t.include "math.asm"', '\t.include "/dev/null"',
    '\t.include ""', '\t.copy "nonexistent.asm"', '\t.include "board.inc"', "\t.include",
    "x .set x", "x .set x+1", "y .set $", "z .equ 1.5", "z .set 1", "\t.end", '\t.sect ""',
    '\t.sect "vectors"', "\t.sect", "\t.bss x, 0x7fffffff", '\tx .usect "buf", 0x1000001',
    "\t.text", "\t.data", "label:", "label: label:", "$:", "1abc:", "r0:", ".x:",
    "\tldi " + "(" * 40 + "1" + ")" * 40 + ", r0", "\tldf 1e400, r0", "\tldf 1e-400, r0",
    "\tb $", "\tb $+0x10000", "\tbd 0xffffff", "\trptb $", "\tcall -1", "\tldi *+ar0(256), r0",
    "\tldi *ar8, r0", "\tldi *+ar0(-255), r0", "\tmpyf3 *ar0,*ar1,r0 || addf3 r2,r3,r1",
    "|| stf r0,*ar0", "\tldf *ar0, r0 || ldf *ar1, r1", "||", "\tldi @0x1000000, r0",
    "\tldp 0x7fffffff", "\ttrapu 32", "\tldi 'a', r0", "\tldi '', r0", '\tldi "abc", r0',
    "\t.global", "\t.global x, x", "\t.def 1", "\t.ref $", "\tnop *ar0++(ir0)b", "\tpush st",
    "\tldiu 65536, r0", "\tldi -32769, r0", "\taddi3 r0, r1, r2, r3", "\tlsh 1<<64, r0",
    "\t.word $", "\t.word $$", "\t.word ~0", "\t.word !x", "\tldi 1 % 0, r0", "\tldi 1 / 0, r0",
    "\tiack @", "\tldi @, r0", "\tldi *, r0", "\tldi *+ar0(, r0", "\t\x00", "\t\u202e nop",
]
ASM_TOKENS = ["0", "-1", "1" * 60, "0xFFFFFFFF", "0x100000000", "0b101", "0q7", "1.5", "1e400",
              "r0", "ar7", "ar8", "r28", "st", "dp", "$", "x", "undefined_symbol", "'a'", '"s"',
              "(", ")", ",", "*ar0++", "@0", "||", ";", "*", ":", "1<<1024", "-2147483649"]
_TOKEN = re.compile(r"[A-Za-z_$][\w$]*|0x[0-9A-Fa-f]+|\d+(?:\.\d*)?(?:[eE][-+]?\d+)?")


@st.composite
def mutated_source(draw, text: str) -> str:
    lines = text.split("\n")
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(["delete", "duplicate", "swap", "insert", "token", "char",
                                   "truncate"]))
        lines, i = pick_line(draw, lines)
        line = lines[i]
        if line_op(draw, op, lines, i):
            pass
        elif op == "insert":
            lines.insert(i, draw(st.one_of(st.sampled_from(ASM_LINES),
                                           st.text(max_size=40))))
        elif op == "token" and _TOKEN.search(line):
            spans = list(_TOKEN.finditer(line))
            a, b = spans[draw(st.integers(0, len(spans) - 1))].span()
            lines[i] = line[:a] + draw(st.sampled_from(ASM_TOKENS)) + line[b:]
        elif op == "char":
            j = draw(st.integers(0, len(line)))
            c = draw(st.one_of(st.sampled_from("*+-()@,;:|'\"$.\t \\\r\x00\x0b"),
                               st.characters(max_codepoint=0x10FFFF)))
            lines[i] = line[:j] + c + line[j + draw(st.integers(0, 1)):]
        elif op == "truncate" and lines:
            lines = lines[:i]
    return "\n".join(lines)


@PROFILE
@given(st.text(max_size=400))
def test_asm_arbitrary_text(src):
    check_asm(src, Path("fuzz.asm"))


@PROFILE
@given(st.lists(st.sampled_from(ASM_LINES), max_size=12).map("\n".join))
def test_asm_limit_lines(src):
    check_asm(src + "\n", Path("fuzz.asm"))


@PROFILE
@given(st.data())
def test_asm_small_sources_mutated(data):
    path = data.draw(st.sampled_from(SMALL_SOURCES))
    check_asm(data.draw(mutated_source(TEXTS[path])), path)


@FEW
@given(mutated_source(TEXTS[BIG_SOURCE]))
def test_asm_firmware_mutated(src):
    check_asm(src, BIG_SOURCE)


def test_asm_seeds_assemble():
    for path, src in TEXTS.items():        # the mutation seeds are valid as the fuzzers use them
        assert check_asm(src, path).errors == [], path


# -- decoder and disassembler -----------------------------------------------------------------

def expected_word(d: Decoded) -> int:
    """The word the text must assemble to: the word itself, with a zero short float's don't-care
    bits cleared (exponent -8 is zero whatever the sign and fraction, SPRU031 5.3)."""
    for o in d.ops:
        if isinstance(o, ShortFloat) and o.bits >> 12 == 0x8:
            return d.word & ~0x0FFF
    return d.word


def check_word(word: int, address: int) -> bool:
    """Decode; for a legal word re-assemble its text at `address`.  True if legal."""
    d = decode(word, address)
    assert isinstance(d, Decoded) and d.word == word
    txt = dis_text(d)
    assert isinstance(txt, str)
    if d.illegal is not None:
        assert d.form is None and isinstance(d.illegal, str) and d.illegal
        assert txt.startswith(f".word 0x{word:08x}")
        return False
    assert d.form is not None and word & d.form.mask == d.form.bits
    res = assemble(f"\t{txt}\n", "roundtrip.asm", sections={".text": address})
    assert res.errors == [], (hex(word), hex(address), txt, res.errors)
    got = res.image.words()
    assert list(got) == [address], (hex(word), txt, got)
    assert got[address] == expected_word(d), \
        (f"{word:#010x} at {address:#x}: {txt!r} assembles to {got[address]:#010x}")
    return True


WORD = st.one_of(st.integers(0, 0xFFFFFFFF),
                 st.sampled_from([0, 0xFFFFFFFF, 0x7FFFFFFF, 0x80000000, 0x0C800000, 0x06000000]))
ADDRESS = st.one_of(st.integers(0, 0xFFFFFF), st.sampled_from([0, 1, 2, 3, 0xFFFFFF, 0xFFFFFE,
                                                               0x7FFF, 0x8000, 0x809800]))


@MANY
@given(WORD, ADDRESS)
def test_decode_any_word(word, address):
    check_word(word, address)


@MANY
@given(st.sampled_from(FORMS), st.integers(0, 0xFFFFFFFF), ADDRESS)
def test_decode_form_words(form, fill, address):
    check_word(form.bits | (fill & ~form.mask & 0xFFFFFFFF), address)


def test_decode_sweep_every_form():
    """SWEEP_PER_FORM random words of every form (its fixed bits, the others random)."""
    rng = random.Random(1996)
    never_legal = []
    t0 = time.perf_counter()
    for form in FORMS:
        legal = 0
        for _ in range(SWEEP_PER_FORM):
            word = form.bits | (rng.getrandbits(32) & ~form.mask & 0xFFFFFFFF)
            legal += check_word(word, rng.getrandbits(24))
        if not legal:
            never_legal.append(form.name)
    # every form's random fill is legal often enough to be exercised
    assert never_legal == [], never_legal
    assert time.perf_counter() - t0 < 60


@pytest.mark.parametrize("word", [0x6A00FFFF, 0x6A20FFFD, 0x62FFFFFF, 0x647FFFFF, 0x0760_8123,
                                  0x0760_77FF, 0x0760_F7FF,     # short floats +-255.94
                                  0x0760_8FFF])
def test_decode_edges(word):
    """Branches that wrap the 24-bit address space; short floats of exponent -8 (zero), and the
    largest ones (whose one-digit text, 3e+02, is out of range: the disassembler once raised)."""
    for address in (0, 1, 0xFFFFFF, 0xFFFFFE):
        check_word(word, address)
