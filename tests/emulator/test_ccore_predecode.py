"""The compiled core's predecoder cache (emulator.ccore.Predecoder): a word whose form has no
PC-relative field is decoded once and its answer shared by every address; the answers must be
the ones computed afresh at each address (Predecoder._predecode, no cache), for the GNU vectors'
words (every C3x form) and random words of every form at random addresses, and a PC-relative
branch must keep one answer per address (its target differs)."""
import random
from pathlib import Path

import pytest

from emulator import ccore, isa

from .test_ccore_lockstep import random_word

DATA = Path(__file__).resolve().parents[1] / "data"


def _words():
    out = []
    for name in ("c3x-opcodes.tsv", "c3x-addressing.tsv", "c3x-registers.tsv"):
        for line in (DATA / name).read_text().splitlines():
            if line.startswith("#") or not line.strip():
                continue
            out.append(int(line.split("\t")[1], 16))
    rng = random.Random(5)
    for f in isa.FORMS:
        for _ in range(20):
            w = random_word(rng, f)
            if w is not None:
                out.append(w)
    return out


@pytest.mark.parametrize("setting", [True, False])
def test_cached_answers_equal_fresh_ones_at_every_address(monkeypatch, setting):
    monkeypatch.setattr(ccore, "_PREDECODED", {})
    p = ccore.Predecoder(setting)
    rng = random.Random(11)
    words = _words()
    assert len(words) > 2000
    for w in words:
        for pc in (0x000100, rng.randrange(1 << 24), rng.randrange(1 << 24)):
            assert p(pc, w) == p._predecode(pc, w), (hex(pc), hex(w))
    # the cache was used: fewer entries than (address, word) pairs asked
    assert len(ccore._PREDECODED) < 2 * len(set(words))


def test_a_relative_branch_keeps_one_answer_per_address(monkeypatch):
    monkeypatch.setattr(ccore, "_PREDECODED", {})
    p = ccore.Predecoder()
    word = 0x6A000005                      # BU +5 (Bcond, PC-relative: SPRU031 13: pc + 1 + 5)
    a, b = p(0x000100, word), p(0x000200, word)
    assert a[-1][0][4] == 0x000106 and b[-1][0][4] == 0x000206
