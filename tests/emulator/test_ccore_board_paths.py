"""The compiled devices' fast paths against the general code they stand for, on the firmware's
board (emulator/_ccore/devices.c):
  line_walk    the receivers' walks on a serial line without a break (rx_hunt: the data
               waveform alone, one index walking forward; line_levels_at: each step of the data
               waveform sets the samples from the first one at or after it) instead of the
               general searches over both waveforms (line_find_at, line_level_at);
  host_check   a host end's receiver queues no event for a character (its start-bit check and
               its finish run in host_catch_up when due) instead of a check event and a finish
               event.
Run in 10 ms steps with one switched off and on, the board must give the same registers, cycles
and instructions after every step, the same budget log, profile, RAM and host bytes; and the path
must be taken.  (The general code is checked against the Python core, the reference, in
tests/peripherals/ and test_ccore_lockstep_programs.py's board run.)"""
import pytest

from emulator import ccore
from tests.emulator.boardruns import assert_same_runs, firmware_board, run_in_steps

pytestmark = pytest.mark.skipif(ccore.extension() is None,
                                reason=f"compiled core: {ccore.unavailable_reason()}")

SECONDS = 1.5


def _switches(board) -> dict:
    return board.cpu.m.board_device_state("switches", 0)


def _run(flag: str, on: bool):
    """(board, the path's count while building it, the state after each 10 ms step)"""
    board = firmware_board("c")
    board.cpu.m.set_flag(flag, int(on))
    built = _switches(board)[f"{flag}_taken"]
    return board, built, run_in_steps(board, SECONDS, 0.01, lambda cpu: (
        list(cpu.r), cpu.pc, cpu.cycles, cpu.instructions))


@pytest.mark.parametrize("flag", ["line_walk", "host_check"])
def test_firmware_on_the_board_same_with_and_without_the_fast_path(flag):
    on, built_on, steps_on = _run(flag, True)
    off, built_off, steps_off = _run(flag, False)
    assert _switches(off)[flag] == 0 and _switches(off)[f"{flag}_taken"] == built_off
    # at least once for each character the PC received
    taken = _switches(on)[f"{flag}_taken"] - built_on
    assert taken >= len(on.result(SECONDS).serial["uart1"]) > 0
    assert_same_runs(on, steps_on, off, steps_off, SECONDS)


@pytest.mark.parametrize("on", [True, False])
def test_a_false_start_at_the_host_decodes_as_on_the_python_core(on):
    """0x55 at 4800 bd into the PC's 9600 bd (divisor 32, tests/peripherals/
    test_usart8251.py's wrong-baud case worked by hand): 0x66 with a framing error, a false start
    (the start check sees the line high), then 0xE6; the host_check path's pending check must
    drop its finish and hunt again as the check event does."""
    from peripherals.board import Board
    from peripherals.boardspec import DEFAULT_BOARD, load_board
    from tests.peripherals.test_board import assembled
    image = assembled("send.asm", BAUDDIV=32, BYTE=0x55)
    got = {}
    for core in ("python", "c"):
        board = Board(load_board(DEFAULT_BOARD), timing=False, core=core)
        if core == "c":
            board.cpu.m.set_flag("host_check", int(on))
        board.load(image)
        got[core] = board.run(0.005).serial["uart1"]
        if core == "c":
            assert (_switches(board)["host_check_taken"] > 0) is on
    assert [(b.value, b.framing_error) for b in got["python"]] == [(0x66, True), (0xE6, False)]
    assert got["c"] == got["python"]


# the host ends' times in seconds: ticks / ticks_per_s correctly rounded (Python's int / int, an
# independent reference: true division of ints rounds the exact quotient to the nearest double)
from hypothesis import given, settings, strategies as st  # noqa: E402


@settings(max_examples=3000, deadline=None)
@given(st.integers(min_value=0, max_value=2**63 - 1), st.integers(min_value=1, max_value=2**63 - 1))
def test_the_compiled_tick_ratio_is_python_true_division(a, b):
    assert ccore.extension().exact_ratio(a, b) == a / b


@pytest.mark.parametrize("a, b", [(1, 3), (2**63 - 1, 1), (2**63 - 1, 2**63 - 1), (1, 2**63 - 1),
                                  (2**53 + 1, 1), (2**54 + 3, 2), (3, 2**62), (10**18 + 1, 7)])
def test_the_compiled_tick_ratio_at_the_edges(a, b):
    assert ccore.extension().exact_ratio(a, b) == a / b
