"""The interlocked operations (SPRU031 7.4, table 7-2) on a single processor, both cores: LDFI and
LDII load as LDF and LDI do and signal the interlock (XF0, an output, goes low), SIGI signals and
clears it, STFI and STII store and clear it (XF0 high).  The loads and SIGI then wait for XF1 = 0;
on this board nothing drives XF1, so a wait on XF1 = 1 is reported, stamped with the
instruction's start cycle and PC (the loop's own cycle, counted by hand: one cycle an
instruction without a timing model)."""
import textwrap

import pytest

from emulator import ccore
from emulator.asm import assemble
from emulator.run import build_bare, load_into

SECTIONS = {"vectors": 0, ".text": 0x40, ".data": 0x809800}
CORES = ["python", pytest.param("c", marks=pytest.mark.skipif(
    ccore.unavailable_reason() is not None, reason="the compiled core is not built"))]
# IOF (SPRU031 fig. 3-x): bit 1 I/OXF0 (1: output), bit 2 OUTXF0, bit 5 I/OXF1 (0: input)
IOF_XF0_OUT_HIGH = 0x6
OUTXF0 = 0x4
# the 4th instruction (LDFI/LDII/SIGI/STFI/STII) of each program starts after three 1-cycle ones
PROGRAM = """
start:  ldi {iof}, iof
        ldi 0x80, dp
        nop
        {op}
        idle
        .data
word:   .word 0x80000001
"""
OPS = {"ldii": "ldii @0x9800, r0", "ldfi": "ldfi @0x9800, r1", "sigi": "sigi",
       "stii": "stii r2, @0x9801", "stfi": "stfi r2, @0x9801"}
WAITS = {"ldii": "load", "ldfi": "load", "sigi": "sigi"}


def _run(core, op, xf1):
    src = PROGRAM.format(iof=IOF_XF0_OUT_HIGH, op=OPS[op])
    res = assemble(textwrap.dedent(src), "t.asm", sections=SECTIONS)
    assert not res.errors, res.errors
    bus, sched, cpu = build_bare(timing=False, external=True, wait_states=0, core=core)
    load_into(bus, res.image)
    cpu.reset()
    start = res.image.symbols["start"].value
    cpu.pc = start
    cpu.set_xf_input(1, xf1)
    c0 = cpu.cycles
    assert cpu.run(10_000) == "idle"
    return cpu, c0, start


@pytest.mark.parametrize("core", CORES)
@pytest.mark.parametrize("op", sorted(OPS))
def test_interlock_drives_xf0_and_reports_a_wait_on_xf1(core, op):
    cpu, c0, start = _run(core, op, 1)
    xf0_high = bool(cpu.reg("iof") & OUTXF0)
    # loads leave the interlock signalled (XF0 low); SIGI and the stores end high
    assert xf0_high == (op not in ("ldii", "ldfi"))
    if op in WAITS:
        assert cpu.violations == [f"cycle {c0 + 3} PC 0x{start + 3:06x}: interlocked "
                                  f"{WAITS[op]} waits for XF1 = 0, which never comes"]
    else:
        assert cpu.violations == []


@pytest.mark.parametrize("core", CORES)
@pytest.mark.parametrize("op", sorted(OPS))
def test_no_report_when_xf1_acknowledges(core, op):
    cpu, _, _ = _run(core, op, 0)
    assert cpu.violations == []


@pytest.mark.parametrize("core", CORES)
def test_ldii_loads_as_ldi(core):
    cpu, _, _ = _run(core, "ldii", 0)
    assert cpu.reg("r0") & 0xFFFFFFFF == 0x80000001
    st = cpu.reg("st")
    assert st & 0x8 and not st & 0x4          # N set (bit 31), Z clear
