"""TI COFF for the TMS320C3x: read COFF0, COFF1 and COFF2 (absolute or relocatable), write absolute
COFF2.

Layout (SPRAAO8 "Common Object File Format", SPRU035 appendix A, binutils include/coff/ti.h and
bfd/coff-tic4x.c); every header field is little-endian (the "DOS tools" byte order):

  file header     COFF0: 20 bytes, f_magic = target id 0x0093.  COFF1/COFF2: 22 bytes, f_magic =
                  0x00C1 / 0x00C2 and the target id 0x0093 (C3x/C4x) in a last 16-bit field.
                  magic, nscns, timdat, symptr, nsyms, opthdr (0 or 28), flags [, target id]
  optional hdr    28 bytes: magic 0x0108, vstamp, tsize, dsize, bsize, entry, text_start,
                  data_start (present in linked files)
  section hdrs    COFF0/1: 40 bytes (nreloc, nlnno, flags 16-bit, reserved 8, page 8);
                  COFF2: 48 bytes (nreloc, nlnno, flags 32-bit, reserved 16, page 16); COFF2 names
                  longer than 8 characters are 4 zero bytes + a string-table offset.
                  paddr / vaddr / size are in target address units, i.e. 32-bit words on the C3x
                  (the samples: .text size 15 = 60 raw bytes); scnptr etc. are byte offsets.
  raw data        each 32-bit word little-endian
  relocations     COFF0 10 bytes, COFF1/2 12 bytes per entry (read past, never applied)
  symbol table    18-byte entries (name or zeroes+offset, value, scnum, type, sclass, numaux),
                  each followed by numaux 18-byte auxiliary entries
  string table    32-bit total size (including itself), then NUL-terminated names

What the reader keeps (choices where the format leaves room):
  * Sections: all, in header order, at their physical (load) address s_paddr.  STYP_BSS or
    STYP_NOLOAD sections, and sections without raw data, become bss sections (size only: a ZeroWords,
    no memory per word).  Sections
    that occupy no target memory (STYP_DSECT, STYP_COPY, STYP_INFO: NOT_ALLOCATED_FLAGS) are left
    out.
  * Symbols: storage classes in LABEL_CLASSES that are defined (scnum > 0: a label in that
    section, value unsigned; scnum -1: absolute, value read as signed 32-bit).  Left out: .file and
    other debug entries, section symbols (C_STAT named like their own section), undefined and
    common symbols (scnum 0, no address yet).  Globals are C_EXT / C_EXTDEF / C_EXTLAB.  When a
    name occurs twice, a global definition wins over a static one, otherwise the first one stays.
  * Entry: the optional header's entry field; None when there is no optional header.  In a linked
    file it must lie in a loaded section, and no two loaded sections may share a word address
    (checked before any raw data is unpacked); ImageError otherwise.
  * An object file (no F_EXEC flag) loads with Image.relocatable = True: sections at the addresses
    its headers give (0 for assembler output) and the raw, unrelocated words.
  * Big-endian headers (TI's SPARC/HP-UX tools) are not supported: a clear ImageError says so.

The writer makes COFF2 (binutils' TICOFF_DEFAULT_MAGIC for tic4x, what TI's later C3x/C4x tools and
GNU tic4x-objdump read; only COFF2 has 32-bit relocation/line counts and long section names).
"""
from __future__ import annotations

import struct

from .image import (ADDRESS_SPACE_WORDS, WORD_MASK, Image, ImageError, Section, Symbol,
                    ZeroWords, check_image, check_loaded, find_overlap, overlap_error,
                    write_file_bytes)

# -- format constants (binutils include/coff/ti.h, coff/tic4x.h; SPRAAO8 tables 1-7) -----------
TARGET_ID_C3X_C4X = 0x0093          # tic4x.h TIC4X_TARGET_ID; also the COFF0 f_magic
COFF0_MAGIC = TARGET_ID_C3X_C4X     # ti.h TICOFF0MAGIC = TI_TARGET_ID
COFF1_MAGIC = 0x00C1                # ti.h TICOFF1MAGIC
COFF2_MAGIC = 0x00C2                # ti.h TICOFF2MAGIC
COFF_MAGICS = {COFF0_MAGIC: 0, COFF1_MAGIC: 1, COFF2_MAGIC: 2}   # magic -> COFF version
AOUT_MAGIC = 0x0108                 # ti.h TICOFF_AOUT_MAGIC (optional header)

FILHSZ = {0: 20, 1: 22, 2: 22}      # ti.h FILHSZ_V0 / FILHSZ
AOUTSZ = 28                         # ti.h AOUTSZ; SPRAAO8: opthdr is either 0 or 28
SCNHSZ = {0: 40, 1: 40, 2: 48}      # ti.h SCNHSZ_V01 / SCNHSZ
RELSZ = {0: 10, 1: 12, 2: 12}       # ti.h RELSZ_V0 / RELSZ
LINESZ = 6                          # ti.h LINESZ
SYMESZ = 18                         # ti.h SYMESZ = AUXESZ
SYMNMLEN = 8

# file header flags (ti.h, SPRAAO8 table 2)
F_RELFLG = 0x0001                   # relocation information stripped
F_EXEC = 0x0002                     # executable: no unresolved references
F_LNNO = 0x0004                     # line numbers stripped
F_VERS = 0x0010                     # tic4x.h: set = TMS320C4x code, clear = C3x (bfd_mach_tic3x)
F_LENDIAN = 0x0100                  # least significant byte first
#: what write_coff puts in f_flags: linked, no relocations, no line numbers, little-endian data;
#: F_VERS (0x10) stays clear so binutils identifies the file as C3x code.  (GNU ld wrote 0x0117
#: in the samples: it sets 0x10, which TI calls F_LSYMS and binutils' tic4x reads as C4x.)
WRITE_FILE_FLAGS = F_RELFLG | F_EXEC | F_LNNO | F_LENDIAN

# section flags (binutils coff/internal.h, SPRAAO8 table 6)
STYP_DSECT = 0x0001                 # dummy: not allocated, not loaded
STYP_NOLOAD = 0x0002                # allocated, not loaded
STYP_COPY = 0x0010                  # data in the file, not allocated in target memory
STYP_TEXT = 0x0020
STYP_DATA = 0x0040
STYP_BSS = 0x0080
STYP_INFO = 0x0200                  # comment: not allocated, not loaded
NOT_ALLOCATED_FLAGS = STYP_DSECT | STYP_COPY | STYP_INFO    # left out of the Image
NOT_LOADED_FLAGS = STYP_NOLOAD | STYP_BSS                   # bss sections in the Image

# symbols (coff/internal.h)
N_UNDEF, N_ABS, N_DEBUG = 0, -1, -2
C_EXT, C_STAT, C_EXTDEF, C_LABEL, C_STATLAB, C_EXTLAB, C_FILE = 2, 3, 5, 6, 20, 21, 103
LABEL_CLASSES = frozenset({C_EXT, C_STAT, C_EXTDEF, C_LABEL, C_STATLAB, C_EXTLAB})
GLOBAL_CLASSES = frozenset({C_EXT, C_EXTDEF, C_EXTLAB})

#: Optional-header tsize/dsize/bsize in written files, per word: 1 = TI's address units (its
#: documentation says "bytes", which on the C3x are 32-bit words); 4 would copy GNU ld, which
#: writes octets (tsize 60 for 15 words in the samples).  Nothing reads these fields to load.
#: Like binutils (coffcode.h), the sizes and text_start / data_start are those of the sections
#: named .text, .data and .bss (0 when absent).
AOUT_SIZE_UNITS_PER_WORD = 1


class _Reader:
    """Bounds-checked little-endian field access that names the file and the offset on failure."""

    def __init__(self, data: bytes, path: str):
        self.data = data
        self.path = path

    def need(self, offset: int, size: int, what: str) -> None:
        if offset < 0 or offset + size > len(self.data):
            raise ImageError(f"truncated file: expected {what} ({size} bytes from here), but "
                             f"the file is only {len(self.data)} bytes long", self.path, offset)

    def unpack(self, fmt: str, offset: int, what: str) -> tuple:
        self.need(offset, struct.calcsize(fmt), what)
        return struct.unpack_from(fmt, self.data, offset)

    def error(self, message: str, offset: int) -> ImageError:
        return ImageError(message, self.path, offset)


class _StringTable:
    def __init__(self, rd: _Reader, offset: int):
        self.rd = rd
        self.offset = offset
        n = len(rd.data)
        if offset == n:                         # no string table at all
            self.size = 0
            return
        (size,) = rd.unpack("<I", offset, "the string table size")
        if size < 4:
            raise rd.error(f"string table size {size} is below 4 (it counts its own 4 bytes)",
                           offset)
        if offset + size > n:
            raise rd.error(f"string table of {size} bytes runs past the end of the file "
                           f"({n} bytes)", offset)
        self.size = size

    def get(self, str_offset: int, field_offset: int, what: str) -> str:
        if not 4 <= str_offset < self.size:
            valid = f"4..{self.size - 1}" if self.size > 4 else "none: the string table is empty"
            raise self.rd.error(f"{what}: string table offset {str_offset} is outside the string "
                                f"table (valid offsets {valid})", field_offset)
        start = self.offset + str_offset
        end = self.rd.data.find(b"\0", start, self.offset + self.size)
        if end < 0:
            raise self.rd.error(f"{what}: the name at string table offset {str_offset} has no "
                                f"terminating NUL inside the table", field_offset)
        return self.rd.data[start:end].decode("latin-1")


def _short_name(raw: bytes) -> str:
    return raw.split(b"\0", 1)[0].decode("latin-1")


def read_coff(data: bytes, path: str) -> Image:
    """Parse a TI COFF0/1/2 file (C3x/C4x target) into an Image; ImageError on any defect."""
    rd = _Reader(data, path)
    rd.need(0, 2, "the COFF magic number")
    magic = int.from_bytes(data[:2], "little")
    if magic not in COFF_MAGICS:
        if int.from_bytes(data[:2], "big") in COFF_MAGICS:
            raise rd.error("TI COFF with big-endian headers (SPARC/HP-UX tools) is not supported: "
                           "expected little-endian headers", 0)
        raise rd.error(f"expected a TI COFF magic number (0x{COFF0_MAGIC:04X} COFF0, "
                       f"0x{COFF1_MAGIC:04X} COFF1, 0x{COFF2_MAGIC:04X} COFF2), found "
                       f"0x{magic:04X}", 0)
    version = COFF_MAGICS[magic]
    filhsz = FILHSZ[version]
    rd.need(0, filhsz, f"the {filhsz}-byte COFF{version} file header")
    _, nscns, _timdat, symptr, nsyms, opthdr, fflags = struct.unpack_from("<HHIIIHH", data, 0)
    if version > 0:
        (target,) = struct.unpack_from("<H", data, 20)
        if target != TARGET_ID_C3X_C4X:
            raise rd.error(f"expected the TMS320C3x/C4x target id 0x{TARGET_ID_C3X_C4X:04X}, "
                           f"found 0x{target:04X}", 20)
    if opthdr not in (0, AOUTSZ):
        raise rd.error(f"optional header size {opthdr}: expected 0 or {AOUTSZ}", 16)

    entry = None
    if opthdr:
        amagic, _vstamp, _ts, _ds, _bs, entry, _tstart, _dstart = rd.unpack(
            "<HHIIIIII", filhsz, "the 28-byte optional header")
        if amagic != AOUT_MAGIC:
            raise rd.error(f"optional header magic 0x{amagic:04X}: expected 0x{AOUT_MAGIC:04X}",
                           filhsz)
        if entry >= ADDRESS_SPACE_WORDS:
            raise rd.error(f"entry point 0x{entry:X} is outside the 24-bit C3x address space",
                           filhsz + 16)

    # section headers: sizes checked now, names resolved once the string table is known
    scnhsz = SCNHSZ[version]
    headers = []
    for i in range(nscns):
        off = filhsz + opthdr + i * scnhsz
        rd.need(off, scnhsz, f"section header {i + 1} of {nscns} ({scnhsz} bytes)")
        paddr, _vaddr, size, scnptr, relptr, lnnoptr = struct.unpack_from("<6I", data, off + 8)
        if version == 2:
            nreloc, nlnno, sflags = struct.unpack_from("<III", data, off + 32)
        else:
            nreloc, nlnno, sflags = struct.unpack_from("<HHH", data, off + 32)
        headers.append((off, paddr, size, scnptr, relptr, lnnoptr, nreloc, nlnno, sflags))

    # symbol and string tables (COFF2 section names may live in the string table)
    if nsyms and not symptr:
        raise rd.error(f"{nsyms} symbols but no symbol table pointer", 8)
    symtab_end = symptr + nsyms * SYMESZ
    if nsyms:
        rd.need(symptr, nsyms * SYMESZ, f"the symbol table ({nsyms} entries of {SYMESZ} bytes)")
    strings = _StringTable(rd, symtab_end if symptr else len(data))

    sections: list[Section | None] = []          # by section number - 1; None = left out
    names: list[str] = []
    loads = []                                   # (index, paddr, size, scnptr, label, offset)
    for i, (off, paddr, size, scnptr, relptr, lnnoptr, nreloc, nlnno, sflags) in \
            enumerate(headers):
        raw_name = data[off:off + SYMNMLEN]
        if version == 2 and raw_name[:4] == b"\0\0\0\0":
            (soff,) = struct.unpack_from("<I", raw_name, 4)
            name = strings.get(soff, off + 4, f"name of section header {i + 1}")
        else:
            name = _short_name(raw_name)
        names.append(name)
        label = f"section {name or '#' + str(i + 1)} (header at offset {off})"
        if nreloc:
            rd.need(relptr, nreloc * RELSZ[version],
                    f"{nreloc} relocation entries of {label}")
        if nlnno:
            rd.need(lnnoptr, nlnno * LINESZ, f"{nlnno} line-number entries of {label}")
        if sflags & NOT_ALLOCATED_FLAGS:
            sections.append(None)
            continue
        if paddr + size > ADDRESS_SPACE_WORDS:
            raise rd.error(f"{label}: load address 0x{paddr:X} + {size} words runs past the "
                           f"24-bit C3x address space", off + 8)
        if sflags & NOT_LOADED_FLAGS or scnptr == 0 or size == 0:
            is_bss = bool(sflags & NOT_LOADED_FLAGS) or size > 0
            # no raw data: the size alone (ZeroWords takes no memory however large)
            sections.append(Section(name, paddr, ZeroWords(size) if is_bss else [], bss=is_bss))
            continue
        if scnptr + 4 * size > len(data):
            raise rd.error(f"{label}: raw data of {size} words ({4 * size} bytes) at offset "
                           f"{scnptr} runs past the end of the file ({len(data)} bytes)", off + 20)
        loads.append((len(sections), paddr, size, scnptr, label, off))
        sections.append(Section(name, paddr, []))          # words filled in below

    # Loaded sections are checked before their words are unpacked: several headers may point at
    # the same raw data, and each copy would cost memory.
    if fflags & F_EXEC:
        found = find_overlap((paddr, size, label) for _, paddr, size, _, label, _ in loads)
        if found:
            header_at = {label: off for *_, label, off in loads}
            raise overlap_error(found, path, header_at[found[1]])
    else:
        total = sum(size for _, _, size, *_ in loads)
        if total > ADDRESS_SPACE_WORDS:
            raise rd.error(f"the sections of this object file hold {total} words in all, more "
                           f"than the {ADDRESS_SPACE_WORDS} of the 24-bit C3x address space "
                           f"they would be linked into", filhsz)
    for index, _paddr, size, scnptr, _label, _off in loads:
        sections[index].words = list(struct.unpack_from(f"<{size}I", data, scnptr))

    # symbols
    symbols: dict[str, Symbol] = {}
    i = 0
    while i < nsyms:
        index = i
        off = symptr + i * SYMESZ
        raw_name = data[off:off + SYMNMLEN]
        value, scnum, _type, sclass, numaux = struct.unpack_from("<IhHBB", data, off + 8)
        if i + numaux >= nsyms:
            raise rd.error(f"symbol {index} has {numaux} auxiliary entries, which run past the end "
                           f"of the {nsyms}-entry symbol table", off + 17)
        i += 1 + numaux
        if raw_name[:4] == b"\0\0\0\0":
            (soff,) = struct.unpack_from("<I", raw_name, 4)
            name = strings.get(soff, off + 4, f"name of symbol {index}")
        else:
            name = _short_name(raw_name)
        if scnum > nscns or scnum < N_DEBUG:
            raise rd.error(f"symbol {name!r}: section number {scnum} does not exist (the file "
                           f"has {nscns} sections)", off + 12)
        if sclass not in LABEL_CLASSES or scnum in (N_UNDEF, N_DEBUG):
            continue
        if scnum == N_ABS:
            section = None
            value = value - (1 << 32) if value & 0x80000000 else value
        else:
            if sections[scnum - 1] is None:
                continue                            # defined in a section we leave out
            section = names[scnum - 1]
            if sclass == C_STAT and name == section and numaux:
                continue                            # the section's own symbol
        sym = Symbol(name, value, section, sclass in GLOBAL_CLASSES)
        old = symbols.get(name)
        if old is None or (sym.is_global and not old.is_global):
            symbols[name] = sym

    image = Image([s for s in sections if s is not None], symbols, entry, path,
                  relocatable=not fflags & F_EXEC)
    check_loaded(image, entry_offset=filhsz + 16)          # optional header field 6: entry
    return image


# -- writer -------------------------------------------------------------------------------------

def _name_field(name: str, strtab: bytearray, what: str, source: str) -> bytes:
    try:
        raw = name.encode("ascii")
    except UnicodeEncodeError:
        raise ImageError(f"{what} {name!r}: names must be ASCII", source) from None
    if not raw or b"\0" in raw:
        raise ImageError(f"{what} {name!r}: names must be non-empty and contain no NUL", source)
    if len(raw) <= SYMNMLEN:
        return raw.ljust(SYMNMLEN, b"\0")
    off = len(strtab)
    strtab += raw + b"\0"
    return struct.pack("<II", 0, off)


def _section_flags(sec: Section) -> int:
    """Chosen: bss -> STYP_BSS; names .text and .text.* / .text:* -> STYP_TEXT; all else data."""
    if sec.bss:
        return STYP_BSS
    if sec.name == ".text" or sec.name.startswith((".text.", ".text:")):
        return STYP_TEXT
    return STYP_DATA


def coff_bytes(image: Image) -> bytes:
    """The COFF2 file write_coff writes (deterministic: time stamp 0, fields in a fixed order)."""
    check_image(image, "COFF")
    src = image.source
    secs = image.sections
    if len(secs) > 0xFFFF:
        raise ImageError(f"COFF: {len(secs)} sections, at most 65535 fit", src)
    if image.entry is not None and not 0 <= image.entry < ADDRESS_SPACE_WORDS:
        raise ImageError(f"COFF: entry point {image.entry!r} is outside the 24-bit address space",
                         src)
    numbers: dict[str, int] = {}
    for n, sec in enumerate(secs, 1):
        if sec.name in numbers:
            raise ImageError(f"COFF: two sections are named {sec.name!r}", src)
        numbers[sec.name] = n

    strtab = bytearray(4)                               # size patched in at the end
    opthdr = AOUTSZ if image.entry is not None else 0
    filhsz = FILHSZ[2]
    raw_at = filhsz + opthdr + SCNHSZ[2] * len(secs)
    scnhdrs = bytearray()
    raw = bytearray()
    for sec in secs:
        loaded = not sec.bss and sec.words
        scnptr = raw_at + len(raw) if loaded else 0
        if loaded:
            raw += struct.pack(f"<{len(sec.words)}I", *sec.words)
        flags = _section_flags(sec)
        scnhdrs += _name_field(sec.name, strtab, "section", src)
        # paddr, vaddr, size (words), scnptr, relptr, lnnoptr, nreloc, nlnno, flags, reserved, page
        scnhdrs += struct.pack("<6IIIIHH", sec.address, sec.address, len(sec.words), scnptr,
                               0, 0, 0, 0, flags, 0, 0)

    symtab = bytearray()
    for sym in image.symbols.values():
        if sym.section is None:
            scnum = N_ABS
            if not -(1 << 31) <= sym.value <= WORD_MASK:
                raise ImageError(f"COFF: absolute symbol {sym.name!r} = {sym.value} does not fit "
                                 f"32 bits", src)
        else:
            if sym.section not in numbers:
                raise ImageError(f"COFF: symbol {sym.name!r} is in section {sym.section!r}, "
                                 f"which the image does not have", src)
            scnum = numbers[sym.section]
            if not 0 <= sym.value <= WORD_MASK:
                raise ImageError(f"COFF: symbol {sym.name!r} = {sym.value} is not a 32-bit "
                                 f"address", src)
        symtab += _name_field(sym.name, strtab, "symbol", src)
        symtab += struct.pack("<IhHBB", sym.value & WORD_MASK, scnum, 0,
                              C_EXT if sym.is_global else C_STAT, 0)
    struct.pack_into("<I", strtab, 0, len(strtab))

    symptr = raw_at + len(raw)
    nsyms = len(image.symbols)
    out = bytearray(struct.pack("<HHIIIHHH", COFF2_MAGIC, len(secs), 0, symptr, nsyms, opthdr,
                                WRITE_FILE_FLAGS, TARGET_ID_C3X_C4X))
    if opthdr:
        unit = AOUT_SIZE_UNITS_PER_WORD
        by_name = {sec.name: sec for sec in secs}
        text, dat, bss = (by_name.get(n) for n in (".text", ".data", ".bss"))
        out += struct.pack("<HHIIIIII", AOUT_MAGIC, 0,
                           len(text.words) * unit if text else 0,
                           len(dat.words) * unit if dat else 0,
                           len(bss.words) * unit if bss else 0, image.entry,
                           text.address if text else 0, dat.address if dat else 0)
    out += scnhdrs + raw + symtab + strtab
    return bytes(out)


def write_coff(image: Image, path) -> None:
    """Write `image` as an absolute TI COFF2 file for the C3x (target id 0x0093).

    Sections keep their order; each has paddr = vaddr = its address and size in words; flags per
    _section_flags.  Symbols: one entry each (C_EXT if global, else C_STAT; scnum = the section's
    number, or N_ABS when section is None), no auxiliary entries.  Names over 8 characters go to
    the string table (for section names that is TI's COFF2 form, which GNU objdump does not read).
    The optional header (entry point) is written only when image.entry is not None."""
    write_file_bytes(path, coff_bytes(image))
