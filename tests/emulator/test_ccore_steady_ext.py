"""The compiled core's placement of a device access from the steady shape (emulator/_ccore/cpu.c
steady_ext_place: an instruction fetched from external memory with the bus free from its fetch on
and one external data read or write, placed without timing_place_one's slot searches) against
timing_place_one (the direct placement's general case): the firmware on the board, run in 10 ms
steps with it on and off, must give the same registers, cycles and instructions after every step,
the same model totals and state (its counts too: it counts as the direct placement it replaces),
budget log, profile, RAM and host bytes; and it must be taken.  (timing_place_one is checked
against timing_cost in test_ccore_steady_place.py, timing_cost against the Python core, the
reference, in test_ccore_lockstep_programs.py's board run.)"""
import pytest

from emulator import ccore
from tests.emulator.boardruns import assert_same_runs, flagged_run

pytestmark = pytest.mark.skipif(ccore.extension() is None,
                                reason=f"compiled core: {ccore.unavailable_reason()}")

SECONDS = 1.0


def _board(on: bool):
    return flagged_run("steady_ext", on, SECONDS)


def test_firmware_on_the_board_same_with_and_without_the_steady_device_access_placement():
    on, steps_on = _board(True)
    off, steps_off = _board(False)
    assert off.cpu.m.steady_ext_taken() == 0
    # the device accesses the firmware makes from its straight line: well over one in a
    # thousand instructions (the serial port, the ADC and compass ports)
    assert on.cpu.m.steady_ext_taken() > 0.001 * on.cpu.instructions
    assert_same_runs(on, steps_on, off, steps_off, SECONDS, counters={})
