"""The compiled core's direct placement in the external-fetch run (emulator/_ccore/cpu.c
steady_run: an instruction that leaves the steady shape, a device access or one right after it,
placed by timing_place_one without timing_cost's dispatch) against timing_cost: the firmware on
the board, run in 10 ms steps with it on and off, must give the same registers, cycles and
instructions after every step, the same model totals, budget log, profile, RAM and host bytes;
and it must be taken.  (timing_cost is checked against the Python core, the reference, in
test_ccore_lockstep_programs.py's board run.)"""
import pytest

from emulator import ccore
from tests.emulator.boardruns import assert_same_runs, flagged_run

pytestmark = pytest.mark.skipif(ccore.extension() is None,
                                reason=f"compiled core: {ccore.unavailable_reason()}")

SECONDS = 1.0
COUNTERS = {"steady_place_taken": 0}


def _board(on: bool):
    return flagged_run("steady_place", on, SECONDS)


def test_firmware_on_the_board_same_with_and_without_the_direct_placement():
    on, steps_on = _board(True)
    off, steps_off = _board(False)
    taken_on = on.cpu.timing.state()["steady_place_taken"]
    assert off.cpu.timing.state()["steady_place_taken"] == 0
    assert taken_on > 0.001 * on.cpu.instructions      # the device accesses and their neighbours
    # the same placements either way, so the same count of timing_place_one's
    assert_same_runs(on, steps_on, off, steps_off, SECONDS, COUNTERS)
