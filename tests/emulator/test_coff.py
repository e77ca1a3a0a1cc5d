"""TI COFF reader and writer.

Expected values come from tests/data/coff/expected.tsv (made with the GNU tic4x tools: objdump and
nm of the samples), from reading the sample source by hand, and from header bytes read by hand out
of the hex dumps (each such value says where it is in the file).  Malformed files are made here by
cutting or patching the samples at offsets this test finds itself from the documented layout.
"""
from __future__ import annotations

import re
import shutil
import struct
import subprocess
from pathlib import Path

import pytest

from emulator.coff import coff_bytes, read_coff
from emulator.image import Image, ImageError, Section, Symbol
from emulator.imagefile import load_image, write_coff

DATA = Path(__file__).resolve().parent.parent / "data" / "coff"
SAMPLES = ["sample-coff0.out", "sample-coff1.out", "sample-coff2.out"]
# layout facts used to patch files (SPRAAO8 / binutils include/coff/ti.h)
FILHSZ = {0: 20, 1: 22, 2: 22}
SCNHSZ = {0: 40, 1: 40, 2: 48}
AOUTSZ = 28
SYMESZ = 18


def parse_expected():
    """expected.tsv: a sections block, a symbols block and an entry block, each after a comment."""
    sections, symbols, entry = [], {}, None
    block = None
    for line in (DATA / "expected.tsv").read_text().splitlines():
        if line.startswith("#"):
            low = line.lower()
            block = ("sections" if "section" in low and block is None else
                     "symbols" if "symbol" in low else "entry" if "entry" in low else block)
            continue
        if not line.strip():
            continue
        f = line.split("\t")
        if block == "sections":
            sections.append((f[0], int(f[1], 16), [int(w, 16) for w in f[2].split()]))
        elif block == "symbols":
            symbols[f[0]] = int(f[1], 16)
        elif block == "entry":
            entry = int(f[1], 16)
    return sections, symbols, entry


EXP_SECTIONS, EXP_SYMBOLS, EXP_ENTRY = parse_expected()
# sample.asm: ".global start, table, count"; the other labels are local
GLOBALS = {"start", "table", "count"}


def test_expected_file_parsed():
    assert [s[0] for s in EXP_SECTIONS] == [".vectors", ".text", ".data"]
    assert len(EXP_SYMBOLS) == 7 and EXP_ENTRY == 0x40


@pytest.mark.parametrize("name", SAMPLES)
def test_sample_sections_symbols_entry(name):
    path = DATA / name
    img = load_image(path)
    assert img.source == str(path)
    assert not img.relocatable
    loaded = [(s.name, s.address, s.words) for s in img.sections if not s.bss]
    assert loaded == EXP_SECTIONS
    assert img.entry == EXP_ENTRY
    for sym, value in EXP_SYMBOLS.items():
        got = img.symbols[sym]
        assert got.value == value, sym
        assert got.is_global == (sym in GLOBALS), sym
        # the label lies inside the section it names
        sec = next(s for s in img.sections if s.name == got.section)
        assert sec.address <= value < sec.address + len(sec.words), sym


@pytest.mark.parametrize("name", SAMPLES)
def test_sample_bss_sections_and_linker_symbols(name):
    img = load_image(DATA / name, fmt="coff")
    # Section headers 4 and 5 (COFF2 file: offsets 0xC2 and 0xF2): ".heap" paddr 0x00010007,
    # size 0x4000, scnptr 0, flags 0x80 (STYP_BSS); ".stack" paddr 0x00014007, size 0x1000.
    bss = [(s.name, s.address, len(s.words)) for s in img.sections if s.bss]
    assert bss == [(".heap", 0x10007, 0x4000), (".stack", 0x14007, 0x1000)]
    assert all(w == 0 for s in img.sections if s.bss for w in s.words)
    # linker symbols: __HEAP_SIZE is absolute (scnum 0xFFFF = -1) 0x4000; __etext is the long
    # name at string-table offset 0x4D... value 0x4F in section 2 (.text)
    assert img.symbols["__HEAP_SIZE"] == Symbol("__HEAP_SIZE", 0x4000, None, True)
    assert img.symbols["__etext"] == Symbol("__etext", 0x4F, ".text", True)
    assert img.symbols["___CTOR_LIST__"].value == 0x4B          # name from the string table
    # .file, and the section symbols .text/.data/.vectors, are not labels
    assert not {".file", ".text", ".data", ".vectors"} & set(img.symbols)


def test_three_versions_agree():
    a, b, c = (load_image(DATA / n) for n in SAMPLES)
    for other in (b, c):
        assert other.sections == a.sections
        assert other.symbols == a.symbols
        assert other.entry == a.entry


def test_relocatable_object_loads_unrelocated():
    img = load_image(DATA / "sample.o")
    assert img.relocatable and img.entry is None          # F_EXEC clear, no optional header
    assert [(s.name, s.address, len(s.words), s.bss) for s in img.sections] == [
        (".text", 0, 11, False), (".data", 0, 7, False), (".bss", 0, 0, True),
        (".vectors", 0, 1, False)]
    text = EXP_SECTIONS[1][2]
    # Unrelocated words: every address field holds the offset inside its own section, so
    #   word 0 "ldp table": DP field = (0x0001 >> 16) = 0 instead of (0x10001 >> 16) = 1
    #   words 1, 3, 7 ("@count", "table", "@result"): low 16 bits 0, 1, 6 either way (.data is
    #   linked at 0x10000) -> unchanged;  .vectors "reset: .word start": 0 instead of 0x40.
    obj = {s.name: s.words for s in img.sections}
    assert obj[".text"] == [0x50700000] + text[1:11]
    assert obj[".data"] == EXP_SECTIONS[2][2]
    assert obj[".vectors"] == [0]
    # section-relative label values, counted by hand in sample.asm
    want = {"start": (0, ".text"), "loop": (4, ".text"), "count": (0, ".data"),
            "table": (1, ".data"), "pi": (5, ".data"), "result": (6, ".data"),
            "reset": (0, ".vectors")}
    assert {n: (s.value, s.section) for n, s in img.symbols.items()} == want
    with pytest.raises(ImageError, match="unrelocated"):
        img.words()                                         # every section loads address 0


# -- writer ---------------------------------------------------------------------------------

def hand_image() -> Image:
    return Image(
        sections=[Section(".text", 0x809800, [0x08200000, 0x06000000, 0xFFFFFFFF]),
                  Section(".cinit_long_name", 0x100, [1, 2]),
                  Section(".bss", 0x809900, [0] * 5, bss=True),
                  Section(".empty", 0x200, [])],
        symbols={"main": Symbol("main", 0x809800, ".text", True),
                 "a_very_long_label_name": Symbol("a_very_long_label_name", 0x809802, ".text",
                                                  False),
                 "buf": Symbol("buf", 0x809900, ".bss", True),
                 "MINUS": Symbol("MINUS", -5, None, False),
                 "BIG": Symbol("BIG", 0x80000000 - 1, None, True),
                 "exactly8": Symbol("exactly8", 0x101, ".cinit_long_name", False)},
        entry=0x809800, source="hand-made")


def test_write_read_round_trip(tmp_path):
    img = hand_image()
    out = tmp_path / "x.out"
    write_coff(img, out)
    back = load_image(out)
    assert back.sections == img.sections
    assert back.symbols == img.symbols
    assert list(back.symbols) == list(img.symbols)
    assert back.entry == img.entry and not back.relocatable


def test_round_trip_of_gnu_sample(tmp_path):
    img = load_image(DATA / "sample-coff2.out")
    write_coff(img, tmp_path / "y.out")
    back = load_image(tmp_path / "y.out")
    assert (back.sections, back.symbols, back.entry) == (img.sections, img.symbols, img.entry)


def test_no_entry_means_no_optional_header(tmp_path):
    img = hand_image()
    img.entry = None
    data = coff_bytes(img)
    assert struct.unpack_from("<H", data, 16)[0] == 0
    assert read_coff(data, "mem").entry is None


def test_written_headers_match_gnu_layout():
    """Header fields of our COFF2 output, read here with struct, against the GNU-made sample."""
    img = load_image(DATA / "sample-coff2.out")
    ours, gnu = coff_bytes(img), (DATA / "sample-coff2.out").read_bytes()
    magic, nscns, timdat, _sp, _ns, opthdr, flags, target = struct.unpack_from("<HHIIIHHH", ours)
    assert (magic, nscns, timdat, opthdr, target) == (0x00C2, 5, 0, 28, 0x0093)
    assert flags & 0x0002 and not flags & 0x0010       # F_EXEC; F_VERS clear = C3x for binutils
    amagic, _v, _t, _d, _b, entry, text_start, data_start = struct.unpack_from("<HHIIIIII", ours,
                                                                               22)
    assert (amagic, entry, text_start, data_start) == (0x0108, 0x40, 0x40, 0x10000)  # as GNU's
    assert struct.unpack_from("<HHIIIIII", gnu, 22)[5:] == (0x40, 0x40, 0x10000)
    for i in range(5):
        off = 22 + 28 + 48 * i
        # name, paddr, vaddr, size, flags are the same as GNU's; raw data pointers may differ
        mine = struct.unpack_from("<8s3I", ours, off) + struct.unpack_from("<I", ours, off + 40)
        theirs = struct.unpack_from("<8s3I", gnu, off) + struct.unpack_from("<I", gnu, off + 40)
        assert mine == theirs, i
    # raw data: .text words at its scnptr, little-endian
    scnptr = struct.unpack_from("<I", ours, 22 + 28 + 48 + 20)[0]
    assert ours[scnptr:scnptr + 8] == bytes.fromhex("0100705000002008")


def test_write_is_deterministic(tmp_path):
    write_coff(hand_image(), tmp_path / "a")
    write_coff(hand_image(), tmp_path / "b")
    assert (tmp_path / "a").read_bytes() == (tmp_path / "b").read_bytes()


def test_long_names_use_string_table():
    data = coff_bytes(hand_image())
    off = 22 + 28 + 48                                   # section header 2: .cinit_long_name
    zeroes, stroff = struct.unpack_from("<II", data, off)
    symptr, nsyms = struct.unpack_from("<II", data, 8)
    strtab = symptr + nsyms * SYMESZ
    assert zeroes == 0 and data[strtab + stroff:].split(b"\0")[0] == b".cinit_long_name"
    # an 8-character name is stored in place without a NUL
    assert b"exactly8" + struct.pack("<I", 0x101) in data


@pytest.mark.parametrize("change, message", [
    (lambda im: im.sections.append(Section(".text", 5, [1])), "two sections"),
    (lambda im: im.symbols.update(x=Symbol("x", 1, ".nope", False)), "does not have"),
    (lambda im: im.symbols.update(x=Symbol("x", 1 << 32, None, False)), "32 bits"),
    (lambda im: im.symbols.update(x=Symbol("x", -1, ".text", False)), "32-bit address"),
    (lambda im: im.sections[0].words.append(1 << 32), "32-bit unsigned"),
    (lambda im: setattr(im.sections[0], "address", 0xFFFFFF), "address space"),
    (lambda im: im.symbols.update({"bad\u00e9": Symbol("bad\u00e9", 0, None, False)}), "ASCII"),
    (lambda im: setattr(im, "entry", 1 << 24), "entry point"),
])
def test_writer_rejects_bad_images(change, message):
    img = hand_image()
    change(img)
    with pytest.raises(ImageError, match=message):
        coff_bytes(img)


# -- malformed files --------------------------------------------------------------------------

def sym_offsets(data: bytes, version: int):
    """(offset, name field) of each primary symbol entry, found from the file header."""
    symptr, nsyms = struct.unpack_from("<II", data, 8)
    out, i = [], 0
    while i < nsyms:
        off = symptr + SYMESZ * i
        out.append((off, data[off:off + 8]))
        i += 1 + data[off + 17]
    return out


def patch(data: bytes, offset: int, fmt: str, *values) -> bytes:
    buf = bytearray(data)
    struct.pack_into(fmt, buf, offset, *values)
    return bytes(buf)


def section_header(version: int, n: int) -> int:
    return FILHSZ[version] + AOUTSZ + SCNHSZ[version] * n


def _string_offset_patch(d, v):
    off = next(o for o, name in sym_offsets(d, v) if name[:4] == b"\0\0\0\0")
    return patch(d, off + 4, "<I", 0x7FFF)


def _symtab_cut(d, v):
    return d[:struct.unpack_from("<I", d, 8)[0] + 5]


def _strtab_size(d, v):
    symptr, nsyms = struct.unpack_from("<II", d, 8)
    return patch(d, symptr + SYMESZ * nsyms, "<I", 2)


def _bad_scnum(d, v):
    off = next(o for o, name in sym_offsets(d, v) if name.startswith(b"reset\0"))
    return patch(d, off + 12, "<h", 9)


def _numaux(d, v):
    off = sym_offsets(d, v)[-1][0]
    return patch(d, off + 17, "<B", 3)


MALFORMED = [
    # (name, make(data, version) -> bytes, fmt, words expected in the message)
    ("truncated header", lambda d, v: d[:10], None, "file header"),
    ("only one byte", lambda d, v: d[:1], "coff", "magic"),
    ("wrong magic", lambda d, v: patch(d, 0, "<H", 0x1234), "coff", "magic number"),
    ("big-endian headers", lambda d, v: patch(d, 0, ">H", 0x00C2 if v else 0x93), "coff",
     "big-endian"),
    ("wrong target id", lambda d, v: patch(d, 20, "<H", 0x0099), "coff", "target id"),
    ("optional header size", lambda d, v: patch(d, 16, "<H", 20), None, "optional header size"),
    ("optional header magic", lambda d, v: patch(d, FILHSZ[v], "<H", 0x0801), None,
     "optional header magic"),
    ("truncated section headers", lambda d, v: d[:section_header(v, 1) + 10], None,
     "section header 2"),
    ("section data past EOF", lambda d, v: patch(d, section_header(v, 1) + 20, "<I", len(d) - 8),
     None, "runs past the end of the file"),
    ("section past address space", lambda d, v: patch(d, section_header(v, 2) + 8, "<I", 0xFFFFFE),
     None, "address space"),
    ("truncated symbol table", _symtab_cut, None, "symbol table"),
    ("truncated string table", lambda d, v: d[:-3], None, "string table of 87 bytes"),
    ("string table size below 4", _strtab_size, None, "below 4"),
    ("bad string offset", _string_offset_patch, None, "string table offset 32767"),
    ("bad section number", _bad_scnum, None, "section number 9"),
    ("aux entries past the table", _numaux, None, "auxiliary"),
]


@pytest.mark.parametrize("version", [0, 1, 2])
@pytest.mark.parametrize("case", MALFORMED, ids=[m[0] for m in MALFORMED])
def test_malformed_files(tmp_path, case, version):
    name, make, fmt, words = case
    data = (DATA / SAMPLES[version]).read_bytes()
    if name == "wrong target id" and version == 0:
        pytest.skip("COFF0 has no target id field (its magic is the target id)")
    bad = tmp_path / f"bad{version}.out"
    bad.write_bytes(make(data, version))
    with pytest.raises(ImageError) as ei:
        load_image(bad, fmt=fmt)
    msg = str(ei.value)
    assert str(bad) in msg and words in msg
    assert re.search(r"offset \d+ \(0x[0-9A-F]+\)", msg), msg
    assert ei.value.offset is not None


def test_relocations_past_eof(tmp_path):
    data = (DATA / "sample.o").read_bytes()
    # sample.o (COFF2, no optional header): section header 1 (.text) at 22, s_nreloc at +32
    bad = tmp_path / "bad.o"
    bad.write_bytes(patch(data, 22 + 32, "<I", 1000))
    with pytest.raises(ImageError, match="1000 relocation entries"):
        load_image(bad)


def test_unknown_sections_flags_are_left_out(tmp_path):
    # STYP_DSECT (0x01) on .vectors (COFF2 header 1, flags at +40): dummy, not allocated
    data = (DATA / "sample-coff2.out").read_bytes()
    p = tmp_path / "d.out"
    p.write_bytes(patch(data, section_header(2, 0) + 40, "<I", 0x41))
    img = load_image(p)
    assert ".vectors" not in [s.name for s in img.sections]
    assert "reset" not in img.symbols                  # it was defined in the dummy section


# -- optional differential check with GNU objdump ---------------------------------------------

def test_gnu_objdump_reads_our_file(tmp_path):
    tool = (shutil.which("tic4x-coff-objdump") or shutil.which("tic4x-objdump") or
            shutil.which("tic4x-coff-objdump", path="/opt/tic4x/bin"))   # where a local build goes
    if tool is None:
        pytest.skip("no tic4x objdump on PATH")
    img = load_image(DATA / "sample-coff2.out")
    out = tmp_path / "ours.out"
    write_coff(img, out)
    text = subprocess.run([tool, "-s", str(out)], capture_output=True, text=True,
                          check=True).stdout
    dumped: dict[str, bytes] = {}
    current = None
    for line in text.splitlines():
        m = re.match(r"Contents of section (\S+):", line)
        if m:
            current = m.group(1)
            dumped[current] = b""
            continue
        m = re.match(r"^\s*[0-9a-f]+((?: [0-9a-f]{2,8}){1,4})", line)
        if current and m:
            dumped[current] += bytes.fromhex(m.group(1).replace(" ", ""))
    for name, _addr, words in EXP_SECTIONS:
        assert dumped[name] == struct.pack(f"<{len(words)}I", *words), name
