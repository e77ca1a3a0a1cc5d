/* The C3x floating-point unit in C: a line-by-line port of emulator/fpu.py (the reference; its
 * docstring gives the formats and SPRU031's rules).  Registers hold a float as
 * (exp & 0xFF) << 32 | man32; inside, a nonzero value is a signed mantissa M and an exponent e
 * with value = M * 2^(e - 31).  Python's >> floors for negative numbers; so does GCC's >> on
 * signed integers (arithmetic shift), and shift counts >= 63 are clamped here because C leaves
 * them undefined.  tests/emulator/test_ccore_fpu.py checks every function against fpu.py.
 */
#ifndef C31_FPU_H
#define C31_FPU_H

#include <stdint.h>
#include "gen_consts.h"

#define FP_RND_FLAGS_MASK (FLAG_N | FLAG_V | FLAG_UF)

/* inlined everywhere: in the run loop's one large function GCC otherwise leaves the common
 * arithmetic (MPYF, ADDF, the conversions) as calls */
#define FPU_INLINE static inline __attribute__((always_inline))

typedef struct { uint64_t v; uint32_t f; } fres;

/* settings copied from emulator.fpu at machine creation (fpu.UNDERFLOW_FLAGS == "exact") */
typedef struct { int underflow_exact; } fpu_settings;

FPU_INLINE int64_t asr64(int64_t x, int k) { return k >= 63 ? (x < 0 ? -1 : 0) : x >> k; }

FPU_INLINE int bitlen64(uint64_t x) { return x ? 64 - __builtin_clzll(x) : 0; }

FPU_INLINE uint32_t fpu_underflow_flags(const fpu_settings *s, int64_t M) {
    if (s->underflow_exact) return FLAG_UF | (M < 0 ? FLAG_N : 0);
    return FLAG_UF | FLAG_Z;
}

FPU_INLINE uint64_t single_to_ext(uint32_t u32) {
    if (((u32 >> 24) & 0xFF) == 0x80) return FP_ZERO40;
    return ((uint64_t)(u32 & 0xFF000000u) << 8) | ((uint64_t)(u32 & 0xFFFFFFu) << 8);
}

FPU_INLINE uint32_t ext_to_single(uint64_t x40) { return (uint32_t)((x40 >> 8) & 0xFFFFFFFFu); }

FPU_INLINE uint64_t short_to_ext(uint32_t u16) {
    uint32_t e4 = (u16 >> 12) & 0xF;
    if (e4 == 0x8) return FP_ZERO40;
    int e = (e4 & 0x8) ? (int)e4 - 16 : (int)e4;
    return ((uint64_t)(e & 0xFF) << 32) | ((uint64_t)(u16 & 0xFFF) << 20);
}

FPU_INLINE int64_t man_signed(uint64_t x40) {
    uint32_t m = (uint32_t)x40;
    return (int64_t)(m ^ 0x80000000u) - ((int64_t)(m & 0x80000000u) << 1);
}

FPU_INLINE int exp_signed(uint64_t x40) { return (int)(((x40 >> 32) & 0xFF) ^ 0x80) - 0x80; }

FPU_INLINE fres fp_pack(const fpu_settings *s, int64_t M, int e) {
    fres r;
    if (M == 0) { r.v = FP_ZERO40; r.f = FLAG_Z; return r; }
    int L = bitlen64((uint64_t)(M >= 0 ? M : ~M));
    if (L > 32) { M = asr64(M, L - 32); e += L - 32; }
    else if (L < 32) { M = (int64_t)((uint64_t)M << (32 - L)); e -= 32 - L; }
    if (e > 127) {
        if (M < 0) { r.v = FP_EXT_MAX_NEG; r.f = FLAG_V | FLAG_N; }
        else { r.v = FP_EXT_MAX_POS; r.f = FLAG_V; }
        return r;
    }
    if (e < -127) { r.v = FP_ZERO40; r.f = fpu_underflow_flags(s, M); return r; }
    r.v = ((uint64_t)(e & 0xFF) << 32) | (((uint64_t)M & 0xFFFFFFFFu) ^ 0x80000000u);
    r.f = M < 0 ? FLAG_N : 0;
    return r;
}

FPU_INLINE uint32_t ldf_flags(uint64_t x40) {
    if (((x40 >> 32) & 0xFF) == 0x80) return FLAG_Z;
    return (x40 & 0x80000000u) ? FLAG_N : 0;
}

FPU_INLINE fres fp_addf(const fpu_settings *s, uint64_t a40, uint64_t b40) {
    int ea = (int)(((a40 >> 32) & 0xFF) ^ 0x80), eb = (int)(((b40 >> 32) & 0xFF) ^ 0x80);
    fres r;
    if (ea == 0) {
        if (eb == 0) { r.v = FP_ZERO40; r.f = FLAG_Z; return r; }
        r.v = b40; r.f = (b40 & 0x80000000u) ? FLAG_N : 0; return r;
    }
    if (eb == 0) { r.v = a40; r.f = (a40 & 0x80000000u) ? FLAG_N : 0; return r; }
    int64_t Ma = man_signed(a40), Mb = man_signed(b40);
    if (ea >= eb) return fp_pack(s, Ma + asr64(Mb, ea - eb), ea - 128);
    return fp_pack(s, asr64(Ma, eb - ea) + Mb, eb - 128);
}

FPU_INLINE fres fp_subf(const fpu_settings *s, uint64_t a40, uint64_t b40) {
    int ea = (int)(((a40 >> 32) & 0xFF) ^ 0x80), eb = (int)(((b40 >> 32) & 0xFF) ^ 0x80);
    fres r;
    if (eb == 0) {
        if (ea == 0) { r.v = FP_ZERO40; r.f = FLAG_Z; return r; }
        r.v = a40; r.f = (a40 & 0x80000000u) ? FLAG_N : 0; return r;
    }
    int64_t Mb = man_signed(b40);
    if (ea == 0) return fp_pack(s, -Mb, eb - 128);
    int64_t Ma = man_signed(a40);
    if (ea >= eb) return fp_pack(s, Ma - asr64(Mb, ea - eb), ea - 128);
    return fp_pack(s, asr64(Ma, eb - ea) - Mb, eb - 128);
}

FPU_INLINE uint32_t fp_cmpf(const fpu_settings *s, uint64_t a40, uint64_t b40) {
    return fp_subf(s, a40, b40).f;
}

FPU_INLINE fres fp_mpyf(const fpu_settings *s, uint64_t a40, uint64_t b40) {
    int ea = (int)(((a40 >> 32) & 0xFF) ^ 0x80), eb = (int)(((b40 >> 32) & 0xFF) ^ 0x80);
    fres r;
    if (ea == 0 || eb == 0) { r.v = FP_ZERO40; r.f = FLAG_Z; return r; }
    int64_t Ma = man_signed(a40) >> 8, Mb = man_signed(b40) >> 8;
    return fp_pack(s, (Ma * Mb) >> 15, ea + eb - 256);
}

FPU_INLINE fres fp_negf(const fpu_settings *s, uint64_t a40) {
    fres r;
    if (((a40 >> 32) & 0xFF) == 0x80) { r.v = FP_ZERO40; r.f = FLAG_Z; return r; }
    return fp_pack(s, -man_signed(a40), exp_signed(a40));
}

FPU_INLINE fres fp_absf(const fpu_settings *s, uint64_t a40) {
    fres r;
    if (((a40 >> 32) & 0xFF) == 0x80) { r.v = FP_ZERO40; r.f = FLAG_Z; return r; }
    if (!(a40 & 0x80000000u)) { r.v = a40; r.f = 0; return r; }
    return fp_pack(s, -man_signed(a40), exp_signed(a40));
}

FPU_INLINE fres fp_norm(const fpu_settings *s, uint64_t a40) {
    uint32_t m = (uint32_t)a40;
    fres r;
    if (((a40 >> 32) & 0xFF) == 0x80) { r.v = FP_ZERO40; r.f = m ? FLAG_UF : FLAG_Z; return r; }
    if (m == 0) { r.v = FP_ZERO40; r.f = FLAG_Z; return r; }
    return fp_pack(s, (int64_t)m - ((int64_t)(m & 0x80000000u) << 1), exp_signed(a40));
}

FPU_INLINE fres fp_rnd(const fpu_settings *s, uint64_t a40) {
    fres r;
    if (((a40 >> 32) & 0xFF) == 0x80) { r.v = FP_ZERO40; r.f = FLAG_UF; return r; }
    int64_t M = man_signed(a40);
    int e = exp_signed(a40);
    M = (M + 0x80) & ~(int64_t)0xFF;
    int L = bitlen64((uint64_t)(M >= 0 ? M : ~M));
    if (L > 32) { M >>= 1; e += 1; }
    else if (L < 32) { M = (int64_t)((uint64_t)M << 1); e -= 1; }
    if (e > 127) {
        if (M < 0) { r.v = FP_EXT_MAX_NEG; r.f = FLAG_V | FLAG_N; }
        else { r.v = FP_SINGLE_MAX_POS40; r.f = FLAG_V; }
        return r;
    }
    if (e < -127) { r.v = FP_ZERO40; r.f = fpu_underflow_flags(s, M) & FP_RND_FLAGS_MASK; return r; }
    r.v = ((uint64_t)(e & 0xFF) << 32) | (((uint64_t)M & 0xFFFFFFFFu) ^ 0x80000000u);
    r.f = M < 0 ? FLAG_N : 0;
    return r;
}

/* FIX: result is the 32-bit pattern */
FPU_INLINE fres fp_fix(uint64_t a40) {
    fres r;
    if (((a40 >> 32) & 0xFF) == 0x80) { r.v = 0; r.f = FLAG_Z; return r; }
    int64_t M = man_signed(a40);
    int e = exp_signed(a40);
    if (e > 30) {
        if (M < 0) { r.v = 0x80000000u; r.f = FLAG_V | FLAG_N; }
        else { r.v = 0x7FFFFFFFu; r.f = FLAG_V; }
        return r;
    }
    int64_t q = asr64(M, 31 - e);
    if (q < 0) { r.v = (uint64_t)q & 0xFFFFFFFFu; r.f = FLAG_N; return r; }
    r.v = (uint64_t)q; r.f = q ? 0 : FLAG_Z;
    return r;
}

FPU_INLINE fres fp_float(uint32_t i32) {
    fres r;
    if (i32 == 0) { r.v = FP_ZERO40; r.f = FLAG_Z; return r; }
    int64_t a = (int64_t)i32 - ((int64_t)(i32 & 0x80000000u) << 1);
    int L = bitlen64((uint64_t)(a >= 0 ? a : ~a));
    int sh = 32 - L;
    r.v = ((uint64_t)((31 - sh) & 0xFF) << 32) |
          ((((uint64_t)a << sh) & 0xFFFFFFFFu) ^ 0x80000000u);
    r.f = a < 0 ? FLAG_N : 0;
    return r;
}

FPU_INLINE uint64_t fp_lde(uint64_t dst40, uint64_t src40) {
    if (((src40 >> 32) & 0xFF) == 0x80) return FP_ZERO40;
    return (src40 & 0xFF00000000ULL) | (dst40 & 0xFFFFFFFFu);
}

FPU_INLINE uint64_t fp_ldm(uint64_t dst40, uint64_t src40) {
    return (dst40 & 0xFF00000000ULL) | (src40 & 0xFFFFFFFFu);
}

#endif
