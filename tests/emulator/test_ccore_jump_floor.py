"""The compiled core's timing_jump (emulator/_ccore/timing.c: the pipeline jumps past the whole
ring window at a wake-up from IDLE) clearing the rings only from the cycle the last jump went to
(less 2, the fetch's earliest start) instead of from the window's start: the firmware on the
board, which idles between its interrupts, run in 10 ms steps with it on and off, must give the
same registers, cycles and instructions after every step, the same model totals, budget log,
profile, RAM and host bytes; and it must be taken.  (The cleared rings are checked against the
Python core, the reference, in test_ccore_lockstep_programs.py's board run.)"""
import pytest

from emulator import ccore
from tests.emulator.boardruns import assert_same_runs, flagged_run

pytestmark = pytest.mark.skipif(ccore.extension() is None,
                                reason=f"compiled core: {ccore.unavailable_reason()}")

SECONDS = 1.0
COUNTERS = {"jump_floor_taken": 0}


def test_firmware_on_the_board_same_with_and_without_the_jump_floor():
    on, steps_on = flagged_run("jump_floor", True, SECONDS)
    off, steps_off = flagged_run("jump_floor", False, SECONDS)
    taken_on = on.cpu.timing.state()["jump_floor_taken"]
    assert off.cpu.timing.state()["jump_floor_taken"] == 0
    assert taken_on > 100                  # the firmware wakes from IDLE about 900 times a second
    assert_same_runs(on, steps_on, off, steps_off, SECONDS, COUNTERS)
