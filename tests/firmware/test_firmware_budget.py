"""The 10 ms budget: cycles from each timer 0 interrupt to the IDLE that ends the tick's work
(the serial interrupts served meanwhile included), counted by whatever timing the CPU applies
(its base cycles today; the timing model with the board's wait states once it is wired
into the CPU).  Target: the worst tick at most 50 % of the 10 ms at the board clock.

Regular suite: the window from 4.4 s to 5.4 s of the robot trace (the end of calibration, 90
ticks of the full algorithm, 18 frames).  FULL_TRACES=1: every standard trace from start to end.
"""
import numpy as np
import pytest

import traces
from tests.firmware import fwharness as h

BUDGET_FRACTION = 0.5


def budget_cycles(run):
    return 10e-3 * run.clock_hz          # 166,667 cycles at 33.333 MHz (H1 = 16.667 MHz)


def check_budget(run):
    assert run.result.violations == []
    c = np.array(run.tick_cycles)
    assert len(c) >= len(run.tick_starts) - 1 > 0
    assert c.max() <= BUDGET_FRACTION * budget_cycles(run), (c.max(), np.median(c))
    return c


def test_worst_tick_within_half_the_budget():
    run = h.run_firmware("robot", 5.4, observe=True, observe_from=4.4)
    c = check_budget(run)
    # the window holds 100 ticks; the last calibration tick and the frame ticks are in it
    assert len(c) >= 99
    # ticks with a frame cost more than the others (15 fields, the checksum)
    assert c.max() > np.median(c)


@pytest.mark.skipif(not h.FULL, reason="full-length traces: set FULL_TRACES=1")
@pytest.mark.parametrize("name", sorted(traces.STANDARD))
def test_full_trace_budget(name):
    check_budget(h.run_firmware(name, observe=True))
