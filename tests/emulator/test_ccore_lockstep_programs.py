"""The compiled core in lockstep with the Python core on real programs: the bench kernels stepped
one instruction at a time (registers, PC, cycles, instructions and the timing model's causes
after every step, untimed, timed, and timed from external memory with wait states), and the
project's firmware on the board against the robot trace, compared tick by tick for 10 s (every
register, the cycle and instruction counts, the RAM the firmware uses, the bytes at the host)."""
import pytest

from emulator import bench, ccore
from emulator.bus import RAM0_START, RAM1_START

pytestmark = pytest.mark.skipif(ccore.extension() is None,
                                reason=f"compiled core: {ccore.unavailable_reason()}")


def _state(cpu):
    return (list(cpu.r), cpu.pc, cpu.cycles, cpu.instructions, bool(cpu.idle))


def _kernel(kind, timing, waits, core, n):
    return bench.kernel(kind, n, timing, waits, core)


@pytest.mark.parametrize("kind", ["int", "float"])
@pytest.mark.parametrize("timing,waits", [(False, 0), (True, 0), (True, 2)])
def test_bench_kernels_step_by_step(kind, timing, waits):
    py = _kernel(kind, timing, waits, "python", 300)
    c = _kernel(kind, timing, waits, "c", 300)
    steps = 0
    while True:
        rp, rc = py.step(), c.step()
        assert rp == rc, steps
        assert _state(py) == _state(c), f"step {steps} pc 0x{py.pc:06x}"
        if timing and rp is None and not py.idle:
            assert py.last_causes == c.last_causes, steps
        steps += 1
        if rp is not None or py.idle:
            break
        assert steps < 20_000
    assert steps > 1000                           # the loop ran (its exit is IDLE)
    assert rp == "idle" or (py.idle and c.idle), rp


def test_firmware_on_the_board_tick_by_tick():
    from emulator.imagefile import load_image
    from firmware.build import build
    from peripherals.board import Board
    from peripherals.boardspec import DEFAULT_BOARD, load_board
    from traces import DEFAULT_TRACE
    spec = load_board(DEFAULT_BOARD)
    image = load_image(str(build()))
    boards = [Board(spec, trace=DEFAULT_TRACE, core=core) for core in ("python", "c")]
    for b in boards:
        b.load(image)
    ram = range(RAM0_START, RAM0_START + 0x800)
    ticks = 1000                                      # 10 s
    for k in range(1, ticks + 1):
        t = k * 0.01
        for b in boards:
            b.run(t, collect=False)
        p, c = (b.cpu for b in boards)
        assert _state(p) == _state(c), f"at {t:.2f} s"
        if k % 100 == 0:
            assert [boards[0].bus.peek(a) for a in ram] == [boards[1].bus.peek(a) for a in ram], t
    assert boards[0].cpu.instructions > 1_000_000
    rp, rc = (b.result(ticks * 0.01) for b in boards)
    assert len(rp.serial["uart1"]) >= 19 * 38 * 10         # 20 frames of 38 bytes a second
    assert rp.serial == rc.serial
    assert rp.leds == rc.leds and rp.violations == rc.violations == []


def test_a_machine_is_freed_by_the_collector():
    """The machine's callbacks reach back to its CPU (a cycle): the collector must free it."""
    import gc
    import weakref
    cpu = _kernel("int", True, 0, "c", 10)
    ref = weakref.ref(cpu)
    m = cpu.m
    assert any(o is m for o in gc.get_objects())   # the machine is tracked by the collector
    del m
    del cpu
    gc.collect()
    assert ref() is None


#: register stalls from ideal program memory with internal data accesses: an AR written by one
#: instruction and used for addressing by the next (the stall), the instruction after it, two
#: reads of one RAM block in one instruction, a read of the word the previous one wrote, and two
#: RAM blocks at once (the compiled core's timing_place_ix takes these while the slots are free)
STALL_LOOP = """
        .text
start:  nop
loop:   ldi ar4, ar0
        ldi ar5, ar1
        ldi *ar0++, r2 || ldi *ar1++, r3
        addi3 *ar0++, *ar1++, r4
        sti r4, *ar1
        ldi *ar1, r5
        subi 1, ar1
        sti r5, *ar1++
        ldi *-ar0(1), r6
        mpyi3 *ar0, *ar0, r7
        db ar7, loop
        idle
"""


def _stall_machine(core):
    cpu = bench._machine(STALL_LOOP, True, 0, core)
    cpu.set_reg("ar7", 40)
    cpu.set_reg("ar4", RAM0_START)
    cpu.set_reg("ar5", RAM1_START)
    for k in range(4):
        cpu.bus.poke(RAM0_START + k, 3 + k)
        cpu.bus.poke(RAM1_START + k, 100 * k + 1)
    return cpu


def test_register_stalls_from_ideal_memory_step_by_step_and_run():
    py, c = _stall_machine("python"), _stall_machine("c")
    steps = 0
    while True:
        rp, rc = py.step(), c.step()
        assert rp == rc, steps
        assert _state(py) == _state(c), f"step {steps} pc 0x{py.pc:06x}"
        if rp is None and not py.idle:
            assert py.last_causes == c.last_causes, steps
        steps += 1
        if rp is not None or py.idle:
            break
        assert steps < 5_000
    assert steps > 400
    assert py.timing.totals.get("register", 0) > 0         # the stalls happened
    ends = []
    for core in ("python", "c"):                             # the run loops, not stepped
        cpu = _stall_machine(core)
        reason = cpu.run(None)
        ends.append((reason, _state(cpu), cpu.timing.totals))
    assert ends[0] == ends[1]
    assert ends[0][0] == "idle"
