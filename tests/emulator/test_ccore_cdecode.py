"""The compiled core's predecoder (emulator/_ccore/decode.c c_predecode, tables generated from
emulator/isa.py) against the reference, emulator.ccore.Predecoder (emulator/decode.py's decoder
and timing.instr_timing): the same answer - handler, cycles, condition, flags, register groups,
timing base, operands - for the GNU vectors' words (every C3x form), random words of every form
and random words (illegal ones among them), at random addresses, with both settings of
dbcond_ar_in_decode; and a board run with it on decodes nothing in Python."""
import random

import pytest

from emulator import ccore
from emulator.bus import Bus
from emulator.sched import Scheduler

from .test_ccore_predecode import _words

pytestmark = pytest.mark.skipif(ccore.extension() is None,
                                reason=f"compiled core: {ccore.unavailable_reason()}")


def _machine():
    return ccore.CCPU(Bus(), Scheduler(40e6)).m


@pytest.mark.parametrize("setting", [True, False])
def test_c_answers_equal_the_python_predecoders(setting):
    m = _machine()
    p = ccore.Predecoder(setting)
    rng = random.Random(17)
    words = _words() + [rng.getrandbits(32) for _ in range(3000)]
    assert len(words) > 5000
    illegal = 0
    for w in words:
        for pc in (0x000100, rng.randrange(1 << 24)):
            want = p._predecode(pc, w)
            assert m.predecode_c(pc, w, setting) == want, (hex(pc), hex(w))
            illegal += want[0] == ccore._ILLEGAL_HANDLER
    assert illegal > 100                     # the random words try the illegal answers too


def test_a_relative_branch_gets_its_target_and_idle_its_flag():
    m = _machine()
    # BU +5 (Bcond, PC-relative: SPRU031 13: pc + 1 + 5); BUD +5 (delayed: pc + 3 + 5)
    assert m.predecode_c(0x000100, 0x6A000005, True)[-1][0][4] == 0x000106
    assert m.predecode_c(0x000100, 0x6A200005, True)[-1][0][4] == 0x000108
    assert m.predecode_c(0, ccore.IDLE_WORD, True)[3] & ccore.OPF_IDLE


def test_the_board_decodes_in_c():
    from tests.emulator.boardruns import firmware_board
    board = firmware_board("c")
    board.run(0.05, collect=False)
    assert board.cpu.timing.state()["c_predecoded"] > 500
    assert board.cpu._pre.count == 0
