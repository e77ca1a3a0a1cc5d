"""The compiled core's placement of an interrupt entry (emulator/_ccore/timing.c
timing_place_entry: the PC pushed and the vector read, internal slots free and one external read
by first fit, placed without timing_place's loops; set_flag "entry_place") against timing_place:
a small program taking timer 0's interrupt from a running loop, during RPTS and RPTB, after a
delayed branch and from IDLE, with the vectors on the external bus with wait states, is stepped
on the Python core, the reference, and on the compiled core with it on and off.  (The firmware
on the board with it on and off: test_ccore_switches.py.)"""
import pytest

from emulator import ccore
from emulator.bus import RAM1_START
from emulator.onchip import T_CLKSRC, T_GO, T_HLD, TIMER_BASES

pytestmark = pytest.mark.skipif(ccore.extension() is None,
                                reason=f"compiled core: {ccore.unavailable_reason()}")

#: timer 0's interrupt (IE bit 8, vector at 0x000009) taken in a counting loop, during RPTS and
#: RPTB, around a delayed branch's slots and from IDLE; the routine counts in R7
PROGRAM = """
        .text
start:  ldi 100h, ie
        or 2000h, st
        ldi 60, ar0
loop1:  addi 1, r0
        subi 1, ar0
        bnz loop1
        rpts 200
        addi 1, r1
        ldi 60, rc
        rptb blk
        addi 1, r2
blk:    addi 1, r3
        ldi 60, ar1
loop2:  addi 1, r4
        subi 1, ar1
        bnzd loop2
        addi 1, r5
        nop
        nop
        ldi 8, ar2
loop3:  idle
        subi 1, ar2
        bnz loop3
        ldi 8, ar2
loop4:  idle
        subi 1, ar2
        bnz loop4
        ldi 0, ie
        idle
isr:    addi 1, r7
        reti
"""


def _machine(core: str, entry_place: bool, stack: int):
    from emulator.asm import assemble
    from emulator.run import bare_reset, build_bare, load_into
    from emulator.timing import TimingModel, TimingSettings
    res = assemble(PROGRAM, "entry.asm")
    assert res.errors == []
    bus, _, cpu = build_bare(timing=True, external=True, wait_states=2, core=core)
    cpu.timing = TimingModel(TimingSettings())
    load_into(bus, res.image)
    bare_reset(cpu)
    if core == "c":
        cpu.m.set_flag("entry_place", int(entry_place))
    bus.poke(0x000009, res.image.symbols["isr"].value)        # TINT0's vector
    cpu.set_reg("sp", stack)
    bus.write(TIMER_BASES[0] + 8, 23)                          # period: every 46 cycles
    bus.write(TIMER_BASES[0], T_GO | T_HLD | T_CLKSRC)
    cpu.pc = res.image.symbols["start"].value
    return cpu


def _state(cpu):
    return (list(cpu.r), cpu.pc, cpu.cycles, cpu.instructions, bool(cpu.idle))


@pytest.mark.parametrize("stack", [RAM1_START + 0x300, 0x003000])   # internal, external
def test_interrupt_entries_step_by_step_as_the_python_core(stack):
    py = _machine("python", False, stack)
    cores = [_machine("c", True, stack), _machine("c", False, stack)]
    steps = 0
    while True:
        rp = py.step()
        for c in cores:
            assert c.step() == rp, steps
            assert _state(c) == _state(py), f"step {steps} pc 0x{py.pc:06x}"
            if rp is None and not py.idle:
                assert c.last_causes == py.last_causes, steps
        steps += 1
        if rp is not None or py.cycles > 20_000:
            break
    assert py.r[7] > 60                                        # the routine ran, many times
    assert all(c.timing.totals == py.timing.totals for c in cores)
    taken = cores[0].m.entry_place_taken()
    if stack == 0x003000:
        assert taken == 0                                      # a push to the external bus
    else:
        # most entries placed directly; a few find the vector read's bus slots taken (by a
        # fetch in progress) and go to timing_place: both ways are compared here
        assert py.r[7] // 2 < taken < py.r[7]
    assert cores[1].m.entry_place_taken() == 0
    runs = []
    for c in (_machine("python", False, stack), _machine("c", True, stack),
              _machine("c", False, stack)):                   # the run loops, not stepped
        reason = c.run(20_000)
        runs.append((reason, _state(c), c.timing.totals))
    assert runs[0] == runs[1] == runs[2]
