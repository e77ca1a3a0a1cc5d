"""Independent check of the CPU against TI's own worked examples.

Every test here is one "Example" box of the TMS320C3x User's Guide (SPRU031, chapter 13 unless
said otherwise): the "Before Instruction" column is loaded into the bare machine, the instruction
under test runs once (followed by IDLE), and the "After Instruction" column is asserted exactly -
the register (all 40 bits for R0-R7), the auxiliary registers, memory and all seven condition
flags LUF LV UF N Z V C.  The page is quoted in each docstring (the page numbers are the printed
ones, e.g. 13-137; the mirrors used were manualsdir.com / manualsdump.com / manualshive.com and the
"Computer Hardware User's Guide" copy at 38.142.81.21, whose page-N.html is printed page
13-(N - 458)).

Where TI's example box contradicts the "Status Bits" rules printed on the same page (it happens in
a few boxes; see each docstring), the status-bit rule wins and the docstring says so: the rule is
the specification, the box is an illustration.

Where the CPU disagrees with TI the test is marked xfail(strict=True) with the difference, so the
suite stays green and the list of discrepancies is exact.  Nothing in this file changes the CPU.

The last test compares `emulator.isa`'s `flags` column with the "Status Bits" entry of every TI
page found.
"""
import textwrap

import pytest

from emulator import isa
from emulator.asm import assemble
from emulator.run import build_bare, load_into

SECTIONS = {"vectors": 0, ".text": 0x40}

# ST condition-flag bits as printed in SPRU031 figure 3-x / 13-6 (bit 0 C ... bit 6 LUF).  Written
# here from the manual, not imported from the CPU, so the check stays independent.
FLAG_BIT = {"C": 0, "V": 1, "Z": 2, "N": 3, "UF": 4, "LV": 5, "LUF": 6}
FLAG_NAMES = ("LUF", "LV", "UF", "N", "Z", "V", "C")
ST_OVM = 1 << 7   # SPRU031 3.1.7: bit 7 OVM


def st_of(**flags) -> int:
    """ST value with the named condition flags set (TI's 'Before Instruction' column)."""
    v = 0
    for k, bit in flags.items():
        if bit:
            v |= 1 << FLAG_BIT[k]
    return v


def flags_of(st: int) -> dict:
    return {k: (st >> FLAG_BIT[k]) & 1 for k in FLAG_NAMES}


def after_flags(**flags) -> dict:
    """TI's 'After Instruction' flag column; flags not named are 0."""
    out = {k: 0 for k in FLAG_NAMES}
    out.update(flags)
    return out


def ti_run(body: str, regs=None, mem=None, st=0):
    """Assemble `body` at 0x40 followed by IDLE, load TI's before state, run to the IDLE."""
    src = "start:\n" + textwrap.indent(textwrap.dedent(body).strip() + "\nidle\n", "        ")
    res = assemble(src, "ti_example.asm", sections=SECTIONS)
    assert not res.errors, res.errors
    bus, sched, cpu = build_bare()
    load_into(bus, res.image)
    cpu.reset()
    cpu.pc = res.image.symbols["start"].value
    for k, v in (regs or {}).items():
        cpu.set_reg(k, v)
    cpu.set_reg("st", st)
    for a, v in (mem or {}).items():
        bus.poke(a, v)
    reason = cpu.run(10_000)
    assert reason == "idle", (reason, cpu.last_halt)
    _BUS[id(cpu)] = bus
    return cpu


_BUS = {}   # cpu -> its bus, for peek()


def peek(cpu, addr):
    return _BUS[id(cpu)].peek(addr)


def check_flags(cpu, expected: dict):
    assert flags_of(cpu.reg("st")) == expected


# =================================================================================================
# Integer arithmetic
# =================================================================================================
def test_addi_13_57():
    """SPRU031 13-57 ADDI R3,R7: R3 = 00 FFFF FFCB (-53), R7 = 35h (53) -> R7 = 00 0000 0000.

    TI's box prints Z = 0 and C = 0 after, but the Status Bits on the same page say Z = 1 for a 0
    result and C = 1 for a carry; FFFFFFCBh + 35h = 1_0000_0000h carries out of bit 31 and is 0,
    so (by the page's own rules) Z = 1, C = 1, everything else 0."""
    cpu = ti_run("addi r3, r7", regs={"r3": 0x00FFFFFFCB, "r7": 0x35})
    assert cpu.reg("r7") == 0x00_0000_0000
    assert cpu.reg("r3") == 0x00FFFFFFCB
    check_flags(cpu, after_flags(Z=1, C=1))


def test_cmpi_13_92():
    """SPRU031 13-92 CMPI R3,R7: R3 = 898h (2200), R7 = 3E8h (1000): 1000 - 2200 < 0 ->
    N = 1, C = 1 (borrow), registers unchanged."""
    cpu = ti_run("cmpi r3, r7", regs={"r3": 0x898, "r7": 0x3E8})
    assert cpu.reg("r3") == 0x898 and cpu.reg("r7") == 0x3E8
    check_flags(cpu, after_flags(N=1, C=1))


def test_subb_13_223():
    """SPRU031 13-223 SUBB *AR5++(4),R5: R5 = 0FAh (250), AR5 = 809800h, C = 1, data 809800h =
    0C7h (199) -> R5 = 32h (50 = 250 - 199 - 1), AR5 = 809804h, all flags 0."""
    cpu = ti_run("subb *ar5++(4), r5", regs={"r5": 0xFA, "ar5": 0x809800}, st=st_of(C=1),
                 mem={0x809800: 0xC7})
    assert cpu.reg("r5") == 0x00_0000_0032
    assert cpu.reg("ar5") == 0x809804
    assert peek(cpu, 0x809800) == 0xC7
    check_flags(cpu, after_flags())


# =================================================================================================
# Shifts and rotates
# =================================================================================================
def test_ash_13_72_example1():
    """SPRU031 13-72 Example 1 ASH R1,R3: R1 = 10h (16), R3 = 00 000A E000 -> R3 = 00 E000 0000,
    LV = 1, N = 1, V = 1 (bits shifted out differ from the sign), C = 0."""
    cpu = ti_run("ash r1, r3", regs={"r1": 0x10, "r3": 0x000AE000})
    assert cpu.reg("r3") == 0x00_E000_0000
    check_flags(cpu, after_flags(LV=1, N=1, V=1))


def test_ash_13_72_example2():
    """SPRU031 13-72 Example 2 ASH @98C3h,R5: DP = 80h, data 8098C3h = 0FFE8h (-24 in the seven
    LSBs), R5 = 00 AEC0 0001 -> R5 = 00 FFFF FFAE, N = 1, C = 1."""
    cpu = ti_run("ash @98C3h, r5", regs={"r5": 0xAEC00001, "dp": 0x80},
                 mem={0x8098C3: 0x0FFE8})
    assert cpu.reg("r5") == 0x00_FFFF_FFAE
    assert cpu.reg("dp") == 0x80
    check_flags(cpu, after_flags(N=1, C=1))


def test_ash3_13_74():
    """SPRU031 13-74 ASH3 *AR3--(1),R5,R0: data 809921h = 10h (16), R5 = 2B0h, AR3 = 809921h ->
    R0 = 00 02B0 0000, R5 unchanged, AR3 = 809920h, all flags 0."""
    cpu = ti_run("ash3 *ar3--(1), r5, r0", regs={"r0": 0, "r5": 0x2B0, "ar3": 0x809921},
                 mem={0x809921: 0x10})
    assert cpu.reg("r0") == 0x00_02B0_0000
    assert cpu.reg("r5") == 0x2B0
    assert cpu.reg("ar3") == 0x809920
    check_flags(cpu, after_flags())


def test_lsh_13_137_example1():
    """SPRU031 13-137 Example 1 LSH R4,R7: R4 = 18h (24), R7 = 2ACh -> R7 = 00 AC00 0000, N = 1.

    The box prints V = 1 after, but the Status Bits on the same page say "V 0" for LSH (a logical
    shift has no overflow); the rule is asserted.  C: the last bit out is bit 8 of 2ACh = 0."""
    cpu = ti_run("lsh r4, r7", regs={"r4": 0x18, "r7": 0x2AC})
    assert cpu.reg("r7") == 0x00_AC00_0000
    check_flags(cpu, after_flags(N=1))


def test_lsh_13_137_example2():
    """SPRU031 13-137 Example 2 LSH *-AR5(IR1),R5: AR5 = 809908h, data 809904h = 0FFFFFFF4h (-12),
    R5 = 00 12C0 0000 -> R5 = 00 0001 2C00, AR5 unchanged, all flags 0.

    The box lists "IR0 4" although the operand uses IR1; 809908h - 4 = 809904h is the word read,
    so the index register of the instruction (IR1) holds 4 here (IR0 is given 4 as well)."""
    cpu = ti_run("lsh *-ar5(ir1), r5",
                 regs={"r5": 0x12C00000, "ar5": 0x809908, "ir0": 4, "ir1": 4},
                 mem={0x809904: 0xFFFFFFF4})
    assert cpu.reg("r5") == 0x00_0001_2C00
    assert cpu.reg("ar5") == 0x809908
    check_flags(cpu, after_flags())


def test_lsh3_13_139():
    """SPRU031 13-139 LSH3 R4,R7,R2: R4 = 18h (24), R7 = 2ACh -> R2 = 00 AC00 0000, R7 unchanged,
    N = 1.  As for LSH, the box's V = 1 contradicts the page's "V 0"; the rule is asserted."""
    cpu = ti_run("lsh3 r4, r7, r2", regs={"r2": 0, "r4": 0x18, "r7": 0x2AC})
    assert cpu.reg("r2") == 0x00_AC00_0000
    assert cpu.reg("r7") == 0x2AC
    check_flags(cpu, after_flags(N=1))


def test_rolc_13_205():
    """SPRU031 13-205 ROLC R3: R3 = 420h, C = 1 -> R3 = 841h (C into bit 0), C = 0 (bit 31 out),
    all flags 0."""
    cpu = ti_run("rolc r3", regs={"r3": 0x420}, st=st_of(C=1))
    assert cpu.reg("r3") == 0x00_0000_0841
    check_flags(cpu, after_flags())


# =================================================================================================
# Parallel forms
# =================================================================================================
def test_lsh3_sti_reads_registers_before_writes_13_142():
    """SPRU031 13-142 LSH3||STI: "All registers are read at the beginning and loaded at the end of
    the execute cycle ... if one of the parallel operations (STI) reads from a register and the
    operation being performed in parallel (LSH3) writes to the same register, STI accepts as input
    the contents of the register before it is modified by the LSH3."  Status Bits on the same
    page: N MSB of the output, Z, V 0, UF 0, C last bit shifted out.

    Hand-worked case: R1 = 4 (count), data 809800h = 0F000000Fh, R2 = 1234h before.
    LSH3 -> R2 = F000000Fh << 4 = 0000 00F0h (last bit out: bit 28 of the source = 1, so C = 1;
    N = 0, Z = 0); the STI stores the old R2 = 1234h to 809801h."""
    cpu = ti_run("""
        lsh3 r1, *ar0, r2
     || sti r2, *ar1
    """, regs={"r1": 4, "r2": 0x1234, "ar0": 0x809800, "ar1": 0x809801},
                 mem={0x809800: 0xF000000F, 0x809801: 0})
    assert cpu.reg("r2") & 0xFFFFFFFF == 0x000000F0
    assert peek(cpu, 0x809801) == 0x1234
    check_flags(cpu, after_flags(C=1))


# =================================================================================================
# Floating point
# =================================================================================================
def test_norm_example_5_17():
    """SPRU031 5.7 Example 5-17 (page 5-37): an extended register holding man = 0000 0000 0000
    0000 0001 0000 0000 0001b, exp = 0 normalizes to man = 0000 0000 0000 1000 0000 0000 0000
    0000b (00080000h), exp = -19 (EDh).  13-182 Status Bits: N = 0, Z = 0, UF = 0, V = 0."""
    cpu = ti_run("norm r1, r0", regs={"r0": 0, "r1": 0x00_0000_1001})
    assert cpu.reg("r0") == 0xED_0008_0000
    check_flags(cpu, after_flags())


# =================================================================================================
# Addressing (SPRU031 chapter 6)
# =================================================================================================
def test_circular_addressing_example_6_24():
    """SPRU031 6.7 Example 6-24 (page 6-24), BK = 6 (block of 6), AR0 at element 0:
        *AR0++(5)%  ; AR0 = 0 (0 value)       *AR0++(6)%  ; AR0 = 4 (3rd value)
        *AR0++(2)%  ; AR0 = 5 (1st value)     *AR0--%     ; AR0 = 4 (4th value)
        *AR0--(3)%  ; AR0 = 1 (2nd value)     *AR0        ; AR0 = 3 (5th value)
    The buffer starts on a K-bit boundary with 2^K > 6 (6-22): 809800h.  Element i holds 100h+i,
    so the words read name the elements visited: 0, 5, 1, 4, 4, 3; AR0 ends at element 3."""
    base = 0x809800
    cpu = ti_run("""
        ldi *ar0++(5)%, r0
        ldi *ar0++(2)%, r1
        ldi *ar0--(3)%, r2
        ldi *ar0++(6)%, r3
        ldi *ar0--%, r4
        ldi *ar0, r5
    """, regs={"ar0": base, "bk": 6}, mem={base + i: 0x100 + i for i in range(8)})
    got = [cpu.reg(f"r{i}") & 0xFFFFFFFF for i in range(6)]
    assert got == [0x100 + e for e in (0, 5, 1, 4, 4, 3)]
    assert cpu.reg("ar0") == base + 3


def test_bit_reversed_addressing_example_6_26():
    """SPRU031 6.8 Example 6-26 (page 6-27): AR2 = 0110 0000b (96, low byte of the table base),
    IR0 = 0000 1000b (8, half of a 16-entry FFT table, 6-26); repeated *AR2++(IR0)B gives
    0110 0000, 0110 1000, 0110 0100, 0110 1100, 0110 0010, 0110 1010, 0110 0110, 0110 1110.
    The table is at 809800h, whose low byte is 0, so AR2 = 809860h; each word holds its own low
    byte, so the words read are the addresses visited."""
    base = 0x809800
    cpu = ti_run("""
        ldi *ar2++(ir0)b, r0
        ldi *ar2++(ir0)b, r1
        ldi *ar2++(ir0)b, r2
        ldi *ar2++(ir0)b, r3
        ldi *ar2++(ir0)b, r4
        ldi *ar2++(ir0)b, r5
        ldi *ar2++(ir0)b, r6
        ldi *ar2, r7
    """, regs={"ar2": base + 0x60, "ir0": 8}, mem={base + i: i for i in range(0x60, 0x70)})
    got = [cpu.reg(f"r{i}") & 0xFFFFFFFF for i in range(8)]
    assert got == [0b01100000, 0b01101000, 0b01100100, 0b01101100,
                   0b01100010, 0b01101010, 0b01100110, 0b01101110]
    assert cpu.reg("ar2") == base + 0b01101110


# =================================================================================================
# Status bits of each TI page against the instruction table
# =================================================================================================
# mnemonic -> (condition flags TI says the instruction sets or clears, page).  Letters: C V Z N and
# U for UF, as in isa.Form.flags; "Unaffected" entries are left out.  LV/LUF latch V/UF and are
# not listed separately (isa's convention).  These come from the "Status Bits" entry of each page.
TI_STATUS_BITS = {
    "addi": ("CVZNU", "13-57"),    # C carry, V/N/Z, UF 0
    "ash": ("CVZNU", "13-72"),     # C last bit out, V overflow, UF 0
    "ash3": ("CVZNU", "13-74"),
    "cmpi": ("CVZNU", "13-92"),    # C borrow
    "fix": ("VZNU", "13-99"),      # V integer overflow, UF 0, C unaffected
    "lsh": ("CVZNU", "13-137"),    # V 0, UF 0, C last bit out
    "lsh3": ("CVZNU", "13-139"),
    "lsh3||sti": ("CVZNU", "13-142"),  # V 0, UF 0, C last bit out
    "lde": ("", "13-112"),         # every status bit unaffected
    "mpyi": ("VZNU", "13-159"),    # C unaffected
    "norm": ("VZNU", "13-182"),    # UF/LUF underflow, V 0, C unaffected
    "rolc": ("CVZNU", "13-205"),   # V 0, UF 0, C bit rotated out
    "subb": ("CVZNU", "13-223"),
    "subb3": ("CVZNU", "13-224"),
    "subc": ("", "13-226"),        # every status bit unaffected
    "subi3": ("CVZNU", "13-235"),
    "tstb": ("VZNU", "13-245"),    # V 0, UF 0, C unaffected
    "tstb3": ("VZNU", "13-247"),
}


def _forms_named(name):
    return [f for f in isa.FORMS if f.name == name]


@pytest.mark.parametrize("name", sorted(TI_STATUS_BITS))
def test_isa_flags_column_matches_ti_status_bits(name):
    expected, page = TI_STATUS_BITS[name]
    forms = _forms_named(name)
    assert forms, f"{name} (SPRU031 {page}) is not in the instruction table"
    for f in forms:
        assert set(f.flags) == set(expected), (name, page, f.flags, expected)
