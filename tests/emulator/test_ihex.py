"""Intel HEX with the word convention of emulator.ihex (word W = 4 bytes LSB first at byte 4*W).

Record texts below are worked out by hand from the Intel HEX specification: a record is
':' count(1) address(2, big-endian) type(1) data checksum, and the checksum is the two's
complement of the sum of all the other bytes.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from emulator.ihex import hex_text, read_hex
from emulator.image import Image, ImageError, Section
from emulator.imagefile import load_image, write_hex

DATA = Path(__file__).resolve().parent.parent / "data" / "coff"


def test_hand_computed_records():
    img = Image([Section(".a", 0, [0x12345678]), Section(".b", 0x3FFF, [1, 2, 3])], {}, 0x40, "t")
    assert hex_text(img).splitlines() == [
        # 04 00 00 00 | 78 56 34 12: sum 0x118 -> checksum 0x100 - 0x18 = 0xE8
        ":0400000078563412E8",
        # word 0x3FFF = byte 0xFFFC: 04 FF FC 00 01 00 00 00: sum 0x200 -> 0x00; the record
        # stops at the 64 KiB boundary
        ":04FFFC000100000000",
        # upper byte address 0x0001 (byte 0x10000 = word 0x4000): 02 00 00 04 00 01 -> 0xF9
        ":020000040001F9",
        # 08 00 00 00 02 00 00 00 03 00 00 00: sum 0x0D -> 0xF3
        ":080000000200000003000000F3",
        # entry word address 0x40: 04 00 00 05 00 00 00 40: sum 0x49 -> 0xB7
        ":0400000500000040B7",
        ":00000001FF",
    ]


def test_records_hold_at_most_four_words():
    img = Image([Section(".a", 0, list(range(9)))], {}, None, "t")
    lines = hex_text(img).splitlines()
    assert [ln[1:3] for ln in lines] == ["10", "10", "04", "00"]      # 16, 16, 4 bytes, EOF
    assert lines[1][3:7] == "0010"                                    # word 4 = byte 0x10


def test_round_trip_sample(tmp_path):
    img = load_image(DATA / "sample-coff2.out")
    out = tmp_path / "s.hex"
    write_hex(img, out)
    back = load_image(out)                                  # detected by the leading ':'
    assert back.words() == img.words()
    assert back.entry == 0x40
    # contiguous runs become sections: .vectors (0), .text (0x40..0x4E), .data (0x10000..)
    assert [(s.name, s.address, len(s.words)) for s in back.sections] == [
        (".hex0", 0, 1), (".hex1", 0x40, 15), (".hex2", 0x10000, 7)]
    assert back.symbols == {}


def test_round_trip_high_addresses(tmp_path):
    words = [(i * 0x9E3779B9) & 0xFFFFFFFF for i in range(40)]
    img = Image([Section("ram0", 0x809800, words), Section("top", 0xFFFFFC, [7, 8, 9, 10])], {},
                None, "t")
    out = tmp_path / "h.hex"
    write_hex(img, out)
    back = load_image(out, fmt="hex")
    assert back.words() == img.words() and back.entry is None
    # word 0x809800 = byte 0x2026000: upper 16 bits 0x0202; 02+04+02+02 = 0x0A -> 0xF6
    assert ":020000040202F6" in out.read_text().splitlines()


def test_crlf_and_blank_lines_accepted():
    text = b"\r\n:0400000078563412E8\r\n\r\n:00000001FF\r\n\r\n"
    assert read_hex(text, "m").words() == {0: 0x12345678}


def test_extended_segment_address():
    # type 02 base 0x1000 * 16 = byte 0x10000 = word 0x4000; 02 00 00 02 10 00: sum 0x14 -> 0xEC
    text = b":020000021000EC\n:0400000078563412E8\n:00000001FF\n"
    assert read_hex(text, "m").words() == {0x4000: 0x12345678}


GOOD = ":0400000078563412E8"
EOF = ":00000001FF"


@pytest.mark.parametrize("lines, line_no, words", [
    ([":0400000078563412E9", EOF], 1, "checksum 0xE9 is wrong: expected 0xE8"),
    (["0400000078563412E8", EOF], 1, "starting with ':'"),
    ([":040000007856341E8", EOF], 1, "odd number"),
    ([":04000000785634ZZE8", EOF], 1, "hex digits"),
    ([":0500000078563412E8", EOF], 1, "length byte says 5"),
    ([":0000", EOF], 1, "at least 5"),
    ([GOOD, ":0400000300000000F9", EOF], 2, "record type 03 (8086 start segment"),
    ([GOOD, ":00000006FA", EOF], 2, "unknown record type 0x06"),
    ([GOOD], 1, "missing end-of-file"),
    ([GOOD, EOF, GOOD], 3, "after the end-of-file"),
    ([":0100000001FE", EOF], 1, "only part of word 0x0"),
    ([GOOD, ":0400000078563413E7", EOF], 2, "on line 1"),
    ([":03000005000040B8", EOF], 1, "with 3 data bytes: expected 4"),
    ([":0400000500000040B7", ":0400000500000040B7", EOF], 2, "second start address"),
    ([":0400000501000000F6", EOF], 1, "outside the 24-bit"),
    ([":0100000401FA", EOF], 1, "expected 2"),
    ([":0100000100FE"], 1, "end-of-file record with 1 data bytes"),
])
def test_errors(tmp_path, lines, line_no, words):
    p = tmp_path / "bad.hex"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(ImageError) as ei:
        load_image(p, fmt="hex")
    msg = str(ei.value)
    assert msg.startswith(f"{p}:{line_no}: "), msg
    assert words in msg
    assert ei.value.line == line_no


def test_non_ascii_is_an_error(tmp_path):
    p = tmp_path / "bad.hex"
    p.write_bytes(b":0400000078563412E8\n\xff\xfe\n")
    with pytest.raises(ImageError, match=r"bad\.hex:2: non-ASCII"):
        load_image(p, fmt="hex")


def test_empty_image_cannot_be_written():
    with pytest.raises(ImageError, match="no loaded words"):
        hex_text(Image([], {}, None, "t"))


def test_bss_is_not_written():
    img = Image([Section(".bss", 0, [0] * 4, bss=True), Section(".d", 8, [5])], {}, None, "t")
    assert hex_text(img).splitlines()[0] == ":0400200005000000D7"    # 04+20+05 = 0x29 -> 0xD7
