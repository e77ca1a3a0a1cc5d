"""One test per row of the timing table (`emulator.timing.RULES`), with TI's own chapter-8 examples.

Every test gives a short TI-syntax sequence, the memory it runs from, the wait states and the exact
cycle count worked out by hand from the rule (the working is in the docstring).  The sequences are
assembled with our assembler and decoded; the first part drives `TimingModel` directly with
hand-built access lists (the CPU is not involved), so these must pass now.  The second part runs the
same sequences on the CPU and skips until the CPU hands its accesses to a timing model
(`emulator.cpu.TIMING_ACCESSES`, see docs/timing.md).

Conventions of the hand working: "E at n" is the cycle in which an instruction's execute stage
finishes; an instruction's cost is its E minus the previous instruction's E.  The model starts as if
straight-line internal code had just run (the previous instruction finished E at cycle 0).
Internal code lives in RAM block 0 (0x809800), external code at 0x001000, external data at
0x002000, RAM block 1 data at 0x809C00.
"""
from __future__ import annotations

import pytest

from emulator.asm import assemble
from emulator.decode import decode
from emulator.timing import (FETCH, READ, RULE_IDS, WRITE, InstructionCache, TimingModel,
                             TimingSettings, combine_wait, instr_timing, GROUP_AR, GROUP_DP,
                             GROUP_SP)

INT_CODE = 0x809800
EXT_CODE = 0x001000
EXT_DATA = 0x002000
RAM0_DATA = 0x809A00
RAM1_DATA = 0x809C00
PERIPH = 0x808020


def prog(src: str, org: int):
    """Assemble TI-syntax `src` at `org` and decode every word (address -> Decoded, in order)."""
    r = assemble(' .sect ".text"\n' + src, sections={".text": org})
    assert not r.errors, r.errors
    sec = r.image.sections[0]
    return [decode(w, sec.address + i) for i, w in enumerate(sec.words)]


def fetch(d, external=False, wait=0):
    return (d.address, FETCH, wait, external)


def run(model, stream):
    """stream: (decoded, accesses[, taken]) in execution order -> list of per-instruction cycles."""
    out = []
    for item in stream:
        d, acc = item[0], item[1]
        taken = item[2] if len(item) > 2 else True
        out.append(model.cost(d, d.address, acc, taken)[0])
    return out


def straight(src, org=INT_CODE, external=False, wait=0, data=None, settings=None, order=None):
    """Run `src` as straight-line code (or in `order`, a list of instruction indexes).  `data`
    maps an instruction index to its operand accesses.  Returns (per-instruction cycles, model)."""
    ds = prog(src, org)
    model = TimingModel(settings or TimingSettings())
    data = data or {}
    stream = []
    for i in (order if order is not None else range(len(ds))):
        stream.append((ds[i], [fetch(ds[i], external, wait)] + list(data.get(i, ()))))
    return run(model, stream), model


def ext_r(a=EXT_DATA, w=0):
    return (a, READ, w, True)


def ext_w(a=EXT_DATA, w=0):
    return (a, WRITE, w, True)


def int_r(a):
    return (a, READ, 0, False)


def int_w(a):
    return (a, WRITE, 0, False)


RULE_TESTS: dict[str, str] = {}


def rule(rid):
    def deco(fn):
        assert rid in RULE_IDS, rid
        RULE_TESTS[rid] = fn.__name__
        return fn
    return deco


# ------------------------------------------------------------------------------------------------
# base costs
# ------------------------------------------------------------------------------------------------
@rule("base.single")
def test_base_single():
    """Four NOPs from internal RAM, no operands: 1 cycle each (SPRU031 8.1) -> 4."""
    cyc, _ = straight(" NOP\n NOP\n NOP\n NOP\n")
    assert cyc == [1, 1, 1, 1]


@rule("base.parallel")
def test_base_parallel():
    """MPYF3 *AR0,*AR1,R0 || ADDF3 R2,R3,R2 from RAM0, operands in RAM0 and RAM1: each block sees
    at most two accesses in a cycle (RAM0: the operand and one fetch) -> 1 cycle."""
    cyc, _ = straight(" MPYF3 *AR0,*AR1,R0\n|| ADDF3 R2,R3,R2\n NOP\n",
                      data={0: [int_r(RAM0_DATA), int_r(RAM1_DATA)]})
    assert cyc == [1, 1]


@rule("base.rpts")
def test_base_rpts():
    """RPTS 3 ; NOP ; NOP: RPTS 4 cycles (flush), the NOP fetched once and executed 3 + 1 = 4
    times at 1 cycle, then the next NOP 1: 4 + 4 + 1 = 9."""
    ds = prog(" RPTS 3\n NOP\n NOP\n", INT_CODE)
    m = TimingModel()
    stream = [(ds[0], [fetch(ds[0])]), (ds[1], [fetch(ds[1])])]
    stream += [(ds[1], [])] * 3                       # repeats: no fetch
    stream += [(ds[2], [fetch(ds[2])])]
    cyc = run(m, stream)
    assert cyc == [4, 1, 1, 1, 1, 1] and sum(cyc) == 9


@rule("base.rptb")
def test_base_rptb():
    """RPTB L ; NOP ; L: NOP with RC = 1 (two passes): RPTB 4, then NOP, NOP, NOP, NOP (the jump
    from RE back to RS is a plain sequential fetch): 4 + 4 = 8."""
    cyc, _ = straight(" RPTB L\n NOP\nL: NOP\n", order=[0, 1, 2, 1, 2])
    assert cyc == [4, 1, 1, 1, 1]


@rule("base.lopower")
def test_base_lopower():
    """LOPOWER itself is a 1-cycle instruction; the slow clock is the CPU's: H1 = CLKIN/16 instead
    of CLKIN/2, so each cycle lasts 16 / 2 = 8 nominal cycles."""
    cyc, _ = straight(" LOPOWER\n NOP\n")
    assert cyc == [1, 1]
    cpu = pytest.importorskip("emulator.cpu")
    assert cpu.LOPOWER_FACTOR == 16 // 2


@rule("base.idle")
def test_base_idle():
    """IDLE 1 cycle; the interrupt that wakes it: entry 4 (interrupt_entry_cycles) + 0
    (idle_wakeup_cycles) = 4; with idle_wakeup_cycles = 2: 6."""
    ds = prog(" IDLE\n", INT_CODE)
    m = TimingModel()
    assert run(m, [(ds[0], [fetch(ds[0])])]) == [1]
    assert m.wake([(0x000001, READ, 0, True)])[0] == 4
    m2 = TimingModel(TimingSettings(idle_wakeup_cycles=2))
    run(m2, [(ds[0], [fetch(ds[0])])])
    assert m2.wake([(0x000001, READ, 0, True)])[0] == 6


# ------------------------------------------------------------------------------------------------
# branch conflicts (TI example 8-1 and 8-2)
# ------------------------------------------------------------------------------------------------
TI_8_1 = """ BR THREE
 MPYF R0,R1
 ADDF R2,R3
 SUBF R4,R5
 AND R6,R7
THREE: MPYF R0,R1
"""


@rule("branch.standard")
def test_ti_example_8_1_standard_branch():
    """SPRU031 example 8-1: BR THREE; the four instructions after it are not executed; MPYF at
    THREE is fetched after the branch completes.  TI: the branch takes 4 cycles (3 lost to the
    flush), then MPYF 1: BR + MPYF = 5.  Bcond (taken) and DBcond (taken) are the same class: 4."""
    cyc, m = straight(TI_8_1, order=[0, 5])
    assert cyc == [4, 1]
    assert m.totals["branch"] == 3
    cyc, _ = straight(" BNZ L\n NOP\nL: NOP\n", order=[0, 2])
    assert cyc == [4, 1]
    cyc, _ = straight(" DB AR0,L\n NOP\nL: NOP\n", order=[0, 2])
    assert cyc == [4, 1]


@rule("branch.call")
def test_branch_call():
    """CALL L (push to RAM1 stack) 4 cycles; CALLNZ L taken 5 cycles (SPRU031 13)."""
    ds = prog(" CALL L\n CALLNZ L\nL: NOP\n", INT_CODE)
    m = TimingModel()
    cyc = run(m, [(ds[0], [fetch(ds[0]), int_w(RAM1_DATA)]), (ds[2], [fetch(ds[2])]),
                  (ds[1], [fetch(ds[1]), int_w(RAM1_DATA)]), (ds[2], [fetch(ds[2])])])
    assert cyc == [4, 1, 5, 1]


@rule("branch.return")
def test_branch_return():
    """RETSU (pop from RAM1) 4, RETIU 4 (SPRU031 13)."""
    ds = prog(" RETSU\n RETIU\n NOP\n", INT_CODE)
    m = TimingModel()
    cyc = run(m, [(ds[0], [fetch(ds[0]), int_r(RAM1_DATA)]), (ds[2], [fetch(ds[2])]),
                  (ds[1], [fetch(ds[1]), int_r(RAM1_DATA)]), (ds[2], [fetch(ds[2])])])
    assert cyc == [4, 1, 4, 1]


@rule("branch.trap")
def test_branch_trap():
    """TRAPU 1 (vector read from external 0x21, PC push to RAM1) 5 cycles (SPRU031 13)."""
    ds = prog(" TRAPU 1\n NOP\n", INT_CODE)
    m = TimingModel()
    cyc = run(m, [(ds[0], [fetch(ds[0]), (0x21, READ, 0, True), int_w(RAM1_DATA)]),
                  (ds[1], [fetch(ds[1])])])
    assert cyc == [5, 1]


TI_8_2 = """ BRD THREE
 MPYF R0,R1
 ADDF R2,R3
 SUBF R4,R5
 AND R6,R7
THREE: MPYF R0,R1
"""


@rule("branch.delayed")
def test_ti_example_8_2_delayed_branch():
    """SPRU031 example 8-2: BRD THREE; MPYF, ADDF, SUBF execute; AND does not; MPYF at THREE is
    fetched after SUBF.  No flush: BRD 1 + 3 slots + MPYF = 5 cycles, 1 each."""
    cyc, m = straight(TI_8_2, order=[0, 1, 2, 3, 5])
    assert cyc == [1, 1, 1, 1, 1]
    assert m.totals["branch"] == 0


@rule("branch.untaken")
def test_branch_untaken():
    """BNZ L with Z set (not taken): TI's Cycles entry is 4 -> 4 by default; with
    untaken_branch_flushes = False: 1.  The next instruction 1 either way."""
    ds = prog(" BNZ L\nL: NOP\n", INT_CODE)
    for flag, want in ((True, [4, 1]), (False, [1, 1])):
        m = TimingModel(TimingSettings(untaken_branch_flushes=flag))
        assert run(m, [(ds[0], [fetch(ds[0])], False), (ds[1], [fetch(ds[1])])]) == want


@rule("branch.refetch")
def test_branch_refetch_wait():
    """BR from RAM0 to a target in external memory with 2 wait states: BR's execute covers cycles
    1-4; the target fetch starts 2 cycles before the end (cycle 2) and takes 1 + 2 cycles (2-4),
    D 5, R 6, E 7: target 3 cycles.  BR + target = 4 + 3 = 7."""
    br = prog(" BR 1000h\n", INT_CODE)[0]
    tgt = prog(" NOP\n", EXT_CODE)[0]
    m = TimingModel()
    assert run(m, [(br, [fetch(br)]), (tgt, [fetch(tgt, True, 2)])]) == [4, 3]


# ------------------------------------------------------------------------------------------------
# register conflicts (TI example 8-3)
# ------------------------------------------------------------------------------------------------
@rule("register.next")
def test_ti_example_8_3_register_conflict():
    """SPRU031 example 8-3: LDI 7,AR1 then LDI *AR1,R0: the decode of the second waits until the
    first has executed: LDI E at 1; the next decode at 2 (not 0), R 3, E 4: 2 cycles lost ->
    1 + 3.  The same with DP (LDP then a direct read) and SP (LDI to SP, then PUSH)."""
    cyc, m = straight(" LDI 7,AR1\n LDI *AR1,R0\n", data={1: [int_r(RAM1_DATA)]})
    assert cyc == [1, 3]
    assert m.totals["register"] == 2
    cyc, _ = straight(" LDP 2000h\n LDI @20h,R0\n", data={1: [int_r(RAM1_DATA)]})
    assert cyc == [1, 3]
    cyc, _ = straight(" LDI 100,SP\n PUSH R0\n", data={1: [int_w(RAM1_DATA)]})
    assert cyc == [1, 3]


@rule("register.second")
def test_register_conflict_second():
    """LDI 7,AR1 ; NOP ; LDI *AR1,R0: LDI E at 1, NOP E at 2, the third's decode may not run before
    cycle 2 (instead of 1): R 3, E 4 -> 1 + 1 + 2."""
    cyc, _ = straight(" LDI 7,AR1\n NOP\n LDI *AR1,R0\n", data={2: [int_r(RAM1_DATA)]})
    assert cyc == [1, 1, 2]


@rule("register.arau")
def test_register_arau_no_conflict():
    """LDI *AR1++,R0 ; LDI *AR1,R1: the AR1 update is the ARAU's, in decode: no conflict -> 1 + 1.
    PUSH R0 ; PUSH R1: SP updated in decode: 1 + 1."""
    cyc, _ = straight(" LDI *AR1++,R0\n LDI *AR1,R1\n",
                      data={0: [int_r(RAM1_DATA)], 1: [int_r(RAM1_DATA)]})
    assert cyc == [1, 1]
    cyc, _ = straight(" PUSH R0\n PUSH R1\n", data={0: [int_w(RAM1_DATA)], 1: [int_w(RAM1_DATA)]})
    assert cyc == [1, 1]


@rule("register.dbcond")
def test_register_dbcond():
    """LDI 3,AR0 ; DB AR0,L (taken): DB decodes 2 cycles late (AR0 written in execute), then its 4
    cycles: 1 + 6.  With dbcond_ar_in_decode = False: 1 + 4."""
    assert straight(" LDI 3,AR0\n DB AR0,L\nL: NOP\n", order=[0, 1])[0] == [1, 6]
    s = TimingSettings(dbcond_ar_in_decode=False)
    assert straight(" LDI 3,AR0\n DB AR0,L\nL: NOP\n", order=[0, 1], settings=s)[0] == [1, 4]


@rule("register.after_flush")
def test_register_after_flush():
    """LDI 7,AR1 ; BR L ; L: LDI *AR1,R0: LDI E at 1; BR E 2-5; the target decodes at 5, after
    AR1 is written: no stall -> 1 + 4 + 1."""
    cyc, _ = straight(" LDI 7,AR1\n BR L\nL: LDI *AR1,R0\n", data={2: [int_r(RAM1_DATA)]})
    assert cyc == [1, 4, 1]


# ------------------------------------------------------------------------------------------------
# memory conflicts
# ------------------------------------------------------------------------------------------------
@rule("memory.external_one")
def test_memory_external_one_per_cycle():
    """Internal code: STI R0,@ext ; LDI @ext,R1.  The store holds the bus in cycles 1-2 (execute
    done at 1); the load's read (its R stage at cycle 1) must wait for cycle 3, E 4 -> 1 + 3."""
    cyc, m = straight(" STI R0,@0\n LDI @0,R1\n", data={0: [ext_w()], 1: [ext_r()]})
    assert cyc == [1, 3]
    assert m.totals["memory"] == 2


@rule("memory.fetch_vs_data")
def test_memory_fetch_vs_data():
    """Code in external memory (0 wait), each instruction LDI @ext,R0: every instruction needs two
    bus cycles (its fetch and its operand) on the one bus, so in steady state each costs 2: the
    cost of 10 minus the cost of 6 is 4 x 2 = 8."""
    def total(n):
        src = " LDI @0,R0\n" * n
        cyc, _ = straight(src, EXT_CODE, external=True, data={i: [ext_r()] for i in range(n)})
        return sum(cyc)
    assert total(10) - total(6) == 8
    # and from internal data the external code costs 1 per instruction
    cyc, _ = straight(" LDI *AR0,R0\n" * 6, EXT_CODE, external=True,
                      data={i: [int_r(RAM1_DATA)] for i in range(6)})
    assert cyc == [1] * 6


@rule("memory.external_write")
def test_memory_external_writes():
    """Internal code, four STI R0,@ext: each write holds the bus 2 cycles; the first ends execute
    in its first bus cycle (1), the others wait for the bus: E at 1, 3, 5, 7 -> 1 + 2 + 2 + 2.
    With posted_write_tail = False each write's execute covers both bus cycles: 2 each = 8."""
    data = {i: [ext_w()] for i in range(4)}
    assert straight(" STI R0,@0\n" * 4, data=data)[0] == [1, 2, 2, 2]
    s = TimingSettings(posted_write_tail=False)
    assert straight(" STI R0,@0\n" * 4, data=data, settings=s)[0] == [2, 2, 2, 2]


@rule("memory.write_after_read")
def test_memory_write_after_read():
    """Internal code: LDI *AR0,R0 || STI R1,*AR1 (both external) ; LDI @ext,R2.  Read at 0, the
    write right after it holds the bus 3 cycles (1-3), execute done after the second (2); the
    next read waits for cycle 4, E 5 -> 2 + 3."""
    cyc, _ = straight(" LDI *AR0,R0\n|| STI R1,*AR1\n LDI @0,R2\n",
                      data={0: [ext_r(), ext_w()], 1: [ext_r()]})
    assert cyc == [2, 3]


@rule("memory.internal_two")
def test_memory_internal_two_per_block():
    """Code in RAM0: MPYF3 *AR0,*AR1,R0 || ADDF3 R2,R3,R2 with both operands in RAM0 (read at
    cycle 0), then three NOPs.  The fetch of the second NOP falls in cycle 0 too: a third RAM0
    access, it waits one cycle -> 1, 1, 2, 1 = 5.  Operands in RAM1 instead: 1, 1, 1, 1 = 4."""
    src = " MPYF3 *AR0,*AR1,R0\n|| ADDF3 R2,R3,R2\n NOP\n NOP\n NOP\n"
    cyc, _ = straight(src, data={0: [int_r(RAM0_DATA), int_r(RAM0_DATA + 1)]})
    assert cyc == [1, 1, 2, 1]
    cyc, _ = straight(src, data={0: [int_r(RAM1_DATA), int_r(RAM1_DATA + 1)]})
    assert cyc == [1, 1, 1, 1]


@rule("memory.parallel_external")
def test_memory_parallel_two_external():
    """Internal code: LDF *AR0,R0 || LDF *AR1,R1 with both operands external: two bus reads
    (cycles 0 and 1), E 2 -> 2.  One operand in RAM1: 1."""
    src = " LDF *AR0,R0\n|| LDF *AR1,R1\n"
    assert straight(src, data={0: [ext_r(), ext_r(EXT_DATA + 1)]})[0] == [2]
    assert straight(src, data={0: [ext_r(), int_r(RAM1_DATA)]})[0] == [1]


@rule("memory.internal_fetch")
def test_memory_internal_fetch_competes():
    """Code in RAM1 with two operands in RAM1: as memory.internal_two, the fetch two instructions
    later waits a cycle -> +1 (5 for the four); code in RAM0: 4."""
    src = " LDF *AR0,R0\n|| LDF *AR1,R1\n NOP\n NOP\n NOP\n"
    data = {0: [int_r(RAM1_DATA + 0x100), int_r(RAM1_DATA + 0x101)]}
    assert sum(straight(src, org=RAM1_DATA, data=data)[0]) == 5
    assert sum(straight(src, org=INT_CODE, data=data)[0]) == 4


@rule("memory.peripheral")
def test_memory_peripheral():
    """Internal code: LDI *AR0,R0 || LDI *AR1,R1 reading two timer registers: one peripheral
    access per cycle (setting) -> reads at 0 and 1, E 2 -> 2; with two per cycle: 1."""
    src = " LDI *AR0,R0\n|| LDI *AR1,R1\n"
    data = {0: [int_r(PERIPH), int_r(PERIPH + 4)]}
    assert straight(src, data=data)[0] == [2]
    s = TimingSettings(peripheral_accesses_per_cycle=2)
    assert straight(src, data=data, settings=s)[0] == [1]


# ------------------------------------------------------------------------------------------------
# wait states
# ------------------------------------------------------------------------------------------------
@rule("wait.access")
def test_wait_states_add():
    """Internal code: LDI @ext,R0 with the region's RDY giving 3 wait states: read 0-3, E 4 ->
    1 + 3 = 4, cause "wait" 3.  With SWW = 01, WTCNT = 2 (software wait states): 3."""
    cyc, m = straight(" LDI @0,R0\n", data={0: [ext_r(w=3)]})
    assert cyc == [4] and m.totals["wait"] == 3
    ds = prog(" LDI @0,R0\n", INT_CODE)
    m = TimingModel()
    m.set_bus_control(1, 2)
    assert run(m, [(ds[0], [fetch(ds[0]), ext_r(w=3)])]) == [3]


@rule("wait.sww")
def test_wait_sww_combinations():
    """SWW 00 RDY, 01 WTCNT, 10 AND, 11 OR of the two (active-low) ready signals: with WTCNT = 2
    and RDY = 5: 5, 2, min 2, max 5.  Reset value 0x10F8: bits 4-3 = 11, bits 7-5 = 111, so
    SWW 11, WTCNT 7: a read from RDY-ready (0-wait) memory still takes 7 wait states: 8 cycles."""
    assert [combine_wait(s, 2, 5) for s in range(4)] == [5, 2, 2, 5]
    assert [combine_wait(s, 2, 5, active_low=False) for s in range(4)] == [5, 2, 5, 2]
    reset = 0x10F8
    sww, wtcnt = (reset >> 3) & 3, (reset >> 5) & 7
    assert (sww, wtcnt) == (3, 7)
    ds = prog(" LDI @0,R0\n", INT_CODE)
    m = TimingModel()
    m.set_bus_control(sww, wtcnt)
    assert run(m, [(ds[0], [fetch(ds[0]), ext_r(w=0)])]) == [8]


@rule("wait.internal")
def test_wait_internal_none():
    """Internal code reading RAM1: no wait states even if a region claims some -> 1."""
    assert straight(" LDI *AR0,R0\n", data={0: [(RAM1_DATA, READ, 5, False)]})[0] == [1]


# ------------------------------------------------------------------------------------------------
# the cache
# ------------------------------------------------------------------------------------------------
def _loop(model, ds, passes):
    stream = [(d, [fetch(d, True, 3)]) for _ in range(passes) for d in ds]
    return run(model, stream)


@rule("cache.hit")
def test_cache_hit():
    """Two NOPs at 0x1000-0x1001 (3 wait states), run twice with CE = 1.  Pass 1 misses: fetch 1
    in cycles -2..1 (4 bus cycles), D 2, R 3, E 4; fetch 2 in 2..5, E 8: 4, 4.  Pass 2 hits: 1, 1.
    Total 10; with CE = 0 every fetch is a miss: 16."""
    ds = prog(" NOP\n NOP\n", EXT_CODE)
    m = TimingModel()
    m.set_cache_mode(True)
    assert _loop(m, ds, 2) == [4, 4, 1, 1]
    assert (m.cache.hits, m.cache.misses) == (2, 2)
    m = TimingModel()
    assert sum(_loop(m, ds, 2)) == 16
    m = TimingModel(TimingSettings(cache_modelled=False))
    m.set_cache_mode(True)
    assert sum(_loop(m, ds, 2)) == 16


@rule("cache.miss")
def test_cache_lru_replacement():
    """Fetch 0x1000 (segment A = 0x1000>>5), 0x1020 (B), 0x1040 (replaces the LRU segment, A),
    then 0x1020 hits (B kept), 0x1000 misses (A was replaced), 0x1001 misses (word miss in a
    segment just loaded: its present bit is clear)."""
    c = InstructionCache()
    c.enabled = True
    got = [c.fetch(a) for a in (0x1000, 0x1020, 0x1040, 0x1020, 0x1000, 0x1001, 0x1000)]
    assert got == [False, False, False, True, False, False, True]


@rule("cache.control")
def test_cache_control_bits():
    """CF = 1: a miss does not fill (0x1000 misses twice); CC: after a fill, clear -> miss again;
    CE = 0: never served."""
    m = TimingModel()
    m.set_cache_mode(True, frozen=True)
    assert [m.cache.fetch(0x1000) for _ in range(2)] == [False, False]
    m.set_cache_mode(True)
    assert [m.cache.fetch(0x1000) for _ in range(2)] == [False, True]
    m.cache_clear()
    assert m.cache.fetch(0x1000) is False
    m.set_cache_mode(False)
    assert m.cache.fetch(0x1000) is False


@rule("cache.internal")
def test_cache_internal_fetches_bypass():
    """With CE = 1, code in RAM0: the cache is neither consulted nor filled."""
    ds = prog(" NOP\n NOP\n", INT_CODE)
    m = TimingModel()
    m.set_cache_mode(True)
    run(m, [(d, [fetch(d)]) for d in ds])
    assert (m.cache.hits, m.cache.misses) == (0, 0)


# ------------------------------------------------------------------------------------------------
# DMA
# ------------------------------------------------------------------------------------------------
@rule("dma.steal")
def test_dma_steals_the_external_bus():
    """The DMA reads external memory (0 wait) at cycle 0: the bus slot 0 is its.  Internal code
    LDI @ext,R0: its R stage at 0 finds the bus taken, reads at 1, E 2 -> 2 cycles, 1 of them
    cause "dma".  A DMA write to RAM1 at cycle 0 leaves a slot there: LDI *AR0,R0 reading RAM1
    at 0 is not delayed -> 1."""
    ds = prog(" LDI @0,R0\n", INT_CODE)
    m = TimingModel()
    assert m.dma_access(EXT_DATA, READ, 0, (0, True)) == 1
    cyc, causes = m.cost(ds[0], ds[0].address, [fetch(ds[0]), ext_r()])
    assert cyc == 2 and causes.get("dma") == 1
    ds = prog(" LDI *AR0,R0\n", INT_CODE)
    m = TimingModel()
    assert m.dma_access(RAM1_DATA, WRITE, 0, (0, False)) == 1
    assert m.cost(ds[0], ds[0].address, [fetch(ds[0]), int_r(RAM1_DATA)])[0] == 1


# ------------------------------------------------------------------------------------------------
# interrupts
# ------------------------------------------------------------------------------------------------
@rule("interrupt.entry")
def test_interrupt_entry():
    """Interrupt taken after a NOP: vector read (external, 0 wait) and PC push (RAM1): entry 4
    (flush), then the first ISR instruction 1: 1 + 4 + 1."""
    ds = prog(" NOP\n NOP\n", INT_CODE)
    m = TimingModel()
    a = run(m, [(ds[0], [fetch(ds[0])])])
    b = m.interrupt([(0x000001, READ, 0, True), int_w(RAM1_DATA)])[0]
    c = run(m, [(ds[1], [fetch(ds[1])])])
    assert a + [b] + c == [1, 4, 1]


@rule("interrupt.delayed_slots")
def test_interrupt_delayed_slots_cpu():
    """Interrupts wait until the delay slots have run: a CPU rule; the model only checks that the
    BRD and its three slots cost 1 each (end-to-end test below checks the CPU)."""
    assert straight(TI_8_2, order=[0, 1, 2, 3])[0] == [1, 1, 1, 1]


# ------------------------------------------------------------------------------------------------
# the table itself and the static instruction facts
# ------------------------------------------------------------------------------------------------
def test_every_rule_has_a_test():
    assert set(RULE_TESTS) == RULE_IDS


def test_instr_timing_groups():
    """Groups from the operands: *ARn -> AR group, @x -> DP, PUSH -> SP; writes from Reg dsts."""
    ds = prog(" LDI *AR1,R0\n LDI @20h,R0\n PUSH R0\n LDI 7,IR0\n LDI 1,DP\n LDI 5,SP\n"
              " DB AR0,$\n LDI R0,R1\n", INT_CODE)
    got = [(instr_timing(d).uses, instr_timing(d).writes) for d in ds]
    assert got == [(GROUP_AR, 0), (GROUP_DP, 0), (GROUP_SP, 0), (0, GROUP_AR), (0, GROUP_DP),
                   (0, GROUP_SP), (GROUP_AR, 0), (0, 0)]


def test_causes_sum_to_cycles():
    ds = prog(" LDI 7,AR1\n LDI *AR1,R0\n BR 0\n", INT_CODE)
    m = TimingModel()
    for d, acc in ((ds[0], []), (ds[1], [ext_r(w=2)]), (ds[2], [])):
        cyc, causes = m.cost(d, d.address, [fetch(d)] + acc)
        assert sum(causes.values()) == cyc
    assert sum(m.totals.values()) == 1 + 5 + 4


def test_notes_for_trace():
    ds = prog(" LDI 7,AR1\n LDI *AR1,R0\n", INT_CODE)
    m = TimingModel(TimingSettings(notes=True))
    m.cost(ds[0], ds[0].address, [fetch(ds[0])])
    m.cost(ds[1], ds[1].address, [fetch(ds[1])])
    assert m.last_notes == ("+2 register conflict AR1",)


# ------------------------------------------------------------------------------------------------
# end to end: the same sequences on the CPU (skips until the CPU reports its accesses)
# ------------------------------------------------------------------------------------------------
E2E = [
    # (name, source, org, expected total cycles of the whole run up to the halt instruction)
    ("ti_8_1", TI_8_1 + " SWI\n", INT_CODE, 4 + 1 + 4),
    ("ti_8_2", TI_8_2 + " SWI\n", INT_CODE, 5 + 4),
    ("ti_8_3", " LDI 7,AR1\n LDI *AR1,R0\n SWI\n", INT_CODE, 1 + 3 + 4),
    ("register_second", " LDI 7,AR1\n NOP\n LDI *AR1,R0\n SWI\n", INT_CODE, 1 + 1 + 2 + 4),
    ("arau", " LDI *AR1++,R0\n LDI *AR1,R1\n SWI\n", INT_CODE, 1 + 1 + 4),
]


def _cpu_with_timing():
    cpu_mod = pytest.importorskip("emulator.cpu")
    if not getattr(cpu_mod, "TIMING_ACCESSES", False):
        pytest.skip("the CPU does not yet pass its memory accesses to a timing model "
                    "(emulator.cpu.TIMING_ACCESSES; see docs/timing.md)")
    return cpu_mod


@pytest.mark.parametrize("name,src,org,want", E2E, ids=[e[0] for e in E2E])
def test_end_to_end(name, src, org, want):
    """Assemble, load into RAM0 on a bare CPU with the timing model, run to SWI: the CPU's cycle
    count equals the hand-worked total (SWI: 4 cycles, a flush)."""
    cpu_mod = _cpu_with_timing()
    from emulator.bus import Bus, map_flat_ram
    from emulator.sched import Scheduler
    r = assemble(' .sect ".text"\n' + src, sections={".text": org})
    assert not r.errors
    bus = Bus()
    cpu = cpu_mod.CPU(bus, Scheduler(33.333e6 / 2))
    map_flat_ram(bus)               # ideal memory around the chip (TI 8-3 reads address 7)
    for sec in r.image.sections:
        for i, w in enumerate(sec.words):
            bus.poke(sec.address + i, w)
    cpu.r[cpu_mod.isa.REG_NUM["ar1"]] = RAM1_DATA
    cpu.timing = TimingModel()
    cpu.pc = org
    cpu.run(max_cycles=1000)
    assert cpu.cycles == want


@pytest.mark.parametrize("full_run", [True, False])
def test_external_bus_first_free_run_and_dma_cycles_met(full_run):
    """rule memory.external_one / dma.steal, by hand: the bus taken at 11, 12 (the DMA's) and
    14; a 2-cycle access from 10 does not fit at 10 (11 taken) nor at 13 (14 taken): it goes at
    15, having waited on 11, 12 and 14, one of them the DMA's; a 1-cycle access from 10 fits at
    10 and one from 11 at 13.  EXT_FULL_RUN (the taken cycles' list) and the walk agree."""
    from emulator.timing import RES_EXT
    m = TimingModel()
    m.ext_full_run = full_run
    busy = m._busy[RES_EXT]
    busy.update({11: 1, 12: 1, 14: 1})
    m._dma[RES_EXT][12] = 1
    m._ext_hw = 14
    assert m._alloc(RES_EXT, 10, 2) == 15 and m._ext_hw == 16 and m._dma_delay == 1
    assert sorted(busy) == [11, 12, 14, 15, 16]
    assert m._alloc(RES_EXT, 10, 1) == 10 and m._alloc(RES_EXT, 11, 1) == 13
    assert m._ext_hw == 16
    # every cycle 10 .. 16 taken now: a 3-cycle access from 10 goes right after, at 17
    assert m._alloc(RES_EXT, 10, 3) == 17 and m._ext_hw == 19


@pytest.mark.parametrize("sorted_prune", [True, False])
def test_prune_keeps_the_last_cycles_of_every_timeline(sorted_prune):
    """The timelines forget what lies more than 64 cycles before the last end (_PRUNE_KEEP) and
    keep the rest as it was: the external bus taken 0 .. 999 (nothing after _ext_hw), a DMA
    slot on it, RAM0 slots out of order, each kept from cycle 1003 - 64 = 939 on, both ways of
    finding them."""
    from emulator.timing import RES_EXT, RES_RAM0
    m = TimingModel()
    m.sorted_prune = sorted_prune
    ext = m._busy[RES_EXT]
    ext.update(dict.fromkeys(range(1000), 1))
    m._ext_hw = 999
    m._dma[RES_EXT].update({500: 1, 950: 1})
    m._busy[RES_RAM0].update({1001: 2, 10: 1, 940: 1, 938: 1, 1002: 1})
    m._ee = 1003
    m._prune()
    assert m._busy[RES_EXT] == dict.fromkeys(range(939, 1000), 1)
    assert m._dma[RES_EXT] == {950: 1}
    assert m._busy[RES_RAM0] == {1001: 2, 940: 1, 1002: 1}
    assert m._busy[RES_EXT] is ext                  # (in place: the timed loop holds it)
