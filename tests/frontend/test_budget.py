"""The budget meter (frontend/budget.py) against hand counts.

Cycle counts of the instruction table, SPRU031 chapter 13 "Cycles": NOP 1, RPTS 4, RETIcond 4,
BR 4, IDLE 1, LDI/LSH/STI/OR 1; the CPU's interrupt entry is its setting
emulator.cpu.INTERRUPT_ENTRY_CYCLES (4).  The board's CPU is run without a timing model
(cpu.timing = None) so that these table counts are what it charges.
"""
import pytest

from emulator import cpu as cpu_mod
from frontend.budget import (BudgetMeter, budget_cycles, budget_line, median, percentile,
                             uart_utilisation)
from peripherals.board import Board

from .conftest import assembled

ENTRY = cpu_mod.INTERRUPT_ENTRY_CYCLES
NOPS = 100
PERIOD = 1000                       # timer counts; the timer counts at H1 / 2 -> 2000 cycles


def test_budget_cycles_is_10_ms_of_h1():
    # H1 = 33 333 333 Hz / 2 = 16 666 666.5 Hz; x 0.01 s = 166 666.665 -> 166 667
    assert budget_cycles(16_666_666.5) == 166_667
    assert budget_cycles(20e6) == 200_000          # a 40 MHz CLKIN


def test_median_and_nearest_rank_percentile_by_hand():
    assert median([5, 1, 3]) == 3
    assert median([4, 1, 3, 2]) == 2.5             # (2 + 3) / 2
    assert median([2, 4]) == 3
    v = list(range(1, 201))                        # 1..200
    assert percentile(v, 99) == 198                # ceil(0.99 x 200) = 198th value
    assert percentile([7], 99) == 7
    assert percentile(list(range(1, 101)), 99) == 99
    assert percentile([], 99) == 0


def _tick_board(nops=NOPS):
    image = assembled("tick.asm", PERIOD=PERIOD, NOPS=nops)
    b = Board(trace=None)
    b.cpu.timing = None
    b.load(image)
    return b, image


def test_tick_cycles_routines_and_latency_by_hand():
    """Each tick: entry 4 + RPTS 4 + 100 NOP + RETI 4, then back in the main loop BR 4 + IDLE 1
    = 117 cycles.  The timer matches every 2 x 1000 = 2000 cycles from its GO (cycle 6, the 7th
    instruction), so in 10 500 cycles the ticks start near 2 006, 4 006, ..., 10 006: five, the
    fifth ending at 10 123 < 10 500 (the sixth would start near 12 006)."""
    b, image = _tick_board()
    meter = BudgetMeter(b.cpu, image)
    r = b.run(10_500 / b.spec.clock_hz)
    tick = ENTRY + 4 + NOPS + 4 + 4 + 1
    assert tick == 117
    assert [t.cycles for t in meter.ticks] == [tick] * 5
    starts = [t.start for t in meter.ticks]
    assert [s2 - s1 for s1, s2 in zip(starts, starts[1:])] == [2000] * 4
    assert 2000 < starts[0] < 2010
    # idle CPU: the interrupt is taken at the match, the routine starts ENTRY cycles later
    assert meter.latencies == [ENTRY] * 5
    rep = meter.report(r, b.spec)
    assert rep["ticks"] == 5 and rep["missed_ticks"] == 0
    assert rep["min_cycles"] == rep["median_cycles"] == rep["p99_cycles"] == rep["max_cycles"] \
        == tick
    assert rep["budget_cycles"] == 166_667
    assert rep["headroom"] == pytest.approx(1 - 117 / 166_667, abs=1e-6)
    assert rep["worst_tick_t"] == pytest.approx(starts[0] / b.spec.clock_hz, abs=1e-9)
    # label to next label, calls excluded: isr = RPTS 4 + 100 NOP + RETI 4 per tick; loop = the
    # first IDLE (1) + BR 4 + IDLE 1 per tick; start = 9 one-cycle instructions
    routines = rep["routines"]
    assert routines["isr"] == 5 * 108
    assert routines["loop"] == 1 + 5 * 5
    assert routines["start"] == 9
    assert routines["(interrupt entry)"] == 5 * ENTRY
    assert rep["busy_cycles"] == sum(routines.values())
    assert rep["cycles_by_cause"]["base"] == rep["busy_cycles"]
    assert rep["interrupt_latency"]["max_cycles"] == ENTRY
    assert budget_line(rep).startswith("worst 117 of 166,667 cycles (0.1 %), median 117 (0.1 %)")


def test_a_tick_longer_than_its_period_is_one_long_tick_with_missed_ticks():
    """2 500 NOPs: entry 4 + RPTS 4 + 2500 + RETI 4 = 2512 cycles > the 2000-cycle period, so
    the next TINT0 is already pending at RETI and taken at once, before the main loop's IDLE (the
    IF bit holds one request however many matches came): the routines run back to back from the
    first match (about cycle 2 006) and the tick never reaches IDLE.  Entries at 2 006 + 2 512 k
    < 200 000: k = 0..78, 79 entries = 1 tick + 78 missed.  The run (200 000 cycles) is longer
    than the budget (166 667), so the open tick is counted, unfinished, up to the end."""
    b, image = _tick_board(nops=2500)
    meter = BudgetMeter(b.cpu, image)
    r = b.run(200_000 / b.spec.clock_hz)
    assert meter.ticks == []
    assert meter.missed_ticks == 78
    rep = meter.report(r, b.spec)
    assert rep["ticks"] == 1 and rep["max_cycles"] > 166_667
    start = round(rep["worst_tick_t"] * b.spec.clock_hz)
    assert 2000 < start < 2010
    assert rep["max_cycles"] == r.cycles - start
    assert "78 ticks missed" in budget_line(rep)


def test_uart_utilisation_by_hand():
    """760 bytes of 10 bit cells (8N1) at 9600 bd in 1 s: 7600 / 9600 = 79.17 %."""
    from peripherals.board import RunResult, SerialByte
    from peripherals.boardspec import load_board
    spec = load_board()
    res = RunResult(1.0, 0, 0, None, {"uart1": [SerialByte(0.0, "uart1", 0)] * 760,
                                      "uart2": []})
    u = uart_utilisation(res, spec, 1.0)
    assert u["uart1"]["utilisation"] == pytest.approx(7600 / 9600, abs=1e-6)
    assert u["uart1"]["bits_per_char"] == 10
    assert u["uart2"]["utilisation"] == 0


def test_cycles_by_cause_come_from_the_timing_model_when_the_cpu_has_one():
    """With cpu.timing the causes are the model's totals; every cycle the CPU spent busy is in
    exactly one cause, so they add up to the busy cycles (instructions + interrupt entries)."""
    from emulator.timing import TimingModel, TimingSettings
    b, image = _tick_board()
    b.cpu.timing = TimingModel(TimingSettings())
    meter = BudgetMeter(b.cpu, image)
    r = b.run(10_500 / b.spec.clock_hz)
    rep = meter.report(r, b.spec)
    assert rep["cycles_by_cause_source"].startswith("timing model")
    assert set(rep["cycles_by_cause"]) == {"base", "branch", "register", "memory", "wait"}
    assert sum(rep["cycles_by_cause"].values()) == rep["busy_cycles"]
    assert rep["ticks"] == 5
    # code in the 2-wait-state EPROM: every tick costs more than its 117 table cycles
    assert rep["min_cycles"] > 117
