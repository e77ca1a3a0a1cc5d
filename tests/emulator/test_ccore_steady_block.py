"""The compiled core's external-fetch run (emulator/_ccore/cpu.c steady_run: the lean loop's
instructions fetched from external memory, the steady shape timed inline) against the lean loop
it replaces: the firmware on the board, run in 10 ms steps with it on and off, must give the same
registers, cycles and instructions after every step, the same model totals, budget log, profile,
RAM and host bytes; and it must be taken.  (The lean loop is checked against the Python core, the
reference, in test_ccore_lockstep_programs.py's board run.)"""
import pytest

from emulator import ccore
from tests.emulator.boardruns import assert_same_runs, flagged_run

pytestmark = pytest.mark.skipif(ccore.extension() is None,
                                reason=f"compiled core: {ccore.unavailable_reason()}")

SECONDS = 1.5


def _board(on: bool, timing: bool = True):
    return flagged_run("steady_block", on, SECONDS, timing)


def test_firmware_on_the_board_same_with_and_without_the_external_fetch_run():
    on, steps_on = _board(True)
    off, steps_off = _board(False)
    taken_on = on.cpu.timing.state()["steady_block_taken"]
    assert off.cpu.timing.state()["steady_block_taken"] == 0
    assert taken_on > 0.5 * on.cpu.instructions             # the firmware's straight line
    counters = {"steady_block_taken": 0, "steady_place_taken": 0}   # its direct placement too
    assert_same_runs(on, steps_on, off, steps_off, SECONDS, counters)
