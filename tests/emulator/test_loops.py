"""The Python core's hot loops built from emulator/loops.py's templates: every loop variant (no
timing model: plain, superblocks, traces; with one: the same, with and without LAZY_STEADY)
against the one-instruction path `_step` (an observer sends every instruction there), on a
program with an RPTB block, branches inside it, a call for attention in it and a loop after it,
and on two whose block ends with an instruction that calls for attention (the block ends there,
or goes back); the untimed loop also without the profile by runs and without a profile; the
registers are checked against the hand count.  And the generated source is readable: `python
-m emulator.loops` prints it, a traceback through a loop shows its lines."""
import linecache
import os
import subprocess
import sys
import textwrap
import traceback

import pytest

from emulator import cpu as cpu_mod
from emulator import loops
from emulator.asm import assemble
from emulator.run import build_bare, load_into

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

SECTIONS = {"vectors": 0, ".text": 0x40, ".data": 0x809800}
# RC = 5: the block runs 6 times (SPRU031 7.2: RC + 1 passes); r0 counts them, r2 gets 100 in the
# pass where r0 is 3 (BNE not taken), r1 2 a pass; LDI to IE (a special register) calls for
# attention in each pass; then r4 counts 3 down to 0 in a branch loop
PROGRAM = """
start:  ldi 5, rc
        rptb e
        addi 1, r0
        cmpi 3, r0
        bne skip
        addi 100, r2
skip:   ldi 0, ie
        addi 2, r1
e:      addi 1, r3
        ldi 3, r4
loop:   subi 1, r4
        bnz loop
        addi 1, r5
        idle
"""
# ldi, rptb; 6 passes of 6 instructions and one ADDI 100; ldi, 3 x (subi, bnz), addi, idle
INSTRUCTIONS = 2 + 6 * 6 + 1 + 1 + 3 * 2 + 1 + 1


# the block's last instruction calls for attention in its third pass: XOR to ST clears RM (r6 is
# 0 in the first two passes, ST.RM then); the live registers decide that the block ends there
# without a jump back, so RC is decremented twice (5 -> 3) and r0 counts 3 passes
PROGRAM_END_CALLS = """
start:  ldi 5, rc
        ldi 0, r6
        rptb e
        addi 1, r0
        cmpi 3, r0
        ldieq 256, r6
        addi 2, r1
e:      xor r6, st
        addi 1, r5
        idle
"""
# ldi, ldi, rptb; 3 passes of 5 instructions; addi, idle
INSTRUCTIONS_END_CALLS = 3 + 3 * 5 + 2
# the block's last instruction calls for attention in every pass (an IOF write always does) and
# the block goes on: the live registers say it goes back each time (RC = 2: 3 passes)
PROGRAM_END_IOF = """
start:  ldi 2, rc
        rptb e
        addi 1, r0
e:      ldi 0, iof
        addi 1, r5
        idle
"""
# ldi, rptb; 3 passes of 2 instructions; addi, idle
INSTRUCTIONS_END_IOF = 2 + 3 * 2 + 2
# program, then (r0, r1, r5, r6), RC and the instruction count by hand
END_CALLS = {"xor-st": (PROGRAM_END_CALLS, [3, 6, 1, 256], 3, INSTRUCTIONS_END_CALLS),
             "iof": (PROGRAM_END_IOF, [3, 0, 1, 0], 0xFFFFFFFF, INSTRUCTIONS_END_IOF)}


def _machine(timing: bool, superblocks: bool, traces: bool, lazy: bool, observed: bool,
             program: str = PROGRAM):
    res = assemble(textwrap.dedent(program), "t.asm", sections=SECTIONS)
    assert not res.errors, res.errors
    bus, sched, cpu = build_bare(timing=timing, external=True, wait_states=1, core="python")
    load_into(bus, res.image)
    cpu.reset()
    cpu.pc = res.image.symbols["start"].value
    cpu.profile = {}
    cpu.superblocks = superblocks
    cpu.traces = traces
    cpu.lazy_steady = lazy
    if observed:
        cpu.observe(lambda *a: None)
    return cpu


def _end(cpu):
    t = cpu.timing
    return (list(cpu.r), cpu.pc, cpu.cycles, cpu.instructions, sorted(cpu.profile.items()),
            dict(t.totals) if t is not None else None)


VARIANTS = [(timing, sb, tr, lazy) for timing in (False, True) for sb, tr in
            ((False, False), (True, False), (False, True)) for lazy in ((True, False) if timing
                                                                        else (True,))]


@pytest.mark.parametrize("timing,superblocks,traces,lazy", VARIANTS)
def test_each_loop_variant_runs_the_program_as_step_does(timing, superblocks, traces, lazy,
                                                         monkeypatch):
    monkeypatch.setattr(cpu_mod, "BLOCK_HOT", 1)
    monkeypatch.setattr(cpu_mod, "TRACE_HOT", 2)
    ref = _machine(timing, superblocks, traces, lazy, observed=True)
    cpu = _machine(timing, superblocks, traces, lazy, observed=False)
    for c in (ref, cpu):
        assert c.run(100_000) == "idle"
        lo = [c.r[cpu_mod.REG_NUM[n]] & 0xFFFFFFFF for n in ("r0", "r1", "r2", "r3", "r4", "r5")]
        assert lo == [6, 12, 100, 6, 0, 1]
        assert c.r[cpu_mod.REG_RC] == 0xFFFFFFFF and not c.r[cpu_mod.REG_ST] & cpu_mod.ST_RM
        assert c.instructions == INSTRUCTIONS
    assert _end(cpu) == _end(ref)


@pytest.mark.parametrize("program", sorted(END_CALLS))
@pytest.mark.parametrize("timing,superblocks,traces,lazy", VARIANTS)
def test_each_loop_variant_ends_a_block_whose_last_instruction_calls_for_attention(
        timing, superblocks, traces, lazy, program, monkeypatch):
    monkeypatch.setattr(cpu_mod, "BLOCK_HOT", 1)
    monkeypatch.setattr(cpu_mod, "TRACE_HOT", 2)
    source, regs, rc, count = END_CALLS[program]
    ref = _machine(timing, superblocks, traces, lazy, True, source)
    cpu = _machine(timing, superblocks, traces, lazy, False, source)
    for c in (ref, cpu):
        assert c.run(100_000) == "idle"
        lo = [c.r[cpu_mod.REG_NUM[n]] & 0xFFFFFFFF for n in ("r0", "r1", "r5", "r6")]
        assert lo == regs
        assert c.r[cpu_mod.REG_RC] == rc and not c.r[cpu_mod.REG_ST] & cpu_mod.ST_RM
        assert c.instructions == count
    assert _end(cpu) == _end(ref)


PROGRAMS = {"rptb": (PROGRAM, INSTRUCTIONS), **{k: (v[0], v[3]) for k, v in END_CALLS.items()}}


@pytest.mark.parametrize("profile", ["per-instruction", "none"])
@pytest.mark.parametrize("program", sorted(PROGRAMS))
def test_the_untimed_loop_without_the_profile_by_runs_runs_as_step_does(program, profile):
    source, count = PROGRAMS[program]
    ref = _machine(False, False, False, True, True, source)
    cpu = _machine(False, False, False, True, False, source)
    for c in (ref, cpu):
        c.run_profile = False
        if profile == "none":
            c.profile = None
        assert c.run(100_000) == "idle"
        assert c.instructions == count
    assert (cpu.r, cpu.pc, cpu.cycles, cpu.profile) == (ref.r, ref.pc, ref.cycles, ref.profile)


def test_generated_source_is_printed_and_complete():
    out = subprocess.run([sys.executable, "-m", "emulator.loops", "_timed"], cwd=ROOT,
                         capture_output=True, text=True, env={**os.environ, "PYTHONPATH": ROOT})
    assert out.returncode == 0, out.stderr
    assert "\ndef _timed(self, limit: int) -> None:\n" in out.stdout
    assert "def _fast" not in out.stdout
    # no piece or constant left unexpanded
    assert not [ln for ln in out.stdout.split("\n") if ln.strip().startswith("@")]
    assert "$" not in out.stdout
    # the RPTB end with SPRU031's registers: RC is register 27, RS 25, ST 21 (RM bit 8)
    assert "rc = (r[27] - 1) & 0xffffffff" in out.stdout
    assert "npc = r[25] & 0xffffff" in out.stdout
    assert "r[21] &= ~0x100" in out.stdout


def test_an_unknown_loop_name_is_one_line_and_status_2():
    out = subprocess.run([sys.executable, "-m", "emulator.loops", "_slow"], cwd=ROOT,
                         capture_output=True, text=True, env={**os.environ, "PYTHONPATH": ROOT})
    assert out.returncode == 2
    assert out.stderr.strip().count("\n") == 0 and "_slow" in out.stderr


def test_an_unknown_piece_is_named():
    with pytest.raises(ValueError, match="nosuch"):
        loops._expand("    @nosuch()", "test")


@pytest.mark.parametrize("timing", [False, True])
def test_a_traceback_through_a_loop_shows_its_line(timing):
    cpu = _machine(timing, False, False, True, observed=False)

    def boom(pc):
        raise RuntimeError("no handler")

    cpu._compile = boom
    with pytest.raises(RuntimeError) as e:
        cpu.run(1000)
    frames = [f for f in traceback.extract_tb(e.value.__traceback__)
              if f.name == ("_timed" if timing else "_fast")]
    assert frames and frames[-1].filename == loops.filename(frames[-1].name)
    assert "compile_(pc)" in frames[-1].line
    code = getattr(cpu_mod.CPU, frames[-1].name).__code__
    assert linecache.getline(code.co_filename, code.co_firstlineno).startswith("def ")
