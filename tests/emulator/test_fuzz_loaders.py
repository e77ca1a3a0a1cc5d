"""Property-based fuzzing of the program-image loaders (emulator.imagefile.load_image with each format).

Inputs: arbitrary bytes; mutations of valid TI COFF files (the GNU samples in tests/data/coff, an
object file, and a program assembled here); mutations of valid Intel HEX text (at the character
level and as well-formed records with correct checksums); and raw binaries with any base.

Properties: load_image returns an Image or raises ImageError, never another exception; traced
memory stays under MEMORY_LIMIT per example; a loaded image can be used (words, extent, image_id)
and written back by each writer (or the writer raises ImageError), and a written COFF / HEX / raw
binary reads back with the same words.

Runs are reproducible (derandomize=True, no example database).  The default profile takes a few
seconds; FUZZ_EXAMPLES=20000 (examples per test) selects a long run for manual use.
"""
from __future__ import annotations

import os
import struct
import tempfile
import tracemalloc
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from emulator.asm import assemble
from emulator.coff import coff_bytes, read_coff
from frontend.golden import image_id
from emulator.ihex import hex_text, read_hex
from emulator.image import FORMATS, Image, ImageError, bin_bytes, read_bin
from emulator.imagefile import load_image

DATA = Path(__file__).resolve().parent.parent / "data" / "coff"
MEMORY_LIMIT = 200 << 20                  # traced bytes per example
#: raw binaries are written only for images spanning fewer words (the file holds every word
#: from the lowest to the highest loaded address; kept small for speed)
BIN_SPAN_LIMIT = 1 << 12
EXAMPLES = int(os.environ.get("FUZZ_EXAMPLES", "0") or 0)

settings.register_profile(
    "loaders-ci", max_examples=120, derandomize=True, database=None, deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.register_profile(
    "loaders-long", max_examples=max(EXAMPLES, 1), derandomize=True, database=None,
    deadline=None, suppress_health_check=list(HealthCheck))
PROFILE = settings.get_profile("loaders-long" if EXAMPLES else "loaders-ci")

PROGRAM = """
        .global start
        .text
start:  ldp table
        ldi @count, r0
        ldi 0, r1
loop:   addi 1, r1
        cmpi r0, r1
        bne loop
        idle
        .data
count:  .word 3
table:  .word 1, 2, 3, 0x7FFFFFFF
        .bss buf, 16
"""


def _seeds() -> list[bytes]:
    out = [(DATA / n).read_bytes() for n in
           ("sample-coff0.out", "sample-coff1.out", "sample-coff2.out", "sample.o")]
    res = assemble(PROGRAM, "fuzz.asm", sections={".text": 0x40, ".data": 0x809800,
                                                  ".bss": 0x809C00})
    assert not res.errors, res.errors
    out.append(coff_bytes(res.image))
    return out


COFF_SEEDS = _seeds()
HEX_SEEDS = [hex_text(read_coff(COFF_SEEDS[2], "s")), hex_text(read_coff(COFF_SEEDS[4], "p"))]
_TEXT = next(s for s in read_coff(COFF_SEEDS[4], "p").sections if s.name == ".text")
BIN_SEED = struct.pack(f"<{len(_TEXT.words)}I", *_TEXT.words)      # the program's code
_TMP = tempfile.mkdtemp(prefix="fuzz-loaders-")


def check_load(data: bytes, fmt: str | None, base: int | None = None) -> None:
    """The properties, for one input file."""
    path = os.path.join(_TMP, "in.img")
    with open(path, "wb") as f:
        f.write(data)
    tracemalloc.start()
    try:
        try:
            img = load_image(path, fmt=fmt, base=base)
        except ImageError:
            return
        finally:
            peak = tracemalloc.get_traced_memory()[1]
        assert peak < MEMORY_LIMIT, f"loading took {peak} bytes"
        assert isinstance(img, Image)
        use(img)
        peak = tracemalloc.get_traced_memory()[1]
        assert peak < MEMORY_LIMIT, f"using the image took {peak} bytes"
    finally:
        tracemalloc.stop()


def use(img: Image) -> None:
    """Consumers of a loaded image: only ImageError may come out, and what a writer writes reads
    back with the same words."""
    for s in img.sections:
        assert 0 <= s.address and s.address + len(s.words) <= 1 << 24
    try:
        words = img.words()
    except ImageError:
        assert img.relocatable                      # only unlinked objects may share addresses
        return
    image_id(img)
    for write, read in ((coff_bytes, read_coff), (lambda i: hex_text(i).encode(), read_hex)):
        try:
            out = write(img)
        except ImageError:
            continue
        back = read(out, "back")
        assert back.words() == words
        assert back.entry == img.entry
    lo, hi = img.extent() if words else (0, -1)
    if words and hi - lo < BIN_SPAN_LIMIT:
        base, raw = bin_bytes(img)
        back = read_bin(raw, "back", base).words()
        assert all(back[a] == w for a, w in words.items())


# -- strategies -----------------------------------------------------------------------------

INTERESTING = [0, 1, 2, 3, 4, 0x7F, 0x80, 0xFF, 0x100, 0xFFFF, 0x10000, 0x7FFFFFFF, 0x80000000,
               0xFFFFFFFF, 0xFFFFFF, 0x1000000, 0xFFFFFE, 18, 22, 28, 40, 48, 0x80, 0x20, 0x40,
               0x93, 0xC2, 0x108]


@st.composite
def mutated(draw, seed: bytes, max_ops: int = 6) -> bytes:
    data = bytearray(seed)
    for _ in range(draw(st.integers(1, max_ops))):
        op = draw(st.sampled_from(["byte", "field16", "field32", "truncate", "insert",
                                   "delete", "copy"]))
        n = len(data)
        pos = draw(st.integers(0, max(n - 1, 0)))
        if op == "byte" and n:
            data[pos] = draw(st.integers(0, 255))
        elif op == "field16" and pos + 2 <= n:
            struct.pack_into("<H", data, pos, draw(st.sampled_from(INTERESTING)) & 0xFFFF)
        elif op == "field32" and pos + 4 <= n:
            v = draw(st.one_of(st.sampled_from(INTERESTING), st.integers(0, 0xFFFFFFFF)))
            struct.pack_into("<I", data, pos, v)
        elif op == "truncate":
            del data[pos:]
        elif op == "insert":
            data[pos:pos] = draw(st.binary(max_size=64))
        elif op == "delete":
            del data[pos:pos + draw(st.integers(1, 64))]
        elif op == "copy" and n:
            src = draw(st.integers(0, n - 1))
            data[pos:pos] = data[src:src + draw(st.integers(1, 64))]
    return bytes(data)


def _record(rtype: int, address: int, payload: bytes) -> str:
    body = bytes([len(payload), (address >> 8) & 0xFF, address & 0xFF, rtype]) + payload
    return ":" + (body + bytes([(-sum(body)) & 0xFF])).hex().upper()


RECORDS = st.builds(
    _record, st.integers(0, 7), st.one_of(st.sampled_from([0, 1, 2, 3, 0xFFFC, 0xFFFF]),
                                          st.integers(0, 0xFFFF)),
    st.one_of(st.binary(max_size=20), st.sampled_from([b"\x00\x00", b"\xFF\xFF", b"\x03\xFF",
                                                       b"\x00\x00\x00\x40",
                                                       b"\x00\xFF\xFF\xFF", b"\xFF" * 4])))


@st.composite
def mutated_hex(draw) -> bytes:
    lines = draw(st.sampled_from(HEX_SEEDS)).splitlines()
    for _ in range(draw(st.integers(1, 5))):
        op = draw(st.sampled_from(["char", "record", "delete", "duplicate", "swap", "crlf"]))
        i = draw(st.integers(0, max(len(lines) - 1, 0)))
        if op == "char" and lines:
            line = lines[i]
            j = draw(st.integers(0, max(len(line) - 1, 0)))
            c = draw(st.one_of(st.sampled_from("0123456789ABCDEFabcdef: \t\r"),
                               st.characters(max_codepoint=0x2FF)))
            lines[i] = line[:j] + c + line[j + 1:]
        elif op == "record":
            lines.insert(i, draw(RECORDS))
        elif op == "delete" and lines:
            del lines[i]
        elif op == "duplicate" and lines:
            lines.insert(i, lines[i])
        elif op == "swap" and len(lines) > 1:
            k = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[k] = lines[k], lines[i]
        elif op == "crlf" and lines:
            lines[i] += "\r"
    return ("\n".join(lines) + "\n").encode("utf-8")


# -- the tests --------------------------------------------------------------------------------

FMTS = st.sampled_from((None, *FORMATS))
BASES = st.one_of(st.none(), st.integers(0, 0xFFFFFF), st.sampled_from([-1, 1 << 24, True, 2**64]))


@PROFILE
@given(data=st.binary(max_size=4096), fmt=FMTS)
def test_arbitrary_bytes(data, fmt):
    check_load(data, fmt)


@PROFILE
@given(data=st.sampled_from(COFF_SEEDS).flatmap(mutated), fmt=st.sampled_from((None, "coff")))
def test_mutated_coff(data, fmt):
    check_load(data, fmt)


@PROFILE
@given(data=mutated_hex(), fmt=st.sampled_from((None, "hex")))
def test_mutated_hex(data, fmt):
    check_load(data, fmt)


@PROFILE
@given(data=mutated(BIN_SEED, 3), base=BASES)
def test_raw_binary(data, base):
    check_load(data, "bin", base)


@pytest.mark.parametrize("seed", range(len(COFF_SEEDS)))
def test_seeds_are_valid(seed):
    """The unmutated seeds load and satisfy the properties (so mutations start from valid)."""
    check_load(COFF_SEEDS[seed], None)
    assert isinstance(read_coff(COFF_SEEDS[seed], "s"), Image)
    for text in HEX_SEEDS:
        assert read_hex(text.encode(), "h").words()
