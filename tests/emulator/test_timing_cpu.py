"""The timing model wired into the CPU: programs run on a bare machine with
`cpu.timing`, their cycle counts worked out by hand from the rules (docs/timing.md, SPRU031 8).

Conventions as in test_timing_rules.py: "E at n" is the cycle in which an instruction's execute
stage ends, an instruction costs its E minus the previous one's, and the run starts as if
straight-line code had just finished E at cycle 0 (D at -2, R at -1).  A zero-wait external read
holds the bus 1 + w cycles.
"""
from __future__ import annotations

import pytest

from emulator.asm import assemble
from emulator.run import bare_reset, build_bare, load_into
from emulator.timing import TimingModel, TimingSettings


def machine(src, sections=None, timing=True, **kw):
    res = assemble(src, "t.asm", sections=sections or {".text": 0x100})
    assert not res.errors, res.errors
    bus, sched, cpu = build_bare(timing=timing, **kw)
    load_into(bus, res.image)
    bare_reset(cpu)
    cpu.pc = res.image.symbols["start"].value
    return cpu, res.image


def run(src, **kw):
    cpu, _ = machine(src, **kw)
    assert cpu.run(100_000) == "idle", cpu.last_halt
    return cpu


def test_ideal_memory_costs_base_cycles():
    """Flat RAM is ideal memory: NOP, ADDI, BR, IDLE: 1 + 1 + 4 + 1 = 7, as without a model."""
    src = " .text\nstart: nop\n addi 1, r0\n br l\n nop\nl: idle\n"
    assert run(src).cycles == 7
    assert run(src, timing=False).cycles == 7


def test_register_conflict_in_the_fast_loop():
    """LDI 5,AR1 ; LDI *AR1,R0 ; NOP ; IDLE on ideal memory (SPRU031 8.2.2, example 8-3): the
    load decodes 2 cycles late: 1 + 3 + 1 + 1 = 6.  With AR1 written two instructions earlier
    (LDI 5,AR1 ; NOP ; LDI *AR1,R0 ; IDLE): 1 + 1 + 2 + 1 = 5.  Without the model: 4 each."""
    assert run(" .text\nstart: ldi 5,ar1\n ldi *ar1,r0\n nop\n idle\n").cycles == 6
    assert run(" .text\nstart: ldi 5,ar1\n nop\n ldi *ar1,r0\n idle\n").cycles == 5
    assert run(" .text\nstart: ldi 5,ar1\n ldi *ar1,r0\n nop\n idle\n", timing=False).cycles == 4


def test_external_code_with_wait_states():
    """Four NOPs and IDLE from external flat memory with 2 wait states: the first fetch holds the
    bus -2..0 (1 + 2 cycles), D 1, R 2, E 3; each next fetch starts when the previous instruction
    enters D and takes 3 bus cycles: every instruction costs 3 -> 5 x 3 = 15."""
    cpu = run(" .text\nstart: nop\n nop\n nop\n nop\n idle\n", external=True, wait_states=2)
    assert cpu.cycles == 15
    assert cpu.timing.totals["wait"] == 10 and cpu.timing.totals["base"] == 5


@pytest.mark.parametrize("core", ["python", "c"])
@pytest.mark.parametrize("store", ["sti", "stf", "stii"])
@pytest.mark.parametrize("whole", [True, False])
def test_zero_wait_external_write_delays_the_third_fetch_after_it(core, store, whole):
    """Code and data in external memory with 0 wait states: each instruction's fetch holds the
    bus 1 cycle, so straight-line code costs 1 a cycle, instruction k fetched at k - 2 (D k - 1,
    R k, E k + 1).  The store (k = 3) writes at its E, 4, and holds the bus 2 cycles, 4 and 5
    (memory.external_write); the next two instructions were fetched at 2 and 3, before it; the
    third (k = 6) would fetch at 4 and waits for 6 (memory.fetch_vs_data): D 7, R 8, E 9, +2
    cycles; the rest follow at 1 each.  E after each instruction: 1 2 3 4 5 6 9 10 11 12 (the
    IDLE).  Stepped and run whole, on both cores."""
    from emulator import ccore
    if core == "c" and ccore.extension() is None:
        pytest.skip(f"compiled core: {ccore.unavailable_reason()}")
    src = f""" .text
start:  ldi 0, r0
        ldi 1, r1
        ldi 2, r2
        {store} r1, @0x2000
        addi 1, r0
        addi 1, r0
        addi 1, r0
        addi 1, r0
        addi 1, r0
        idle
"""
    cpu, _ = machine(src, external=True, wait_states=0, core=core)
    if whole:
        assert cpu.run(100_000) == "idle"
        assert cpu.cycles == 12
    else:
        ends = []
        for _ in range(10):
            cpu.step()
            ends.append(cpu.cycles)
        assert ends == [1, 2, 3, 4, 5, 6, 9, 10, 11, 12]
    assert cpu.timing.totals["memory"] == 2 and cpu.timing.totals["wait"] == 0


def test_reset_bus_control_gives_seven_wait_states():
    """Without the bare runner's SWW = 00 (a plain CPU reset: 0x808064 = 0x10F8, SWW 11, WTCNT 7,
    SPRU031 9) an external zero-wait region still takes max(7, 0) = 7 wait states per fetch:
    NOP, IDLE cost 8 each = 16."""
    res = assemble(" .text\nstart: nop\n idle\n", "t.asm", sections={".text": 0x100})
    bus, sched, cpu = build_bare(timing=True, external=True)
    load_into(bus, res.image)
    cpu.reset()
    cpu.pc = 0x100
    assert cpu.run(1000) == "idle"
    assert cpu.cycles == 16


def test_program_writes_bus_control():
    """External flat memory with RDY 0 wait; the code (in RAM0, so its fetches are not on the bus)
    writes SWW = 01 (software wait states), WTCNT = 3 to 0x808064 and then reads external memory:
    LDP 808000h ; LDI 68h,R0 ; STI R0,@8064h ; LDI @0100h... (DP then points at 0x80xxxx).
    Hand working: LDP 1; LDI 1; STI @8064h uses DP written two instructions earlier: +1 -> 2;
    LDI 0,DP writes DP, 1; LDI @200h,R1 decodes 2 late (+2) and reads external with 3 software
    wait states: R holds the bus 1 + 3 cycles, so E is 3 later: 1 + 2 + 3 = 6; IDLE 1.
    Total 1 + 1 + 2 + 1 + 6 + 1 = 12."""
    src = """ .sect "code"
start: ldp 808000h
 ldi 68h, r0          ; SWW (bits 4-3) = 01, WTCNT (bits 7-5) = 011
 sti r0, @8064h
 ldi 0, dp
 ldi @200h, r1
 idle
"""
    cpu, _ = machine(src, sections={"code": 0x809800}, external=True)
    assert cpu.run(1000) == "idle"
    assert cpu.periph.bus_control & 0xF8 == 0x68
    assert cpu.cycles == 12


def test_rpts_fetches_once():
    """RPTS 3 ; NOP ; IDLE from external memory with 2 wait states (SPRU031 7.1: the repeated
    instruction is fetched once).  RPTS: fetch -2..0, D 1, R 2, E 3-6 (4 cycles): 6.  NOP: fetch
    after the flush from 4 (two before RPTS ends) to 6, D 7, R 8, E 9: 3.  Three repeats without
    a fetch: 1 each.  IDLE: fetched from 10 (the last repeat entered D) to 12, E 15: 3.
    6 + 3 + 3 x 1 + 3 = 15; fetched every time it would be 6 + 4 x 3 + 3 = 21."""
    cpu = run(" .text\nstart: rpts 3\n nop\n idle\n", external=True, wait_states=2)
    assert cpu.cycles == 15
    assert cpu.instructions == 1 + 4 + 1


def test_interrupt_entry_from_the_model():
    """test_timers' program (timer 0, period 50 -> match 100 cycles after GO) with the model on
    ideal memory.  LDP 808000h writes DP; STI R0,@8028h two instructions later decodes 1 cycle
    late (SPRU031 8.2.2): the GO store ends E at 5 instead of 4 -> match at 105; then the
    interrupt entry 4 (interrupt_entry_cycles), ADDI 1, LDI 1 (IE written: not a group), RETI 4,
    IDLE 1 -> 105 + 4 + 1 + 1 + 4 + 1 = 116 (without the model 115)."""
    src = """
        .sect "vectors"
        .word start
        .space 8
        .word isr
        .text
start:  ldp 808000h
        ldi 50, r0
        sti r0, @8028h
        ldi 2C0h, r0
        sti r0, @8020h
        ldi 100h, ie
        idle
        idle
isr:    addi 1, r7
        ldi 0, ie
        reti
"""
    for timing, want in ((True, 116), (False, 115)):
        cpu, _ = machine(src, sections={"vectors": 0, ".text": 0x40}, timing=timing)
        cpu.set_reg("sp", 0x809900)
        assert cpu.run(10_000) == "idle"
        assert cpu.reg("r7") & 0xFFFFFFFF == 1
        assert cpu.cycles == want


MIXED = """ .text
start:  ldi 0, r0
        ldi 20, ar1
        ldi 80h, r5
        lsh 16, r5
        or 9C00h, r5
        ldi r5, ar2          ; AR2 = 0x809C00 (RAM1): internal, resource-limited
        ldi 3000h, ar3       ; flat RAM
loop:   ldi *ar2++, r1
        addi r1, r0
        sti r0, *ar3++
        ldi ar3, ar4
        ldi *ar4, r2
        push r0
        pop r3
        db ar1, loop
        idle
"""


@pytest.mark.parametrize("kw", [{}, {"external": True, "wait_states": 1}], ids=["ideal", "ext1"])
def test_fast_loop_agrees_with_the_model(kw):
    """The timed loop charges ideal-memory instructions itself; stepping every instruction
    through the model (a breakpoint set anywhere forces the careful path) gives the same cycles
    and the same causes."""
    fast, _ = machine(MIXED, **kw)
    fast.set_reg("sp", 0x809A00)
    assert fast.run(100_000) == "idle"
    slow, _ = machine(MIXED, **kw)
    slow.set_reg("sp", 0x809A00)
    slow.breakpoints.add(0xFFFFFF)
    assert slow.run(100_000) == "idle"
    assert fast.cycles == slow.cycles
    assert fast.instructions == slow.instructions
    assert fast.timing.totals == slow.timing.totals


def test_timing_setting_off_and_on_again():
    """cpu.timing = None returns to base cycles; a model set later starts from the CPU's cycles."""
    cpu, _ = machine(" .text\nstart: ldi 5,ar1\n ldi *ar1,r0\n idle\n", timing=False)
    cpu.run(10)
    cpu.timing = TimingModel(TimingSettings())
    cpu.pc = 0x100
    cpu.halt_pending = None
    before = cpu.cycles
    assert cpu.run(1000) == "idle"
    assert cpu.cycles - before == 1 + 3 + 1


def test_internal_block_third_access_waits():
    """Ideal code; AR2 = AR3 = 0x809C00 (RAM1, two accesses per cycle, SPRU031 8.2.3).
    STI R0,*AR2 writes RAM1 in its E (cycle t); the next LDF *AR2,R1 || LDF *AR3,R2 reads RAM1
    twice in its R, the same cycle t: the third access waits one cycle -> 2 instead of 1.
    Setup LDI 80h,R5 ; LSH 16,R5 ; OR 9C00h,R5 ; LDI R5,AR2 ; LDI R5,AR3 (1 each; AR3 written
    just before the STI, which addresses with AR2: the AR group conflict costs +2) ... so:
    5 + (1 + 2) + 2 + IDLE 1 = 11.  The fast loop takes the RAM1 slots itself; stepping through
    the model gives the same."""
    src = """ .text
start: ldi 80h, r5
 lsh 16, r5
 or 9C00h, r5
 ldi r5, ar2
 ldi r5, ar3
 sti r0, *ar2
 ldf *ar2, r1 || ldf *ar3, r2
 idle
"""
    assert run(src).cycles == 11
    cpu, _ = machine(src)
    cpu.breakpoints.add(0xFFFFFF)
    assert cpu.run(1000) == "idle" and cpu.cycles == 11


# ------------------------------------------------------------------------------------------------
# the bare runner's command line
# ------------------------------------------------------------------------------------------------
def _image(tmp_path, src):
    from emulator.imagefile import write_coff
    res = assemble(src, "p.asm")
    assert not res.errors, res.errors
    path = tmp_path / "p.out"
    write_coff(res.image, str(path))
    return str(path)


CLI_SRC = " .text\nstart: ldi 5,ar1\n ldi *ar1,r0\n br l\n nop\nl: idle\n"


def test_cli_summary_and_clock(tmp_path, capsys):
    """Ideal memory: LDI 1, LDI 3 (+2 register), BR 4 (1 base + 3 branch), IDLE 1 = 9 cycles;
    at --clock 50 one cycle is 2 / 50 MHz = 40 ns -> 0.36 us."""
    import json
    from emulator.run import main
    p = _image(tmp_path, CLI_SRC)
    assert main(["--bare", p, "--entry", "start", "--json", "--clock", "50"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["cycles"] == 9
    assert out["causes"] == {"base": 4, "branch": 3, "register": 2, "memory": 0, "wait": 0,
                             "dma": 0}
    assert abs(out["microseconds"] - 0.36) < 1e-9
    assert main(["--bare", p, "--entry", "start", "--json", "--no-timing"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["cycles"] == 7 and "causes" not in out
    assert main(["--bare", p, "--entry", "start"]) == 0
    assert "cycles by cause: base 4  branch 3  register 2" in capsys.readouterr().out


def test_cli_trace_cycles_and_wait_states(tmp_path, capsys):
    """Ideal memory: the second line is the load stalled by AR1 (cycle 1, 3 cycles, the note).
    --wait-states 1 (implies --external): the first line is cycle 0, address 0, the text, 2
    cycles and '+1 wait'."""
    from emulator.run import main
    p = _image(tmp_path, CLI_SRC)
    tc = tmp_path / "cycles.txt"
    assert main(["--bare", p, "--entry", "start", "--trace-cycles", str(tc)]) == 0
    lines = tc.read_text().splitlines()
    assert len(lines) == 4
    assert lines[1].split()[:2] == ["1", "000001"] and lines[1].endswith(
        "3  +2 register conflict AR1")
    assert main(["--bare", p, "--entry", "start", "--trace-cycles", str(tc),
                 "--wait-states", "1"]) == 0
    first = tc.read_text().splitlines()[0]
    # fetch -2..-1 (1 + 1 wait), D 0, R 1, E 2: 2 cycles, one of them the wait state
    assert first.split()[:2] == ["0", "000000"] and first.endswith("2  +1 wait")
    capsys.readouterr()


@pytest.mark.parametrize("args,msg", [
    (["--clock", "fast"], "--clock"),
    (["--clock", "50", "--clkin", "50000000"], "not both"),
    (["--wait-states", "-1"], "--wait-states"),
    (["--trace-cycles", "x.txt", "--no-timing"], "--trace-cycles"),
    (["--trace-cycles", "/nonexistent/dir/x.txt"], "/nonexistent/dir/x.txt"),
])
def test_cli_timing_argument_errors(tmp_path, capsys, args, msg):
    from emulator.run import main
    p = _image(tmp_path, CLI_SRC)
    assert main(["--bare", p, "--entry", "start"] + args) == 2
    assert msg in capsys.readouterr().err
