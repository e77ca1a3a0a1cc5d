"""The compiled devices' fast paths (emulator/_ccore/devices.c), beyond the firmware's board run
with each switched on and off (test_ccore_switches.py): a host end's false start with host_check
on and off against the Python core, and the host ends' tick-to-seconds division."""
import pytest

from emulator import ccore

pytestmark = pytest.mark.skipif(ccore.extension() is None,
                                reason=f"compiled core: {ccore.unavailable_reason()}")


def _switches(board) -> dict:
    return board.cpu.m.board_device_state("switches", 0)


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
