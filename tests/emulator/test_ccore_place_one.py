"""The compiled core's placement of an instruction with an external fetch and at most one data
access (emulator/_ccore/timing.c timing_place_one: the firmware's device reads and writes on the
external bus and the instructions after them) against timing_place_fx's general loops, which it
replaces for that shape: the firmware on the board, run in 10 ms steps with it on and off, must
give the same registers, cycles and instructions after every step, the same model totals, budget
log, profile, RAM and host bytes; and it must be taken.  (Both are checked against the Python
core, the reference, in test_ccore_lockstep_programs.py's board run.)"""
import pytest

from emulator import ccore
from tests.emulator.boardruns import assert_same_runs, flagged_run

pytestmark = pytest.mark.skipif(ccore.extension() is None,
                                reason=f"compiled core: {ccore.unavailable_reason()}")

SECONDS = 1.5


def _board(place_one: bool):
    return flagged_run("place_one", place_one, SECONDS)


def test_firmware_on_the_board_same_with_and_without_the_one_access_placement():
    on, steps_on = _board(True)
    off, steps_off = _board(False)
    taken_on = on.cpu.timing.state()["place_one_taken"]
    assert off.cpu.timing.state()["place_one_taken"] == 0
    assert taken_on > 0.05 * on.cpu.instructions            # the device accesses and after
    assert_same_runs(on, steps_on, off, steps_off, SECONDS)
