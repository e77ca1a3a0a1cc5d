"""The compiled devices' walks on a serial line without a break (emulator/_ccore/devices.c
rx_hunt and line_levels_at: the data waveform alone, one index walking forward) against the
general searches they replace (line_find_at, line_level_at over both waveforms): the firmware on
the board, run in 10 ms steps with them on and off, must give the same registers, cycles and
instructions after every step, the same budget log, profile, RAM and host bytes; and they must be
taken.  (The general searches are checked against the Python core, the reference, in
tests/peripherals/ and test_ccore_lockstep_programs.py's board run.)"""
import pytest

from emulator import ccore
from tests.emulator.boardruns import assert_same_end, firmware_board, run_in_steps

pytestmark = pytest.mark.skipif(ccore.extension() is None,
                                reason=f"compiled core: {ccore.unavailable_reason()}")

SECONDS = 1.5


def _switches(board) -> dict:
    return board.cpu.m.board_device_state("switches", 0)


def _run(on: bool):
    """(board, the walks taken while building it, the state after each 10 ms step)"""
    board = firmware_board("c")
    board.cpu.m.set_flag("line_walk", int(on))
    built = _switches(board)["line_walk_taken"]
    return board, built, run_in_steps(board, SECONDS, 0.01, lambda cpu: (
        list(cpu.r), cpu.pc, cpu.cycles, cpu.instructions))


def test_firmware_on_the_board_same_with_and_without_the_line_walks():
    on, built_on, steps_on = _run(True)
    off, built_off, steps_off = _run(False)
    assert _switches(off) == {"line_walk": 0, "line_walk_taken": built_off}
    # a hunt and a decode per character the PC received at least
    taken = _switches(on)["line_walk_taken"] - built_on
    assert taken > 2 * len(on.result(SECONDS).serial["uart1"]) > 0
    first = next((i for i, (a, b) in enumerate(zip(steps_on, steps_off)) if a != b), None)
    assert first is None, f"step {first}"
    assert on.cpu.timing.totals == off.cpu.timing.totals
    assert_same_end(on, off, SECONDS)
