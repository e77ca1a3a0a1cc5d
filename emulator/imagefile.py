"""Image files in any format: `load_image` picks the format of a file and reads it, `write_coff`
and `write_hex` write one (emulator.image holds the in-memory model and the raw binary format;
emulator.coff and emulator.ihex the other two: this module sits above the three).
"""
from __future__ import annotations

import os
import stat

from .coff import COFF_MAGICS, read_coff, write_coff as _write_coff
from .ihex import read_hex, write_hex as _write_hex
from . import image as _image              # its size limits, read at each load
from .image import FORMATS, Image, ImageError, _check_path_arg, read_bin

#: a file is read this many bytes at a time (up to its limit)
_READ_CHUNK = 1 << 20


# -- the writers of the other formats (their modules hold the format) ---------------------------

def write_coff(image: Image, path) -> None:
    """Write an absolute TI COFF2 file; see emulator.coff.write_coff."""
    _write_coff(image, path)


def write_hex(image: Image, path) -> None:
    """Write Intel HEX with the word-addressing convention of emulator.ihex."""
    _write_hex(image, path)


# -- reading a file (bounded: an endless device stops at the limit) ---------------------------

def _too_large(path: str, limit: int) -> ImageError:
    return ImageError(f"larger than {limit} bytes: not an image", path)


def _read_upto(f, limit: int, buf: bytearray) -> bool:
    """Append f's bytes to buf until its end or until buf holds more than `limit` bytes (an
    endless device such as /dev/zero stops there); True when the whole file fit."""
    while len(buf) <= limit:
        chunk = f.read(min(_READ_CHUNK, limit + 1 - len(buf)))
        if not chunk:
            return True
        buf += chunk
    return False


def _check_size(f, path: str, limit: int) -> None:
    st = os.fstat(f.fileno())
    if stat.S_ISREG(st.st_mode) and st.st_size > limit:
        raise _too_large(path, limit)


def read_file_bytes(path, limit: int | None = None, hex_limit: int | None = None
                    ) -> bytes:
    """The file's bytes; ImageError when it cannot be read or holds more than `limit` bytes.  With
    `hex_limit`, a longer file whose start detect_format calls Intel HEX may hold that many."""
    path = _check_path_arg(path)
    limit = _image.MAX_BINARY_FILE_BYTES if limit is None else limit
    try:
        with open(path, "rb") as f:
            _check_size(f, path, max(limit, hex_limit or 0))
            buf = bytearray()
            if _read_upto(f, limit, buf):
                return bytes(buf)
            if hex_limit is None or detect_format(buf) != "hex":
                raise _too_large(path, limit)
            if _read_upto(f, hex_limit, buf):
                return bytes(buf)
            raise _too_large(path, hex_limit)
    except OSError as e:
        raise ImageError(f"cannot read file: {e.strerror}", path) from None



# -- the loader ---------------------------------------------------------------------------------

def detect_format(data: bytes) -> str:
    """"coff" when the first 16-bit little-endian halfword is a TI COFF magic number (COFF0
    0x0093, COFF1 0x00C1, COFF2 0x00C2); "hex" when the first line is ':' followed by hex digits;
    otherwise "bin".  A raw binary whose first halfword happens to be a COFF magic, or whose first
    line looks like a HEX record, must be loaded with fmt="bin"."""
    if len(data) >= 2 and int.from_bytes(data[:2], "little") in COFF_MAGICS:
        return "coff"
    if data[:1] == b":":
        first = data.split(b"\n", 1)[0].rstrip(b"\r \t")
        if len(first) > 1 and all(c in b"0123456789abcdefABCDEF" for c in first[1:]):
            return "hex"
    return "bin"


def load_image(path, fmt: str | None = None, base: int | None = None) -> Image:
    """Load a program image.

    fmt: "coff" (TI COFF0/1/2, absolute or relocatable), "hex" (Intel HEX, see emulator.ihex),
    "bin" (raw little-endian 32-bit words) or None to detect it (see detect_format).
    base: load word address of a raw binary; when None a raw binary loads at DEFAULT_BIN_BASE = 0.
    Giving `base` for a COFF or HEX file is an error (those carry their own addresses).
    Raises ImageError for any problem with the file or the arguments."""
    if fmt is not None and fmt not in FORMATS:
        raise ImageError(f"unknown image format {fmt!r}: expected one of {', '.join(FORMATS)}")
    path = _check_path_arg(path)
    if fmt == "hex":
        data = read_file_bytes(path, _image.MAX_HEX_FILE_BYTES)
    elif fmt is None:
        data = read_file_bytes(path, _image.MAX_BINARY_FILE_BYTES,
                               hex_limit=_image.MAX_HEX_FILE_BYTES)
    else:
        data = read_file_bytes(path, _image.MAX_BINARY_FILE_BYTES)
    kind = fmt or detect_format(data)
    if kind != "bin" and base is not None:
        raise ImageError(f"a base address applies only to raw binary images, but this is a "
                         f"{kind.upper()} file", path)
    if kind == "coff":
        return read_coff(data, path)
    if kind == "hex":
        return read_hex(data, path)
    return read_bin(data, path, base)
