"""TMS320C3x floating-point unit, bit-exact, in Python integers only.

Formats (SPRU031 "TMS320C3x User's Guide" ch. 5.3, figures 5-5, 5-8, 5-9):

* extended precision, how R0-R7 hold a float: a Python int ``x40 = exp << 32 | man32``;
  exponent two's complement in bits 39-32, sign in bit 31, fraction in bits 30-0;
* single precision (memory): exponent [31:24], sign [23], fraction [22:0];
* short (16-bit immediates): exponent [15:12], sign [11], fraction [10:0].

Value (SPRU031 5.3): sign 0 -> ``01.f x 2^e``; sign 1 -> ``10.f x 2^e`` = ``(-2 + .f) x 2^e``;
the reserved exponent -128 (short: -8) means 0 whatever the other bits hold.  Every other bit
pattern is a normalized number: the implied bit is always the complement of the sign bit.

Inside this module a nonzero value is a signed integer mantissa ``M`` and an exponent ``e`` with
``value = M * 2**(e - 31)``; normalized means ``2**31 <= M < 2**32`` or ``-2**32 <= M < -2**31``,
and the 32-bit mantissa field is ``(M mod 2**32) ^ 0x80000000``.

Arithmetic follows the SPRU031 flowcharts: figure 5-16 (MPYF: operands truncated to single
precision, exact 24x24-bit product, extra bits discarded), figure 5-17 (ADDF/SUBF: the operand with
the smaller exponent is shifted right and its LSBs discarded, then the exact sum is normalized,
right-shift overflow discarding the LSB), figure 5-18 (NORM), 5-19 (RND), 5-20 (FIX), 5-21 (FLOAT).
"Discard LSBs" of a two's-complement mantissa is an arithmetic right shift, i.e. truncation toward
minus infinity; no result is ever rounded except by RND.

Flags: every operation returns the ST condition bits N, Z, V, UF it produces (C is not touched by
floating-point instructions, SPRU031 13-29 fig. 13-6).  Latching (LV |= V, LUF |= UF) and "flags
change only when the destination is R0-R7" are the CPU's job.  ``FP_FLAGS_MASK`` is the set of bits
a floating-point instruction writes; RND leaves Z alone (``RND_FLAGS_MASK``, SPRU031 13-202).

Hot path: addf/subf/mpyf/cmpf/ldf_flags and the format conversions run inside the instruction
loop; they do plain integer work, allocate only the result tuple and raise nothing.  They trust
their inputs to be in range (40-bit, 32-bit, 16-bit unsigned patterns); the CPU masks registers.

Where TI and MAME (src/devices/cpu/tms32031/32031ops.hxx) disagree this module follows TI:
* ADDF/SUBF alignment: TI discards the shifted-out bits for any shift distance, so a negative
  operand more than 31 binades below the other still subtracts one LSB (floor); MAME returns the
  larger operand unchanged when the exponents differ by 32 or more.
* RND of a negative value just below -1.0 x 2^e renormalizes to -1.0 x 2^e (TI 13-202: "rounded to
  the nearest single-precision value"); MAME turns it into +1.0 x 2^e.
* NORM with exponent -128 and a nonzero mantissa: Z = 0, UF = 1 (TI 13-182); MAME sets Z.
* FIX of a zero (exponent -128) is 0 whatever the mantissa field holds (TI 5.3: e = -128 means 0).
"""
from __future__ import annotations

import math

# -- ST condition-flag bits (SPRU031 13-29, figure 13-6: 0 C, 1 V, 2 Z, 3 N, 4 UF) ----------------
FLAG_C = 1 << 0
FLAG_V = 1 << 1
FLAG_Z = 1 << 2
FLAG_N = 1 << 3
FLAG_UF = 1 << 4

#: bits written by ADDF, SUBF(R), MPYF, CMPF, ABSF, NEGF, NORM, FIX, FLOAT, LDF: N, Z, V, UF
FP_FLAGS_MASK = FLAG_N | FLAG_Z | FLAG_V | FLAG_UF
#: RND: SPRU031 13-202 "Z Unaffected" (and 5.8 note: RND of 0 sets UF, not Z)
RND_FLAGS_MASK = FLAG_N | FLAG_V | FLAG_UF

# -- encodings ------------------------------------------------------------------------------
ZERO40 = 0x80_00000000          # canonical zero: e = -128, s = 0, f = 0 (SPRU031 5.3.4)
SINGLE_ZERO = 0x80000000        # SPRU031 5.3.3
SHORT_ZERO = 0x8000             # SPRU031 5.3.1: e = -8
EXT_MAX_POS = 0x7F_7FFFFFFF     # (2 - 2^-31) x 2^127, "most positive" extended value
EXT_MAX_NEG = 0x7F_80000000     # -2 x 2^127, "most negative" (also the most negative single)
SINGLE_MAX_POS40 = 0x7F_7FFFFF00  # (2 - 2^-23) x 2^127 held in a register: RND's positive saturation

# -- settings (choices where SPRU031 is silent or unclear) ----------------------------------
#: N and Z after a floating-point underflow (the output is forced to 0 and UF set, SPRU031 13-29).
#: "exact": N and Z from the infinitely precise result - N = its sign, Z = 0 - as SPRU031 13.5
#: (p. 13-28) says for "arithmetic instructions that produce underflow or overflow"; it is also
#: why Table 13-12 has the ZUF condition ("zero or floating-point underflow"), which would be Z
#: alone if an underflow set Z.  "output": from the 0 written (N = 0, Z = 1), the wording of the
#: Z entry on p. 13-29.  Chosen: exact.  (Stated by TI either way: NORM of an exponent -128 with a
#: nonzero mantissa gives Z = 0, UF = 1, 13-182; RND never touches Z, 13-202.)  Overflow needs no
#: setting: the saturated output has the true sign and is not 0, so both readings agree.
UNDERFLOW_FLAGS = "exact"
#: double_to_* round to nearest; an exact tie goes away from zero, as GNU as (tic4x) does when it
#: rounds the magnitude.  "up" would break ties toward +infinity, as the RND instruction does.
DOUBLE_TIES = "away"


class FloatRangeError(ValueError):
    """A host number cannot be encoded in a C3x floating-point format (too large, too small to be
    told from 0, infinite or NaN)."""


# -- format conversions (SPRU031 5.3.6, figures 5-10 .. 5-13) --------------------------------

def single_to_ext(u32: int) -> int:
    """32-bit memory word -> register value: the 8 LSBs of the mantissa are filled with 0 (fig.
    5-12); a zero (e = -128) becomes the canonical zero (5.3.6: a 0 is converted to a valid 0)."""
    if (u32 >> 24) & 0xFF == 0x80:
        return ZERO40
    return (u32 & 0xFFFFFFFF) << 8           # exponent to bits 39-32, mantissa to 31-8


def ext_to_single(x40: int) -> int:
    """Register value -> 32-bit word, as STF stores it: the 8 mantissa LSBs are dropped (fig. 5-13)."""
    return (x40 >> 8) & 0xFFFFFFFF


def short_to_ext(u16: int) -> int:
    """16-bit short float (immediate operand) -> register value: exponent sign-extended, the 20
    mantissa LSBs filled with 0 (fig. 5-11); e = -8 is 0 and becomes the canonical zero."""
    e4 = (u16 >> 12) & 0xF
    if e4 == 0x8:
        return ZERO40
    e = e4 - 16 if e4 & 0x8 else e4
    return ((e & 0xFF) << 32) | ((u16 & 0xFFF) << 20)


def _ext_parts(x40: int) -> tuple[int, int]:
    """(signed mantissa M, exponent e) of a nonzero extended value: value = M * 2**(e - 31)."""
    m = x40 & 0xFFFFFFFF
    return (m ^ 0x80000000) - ((m & 0x80000000) << 1), (((x40 >> 32) & 0xFF) ^ 0x80) - 0x80


def ext_to_double(x40: int) -> float:
    """Exact host value of a register (32 significant bits fit a double)."""
    if (x40 >> 32) & 0xFF == 0x80:
        return 0.0
    M, e = _ext_parts(x40)
    return math.ldexp(M, e - 31)


def single_to_double(u32: int) -> float:
    return ext_to_double(single_to_ext(u32))


def short_to_double(u16: int) -> float:
    return ext_to_double(short_to_ext(u16))


def _encode_host(x, frac_bits: int, emin: int, emax: int, what: str) -> tuple[int, int] | None:
    """Nearest (M, e) with frac_bits fraction bits for host number x, or None for 0.

    Works on the exact rational value of x (float.as_integer_ratio), so no host rounding creeps
    in.  Raises FloatRangeError when the rounded exponent falls outside emin..emax."""
    try:
        n, d = x.as_integer_ratio()             # exact; OverflowError for inf, ValueError for NaN
    except (OverflowError, ValueError):
        raise FloatRangeError(f"{x!r} cannot be encoded as a {what} float") from None
    if n == 0:
        return None
    k = d.bit_length() - 1                      # d is a power of two for floats and ints
    if d != 1 << k:
        raise FloatRangeError(f"{x!r}: denominator is not a power of two")
    a = -n if n < 0 else n
    # binade: 2^e <= x < 2^(e+1) for x > 0; 2^e < |x| <= 2^(e+1) for x < 0 (two's complement)
    e = a.bit_length() - 1 - k
    if n < 0 and a & (a - 1) == 0:
        e -= 1
    s = frac_bits - e - k                      # M = n * 2**s
    if s >= 0:
        M = n << s
    else:
        t = -s
        q = n >> t                             # floor
        r = n - (q << t)
        half = 1 << (t - 1)
        if r > half or (r == half and (n > 0 or DOUBLE_TIES == "up")):
            q += 1
        M = q
        if M == 1 << (frac_bits + 1):          # rounded up into the next binade
            M >>= 1
            e += 1
        elif M == -(1 << frac_bits):           # -1.0 x 2^e is -2 x 2^(e-1)
            M <<= 1
            e -= 1
    if e > emax or e < emin:
        lo = math.ldexp(1.0, emin)
        hi = math.ldexp(2.0, emax)
        raise FloatRangeError(f"{x!r} is out of range for a {what} float "
                              f"(magnitude must round to between {lo:.8g} and {hi:.8g}, or be 0)")
    return M, e


def double_to_ext(x: float) -> int:
    """Nearest extended-precision register value (32-bit mantissa) to host number x."""
    r = _encode_host(x, 31, -127, 127, "extended-precision")
    if r is None:
        return ZERO40
    M, e = r
    return ((e & 0xFF) << 32) | ((M & 0xFFFFFFFF) ^ 0x80000000)


def double_to_single(x: float) -> int:
    """Nearest single-precision word (24-bit mantissa) to host number x; used for .float."""
    r = _encode_host(x, 23, -127, 127, "single-precision")
    if r is None:
        return SINGLE_ZERO
    M, e = r
    return ((e & 0xFF) << 24) | ((M & 0xFFFFFF) ^ 0x800000)


def double_to_short(x: float) -> int:
    """Nearest short float (12-bit mantissa, exponent -7..7) to host number x; used for immediates."""
    r = _encode_host(x, 11, -7, 7, "short")
    if r is None:
        return SHORT_ZERO
    M, e = r
    return ((e & 0xF) << 12) | ((M & 0xFFF) ^ 0x800)


# -- result packing ----------------------------------------------------------------------------

def _pack(M: int, e: int) -> tuple[int, int]:
    """Normalize exact-or-truncated mantissa M at exponent e (value M * 2**(e-31)), then apply
    SPRU031's exponent checks: e > 127 saturates (V), e <= -128 underflows to 0 (UF).  A right
    shift discards LSBs (floor), a left shift is exact.  M == 0 gives 0 without underflow."""
    if M == 0:
        return ZERO40, FLAG_Z
    L = (M if M >= 0 else ~M).bit_length()     # 32 when normalized
    if L > 32:
        M >>= L - 32
        e += L - 32
    elif L < 32:
        M <<= 32 - L
        e -= 32 - L
    if e > 127:
        return (EXT_MAX_NEG, FLAG_V | FLAG_N) if M < 0 else (EXT_MAX_POS, FLAG_V)
    if e < -127:
        return ZERO40, _underflow_flags(M)
    return ((e & 0xFF) << 32) | ((M & 0xFFFFFFFF) ^ 0x80000000), (FLAG_N if M < 0 else 0)


def _underflow_flags(M: int) -> int:
    """Flags of an underflow whose (truncated) mantissa is M != 0: UNDERFLOW_FLAGS."""
    if UNDERFLOW_FLAGS == "exact":
        return FLAG_UF | (FLAG_N if M < 0 else 0)
    return FLAG_UF | FLAG_Z


def ldf_flags(x40: int) -> int:
    """N and Z of a loaded float, V and UF cleared: what LDF (and POPF) set.  A zero (e = -128) is
    not negative whatever its sign bit.  Note LDE and LDM leave every flag unaffected (SPRU031
    13-112 for LDE), and LDFcond does not change flags either."""
    if (x40 >> 32) & 0xFF == 0x80:
        return FLAG_Z
    return FLAG_N if x40 & 0x80000000 else 0


# -- arithmetic --------------------------------------------------------------------------------

def addf(a40: int, b40: int) -> tuple[int, int]:
    """ADDF/ADDF3: a + b (SPRU031 fig. 5-17).  Hot path."""
    ea = ((a40 >> 32) & 0xFF) ^ 0x80        # biased: 0 is the zero exponent
    eb = ((b40 >> 32) & 0xFF) ^ 0x80
    if ea == 0:
        if eb == 0:
            return ZERO40, FLAG_Z
        return b40, (FLAG_N if b40 & 0x80000000 else 0)
    if eb == 0:
        return a40, (FLAG_N if a40 & 0x80000000 else 0)
    m = a40 & 0xFFFFFFFF
    Ma = (m ^ 0x80000000) - ((m & 0x80000000) << 1)
    m = b40 & 0xFFFFFFFF
    Mb = (m ^ 0x80000000) - ((m & 0x80000000) << 1)
    if ea >= eb:                            # shift the smaller-exponent mantissa, drop its LSBs
        return _pack(Ma + (Mb >> (ea - eb)), ea - 128)
    return _pack((Ma >> (eb - ea)) + Mb, eb - 128)


def subf(a40: int, b40: int) -> tuple[int, int]:
    """SUBF/SUBF3: a - b (SUBRF is subf(b, a)).  Same flowchart as ADDF (SPRU031 5.6: "signed data,
    also appropriate for floating-point subtraction"): the aligned operand is truncated, not its
    negation.  Hot path."""
    ea = ((a40 >> 32) & 0xFF) ^ 0x80
    eb = ((b40 >> 32) & 0xFF) ^ 0x80
    if eb == 0:
        if ea == 0:
            return ZERO40, FLAG_Z
        return a40, (FLAG_N if a40 & 0x80000000 else 0)
    m = b40 & 0xFFFFFFFF
    Mb = (m ^ 0x80000000) - ((m & 0x80000000) << 1)
    if ea == 0:
        return _pack(-Mb, eb - 128)
    m = a40 & 0xFFFFFFFF
    Ma = (m ^ 0x80000000) - ((m & 0x80000000) << 1)
    if ea >= eb:
        return _pack(Ma - (Mb >> (ea - eb)), ea - 128)
    return _pack((Ma >> (eb - ea)) - Mb, eb - 128)


def cmpf(a40: int, b40: int) -> int:
    """CMPF/CMPF3: flags of a - b; the difference is discarded."""
    return subf(a40, b40)[1]


def mpyf(a40: int, b40: int) -> tuple[int, int]:
    """MPYF/MPYF3: a * b (SPRU031 5.5, fig. 5-16).  Extended operands are truncated to single
    precision (24-bit mantissas), multiplied exactly, the product normalized with a right shift of
    0, 1 or 2 and its extra bits discarded.  A zero operand gives 0 (example 5-12).  Hot path."""
    ea = ((a40 >> 32) & 0xFF) ^ 0x80
    eb = ((b40 >> 32) & 0xFF) ^ 0x80
    if ea == 0 or eb == 0:
        return ZERO40, FLAG_Z
    # the signed 24-bit mantissas (implied bit included) from the 24 MSBs of the fields: the
    # same as the 32-bit signed mantissa shifted right by 8 (floor), in one-digit ints
    m = a40 >> 8 & 0xFFFFFF
    Ma = (m ^ 0x800000) - ((m & 0x800000) << 1)
    m = b40 >> 8 & 0xFFFFFF
    Mb = (m ^ 0x800000) - ((m & 0x800000) << 1)
    # Ma * 2^(ea-23) * Mb * 2^(eb-23) = (Ma*Mb >> 15) * 2^(ea+eb-31); the floors compose
    return _pack((Ma * Mb) >> 15, ea + eb - 256)


def negf(a40: int) -> tuple[int, int]:
    """NEGF: 0 - a, exact but for the exponent range (-2 x 2^127 overflows, -(1.0 x 2^-127) needs
    exponent -128 and underflows)."""
    if (a40 >> 32) & 0xFF == 0x80:
        return ZERO40, FLAG_Z
    M, e = _ext_parts(a40)
    return _pack(-M, e)


def absf(a40: int) -> tuple[int, int]:
    """ABSF: |a|; |-2 x 2^127| overflows to the most positive value."""
    if (a40 >> 32) & 0xFF == 0x80:
        return ZERO40, FLAG_Z
    if not a40 & 0x80000000:
        return a40, 0
    M, e = _ext_parts(a40)
    return _pack(-M, e)


def norm(a40: int) -> tuple[int, int]:
    """NORM (SPRU031 5.7, fig. 5-18, 13-182): the mantissa field is taken as an unnormalized
    two's-complement number (implied bit = sign bit, binary point after bit 31), normalized by a
    left shift, the exponent reduced by the shift count.
    e = -128, man = 0 -> 0 with Z = 1, UF = 0; e = -128, man != 0 -> 0 with Z = 0, UF = 1;
    man = 0 -> 0; an exponent driven to -128 or below underflows to 0."""
    m = a40 & 0xFFFFFFFF
    if (a40 >> 32) & 0xFF == 0x80:
        return ZERO40, (FLAG_UF if m else FLAG_Z)
    if m == 0:
        return ZERO40, FLAG_Z
    return _pack(m - ((m & 0x80000000) << 1), (((a40 >> 32) & 0xFF) ^ 0x80) - 0x80)


def rnd(a40: int) -> tuple[int, int]:
    """RND (SPRU031 5.8, fig. 5-19, 13-202): round to the nearest single-precision value, a tie to
    the more positive one (add half an LSB, 2^-24, then clear the 8 mantissa LSBs); overflow
    saturates to the most positive/negative *single-precision* value.  A zero operand sets UF.
    Z is never written: combine with RND_FLAGS_MASK."""
    if (a40 >> 32) & 0xFF == 0x80:
        return ZERO40, FLAG_UF
    M, e = _ext_parts(a40)
    M = (M + 0x80) & ~0xFF                  # & on a negative int floors: exactly "clear 8 LSBs"
    L = (M if M >= 0 else ~M).bit_length()
    if L > 32:                              # carried out to 2.0: 10.0 -> 01.0, exponent + 1
        M >>= 1
        e += 1
    elif L < 32:                            # a negative value rounded up to -1.0 x 2^e
        M <<= 1
        e -= 1
    if e > 127:
        return (EXT_MAX_NEG, FLAG_V | FLAG_N) if M < 0 else (SINGLE_MAX_POS40, FLAG_V)
    if e < -127:
        return ZERO40, _underflow_flags(M) & RND_FLAGS_MASK
    return ((e & 0xFF) << 32) | ((M & 0xFFFFFFFF) ^ 0x80000000), (FLAG_N if M < 0 else 0)


def fix(a40: int) -> tuple[int, int]:
    """FIX (SPRU031 5.9, fig. 5-20, 13-99): floor(a) as a 32-bit two's-complement pattern.
    e > 30 overflows: saturate to 0x7FFFFFFF / 0x80000000 with V.  UF is always 0.  The CPU keeps
    the destination's exponent bits (13-99: "bits 39-32 not modified")."""
    if (a40 >> 32) & 0xFF == 0x80:
        return 0, FLAG_Z
    M, e = _ext_parts(a40)
    if e > 30:
        return (0x80000000, FLAG_V | FLAG_N) if M < 0 else (0x7FFFFFFF, FLAG_V)
    r = M >> (31 - e)                       # rs = 31 - exp; shifting out the fraction floors
    if r < 0:
        return r & 0xFFFFFFFF, FLAG_N
    return r, (0 if r else FLAG_Z)


def float_(i32: int) -> tuple[int, int]:
    """FLOAT (SPRU031 5.10, fig. 5-21): a 32-bit two's-complement integer (given as its unsigned
    pattern) to extended precision; exact, never overflows or underflows."""
    if i32 == 0:
        return ZERO40, FLAG_Z
    a = i32 - ((i32 & 0x80000000) << 1)
    L = (a if a >= 0 else ~a).bit_length()  # value a = a * 2^(31-31); normalize to 32 bits
    s = 32 - L
    return (((31 - s) & 0xFF) << 32) | (((a << s) & 0xFFFFFFFF) ^ 0x80000000), \
        (FLAG_N if a < 0 else 0)


# -- loads of parts (no flags: SPRU031 13-112 LDE "status bits unaffected") --------------------

def lde(dst40: int, src40: int) -> int:
    """LDE: the exponent field of src (already an extended value: memory operands go through
    single_to_ext, immediates through short_to_ext) replaces dst's; if it is the zero exponent the
    dst mantissa becomes 0 (SPRU031 13-112)."""
    if (src40 >> 32) & 0xFF == 0x80:
        return ZERO40
    return (src40 & 0xFF_00000000) | (dst40 & 0xFFFFFFFF)


def ldm(dst40: int, src40: int) -> int:
    """LDM: the mantissa field of src (an extended value, converted as for lde) replaces dst's;
    the dst exponent is kept.  The LDM page was not in the sources read; this follows the format
    conversions of SPRU031 5.3.6 (MAME instead copies a raw 32-bit memory word)."""
    return (dst40 & 0xFF_00000000) | (src40 & 0xFFFFFFFF)
