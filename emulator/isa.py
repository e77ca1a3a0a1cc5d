"""The C3x instruction table: every instruction form, declared once.

This module is data.  The decoder (`emulator.decode`), the disassembler (`emulator.disasm`), the
assembler's encoder (`emulator.encode`), the CPU and the timing model all read these rows; no other
file holds an opcode or a field position.

Sources: TI TMS320C3x User's Guide SPRU031 (chapter 13 instruction set, Appendix opcode map), and the
GNU binutils tic4x opcode table (include/opcode/tic4x.h) as an independent listing of the same
encodings; the test vectors in tests/data/c3x-*.tsv (GNU as -m30 output) pin every form.

A form is a row: mnemonic, fixed bits (`bits` under `mask`), the operand fields in TI's written
order, the registers it reads/writes (as field roles), the status flags it affects, its base cycle
count, and the name of its execution semantics (`sem`).  Conditional families (Bcond, LDIcond, ...)
are one row each with a `cond` field; their mnemonics are written as templates with `{c}`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

# --------------------------------------------------------------------------------------------------
# Registers (SPRU031 table 3-x; the 5-bit register field numbers)
# --------------------------------------------------------------------------------------------------
REG_NAMES = ("r0", "r1", "r2", "r3", "r4", "r5", "r6", "r7",
             "ar0", "ar1", "ar2", "ar3", "ar4", "ar5", "ar6", "ar7",
             "dp", "ir0", "ir1", "bk", "sp", "st", "ie", "if", "iof", "rs", "re", "rc")
REG_NUM = {n: i for i, n in enumerate(REG_NAMES)}
NUM_REGS = len(REG_NAMES)            # 28; field values 28-31 are not registers on the C3x
R_REGS = range(0, 8)                 # extended-precision R0-R7
AR_REGS = range(8, 16)
REG_DP, REG_IR0, REG_IR1, REG_BK, REG_SP, REG_ST = 16, 17, 18, 19, 20, 21
REG_IE, REG_IF, REG_IOF, REG_RS, REG_RE, REG_RC = 22, 23, 24, 25, 26, 27

# -- ST bits (SPRU031 13-29 figure 13-6) ---------------------------------------------------------
ST_C, ST_V, ST_Z, ST_N, ST_UF, ST_LV, ST_LUF = 0x1, 0x2, 0x4, 0x8, 0x10, 0x20, 0x40
ST_OVM, ST_RM, ST_CF, ST_CE, ST_CC, ST_GIE = 0x80, 0x100, 0x400, 0x800, 0x1000, 0x2000
#: bits of ST that exist on the C31 (9 and 14-31 reserved, read as 0; 14-15 are C32-only)
ST_MASK = 0x3DFF

# --------------------------------------------------------------------------------------------------
# Condition codes (SPRU031 table 13-x "Condition codes and flags"); name aliases after the first
# --------------------------------------------------------------------------------------------------
CONDITIONS = {
    0x00: ("u",),          # unconditional
    0x01: ("lo", "c"),     # C
    0x02: ("ls",),         # C or Z
    0x03: ("hi",),         # ~C and ~Z
    0x04: ("hs", "nc"),    # ~C
    0x05: ("eq", "z"),     # Z
    0x06: ("ne", "nz"),    # ~Z
    0x07: ("lt", "n"),     # N
    0x08: ("le",),         # N or Z
    0x09: ("gt", "p"),     # ~N and ~Z
    0x0A: ("ge", "nn"),    # ~N
    0x0C: ("nv",),         # ~V
    0x0D: ("v",),          # V
    0x0E: ("nuf",),        # ~UF
    0x0F: ("uf",),         # UF
    0x10: ("nlv",),        # ~LV
    0x11: ("lv",),         # LV
    0x12: ("nluf",),       # ~LUF
    0x13: ("luf",),        # LUF
    0x14: ("zuf",),        # Z or UF
}
COND_CODE = {name: code for code, names in CONDITIONS.items() for name in names}

# --------------------------------------------------------------------------------------------------
# Indirect addressing modifications (SPRU031 table 5-x): 5-bit field -> (syntax kind, displacement)
# kind: "+" *+ARn(d), "-" *-ARn(d), "++pre" *++ARn(d), "--pre" *--ARn(d), "++" *ARn++(d),
# "--" *ARn--(d), "++%" *ARn++(d)%, "--%" *ARn--(d)%, "*" *ARn, "b" *ARn++(IR0)B.
# disp: "d" the instruction's displacement field (1 in 3-operand/parallel forms), "ir0", "ir1".
# --------------------------------------------------------------------------------------------------
_KINDS8 = ("+", "-", "++pre", "--pre", "++", "--", "++%", "--%")
INDIRECT_MODES = {}
for _i, _k in enumerate(_KINDS8):
    INDIRECT_MODES[0x00 + _i] = (_k, "d")
    INDIRECT_MODES[0x08 + _i] = (_k, "ir0")
    INDIRECT_MODES[0x10 + _i] = (_k, "ir1")
INDIRECT_MODES[0x18] = ("*", None)
INDIRECT_MODES[0x19] = ("b", "ir0")
MODE_OF = {v: k for k, v in INDIRECT_MODES.items()}      # (kind, disp) -> mode
# modes 0x1A-0x1F are reserved: a word using one is illegal


# --------------------------------------------------------------------------------------------------
# Operand fields
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Field:
    """One operand of a form, in the position TI writes it.

    kind:
      "g"      2-operand source with the G field (bits 22-21) and 16-bit src (15-0):
               G=00 register, 01 direct, 10 indirect (mod 15-11, ARn 10-8, disp 7-0), 11 immediate.
               `modes` lists the allowed G values; `imm` says how the immediate is read:
               "s16" signed, "u16" unsigned, "f16" short float.  `regs` "any" or "R" (R0-R7 only).
      "reg"    5-bit register number at `shift`; `regs` "any" or "R".
      "t3"     3-operand source: 8-bit field at `shift`, a register (low 5 bits) or, when T bit
               `tbit` is set, an 8-bit indirect (mod 7-3, ARn 2-0, displacement 1).
      "ind8"   8-bit indirect at `shift` (parallel forms).
      "r3"     3-bit R0-R7 register at `shift` (parallel forms).
      "r1"     1-bit register choice at `shift`: `base` + bit (R0/R1 or R2/R3).
      "ar3"    3-bit AR number at `shift` (DBcond).
      "rel16"  16-bit signed PC-relative target: target = PC + `delay` + disp (1 standard,
               3 delayed; SPRU031 13: "PC + 1 + disp" / "PC + 3 + disp").
      "abs24"  24-bit absolute address (BR, BRD, CALL, RPTB).
      "regt"   5-bit register holding the target (bits 4-0).
      "trap"   5-bit trap number N (bits 4-0; the vector is 0x20 + N).
    role: what the operand is to the semantics: "src", "src1", "src2", "dst", "dst1", ...
    """
    kind: str
    role: str
    shift: int = 0
    regs: str = "any"
    modes: tuple = (0, 1, 2, 3)
    imm: str = "s16"
    tbit: int = 0
    base: int = 0
    delay: int = 1


def G(role="src", imm="s16", regs="any", modes=(0, 1, 2, 3)):
    return Field("g", role, regs=regs, modes=modes, imm=imm)


def REG(role="dst", shift=16, regs="any"):
    return Field("reg", role, shift=shift, regs=regs)


def T3(role, shift, tbit, regs="any"):
    return Field("t3", role, shift=shift, tbit=tbit, regs=regs)


def IND8(role, shift):
    return Field("ind8", role, shift=shift)


def R3(role, shift):
    return Field("r3", role, shift=shift)


# --------------------------------------------------------------------------------------------------
# Forms
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Form:
    name: str                 # mnemonic or template ("b{c}d"); parallel: "mpyf3||addf3"
    bits: int                 # fixed bits
    mask: int                 # which bits are fixed
    fields: tuple             # operand Fields in TI's written order (parallel: both halves)
    sem: str                  # execution semantics name (the CPU dispatches on it)
    flags: str = ""           # status flags affected: letters of "CVZNU" ("U" = UF); LV/LUF latch V/UF
    cycles: int = 1           # base cycles (SPRU031 13 "Cycles"); see timing for conflicts
    reads: tuple = ()         # roles/registers read (register names for implicit ones)
    writes: tuple = ()        # roles/registers written
    cond_shift: int = -1      # bit position of a 5-bit condition field, -1 if none
    split: int = 0            # parallel forms: number of fields in the first half
    group: str = ""           # "2op", "3op", "cond-load", "branch", "par-st", "par-mpy", "misc"
    note: str = ""
    aliases: tuple = ()       # other spellings of the mnemonic (templates allowed)
    empty_cond: bool = False  # the template also accepts no condition suffix (= U)

    @property
    def parallel(self) -> bool:
        return self.split > 0


# Flag sets (SPRU031 13: the "Status bits" entry of each instruction)
ARITH = "CVZNU"      # integer arithmetic: C, V, Z, N set; UF cleared
LOGIC = "VZNU"       # logical: N Z set, V UF cleared, C unaffected
FLT = "VZNU"         # floating point: C unaffected
LOADF = "VZNU"       # LDF/LDE/LDM/LDFcond...: N Z set, V UF cleared
LOADI = "VZNU"       # LDI...: N Z set, V UF cleared
#: ABSI, MPYI: N Z V set, UF cleared, C unaffected (the serial rows above); their parallel forms
#: ABSI||STI and MPYI3||STI follow the serial operation (SPRU031 13 parallel pages not retrieved)
ARITH_NOC = "VZNU"
#: MPYF3||ADDF3 and the other parallel multiplies: N Z V UF written, C unaffected (the N/Z
#: values are emulator.cpu.PAR_MPY_NZ)
PAR_MPY = "VZNU"
NONE = ""


# --------------------------------------------------------------------------------------------------
# Integer arithmetic: the infinitely precise result each ALU kind computes, and how it sets flags
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class IntArith:
    """One integer arithmetic operation of the ALU, declared once for every code generator.

    `exact` is the infinitely precise result and `carry` the carry/borrow out of bit 31, written in
    the common subset of Python and C (integers, + - * >> << & |, comparisons, parentheses and
    ABS()), over these names: sx, sy the operands as signed 32-bit values, ux, uy as unsigned
    32-bit values, sx24, sy24 their low 24 bits as signed values (MPYI), cin the ST carry bit.
    The ALU computes x OP y: the CPU's semantics table says which operands are x and y.

    Flags (SPRU031 13.5, p. 13-28: the condition flags come from "a result ... generated when the
    specified operation is performed to infinite precision ... appropriate for compare and test
    instructions ... also ... for arithmetic instructions that produce underflow or overflow";
    p. 13-29: "N is set if the result is negative", V "if the result does not fit into the
    format specified for the destination"): N = exact < 0; V = exact outside -2^31 .. 2^31 - 1;
    Z as INT_OVERFLOW_Z; C = `carry` (INT_OVM_CARRY under saturation).  The stored value is the
    low 32 bits of `exact`, or with OVM = 1 and V the most positive / most negative value by the
    sign of `exact` (SPRU031 3.1.7 OVM), so a saturated store keeps the true sign.
    """
    exact: str
    carry: str = ""           # "" = this kind produces no carry (ABSI, MPYI leave C alone)


INT_ARITH = {
    "add": IntArith("sx + sy", "(ux + uy) >> 32"),
    "addc": IntArith("sx + sy + cin", "(ux + uy + cin) >> 32"),
    "sub": IntArith("sx - sy", "ux < uy"),                   # C = borrow (SPRU031 13-29)
    "subb": IntArith("sx - sy - cin", "ux < uy + cin"),
    "mpy": IntArith("sx24 * sy24"),                          # SPRU031 13 MPYI: 24 x 24 -> 48 bits
    "abs": IntArith("ABS(sy)"),
}

#: the interlocked operations (SPRU031 7.4, table 7-2) and what each does to the interlock after
#: its own work: "load" signals it (XF0 low) and waits for XF1 = 0, "store" clears it (XF0
#: high), "sigi" signals, waits and clears
INTERLOCKED = {"ldfi": "load", "ldii": "load", "sigi": "sigi", "stfi": "store", "stii": "store"}
#: the kinds' numbers in the compiled core (interlock(m, kind), its reports: emulator.cabi)
INTERLOCK_LOAD, INTERLOCK_STORE, INTERLOCK_SIGI = range(3)
INTERLOCK_KINDS = {INTERLOCK_LOAD: "load", INTERLOCK_STORE: "store", INTERLOCK_SIGI: "sigi"}

#: Z after an integer overflow.  "exact": Z = (the infinitely precise result == 0), so
#: 0x80000000 + 0x80000000 (stored 0) gives Z = 0 - SPRU031 13-28 takes every flag of an
#: overflowing arithmetic instruction from the infinitely precise result, and GCC's c4x port
#: (c4x.h) says "the flags reflect the untruncated result".  "output": Z = (stored value == 0),
#: the wording of the Z entry on p. 13-29 ("set if the output is 0").  The two differ only when an
#: overflowing result wraps to 0; TI's per-instruction pages do not show that case.  Chosen: exact.
INT_OVERFLOW_Z = "exact"
#: C of ADDI/SUBI/... when OVM saturates the stored value.  "adder": the carry/borrow out of the
#: 32-bit adder, which saturation (applied to the output, after the adder) does not change;
#: "clear": C = 0 whenever the result saturates.  TI is silent (the OVM text of SPRU031 3.1.7
#: speaks of the result only).  Chosen: adder.
INT_OVM_CARRY = "adder"

FORMS: list[Form] = []


def _add(form: Form) -> Form:
    FORMS.append(form)
    return form


# ---- 2-operand (SPRU031 "general addressing modes"): bits 31-29 = 000, op 28-23 ------------------
def _op2(op: int) -> int:
    return op << 23


M2 = 0xFF800000          # fixed: bits 31-23
M2G = M2 | (3 << 21)     # fixed G as well

# name, op, src field, dst field, sem, flags, reads, writes
_TWO_OP = [
    # integer arithmetic, signed immediates
    ("absi", 0x01, G(), REG(), "VZNU", ("src",), ("dst",)),
    ("addc", 0x02, G(), REG(), ARITH, ("src", "dst", "st"), ("dst",)),
    ("addi", 0x04, G(), REG(), ARITH, ("src", "dst"), ("dst",)),
    ("ash", 0x07, G(), REG(), ARITH, ("src", "dst"), ("dst",)),
    ("cmpi", 0x09, G(), REG("src2"), ARITH, ("src", "src2"), ()),
    ("ldi", 0x10, G(), REG(), LOADI, ("src",), ("dst",)),
    ("lsh", 0x13, G(), REG(), ARITH, ("src", "dst"), ("dst",)),
    ("mpyi", 0x15, G(), REG(), "VZNU", ("src", "dst"), ("dst",)),
    ("negb", 0x16, G(), REG(), ARITH, ("src", "st"), ("dst",)),
    ("negi", 0x18, G(), REG(), ARITH, ("src",), ("dst",)),
    ("subb", 0x2D, G(), REG(), ARITH, ("src", "dst", "st"), ("dst",)),
    ("subc", 0x2E, G(), REG(), NONE, ("src", "dst"), ("dst",)),   # SPRU031 13-226: no flags
    ("subi", 0x30, G(), REG(), ARITH, ("src", "dst"), ("dst",)),
    ("subrb", 0x31, G(), REG(), ARITH, ("src", "dst", "st"), ("dst",)),
    ("subri", 0x33, G(), REG(), ARITH, ("src", "dst"), ("dst",)),
    # logical, unsigned immediates (SPRU031 13: AND/ANDN/NOT/OR/TSTB/XOR zero-extend)
    ("and", 0x05, G(imm="u16"), REG(), LOGIC, ("src", "dst"), ("dst",)),
    ("andn", 0x06, G(imm="u16"), REG(), LOGIC, ("src", "dst"), ("dst",)),
    ("not", 0x1B, G(imm="u16"), REG(), LOGIC, ("src",), ("dst",)),
    ("or", 0x20, G(imm="u16"), REG(), LOGIC, ("src", "dst"), ("dst",)),
    ("tstb", 0x34, G(imm="u16"), REG("src2"), LOGIC, ("src", "src2"), ()),
    ("xor", 0x35, G(imm="u16"), REG(), LOGIC, ("src", "dst"), ("dst",)),
    # floating point: R registers, short-float immediates
    ("absf", 0x00, G(imm="f16", regs="R"), REG(regs="R"), FLT, ("src",), ("dst",)),
    ("addf", 0x03, G(imm="f16", regs="R"), REG(regs="R"), FLT, ("src", "dst"), ("dst",)),
    ("cmpf", 0x08, G(imm="f16", regs="R"), REG("src2", regs="R"), FLT, ("src", "src2"), ()),
    ("fix", 0x0A, G(imm="f16", regs="R"), REG(), ARITH.replace("C", ""), ("src",), ("dst",)),
    ("float", 0x0B, G(), REG(regs="R"), FLT, ("src",), ("dst",)),
    # LDE/LDM: status bits unaffected (SPRU031 13-112)
    ("lde", 0x0D, G(imm="f16", regs="R"), REG(regs="R"), NONE, ("src", "dst"), ("dst",)),
    ("ldf", 0x0E, G(imm="f16", regs="R"), REG(regs="R"), LOADF, ("src",), ("dst",)),
    ("ldm", 0x12, G(imm="f16", regs="R"), REG(regs="R"), NONE, ("src", "dst"), ("dst",)),
    ("mpyf", 0x14, G(imm="f16", regs="R"), REG(regs="R"), FLT, ("src", "dst"), ("dst",)),
    ("negf", 0x17, G(imm="f16", regs="R"), REG(regs="R"), FLT, ("src",), ("dst",)),
    ("norm", 0x1A, G(imm="f16", regs="R"), REG(regs="R"), FLT, ("src",), ("dst",)),
    ("rnd", 0x22, G(imm="f16", regs="R"), REG(regs="R"), "VNU", ("src",), ("dst",)),  # 13-202
    ("subf", 0x2F, G(imm="f16", regs="R"), REG(regs="R"), FLT, ("src", "dst"), ("dst",)),
    ("subrf", 0x32, G(imm="f16", regs="R"), REG(regs="R"), FLT, ("src", "dst"), ("dst",)),
    # interlocked loads (SPRU031 7.4: direct/indirect only)
    ("ldfi", 0x0F, G(modes=(1, 2), regs="R"), REG(regs="R"), LOADF, ("src",), ("dst",)),
    ("ldii", 0x11, G(modes=(1, 2)), REG(), LOADI, ("src",), ("dst",)),
]
for _name, _op, _src, _dst, _flags, _r, _w in _TWO_OP:
    _add(Form(_name, _op2(_op), M2, (_src, _dst), _name, _flags, reads=_r, writes=_w, group="2op"))

# stores: register field (20-16) is the source, the G operand the destination; direct/indirect only
_add(Form("stf", _op2(0x28), M2, (REG("src", regs="R"), G("dst", modes=(1, 2))), "stf",
          reads=("src",), writes=("dst",), group="2op"))
_add(Form("stfi", _op2(0x29), M2, (REG("src", regs="R"), G("dst", modes=(1, 2))), "stfi",
          reads=("src",), writes=("dst",), group="2op"))
_add(Form("sti", _op2(0x2A), M2, (REG("src"), G("dst", modes=(1, 2))), "sti",
          reads=("src",), writes=("dst",), group="2op"))
_add(Form("stii", _op2(0x2B), M2, (REG("src"), G("dst", modes=(1, 2))), "stii",
          reads=("src",), writes=("dst",), group="2op"))

# stack (SPRU031 13 PUSH/POP: G = 01 in the encoding, register in 20-16, low 16 bits zero)
_STACK = M2G | 0xFFFF
_add(Form("push", _op2(0x1E) | 1 << 21, _STACK, (REG("src"),), "push",
          reads=("src", "sp"), writes=("sp",), group="2op"))
_add(Form("pushf", _op2(0x1F) | 1 << 21, _STACK, (REG("src", regs="R"),), "pushf",
          reads=("src", "sp"), writes=("sp",), group="2op"))
_add(Form("pop", _op2(0x1C) | 1 << 21, _STACK, (REG("dst"),), "pop", LOADI,
          reads=("sp",), writes=("dst", "sp"), group="2op"))
_add(Form("popf", _op2(0x1D) | 1 << 21, _STACK, (REG("dst", regs="R"),), "popf", LOADF,
          reads=("sp",), writes=("dst", "sp"), group="2op"))

# rotates: one written operand; the encoding is G = 11 with count +1 (left) or -1 (right)
for _name, _op, _cnt in (("rol", 0x23, 1), ("rolc", 0x24, 1), ("ror", 0x25, 0xFFFF),
                         ("rorc", 0x26, 0xFFFF)):
    _add(Form(_name, _op2(_op) | 3 << 21 | _cnt, M2G | 0xFFFF, (REG("dst"),), _name,
              "CVZNU", reads=("dst",) + (("st",) if _name.endswith("c") else ()),
              writes=("dst",), group="2op"))

# repeat single: src -> RC; destination field is fixed to RC (27); SPRU031 13 RPTS
_add(Form("rpts", _op2(0x27) | REG_RC << 16, M2 | 0x1F << 16, (G(imm="u16"),), "rpts",
          cycles=4, reads=("src",), writes=("rc", "rs", "re"), group="2op"))

# NOP with an optional address-register update (G = 00 register form ignores the register)
_add(Form("nop", _op2(0x19), M2 | 0x1F << 16, (G(modes=(0, 2)),), "nop", group="2op",
          note="src optional; a register operand is accepted and ignored"))
# interrupt acknowledge: a dummy read of src (direct or indirect)
_add(Form("iack", _op2(0x36), M2 | 0x1F << 16, (G(modes=(1, 2)),), "iack", group="2op"))
# IDLE and the later-silicon low-power instructions (SPRU031 13, TMS320C31 data sheet)
_add(Form("idle", 0x06000000, 0xFFFFFFFF, (), "idle", group="misc"))
_add(Form("idle2", 0x06000001, 0xFFFFFFFF, (), "idle2", group="misc",
          note="C31/LC31 silicon 5.x and later"))
_add(Form("lopower", 0x10800001, 0xFFFFFFFF, (), "lopower", group="misc",
          note="C31/LC31 silicon 5.x and later: H1 = CLKIN/16"))
_add(Form("maxspeed", 0x10800000, 0xFFFFFFFF, (), "maxspeed", group="misc",
          note="C31/LC31 silicon 5.x and later"))
_add(Form("sigi", 0x16000000, 0xFFFFFFFF, (), "sigi", group="misc"))
_add(Form("swi", 0x66000000, 0xFFFFFFFF, (), "swi", cycles=4, writes=("sp",), group="misc"))

# ---- 3-operand: bits 31-29 = 001, op 28-23, T 22-21 (bit 21: src1 indirect, bit 22: src2) ------
# written order: src2, src1, dst (dst = src1 OP src2); src2 = bits 7-0, src1 = bits 15-8
def _op3(op: int) -> int:
    return 0x20000000 | op << 23


M3 = 0xFF800000
_THREE_OP = [
    ("addc3", 0x00, "any", ARITH), ("addf3", 0x01, "R", FLT), ("addi3", 0x02, "any", ARITH),
    ("and3", 0x03, "any", LOGIC), ("andn3", 0x04, "any", LOGIC), ("ash3", 0x05, "any", ARITH),
    ("cmpf3", 0x06, "R", FLT), ("cmpi3", 0x07, "any", ARITH), ("lsh3", 0x08, "any", ARITH),
    ("mpyf3", 0x09, "R", FLT), ("mpyi3", 0x0A, "any", "VZNU"), ("or3", 0x0B, "any", LOGIC),
    ("subb3", 0x0C, "any", ARITH), ("subf3", 0x0D, "R", FLT), ("subi3", 0x0E, "any", ARITH),
    ("tstb3", 0x0F, "any", LOGIC), ("xor3", 0x10, "any", LOGIC),
]
for _name, _op, _regs, _flags in _THREE_OP:
    _srcs = (T3("src2", 0, 22, _regs), T3("src1", 8, 21, _regs))
    if _name in ("cmpf3", "cmpi3", "tstb3"):      # no destination: its field must be zero
        _fields, _w, _m = _srcs, (), M3 | 0x1F << 16
    else:
        _fields, _w, _m = _srcs + (REG("dst", regs=_regs),), ("dst",), M3
    _add(Form(_name, _op3(_op), _m, _fields, _name, _flags,
              reads=("src1", "src2") + (("st",) if _name.startswith("subb") or
                                         _name.startswith("addc") else ()),
              writes=_w, group="3op", aliases=(_name[:-1],)))

# ---- conditional loads: LDFcond 0100, LDIcond 0101; cond 27-23 ---------------------------------
_add(Form("ldf{c}", 0x40000000, 0xF0000000, (G(imm="f16", regs="R"), REG(regs="R")), "ldfcond",
          NONE, reads=("src", "st"), writes=("dst",), cond_shift=23, group="cond-load"))
_add(Form("ldi{c}", 0x50000000, 0xF0000000, (G(), REG()), "ldicond", NONE,
          reads=("src", "st"), writes=("dst",), cond_shift=23, group="cond-load",
          note="LDP expr is LDIU (expr >> 16) & 0xFF, DP"))

# ---- branches ------------------------------------------------------------------------------------
A24 = Field("abs24", "target")
_add(Form("br", 0x60000000, 0xFF000000, (A24,), "br", cycles=4, group="branch"))
_add(Form("brd", 0x61000000, 0xFF000000, (A24,), "brd", cycles=1, group="branch"))
_add(Form("call", 0x62000000, 0xFF000000, (A24,), "call", cycles=4, reads=("sp",),
          writes=("sp",), group="branch"))
_add(Form("rptb", 0x64000000, 0xFF000000, (A24,), "rptb", cycles=4, reads=("rc",),
          writes=("rs", "re"), group="branch"))

_COND_MASK = 0x1F << 16
# Bcond / BcondD: 011010 b25 (1 = PC-relative) 00 0 b21 (delayed) cond 20-16
for _d, _suffix, _cyc in ((0, "", 4), (1, "d", 1)):
    _add(Form("b{c}" + _suffix, 0x68000000 | _d << 21, 0xFFE00000 | 0xFFE0,
              (Field("regt", "target"),), "bcond", cycles=_cyc, reads=("target", "st"),
              cond_shift=16, group="branch", empty_cond=True))
    _add(Form("b{c}" + _suffix, 0x6A000000 | _d << 21, 0xFFE00000,
              (Field("rel16", "target", delay=1 + 2 * _d),), "bcond", cycles=_cyc,
              reads=("st",), cond_shift=16, group="branch", empty_cond=True))
    # DBcond / DBcondD: 011011 b25 ARn 24-22 b21 cond 20-16 (SPRU031 13 DBcond)
    _add(Form("db{c}" + _suffix, 0x6C000000 | _d << 21, 0xFE200000 | 0xFFE0,
              (Field("ar3", "ar", shift=22), Field("regt", "target")), "dbcond", cycles=_cyc,
              reads=("ar", "target", "st"), writes=("ar",), cond_shift=16, group="branch",
              empty_cond=True))
    _add(Form("db{c}" + _suffix, 0x6E000000 | _d << 21, 0xFE200000,
              (Field("ar3", "ar", shift=22), Field("rel16", "target", delay=1 + 2 * _d)),
              "dbcond", cycles=_cyc, reads=("ar", "st"), writes=("ar",), cond_shift=16,
              group="branch", empty_cond=True))
# CALLcond: 0111000 register / 0111001 PC-relative (SPRU031 13 CALLcond: 5 cycles)
_add(Form("call{c}", 0x70000000, 0xFFE0FFE0, (Field("regt", "target"),), "callcond", cycles=5,
          reads=("target", "st", "sp"), writes=("sp",), cond_shift=16, group="branch"))
_add(Form("call{c}", 0x72000000, 0xFFE00000, (Field("rel16", "target"),), "callcond", cycles=5,
          reads=("st", "sp"), writes=("sp",), cond_shift=16, group="branch"))
# TRAPcond N: 0111 0100 000 cond 20-16, bits 15-5 = 0000 0000 001 (0x20 + N)
_add(Form("trap{c}", 0x74000020, 0xFFE0FFE0, (Field("trap", "n"),), "trapcond", cycles=5,
          reads=("st", "sp"), writes=("sp", "st"), cond_shift=16, group="branch",
          empty_cond=True))
# RETIcond / RETScond (SPRU031 13: 4 cycles when taken)
_add(Form("reti{c}", 0x78000000, 0xFFE0FFFF, (), "reticond", cycles=4, reads=("st", "sp"),
          writes=("sp", "st"), cond_shift=16, group="branch", empty_cond=True))
_add(Form("rets{c}", 0x78800000, 0xFFE0FFFF, (), "retscond", cycles=4, reads=("st", "sp"),
          writes=("sp",), cond_shift=16, group="branch", empty_cond=True))

# ---- parallel: op || store, bits 31-30 = 11, op 29-25 ------------------------------------------
# fields: dst1 24-22, src1 (register) 21-19, src3 (store source) 18-16, dst2 (store address) 15-8,
# src2 (operation's indirect source) 7-0.  SPRU031 13 "parallel instructions".
def _par(op: int) -> int:
    return 0xC0000000 | op << 25


MP = 0xFE000000
_ST = {"f": ("stf", R3("src3", 16), IND8("dst2", 8)),
       "i": ("sti", R3("src3", 16), IND8("dst2", 8))}


def _par_store(name, op, first_fields, sem, kind, flags, note=""):
    stname, s_src, s_dst = _ST[kind]
    fields = tuple(first_fields) + (s_src, s_dst)
    # unary operations leave the src1 field (21-19) unused: it must be zero
    mask = MP if len(first_fields) == 3 else MP | 7 << 19
    _add(Form(f"{name}||{stname}", _par(op), mask, fields, sem, flags,
              reads=tuple(f.role for f in first_fields if f.role.startswith("src")) + ("src3",),
              writes=("dst1", "dst2"), split=len(first_fields), group="par-st", note=note))


D1 = R3("dst1", 22)
SRC2I = IND8("src2", 0)
SRC1R = R3("src1", 19)
# unary ops: written "op src2, dst1"
for _name, _op, _k, _fl in (("absf", 0x04, "f", FLT), ("absi", 0x05, "i", ARITH_NOC),
                            ("fix", 0x0A, "i", "VZNU"), ("float", 0x0B, "f", FLT),
                            ("ldf", 0x0C, "f", LOADF), ("ldi", 0x0D, "i", LOADI),
                            ("negf", 0x11, "f", FLT), ("negi", 0x12, "i", ARITH),
                            ("not", 0x13, "i", LOGIC)):
    _par_store(_name, _op, (SRC2I, D1), _name, _k, _fl)
# commutative binary ops: written "op src2(ind), src1(reg), dst1" (either order accepted)
for _name, _op, _k, _fl in (("addf3", 0x06, "f", FLT), ("addi3", 0x07, "i", ARITH),
                            ("and3", 0x08, "i", LOGIC), ("mpyf3", 0x0F, "f", FLT),
                            ("mpyi3", 0x10, "i", ARITH_NOC), ("or3", 0x14, "i", LOGIC),
                            ("xor3", 0x17, "i", LOGIC)):
    _par_store(_name, _op, (SRC2I, SRC1R, D1), _name, _k, _fl, note="commutative")
# non-commutative: written "op src1(reg), src2(ind), dst1": dst1 = src2 OP src1
for _name, _op, _k, _fl in (("ash3", 0x09, "i", ARITH), ("lsh3", 0x0E, "i", ARITH),
                            ("subf3", 0x15, "f", FLT), ("subi3", 0x16, "i", ARITH)):
    _par_store(_name, _op, (SRC1R, SRC2I, D1), _name, _k, _fl)

# the four load/store pairs (SPRU031 13 LDF||LDF etc.)
_add(Form("stf||stf", _par(0x00), MP | 7 << 19,
          (R3("src2", 22), IND8("dst2", 0), R3("src1", 16), IND8("dst1", 8)), "stf||stf",
          reads=("src1", "src2"), writes=("dst1", "dst2"), split=2, group="par-st"))
_add(Form("sti||sti", _par(0x01), MP | 7 << 19,
          (R3("src2", 22), IND8("dst2", 0), R3("src1", 16), IND8("dst1", 8)), "sti||sti",
          reads=("src1", "src2"), writes=("dst1", "dst2"), split=2, group="par-st"))
_add(Form("ldf||ldf", _par(0x02), MP | 7 << 16,
          (IND8("src2", 0), R3("dst2", 22), IND8("src1", 8), R3("dst1", 19)), "ldf||ldf", LOADF,
          reads=("src1", "src2"), writes=("dst1", "dst2"), split=2, group="par-st"))
_add(Form("ldi||ldi", _par(0x03), MP | 7 << 16,
          (IND8("src2", 0), R3("dst2", 22), IND8("src1", 8), R3("dst1", 19)), "ldi||ldi", LOADI,
          reads=("src1", "src2"), writes=("dst1", "dst2"), split=2, group="par-st"))

# ---- parallel multiply || add/subtract: bits 31-30 = 10, op 27-26, P 25-24 -----------------------
# fields: d1 23 (R0/R1), d2 22 (R2/R3), src1 21-19, src2 18-16 (registers), src3 15-8, src4 7-0
# (indirect).  P selects which sources feed which unit (SPRU031 13 MPYF3||ADDF3 table):
#   P=00: src3 * src4, src1 + src2    P=01: src3 * src1, src4 + src2
#   P=10: src1 * src2, src3 + src4    P=11: src3 * src1, src2 + src4
# Written order (GNU objdump, matches TI): mpy a, b, d1 || add c, d, d2 with add/sub d2 = d OP c.
MPY_P_ORDER = {
    0: (("src4", "src3"), ("src2", "src1")),
    1: (("src3", "src1"), ("src2", "src4")),
    2: (("src2", "src1"), ("src4", "src3")),
    3: (("src3", "src1"), ("src4", "src2")),
}
_MPY_FIELD = {"src1": R3("src1", 19), "src2": R3("src2", 16),
              "src3": IND8("src3", 8), "src4": IND8("src4", 0)}
_D1 = Field("r1", "d1", shift=23, base=0)
_D2 = Field("r1", "d2", shift=22, base=2)
for _mname, _aname, _op, _fl in (("mpyf3", "addf3", 0, PAR_MPY), ("mpyf3", "subf3", 1, PAR_MPY),
                                 ("mpyi3", "addi3", 2, PAR_MPY), ("mpyi3", "subi3", 3, PAR_MPY)):
    for _p, ((_a, _b), (_c, _d)) in MPY_P_ORDER.items():
        _add(Form(f"{_mname}||{_aname}", 0x80000000 | _op << 26 | _p << 24, 0xFF000000,
                  (_MPY_FIELD[_a], _MPY_FIELD[_b], _D1, _MPY_FIELD[_c], _MPY_FIELD[_d], _D2),
                  f"{_mname}||{_aname}", _fl, reads=("src1", "src2", "src3", "src4"),
                  writes=("d1", "d2"), split=3, group="par-mpy", note=f"P={_p}"))

# --------------------------------------------------------------------------------------------------
# Derived lookups (built once from the rows above)
# --------------------------------------------------------------------------------------------------
def base_mnemonic(name: str) -> str:
    """'addi3' -> 'addi' for matching written mnemonics that omit the 3 suffix."""
    return name[:-1] if name.endswith("3") else name


#: forms by the top 9 bits of the word, for the decoder (each form listed under every 9-bit
#: prefix its fixed bits allow)
FORMS_BY_TOP9: dict[int, list[Form]] = {}
for _f in FORMS:
    _m9 = _f.mask >> 23
    _b9 = _f.bits >> 23
    for _top in range(512):
        if _top & _m9 == _b9 & _m9:
            FORMS_BY_TOP9.setdefault(_top, []).append(_f)
# more specific (more fixed bits) first, so IDLE beats nothing and LOPOWER wins its prefix
for _lst in FORMS_BY_TOP9.values():
    _lst.sort(key=lambda f: -bin(f.mask).count("1"))

NUM_FORMS = len(FORMS)
