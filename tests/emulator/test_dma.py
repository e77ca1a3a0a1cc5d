"""The C31 DMA controller (emulator.onchip.Dma, SPRU031 12.3) worked by hand.

Timing without a timing model (the rules of emulator.onchip.Dma.dma_access): writing START = 11
at cycle t0 starts the first transfer at t0 + 1; a transfer is a read then a write, each 1 cycle
on internal RAM (external: read 1 + w, write 2 + w); the next transfer starts when the write
ends.  So transfer k (k = 0, 1, ...) of an internal block move runs in cycles t0 + 1 + 2k and
t0 + 2 + 2k and ends at t0 + 3 + 2k.  The emulator moves the word and updates the registers at
the transfer's first cycle (one scheduler event) and sets DINT when its write ends.  The CPU meanwhile executes NOPs (1 cycle each), so
`cpu.run(n)` stops exactly n cycles later.
"""
from __future__ import annotations

import pytest

from emulator.asm import assemble
from emulator.onchip import (DMA_CONTROL, DMA_COUNT, DMA_DECSRC, DMA_DEST, DMA_INCDST,
                             DMA_INCSRC, DMA_SOURCE, DMA_TC, DMA_TCINT, DMA_RUN, DMA_HOLD_XFER,
                             SERIAL_GLOBAL, S_XRESET, DMA_SYNC_SHIFT, SYNC_SRC)
from emulator.run import bare_reset, build_bare, load_into

SRC, DST = 0x809800, 0x809C00
DINT_IF = 1 << 10
SPIN = " .text\nstart:\n" + " nop\n" * 400


def machine(timing=False, src=SPIN, **kw):
    res = assemble(src, "t.asm", sections={".text": 0x100})
    assert not res.errors, res.errors
    bus, sched, cpu = build_bare(timing=timing, **kw)
    load_into(bus, res.image)
    bare_reset(cpu)
    cpu.pc = 0x100
    for k in range(8):
        bus.poke(SRC + k, 0x100 + k)
    return cpu


def program(cpu, control, count, src=SRC, dst=DST):
    """Write the DMA registers at the CPU's current cycle (t0)."""
    p = cpu.periph
    cpu.sched.now = cpu.cycles
    p.write(DMA_SOURCE, src)
    p.write(DMA_DEST, dst)
    p.write(DMA_COUNT, count)
    p.write(DMA_CONTROL, control)
    return cpu.cycles


def words(cpu, a, n):
    return [cpu.bus.peek(a + k) for k in range(n)]


def test_block_move_tc_tcint():
    """4 words RAM0 -> RAM1, INCSRC | INCDST | TC | TCINT, START 11 at t0 = 0: transfers end at
    3, 5, 7, 9; the counter reaches 0 with the 4th, DINT (IF bit 10) is set at 9 and TC stops
    the DMA: SPRU031 table 12-6 (p. 12-54) "when the DMA completes a transfer, the START bits
    remain in 11", and STAT 00 (held between transfers).  At cycle 6 the transfers that began at 1, 3, 5 are done
    (counter 1)."""
    cpu = machine()
    t0 = program(cpu, DMA_INCSRC | DMA_INCDST | DMA_TC | DMA_TCINT | DMA_RUN, 4)
    assert t0 == 0
    cpu.run(6)
    assert cpu.periph.dma.transfers == 3 and cpu.periph.read(DMA_COUNT) == 1
    cpu.run(20)
    assert words(cpu, DST, 5) == [0x100, 0x101, 0x102, 0x103, 0]
    p = cpu.periph
    assert (p.read(DMA_SOURCE), p.read(DMA_DEST), p.read(DMA_COUNT)) == (SRC + 4, DST + 4, 0)
    assert p.read(DMA_CONTROL) & 0xF == 0b0011                 # STAT 00, START 11
    assert cpu.r[cpu_reg("if")] & DINT_IF


def test_tc_stop_restarts_on_count_write():
    """SPRU031 table 12-6 (p. 12-54): with START 11 the DMA starts when the transfer counter is
    set to a value other than 0.  After the 2-word block (transfers end at 3 and 5) the DMA stands
    still; at cycle 20 the counter is written 2: transfers begin at 21 and 23 and move the next
    two source words (the address registers went on from the first block).  Nothing moves in
    between (transfers stays 2 from 5 to 20)."""
    cpu = machine()
    program(cpu, DMA_INCSRC | DMA_INCDST | DMA_TC | DMA_RUN, 2)
    cpu.run(20)
    assert cpu.periph.dma.transfers == 2
    cpu.sched.now = cpu.cycles
    assert cpu.cycles == 20
    cpu.periph.write(DMA_COUNT, 2)
    cpu.run(2)                                                  # to 22: the one begun at 21
    assert cpu.periph.dma.transfers == 3
    cpu.run(10)
    assert words(cpu, DST, 5) == [0x100, 0x101, 0x102, 0x103, 0]
    assert cpu.periph.read(DMA_CONTROL) & 0xF == 0b0011


def test_start_with_tc_and_zero_count_does_not_run():
    """START 11 with TC = 1 and the counter 0 starts nothing (table 12-6: it starts when the
    counter is not 0 or TC is 0); setting TC to 0 then starts it (the counter wraps)."""
    cpu = machine()
    program(cpu, DMA_INCSRC | DMA_INCDST | DMA_TC | DMA_RUN, 0)
    cpu.run(20)
    assert cpu.periph.dma.transfers == 0 and words(cpu, DST, 1) == [0]
    cpu.sched.now = cpu.cycles
    cpu.periph.write(DMA_CONTROL, DMA_INCSRC | DMA_INCDST | DMA_RUN)
    cpu.run(4)                                                  # transfers begun at 21, 23
    assert cpu.periph.dma.transfers == 2
    assert cpu.periph.read(DMA_COUNT) == 0xFFFFFFFE


def cpu_reg(name):
    from emulator.isa import REG_NUM
    return REG_NUM[name]


def test_dint_time():
    """The DINT flag appears when the 4th write ends (cycle 9), not before: run to 8 -> clear,
    to 12 -> set."""
    cpu = machine()
    program(cpu, DMA_INCSRC | DMA_INCDST | DMA_TC | DMA_TCINT | DMA_RUN, 4)
    cpu.run(8)
    assert not cpu.r[cpu_reg("if")] & DINT_IF
    cpu.run(4)
    assert cpu.r[cpu_reg("if")] & DINT_IF


def test_decrement_and_unmodified_addresses():
    """DECSRC | INCDST from SRC + 3: dest gets 0x103, 0x102, 0x101.  INCSRC | DECSRC (both):
    the source stays, every word is 0x100."""
    cpu = machine()
    program(cpu, DMA_DECSRC | DMA_INCDST | DMA_TC | DMA_RUN, 3, src=SRC + 3)
    cpu.run(30)
    assert words(cpu, DST, 3) == [0x103, 0x102, 0x101]
    assert cpu.periph.read(DMA_SOURCE) == SRC
    cpu = machine()
    program(cpu, DMA_INCSRC | DMA_DECSRC | DMA_INCDST | DMA_TC | DMA_RUN, 3)
    cpu.run(30)
    assert words(cpu, DST, 3) == [0x100] * 3 and cpu.periph.read(DMA_SOURCE) == SRC


def test_tc_off_counter_wraps_and_keeps_going():
    """TC = 0, TCINT = 1, count 2: the 2nd transfer (ending at 5) makes it 0 -> DINT; the DMA
    goes on: at cycle 8 the transfers begun at 1, 3, 5, 7 are done: counter 2 - 4 = 0xFFFFFFFE."""
    cpu = machine()
    program(cpu, DMA_INCSRC | DMA_INCDST | DMA_TCINT | DMA_RUN, 2)
    cpu.run(8)
    assert cpu.periph.dma.transfers == 4
    assert cpu.periph.read(DMA_COUNT) == 0xFFFFFFFE
    assert cpu.r[cpu_reg("if")] & DINT_IF
    assert cpu.periph.read(DMA_CONTROL) & 0xF == 0xF           # START 11, STAT 11 (busy)


def test_abort_hold_restart():
    """START 00 at cycle 4 (after the transfer ending at 3; the second began at 3): the DMA is
    reset after 2 transfers (the event at 3 already ran).  Hold (10) then restart (11): the
    block continues from the registers and completes all 4 words."""
    cpu = machine()
    program(cpu, DMA_INCSRC | DMA_INCDST | DMA_TC | DMA_RUN, 4)
    cpu.run(4)
    cpu.sched.now = cpu.cycles
    cpu.periph.write(DMA_CONTROL, 0)
    n = cpu.periph.dma.transfers
    cpu.run(20)
    assert cpu.periph.dma.transfers == n == 2
    cpu = machine()
    program(cpu, DMA_INCSRC | DMA_INCDST | DMA_TC | DMA_RUN, 4)
    cpu.run(4)
    cpu.sched.now = cpu.cycles
    cpu.periph.write(DMA_CONTROL, DMA_INCSRC | DMA_INCDST | DMA_TC | DMA_HOLD_XFER)
    cpu.run(20)
    held = cpu.periph.dma.transfers
    assert held < 4 and cpu.periph.read(DMA_CONTROL) & 0xC == 0      # STAT 00: held
    cpu.sched.now = cpu.cycles
    cpu.periph.write(DMA_CONTROL, DMA_INCSRC | DMA_INCDST | DMA_TC | DMA_RUN)
    cpu.run(30)
    assert words(cpu, DST, 4) == [0x100, 0x101, 0x102, 0x103]


def test_source_sync_on_int0():
    """SYNC = 01 (source), IE bit 16 (INT0 for the DMA): each INT0 pulse moves one word; the
    interrupt is the DMA's (IF bit 0 stays clear, DMA_SYNC_CLEARS_IF)."""
    cpu = machine()
    cpu.r[cpu_reg("ie")] = 1 << 16
    program(cpu, DMA_INCSRC | DMA_INCDST | DMA_TC | DMA_RUN | SYNC_SRC << DMA_SYNC_SHIFT, 3)
    cpu.run(20)
    assert cpu.periph.dma.transfers == 0
    for k in range(3):
        cpu.set_pin(0, 0)
        cpu.set_pin(0, 1)
        cpu.run(20)
        assert cpu.periph.dma.transfers == k + 1
        assert not cpu.r[cpu_reg("if")] & 1
    assert words(cpu, DST, 3) == [0x100, 0x101, 0x102]


def test_cycle_stealing_on_the_external_bus():
    """Timing model on, flat memory external (0 wait).  The CPU runs LDI @2000h,R0 in a loop
    from RAM0 while the DMA moves 8 words from external memory into RAM1: the DMA's bus reads
    take slots the CPU's loads want, so the run has cycles of cause "dma"; without the DMA none,
    and fewer cycles."""
    src = """ .sect "code"
start: ldi 20, ar0
l: ldi @2000h, r0
 ldi @2001h, r1
 db ar0, l
 idle
"""
    res = assemble(src, "t.asm", sections={"code": 0x809800})
    out = []
    for dma in (True, False):
        bus, sched, cpu = build_bare(timing=True, external=True)
        load_into(bus, res.image)
        bare_reset(cpu)
        cpu.pc = 0x809800
        if dma:
            program(cpu, DMA_INCSRC | DMA_INCDST | DMA_TC | DMA_RUN, 8, src=0x3000)
        assert cpu.run(10_000) == "idle"
        out.append((cpu.cycles, cpu.timing.totals.get("dma", 0)))
    (with_dma, stolen), (without, none) = out
    assert stolen > 0 and none == 0 and with_dma > without


def test_serial_port_not_connected():
    """Taking serial port 0 out of reset reports it once: the board has no serial-port wiring."""
    cpu = machine()
    cpu.periph.write(SERIAL_GLOBAL, S_XRESET)
    cpu.periph.write(SERIAL_GLOBAL, S_XRESET)
    assert len(cpu.violations) == 1 and "not connected on this board" in cpu.violations[0]


def test_cycle_stealing_same_with_the_bus_search_and_prune_either_way():
    """The cycle-stealing run above with EXT_FULL_RUN and SORTED_PRUNE on and off (the walk and
    the comprehension): the same cycles, totals (dma included) and timelines."""
    src = """ .sect "code"
start: ldi 20, ar0
l: ldi @2000h, r0
 sti r0, @2002h
 db ar0, l
 idle
"""
    res = assemble(src, "t.asm", sections={"code": 0x809800})
    out = []
    for on in (True, False):
        bus, sched, cpu = build_bare(timing=True, external=True, wait_states=1, core="python")
        load_into(bus, res.image)
        bare_reset(cpu)
        cpu.timing.ext_full_run = cpu.timing.sorted_prune = on
        cpu.pc = 0x809800
        program(cpu, DMA_INCSRC | DMA_INCDST | DMA_TC | DMA_RUN, 8, src=0x3000)
        assert cpu.run(10_000) == "idle"
        t = cpu.timing
        out.append((cpu.cycles, dict(t.totals), t._ext_hw, [dict(b) for b in t._busy],
                    [dict(b) for b in t._dma]))
    assert out[0][1].get("dma", 0) > 0
    assert out[0] == out[1]


_IDLE_DMA = r'''
import json, sys
from emulator.asm import assemble
from emulator.onchip import (DMA_CONTROL, DMA_COUNT, DMA_DEST, DMA_INCDST, DMA_RUN,
                             DMA_SOURCE)
from emulator.run import bare_reset, build_bare, load_into
res = assemble(" .text\nstart: idle\n", "t.asm", sections={".text": 0x100})
bus, sched, cpu = build_bare(timing=True, external=True, wait_states=2, core=sys.argv[1])
load_into(bus, res.image)
bare_reset(cpu)
cpu.pc = 0x100
cpu.set_reg("ie", 1 << 10)                 # EDINT (no TCINT: it never comes)
p = cpu.periph
p.write(DMA_SOURCE, 0x3000)
p.write(DMA_DEST, 0x4000)
p.write(DMA_COUNT, 5)
p.write(DMA_CONTROL, DMA_INCDST | DMA_RUN)
reason = cpu.run(int(sys.argv[2]))
sizes = [len(d) for d in cpu.timing._busy + cpu.timing._dma] if sys.argv[1] == "python" else None
print(json.dumps([reason, cpu.cycles, cpu.instructions, p.read(DMA_DEST), p.read(DMA_COUNT),
                  dict(cpu.timing.totals), sizes]))
'''


@pytest.mark.parametrize("cycles,most", [(20_000, 2_858), (200_000, 28_572)])
def test_dma_goes_on_while_the_cpu_idles_long(cycles, most):
    """Timing model on, flat memory external with 2 wait states, the CPU in IDLE for 20,000 or
    200,000 cycles (10 or 100 times the compiled core's timeline ring) while the DMA moves words
    from one external address to the next ones without TC (the counter wraps, it keeps going):
    each transfer holds the bus 1 + 2 cycles to read and 2 + 2 to write, 7, and the registers
    move at a transfer's first cycle: transfer k starts by cycle 7k + 1, so at most
    cycles / 7 + 1 have started (a few fewer if the IDLE's fetch delays the first).  Both cores
    give the same state and totals, and each finishes (each runs in a process of its own with a
    time limit: the compiled core once searched the ring for free slots for ever); the Python
    model's timelines stay small (the DMA prunes behind itself: PRUNE_EVERY accesses, 4 bus
    cycles each at most, plus _PRUNE_KEEP, per timeline)."""
    import json
    import subprocess
    import sys
    from emulator import ccore
    cores = ["python"] + (["c"] if ccore.extension() is not None else [])
    out = []
    for core in cores:
        done = subprocess.run([sys.executable, "-c", _IDLE_DMA, core, str(cycles)],
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr[-2000:]
        out.append(json.loads(done.stdout))
    reason, ran, instructions, dest, count, totals, sizes = out[0]
    assert (reason, ran, instructions) == (None, cycles, 1)
    moved = dest - 0x4000
    assert most - 8 <= moved <= most
    assert count == (5 - moved) & 0xFFFFFFFF
    from emulator.timing import _PRUNE_KEEP, PRUNE_EVERY
    assert max(sizes) <= 4 * PRUNE_EVERY + _PRUNE_KEEP, sizes
    assert all(o[:6] == out[0][:6] for o in out[1:])


def test_dma_at_the_start_of_a_timed_run_waits_for_the_first_fetch():
    """Code in external flat memory with 3 wait states, the DMA started at cycle 0 (one word
    from external memory into RAM1).  The first NOP's fetch holds the bus -2 .. 1 (1 + 3
    cycles; D 2, R 3, E 4).  The DMA's first transfer is due at 1 and runs at the instruction
    boundary, 4: its read wants 1 + 3 bus cycles from 1, finds -2 .. 1 taken and takes 2 .. 5.
    The second NOP's fetch would start at 2 (when the first entered D) and waits for 6: 6 .. 9,
    D 10, R 11, E 12 (4 cycles of cause "dma").  The same run whole, stepped, and on both
    cores (the timed loop once left the first fetch's bus cycles out of the model: a run's first
    fetch starts at cycle -2, which its "nothing pending" mark took for none)."""
    from emulator import ccore
    src = " .text\nstart:\n nop\n nop\n nop\n idle\n"
    cores = ["python"] + (["c"] if ccore.extension() is not None else [])
    for core in cores:
        for stepped in (False, True):
            cpu = machine(True, src, external=True, wait_states=3, core=core)
            program(cpu, DMA_TC | DMA_RUN, 1, src=0x3000, dst=DST)
            if stepped:
                cpu.step()
                cpu.step()
            else:
                cpu.run(5)
            assert (cpu.instructions, cpu.cycles) == (2, 12), (core, stepped)
            assert cpu.timing.totals["dma"] == 4, (core, stepped)
            # the bus cycles -2 .. 9 by owner: the DMA's read 2 .. 5, the CPU's fetches around
            if core == "python":
                from emulator.timing import RES_EXT
                busy = [cpu.timing._busy[RES_EXT].get(k, 0) for k in range(-2, 10)]
                dma = [cpu.timing._dma[RES_EXT].get(k, 0) for k in range(-2, 10)]
            else:
                busy, dma = cpu.m.timeline(0, -2, 12)          # (RES_EXT)
            assert dma == [0] * 4 + [1] * 4 + [0] * 4, (core, stepped)
            assert busy == [1] * 12, (core, stepped)
