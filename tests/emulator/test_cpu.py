"""CPU: integer instructions, flags, addressing, program control, repeats, interrupts.

Programs are assembled with the project's assembler and run on the bare machine.  Expected values
are TI's worked examples (SPRU031 chapter 13 / 6, page quoted) or worked by hand in the comments;
none comes from running the emulator.
"""
import textwrap
from fractions import Fraction

import pytest

import emulator.cpu as cpu_mod
from emulator import fpu
from emulator.asm import assemble
from emulator.cpu import ST_C, ST_GIE, ST_LV, ST_N, ST_OVM, ST_RM, ST_UF, ST_V, ST_Z
from emulator.run import build_bare, load_into

SECTIONS = {"vectors": 0, ".text": 0x40, ".data": 0x809800}


def machine(src, regs=None, mem=None, entry="start"):
    res = assemble(textwrap.dedent(src), "t.asm", sections=SECTIONS)
    assert not res.errors, res.errors
    bus, sched, cpu = build_bare()
    load_into(bus, res.image)
    cpu.reset()
    if entry in res.image.symbols:
        cpu.pc = res.image.symbols[entry].value
    for k, v in (regs or {}).items():
        cpu.set_reg(k, v)
    for a, v in (mem or {}).items():
        bus.poke(a, v)
    cpu.symbols = {k: s.value for k, s in res.image.symbols.items()}
    return cpu


def run(src, max_cycles=100_000, expect="idle", **kw):
    cpu = machine(src, **kw)
    reason = cpu.run(max_cycles)
    assert reason == expect, (reason, cpu.last_halt)
    return cpu


def lo(cpu, name):
    return cpu.reg(name) & 0xFFFFFFFF


def st(cpu):
    return cpu.reg("st")


# ---------------------------------------------------------------------------------------------
# TI's worked examples (SPRU031 chapter 13)
# ---------------------------------------------------------------------------------------------
def test_subb_example_13_223():
    """SUBB *AR5++(4),R5: R5 = 250, mem 809800h = 199, C = 1 -> R5 = 50 (0x32), AR5 = 809804h,
    C = 0, N = Z = V = 0."""
    cpu = run("""
    start:  subb *ar5++(4), r5
            idle
    """, regs={"r5": 0xFA, "ar5": 0x809800, "st": ST_C}, mem={0x809800: 199})
    assert cpu.reg("r5") == 0x32
    assert cpu.reg("ar5") == 0x809804
    assert st(cpu) & (ST_C | ST_N | ST_Z | ST_V) == 0


def test_ash_examples_13_72():
    """ASH R1,R3: R1 = 16, R3 = 000AE000h -> E0000000h, LV = 1, N = 1, V = 1, C = 0 (the last
    bit out, bit 16 of 000AE000h, is 0).  ASH @98C3h,R5 with DP = 80h, count -24:
    R5 = AEC00001h -> FFFFFFAEh, N = 1, C = 1 (bit 23 of AEC00001h)."""
    cpu = run("""
    start:  ash r1, r3
            idle
    """, regs={"r1": 0x10, "r3": 0x000AE000})
    assert cpu.reg("r3") == 0xE0000000
    s = st(cpu)
    assert s & ST_LV and s & ST_N and s & ST_V and not s & ST_C
    cpu = run("""
    start:  ash @98C3h, r5
            idle
    """, regs={"r5": 0xAEC00001, "dp": 0x80}, mem={0x8098C3: 0xFFFFFFE8})
    assert cpu.reg("r5") == 0xFFFFFFAE
    s = st(cpu)
    assert s & ST_N and s & ST_C and not s & ST_V


def test_ash3_example_13_74():
    """ASH3 *AR3--(1),R5,R0: mem 809921h = 16, R5 = 2B0h -> R0 = 02B00000h, AR3 = 809920h,
    all flags 0."""
    cpu = run("""
    start:  ash3 *ar3--(1), r5, r0
            idle
    """, regs={"r5": 0x2B0, "ar3": 0x809921}, mem={0x809921: 16})
    assert cpu.reg("r0") == 0x02B00000
    assert cpu.reg("ar3") == 0x809920
    assert st(cpu) & 0x7F == 0


# ---------------------------------------------------------------------------------------------
# integer arithmetic and flags (hand calculation)
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("op,a,b,res,flags", [
    # addi: 7FFFFFFF + 1 = 2^31 overflows (V, LV), no carry; N from the infinitely precise
    # result, which is positive (SPRU031 13.5, p. 13-28)
    ("addi", 0x7FFFFFFF, 1, 0x80000000, ST_V | ST_LV),
    # FFFFFFFF + 1 = 1_00000000: carry, zero
    ("addi", 0xFFFFFFFF, 1, 0, ST_C | ST_Z),
    # subi: 0 - 1 borrows: C, N
    ("subi", 0, 1, 0xFFFFFFFF, ST_C | ST_N),
    # 80000000 - 1 = -2^31 - 1 overflows (stored 7FFFFFFF); the exact result is negative: N
    ("subi", 0x80000000, 1, 0x7FFFFFFF, ST_V | ST_N | ST_LV),
    # subri: src - dst = 1 - 3 = -2
    ("subri", 3, 1, 0xFFFFFFFE, ST_C | ST_N),
    # and: 0xF0F0F0F0 & 0x0FF0 (zero-extended) = 0x000000F0
    ("and", 0xF0F0F0F0, 0x0FF0, 0xF0, 0),
    ("andn", 0xFFFFFFFF, 0x00FF, 0xFFFFFF00, ST_N),
    ("xor", 0x0000FFFF, 0xFFFF, 0, ST_Z),
    ("or", 0x80000000, 0x0001, 0x80000001, ST_N),
    # mpyi: 24-bit operands: low 24 bits of FF000003h are 3; 3 * 5 = 15
    ("mpyi", 0xFF000003, 5, 15, 0),
])
def test_int_flags(op, a, b, res, flags):
    cpu = run(f"""
    start:  {op} r1, r0
            idle
    """, regs={"r0": a, "r1": b})
    assert lo(cpu, "r0") == res
    assert st(cpu) & 0x7F == flags


def test_mpyi_overflow_and_ovm():
    """MPYI 400000h * 400000h = 2^44: V = 1, low 32 bits 0; with OVM the result saturates to
    7FFFFFFFh.  ADDI with OVM: 7FFFFFFF + 1 -> 7FFFFFFF, V = 1."""
    cpu = run("""
    start:  mpyi r0, r0
            idle
    """, regs={"r0": 0x400000})
    assert lo(cpu, "r0") == 0 and st(cpu) & ST_V
    cpu = run("""
    start:  mpyi r0, r0
            idle
    """, regs={"r0": 0x400000, "st": ST_OVM})
    assert lo(cpu, "r0") == 0x7FFFFFFF and st(cpu) & ST_V
    cpu = run("""
    start:  addi 1, r0
            subi 1, r1
            idle
    """, regs={"r0": 0x7FFFFFFF, "r1": 0x80000000, "st": ST_OVM})
    assert lo(cpu, "r0") == 0x7FFFFFFF
    assert lo(cpu, "r1") == 0x80000000
    assert st(cpu) & ST_V and st(cpu) & ST_N


def test_addc_subb_chain_64bit():
    """64-bit add: (1_FFFFFFFF) + (0_00000001) = 2_00000000 using ADDI then ADDC."""
    cpu = run("""
    start:  addi r2, r0
            addc r3, r1
            idle
    """, regs={"r0": 0xFFFFFFFF, "r1": 1, "r2": 1, "r3": 0})
    assert lo(cpu, "r0") == 0 and lo(cpu, "r1") == 2


def test_flags_only_for_r_destinations_and_compares():
    """SPRU031 13-28: flags change only for R0-R7 destinations or compare/test instructions."""
    cpu = run("""
    start:  addi 1, ar0
            idle
    """, regs={"ar0": 0xFFFFFFFF, "st": ST_N})
    assert cpu.reg("ar0") == 0 and st(cpu) == ST_N | ST_GIE
    cpu = run("""
    start:  cmpi 5, ar0
            idle
    """, regs={"ar0": 3})
    # 3 - 5 = -2: N, borrow C
    assert st(cpu) & 0xF == ST_N | ST_C
    cpu = run("""
    start:  tstb 80h, ar1
            idle
    """, regs={"ar1": 0x7F})
    assert st(cpu) & ST_Z


def test_integer_ops_keep_exponent_byte():
    """SPRU031 3.1.1: integer instructions use bits 31-0; bits 39-32 remain unchanged."""
    cpu = run("""
    start:  ldi 5, r0
            lsh 4, r1
            idle
    """, regs={"r0": 0x12_00000000, "r1": 0x34_00000001})
    assert cpu.reg("r0") == 0x12_00000005
    assert cpu.reg("r1") == 0x34_00000010


@pytest.mark.parametrize("src,a,res,flags", [
    ("lsh -1, r0", 0x80000001, 0x40000000, ST_C),
    ("lsh 31, r0", 0x00000003, 0x80000000, ST_C | ST_N),
    ("lsh 32, r0", 0x00000001, 0, ST_C | ST_Z),        # last bit out is bit 0
    ("ash -31, r0", 0x80000000, 0xFFFFFFFF, ST_N),       # last bit out is bit 30 = 0
    ("ash -40, r0", 0x80000000, 0xFFFFFFFF, ST_N | ST_C),  # sign bits shift out
    ("ash 0, r0", 0x12345678, 0x12345678, 0),
    ("rol r0", 0x80000001, 0x00000003, ST_C),
    ("ror r0", 0x00000003, 0x80000001, ST_C | ST_N),
    ("rorc r0", 0x00000001, 0x00000000, ST_C | ST_Z),   # C was 0
    # |-2^31| = 2^31 does not fit (stored 80000000h): V; the exact result is positive: N = 0
    ("absi r0, r0", 0x80000000, 0x80000000, ST_V | ST_LV),
    ("absi r0, r0", 0xFFFFFFFB, 5, 0),
    ("negi r0, r0", 5, 0xFFFFFFFB, ST_C | ST_N),
    ("not r0, r0", 0x0000FFFF, 0xFFFF0000, ST_N),
    ("subc 5, r0", 7, 5, 0),                           # 7-5 = 2 >= 0: (2 << 1) | 1, no flags
    ("subc 5, r0", 3, 6, 0),                           # 3-5 < 0: 3 << 1
])
def test_shifts_rotates_unary(src, a, res, flags):
    cpu = run(f"""
    start:  {src}
            idle
    """, regs={"r0": a})
    assert lo(cpu, "r0") == res
    assert st(cpu) & 0x7F == flags


def test_rolc_through_carry():
    cpu = run("""
    start:  rolc r0
            idle
    """, regs={"r0": 0x80000000, "st": ST_C})
    assert lo(cpu, "r0") == 1 and st(cpu) & ST_C


def test_immediates_sign_vs_zero_extension():
    """ADDI/LDI sign-extend the 16-bit immediate, AND/OR zero-extend (SPRU031 5.1, 13)."""
    cpu = run("""
    start:  ldi -2, r0
            ldi 0, r1
            or 0FFFEh, r1
            idle
    """)
    assert lo(cpu, "r0") == 0xFFFFFFFE
    assert lo(cpu, "r1") == 0x0000FFFE


# ---------------------------------------------------------------------------------------------
# addressing
# ---------------------------------------------------------------------------------------------
def test_indirect_modes():
    """Each displacement form: address used and ARn afterwards, worked by hand."""
    base = 0x809810
    mem = {base + k: 100 + k for k in range(-8, 9)}
    cpu = run("""
    start:  ldi *+ar0(3), r0        ; 809813h, AR0 unchanged
            ldi *-ar1(3), r1        ; 80980Dh, AR1 unchanged
            ldi *++ar2(2), r2       ; AR2 = 809812h first
            ldi *--ar3(ir0), r3     ; AR3 = 809810h - 4
            ldi *ar4++(ir1), r4     ; 809810h, then AR4 + 5
            ldi *ar5--(2), r5       ; 809810h, then AR5 - 2
            ldi *ar6, r6            ; no change
            nop *ar7++(3)           ; NOP updates the AR
            idle
    """, regs={**{f"ar{i}": base for i in range(8)}, "ir0": 4, "ir1": 5}, mem=mem)
    assert [lo(cpu, f"r{i}") for i in range(7)] == [103, 97, 102, 96, 100, 100, 100]
    assert [cpu.reg(f"ar{i}") for i in range(8)] == [
        base, base, base + 2, base - 4, base + 5, base - 2, base, base + 3]


def test_ar_update_is_24_bit():
    """AR_MODIFY_BITS = 24: the 8 MSBs stay, the low 24 bits wrap."""
    cpu = run("""
    start:  ldi *ar0++, r0
            idle
    """, regs={"ar0": 0xAB_FFFFFF})
    assert cpu.reg("ar0") == 0xAB_000000


def test_direct_addressing_uses_dp():
    cpu = run("""
    start:  ldp 809800h
            ldi @9805h, r0
            idle
    """, mem={0x809805: 0x1234})
    assert lo(cpu, "r0") == 0x1234 and cpu.reg("dp") == 0x80


def test_circular_example_6_24():
    """SPRU031 example 6-24: BK = 6, AR0 = 0 (buffer at a K = 3 boundary):
    *AR0++(5)% -> 5, *AR0++(2)% -> 1, *AR0--(3)% -> 4, *AR0++(6)% -> 4, *AR0--% -> 3."""
    cpu = machine("""
    start:  nop *ar0++(5)%
            nop *ar0++(2)%
            nop *ar0--(3)%
            nop *ar0++(6)%
            nop *ar0--%
            idle
    """, regs={"ar0": 0x809800, "bk": 6})
    seen = []
    for _ in range(5):
        cpu.step()
        seen.append(cpu.reg("ar0") - 0x809800)
    assert seen == [5, 1, 4, 4, 3]


def test_circular_with_ir_step():
    """BK = 10 (K = 4), index 8, step IR0 = 7: 15 >= 10 -> 5."""
    cpu = run("""
    start:  nop *ar0++(ir0)%
            idle
    """, regs={"ar0": 0x809808, "bk": 10, "ir0": 7})
    assert cpu.reg("ar0") == 0x809805


def test_bit_reversed_sequence():
    """SPRU031 6.8: 8-point FFT, base 2000h... with IR0 = 4 the addresses visit 0,4,2,6,1,5,3,7."""
    cpu = machine("""
    start:  rpts 7
            ldi *ar2++(ir0)b, r0
            idle
    """, regs={"ar2": 0x809800, "ir0": 4})
    order = []
    cpu.observe(lambda ev, *i: order.append(i[0] - 0x809800) if ev == "read" else None)
    assert cpu.run(1000) == "idle"
    assert order == [0, 4, 2, 6, 1, 5, 3, 7]


# ---------------------------------------------------------------------------------------------
# loads, stores, stack, conditional loads, parallel forms
# ---------------------------------------------------------------------------------------------
def test_stack_push_pop():
    """PUSH: SP + 1 -> SP, src -> *SP; POP: *SP -> dst, SP - 1 -> SP (SPRU031 13)."""
    cpu = run("""
    start:  push r0
            pushf r1
            pop r2
            popf r3
            idle
    """, regs={"r0": 0x55_12345678, "r1": 0x01_400000FF, "sp": 0x809900})
    assert cpu.bus.peek(0x809901) == 0x12345678
    # PUSHF stores the single-precision part: exponent 01, mantissa bits 31-8 of 40000 0FF
    assert cpu.bus.peek(0x809902) == 0x01400000
    assert lo(cpu, "r2") == 0x01400000              # POP gets the PUSHF word
    assert cpu.reg("r3") == 0x12_34567800           # POPF of 12345678h: 8 zero mantissa bits
    assert cpu.reg("sp") == 0x809900


def test_ldicond_updates_ar_when_false():
    cpu = run("""
    start:  cmpi 1, r7            ; r7 = 0: 0 - 1 -> not zero
            ldieq *ar0++(2), r0   ; false: r0 unchanged, AR0 still modified
            ldine *ar1++(2), r1
            idle
    """, regs={"ar0": 0x809800, "ar1": 0x809800, "r0": 77}, mem={0x809800: 5})
    assert lo(cpu, "r0") == 77 and cpu.reg("ar0") == 0x809802
    assert lo(cpu, "r1") == 5 and cpu.reg("ar1") == 0x809802


def test_parallel_store_sees_old_register():
    """ADDI3 *AR0,R1,R2 || STI R2,*AR1: the store writes R2's value before the add (SPRU031 13
    parallel instructions: operands are read before results are written)."""
    cpu = run("""
    start:  addi3 *ar0, r1, r2 || sti r2, *ar1
            idle
    """, regs={"ar0": 0x809800, "ar1": 0x809801, "r1": 10, "r2": 99}, mem={0x809800: 5})
    assert lo(cpu, "r2") == 15
    assert cpu.bus.peek(0x809801) == 99


def test_parallel_ldi_ldi_and_sti_sti():
    cpu = run("""
    start:  ldi *ar0, r0 || ldi *ar1, r1
            sti r0, *ar2 || sti r1, *ar3
            idle
    """, regs={"ar0": 0x809800, "ar1": 0x809801, "ar2": 0x809802, "ar3": 0x809803},
        mem={0x809800: 7, 0x809801: 8})
    assert (lo(cpu, "r0"), lo(cpu, "r1")) == (7, 8)
    assert (cpu.bus.peek(0x809802), cpu.bus.peek(0x809803)) == (7, 8)


def test_parallel_subi3_operand_order():
    """SUBI3 R1,*AR0,R2 || STI: dst1 = src2 - src1 = mem - R1 = 5 - 7 = -2."""
    cpu = run("""
    start:  subi3 r1, *ar0, r2 || sti r3, *ar1
            idle
    """, regs={"ar0": 0x809800, "ar1": 0x809801, "r1": 7, "r3": 1}, mem={0x809800: 5})
    assert lo(cpu, "r2") == 0xFFFFFFFE and st(cpu) & ST_N


def F(x):
    return fpu.double_to_single(x)


def ext_value(x40):
    """Exact rational value of an extended-precision pattern (independent of emulator.fpu)."""
    e = ((x40 >> 32) & 0xFF)
    e = e - 256 if e & 0x80 else e
    if e == -128:
        return Fraction(0)
    m = x40 & 0xFFFFFFFF
    s = m >> 31
    f = Fraction(m & 0x7FFFFFFF, 1 << 31)
    return (Fraction(-2) + f if s else 1 + f) * Fraction(2) ** e


def test_float_loads_stores_and_encodings():
    """LDF of 32-bit memory words: 1.0 = 00000000h, -1.0 = FF800000h, 0 = 80000000h,
    0.5 = FF000000h, 2.0 = 01000000h (SPRU031 5.3); a load appends 8 zero bits, STF drops them."""
    words = [0x00000000, 0xFF800000, 0x80000000, 0xFF000000, 0x01000000]
    mem = {0x809800 + i: w for i, w in enumerate(words)}
    cpu = run("""
    start:  ldf *ar0++, r0
            ldf *ar0++, r1
            ldf *ar0++, r2
            ldf *ar0++, r3
            ldf *ar0++, r4
            stf r5, *ar0
            idle
    """, regs={"ar0": 0x809800, "r5": 0x00_000000FF}, mem=mem)
    assert [ext_value(cpu.reg(f"r{i}")) for i in range(5)] == [1, -1, 0, Fraction(1, 2), 2]
    assert cpu.reg("r1") == 0xFF_80000000
    assert cpu.bus.peek(0x809805) == 0x00000000      # 1 + 2^-31*255 truncates to 1.0
    assert st(cpu) & ST_N == 0 and st(cpu) & ST_Z == 0   # flags of the last LDF (2.0)


def test_ldf_flags_and_zero():
    cpu = run("""
    start:  ldf *ar0, r0
            idle
    """, regs={"ar0": 0x809800}, mem={0x809800: 0x80000000})
    assert st(cpu) & ST_Z


def test_mpyf_addf_parallel_against_fractions():
    """MPYF3 *AR0,*AR1,R0 || ADDF3 R5,R4,R2: R0 = 1.5 * 2.25, R2 = R4 + R5, all exact."""
    cpu = run("""
    start:  mpyf3 *ar0, *ar1, r0 || addf3 r5, r4, r2
            idle
    """, regs={"ar0": 0x809800, "ar1": 0x809801,
               "r4": fpu.double_to_ext(0.5), "r5": fpu.double_to_ext(0.25)},
        mem={0x809800: F(1.5), 0x809801: F(2.25)})
    assert ext_value(cpu.reg("r0")) == Fraction(27, 8)
    assert ext_value(cpu.reg("r2")) == Fraction(3, 4)


def test_fix_float_norm_integration():
    """FIX floors (2.5 -> 2, -2.5 -> -3); FLOAT -3 -> -3.0; FIX into an R register keeps the
    exponent byte (SPRU031 13-99)."""
    cpu = run("""
    start:  fix r0, r1
            fix r2, ar0
            float r3, r4
            idle
    """, regs={"r0": fpu.double_to_ext(2.5), "r1": 0x77_00000000,
               "r2": fpu.double_to_ext(-2.5), "r3": 0xFFFFFFFD})
    assert cpu.reg("r1") == 0x77_00000002
    assert cpu.reg("ar0") == 0xFFFFFFFD
    assert ext_value(cpu.reg("r4")) == -3


def test_float_overflow_sets_lv():
    """MPYF of the largest value by 2 overflows: V and LV set."""
    cpu = run("""
    start:  mpyf r1, r0
            idle
    """, regs={"r0": fpu.EXT_MAX_POS, "r1": fpu.double_to_ext(2.0)})
    assert st(cpu) & ST_V and st(cpu) & ST_LV


# ---------------------------------------------------------------------------------------------
# program control
# ---------------------------------------------------------------------------------------------
def test_delayed_branch_runs_three_slots():
    """BD: the three next instructions run, then the branch (1 cycle + 3 slots + IDLE)."""
    cpu = run("""
    start:  bd tgt
            ldi 1, r1
            ldi 2, r2
            ldi 3, r3
            ldi 4, r4
    tgt:    idle
    """)
    assert [lo(cpu, f"r{i}") for i in range(1, 5)] == [1, 2, 3, 0]
    assert cpu.cycles == 5 and cpu.instructions == 5


def test_branch_in_delay_slot_is_reported():
    cpu = run("""
    start:  bd tgt
            nop
            b tgt
            nop
    tgt:    idle
    """)
    assert any("delay slot" in v for v in cpu.violations)


def test_standard_branch_cycles_and_call_return():
    """BR 4 cycles, CALL 4, RETS 4 (SPRU031 13: Cycles)."""
    cpu = run("""
    start:  call sub          ; 4
            br fin            ; 4
    sub:    ldi 1, r0         ; 1
            rets              ; 4
    fin:    idle              ; 1
    """, regs={"sp": 0x809900})
    assert cpu.cycles == 14 and lo(cpu, "r0") == 1 and cpu.reg("sp") == 0x809900


def test_dbcond_loop_and_24_bit_decrement():
    """DB AR0: AR0 = 3 -> the body runs 4 times (3, 2, 1, 0 then -1 falls through)."""
    cpu = run("""
    start:  ldi 3, ar0
    loop:   addi 1, r0
            db ar0, loop
            idle
    """)
    assert lo(cpu, "r0") == 4
    assert cpu.reg("ar0") == 0x00FFFFFF          # 24-bit -1, upper 8 bits unmodified


def test_dbd_delayed_loop():
    cpu = run("""
    start:  ldi 2, ar1
    loop:   dbd ar1, loop
            addi 1, r0
            nop
            nop
            idle
    """)
    assert lo(cpu, "r0") == 3


def test_conditional_branch_taken_and_not():
    cpu = run("""
    start:  cmpi 3, r0         ; r0 = 5: 5 - 3 > 0
            bgt yes
            ldi 1, r1
    yes:    blt no
            ldi 2, r2
    no:     idle
    """, regs={"r0": 5})
    assert lo(cpu, "r1") == 0 and lo(cpu, "r2") == 2


def test_callcond_and_retscond():
    cpu = run("""
    start:  cmpi 0, r0        ; zero
            callne sub        ; not taken
            calleq sub        ; taken
            idle
    sub:    addi 1, r1
            retsu
    """, regs={"sp": 0x809900})
    assert lo(cpu, "r1") == 1


def test_rpts_repeats_and_counts():
    """RPTS 3: the next instruction runs 4 times; 4 cycles then 1 per pass = 8, + IDLE."""
    cpu = run("""
    start:  rpts 3
            addi 1, r0
            idle
    """)
    assert lo(cpu, "r0") == 4
    assert cpu.cycles == 4 + 4 + 1
    assert not st(cpu) & ST_RM


def test_rptb_block():
    cpu = run("""
    start:  ldi 4, rc
            rptb e
            addi 1, r0
    e:      addi 2, r1
            idle
    """)
    assert (lo(cpu, "r0"), lo(cpu, "r1")) == (5, 10)
    assert cpu.reg("rc") == 0xFFFFFFFF and not st(cpu) & ST_RM


def test_nested_rptb_with_saved_registers():
    """SPRU031 7.1.7: save ST, RS, RE, RC, run the inner block, restore RC, RE, RS, ST.
    Outer 3 passes x inner 4 passes."""
    cpu = run("""
    start:  ldi 2, rc
            rptb oend
            push st
            push rs
            push re
            push rc
            ldi 3, rc
            rptb iend
    iend:   addi 1, r0
            pop rc
            pop re
            pop rs
            pop st
    oend:   addi 1, r1
            idle
    """, regs={"sp": 0x809900})
    assert (lo(cpu, "r0"), lo(cpu, "r1")) == (12, 3)


# ---------------------------------------------------------------------------------------------
# interrupts and traps
# ---------------------------------------------------------------------------------------------
VECTORS = """
        .sect "vectors"
        .word start
        .word isr, isr, isr, isr, isr, isr, isr, isr, isr, isr, isr
        .space 20
        .word isr, isr, isr, isr, isr, trap5
"""


def test_interrupt_during_rptb():
    """TINT0 requested at cycle 20 in the middle of a 20-pass RPTB: the ISR runs once, the block
    still completes all passes (RPTB is interruptible)."""
    cpu = machine(VECTORS + """
        .text
    start:  ldi 100h, ie          ; TINT0
            or 2000h, st          ; GIE
            ldi 19, rc
            rptb e
    e:      addi 1, r0
            idle
    isr:    addi 1, r5
            ldi 0, ie
            reti
    trap5:  idle
    """, regs={"sp": 0x809900})
    cpu.sched.at(20, cpu.request_interrupt, 8)
    assert cpu.run(10_000) == "idle"
    assert lo(cpu, "r0") == 20 and lo(cpu, "r5") == 1


def test_interrupt_waits_for_delay_slots():
    """An interrupt raised during the slots of BD is taken only after the third slot, and
    returns to the branch target (SPRU031 7.x: delayed branches hold interrupts off)."""
    cpu = machine(VECTORS + """
        .text
    start:  ldi 100h, ie          ; cycle 0
            or 2000h, st          ; 1
            bd tgt                ; 2
            ldi 1, r1             ; 3 <- TINT0 requested here
            ldi 2, r2
            ldi 3, r3
            ldi 4, r4
    tgt:    ldi 5, r5
            idle
    isr:    ldi r3, r6
            ldi r5, r7
            ldi 0, ie
            reti
    trap5:  idle
    """, regs={"sp": 0x809900})
    cpu.sched.at(3, cpu.request_interrupt, 8)
    assert cpu.run(10_000) == "idle"
    assert lo(cpu, "r6") == 3 and lo(cpu, "r7") == 0 and lo(cpu, "r5") == 5
    assert lo(cpu, "r4") == 0


def test_rpts_not_interruptible():
    cpu = machine(VECTORS + """
        .text
    start:  ldi 100h, ie
            or 2000h, st
            rpts 9
            addi 1, r0
            idle
    isr:    ldi r0, r6
            ldi 0, ie
            reti
    trap5:  idle
    """, regs={"sp": 0x809900})
    cpu.sched.at(8, cpu.request_interrupt, 8)
    assert cpu.run(10_000) == "idle"
    assert lo(cpu, "r6") == 10            # the ISR saw the finished repeat


def test_interrupt_priority_and_acknowledge():
    """IF bits 0 and 8 pending: the lowest bit (INT0) is taken first and its IF bit cleared;
    interrupt entry clears GIE and pushes the PC."""
    cpu = machine(VECTORS + """
        .text
    start:  ldi 101h, ie
            or 2000h, st
            nop
            idle
    isr:    ldi st, r3
            idle
    trap5:  idle
    """, regs={"sp": 0x809900})
    cpu.r[23] = 0x101
    cpu.step()
    cpu.step()
    cpu.step()                 # INT0 taken before the NOP, then the ISR's first instruction
    assert cpu.pc == cpu.symbols["isr"] + 1
    assert cpu.reg("if") == 0x100
    assert not lo(cpu, "r3") & ST_GIE
    assert cpu.bus.peek(0x809901) == cpu.symbols["start"] + 2


def test_trap_and_reti():
    """TRAPU 5: GIE -> 0, PC + 1 pushed, PC from word 25h; RETI restores the PC and sets GIE."""
    cpu = run(VECTORS + """
        .text
    start:  or 2000h, st
            trapu 5
            ldi 9, r2
            idle
    trap5:  ldi st, r1
            addi 1, r0
            reti
    isr:    idle
    """, regs={"sp": 0x809900})
    assert lo(cpu, "r0") == 1 and lo(cpu, "r2") == 9
    assert not lo(cpu, "r1") & ST_GIE
    assert st(cpu) & ST_GIE
    assert cpu.reg("sp") == 0x809900


def test_int_pin_level_triggered():
    """INT_PIN_MODE = "level": a low INT1 pin keeps IF bit 1 set."""
    cpu = machine("""
    start:  nop
            idle
    """)
    cpu.set_pin(1, 0)
    cpu.step()
    assert cpu.reg("if") & 2
    cpu.r[23] = 0
    cpu.step()
    assert cpu.reg("if") & 2
    cpu.set_pin(1, 1)


# ---- INT0-INT3 sampling (SPRU031 7.6.5, p. 7-32; settings INT_PIN_MODE, INT_ACK_DELAY_CYCLES,
# INT_MIN_LOW_CYCLES).  Timeline without a timing model: the pin event at cycle 100 wakes IDLE and
# the interrupt is taken (acknowledged) at cycle 100; entry 4 cycles (100-104), ADDI (104-105),
# RETI (105-109); a second entry, if IF was set again, at 109.
PIN_PROGRAM = VECTORS + """
    .text
start:  ldi 1, ie             ; INT0
        or 2000h, st          ; GIE
        idle
        ldi 0, ie
        idle
isr:    addi 1, r0
        reti
trap5:  idle
"""


def _pin_run(events, program=PIN_PROGRAM):
    cpu = machine(program, regs={"sp": 0x809900})
    for cycle, level in events:
        cpu.sched.at(cycle, cpu.set_pin, 0, level)
    assert cpu.run(10_000) == "idle"
    return cpu


@pytest.mark.parametrize("width,taken", [(1, 1), (2, 1), (3, 2), (6, 2), (12, 3)])
def test_int_pin_held_low_is_taken_again(width, taken):
    """Level-triggered INT0 low from cycle 100 for `width` cycles.  Ack at 100 with the pin low:
    IF comes back if the pin is still low after cycle 100 + INT_ACK_DELAY_CYCLES (2), so widths
    1 and 2 are taken once (TI's advice: 1-2 cycle pulses), 3 and 6 twice (the second ack, at
    109, finds the pin high).  Width 12 (high at 112): the second ack at 109 finds it low, IF comes
    back again; third entry at 109 + 9 = 118, pin high: three in all."""
    cpu = _pin_run([(100, 0), (100 + width, 1)])
    assert lo(cpu, "r0") == taken
    assert not cpu.reg("if") & 1


def test_int_pin_pulse_shorter_than_a_cycle_is_not_seen():
    """Low and high again at the same cycle: never sampled (INT_MIN_LOW_CYCLES = 1)."""
    cpu = machine(PIN_PROGRAM, regs={"sp": 0x809900})
    cpu.sched.at(100, cpu.set_pin, 0, 0)
    cpu.sched.at(100, cpu.set_pin, 0, 1)
    cpu.sched.at(200, cpu.set_reg, "ie", 0)       # nothing else would wake the IDLE
    cpu.run(10_000)
    assert lo(cpu, "r0") == 0 and not cpu.reg("if") & 1


def test_int_pin_latched_while_disabled():
    """GIE = 0: a 3-cycle pulse sets IF bit 0, which stays set after the pin goes high (IF is a
    latch; SPRU031 7.6.5 'the corresponding bit of the IF register is set to 1' until the
    acknowledge clears it)."""
    cpu = machine("""
    start:  ldi 1, ie
            rpts 199
            nop
            ldi if, r1
            idle
    """)
    cpu.sched.at(50, cpu.set_pin, 0, 0)
    cpu.sched.at(53, cpu.set_pin, 0, 1)
    cpu.run(10_000)
    assert lo(cpu, "r1") & 1


def test_int_pin_low_sets_if_again_after_software_clear():
    """SPRU031 7.6.5: writing 0 to an IF bit clears it, but a level-triggered INTn still low sets
    it again: ANDN 1, IF with INT0 held low reads back bit 0 = 1."""
    cpu = machine("""
    start:  andn 1, if
            ldi if, r1
            idle
    """)
    cpu.set_pin(0, 0)
    cpu.run(100)
    assert lo(cpu, "r1") & 1


def test_int_pin_edge_mode(monkeypatch):
    """INT_PIN_MODE = "edge" (the C32 option, not the C31): a pin held low from 100 to 112 is
    taken once, and a software clear while it is low stays cleared."""
    monkeypatch.setattr(cpu_mod, "INT_PIN_MODE", "edge")
    cpu = _pin_run([(100, 0), (112, 1)])
    assert lo(cpu, "r0") == 1
    cpu = machine("""
    start:  andn 1, if
            ldi if, r1
            idle
    """)
    cpu.set_pin(0, 0)
    cpu.run(100)
    assert not lo(cpu, "r1") & 1


def test_idle_skips_to_next_event():
    """IDLE with an interrupt enabled: time jumps to the event (cycle 1000), the ISR runs."""
    cpu = machine(VECTORS + """
        .text
    start:  ldi 100h, ie
            idle
            ldi 7, r1
            idle
    isr:    ldi 0, ie
            reti
    trap5:  idle
    """, regs={"sp": 0x809900})
    cpu.sched.at(1000, cpu.request_interrupt, 8)
    assert cpu.run(100_000) == "idle"
    assert lo(cpu, "r1") == 7
    # 1000 (event) + 4 interrupt entry + LDI IE + RETI(4) + LDI + IDLE
    assert cpu.cycles == 1000 + 4 + 1 + 4 + 1 + 1
    assert cpu.instructions == 2 + 2 + 2


def test_illegal_instruction_halts():
    cpu = run("""
    start:  nop
            .word 0FFFFFFFFh
    """, expect="illegal")
    assert cpu.pc == 0x41 and cpu.instructions == 1


def test_self_modifying_code_invalidates_cache():
    """A store over an already executed (cached) instruction is seen when it runs again."""
    cpu = run("""
    start:  ldi 2, ar1
    loop:   ldi 1, r0          ; patched into `ldi 5, r0` on the first pass
            sti r2, *ar0
            db ar1, loop
            idle
    """, regs={"ar0": 0x41, "r2": 0x08600005})
    assert lo(cpu, "r0") == 5


def test_lopower_slows_cycles():
    cpu = run("""
    start:  lopower
            nop
            maxspeed
            nop
            idle
    """)
    # LOPOWER 1, NOP x8 (LOPOWER_FACTOR), MAXSPEED 1 (takes effect at once), NOP 1, IDLE 1
    assert cpu.cycles == 1 + 8 + 1 + 1 + 1


@pytest.mark.parametrize("timing", [False, True])
def test_a_second_cpu_compiles_no_handler_the_first_compiled(monkeypatch, timing):
    """Compiled handler code is kept for the process (CODE_OBJECTS_KEPT): the same program on a
    new Python-core CPU compiles nothing again and ends in the same state."""
    compiled = []
    real = compile

    def counting(src, *args, **kwargs):
        compiled.append(src)
        return real(src, *args, **kwargs)

    monkeypatch.setattr(cpu_mod, "_CODE_OBJECTS", {})
    monkeypatch.setattr(cpu_mod, "compile", counting, raising=False)
    res = assemble(textwrap.dedent("""
    start:  ldi 5, ar1
            ldi 0, r0
    loop:   addi 3, r0
            db ar1, loop
            idle
    """), "t.asm", sections=SECTIONS)

    def one_run():
        bus, sched, cpu = build_bare(core="python", timing=timing)
        load_into(bus, res.image)
        cpu.reset()
        cpu.pc = res.image.symbols["start"].value
        assert cpu.run(100_000) == "idle"
        return cpu

    first = one_run()
    assert lo(first, "r0") == 18 and len(compiled) >= 4        # 6 passes of addi 3
    n = len(compiled)
    second = one_run()
    assert len(compiled) == n
    assert [lo(second, r) for r in ("r0", "ar1", "st")] == [lo(first, r) for r in ("r0", "ar1", "st")]
    assert second.cycles == first.cycles


def _strict_machine(core, src):
    """`src` at .text on a bus that refuses unmapped accesses, with RAM at 0 .. 0xFFF only, on
    `core` (skipped when the compiled one is not built)."""
    from emulator import ccore
    from emulator.bus import Bus
    from emulator.core import make_cpu
    from emulator.sched import Scheduler
    if core == "c" and ccore.extension() is None:
        pytest.skip(f"compiled core: {ccore.unavailable_reason()}")
    res = assemble(textwrap.dedent(src), "t.asm", sections=SECTIONS)
    bus = Bus(unmapped="error")
    cpu = make_cpu(bus, Scheduler(16_666_666), core=core)
    bus.map(0, 0xFFF, None, "ram")
    load_into(bus, res.image)
    cpu.reset()
    cpu.pc = res.image.symbols["start"].value
    return bus, cpu, res.image.symbols


def _halts_with_a_bus_error(cpu, stepped, steps):
    if stepped:
        assert "bus-error" in [cpu.step() for _ in range(steps)]
    else:
        assert cpu.run(10_000) == "bus-error"


@pytest.mark.parametrize("core", ["python", "c"])
@pytest.mark.parametrize("stepped", [False, True])
def test_interrupt_entry_meeting_a_bus_error_halts_the_run(core, stepped):
    """Timer 0's interrupt with SP in no memory (a bus that refuses unmapped accesses): the PC
    push at SP + 1 (SPRU031 7.6: SP incremented, then the PC stored) is a bus error, and the run
    halts with it as an instruction's access would (not an exception out of run() or step()),
    on both cores alike."""
    from emulator.onchip import T_CLKSRC, T_GO, T_HLD, TIMER_BASES
    bus, cpu, sym = _strict_machine(core, """
            .text
    start:  nop
    loop:   br loop
    isr:    reti
    """)
    bus.poke(9, sym["isr"].value)                            # TINT0's vector
    cpu.set_reg("sp", 0x5000)
    cpu.set_reg("ie", 0x100)                                 # ETINT0
    cpu.set_reg("st", cpu.reg("st") | ST_GIE)
    bus.write(TIMER_BASES[0] + 8, 23)                        # period
    bus.write(TIMER_BASES[0], T_GO | T_HLD | T_CLKSRC)
    _halts_with_a_bus_error(cpu, stepped, 40)
    assert cpu.last_halt[1] == "unmapped write at 0x005001 (PC 0x000041)"


@pytest.mark.parametrize("core", ["python", "c"])
@pytest.mark.parametrize("stepped", [False, True])
def test_dma_transfer_meeting_a_bus_error_halts_the_run(core, stepped):
    """The DMA reading from no memory (a bus that refuses unmapped accesses) while the CPU
    loops: its first transfer, at cycle 1, is a bus error and the run halts with it, as an
    instruction's access would (not an exception out of run() or step()), on both cores."""
    from emulator.onchip import DMA_CONTROL, DMA_COUNT, DMA_DEST, DMA_RUN, DMA_SOURCE
    bus, cpu, _ = _strict_machine(core, """
            .text
    start:  nop
    loop:   br loop
    """)
    for reg, v in ((DMA_SOURCE, 0x5000), (DMA_DEST, 0x100), (DMA_COUNT, 1),
                   (DMA_CONTROL, DMA_RUN)):
        bus.write(reg, v)
    _halts_with_a_bus_error(cpu, stepped, 10)
    assert cpu.last_halt[1].startswith("unmapped read at 0x005000")


@pytest.mark.parametrize("core,observed", [("python", True), ("python", False), ("c", True),
                                           ("c", False)])
def test_event_at_the_end_of_an_interrupt_entry_fires_before_the_isr(core, observed):
    """TINT0 requested at cycle 16 (GIE off) and again at 32.  GIE is set by the instruction
    ending at 28 (LDI 1 + 26 NOPs + OR), the interrupt is taken there and its entry (4 cycles,
    emulator.cpu.INTERRUPT_ENTRY_CYCLES, IF's bit cleared) ends at 32, where the second request
    is due: it fires before the ISR's first instruction, which reads IF = 0x100.  The same when
    an observer makes every instruction a single step (the debugger's, the trace's way)."""
    from emulator import ccore
    if core == "c" and ccore.extension() is None:
        pytest.skip(f"compiled core: {ccore.unavailable_reason()}")
    res = assemble(textwrap.dedent(VECTORS + """
        .text
    start:  ldi 100h, ie
    """ + "        nop\n" * 26 + """
            or 2000h, st
    loop:   br loop
    isr:    ldi if, r1
            ldi 0, ie
            reti
    trap5:  idle
    """), "t.asm", sections=SECTIONS)
    assert not res.errors, res.errors
    bus, sched, cpu = build_bare(core=core)
    load_into(bus, res.image)
    cpu.reset()
    cpu.pc = res.image.symbols["start"].value
    cpu.set_reg("sp", 0x809900)
    if observed:
        cpu.observe(lambda *info: None)
    cpu.sched.at(16, cpu.request_interrupt, 8)
    cpu.sched.at(32, cpu.request_interrupt, 8)
    cpu.run(60)
    assert lo(cpu, "r1") == 0x100
