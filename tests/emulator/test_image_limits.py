"""Limits of the program-image loaders: uninitialised sections cost no memory, overlapping loaded
sections and an entry point outside the loaded words are rejected, and a file is read only up to
the largest legal image (an endless device such as /dev/zero stops there).

Files are made here from the documented layouts (SPRAAO8 / binutils include/coff/ti.h: COFF2 file
header 22 bytes, optional header 28 bytes, section header 48 bytes) or by patching the GNU samples
in tests/data/coff at offsets found from that layout.  Memory is measured with tracemalloc."""
from __future__ import annotations

import os
import struct
import time
import tracemalloc
from pathlib import Path

import pytest

from emulator import image as image_mod
from emulator.asm import assemble
from emulator.bus import ADDRESS_MASK
from emulator.coff import coff_bytes, read_coff
from frontend.golden import image_id
from emulator.ihex import hex_text, read_hex
from emulator.image import MAX_BINARY_FILE_BYTES, MAX_HEX_FILE_BYTES, Image, ImageError, Section, ZeroWords, bin_bytes, check_loaded
from emulator.imagefile import load_image

DATA = Path(__file__).resolve().parent.parent / "data" / "coff"
SAMPLE = DATA / "sample-coff2.out"
SPACE = ADDRESS_MASK + 1                 # 2^24 words
MB = 1 << 20
# COFF2 layout (SPRAAO8; binutils include/coff/ti.h)
FILHSZ, AOUTSZ, SCNHSZ = 22, 28, 48
STYP_BSS = 0x80
F_EXEC_LENDIAN = 0x0103                  # F_RELFLG | F_EXEC | F_LENDIAN


def bss_coff(n: int, size: int = SPACE, flags: int = F_EXEC_LENDIAN) -> bytes:
    """A COFF2 file of `n` STYP_BSS sections of `size` words each, all at address 0."""
    out = struct.pack("<HHIIIHHH", 0x00C2, n, 0, 0, 0, 0, flags, 0x0093)
    for i in range(n):
        out += f".b{i}".encode().ljust(8, b"\0")
        # paddr, vaddr, size, scnptr, relptr, lnnoptr, nreloc, nlnno, flags, reserved, page
        out += struct.pack("<6IIIIHH", 0, 0, size, 0, 0, 0, 0, 0, STYP_BSS, 0, 0)
    return out


def peak_bytes(fn):
    """(result or exception, peak traced bytes) of fn()."""
    tracemalloc.start()
    try:
        try:
            result = fn()
        except Exception as e:                       # noqa: BLE001 - returned to the caller
            result = e
        return result, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


# -- uninitialised sections are sparse --------------------------------------------------------

def test_the_file_sizes_of_the_report():
    assert len(bss_coff(8)) == FILHSZ + 8 * SCNHSZ == 406
    assert len(bss_coff(1000)) == 48022                    # the "48 KB" file


@pytest.mark.parametrize("n", [8, 1000])
def test_full_space_bss_sections_cost_no_memory(n, tmp_path):
    path = tmp_path / "bss.out"
    path.write_bytes(bss_coff(n))
    img, peak = peak_bytes(lambda: load_image(path))
    assert isinstance(img, Image), img
    # before: a [0] * 2^24 list per section, 128 MiB each (1 GiB for 8; MemoryError for 1000)
    assert peak < 2 * MB + n * 2000, peak
    assert [(s.name, s.address, len(s.words), s.bss) for s in img.sections] == \
        [(f".b{i}", 0, SPACE, True) for i in range(n)]
    assert all(isinstance(s.words, ZeroWords) for s in img.sections)
    assert img.loaded_sections() == [] and img.words() == {}


def test_zero_words_behave_like_a_list_of_zeros():
    z = ZeroWords(5)
    assert len(z) == 5 and list(z) == [0] * 5 and z == [0] * 5 and z == (0,) * 5
    assert z != [0] * 4 and z != [0, 0, 0, 0, 1] and z == ZeroWords(5) and z != ZeroWords(6)
    assert z[0] == z[-1] == 0 and z[1:3] == [0, 0] and 0 in z and 1 not in z
    with pytest.raises(IndexError):
        z[5]
    with pytest.raises(IndexError):
        z[-6]
    z[2] = 7
    assert list(z) == [0, 0, 7, 0, 0] and z[2] == 7 and z[-3] == 7 and 7 in z
    assert z != ZeroWords(5) and repr(z) == "ZeroWords(5, written={2: 7})"
    assert repr(ZeroWords(3)) == "ZeroWords(3)"
    with pytest.raises(ValueError, match="non-negative"):
        ZeroWords(-1)


def test_a_written_word_costs_only_itself():
    z, peak = peak_bytes(lambda: ZeroWords(SPACE))
    z[SPACE - 1] = 0xDEADBEEF
    assert z[SPACE - 1] == 0xDEADBEEF and z[0] == 0 and peak < 10_000


def huge_bss_image() -> Image:
    return Image([Section(".text", 0x40, [0x0C800000, 0x06000000]),
                  Section(".bss", 0x809800, ZeroWords(SPACE - 0x809800), bss=True)],
                 {}, 0x40, "huge")


def test_writers_and_runners_take_a_huge_bss_without_memory():
    from emulator.run import build_bare, load_into
    bus, _sched, _cpu = build_bare()
    img = huge_bss_image()
    for fn in (lambda: coff_bytes(img), lambda: hex_text(img), lambda: bin_bytes(img),
               lambda: image_id(img), lambda: load_into(bus, img),
               lambda: read_coff(coff_bytes(img), "back")):
        got, peak = peak_bytes(fn)
        assert not isinstance(got, Exception), got
        assert peak < 1 * MB, (fn, peak)
    back = read_coff(coff_bytes(img), "back")
    assert back.sections == img.sections                   # ZeroWords compare by size


def test_board_load_skips_a_huge_bss():
    from peripherals.board import Board
    board = Board(Path(__file__).parents[2] / "peripherals" / "boards" / "imu1996.toml",
                  timing=False)
    img = huge_bss_image()
    got, peak = peak_bytes(lambda: board.load(img))
    assert got is None and peak < 1 * MB


def test_assembler_bss_is_sparse():
    res, peak = peak_bytes(lambda: assemble("\t.bss buf, 0x800000\n\t.text\nstart: nop\n",
                                            "b.asm", sections={".bss": 0x800000, ".text": 0x40}))
    assert not isinstance(res, Exception) and not res.errors, res
    bss = next(s for s in res.image.sections if s.name == ".bss")
    assert bss.bss and isinstance(bss.words, ZeroWords) and len(bss.words) == 0x800000
    assert peak < 16 * MB, peak


# -- golden.image_id: unchanged, bss not hashed ---------------------------------------------

def reference_image_id(image) -> str:
    """image_id as it was defined: sha256 over each loaded (not bss, not empty) section in
    address order, its address as 4 little-endian bytes then its words."""
    import hashlib
    h = hashlib.sha256()
    for s in sorted((s for s in image.sections if not s.bss and len(s.words)),
                    key=lambda s: s.address):
        h.update(s.address.to_bytes(4, "little"))
        h.update(b"".join(w.to_bytes(4, "little") for w in s.words))
    return h.hexdigest()


def test_image_id_is_unchanged():
    # value computed before uninitialised sections became sparse
    want = "6cdfb1e5af58cc3264c8aaae9077593437e77a08ef68aad0875949f0d7a43148"
    for name in ("sample-coff0.out", "sample-coff1.out", "sample-coff2.out"):
        img = load_image(DATA / name)
        assert image_id(img) == reference_image_id(img) == want, name
    from firmware.build import build
    fw = load_image(build())
    assert image_id(fw) == reference_image_id(fw)


def test_image_id_ignores_bss_of_any_size():
    img = huge_bss_image()
    small = Image([img.sections[0], Section(".bss", 0x809800, [0] * 4, bss=True)], {}, 0x40, "s")
    assert image_id(img) == image_id(small) == reference_image_id(small)


# -- overlapping sections and the entry point -----------------------------------------------

def patched(tmp_path, changes) -> str:
    data = bytearray(SAMPLE.read_bytes())
    for offset, value in changes:
        struct.pack_into("<I", data, offset, value)
    path = tmp_path / "patched.out"
    path.write_bytes(bytes(data))
    return str(path)


# sample-coff2.out section headers, in file order (checked in the test below)
HDR = {n: FILHSZ + AOUTSZ + i * SCNHSZ for i, n in
       enumerate((".vectors", ".text", ".data", ".heap", ".stack"))}
ENTRY_FIELD = FILHSZ + 16                # optional header: magic, vstamp, 3 sizes, then entry


def test_sample_layout_as_assumed():
    data = SAMPLE.read_bytes()
    for name, off in HDR.items():
        assert data[off:off + 8].rstrip(b"\0").decode() == name
    assert struct.unpack_from("<I", data, ENTRY_FIELD)[0] == 0x40
    assert struct.unpack_from("<II", data, HDR[".text"] + 8) == (0x40, 0x40)    # paddr, vaddr


def test_overlapping_loaded_sections_are_rejected_at_load(tmp_path, capsys):
    # .data (7 words) moved to 0x48: it shares 0x48..0x4E with .text (0x40..0x4E)
    path = patched(tmp_path, [(HDR[".data"] + 8, 0x48), (HDR[".data"] + 12, 0x48)])
    d, t = HDR[".data"], HDR[".text"]
    want = (f"{path}: offset {d} (0x{d:X}): section .data (header at offset {d}) overlaps "
            f"section .text (header at offset {t}) at word addresses 0x000048-0x00004E: two "
            f"loaded sections cannot share memory")
    for fmt in (None, "coff"):
        with pytest.raises(ImageError) as e:
            load_image(path, fmt=fmt)
        assert str(e.value) == want
    from emulator.run import main
    assert main(["--bare", path, "--json"]) == 2
    assert capsys.readouterr().err == f"error: {want}\n"


def test_overlap_check_runs_before_raw_data_is_unpacked(tmp_path):
    # 3000 headers (absolute file) all pointing at one 4 MiB block of raw data at address 0:
    # before, 3000 copies of a 2^20-word list were built (about 25 GB) before any check
    n, size = 3000, 1 << 20
    raw_at = FILHSZ + n * SCNHSZ
    out = bytearray(struct.pack("<HHIIIHHH", 0x00C2, n, 0, 0, 0, 0, F_EXEC_LENDIAN, 0x0093))
    for i in range(n):
        out += f"s{i}".encode().ljust(8, b"\0")
        out += struct.pack("<6IIIIHH", 0, 0, size, raw_at, 0, 0, 0, 0, 0x20, 0, 0)
    out += bytes(4 * size)
    err, peak = peak_bytes(lambda: read_coff(bytes(out), "many"))
    assert isinstance(err, ImageError) and "section s1 (header at offset 70) overlaps section s0 " \
        "(header at offset 22) at word addresses 0x000000-0x0FFFFF" in str(err)
    assert peak < 64 * MB, peak
    # the same as an object file (no F_EXEC, sections unplaced): limited to 2^24 words in all
    struct.pack_into("<H", out, 18, 0x0100)
    err, peak = peak_bytes(lambda: read_coff(bytes(out), "obj"))
    assert str(err) == (f"obj: offset 22 (0x16): the sections of this object file hold "
                        f"{n * size} words in all, more than the {SPACE} of the 24-bit C3x "
                        f"address space they would be linked into")
    assert peak < 64 * MB, peak


def test_bss_may_overlap_and_object_files_still_load(tmp_path):
    # .heap (bss) moved over .text: it loads nothing, so nothing is rejected
    img = load_image(patched(tmp_path, [(HDR[".heap"] + 8, 0x40)]))
    assert img.words() == load_image(SAMPLE).words()
    obj = load_image(DATA / "sample.o")                 # every section at 0, unrelocated
    assert obj.relocatable and len(obj.loaded_sections()) == 3


def test_entry_outside_every_loaded_section_is_rejected(tmp_path):
    loaded = ".vectors 0x000000-0x000000, .text 0x000040-0x00004E, .data 0x010000-0x010006"
    for entry in (0x4F, 0x10007, 0x3F):                 # past .text, in .heap (bss), a gap
        path = patched(tmp_path, [(ENTRY_FIELD, entry)])
        with pytest.raises(ImageError) as e:
            load_image(path)
        assert str(e.value) == (f"{path}: offset {ENTRY_FIELD} (0x{ENTRY_FIELD:X}): entry point "
                                f"0x{entry:06X} is outside every loaded section (loaded: "
                                f"{loaded})")
    for entry in (0, 0x4E, 0x10006):                    # first and last words of sections
        assert load_image(patched(tmp_path, [(ENTRY_FIELD, entry)])).entry == entry


def test_hex_entry_outside_the_data_is_rejected():
    img = Image([Section(".t", 0x10, [1, 2])], {}, 0x12, "w")
    text = hex_text(img)                                 # data, start address (line 2), EOF
    assert text.splitlines()[1].startswith(":04000005")
    with pytest.raises(ImageError) as e:
        read_hex(text.encode(), "m.hex")
    assert str(e.value) == ("m.hex:2: entry point 0x000012 is outside every loaded section "
                            "(loaded: .hex0 0x000010-0x000011)")
    img.entry = 0x11
    assert read_hex(hex_text(img).encode(), "m.hex").entry == 0x11


def test_check_loaded_on_a_hand_made_image():
    img = Image([Section(".a", 0, [1, 2]), Section(".b", 1, [3])], {}, None, "ov")
    with pytest.raises(ImageError) as e:
        check_loaded(img)
    assert str(e.value) == ("ov: section .b overlaps section .a at word addresses "
                            "0x000001-0x000001: two loaded sections cannot share memory")
    # a section inside a longer earlier one: the range is the shared words
    img = Image([Section(".a", 0, [0] * 10), Section(".b", 12, [1]), Section(".c", 3, [3, 4])],
                {}, None, "in")
    with pytest.raises(ImageError, match="section .c overlaps section .a at word addresses "
                                         "0x000003-0x000004"):
        check_loaded(img)
    img = Image([Section(".a", 0, [0] * 10), Section(".c", 3, [3, 4]), Section(".b", 5, [1])],
                {}, None, "in")
    with pytest.raises(ImageError, match=r"section .c overlaps section .a at word addresses "
                                         r"0x000003-0x000004"):
        check_loaded(img)
    check_loaded(Image([Section(".a", 0, [1]), Section(".b", 1, [2])], {}, 1, "ok"))


def test_existing_images_keep_loading():
    from firmware.build import build
    fw = load_image(build())
    assert fw.entry is not None and any(s.address <= fw.entry < s.address + len(s.words)
                                        for s in fw.loaded_sections())
    for name in ("sample-coff0.out", "sample-coff1.out", "sample-coff2.out"):
        assert load_image(DATA / name).entry == 0x40


# -- bounded reads --------------------------------------------------------------------------

def test_read_limits_are_the_largest_legal_image():
    assert MAX_BINARY_FILE_BYTES == 4 * (ADDRESS_MASK + 1) + 16 * MB == 80 * MB
    assert MAX_HEX_FILE_BYTES == 3 * 4 * (ADDRESS_MASK + 1) + 16 * MB == 208 * MB


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
@pytest.mark.parametrize("fmt,limit", [(None, MAX_BINARY_FILE_BYTES),
                                       ("coff", MAX_BINARY_FILE_BYTES),
                                       ("bin", MAX_BINARY_FILE_BYTES),
                                       ("hex", MAX_HEX_FILE_BYTES)])
def test_an_endless_file_stops_at_the_limit(fmt, limit):
    t0 = time.perf_counter()
    err, peak = peak_bytes(lambda: load_image("/dev/zero", fmt=fmt))
    took = time.perf_counter() - t0
    assert isinstance(err, ImageError), err
    assert str(err) == f"/dev/zero: larger than {limit} bytes: not an image"
    # before: read until MemoryError (several GB)
    assert peak < limit * 1.25 + 4 * MB, peak
    assert took < 20, took


def test_a_large_regular_file_is_refused_unread(tmp_path):
    path = tmp_path / "big.bin"
    with open(path, "wb") as f:
        f.truncate(MAX_HEX_FILE_BYTES + 1)               # sparse: no disk used
    for fmt, limit in ((None, MAX_HEX_FILE_BYTES), ("bin", MAX_BINARY_FILE_BYTES),
                       ("hex", MAX_HEX_FILE_BYTES)):
        err, peak = peak_bytes(lambda: load_image(path, fmt=fmt))
        assert str(err) == f"{path}: larger than {limit} bytes: not an image"
        assert peak < 1 * MB, peak


def test_hex_text_may_be_longer_than_a_binary(tmp_path, monkeypatch):
    monkeypatch.setattr(image_mod, "MAX_BINARY_FILE_BYTES", 100)
    monkeypatch.setattr(image_mod, "MAX_HEX_FILE_BYTES", 300)
    text = hex_text(Image([Section(".t", 0, list(range(40)))], {}, None, "w"))
    assert 100 < len(text) < 600
    p = tmp_path / "a.hex"
    p.write_text("\n".join(text.splitlines()[:5]) + "\n:00000001FF\n")   # 5 records, EOF
    assert 100 < p.stat().st_size <= 300
    assert len(load_image(p).words()) == 20 and len(load_image(p, fmt="hex").words()) == 20
    with pytest.raises(ImageError, match=r"larger than 100 bytes: not an image"):
        load_image(p, fmt="bin")
    p.write_text(text)
    with pytest.raises(ImageError, match=r"larger than 300 bytes: not an image"):
        load_image(p)
    p.write_bytes(bytes(200))                            # not HEX: the binary limit
    with pytest.raises(ImageError, match=r"larger than 100 bytes: not an image"):
        load_image(p)
