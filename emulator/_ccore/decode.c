/* The predecoder in C: emulator.ccore.Predecoder's answer for the common case, computed here
 * instead of by a call into Python for each new address (a first run's largest cost).  The rules
 * are emulator/decode.py's decode() (the forms of each top-9-bit prefix in order, the first whose
 * fixed bits match and whose fields decode legally), the answer is Predecoder._answer's (handler,
 * flags, emulator.timing.instr_timing's base, flush and register groups, the operands as
 * ccore._opnd converts them); the tables come from gen_decode.h (`python -m emulator.cgen`).
 * The Python decoder stays the reference: tests/emulator/test_ccore_cdecode.py checks every form
 * and the GNU vectors answer alike.  Machine.c_predecode 0 turns it off (set_flag "c_predecode"). */
#include "core.h"
#include "gen_decode.h"

static inline int d_reg_ok(unsigned n, int regs_r) {           /* decode.py _reg */
    return n < D_NUM_REGS && !(regs_r && n >= 8);
}

/* decode.py _ind, then ccore._opnd's (mode, ar, disp) */
static inline int d_ind(Opnd *p, unsigned mode, unsigned ar, unsigned disp, int shrt) {
    int dk = DIND_DISP[mode & 31];
    if (dk < 0) return 0;                                   /* reserved modification */
    if (shrt) disp = 1;                                     /* 3-operand/parallel: 1 */
    else if (!dk && disp) return 0;                         /* displacement bits set */
    p->mode = (uint8_t)mode; p->ar = (uint8_t)ar; p->disp = (uint8_t)(dk ? disp : 0);
    return 1;
}

/* The answer for `word` at `pc` into *out (as module.c's predecode fills it from Python's);
 * returns its operand count. */
static int c_predecode(uint32_t pc, uint32_t word, int dbcond_ar_in_decode, Op *out) {
    unsigned top = word >> 23;
    for (int k = DTOP9_START[top]; k < DTOP9_START[top + 1]; k++) {
        const DForm *f = &DFORMS[DTOP9_LIST[k]];
        if ((word & f->mask) != f->bits) continue;
        int cond = -1;
        if (f->cond_shift >= 0) {
            cond = (int)((word >> f->cond_shift) & 0x1F);
            if (!DCOND_OK[cond]) continue;
        }
        Op o;
        memset(&o, 0, sizeof o);
        unsigned h = f->h0, isreg = 0, isind = 0, uses = 0;
        int ok = 1;
        for (int i = 0; i < f->nf && ok; i++) {
            const DField *d = &f->f[i];
            Opnd *p = &o.o[i];
            int pos = 0;
            switch (d->kind) {
            case DK_REG: {
                unsigned n = (word >> d->shift) & 0x1F;
                if (!d_reg_ok(n, d->regs_r)) { ok = 0; break; }
                p->reg = (uint8_t)n; isreg |= 1u << i;
                break;
            }
            case DK_G: {
                unsigned g = (word >> 21) & 3, src = word & 0xFFFF;
                if (d->pos[g] < 0) { ok = 0; break; }
                pos = d->pos[g];
                if (g == 0) {
                    if ((src >> 5) || !d_reg_ok(src, d->regs_r)) { ok = 0; break; }
                    p->reg = (uint8_t)src; isreg |= 1u << i;
                } else if (g == 1) {
                    p->val = src; uses |= D_GROUP_DP;
                } else if (g == 2) {
                    if (!d_ind(p, src >> 11, (src >> 8) & 7, src & 0xFF, 0)) { ok = 0; break; }
                    uses |= D_GROUP_AR; isind |= 1u << i;
                } else if (d->imm == DIMM_F16) {
                    p->val = src; p->fval = short_to_ext(src);
                } else {
                    int32_t v = d->imm == DIMM_U16 ? (int32_t)src : (int32_t)(int16_t)src;
                    p->val = (uint32_t)v; p->fval = short_to_ext((uint32_t)v & 0xFFFF);
                }
                break;
            }
            case DK_T3: {
                unsigned v = (word >> d->shift) & 0xFF;
                if ((word >> d->tbit) & 1) {
                    pos = d->pos[1];
                    if (!d_ind(p, v >> 3, v & 7, 1, 1)) { ok = 0; break; }
                    uses |= D_GROUP_AR; isind |= 1u << i;
                } else {
                    pos = d->pos[0];
                    if ((v >> 5) || !d_reg_ok(v, d->regs_r)) { ok = 0; break; }
                    p->reg = (uint8_t)v; isreg |= 1u << i;
                }
                break;
            }
            case DK_IND8: {
                unsigned v = (word >> d->shift) & 0xFF;
                if (!d_ind(p, v >> 3, v & 7, 1, 1)) { ok = 0; break; }
                uses |= D_GROUP_AR; isind |= 1u << i;
                break;
            }
            case DK_R3: p->reg = (uint8_t)((word >> d->shift) & 7); isreg |= 1u << i; break;
            case DK_R1: p->reg = (uint8_t)(d->base + ((word >> d->shift) & 1)); isreg |= 1u << i; break;
            case DK_AR3: p->reg = (uint8_t)(8 + ((word >> d->shift) & 7)); isreg |= 1u << i; break;
            case DK_REL16: {
                int32_t disp = (int32_t)(int16_t)(word & 0xFFFF);
                p->val = (uint32_t)((int64_t)pc + d->delay + disp) & 0xFFFFFF;
                break;
            }
            case DK_ABS24: p->val = word & 0xFFFFFF; break;
            case DK_REGT: {
                unsigned n = word & 0x1F;
                if (!d_reg_ok(n, 0)) { ok = 0; break; }
                p->reg = (uint8_t)n; isreg |= 1u << i;
                break;
            }
            case DK_TRAP: p->val = word & 0x1F; p->fval = short_to_ext(word & 0x1F); break;
            default: ok = 0; break;
            }
            h += (unsigned)pos * d->stride;
        }
        if (!ok) continue;
        /* timing.instr_timing */
        if (f->sp) uses |= D_GROUP_SP;
        if (f->dbcond && dbcond_ar_in_decode) uses |= D_GROUP_AR;
        unsigned writes = 0;
        for (int i = 0; i < f->nf; i++)
            if (((f->writes & isreg) >> i) & 1) writes |= DREG_GROUP[o.o[i].reg & 31];
        /* ccore.Predecoder._answer */
        unsigned flags = (f->forbidden ? OPF_FORBIDDEN_IN_SLOT : 0) | (f->flush ? OPF_FLUSH : 0) |
                         (word == D_IDLE_WORD ? OPF_IDLE : 0) |
                         (f->flush && cond > 0 ? OPF_COND_FLUSH : 0) |
                         (f->nop && !(f->src >= 0 && ((isind >> f->src) & 1)) ? OPF_NOP : 0);
        *out = o;
        out->h = (uint16_t)h; out->cycles = f->cycles; out->cond = (uint8_t)(cond > 0 ? cond : 0);
        out->flags = (uint8_t)flags; out->uses = (uint8_t)uses; out->writes = (uint8_t)writes;
        out->tbase = f->cycles; out->word = word;
        return f->nf;
    }
    memset(out, 0, sizeof *out);              /* no form: the illegal word's answer */
    out->h = D_ILLEGAL_HANDLER; out->cycles = 1; out->flags = OPF_ILLEGAL; out->tbase = 1;
    out->word = word;
    return 0;
}
