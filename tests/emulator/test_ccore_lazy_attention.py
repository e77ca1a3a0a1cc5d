"""The compiled core's run loops not stopped where nothing can change for them (emulator/_ccore/
cpu.c, set_flag "lazy_attention": register writes but GIE, RM, the cache bits, new IE/IF bits, RE
and IOF; an interrupt pin going high, which can only clear IF bits; RETI with no interrupt
pending and enabled; an event scheduled before every other one lowers the loops' limit to it
instead): programs in which a register write or a RETI makes an interrupt takeable, against the
Python core, the reference.  (The firmware on the board with the switch on and off:
test_ccore_switches.py; a board run alone would not catch a stop that was needed.)"""
import pytest

from emulator import ccore
from emulator.bus import RAM1_START

pytestmark = pytest.mark.skipif(ccore.extension() is None,
                                reason=f"compiled core: {ccore.unavailable_reason()}")

CODE = 0x001000
ISR = CODE + 0x40


SPIN_ISR = (0x08620007, 0x60000000 | (ISR + 1))                 # LDI 7, R2; BR $


def _program_run(src: str, core: str, lazy: bool, isr=SPIN_ISR):
    """A bare machine of `core` running the assembled `src` at CODE (its last line a branch to
    itself, patched to CODE's address), INT0's vector at ISR (the words `isr`: LDI 7, R2 and a
    branch to itself), for 200 cycles: its state and the compiled core's count of calls for
    attention skipped."""
    from emulator.asm import assemble
    from emulator.run import bare_reset, build_bare
    r = assemble(src, "t.asm")
    assert r.errors == []
    words = list(r.image.sections[0].words)
    words[-1] = 0x60000000 | (CODE + len(words) - 1)            # BR to itself, at CODE
    bus, sched, cpu = build_bare(core=core)
    bare_reset(cpu)
    if core == "c":
        cpu.m.set_flag("lazy_attention", int(lazy))
    for k, w in enumerate(words):
        bus.poke(CODE + k, w)
    bus.poke(0x000001, ISR)                                     # INT0's vector
    for k, w in enumerate(isr):
        bus.poke(ISR + k, w)
    cpu.set_reg("sp", RAM1_START + 0x300)
    cpu.pc = CODE
    cpu.run(200)
    skipped = cpu.m.timing_state()["attention_skipped"] if core == "c" else None
    return (list(cpu.r), cpu.pc, cpu.cycles, cpu.instructions), skipped


# an interrupt made takeable by a register write is taken right after it, as the Python core
# does: GIE set in ST (after IE and IF), a new IF bit (GIE and IE set); RC and RS written, and
# ST's flags, without a call for attention
PROGRAMS = {
    "gie": "\t.text\n\tldi 1, ie\n\tor 1, if\n\tldi 3, rc\n\tldi 4, rs\n\tor 2000h, st\n"
           "\tldi 5, r0\n\tldi 6, r1\n\tbr $\n",
    "if": "\t.text\n\tldi 1, ie\n\tor 2000h, st\n\tldi 3, rc\n\tcmpi 0, r0\n\tor 1, if\n"
          "\tldi 5, r0\n\tldi 6, r1\n\tbr $\n",
}


@pytest.mark.parametrize("name", sorted(PROGRAMS))
def test_an_interrupt_made_takeable_by_a_register_write_is_taken_after_it(name):
    ref, _ = _program_run(PROGRAMS[name], "python", True)
    lazy, skipped = _program_run(PROGRAMS[name], "c", True)
    eager, none = _program_run(PROGRAMS[name], "c", False)
    assert ref[0][2] == 7 and ref[1] == ISR + 1               # the ISR ran (R2 = 7) and spins
    assert ref[0][0] == 0 or name == "if"                     # "gie": taken before LDI 5, R0
    assert lazy == ref and eager == ref
    assert skipped > 0 and none == 0


# RETI sets GIE: an interrupt pending and enabled then is taken right after it (the routine sets
# INT0's IF bit again on its first two runs: three runs, the third returning to the program);
# the RETIs with nothing pending do not stop the run loops
RETI_ISR = "\t.text\n\taddi 1, r2\n\tcmpi 3, r2\n\tbge done\n\tor 1, if\ndone:\treti\n"
RETI_PROGRAM = ("\t.text\n\tldi 1, ie\n\tor 1, if\n\tor 2000h, st\n\tldi 5, r0\n\tldi 6, r1\n"
                "\tbr $\n")


def test_an_interrupt_pending_at_reti_is_taken_after_it():
    from emulator.asm import assemble
    r = assemble(RETI_ISR, "isr.asm")
    assert r.errors == []
    isr = list(r.image.sections[0].words)                       # (its branch is PC-relative)
    ref, _ = _program_run(RETI_PROGRAM, "python", True, isr)
    lazy, skipped = _program_run(RETI_PROGRAM, "c", True, isr)
    eager, none = _program_run(RETI_PROGRAM, "c", False, isr)
    assert ref[0][2] == 3 and ref[0][:2] == [5, 6]            # three runs, then the program
    assert lazy == ref and eager == ref
    assert skipped > 0 and none == 0
