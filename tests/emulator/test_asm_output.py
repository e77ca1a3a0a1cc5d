"""Assembler results: section placement, the linked sample program, listing, map, command line."""
import struct
from pathlib import Path

import pytest

from emulator.asm import assemble, assemble_file, main
from emulator.imagefile import load_image

DATA = Path(__file__).resolve().parents[1] / "data"
SAMPLE = DATA / "coff" / "sample.asm"
SAMPLE_PLACEMENT = {".vectors": 0, ".text": 0x40, ".data": 0x10000}


def expected_sample():
    """tests/data/coff/expected.tsv: the GNU tic4x linker's sections and nm's symbols."""
    sections, symbols, entry = {}, {}, None
    part = None
    for line in (DATA / "coff" / "expected.tsv").read_text().splitlines():
        if line.startswith("# section"):
            part = "sections"
        elif line.startswith("# symbols"):
            part = "symbols"
        elif line.startswith("# entry"):
            part = "entry"
        elif line.startswith("#") or not line.strip():
            continue
        elif part == "sections":
            name, addr, words = line.split("\t")
            sections[name] = (int(addr, 16), [int(w, 16) for w in words.split()])
        elif part == "symbols":
            name, value = line.split("\t")
            symbols[name] = int(value, 16)
        else:
            entry = int(line.split("\t")[1], 16)
    return sections, symbols, entry


# -- placement -------------------------------------------------------------------------------------
def test_unplaced_sections_start_at_zero_in_source_order():
    r = assemble("\t.data\n\t.word 1, 2\n\t.text\n\tnop\n\t.sect \"k\"\n\t.word 3\n")
    assert [(s.name, s.address, len(s.words)) for s in r.image.sections] == \
        [(".data", 0, 2), (".text", 2, 1), ("k", 3, 1)]


def test_unplaced_sections_follow_the_placed_ones():
    src = "\t.text\n\tnop\n\t.data\n\t.word 1, 2\n\t.sect \"a\"\n\t.word 3\n\t.bss v, 4\n"
    r = assemble(src, sections={".data": 0x100, ".text": 0x10})
    got = {s.name: (s.address, len(s.words), s.bss) for s in r.image.sections}
    # placed: .text 0x10 (1 word), .data 0x100-0x101; then "a" and .bss after the highest end
    assert got == {".text": (0x10, 1, False), ".data": (0x100, 2, False),
                   "a": (0x102, 1, False), ".bss": (0x103, 4, True)}
    assert r.image.symbols["v"].value == 0x103


def test_placement_of_an_absent_section_is_ignored_and_noted():
    r = assemble("\tnop\n", sections={".vectors": 0, ".text": 0x40})
    assert r.errors == [] and r.image.sections[0].address == 0x40
    assert "placement for .vectors ignored" in r.map


def test_empty_sections_are_left_out_unless_labelled():
    r = assemble("\t.data\n\t.text\n\tnop\n\t.sect \"e\"\nend_e:\n")
    names = [s.name for s in r.image.sections]
    assert names == [".text", "e"] and r.image.symbols["end_e"].section == "e"


# -- the linked sample -----------------------------------------------------------------------------
def test_sample_program_matches_the_gnu_linker():
    sections, symbols, entry = expected_sample()
    r = assemble_file(SAMPLE, sections=SAMPLE_PLACEMENT)
    assert r.errors == []
    got = {s.name: (s.address, s.words) for s in r.image.sections}
    assert set(got) == set(sections)
    for name, (addr, words) in sections.items():
        gaddr, gwords = got[name]
        assert gaddr == addr
        # the GNU linker pads its .text with zero words at the end; the code is the same
        # word for word
        assert gwords == words[:len(gwords)]
        assert set(words[len(gwords):]) <= {0}
    assert {n: s.value for n, s in r.image.symbols.items()} == symbols
    assert r.image.entry == entry
    assert {n for n, s in r.image.symbols.items() if s.is_global} == {"start", "table", "count"}


def test_sample_through_every_output_format(tmp_path):
    for fmt in ("coff", "bin", "hex"):
        out = tmp_path / f"s.{fmt}"
        assert main([str(SAMPLE), "-o", str(out), "--format", fmt,
                     "--section", ".vectors=0", "--section", ".text=40h",
                     "--section", ".data=0x10000"]) == 0
        img = load_image(out, fmt)
        words = img.words()
        assert words[0] == 0x40 and words[0x40] == 0x50700001 and words[0x10005] == 0x01490FDB
    raw = (tmp_path / "s.bin").read_bytes()
    # from the lowest loaded address 0: word 0x40 is at byte 0x100, little-endian
    assert struct.unpack_from("<I", raw, 0x100)[0] == 0x50700001
    coff = load_image(tmp_path / "s.coff")
    assert coff.entry == 0x40 and coff.symbols["loop"].value == 0x44


def test_output_is_deterministic(tmp_path):
    a, b = tmp_path / "a.out", tmp_path / "b.out"
    args = ["--section", ".text=0x40", "--section", ".data=0x10000"]
    assert main([str(SAMPLE), "-o", str(a)] + args) == 0
    assert main([str(SAMPLE), "-o", str(b)] + args) == 0
    assert a.read_bytes() == b.read_bytes()


# -- listing and map -------------------------------------------------------------------------------
def test_listing_content():
    src = """* header comment
start:  ldi 0, r0
\t.word 1, 2
\t.space 3
K\t.set 10
\t.bss buf, 4
\t.if 0
\t.word 99
\t.endif
"""
    r = assemble(src, "l.asm", sections={".text": 0x40})
    lines = r.listing.splitlines()
    assert lines[0] == "; TMS320C3x assembler listing of l.asm"
    assert "raw binary base address (lowest loaded word address): 0x000040" in lines[1]
    body = [l for l in lines if not l.startswith(";")]
    assert body[0].split() == ["1", "*", "header", "comment"]
    assert body[1].split() == ["2", "000040", "08600000", "start:", "ldi", "0,", "r0"]
    assert body[2].split() == ["3", "000041", "00000001", ".word", "1,", "2"]
    assert body[3].split() == ["000042", "00000002"]                 # continuation row
    assert body[4].split() == ["4", "000043", ".space", "3", ";", "[3", "words]"]
    assert body[5].split() == ["5", "=0xA", "K", ".set", "10"]
    # .bss follows .text (0x40 + 6 words)
    assert body[6].split() == ["6", "000046", ".bss", "buf,", "4", ";", "[4", "words",
                               "reserved", "in", ".bss]"]
    assert body[8].split() == ["8", ".word", "99"]                    # skipped: no code


def test_map_content():
    r = assemble_file(SAMPLE, sections=SAMPLE_PLACEMENT)
    m = r.map
    assert "; entry point: 0x000040" in m
    rows = {l.split()[-2]: l.split() for l in m.splitlines() if l.strip().endswith("(placed)")}
    assert rows[".text"][:4] == ["000040", "00004A", "11", "init"]
    by_addr = m.split("SYMBOLS BY ADDRESS")[1].split("SYMBOLS BY NAME")[0].split("\n")
    names = [l.split()[-1] for l in by_addr if l.startswith("  ") and "value" not in l]
    assert names == ["reset", "start", "loop", "count", "table", "pi", "result"]
    assert "0x10001  .data        global  table" in m


def test_listing_and_map_written_even_with_errors(tmp_path, capsys):
    src = tmp_path / "bad.asm"
    src.write_text("\tnop\n\tfoo\n\tbr nowhere\n")
    lst, mp, out = tmp_path / "bad.lst", tmp_path / "bad.map", tmp_path / "bad.out"
    assert main([str(src), "-o", str(out), "--listing", str(lst), "--map", str(mp)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [f"{src}:2: unknown mnemonic 'foo'", f"{src}:3: undefined symbol 'nowhere'",
                   f"{src}: 2 errors, no output written"]
    assert lst.exists() and mp.exists() and not out.exists()


# -- command line ----------------------------------------------------------------------------------
@pytest.mark.parametrize("args, message", [
    (["-o", "x"], "the following arguments are required: source"),
    (["a.asm"], "-o/--output"),
    (["a.asm", "-o", "x", "--format", "elf"], "invalid choice"),
    (["a.asm", "-o", "x", "--section", ".text"], "expected NAME=ADDR"),
    (["a.asm", "-o", "x", "--section", ".text=zz"], "'zz' is not a number"),
    (["a.asm", "-o", "x", "--section", ".t=1", "--section", ".t=2"], "given twice"),
    (["a.asm", "-o", "x", "-D", "9x=1"], "not a symbol name"),
])
def test_bad_arguments(args, message, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_missing_source_file(tmp_path, capsys):
    assert main([str(tmp_path / "no.asm"), "-o", str(tmp_path / "o")]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_unwritable_output(tmp_path, capsys):
    src = tmp_path / "a.asm"
    src.write_text("\tnop\n")
    assert main([str(src), "-o", str(tmp_path / "no" / "dir" / "o.out")]) == 2
    assert "cannot write" in capsys.readouterr().err


def test_include_dir_and_defines_options(tmp_path):
    (tmp_path / "inc").mkdir()
    (tmp_path / "inc" / "v.inc").write_text("\t.word V\n")
    src = tmp_path / "a.asm"
    src.write_text('\t.include "v.inc"\n\t.if FLAG\n\t.word 7\n\t.endif\n')
    out = tmp_path / "a.bin"
    assert main([str(src), "-o", str(out), "--format", "bin", "-I", str(tmp_path / "inc"),
                 "-D", "V=0x12", "-D", "FLAG"]) == 0
    assert struct.unpack("<2I", out.read_bytes()) == (0x12, 7)


def test_help(capsys):
    assert main(["--help"]) == 0
    assert "--section" in capsys.readouterr().out


def test_python_dash_m_entry(tmp_path):
    import subprocess
    import sys
    src = tmp_path / "a.asm"
    src.write_text("\tnop\n\tfoo\n")
    p = subprocess.run([sys.executable, "-m", "emulator", "asm", str(src), "-o",
                        str(tmp_path / "a.out")], capture_output=True, text=True,
                       cwd=Path(__file__).resolve().parents[2])
    assert p.returncode == 2
    assert p.stderr.startswith(f"{src}:2: unknown mnemonic 'foo'")
    assert "Traceback" not in p.stderr
