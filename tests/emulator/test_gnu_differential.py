"""Differential test against the GNU tic4x assembler, an independent C3x assembler.

A program of a few hundred instructions is generated from seeded random valid encodings (their
disassembly) and assembled by both assemblers; the words must agree.  Skipped when GNU as for
tic4x is not installed (Debian's binutils-source builds it: configure --target=tic4x-coff; set
TIC4X_AS to its path, or put tic4x-coff-as on PATH).
"""
from __future__ import annotations

import os
import random
import shutil
import subprocess
from pathlib import Path

import pytest

from emulator.asm import assemble
from emulator.decode import Target, decode
from emulator.disasm import text
from emulator.imagefile import load_image


def gnu_as() -> str | None:
    for cand in (os.environ.get("TIC4X_AS"), shutil.which("tic4x-coff-as"),
                 shutil.which("tic4x-as"), "/opt/tic4x/bin/tic4x-coff-as"):
        if cand and Path(cand).is_file() and os.access(cand, os.X_OK):
            return cand
    return None


GNU_AS = gnu_as()
pytestmark = pytest.mark.skipif(GNU_AS is None, reason="GNU tic4x as not installed")


def generated_program(n=400, seed=31):
    """Disassembly of n random valid words placed at consecutive addresses from 0.  Branch targets
    are written as labels inside the program (GNU as reads a bare constant that fits 16 bits as a
    raw displacement, not as an address), so words whose target falls outside are redrawn."""
    rng = random.Random(seed)
    decoded = []
    while len(decoded) < n:
        d = decode(rng.getrandbits(32), len(decoded))
        if d.illegal is not None:
            continue
        targets = [o.address for o in d.ops if isinstance(o, Target)]
        if any(t >= n for t in targets):
            continue
        decoded.append(d)
    targets = {o.address for d in decoded for o in d.ops if isinstance(o, Target)}
    labels = {t: f"L{t}" for t in targets}
    return [(f"{labels[i]}:" if i in labels else "") + "\t" + text(d, labels)
            for i, d in enumerate(decoded)]


def gnu_words(source: str, tmp: Path) -> list[int]:
    src = tmp / "prog.s"
    obj = tmp / "prog.o"
    src.write_text(source)
    p = subprocess.run([GNU_AS, "-m30", "-o", str(obj), str(src)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[:2000]
    # link at 0 so PC-relative branches to absolute addresses are resolved (in the object file
    # they are still relocations)
    out = tmp / "prog.out"
    ld = GNU_AS[:-2] + "ld"
    p = subprocess.run([ld, "-Ttext", "0", "-e", "0", "-o", str(out), str(obj)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[:2000]
    image = load_image(out)
    text_sec = [s for s in image.sections if s.name == ".text"][0]
    return list(text_sec.words)


def test_random_program_same_words_as_gnu(tmp_path):
    lines = generated_program()
    source = "\t.text\n" + "".join(f"{ln}\n" for ln in lines)
    ours = assemble(source, "prog.s", sections={".text": 0})
    assert not ours.errors, ours.errors[:5]
    mine = [w for a, w in sorted(ours.image.words().items())]
    theirs = gnu_words(source, tmp_path)[:len(mine)]
    diffs = [(i, lines[i], f"{m:08x}", f"{t:08x}") for i, (m, t) in enumerate(zip(mine, theirs))
             if m != t]
    assert not diffs, diffs[:10]


def test_vector_program_same_words_as_gnu(tmp_path):
    data = Path(__file__).resolve().parent.parent / "data" / "c3x-opcodes.tsv"
    rows = [ln.split("\t") for ln in data.read_text().splitlines() if not ln.startswith("#")]
    # PC-relative rows name their target as a number, which GNU as reads as a raw displacement
    # (the vectors were made from labels): leave those to the vector tests
    lines = [t for a, w, t in rows
             if not any(f.kind == "rel16" for f in decode(int(w, 16), int(a, 16)).form.fields)]
    source = "\t.text\n" + "".join(f"\t{ln}\n" for ln in lines)
    ours = assemble(source, "vec.s", sections={".text": 0})
    assert not ours.errors, ours.errors[:5]
    mine = [w for a, w in sorted(ours.image.words().items())]
    assert mine == gnu_words(source, tmp_path)[:len(mine)]
