"""Intel HEX for a 32-bit word machine.

Intel HEX addresses bytes; the C3x addresses 32-bit words.  The convention used here, in both
directions:

  * word address W holds 4 bytes at byte addresses 4*W .. 4*W+3, least significant byte first
    (the same byte order as the raw binary and COFF raw data);
  * byte addresses of 64 KiB and above use extended linear address records (type 04, the upper 16
    bits of the byte address); the 24-bit C3x word space needs byte addresses up to 0x3FFFFFF;
  * the entry point is a start linear address record (type 05) whose 32-bit value is the entry
    *word* address (what the C3x PC holds), not a byte address;
  * the file ends with an end-of-file record (type 01).

Writing: data records of HEX_RECORD_BYTES bytes (whole words, never crossing a 64 KiB boundary),
upper-case hex, "\\n" line ends, type 04 only when the upper address bits change, type 05 (if the
image has an entry) just before the EOF record.  Contiguous runs of words become one section each
on reading (named .hex0, .hex1, ... in address order); HEX has no symbols.

Reading takes a data record's bytes at consecutive byte addresses from base + offset (no 64 KiB
wrap-around), and also accepts extended segment address records (type 02, base = value * 16) and
blank lines;
it rejects, with file:line messages: lines not starting with ':', odd or non-hex digits, a length
byte that disagrees with the line, a bad checksum, record types 03 (8086 start segment address)
and above 05, a malformed 01/02/04/05 record, a second start address, anything but blank lines
after the EOF record, a missing EOF record, the same byte given two different values, a word
with only some of its 4 bytes present, and a start address outside every run of data words.
"""
from __future__ import annotations

from .image import (ADDRESS_SPACE_WORDS, Image, ImageError, Section, check_image, check_loaded,
                    write_file_bytes)

# Intel "Hexadecimal Object File Format Specification" rev. A (1988): record types
REC_DATA, REC_EOF, REC_EXT_SEGMENT, REC_START_SEGMENT, REC_EXT_LINEAR, REC_START_LINEAR = range(6)
BYTES_PER_WORD = 4
#: data bytes per data record written (16 is the common choice; must be a multiple of 4, <= 255)
HEX_RECORD_BYTES = 16
_SEGMENT = 0x10000                      # one type-04 segment covers 64 KiB of byte addresses


def _record(rtype: int, address: int, data: bytes) -> str:
    body = bytes([len(data), (address >> 8) & 0xFF, address & 0xFF, rtype]) + data
    checksum = (-sum(body)) & 0xFF      # two's complement of the byte sum (Intel spec)
    return ":" + (body + bytes([checksum])).hex().upper()


def hex_text(image: Image) -> str:
    """The Intel HEX text write_hex writes."""
    check_image(image, "Intel HEX")
    words = image.words()
    if not words and image.entry is None:
        raise ImageError("Intel HEX: the image has no loaded words and no entry point",
                         image.source)
    if image.entry is not None and not 0 <= image.entry < ADDRESS_SPACE_WORDS:
        raise ImageError(f"Intel HEX: entry point {image.entry!r} is outside the 24-bit address "
                         f"space", image.source)
    lines: list[str] = []
    upper = 0
    addrs = sorted(words)
    per_record = HEX_RECORD_BYTES // BYTES_PER_WORD
    i = 0
    while i < len(addrs):
        start = addrs[i]
        byte_addr = start * BYTES_PER_WORD
        seg_end_word = (byte_addr // _SEGMENT + 1) * _SEGMENT // BYTES_PER_WORD
        j = i + 1                       # extend the record over contiguous words
        while (j < len(addrs) and j - i < per_record and addrs[j] == addrs[j - 1] + 1
               and addrs[j] < seg_end_word):
            j += 1
        if byte_addr >> 16 != upper:
            upper = byte_addr >> 16
            lines.append(_record(REC_EXT_LINEAR, 0, upper.to_bytes(2, "big")))
        data = b"".join(words[a].to_bytes(4, "little") for a in addrs[i:j])
        lines.append(_record(REC_DATA, byte_addr & 0xFFFF, data))
        i = j
    if image.entry is not None:
        lines.append(_record(REC_START_LINEAR, 0, image.entry.to_bytes(4, "big")))
    lines.append(_record(REC_EOF, 0, b""))
    return "\n".join(lines) + "\n"


def write_hex(image: Image, path) -> None:
    """Write `image` (loaded words and entry point) as Intel HEX; see the module docstring."""
    write_file_bytes(path, hex_text(image).encode("ascii"))


#: bytes per block of the reader's store (a multiple of the word size; our choice)
HEX_BLOCK = 1 << 16


def read_hex(data: bytes, path: str) -> Image:
    """Parse Intel HEX text (convention in the module docstring) into an Image."""
    def err(msg: str, line: int) -> ImageError:
        return ImageError(msg, path, line=line)

    import numpy as np
    # the bytes given so far and the line that gave each (0: not given), in blocks of HEX_BLOCK
    # bytes made when first written: a sparse image costs its blocks, a full one (64 M bytes)
    # about 320 MB, never a Python object per byte
    blocks: dict[int, tuple] = {}
    limit = ADDRESS_SPACE_WORDS * BYTES_PER_WORD
    base = 0
    entry = None
    entry_line = None
    seen_eof = False
    last_line = 1
    for lineno, raw in enumerate(data.split(b"\n"), 1):
        try:
            text = raw.decode("ascii").strip()
        except UnicodeDecodeError:
            raise err("non-ASCII bytes: expected an Intel HEX record (':' and hex digits)",
                      lineno) from None
        if not text:
            continue
        last_line = lineno
        if seen_eof:
            raise err("text after the end-of-file record (type 01)", lineno)
        if text[0] != ":":
            raise err(f"expected a record starting with ':', found {text[:12]!r}", lineno)
        digits = text[1:]
        if len(digits) % 2:
            raise err("odd number of hex digits: expected whole bytes", lineno)
        try:
            rec = bytes.fromhex(digits)
        except ValueError:
            raise err("expected only hex digits after ':'", lineno) from None
        if len(rec) < 5:
            raise err(f"record of {len(rec)} bytes: expected at least 5 (length, address, type, "
                      f"checksum)", lineno)
        count, rtype = rec[0], rec[3]
        if len(rec) != count + 5:
            raise err(f"length byte says {count} data bytes but the record holds "
                      f"{len(rec) - 5}", lineno)
        if sum(rec) & 0xFF:
            want = (-sum(rec[:-1])) & 0xFF
            raise err(f"checksum 0x{rec[-1]:02X} is wrong: expected 0x{want:02X}", lineno)
        offset = (rec[1] << 8) | rec[2]
        payload = rec[4:-1]
        if rtype == REC_DATA:
            a0, n = base + offset, len(payload)
            if n == 0:
                continue
            if a0 + n > limit:
                w = max(a0, limit) // BYTES_PER_WORD
                raise err(f"word address 0x{w:X} is outside the 24-bit C3x address space", lineno)
            new = np.frombuffer(payload, dtype=np.uint8)
            done = 0
            while done < n:
                a = a0 + done
                b, lo = divmod(a, HEX_BLOCK)
                take = min(n - done, HEX_BLOCK - lo)
                if b not in blocks:
                    blocks[b] = (np.zeros(HEX_BLOCK, dtype=np.uint8),
                                 np.zeros(HEX_BLOCK, dtype=np.uint32))
                vals, lines = blocks[b]
                part = new[done:done + take]
                clash = (lines[lo:lo + take] != 0) & (vals[lo:lo + take] != part)
                if clash.any():
                    k = int(np.argmax(clash))
                    raise err(f"byte address 0x{a + k:X} (word 0x{(a + k) // 4:X}) is given "
                              f"0x{part[k]:02X} here but 0x{vals[lo + k]:02X} on line "
                              f"{lines[lo + k]}", lineno)
                vals[lo:lo + take] = part
                lines[lo:lo + take] = lineno
                done += take
        elif rtype == REC_EOF:
            if count:
                raise err(f"end-of-file record with {count} data bytes: expected 0", lineno)
            seen_eof = True
        elif rtype in (REC_EXT_LINEAR, REC_EXT_SEGMENT):
            if count != 2:
                raise err(f"record type {rtype:02X} with {count} data bytes: expected 2", lineno)
            value = int.from_bytes(payload, "big")
            base = value << 16 if rtype == REC_EXT_LINEAR else value << 4
        elif rtype == REC_START_LINEAR:
            if count != 4:
                raise err(f"start linear address record with {count} data bytes: expected 4",
                          lineno)
            if entry is not None:
                raise err("a second start address record", lineno)
            entry = int.from_bytes(payload, "big")
            entry_line = lineno
            if entry >= ADDRESS_SPACE_WORDS:
                raise err(f"entry word address 0x{entry:X} is outside the 24-bit C3x address "
                          f"space (type 05 carries a word address)", lineno)
        elif rtype == REC_START_SEGMENT:
            raise err("record type 03 (8086 start segment address) is not supported: expected "
                      "type 05 carrying the entry word address", lineno)
        else:
            raise err(f"unknown record type 0x{rtype:02X}: expected 00, 01, 02, 04 or 05", lineno)
    if not seen_eof:
        raise err("missing end-of-file record (type 01): the file may be truncated",
                  last_line)

    sections: list[Section] = []
    for b in sorted(blocks):
        vals, lines = blocks[b]
        groups = (lines != 0).reshape(-1, BYTES_PER_WORD)
        partial = np.flatnonzero(groups.any(axis=1) & ~groups.all(axis=1))
        if len(partial):
            k = int(partial[0])
            a = b * HEX_BLOCK + k * BYTES_PER_WORD + int(np.argmax(groups[k]))
            w = a // BYTES_PER_WORD
            raise err(f"byte address 0x{a:X} gives only part of word 0x{w:X}: each 32-bit word "
                      f"needs all 4 bytes at byte addresses 4*W..4*W+3",
                      int(lines[a - b * HEX_BLOCK]))
        full = np.flatnonzero(groups.all(axis=1))
        if not len(full):
            continue
        words = vals.view("<u4")
        w_base = b * HEX_BLOCK // BYTES_PER_WORD
        for run in np.split(full, np.flatnonzero(np.diff(full) != 1) + 1):
            w0 = w_base + int(run[0])
            ws = words[int(run[0]):int(run[-1]) + 1].tolist()
            if sections and sections[-1].address + len(sections[-1].words) == w0:
                sections[-1].words.extend(ws)
            else:
                sections.append(Section(f".hex{len(sections)}", w0, ws))
    image = Image(sections, {}, entry, path)
    check_loaded(image, entry_line=entry_line)
    return image
