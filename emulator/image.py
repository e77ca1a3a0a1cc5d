"""Program images: the one in-memory model of a C3x program (the formats' modules read and write
it; emulator.imagefile picks the format of a file).

An `Image` is a list of sections (a load address in 32-bit *words* and the words themselves), a
symbol table and an entry point.  Every input format comes out as an Image and every output format
is written from one:

  ===========  ===============================  =========================================
  format       reader                           writer
  ===========  ===============================  =========================================
  TI COFF      `emulator.coff.read_coff`        `emulator.coff.write_coff` (absolute COFF2)
  Intel HEX    `emulator.ihex.read_hex`         `emulator.ihex.write_hex`
  raw binary   `read_bin` (here)                `write_bin` (here)
  ===========  ===============================  =========================================

`emulator.imagefile.load_image(path, fmt=None, base=None)` picks the format (see its docstring).  Every problem with an
input file raises `ImageError`, whose message names the file and the byte offset (binary formats)
or line (Intel HEX) and says what was expected; the CLI turns it into a non-zero exit.

Addresses are C3x word addresses.  The C3x has a single 24-bit word address space (SPRU031 2.3 /
the C31 data sheet memory map: 0x000000-0xFFFFFF, 16M words), which every loader enforces.
"""
from __future__ import annotations

import itertools
import os
import struct
from collections.abc import Sequence
from dataclasses import dataclass, field

from .bus import ADDRESS_MASK
from .files import replacing

#: words in the C3x address space (the 24-bit bus of emulator.bus)
ADDRESS_SPACE_WORDS = ADDRESS_MASK + 1
WORD_MASK = 0xFFFFFFFF

#: load_image(fmt=...) values
FORMATS = ("coff", "hex", "bin")

#: raw data of the largest legal image: every word of the 24-bit space, 4 bytes each (64 MiB)
MAX_RAW_DATA_BYTES = ADDRESS_SPACE_WORDS * 4
#: COFF and raw binary files are read up to this: all raw data plus a chosen 16 MiB allowance for
#: headers, relocation and line-number entries and the symbol and string tables
MAX_BINARY_FILE_BYTES = MAX_RAW_DATA_BYTES + (16 << 20)
#: Intel HEX text is read up to this: write_hex's 16-byte records take 44 characters (45 with CRLF)
#: per 16 data bytes, under 3 per byte, plus the same allowance
MAX_HEX_FILE_BYTES = 3 * MAX_RAW_DATA_BYTES + (16 << 20)

#: Raw binaries carry no address; this one applies when the caller gives none (documented choice:
#: the C31 reset vector is word 0 in microprocessor mode, so 0 is the natural default).
DEFAULT_BIN_BASE = 0


class ImageError(Exception):
    """A bad program-image file or argument.  The message names the file, the byte offset (or the
    line, for Intel HEX) and what was expected; `path`, `offset` and `line` hold the same facts."""

    def __init__(self, message: str, path: str | None = None, offset: int | None = None,
                 line: int | None = None):
        self.path = path
        self.offset = offset
        self.line = line
        self.detail = message
        where = ""
        if path is not None:
            where = f"{path}:{line}: " if line is not None else f"{path}: "
        if offset is not None:
            where += f"offset {offset} (0x{offset:X}): "
        super().__init__(where + message)


class ZeroWords(Sequence):
    """The words of an uninitialised (bss) section: `size` zeros that cost no memory.  A word
    written with `zw[i] = v` is kept on its own; the length is fixed."""

    __slots__ = ("_size", "_set")

    def __init__(self, size: int):
        if not isinstance(size, int) or size < 0:
            raise ValueError(f"section size must be a non-negative integer, got {size!r}")
        self._size = size
        self._set: dict[int, int] = {}

    def __len__(self) -> int:
        return self._size

    def _index(self, i) -> int:
        i = i.__index__()
        if i < 0:
            i += self._size
        if not 0 <= i < self._size:
            raise IndexError("section word index out of range")
        return i

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self._set.get(k, 0) for k in range(self._size)[i]]
        return self._set.get(self._index(i), 0)

    def __setitem__(self, i, value) -> None:
        self._set[self._index(i)] = value

    def __iter__(self):
        if not self._set:
            return itertools.repeat(0, self._size)
        return (self._set.get(k, 0) for k in range(self._size))

    def __contains__(self, value) -> bool:
        return (value == 0 and len(self._set) < self._size) or value in self._set.values()

    def __eq__(self, other):
        if isinstance(other, ZeroWords):
            return self._size == other._size and (
                {k: v for k, v in self._set.items() if v} ==
                {k: v for k, v in other._set.items() if v})
        if isinstance(other, (list, tuple)):
            return len(other) == self._size and all(a == b for a, b in zip(self, other))
        return NotImplemented

    __hash__ = None

    def __repr__(self) -> str:
        return f"ZeroWords({self._size})" if not self._set else \
            f"ZeroWords({self._size}, written={self._set!r})"


@dataclass
class Section:
    name: str
    address: int                 # load address, in words
    words: list[int] | ZeroWords  # 32-bit words
    #: no load data: len(words) is the size and every word is zero (readers give a ZeroWords,
    #: which takes no memory however large the section)
    bss: bool = False


@dataclass
class Symbol:
    name: str
    value: int                   # word address for a label; any integer for an absolute symbol
    section: str | None          # name of the section it is defined in; None = absolute
    is_global: bool


@dataclass
class Image:
    #: a run's input, never changed by it: a snapshot keeps it by reference (emulator/snapshot.py)
    _SNAPSHOT_SHARED = True
    sections: list[Section]
    symbols: dict[str, Symbol]
    entry: int | None
    source: str                  # path it was read from, or a description
    #: True for an unlinked object file: its sections all start at 0 and its words are not
    #: relocated (loaders keep the raw contents; no relocation is applied).
    relocatable: bool = False
    _label_index: tuple | None = field(default=None, init=False, repr=False, compare=False)

    def loaded_sections(self) -> list[Section]:
        """Sections that put words into memory (not bss, not empty)."""
        return [s for s in self.sections if not s.bss and s.words]

    def words(self) -> dict[int, int]:
        """address -> word over every loaded (non-bss) section.  Two sections that load the same
        address are an error (an unlinked object file has all its sections at 0)."""
        out: dict[int, int] = {}
        owner: dict[int, str] = {}
        for sec in self.loaded_sections():
            for i, w in enumerate(sec.words):
                a = sec.address + i
                if a in out:
                    raise ImageError(f"sections {owner[a]} and {sec.name} both load word address "
                                     f"0x{a:06X}" + (" (unrelocated object file)"
                                                     if self.relocatable else ""), self.source)
                out[a] = w
                owner[a] = sec.name
        return out

    def extent(self) -> tuple[int, int]:
        """(lowest, highest) loaded word address, both inclusive."""
        secs = self.loaded_sections()
        if not secs:
            raise ImageError("the image has no loaded words", self.source)
        return (min(s.address for s in secs), max(s.address + len(s.words) - 1 for s in secs))

    def symbol_at(self, address: int) -> str | None:
        """The label whose value is exactly `address`, or None.  Only section symbols count
        (absolute symbols are constants, not labels).  Several labels at one address: a global
        one first, then the one with the fewest leading underscores (so `start` beats the linker's
        `__text`), then alphabetical order.  Indexed on first use; the index is rebuilt when the
        symbol dict is replaced or changes size."""
        key = (id(self.symbols), len(self.symbols))
        if self._label_index is None or self._label_index[0] != key:
            best: dict[int, tuple] = {}
            for sym in self.symbols.values():
                if sym.section is None:
                    continue
                rank = (not sym.is_global, len(sym.name) - len(sym.name.lstrip("_")), sym.name)
                if sym.value not in best or rank < best[sym.value]:
                    best[sym.value] = rank
            self._label_index = (key, {a: r[2] for a, r in best.items()})
        return self._label_index[1].get(address)


# -- checks shared by the writers ---------------------------------------------------------------

def check_image(image: Image, what: str) -> None:
    """Raise ImageError unless every section fits the address space and holds 32-bit words."""
    for sec in image.sections:
        if not (0 <= sec.address and sec.address + len(sec.words) <= ADDRESS_SPACE_WORDS):
            raise ImageError(f"{what}: section {sec.name} at 0x{sec.address:X} with "
                             f"{len(sec.words)} words does not fit the 24-bit C3x address space",
                             image.source)
        if not sec.bss:
            for i, w in enumerate(sec.words):
                if not (isinstance(w, int) and 0 <= w <= WORD_MASK):
                    raise ImageError(f"{what}: section {sec.name} word {i} = {w!r} is not a "
                                     f"32-bit unsigned value", image.source)


def find_overlap(spans) -> tuple | None:
    """spans: (address, size, label) of loaded sections.  The first two that share a word address
    in address order, as (label_a, label_b, first, last) with the shared words first..last, or
    None."""
    best = None                                 # the span reaching furthest so far
    for addr, size, label in sorted((s for s in spans if s[1] > 0), key=lambda s: s[0]):
        if best is not None and addr < best[0] + best[1]:
            return best[2], label, addr, min(addr + size, best[0] + best[1]) - 1
        if best is None or addr + size > best[0] + best[1]:
            best = (addr, size, label)
    return None


def overlap_error(found: tuple, path: str, offset: int | None = None) -> ImageError:
    a, b, first, last = found
    return ImageError(f"{b} overlaps {a} at word addresses 0x{first:06X}-0x{last:06X}: two "
                      f"loaded sections cannot share memory", path, offset)


def check_loaded(image: Image, entry_offset: int | None = None,
                 entry_line: int | None = None) -> None:
    """What every reader checks of a linked (not relocatable) image: no two loaded sections share
    a word address, and an entry point, when the file gives one, lies in a loaded section.
    `entry_offset` / `entry_line` locate the entry field in the file for the message."""
    if image.relocatable:
        return          # unlinked object file: every section starts at 0 and nothing is placed
    secs = image.loaded_sections()
    found = find_overlap((s.address, len(s.words), f"section {s.name}") for s in secs)
    if found:
        raise overlap_error(found, image.source)
    e = image.entry
    if e is not None and not any(s.address <= e < s.address + len(s.words) for s in secs):
        have = ", ".join(f"{s.name} 0x{s.address:06X}-0x{s.address + len(s.words) - 1:06X}"
                         for s in sorted(secs, key=lambda s: s.address)) or "none"
        raise ImageError(f"entry point 0x{e:06X} is outside every loaded section (loaded: "
                         f"{have})", image.source, entry_offset, entry_line)


def _check_path_arg(path) -> str:
    try:
        return os.fspath(path)
    except TypeError:
        raise ImageError(f"not a file path: {path!r}") from None


def write_file_bytes(path, data: bytes) -> None:
    """The whole file written beside `path` and renamed over it (emulator.files.replacing): an
    interrupted or failed write leaves the old file and no temporary one."""
    path = _check_path_arg(path)
    try:
        with replacing(path) as f:
            f.write(data)
    except OSError as e:
        raise ImageError(f"cannot write file: {e.strerror}", path) from None


# -- raw binary ---------------------------------------------------------------------------------

def read_bin(data: bytes, path: str, base: int | None = None) -> Image:
    """Raw binary: little-endian 32-bit words loaded from word address `base` (DEFAULT_BIN_BASE
    when None) as one section named ".bin"; no symbols, no entry point."""
    if base is None:
        base = DEFAULT_BIN_BASE
    if not isinstance(base, int) or isinstance(base, bool) or base < 0:
        raise ImageError(f"base address must be a non-negative word address, got {base!r}", path)
    if len(data) == 0:
        raise ImageError("empty file: expected at least one 32-bit word", path, offset=0)
    if len(data) % 4:
        raise ImageError(f"raw binary length {len(data)} is not a multiple of 4 bytes: expected "
                         f"whole little-endian 32-bit words", path,
                         offset=len(data) - len(data) % 4)
    n = len(data) // 4
    if base + n > ADDRESS_SPACE_WORDS:
        raise ImageError(f"{n} words from base 0x{base:X} run past the 24-bit C3x address space "
                         f"(last address 0x{ADDRESS_SPACE_WORDS - 1:X})", path)
    words = list(struct.unpack_from(f"<{n}I", data))
    image = Image([Section(".bin", base, words)], {}, None, path)
    check_loaded(image)
    return image


def bin_bytes(image: Image) -> tuple[int, bytes]:
    """(base, bytes): little-endian words from the lowest loaded address, gaps zero-filled."""
    check_image(image, "raw binary")
    lo, hi = image.extent()
    secs = image.loaded_sections()
    if find_overlap((s.address, len(s.words), s.name) for s in secs):
        image.words()                               # raises, naming the shared address
    buf = bytearray(4 * (hi - lo + 1))              # the gaps stay zero: 4 bytes a word
    for sec in secs:
        struct.pack_into(f"<{len(sec.words)}I", buf, 4 * (sec.address - lo), *sec.words)
    return lo, bytes(buf)


def write_bin(image: Image, path) -> int:
    """Write little-endian 32-bit words from the lowest loaded address (gaps zero-filled, bss not
    written); return that base word address, which the file itself does not record."""
    base, data = bin_bytes(image)
    write_file_bytes(path, data)
    return base
