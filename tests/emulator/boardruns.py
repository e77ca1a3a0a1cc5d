"""The firmware on the paper's board run in short steps, twice with one switch flipped, and the
two ends compared: the fast paths' equality tests (test_timing_steady, test_superblocks,
test_ccore_switches) share these."""
from emulator.bus import RAM0_START


def firmware_board(core: str, timing: bool = True):
    """The board of the default board file, the project's firmware loaded, the default trace,
    the budget log on (as the budget meter has it)."""
    from emulator.imagefile import load_image
    from firmware.build import build
    from peripherals.board import Board
    from peripherals.boardspec import DEFAULT_BOARD, load_board
    from traces import DEFAULT_TRACE
    board = Board(load_board(DEFAULT_BOARD), trace=DEFAULT_TRACE, core=core, timing=timing)
    board.load(load_image(str(build())))
    board.cpu.enable_budget_log()
    return board


def run_in_steps(board, seconds: float, step_s: float, state) -> list:
    """Run to `seconds` in steps of `step_s`; state(cpu) after each."""
    steps = []
    for k in range(1, round(seconds / step_s) + 1):
        board.run(k * step_s, collect=False)
        steps.append(state(board.cpu))
    return steps


def assert_same_runs(on, steps_on, off, steps_off, seconds: float, counters=None) -> None:
    """Two boards run the same way (run_in_steps) the same: the state after every step, the timing model's totals,
    its state but for `counters` (the switches' own counts, as {name: 0}) when given, and the
    ends (assert_same_end)."""
    first = next((i for i, (a, b) in enumerate(zip(steps_on, steps_off)) if a != b), None)
    assert first is None, f"step {first}"
    assert len(steps_on) == len(steps_off) > 0
    assert on.cpu.timing.totals == off.cpu.timing.totals
    if counters is not None:
        assert on.cpu.timing.state() | counters == off.cpu.timing.state() | counters
    assert_same_end(on, off, seconds)


def assert_same_end(on, off, seconds: float, profile=lambda cpu: cpu.take_profile()) -> None:
    """The budget log, the profile, RAM block 0 and the host's bytes the same on both boards
    (and bytes there were)."""
    assert on.cpu.take_log() == off.cpu.take_log()
    assert profile(on.cpu) == profile(off.cpu)
    ram = range(RAM0_START, RAM0_START + 0x800)
    assert [on.bus.peek(a) for a in ram] == [off.bus.peek(a) for a in ram]
    rp, ro = on.result(seconds), off.result(seconds)
    assert rp.serial == ro.serial and len(rp.serial["uart1"]) > 0
