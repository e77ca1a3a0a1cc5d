"""The Image model, format detection in load_image, and raw binary I/O."""
from __future__ import annotations

import struct
from pathlib import Path

import pytest

from emulator.image import Image, ImageError, Section, Symbol, write_bin
from emulator.imagefile import detect_format, load_image, write_coff, write_hex

DATA = Path(__file__).resolve().parent.parent / "data" / "coff"


def small() -> Image:
    return Image([Section(".text", 0x10, [1, 2, 3]), Section(".bss", 0x20, [0, 0], bss=True),
                  Section(".data", 0x30, [0xDEADBEEF]), Section(".none", 0x5, [])],
                 {"main": Symbol("main", 0x10, ".text", True),
                  "loop": Symbol("loop", 0x11, ".text", False),
                  "_main": Symbol("_main", 0x11, ".text", False),
                  "K": Symbol("K", 0x12, None, True)},
                 0x10, "small")


def test_words_skip_bss_and_empty():
    assert small().words() == {0x10: 1, 0x11: 2, 0x12: 3, 0x30: 0xDEADBEEF}


def test_extent():
    assert small().extent() == (0x10, 0x30)
    with pytest.raises(ImageError, match="no loaded words"):
        Image([Section(".bss", 0, [0], bss=True)], {}, None, "e").extent()


def test_overlapping_sections_are_an_error():
    img = Image([Section(".a", 0, [1, 2]), Section(".b", 1, [3])], {}, None, "ov")
    with pytest.raises(ImageError, match=r"ov: sections \.a and \.b both load word address "
                                         r"0x000001"):
        img.words()


def test_symbol_at():
    img = small()
    assert img.symbol_at(0x10) == "main"
    assert img.symbol_at(0x11) == "loop"        # both local: fewer leading underscores wins
    assert img.symbol_at(0x12) is None          # K is absolute: a constant, not a label
    assert img.symbol_at(0x13) is None
    img.symbols["g"] = Symbol("g", 0x11, ".text", True)
    assert img.symbol_at(0x11) == "g"           # index rebuilt; a global label wins


def test_symbol_at_on_gnu_sample():
    img = load_image(DATA / "sample-coff1.out")
    assert img.symbol_at(0x40) == "start"       # not the linker's __text at the same address
    assert img.symbol_at(0x44) == "loop"
    assert img.symbol_at(0x10001) == "table"
    assert img.symbol_at(0x4000) is None        # __HEAP_SIZE = 0x4000 is absolute


# -- load_image and detection --------------------------------------------------------------

def test_detection(tmp_path):
    assert detect_format((DATA / "sample-coff0.out").read_bytes()) == "coff"
    assert detect_format((DATA / "sample.o").read_bytes()) == "coff"
    assert detect_format(b":00000001FF\r\n") == "hex"
    assert detect_format(b":\x01\x02\x03") == "bin"          # ':' but not a HEX line
    assert detect_format(b"\x01\x00\x70\x50") == "bin"


def test_load_each_format_by_detection(tmp_path):
    img = small()
    write_coff(img, tmp_path / "a.out")
    write_hex(img, tmp_path / "a.hex")
    base = write_bin(img, tmp_path / "a.bin")
    assert base == 0x10
    for name in ("a.out", "a.hex"):
        got = load_image(tmp_path / name)
        assert got.words() == img.words() and got.entry == 0x10, name
    got = load_image(tmp_path / "a.bin", base=base)
    assert got.words() == {**{a: 0 for a in range(0x10, 0x31)}, **img.words()}


def test_format_arguments(tmp_path):
    write_coff(small(), tmp_path / "a.out")
    with pytest.raises(ImageError, match="unknown image format 'elf'"):
        load_image(tmp_path / "a.out", fmt="elf")
    with pytest.raises(ImageError, match="base address applies only to raw binary"):
        load_image(tmp_path / "a.out", base=0x100)
    # a forced format wins over detection
    with pytest.raises(ImageError, match=r"a\.out:1: "):
        load_image(tmp_path / "a.out", fmt="hex")
    with pytest.raises(ImageError, match="not a multiple of 4"):     # 334 bytes
        load_image(tmp_path / "a.out", fmt="bin")


def test_missing_file(tmp_path):
    with pytest.raises(ImageError, match=r"nothing\.out: cannot read file"):
        load_image(tmp_path / "nothing.out")


# -- raw binary ---------------------------------------------------------------------------

def test_write_bin_layout(tmp_path):
    p = tmp_path / "x.bin"
    assert write_bin(small(), p) == 0x10
    data = p.read_bytes()
    assert len(data) == 4 * (0x30 - 0x10 + 1)             # gaps and the bss range zero-filled
    assert data[:12] == bytes.fromhex("01000000 02000000 03000000")
    assert data[-4:] == bytes.fromhex("EFBEADDE")         # little-endian 0xDEADBEEF
    assert data[12:-4] == bytes(len(data) - 16)


def test_bin_default_base_is_zero(tmp_path):
    p = tmp_path / "x.bin"
    p.write_bytes(struct.pack("<2I", 0x0C800000, 0x06000000))
    img = load_image(p)
    assert [(s.name, s.address, s.words) for s in img.sections] == [
        (".bin", 0, [0x0C800000, 0x06000000])]
    assert img.entry is None and img.symbols == {}


def test_bin_round_trip_of_sample(tmp_path):
    img = load_image(DATA / "sample-coff2.out")
    p = tmp_path / "s.bin"
    base = write_bin(img, p)
    back = load_image(p, fmt="bin", base=base)
    words = back.words()
    assert base == 0 and len(words) == 0x10007            # 0 .. last .data word 0x10006
    assert all(words[a] == w for a, w in img.words().items())
    assert sum(1 for w in words.values() if w) == sum(1 for w in img.words().values() if w)


@pytest.mark.parametrize("content, base, message", [
    (b"", None, "empty file"),
    (b"\x01\x02\x03\x04\x05", None, "offset 4 (0x4): raw binary length 5 is not a multiple of 4"),
    (b"\0" * 8, 0xFFFFFF, "run past the 24-bit"),
    (b"\0" * 4, -1, "non-negative"),
])
def test_bin_errors(tmp_path, content, base, message):
    p = tmp_path / "bad.bin"
    p.write_bytes(content)
    with pytest.raises(ImageError) as ei:
        load_image(p, fmt="bin", base=base)
    assert str(ei.value).startswith(str(p)) and message in str(ei.value)


def test_write_errors(tmp_path):
    with pytest.raises(ImageError, match="no loaded words"):
        write_bin(Image([], {}, None, "e"), tmp_path / "e.bin")
    with pytest.raises(ImageError, match="cannot write file"):
        write_bin(small(), tmp_path / "no" / "such" / "dir.bin")
    bad = small()
    bad.sections[0].words[1] = -1
    with pytest.raises(ImageError, match="word 1 = -1 is not a 32-bit unsigned value"):
        write_bin(bad, tmp_path / "b.bin")


def test_replacing_writes_in_place_with_the_mode_asked(tmp_path):
    import os
    from emulator.files import replacing
    out = tmp_path / "f.bin"
    out.write_bytes(b"old")
    with replacing(out, 0o640) as f:
        f.write(b"new")
    assert out.read_bytes() == b"new"
    assert out.stat().st_mode & 0o777 == 0o640
    assert os.listdir(tmp_path) == ["f.bin"]


def test_replacing_failed_body_keeps_the_old_file(tmp_path):
    from emulator.files import replacing
    out = tmp_path / "f.bin"
    out.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        with replacing(out) as f:
            f.write(b"half")
            raise RuntimeError("stop")
    assert out.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["f.bin"]


@pytest.mark.parametrize("where", ["open", "fdopen", "chmod", "replace"])
def test_interrupt_while_replacing_leaves_no_temporary_file(tmp_path, monkeypatch, where):
    """Ctrl-C comes between any two bytecodes: here just after each step that touches the
    temporary file (its creation, its opening, its mode, its rename); whatever the step did,
    no temporary file is left and the destination is the old file or the new one whole."""
    from emulator.image import write_file_bytes
    from tests.interrupts import ctrl_c_after
    out = tmp_path / "f.bin"
    out.write_bytes(b"old")
    ctrl_c_after(monkeypatch, where)
    with pytest.raises(KeyboardInterrupt):
        write_file_bytes(out, b"new")
    monkeypatch.undo()
    assert [p.name for p in tmp_path.iterdir()] == ["f.bin"]
    assert out.read_bytes() == (b"new" if where == "replace" else b"old")
