"""The compiled core's instruction handlers, generated from the instruction table.

    python -m emulator.cgen            # rewrites emulator/_ccore/gen_ops.h, gen_consts.h, gen_decode.h
    python -m emulator.cgen --check    # exit 1 if a checked-in file is stale

Every form of `emulator.isa.FORMS` becomes one C handler function (called through a table by
handler id) per combination of the addressing modes
its operand fields allow (a G field: register, direct, indirect or immediate; a 3-operand T field:
register or indirect), so a handler never tests a mode at run time.  A handler reads its operands
from the predecoded `Op` (register numbers, indirect modes, immediates already converted), runs
the semantics and returns the next PC.

What comes from the table: the forms, their fields, modes, flag sets (`Form.flags`), base cycles,
the integer arithmetic rules (`isa.INT_ARITH`: the infinitely precise result and the carry, the
same expressions the Python handlers use) and the condition table (`emulator.cpu.COND_TABLE`).
The semantics per `Form.sem` are written here once more in C, statement for statement in the
order emulator/cpu.py's generator emits its Python (operand reads, address-register updates and
stores in the same sequence), and the lockstep tests (tests/emulator/test_ccore_lockstep.py)
compare both cores instruction by instruction.

gen_consts.h holds the chip's numbers the C sources use (addresses, ST bits, vectors, the timing
rules' bus cycles, float constants), each read from the Python module that defines it
(CONSTANTS), so none is written twice; the board devices' numbers come the same way from
peripherals/cboard.py (gen_devices.h).

The generated files are checked in (reviewable, and a machine without this script's inputs still
builds); tests/emulator/test_ccore_gen.py fails when one is stale.  `handler_table()` is the one
numbering of the handlers, read by this generator and by the predecoder (emulator/ccore.py), and
`table_hash()` is compiled into the module so a stale build is refused at import.

gen_decode.h holds the decoder's tables for emulator/_ccore/decode.c (generate_decoder): per form
its fixed bits, fields, first handler and the facts of the predecoder's answer; the Python
decoder (emulator/decode.py) and predecoder stay the reference (tests/emulator/test_ccore_cdecode.py).
"""
from __future__ import annotations

import hashlib
import itertools
import re
import sys
from pathlib import Path

from . import isa

OUT = Path(__file__).resolve().parent / "_ccore" / "gen_ops.h"
CONSTS_OUT = OUT.with_name("gen_consts.h")
DECODE_OUT = OUT.with_name("gen_decode.h")

#: the chip's numbers the C sources use, each read from the one Python module that defines it:
#: (C name, module, attribute)
CONSTANTS = (
    ("ADDRESS_MASK", "emulator.bus", "ADDRESS_MASK"),
    ("PAGE_BITS", "emulator.bus", "PAGE_BITS"),
    ("PERIPH_START", "emulator.bus", "PERIPH_START"),
    ("PERIPH_END", "emulator.bus", "PERIPH_END"),
    ("RAM0_START", "emulator.bus", "RAM0_START"),
    ("RAM0_END", "emulator.bus", "RAM0_END"),
    ("RAM1_START", "emulator.bus", "RAM1_START"),
    ("RAM1_END", "emulator.bus", "RAM1_END"),
    ("FLUSH_REFILL", "emulator.timing", "FLUSH_REFILL"),
    ("EXT_READ_CYCLES", "emulator.timing", "EXT_READ_CYCLES"),
    ("EXT_WRITE_CYCLES", "emulator.timing", "EXT_WRITE_CYCLES"),
    ("EXT_WRITE_AFTER_READ_CYCLES", "emulator.timing", "EXT_WRITE_AFTER_READ_CYCLES"),
    ("GROUP_SP", "emulator.timing", "GROUP_SP"),
    ("RES_NONE", "emulator.timing", "RES_NONE"),
    ("RES_EXT", "emulator.timing", "RES_EXT"),
    ("RES_RAM0", "emulator.timing", "RES_RAM0"),
    ("RES_RAM1", "emulator.timing", "RES_RAM1"),
    ("RES_CACHE", "emulator.timing", "RES_CACHE"),
    ("RES_PERIPH", "emulator.timing", "RES_PERIPH"),
    ("ST_C", "emulator.cpu", "ST_C"),
    ("ST_V", "emulator.cpu", "ST_V"),
    ("ST_RM", "emulator.cpu", "ST_RM"),
    ("ST_CC", "emulator.cpu", "ST_CC"),
    ("ST_GIE", "emulator.cpu", "ST_GIE"),
    ("ST_MASK", "emulator.cpu", "ST_MASK"),
    ("CPU_INT_MASK", "emulator.cpu", "CPU_INT_MASK"),
    ("RESET_VECTOR", "emulator.cpu", "RESET_VECTOR"),
    ("INT_VECTOR_BASE", "emulator.cpu", "INT_VECTOR_BASE"),
    ("TRAP_VECTOR_BASE", "emulator.cpu", "TRAP_VECTOR_BASE"),
    ("BOOT_INT_BRANCH_BASE", "emulator.cpu", "BOOT_INT_BRANCH_BASE"),
    ("BOOT_TRAP_BRANCH_BASE", "emulator.cpu", "BOOT_TRAP_BRANCH_BASE"),
    ("IOF_WRITABLE", "emulator.cpu", "IOF_WRITABLE"),
    ("FLAG_C", "emulator.fpu", "FLAG_C"),
    ("FLAG_V", "emulator.fpu", "FLAG_V"),
    ("FLAG_Z", "emulator.fpu", "FLAG_Z"),
    ("FLAG_N", "emulator.fpu", "FLAG_N"),
    ("FLAG_UF", "emulator.fpu", "FLAG_UF"),
    ("FP_ZERO40", "emulator.fpu", "ZERO40"),
    ("FP_EXT_MAX_POS", "emulator.fpu", "EXT_MAX_POS"),
    ("FP_EXT_MAX_NEG", "emulator.fpu", "EXT_MAX_NEG"),
    ("FP_SINGLE_MAX_POS40", "emulator.fpu", "SINGLE_MAX_POS40"),
    ("INTERLOCK_LOAD", "emulator.isa", "INTERLOCK_LOAD"),
    ("INTERLOCK_STORE", "emulator.isa", "INTERLOCK_STORE"),
    ("INTERLOCK_SIGI", "emulator.isa", "INTERLOCK_SIGI"),
)


def c_literal(value) -> str:
    """A Python int or float as a C constant (an int while it fits one, else unsigned, 64-bit when
    it needs it)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"not a number: {value!r}")
    if isinstance(value, float):
        return repr(value)
    if value < 0:
        return f"({value})"
    if value < 256:
        return str(value)
    if value < 1 << 31:
        return f"{value:#x}"
    return f"{value:#x}u" if value <= 0xFFFFFFFF else f"{value:#x}ull"


def read_constants(constants) -> list[tuple[str, int | float, str]]:
    """(C name, value, where) of each (C name, module, attribute)."""
    import importlib
    return [(name, getattr(importlib.import_module(module), attr), f"{module}.{attr}")
            for name, module, attr in constants]


def constants_header(constants, source: str, guard: str) -> str:
    """`#define NAME value` for each (C name, value, where), naming where it comes from."""
    out = [f"/* GENERATED by {source}: do not edit. Each value is read from the Python named. */",
           f"#ifndef {guard}", f"#define {guard}"]
    for name, value, where in constants:
        out.append(f"#define {name} {c_literal(value)}  /* {where} */")
    out.append("#endif")
    return "\n".join(out) + "\n"


def generated_files() -> dict[Path, str]:
    """Every file this generator writes, with its content."""
    from . import cabi
    consts = read_constants(CONSTANTS) + [(n, v, "emulator.cabi") for n, v in cabi.c_constants()]
    return {OUT: generate(),
            CONSTS_OUT: constants_header(consts, "`python -m emulator.cgen`", "C31_GEN_CONSTS_H"),
            DECODE_OUT: generate_decoder()}

# field kinds whose mode is chosen per handler: G (0 reg, 1 direct, 2 indirect, 3 immediate) and
# T (0 reg, 1 indirect)
_G_MODES = ("reg", "dir", "ind", "imm")
_T_MODES = ("reg", "ind")


def _field_modes(f: isa.Field) -> tuple[str, ...]:
    if f.kind == "g":
        return tuple(_G_MODES[m] for m in f.modes)
    if f.kind == "t3":
        return _T_MODES
    if f.kind == "ind8":
        return ("ind",)
    if f.kind in ("reg", "r3", "r1", "ar3", "regt"):
        return ("reg",)
    return ("imm",)          # rel16, abs24, trap: a constant in the Op


def handler_table() -> dict[tuple[int, tuple[str, ...]], int]:
    """(form index, operand modes) -> handler id (1-based; 0 means "not decoded")."""
    table = {}
    hid = 1
    for i, f in enumerate(isa.FORMS):
        for modes in itertools.product(*(_field_modes(fl) for fl in f.fields)):
            table[(i, modes)] = hid
            hid += 1
    return table


def table_hash() -> str:
    h = hashlib.sha256()
    for (i, modes), hid in sorted(handler_table().items(), key=lambda kv: kv[1]):
        f = isa.FORMS[i]
        h.update(f"{hid}:{i}:{f.name}:{f.sem}:{f.flags}:{f.cycles}:{','.join(modes)};".encode())
    return h.hexdigest()[:16]


# --------------------------------------------------------------------------------------------------
# C emission
# --------------------------------------------------------------------------------------------------
M32 = 0xFFFFFFFF
ST_V, ST_UF = 0x2, 0x10
FLAG_BITS = {"C": 0x1, "V": 0x2, "Z": 0x4, "N": 0x8, "U": 0x10}


def _flagmask(flags: str) -> int:
    m = 0
    for ch in flags:
        m |= FLAG_BITS[ch]
    return m


class Opnd:
    """One operand of the handler being generated: field index i in the Op, and its mode."""

    def __init__(self, i: int, field: isa.Field, mode: str):
        self.i = i
        self.field = field
        self.mode = mode

    @property
    def reg(self) -> str:
        return f"op->o[{self.i}].reg"

    @property
    def val(self) -> str:
        return f"op->o[{self.i}].val"

    @property
    def fval(self) -> str:
        return f"op->o[{self.i}].fval"

    @property
    def is_mem(self) -> bool:
        return self.mode in ("dir", "ind")


class CGen:
    def __init__(self, form: isa.Form, modes: tuple[str, ...]):
        self.form = form
        self.ops = [Opnd(i, f, m) for i, (f, m) in enumerate(zip(form.fields, modes))]
        self.raw = {o.field.role: o for o in self.ops}
        self.lines: list[str] = []
        self.n = 0
        self.depth = 0

    def tmp(self, p="t"):
        self.n += 1
        return f"{p}{self.n}"

    def emit(self, s, indent=0):
        self.lines.append("    " * (self.depth + indent) + s)

    # -- addressing ---------------------------------------------------------------------------
    def ea(self, o: Opnd) -> str:
        a = self.tmp("a")
        if o.mode == "dir":
            self.emit(f"uint32_t {a} = (uint32_t)(R[16] & 0xFF) << 16 | (uint32_t){o.val};")
        else:
            self.emit(f"uint32_t {a} = ea_ind(m, &op->o[{o.i}]);")
        return a

    def read_mem(self, a: str) -> str:
        v = self.tmp("m")
        self.emit(f"uint32_t {v} = RDK({a});")
        return v

    def write_mem(self, a: str, vexpr: str) -> None:
        self.emit(f"WRK({a}, {vexpr});")

    # -- operand values -----------------------------------------------------------------------
    def int_src(self, o: Opnd) -> str:
        if o.mode == "reg":
            return f"((uint32_t)R[{o.reg}])"
        if o.mode == "imm":
            return f"((uint32_t){o.val})"
        return self.read_mem(self.ea(o))

    def flt_src(self, o: Opnd) -> str:
        if o.mode == "reg":
            return f"R[{o.reg}]"
        if o.mode == "imm":
            return f"((uint64_t){o.fval})"
        v = self.read_mem(self.ea(o))
        f = self.tmp("f")
        self.emit(f"uint64_t {f} = single_to_ext({v});")
        return f

    def int_dst(self, n: str, expr: str) -> None:
        self.emit(f"INT_DST({n}, {expr});")

    def set_flags(self, mask: int, nf: str) -> None:
        if not mask:
            return
        latch = ""
        if mask & ST_V:
            latch += f" | ((uint64_t)({nf} & 2) << 4)"
        if mask & ST_UF:
            latch += f" | ((uint64_t)({nf} & 16) << 2)"
        self.emit(f"R[21] = (R[21] & {~mask & M32:#x}ULL) | (uint64_t)({nf} & {mask:#x}){latch};")

    # -- integer ALU ------------------------------------------------------------------------------
    def int_op(self, kind: str, x: str, y: str, flags: str | None) -> tuple[str, str | None]:
        """res = x OP y; `flags` None (no flags) or a C condition telling whether the flags are
        written (computed only then).  Returns (res var, flag var or None)."""
        e = self.emit
        res = self.tmp("res")
        nf = self.tmp("nf") if flags else None
        X, Y = self.tmp("x"), self.tmp("y")
        e(f"uint32_t {X} = {x};")
        e(f"uint32_t {Y} = {y};")
        e(f"(void){X}; (void){Y};")
        e(f"uint32_t {res};")
        if nf:
            e(f"uint32_t {nf} = 0;")
        zn = f"(({res} == 0) << 2 | ({res} >> 31) << 3)"
        if kind in isa.INT_ARITH:
            self._int_arith(isa.INT_ARITH[kind], X, Y, res, nf, flags)
        elif kind in ("and", "andn", "or", "xor", "not"):
            expr = {"and": f"{X} & {Y}", "andn": f"{X} & ({Y} ^ 0xFFFFFFFFu)",
                    "or": f"{X} | {Y}", "xor": f"{X} ^ {Y}", "not": f"{Y} ^ 0xFFFFFFFFu"}[kind]
            e(f"{res} = {expr};")
            if nf:
                e(f"{nf} = {zn};")
        elif kind in ("ash", "lsh"):
            c, v = self.tmp("c"), self.tmp("v")
            e(f"uint32_t {c}, {v};")
            e(f"{res} = int_{kind}({X}, (int)(({Y} & 0x7F) ^ 0x40) - 0x40, &{c}, &{v});")
            if nf:
                e(f"{nf} = {c} | {v} << 1 | {zn};")
        elif kind in ("rol", "rolc", "ror", "rorc"):
            expr = {"rol": f"({X} << 1 | {X} >> 31)",
                    "rolc": f"({X} << 1 | (uint32_t)(R[21] & 1))",
                    "ror": f"({X} >> 1 | ({X} & 1) << 31)",
                    "rorc": f"({X} >> 1 | (uint32_t)(R[21] & 1) << 31)"}[kind]
            cout = f"{X} >> 31" if kind.startswith("rol") else f"{X} & 1"
            e(f"{res} = {expr};")
            if nf:
                e(f"{nf} = ({cout}) | {zn};")
        elif kind == "subc":
            t = self.tmp("t")
            e(f"int64_t {t} = (int64_t){X} - (int64_t){Y};")
            e(f"{res} = {t} >= 0 ? (uint32_t)(({t} << 1) | 1) : ({X} << 1);")
        elif kind == "ld":
            e(f"{res} = {Y};")
            if nf:
                e(f"{nf} = {zn};")
        else:
            raise AssertionError(kind)
        return res, nf

    def _int_arith(self, op: isa.IntArith, X, Y, res, nf, flags) -> None:
        e = self.emit
        names = {"sx": f"((int64_t)(int32_t){X})", "sy": f"((int64_t)(int32_t){Y})",
                 "ux": f"((int64_t){X})", "uy": f"((int64_t){Y})",
                 "sx24": f"((int64_t)((int32_t)({X} << 8) >> 8))",
                 "sy24": f"((int64_t)((int32_t)({Y} << 8) >> 8))",
                 "cin": "((int64_t)(R[21] & 1))"}

        def c_expr(expr: str) -> str:
            expr = re.sub(r"\b(sx24|sy24|sx|sy|ux|uy|cin)\b", lambda m: names[m.group(1)], expr)
            return expr.replace("ABS(", "ABS64(")
        t = self.tmp("t")
        e(f"int64_t {t} = {c_expr(op.exact)};")
        e(f"{res} = (uint32_t){t};")
        fits = f"({t} >= -0x80000000LL && {t} <= 0x7FFFFFFFLL)"
        sat = f"{res} = {t} > 0 ? 0x7FFFFFFFu : 0x80000000u;"
        if nf is None:
            e(f"if (m->cfg.ovm_all_destinations && (R[21] & 0x80) && !{fits}) {sat}")
            return
        v = self.tmp("v")
        e(f"uint32_t {v} = {fits} ? 0 : 1;")
        c = None
        if op.carry:
            c = self.tmp("c")
            e(f"uint32_t {c} = (uint32_t)({c_expr(op.carry)});")
        e(f"if ({v} && (R[21] & 0x80)) {{")
        if flags != "1":
            # the flags are not written (a non-R destination): saturation as without flags
            e(f"    if ({flags} || m->cfg.ovm_all_destinations) {sat}")
        else:
            e(f"    {sat}")
        if c is not None:
            e(f"    if (m->cfg.int_ovm_carry_clear) {c} = 0;")
        e("}")
        z = f"({t} == 0)"
        e(f"{nf} = {'%s | ' % c if c else ''}{v} << 1 | "
          f"(m->cfg.int_overflow_z_exact ? {z} : ({res} == 0)) << 2 | ({t} < 0) << 3;")

    # -- float ALU -----------------------------------------------------------------------------
    def flt_op(self, kind: str, x: str | None, y: str) -> tuple[str, str]:
        res, nf = self.tmp("res"), self.tmp("nf")
        fr = self.tmp("fr")
        if kind in ("addf", "subf", "mpyf"):
            self.emit(f"fres {fr} = fp_{kind}(&m->fs, {x}, {y});")
        elif kind in ("absf", "negf", "norm", "rnd"):
            self.emit(f"fres {fr} = fp_{kind}(&m->fs, {y});")
        elif kind == "ldf":
            self.emit(f"fres {fr}; {fr}.v = {y}; {fr}.f = ldf_flags({fr}.v);")
        else:
            raise AssertionError(kind)
        self.emit(f"uint64_t {res} = {fr}.v; uint32_t {nf} = {fr}.f;")
        return res, nf

    def cond(self) -> str:
        return "COND(op->cond)"


# same semantics tables as emulator/cpu.py's generator (kept in the same shape on purpose)
_INT2 = {
    "addi": ("add", "dst", "src"), "addc": ("addc", "dst", "src"), "subi": ("sub", "dst", "src"),
    "subb": ("subb", "dst", "src"), "subri": ("sub", "src", "dst"),
    "subrb": ("subb", "src", "dst"), "cmpi": ("sub", "src2", "src"),
    "negi": ("sub", None, "src"), "negb": ("subb", None, "src"), "mpyi": ("mpy", "dst", "src"),
    "absi": ("abs", None, "src"), "and": ("and", "dst", "src"), "andn": ("andn", "dst", "src"),
    "or": ("or", "dst", "src"), "xor": ("xor", "dst", "src"), "not": ("not", None, "src"),
    "tstb": ("and", "src2", "src"), "ash": ("ash", "dst", "src"), "lsh": ("lsh", "dst", "src"),
    "subc": ("subc", "dst", "src"), "ldi": ("ld", None, "src"), "ldii": ("ld", None, "src"),
    "ldicond": ("ld", None, "src"),
    "rol": ("rol", "dst", None), "rolc": ("rolc", "dst", None), "ror": ("ror", "dst", None),
    "rorc": ("rorc", "dst", None),
}
_INT3 = {"addc3": "addc", "addi3": "add", "and3": "and", "andn3": "andn", "ash3": "ash",
         "cmpi3": "sub", "lsh3": "lsh", "mpyi3": "mpy", "or3": "or", "subb3": "subb",
         "subi3": "sub", "tstb3": "and", "xor3": "xor"}
_COMPARES = {"cmpi", "tstb", "cmpi3", "tstb3", "cmpf", "cmpf3"}
_FLT2 = {"addf": ("addf", "dst", "src"), "subf": ("subf", "dst", "src"),
         "subrf": ("subf", "src", "dst"), "mpyf": ("mpyf", "dst", "src"),
         "absf": ("absf", None, "src"), "negf": ("negf", None, "src"),
         "norm": ("norm", None, "src"), "rnd": ("rnd", None, "src"), "ldf": ("ldf", None, "src"),
         "ldfi": ("ldf", None, "src"), "ldfcond": ("ldf", None, "src")}
_FLT3 = {"addf3": "addf", "subf3": "subf", "mpyf3": "mpyf"}
_PAR_INT = {"absi": "abs", "fix": None, "ldi": "ld", "negi": "sub", "not": "not",
            "addi3": "add", "and3": "and", "mpyi3": "mpy", "or3": "or", "xor3": "xor",
            "ash3": "ash", "lsh3": "lsh", "subi3": "sub"}
_PAR_FLT = {"absf": "absf", "float": None, "ldf": "ldf", "negf": "negf", "addf3": "addf",
            "mpyf3": "mpyf", "subf3": "subf"}


def _body(g: CGen) -> None:
    f = g.form
    sem = f.sem
    raw = g.raw
    e = g.emit
    nxt = "nxt"
    mask = _flagmask(f.flags)

    if f.group == "par-st" and sem not in ("stf||stf", "sti||sti", "ldf||ldf", "ldi||ldi"):
        _par_store(g, mask)
        return
    if f.group == "par-mpy":
        _par_mpy(g, mask)
        return

    if sem in _INT2 and f.group in ("2op", "cond-load"):
        kind, xr, yr = _INT2[sem]
        dst = raw.get("dst") or raw.get("src2")
        dn = dst.reg
        x = g.int_src(raw[xr]) if xr else "0"
        y = g.int_src(raw[yr]) if yr else "0"
        if sem == "ldicond":
            res, _ = g.int_op(kind, x, y, None)
            e(f"if ({g.cond()}) INT_DST({dn}, {res});")
            e(f"return {nxt};")
            return
        if not mask:
            flags = None
        elif sem in _COMPARES:
            flags = "1"
        else:
            flags = f"({dn} < 8)"
        res, nf = g.int_op(kind, x, y, flags)
        if sem not in _COMPARES:
            g.int_dst(dn, res)
        if nf:
            if flags == "1":
                g.set_flags(mask, nf)
            else:
                e(f"if {flags} {{")
                g.depth += 1
                g.set_flags(mask, nf)
                g.depth -= 1
                e("}")
        e(f"return {nxt};")
        return

    if sem in _INT3:
        kind = _INT3[sem]
        x = g.int_src(raw["src1"])
        y = g.int_src(raw["src2"])
        dst = raw.get("dst")
        if not mask:
            flags = None
        elif sem in _COMPARES:
            flags = "1"
        else:
            flags = f"({dst.reg} < 8)"
        res, nf = g.int_op(kind, x, y, flags)
        if dst is not None:
            g.int_dst(dst.reg, res)
        if nf:
            if flags == "1":
                g.set_flags(mask, nf)
            else:
                e(f"if {flags} {{")
                g.depth += 1
                g.set_flags(mask, nf)
                g.depth -= 1
                e("}")
        e(f"return {nxt};")
        return

    if sem in _FLT2 and f.group in ("2op", "cond-load"):
        kind, xr, yr = _FLT2[sem]
        dn = raw["dst"].reg
        x = g.flt_src(raw[xr]) if xr else None
        y = g.flt_src(raw[yr])
        if sem == "ldfcond":
            e(f"if ({g.cond()}) R[{dn}] = {y};")
            e(f"return {nxt};")
            return
        res, nf = g.flt_op(kind, x, y)
        e(f"R[{dn}] = {res};")
        g.set_flags(mask, nf)
        e(f"return {nxt};")
        return

    if sem in _FLT3:
        x = g.flt_src(raw["src1"])
        y = g.flt_src(raw["src2"])
        res, nf = g.flt_op(_FLT3[sem], x, y)
        e(f"R[{raw['dst'].reg}] = {res};")
        g.set_flags(mask, nf)
        e(f"return {nxt};")
        return

    if sem in ("cmpf", "cmpf3"):
        if sem == "cmpf":
            x, y = g.flt_src(raw["src2"]), g.flt_src(raw["src"])
        else:
            x, y = g.flt_src(raw["src1"]), g.flt_src(raw["src2"])
        e(f"uint32_t nf = fp_cmpf(&m->fs, {x}, {y});")
        g.set_flags(mask, "nf")
        e(f"return {nxt};")
        return

    if sem == "fix":
        y = g.flt_src(raw["src"])
        dn = raw["dst"].reg
        e(f"fres fr = fp_fix({y});")
        g.int_dst(dn, "(uint32_t)fr.v")
        e(f"if ({dn} < 8) {{")
        g.depth += 1
        g.set_flags(mask, "fr.f")
        g.depth -= 1
        e("}")
        e(f"return {nxt};")
        return
    if sem == "float":
        y = g.int_src(raw["src"])
        e(f"fres fr = fp_float({y});")
        e(f"R[{raw['dst'].reg}] = fr.v;")
        g.set_flags(mask, "fr.f")
        e(f"return {nxt};")
        return
    if sem in ("lde", "ldm"):
        y = g.flt_src(raw["src"])
        dn = raw["dst"].reg
        e(f"R[{dn}] = fp_{sem}(R[{dn}], {y});")
        if mask:
            e(f"uint32_t nf = ldf_flags(R[{dn}]);")
            g.set_flags(mask, "nf")
        e(f"return {nxt};")
        return

    if sem in ("sti", "stii", "stf", "stfi"):
        sn = raw["src"].reg
        val = f"ext_to_single(R[{sn}])" if sem.startswith("stf") else f"((uint32_t)R[{sn}])"
        e(f"uint32_t sv = {val};")
        a = g.ea(raw["dst"])
        g.write_mem(a, "sv")
        e(f"return {nxt};")
        return
    if sem in ("push", "pushf"):
        sn = raw["src"].reg
        val = f"ext_to_single(R[{sn}])" if sem == "pushf" else f"((uint32_t)R[{sn}])"
        e(f"uint32_t sv = {val};")
        e("R[20] = (R[20] + 1) & 0xFFFFFFFFu;")
        e("uint32_t a = (uint32_t)R[20] & 0xFFFFFF;")
        g.write_mem("a", "sv")
        e(f"return {nxt};")
        return
    if sem in ("pop", "popf"):
        dn = raw["dst"].reg
        e("uint32_t a = (uint32_t)R[20] & 0xFFFFFF;")
        v = g.read_mem("a")
        e("R[20] = (R[20] - 1) & 0xFFFFFFFFu;")
        if sem == "popf":
            e(f"R[{dn}] = single_to_ext({v});")
            e(f"uint32_t nf = ldf_flags(R[{dn}]);")
            g.set_flags(mask, "nf")
        else:
            g.int_dst(dn, v)
            e(f"if ({dn} < 8) {{")
            g.depth += 1
            e(f"uint32_t nf = ({v} == 0) << 2 | ({v} >> 31) << 3;")
            g.set_flags(mask, "nf")
            g.depth -= 1
            e("}")
        e(f"return {nxt};")
        return

    if sem in ("stf||stf", "sti||sti"):
        n2, n1 = raw["src2"].reg, raw["src1"].reg
        if sem == "stf||stf":
            e(f"uint32_t v2 = ext_to_single(R[{n2}]);")
            e(f"uint32_t v1 = ext_to_single(R[{n1}]);")
        else:
            e(f"uint32_t v2 = (uint32_t)R[{n2}];")
            e(f"uint32_t v1 = (uint32_t)R[{n1}];")
        a2 = g.ea(raw["dst2"])
        a1 = g.ea(raw["dst1"])
        g.write_mem(a2, "v2")
        g.write_mem(a1, "v1")
        e(f"return {nxt};")
        return
    if sem in ("ldf||ldf", "ldi||ldi"):
        a2 = g.ea(raw["src2"])
        a1 = g.ea(raw["src1"])
        m2 = g.read_mem(a2)
        m1 = g.read_mem(a1)
        n2, n1 = raw["dst2"].reg, raw["dst1"].reg
        if sem == "ldf||ldf":
            e(f"R[{n2}] = single_to_ext({m2});")
            e(f"R[{n1}] = single_to_ext({m1});")
            e(f"uint32_t nf = ldf_flags(R[{n1}]);")
        else:
            e(f"R[{n2}] = (R[{n2}] & 0xFF00000000ULL) | {m2};")
            e(f"R[{n1}] = (R[{n1}] & 0xFF00000000ULL) | {m1};")
            e(f"uint32_t nf = ({m1} == 0) << 2 | ({m1} >> 31) << 3;")
        g.set_flags(mask, "nf")
        e(f"return {nxt};")
        return

    # ---- program control ---------------------------------------------------------------------
    if sem == "br":
        e(f"return (uint32_t){raw['target'].val};")
        return
    if sem == "brd":
        e(f"delayed(m, (int64_t){raw['target'].val});")
        e(f"return {nxt};")
        return
    if sem in ("bcond", "dbcond", "callcond"):
        t = raw["target"]
        tgt = f"(uint32_t){t.val}" if t.field.kind == "rel16" else f"((uint32_t)R[{t.reg}] & 0xFFFFFF)"
        test = g.cond()
        if sem == "dbcond":
            n = raw["ar"].reg
            e(f"uint64_t x = R[{n}];")
            e(f"R[{n}] = (x & 0xFF000000u) | ((x - 1) & 0xFFFFFF);")
            test = f"({test} && !(R[{n}] & 0x800000))"
        delayed = f.cycles == 1 and f.name.endswith("d")
        if sem == "callcond":
            e(f"if ({test}) {{")
            e("    R[20] = (R[20] + 1) & 0xFFFFFFFFu;")
            e("    uint32_t a = (uint32_t)R[20] & 0xFFFFFF;")
            e(f"    WRK(a, {nxt});")
            e(f"    return {tgt};")
            e("}")
            e(f"return {nxt};")
            return
        if delayed:
            e(f"delayed(m, {test} ? (int64_t)({tgt}) : -1);")
            e(f"return {nxt};")
        else:
            e(f"return {test} ? {tgt} : {nxt};")
        return
    if sem == "call":
        e("R[20] = (R[20] + 1) & 0xFFFFFFFFu;")
        e("uint32_t a = (uint32_t)R[20] & 0xFFFFFF;")
        g.write_mem("a", nxt)
        e(f"return (uint32_t){raw['target'].val};")
        return
    if sem == "trapcond":
        n = raw["n"].val
        e(f"if (!{g.cond()}) return {nxt};")
        e(f"return trap(m, (uint32_t){n}, {nxt});")
        return
    if sem in ("reticond", "retscond"):
        e(f"if (!{g.cond()}) return {nxt};")
        e("uint32_t a = (uint32_t)R[20] & 0xFFFFFF;")
        v = g.read_mem("a")
        e("R[20] = (R[20] - 1) & 0xFFFFFFFFu;")
        if sem == "reticond":
            e(f"return reti(m, {v});")
        else:
            e(f"return {v} & 0xFFFFFF;")
        return
    if sem == "rptb":
        e(f"rptb_start(m, {nxt}, (uint32_t){raw['target'].val});")
        e(f"return {nxt};")
        return
    if sem == "rpts":
        y = g.int_src(raw["src"])
        e(f"rpts_start(m, {y}, {nxt});")
        e(f"return {nxt};")
        return
    if sem == "nop":
        o = raw.get("src")
        if o is not None and o.mode == "ind":
            e(f"(void){g.ea(o)};")
        e(f"return {nxt};")
        return
    if sem == "iack":
        v = g.read_mem(g.ea(raw["src"]))
        e(f"(void){v};")
        e(f"return {nxt};")
        return
    if sem in ("idle", "idle2"):
        e(f"return idle(m, {nxt}, {1 if sem == 'idle2' else 0});")
        return
    if sem in ("lopower", "maxspeed"):
        e(f"lopower(m, {1 if sem == 'lopower' else 0});")
        e(f"return {nxt};")
        return
    if sem == "sigi":
        e(f"return {nxt};")
        return
    if sem == "swi":
        e(f"return swi(m, {nxt});")
        return
    raise AssertionError(f"no semantics for {sem!r}")


def _par_store(g: CGen, mask: int) -> None:
    raw = g.raw
    e = g.emit
    f = g.form
    sem = f.sem
    dn = raw["dst1"].reg
    binary = "src1" in raw
    commutative = f.note == "commutative"
    if sem in _PAR_INT:
        kind = _PAR_INT[sem]
        y2 = g.int_src(raw["src2"])
        if binary:
            y1 = g.int_src(raw["src1"])
            x, y = (y1, y2) if commutative else (y2, y1)
        else:
            x, y = "0", y2
        if sem == "fix":
            f2 = g.tmp("f")
            e(f"uint64_t {f2} = single_to_ext({y2});")
            e(f"fres fr = fp_fix({f2});")
            res, nf = "((uint32_t)fr.v)", "fr.f"
        else:
            res, nf = g.int_op(kind, x, y, "1")
        is_float_dst = False
    else:
        kind = _PAR_FLT[sem]
        if sem == "float":
            y = g.int_src(raw["src2"])
            e(f"fres fr = fp_float({y});")
            res, nf = "fr.v", "fr.f"
        else:
            y2 = g.flt_src(raw["src2"])
            if binary:
                y1 = g.flt_src(raw["src1"])
                x, y = (y1, y2) if commutative else (y2, y1)
            else:
                x, y = None, y2
            res, nf = g.flt_op(kind, x, y)
        is_float_dst = True
    sn = raw["src3"].reg
    if f.name.endswith("stf"):
        e(f"uint32_t sv = ext_to_single(R[{sn}]);")
    else:
        e(f"uint32_t sv = (uint32_t)R[{sn}];")
    a = g.ea(raw["dst2"])
    g.write_mem(a, "sv")
    if is_float_dst:
        e(f"R[{dn}] = {res};")
    else:
        e(f"R[{dn}] = (R[{dn}] & 0xFF00000000ULL) | {res};")
    g.set_flags(mask, nf)
    e("return nxt;")


def _par_mpy(g: CGen, mask: int) -> None:
    e = g.emit
    a, b, d1, c, dd, d2 = g.ops
    mname, aname = g.form.sem.split("||")
    is_float = mname == "mpyf3"
    rd = g.flt_src if is_float else g.int_src
    va, vb, vc, vd = rd(a), rd(b), rd(c), rd(dd)
    n1, n2 = d1.reg, d2.reg
    if is_float:
        e(f"fres fm = fp_mpyf(&m->fs, {va}, {vb});")
        op = "addf" if aname == "addf3" else "subf"
        e(f"fres fs = fp_{op}(&m->fs, {vd}, {vc});")
        e(f"R[{n1}] = fm.v;")
        e(f"R[{n2}] = fs.v;")
        e("uint32_t nf = (m->cfg.par_mpy_nz_add ? (fs.f & 0xC) : 0) | ((fm.f | fs.f) & 0x12);")
    else:
        mres, fm = g.int_op("mpy", va, vb, "1")
        sres, fs = g.int_op("add" if aname == "addi3" else "sub", vd, vc, "1")
        e(f"R[{n1}] = (R[{n1}] & 0xFF00000000ULL) | {mres};")
        e(f"R[{n2}] = (R[{n2}] & 0xFF00000000ULL) | {sres};")
        e(f"uint32_t nf = (m->cfg.par_mpy_nz_add ? ({fs} & 0xC) : 0) | (({fm} | {fs}) & 0x2);")
    g.set_flags(mask, "nf")
    e("return nxt;")


def generate() -> str:
    from .cpu import COND_TABLE
    out = ["/* GENERATED by `python -m emulator.cgen` from emulator/isa.py: do not edit. */",
           f'#define C31_TABLE_HASH "{table_hash()}"', ""]
    out.append("static const uint8_t COND_TABLE_C[32][128] = {")
    for code in range(32):
        row = COND_TABLE.get(code)
        vals = ",".join("1" if (row and row[st]) else "0" for st in range(128))
        out.append(f"    {{{vals}}},")
    out.append("};")
    out.append("")
    out.append("#define C31_NUM_HANDLERS %d" % (len(handler_table()) + 1))
    out.append("")
    # each handler's body once, as an inline function of the access context ctx_ (RDK/WRK:
    # CTX_ANY tests the timing model and the access log at each access, CTX_TIMED knows them),
    # compiled as two functions per handler with a table of each (a call through the table, not
    # a switch inlined into every run loop: the loops keep their state in registers across it;
    # inlined into the external-fetch run, the handlers cost it more than the calls): OP_FN for
    # any run, OP_FN_TIMED for the external-fetch run (exec_op_timed), where nearly every
    # instruction executes
    out.append("typedef uint32_t (*OpFn)(Machine *m, const Op *op, uint32_t pc);")
    out.append("")
    out.append("static uint32_t op_illegal(Machine *m, const Op *op, uint32_t pc) {")
    out.append("    return illegal_op(m, op, pc);")
    out.append("}")
    table = sorted(handler_table().items(), key=lambda kv: kv[1])
    for (i, modes), hid in table:
        f = isa.FORMS[i]
        g = CGen(f, modes)
        _body(g)
        kind = isa.INTERLOCKED.get(f.sem)
        if kind is not None:
            # after the instruction's own work, before its return (its only one)
            assert g.lines[-1] == "return nxt;", g.lines
            g.lines.insert(len(g.lines) - 1, f"interlock(m, INTERLOCK_{kind.upper()});")
        out.append("")
        out.append(f"/* {f.name} {' '.join(modes)} ({f.sem}) */")
        out.append(f"static inline __attribute__((always_inline)) uint32_t opk_{hid}("
                   "Machine *m, const Op *op, uint32_t pc, const int ctx_) {")
        out.append("    uint64_t *R = m->r;")
        out.append("    uint32_t nxt = (pc + 1) & 0xFFFFFF;")
        out.append("    (void)R; (void)nxt; (void)pc; (void)ctx_;")
        out.extend("    " + ln for ln in g.lines)
        out.append("}")
        out.append(f"static uint32_t op_{hid}(Machine *m, const Op *op, uint32_t pc) {{ "
                   f"return opk_{hid}(m, op, pc, CTX_ANY); }}")
        out.append(f"static uint32_t opt_{hid}(Machine *m, const Op *op, uint32_t pc) {{ "
                   f"return opk_{hid}(m, op, pc, CTX_TIMED); }}")
    for table_name, prefix in (("OP_FN", "op_"), ("OP_FN_TIMED", "opt_")):
        fns = ["op_illegal"] * (len(table) + 2)           # 0: not decoded; the last: illegal
        for _, hid in table:
            fns[hid] = f"{prefix}{hid}"
        out.append("")
        out.append(f"static const OpFn {table_name}[C31_NUM_HANDLERS + 1] = {{")
        out.extend(f"    {fn}," for fn in fns)
        out.append("};")
    out.append("")
    out.append("/* op->h is within the table: the predecoders store at most C31_NUM_HANDLERS (illegal) */")
    out.append("static inline __attribute__((always_inline)) uint32_t exec_op(Machine *m, const Op *op, uint32_t pc) {")
    out.append("    return OP_FN[op->h](m, op, pc);")
    out.append("}")
    out.append("")
    out.append("/* exec_op with the timing model on and the access log off (CTX_TIMED) */")
    out.append("static inline __attribute__((always_inline)) uint32_t exec_op_timed(Machine *m, const Op *op, uint32_t pc) {")
    out.append("    return OP_FN_TIMED[op->h](m, op, pc);")
    out.append("}")
    return "\n".join(out) + "\n"


# the C predecoder's field kinds (emulator.isa.Field.kind) and immediate readings (Field.imm)
_DK = ("reg", "g", "t3", "ind8", "r3", "r1", "ar3", "rel16", "abs24", "regt", "trap")
_IMM = ("s16", "u16", "f16")


def generate_decoder() -> str:
    """emulator/_ccore/gen_decode.h: the tables of emulator.decode's decoder and of the answer
    emulator.ccore.Predecoder makes of a decoded word (handler, flags, timing.instr_timing's
    register groups), for decode.c's c_predecode; tests/emulator/test_ccore_cdecode.py checks the
    two answer alike."""
    from . import cpu as _cpu
    from . import timing as _timing
    out = ["/* GENERATED by `python -m emulator.cgen` from emulator/isa.py, emulator/decode.py's",
           " * rules and emulator/timing.py's instr_timing: do not edit. */",
           "#ifndef C31_GEN_DECODE_H", "#define C31_GEN_DECODE_H", ""]
    for i, k in enumerate(_DK):
        out.append(f"#define DK_{k.upper()} {i}")
    for i, k in enumerate(_IMM):
        out.append(f"#define DIMM_{k.upper()} {i}")
    out.append(f"#define D_IDLE_WORD {c_literal(next(f.bits for f in isa.FORMS if f.name == 'idle'))}")
    out.append(f"#define D_NUM_REGS {isa.NUM_REGS}")
    out.append(f"#define D_GROUP_AR {_timing.GROUP_AR}")
    out.append(f"#define D_GROUP_DP {_timing.GROUP_DP}")
    out.append(f"#define D_GROUP_SP {_timing.GROUP_SP}")
    out.append(f"#define D_ILLEGAL_HANDLER {len(handler_table()) + 1}")
    out.append("")
    out.append("typedef struct {")
    out.append("    uint8_t kind, shift, regs_r, imm, tbit, base, delay;")
    out.append("    int8_t pos[4];        /* g: the handler mode's place per G value (-1 not allowed);")
    out.append("                             t3: [register, indirect] */")
    out.append("    uint16_t stride;      /* the handler id's step per mode place */")
    out.append("} DField;")
    out.append("")
    out.append("typedef struct {")
    out.append("    uint32_t bits, mask;")
    out.append("    int8_t cond_shift;")
    out.append("    uint8_t nf, cycles, forbidden, flush, sp, dbcond, nop;")
    out.append("    int8_t src;           /* the field whose role is \"src\" (the last such), -1 none */")
    out.append("    uint8_t writes;       /* fields (bits) whose register the instruction writes */")
    out.append("    uint16_t h0;          /* the handler of the first modes */")
    out.append("    DField f[6];")
    out.append("} DForm;")
    out.append("")
    table = handler_table()
    first = {}
    for (i, modes), hid in table.items():
        first[i] = min(first.get(i, hid), hid)
    out.append(f"static const DForm DFORMS[{len(isa.FORMS)}] = {{")
    for i, f in enumerate(isa.FORMS):
        assert len(f.fields) <= 6
        nmodes = [len(_field_modes(fl)) for fl in f.fields]
        fields = []
        for j, fl in enumerate(f.fields):
            stride = 1
            for n in nmodes[j + 1:]:
                stride *= n
            if fl.kind == "g":
                ms = _field_modes(fl)
                pos = [ms.index(_G_MODES[g]) if g in fl.modes else -1 for g in range(4)]
            elif fl.kind == "t3":
                pos = [_T_MODES.index("reg"), _T_MODES.index("ind"), -1, -1]
            else:
                pos = [0, -1, -1, -1]
            fields.append("{%d, %d, %d, %d, %d, %d, %d, {%s}, %d}" % (
                _DK.index(fl.kind), fl.shift, int(fl.regs == "R"), _IMM.index(fl.imm), fl.tbit,
                fl.base, fl.delay, ", ".join(map(str, pos)), stride))
        roles = {}
        for j, fl in enumerate(f.fields):
            roles[fl.role] = j                 # decode.py's raw: the last field of a role
        writes = 0
        for role in f.writes:
            if f.sem == "dbcond" and role == "ar":
                continue                       # timing.instr_timing: the ARAU's, in decode
            if role in roles:
                writes |= 1 << roles[role]
        out.append("    {%s, %s, %d, %d, %d, %d, %d, %d, %d, %d, %d, %d, %d, {%s}},  /* %s */" % (
            c_literal(f.bits), c_literal(f.mask), f.cond_shift, len(f.fields), f.cycles,
            int(f.sem in _cpu.FORBIDDEN_IN_SLOT),
            int(f.sem in _timing.FLUSH_SEMS and f.cycles > 1), int(f.sem in _timing.SP_SEMS),
            int(f.sem == "dbcond"), int(f.sem == "nop"), roles.get("src", -1), writes,
            first[i], ", ".join(fields) if fields else "{0}", f.name))
    out.append("};")
    out.append("")
    starts, lst = [], []
    for top in range(512):
        starts.append(len(lst))
        lst.extend(isa.FORMS.index(f) for f in isa.FORMS_BY_TOP9.get(top, ()))
    starts.append(len(lst))
    out.append("/* emulator.isa.FORMS_BY_TOP9: the forms of each top-9-bit prefix, in its order */")
    out.append(f"static const uint16_t DTOP9_START[513] = {{{', '.join(map(str, starts))}}};")
    out.append(f"static const uint16_t DTOP9_LIST[{len(lst)}] = {{{', '.join(map(str, lst))}}};")
    out.append("/* emulator.isa.CONDITIONS: the condition codes that exist */")
    out.append("static const uint8_t DCOND_OK[32] = {%s};" % ", ".join(
        str(int(c in isa.CONDITIONS)) for c in range(32)))
    out.append("/* emulator.isa.INDIRECT_MODES: 1 the displacement field, 0 none/IR0/IR1, -1 reserved */")
    out.append("static const int8_t DIND_DISP[32] = {%s};" % ", ".join(
        str(-1 if m not in isa.INDIRECT_MODES else int(isa.INDIRECT_MODES[m][1] == "d"))
        for m in range(32)))
    out.append("/* emulator.timing.REG_GROUP by register number */")
    out.append("static const uint8_t DREG_GROUP[32] = {%s};" % ", ".join(
        str(_timing.REG_GROUP.get(n, 0)) for n in range(32)))
    out.append("")
    out.append("#endif")
    return "\n".join(out) + "\n"


def stale(files: dict[Path, str]) -> list[Path]:
    return [p for p, text in files.items() if not p.is_file() or p.read_text() != text]


def write_or_check(files: dict, argv: list[str], command: str) -> int:
    """A generator's command line: write `files` (path -> text), or with --check list the stale
    ones and return 1 when there are any."""
    if "--check" in argv:
        bad = stale(files)
        for p in bad:
            print(f"{p} is stale: run python -m {command}", file=sys.stderr)
        return 1 if bad else 0
    for p, text in files.items():
        p.write_text(text)
        print(f"wrote {p}")
    return 0


def main(argv: list[str]) -> int:
    return write_or_check(generated_files(), argv, "emulator.cgen")


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
