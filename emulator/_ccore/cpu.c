/* The CPU in C: memory access, predecoded instructions, interrupts and the run loop, a port of
 * emulator/cpu.py's CPU (run(), _step(), _check_interrupts(), set_pin(), the _wreg/_idle/...
 * helpers its generated handlers call) and emulator/bus.py's Bus.  The handlers themselves are
 * generated from the instruction table (emulator/cgen.py -> gen_ops.h).
 */
#include "core.h"
#include <stdio.h>
#include <stdlib.h>

/* emulator/cpu.py */
static const uint32_t IOF_IO[2] = {0x02, 0x20}, IOF_OUT[2] = {0x04, 0x40}, IOF_IN[2] = {0x08, 0x80};

/* H_REPORTS: not a halt; the reports are REPORTS_FLUSH long and the run returns to hand them
 * over (Python drains them and runs on) */
enum { H_NONE = 0, H_IDLE, H_ILLEGAL, H_BREAK, H_SWI, H_BUS_ERROR, H_STEPPED, H_REPORTS };

static int board_read(Machine *m, int dev, uint32_t a, uint32_t *v);     /* devices.c */
static void board_write(Machine *m, int dev, uint32_t a, uint32_t v);
static void board_event(Machine *m, Event *e);
static void board_line(Machine *m);

static void attention(Machine *m) { m->limit = 0; }

static void report_full(Machine *m, int kind, int64_t a, int64_t b, int64_t c,
                        double x, double y, double z) {
    if (m->nreports == m->capreports) {
        m->capreports = m->capreports ? m->capreports * 2 : 64;
        m->reports = realloc(m->reports, (size_t)m->capreports * sizeof(Report));
    }
    Report *r = &m->reports[m->nreports++];
    r->kind = kind; r->cycle = m->s.now; r->pc = m->pc;   /* m->pc is the current instruction's */
    r->a = a; r->b = b; r->c = c; r->x = x; r->y = y; r->z = z;
    if (m->nreports >= REPORTS_FLUSH && !m->halt_pending) { m->halt_pending = H_REPORTS; attention(m); }
}

static void report(Machine *m, int kind, int64_t a, int64_t b, int64_t c) {
    report_full(m, kind, a, b, c, 0, 0, 0);
}

/* an event earlier than every pending one: the run loops must stop at it.  They are only told
 * where (their limit lowered to it) unless Machine.lazy_attention is off (then they stop now and
 * the run loop looks again): scheduling changes nothing an interrupt check reads. */
static int64_t m_sched_at(Machine *m, int64_t cycle, int kind, int32_t a, int64_t b) {
    int earlier = 0;
    int64_t h = sched_at(&m->s, cycle, kind, a, b, &earlier);
    if (earlier) {
        int64_t at = cycle > m->s.now ? cycle : m->s.now;       /* (sched_at's) */
        if (!m->lazy_attention) attention(m);
        else if (at < m->limit) { m->limit = at; m->attention_skipped++; }
    }
    return h;
}

/* ---- memory ----------------------------------------------------------------------------- */
static Region *region_at(Machine *m, uint32_t a) {
    /* the board's registers share one page (ptinfo_mixed, no rpage): their accesses look their
     * region up each time, so the answers are cached by address (the slot mixes in the bits
     * above the low byte so that the registers of one page take different slots) */
    uint32_t slot = (a ^ (a >> 8)) & (RCACHE - 1);
    if (m->rcache_key[slot] == a + 1) {
        int32_t k = m->rcache_region[slot];
        return k < 0 ? NULL : &m->regions[k];
    }
    int lo = 0, hi = m->nregions - 1, found = -1;
    while (lo <= hi) {
        int mid = (lo + hi) / 2;
        Region *r = &m->regions[mid];
        if (a < r->start) hi = mid - 1;
        else if (a > r->end) lo = mid + 1;
        else { found = mid; break; }
    }
    m->rcache_key[slot] = a + 1; m->rcache_region[slot] = found;
    return found < 0 ? NULL : &m->regions[found];
}

static void refresh_pages(Machine *m, Region *r) {
    for (uint32_t p = r->start >> PAGE_BITS; p <= (r->end >> PAGE_BITS); p++) {
        uint32_t lo = p << PAGE_BITS, hi = lo + PAGE_MASK;
        if (lo < r->start || hi > r->end || !m->pages[p]) continue;
        m->rpage[p] = m->pages[p];
        if (r->writable) m->wpage[p] = m->pages[p];
    }
}

static uint32_t *page_alloc(Machine *m, uint32_t p) {
    if (!m->pages[p]) m->pages[p] = calloc(PAGE_WORDS, sizeof(uint32_t));
    return m->pages[p];
}

static inline void invalidate_op(Machine *m, uint32_t a) {
    Op *d = m->dpage[a >> PAGE_BITS];
    if (d) d[a & PAGE_MASK].h = 0;
}

static void acclog(Machine *m, int kind, uint32_t a, uint32_t v) {
    if (m->nacclog == m->capacclog) {
        m->capacclog = m->capacclog ? m->capacclog * 2 : 64;
        m->acclog = realloc(m->acclog, (size_t)m->capacclog * sizeof(AccLog));
    }
    AccLog *l = &m->acclog[m->nacclog++];
    l->addr = a; l->value = v; l->kind = (uint8_t)kind;
}

static void fault_halt(Machine *m, int kind, const char *detail) {
    m->halt_kind = kind;
    snprintf(m->halt_detail, sizeof m->halt_detail, "%s", detail);
    longjmp(*m->fault, 1);
}

static void unmapped(Machine *m, const char *kind, uint32_t a, int write) {
    char msg[128];
    snprintf(msg, sizeof msg, "unmapped %s at 0x%06x (PC 0x%06x)", kind, a, m->pc);
    if (m->cfg.unmapped == 0) fault_halt(m, H_BUS_ERROR, msg);
    if (m->cfg.unmapped == 1) {
        uint32_t p = a >> PAGE_BITS;
        if (!(m->warned_pages[p >> 3] & (1u << (p & 7)))) {
            m->warned_pages[p >> 3] |= (uint8_t)(1u << (p & 7));
            report(m, RP_UNMAPPED, a, write, 0);
        }
    }
}

static uint32_t onchip_read(Machine *m, uint32_t a);
static void onchip_write(Machine *m, uint32_t a, uint32_t v);

static uint32_t bus_read(Machine *m, uint32_t a) {
    a &= ADDRESS_MASK;
    Region *r = region_at(m, a);
    uint32_t v;
    if (!r) {
        unmapped(m, "read", a, 0);
        v = 0;
    } else if (r->kind == RK_ONCHIP) {
        v = onchip_read(m, a);
    } else if (r->kind == RK_DEVICE) {
        board_read(m, r->device, a, &v);
    } else {
        uint32_t *page = m->pages[a >> PAGE_BITS];
        v = page ? page[a & PAGE_MASK] : 0;
    }
    if (m->log_accesses) acclog(m, 0, a, v);
    return v;
}

static void bus_write(Machine *m, uint32_t a, uint32_t v) {
    a &= ADDRESS_MASK;
    Region *r = region_at(m, a);
    if (m->log_accesses) acclog(m, 1, a, v);
    if (!r) { unmapped(m, "write", a, 1); return; }
    if (r->kind == RK_ONCHIP) { onchip_write(m, a, v); return; }
    if (r->kind == RK_DEVICE) { board_write(m, r->device, a, v); return; }
    if (!r->writable) { report(m, RP_ROM_WRITE, a, v, r->index); return; }
    uint32_t p = a >> PAGE_BITS;
    int fresh = m->pages[p] == NULL;
    page_alloc(m, p)[a & PAGE_MASK] = v;
    if (fresh) refresh_pages(m, r);
    invalidate_op(m, a);
}

static uint32_t bus_peek(Machine *m, uint32_t a) {
    a &= ADDRESS_MASK;
    Region *r = region_at(m, a);
    if (!r) return 0;
    if (r->kind == RK_ONCHIP) return onchip_read(m, a);     /* OnChip.peek is read */
    if (r->kind == RK_DEVICE) return 0;                      /* devices.c: peek for some */
    uint32_t *page = m->pages[a >> PAGE_BITS];
    return page ? page[a & PAGE_MASK] : 0;
}

/* timing info of an address: -1 ideal memory, else wait << 1 | external (emulator.cpu _tinfo) */
static int tinfo_slow(Machine *m, uint32_t a);

static inline __attribute__((always_inline)) int tinfo(Machine *m, uint32_t a) {
    int pt = m->ptinfo[a >> PAGE_BITS];
    if (__builtin_expect(pt != -2, 1)) return pt;
    unsigned k = a & (TINFO_CACHE - 1);       /* a mixed page's address seen before */
    if (m->tinfo_addr[k] == a && m->ptinfo_mixed[a >> PAGE_BITS]) return m->tinfo_val[k];
    return tinfo_slow(m, a);
}

static __attribute__((noinline)) int tinfo_slow(Machine *m, uint32_t a) {
    uint32_t p = a >> PAGE_BITS;
    unsigned k = a & (TINFO_CACHE - 1);       /* (tinfo, its one caller, looked there first) */
    Region *r = region_at(m, a);
    int info;
    if (!r) info = -1;
    else if (r->external) info = (r->wait << 1) | 1;
    else if (a >= PERIPH_START && a <= RAM1_END) info = r->wait << 1;
    else info = -1;
    if (m->ptinfo_mixed[p]) { m->tinfo_addr[k] = a; m->tinfo_val[k] = (int16_t)info; return info; }
    if (r && r->start <= (p << PAGE_BITS) && (p << PAGE_BITS) + PAGE_MASK <= r->end) {
        m->ptinfo[p] = (int16_t)info;
    } else if (m->ptinfo_mixed[p] == 0) {
        /* several regions share the page: cache the answer when they all give the same one (the
         * EPROM's vectors and code, say), else look it up per address from now on.  The chip's
         * range PERIPH_START..RAM1_END is whole pages, so a region's answer is the same for every
         * address of one page. */
        uint32_t lo = p << PAGE_BITS, hi = lo + PAGE_MASK, a2 = lo;
        int inside = lo >= PERIPH_START && lo <= RAM1_END;
        int same = 1;
        while (a2 <= hi) {
            Region *q = region_at(m, a2);
            if (!q) { same = 0; break; }
            int qi = q->external ? ((q->wait << 1) | 1) : inside ? (q->wait << 1) : -1;
            if (qi != info) { same = 0; break; }
            if (q->end >= hi) break;
            a2 = q->end + 1;
        }
        if (same) m->ptinfo[p] = (int16_t)info;
        else m->ptinfo_mixed[p] = 1;
    }
    return info;
}

/* the access context of a handler's memory accesses (gen_ops.h RDK/WRK): CTX_ANY tests the timing
 * model (m->timed) and the access log (m->log_accesses) at each access; CTX_TIMED knows the model
 * on and the log off (the external-fetch run, steady_run: the timed lean loop's, which runs only
 * without the access log) */
enum { CTX_ANY = 0, CTX_TIMED = 1 };

/* CTX_TIMED: the external-fetch run starts each instruction at nacc 1 and a handler makes at most
 * two accesses (a parallel pair; gen_ops.h), so the record has room (trap's two more test it) */
static inline __attribute__((always_inline)) void note(Machine *m, uint32_t a, int kind,
                                                       const int ctx) {
    int ti = tinfo(m, a);
    if (ti >= 0 && (ctx == CTX_TIMED || m->nacc < 16)) {
        Access *x = &m->acc[m->nacc++];
        x->addr = a; x->kind = (uint8_t)kind; x->wait = (int16_t)(ti >> 1); x->external = (uint8_t)(ti & 1);
    }
}

static inline __attribute__((always_inline)) uint32_t RD_(Machine *m, uint32_t a, const int ctx) {
    uint32_t *p = m->rpage[a >> PAGE_BITS];
    int logged = ctx == CTX_TIMED ? 0 : m->log_accesses;
    uint32_t v = (p && !logged) ? p[a & PAGE_MASK] : bus_read(m, a);
    if (ctx == CTX_TIMED || m->timed) note(m, a, ACC_READ, ctx);
    return v;
}

static inline __attribute__((always_inline)) void WR_(Machine *m, uint32_t a, uint32_t v,
                                                      const int ctx) {
    uint32_t *p = m->wpage[a >> PAGE_BITS];
    int logged = ctx == CTX_TIMED ? 0 : m->log_accesses;
    if (p && !logged) { p[a & PAGE_MASK] = v; invalidate_op(m, a); }
    else bus_write(m, a, v);
    if (ctx == CTX_TIMED || m->timed) note(m, a, ACC_WRITE, ctx);
}

#define RD(a) RD_(m, (a), CTX_ANY)
#define WR(a, v) WR_(m, (a), (v), CTX_ANY)
#define RDK(a) RD_(m, (a), ctx_)            /* the generated handlers' */
#define WRK(a, v) WR_(m, (a), (v), ctx_)

/* ---- addressing ------------------------------------------------------------------------- */
static uint32_t rev24(uint32_t v) {
    uint32_t r = 0;
    for (int i = 0; i < 24; i++) r |= ((v >> i) & 1u) << (23 - i);
    return r;
}

static inline uint64_t circ(Machine *m, uint64_t x, int64_t step) {
    uint64_t bk = m->r[19] & 0xFFFFFFFFu;
    uint64_t mk = bk ? ((((uint64_t)1) << (64 - __builtin_clzll(bk))) - 1) : 0;
    int64_t s = (int64_t)(x & mk) + step;
    if (s >= (int64_t)bk) s -= (int64_t)bk;
    else if (s < 0) s += (int64_t)bk;
    return (x & ~mk & 0xFFFFFFFFu) | ((uint64_t)s & mk);
}

static inline uint64_t bitrev(uint64_t x, uint64_t ir0) {
    return (x & 0xFF000000u) | rev24((rev24((uint32_t)x & 0xFFFFFF) + rev24((uint32_t)ir0 & 0xFFFFFF)) & 0xFFFFFF);
}

#define UPD(n, expr) (R[n] = (R[n] & 0xFF000000u) | ((uint64_t)(expr) & 0xFFFFFFu))

/* the eight modifications with one displacement d (modes 0-7 the field's, 8-15 IR0, 16-23 IR1:
 * emulator.isa INDIRECT_MODES) */
#define EA_MODS(k, d)                                                                             \
    case (k) + 0: return (uint32_t)((R[n] + (d)) & 0xFFFFFF);                                     \
    case (k) + 1: return (uint32_t)((R[n] - (d)) & 0xFFFFFF);                                     \
    case (k) + 2: UPD(n, R[n] + (d)); return (uint32_t)(R[n] & 0xFFFFFF);                         \
    case (k) + 3: UPD(n, R[n] - (d)); return (uint32_t)(R[n] & 0xFFFFFF);                         \
    case (k) + 4: a = (uint32_t)(R[n] & 0xFFFFFF); UPD(n, R[n] + (d)); return a;                  \
    case (k) + 5: a = (uint32_t)(R[n] & 0xFFFFFF); UPD(n, R[n] - (d)); return a;                  \
    case (k) + 6: a = (uint32_t)(R[n] & 0xFFFFFF); R[n] = circ(m, R[n], (int64_t)(d)); return a;  \
    case (k) + 7: a = (uint32_t)(R[n] & 0xFFFFFF); R[n] = circ(m, R[n], -(int64_t)(d)); return a;

static inline __attribute__((always_inline)) uint32_t ea_ind(Machine *m, const Opnd *o) {
    uint64_t *R = m->r;
    int n = 8 + o->ar;
    uint32_t a;
    switch (o->mode) {              /* one case per mode: its displacement known there */
    EA_MODS(0, (uint64_t)o->disp)
    EA_MODS(8, R[17])
    EA_MODS(16, R[18])
    case 0x18: return (uint32_t)(R[n] & 0xFFFFFF);
    case 0x19: a = (uint32_t)(R[n] & 0xFFFFFF); R[n] = bitrev(R[n], R[17]); return a;
    }
    return 0;
}
#undef EA_MODS

/* ---- integer shifts (emulator.cpu _ash/_lsh) --------------------------------------------- */
static inline uint32_t int_ash(uint32_t x, int k, uint32_t *c, uint32_t *v) {
    int64_t sx = (int32_t)x;
    if (k == 0) { *c = 0; *v = 0; return x; }
    if (k > 0) {
        *c = k <= 32 ? (uint32_t)((x >> (32 - k)) & 1) : 0;
        if (k == 32) *c = x & 1;
        if (k >= 32) { *v = sx != 0; return 0; }
        int64_t full = sx * ((int64_t)1 << k);
        *v = !(full >= -0x80000000LL && full <= 0x7FFFFFFFLL);
        return (uint32_t)full;
    }
    int n = -k;
    *v = 0;
    *c = (uint32_t)(asr64(sx, n - 1) & 1);
    return (uint32_t)asr64(sx, n);
}

static inline uint32_t int_lsh(uint32_t x, int k, uint32_t *c, uint32_t *v) {
    *v = 0;
    if (k == 0) { *c = 0; return x; }
    if (k > 0) {
        *c = k <= 32 ? (k == 32 ? (x & 1) : ((x >> (32 - k)) & 1)) : 0;
        return k >= 32 ? 0 : x << k;
    }
    int n = -k;
    *c = n <= 32 ? (uint32_t)(((uint64_t)x >> (n - 1)) & 1) : 0;
    return n >= 32 ? 0 : x >> n;
}

#define ABS64(x) ((x) < 0 ? -(x) : (x))
/* emulator.cpu _Gen.int_dst: R0-R7 keep bits 39-32; ST/IE/IF/IOF/RS/RE/RC (21-27) go through
 * wreg for their side effects */
#define INT_DST(n, v) do { unsigned n_ = (n); uint32_t v_ = (v); \
    if (n_ < 8) R[n_] = (R[n_] & 0xFF00000000ULL) | v_; \
    else if (n_ >= 21) wreg(m, n_, v_); \
    else R[n_] = v_; } while (0)
#define COND(c) (COND_TABLE_C[(c)][R[21] & 0x7F])

/* ---- helpers the handlers call (emulator.cpu CPU._wreg, _delayed, ...) --------------------- */
static void timing_st_written(Timing *t, uint64_t st);

static void xf_probe(Machine *m);       /* devices.c: the waveforms' record of IOF */

static void refresh_iof(Machine *m) {
    uint64_t v = m->r[24] & IOF_WRITABLE;
    for (int k = 0; k < 2; k++)
        if (!(v & IOF_IO[k]) && m->xf_in[k]) v |= IOF_IN[k];
    m->r[24] = v;
    if (m->board) xf_probe(m);
}

/* wreg calls for attention (the run loops stop, check_interrupts looks again) only when the write
 * may matter to them (Machine.lazy_attention; 0: after every write): an interrupt newly enabled or
 * pending (IE/IF bits set, ST's upper bits changed: GIE, RM, the cache's), RPTS ended, RE (the
 * loops keep it), IOF (the board's pins).  The condition flags, RS and RC the loops read live;
 * an interrupt no longer enabled or pending was not taken at the last check either. */
static void wreg(Machine *m, unsigned n, uint32_t v) {
    uint64_t *R = m->r;
    uint64_t old = R[n];
    int rpts = m->rpts;
    int cc = n == 21 && (v & ST_CC);
    if (n == 21) {
        v &= ST_MASK;
        if (v & ST_CC) {
            if (m->timed) { m->t.cache.present[0] = m->t.cache.present[1] = 0; }
            v &= ~ST_CC;
        }
        if ((v & ST_RM) && (R[27] == 0 || R[27] == 0xFFFFFFFFu) && !(R[21] & ST_RM)) v &= ~ST_RM;
        if (!(v & ST_RM)) m->rpts = 0;
        R[21] = v;
        if (m->timed) timing_st_written(&m->t, v);
    } else if (n == 24) {
        R[24] = v & IOF_WRITABLE;
        refresh_iof(m);
    } else if (n == 23 && m->cfg.int_pin_level) {
        R[23] = v | (~m->pins & 0xF);
    } else {
        R[n] = v;
    }
    if (m->lazy_attention) {
        int need;
        if (n == 21) need = ((old ^ R[21]) & ~(uint64_t)0xFF) || cc || rpts != m->rpts;
        else if (n == 22 || n == 23) need = (R[n] & ~old) != 0;
        else need = !(n == 25 || n == 27);
        if (!need) { m->attention_skipped++; return; }
    }
    attention(m);
}

static void set_xf0(Machine *m, int level) {
    uint64_t old = m->r[24];
    if (old & IOF_IO[0]) m->r[24] = (old & ~(uint64_t)IOF_OUT[0]) | (level ? IOF_OUT[0] : 0);
}

/* kind: emulator.isa.INTERLOCKED's, by number (emulator.cpu CPU._interlock) */
static void interlock(Machine *m, int kind) {
    if (kind == INTERLOCK_LOAD || kind == INTERLOCK_SIGI) {
        set_xf0(m, 0);
        if (m->xf_in[1] && !(m->r[24] & IOF_IO[1])) report(m, RP_INTERLOCK, kind, 0, 0);
        if (kind == INTERLOCK_SIGI) set_xf0(m, 1);
    } else {
        set_xf0(m, 1);
    }
}

static inline void delayed(Machine *m, int64_t target) {
    m->delay = 3; m->delay_target = target; attention(m);
}

static void rpts_start(Machine *m, uint32_t count, uint32_t nxt) {
    m->r[27] = count; m->r[25] = nxt; m->r[26] = nxt; m->r[21] |= ST_RM;
    m->rpts = 1; m->rpts_first = 1;
    attention(m);
}

static void rptb_start(Machine *m, uint32_t nxt, uint32_t end) {
    m->r[25] = nxt; m->r[26] = end; m->r[21] |= ST_RM;
    attention(m);
}

static uint32_t idle(Machine *m, uint32_t nxt, int kind2) {
    m->r[21] |= ST_GIE;
    if (m->cfg.halt_on_idle_without_ie && !(m->r[22] & CPU_INT_MASK)) {
        m->halt_pending = H_IDLE;
        snprintf(m->halt_detail, sizeof m->halt_detail, "%s with IE = 0", kind2 ? "IDLE2" : "IDLE");
    } else {
        m->idle = 1;
    }
    attention(m);
    return nxt;
}

/* RETI sets GIE: the run loops stop for an interrupt check only when one is pending and enabled
 * (Machine.lazy_attention; off: always), or when the check would set a level pin's IF bit */
static inline uint32_t reti(Machine *m, uint32_t pc) {
    uint64_t *R = m->r;
    R[21] |= ST_GIE;
    uint64_t lvl = m->cfg.int_pin_level ? (~m->pins & 0xF) : 0;
    if (m->lazy_attention && !((R[23] | lvl) & R[22] & CPU_INT_MASK) && !(lvl & ~R[23]))
        m->attention_skipped++;
    else
        attention(m);
    return pc & ADDRESS_MASK;
}

static uint32_t trap(Machine *m, uint32_t n, uint32_t nxt) {
    uint64_t *R = m->r;
    R[21] &= ~(uint64_t)ST_GIE;
    uint64_t sp = (R[20] + 1) & 0xFFFFFFFFu;
    R[20] = sp;
    WR((uint32_t)sp & ADDRESS_MASK, nxt);
    if (m->cfg.microprocessor) return RD(TRAP_VECTOR_BASE + n) & ADDRESS_MASK;
    return BOOT_TRAP_BRANCH_BASE + n;
}

static uint32_t swi(Machine *m, uint32_t nxt) {
    if (m->cfg.swi_halts) {
        m->halt_pending = H_SWI;
        snprintf(m->halt_detail, sizeof m->halt_detail, "SWI executed");
        attention(m);
    }
    return nxt;
}

static void lopower(Machine *m, int on) { m->lowpower = on; attention(m); }

static uint32_t illegal_op(Machine *m, const Op *op, uint32_t pc) {
    (void)op; (void)pc;
    fault_halt(m, H_ILLEGAL, "");
    return 0;
}

#include "gen_ops.h"

/* ---- predecoded instructions ------------------------------------------------------------- */
static int predecode(Machine *m, uint32_t pc, uint32_t word, Op *out);   /* module.c */

static __attribute__((noinline)) const Op *get_op_slow(Machine *m, uint32_t pc, Op *tmp) {
    uint32_t p = pc >> PAGE_BITS;
    Op *d = m->dpage[p];
    Region *r = region_at(m, pc);
    uint32_t word = (r == NULL || r->kind != RK_PLAIN) ? bus_read(m, pc) : bus_peek(m, pc);
    Op *dst = tmp;
    if (r && r->kind == RK_PLAIN) {
        if (!d && m->decoded_pages < DECODED_PAGES_KEPT) {
            d = m->dpage[p] = calloc(PAGE_WORDS, sizeof(Op));
            if (d) m->decoded_pages++;
        }
        if (d) dst = &d[pc & PAGE_MASK];
    }
    if (predecode(m, pc, word, dst) < 0) fault_halt(m, H_ILLEGAL, "predecoder failed");
    return dst;
}

static inline __attribute__((always_inline)) const Op *get_op(Machine *m, uint32_t pc, Op *tmp) {
    Op *d = m->dpage[pc >> PAGE_BITS];
    if (__builtin_expect(d != NULL, 1)) {
        Op *o = &d[pc & PAGE_MASK];
        if (__builtin_expect(o->h != 0, 1)) return o;
    }
    return get_op_slow(m, pc, tmp);
}

/* ---- interrupts (emulator.cpu CPU._check_interrupts / set_pin / request_interrupt) --------- */
static int dma_interrupt_seen(Machine *m, int bit);
static int64_t timing_interrupt(Timing *t, const Access *acc, int nacc, int64_t *fast);
static int64_t timing_wake(Timing *t, const Access *acc, int nacc, int64_t *fast);

static void logentry(Machine *m, int kind, int bit, int64_t before, int64_t after, int64_t entry,
                     int64_t match) {
    if (!m->logging) return;
    if (m->nlog == m->caplog) {
        /* from 16384 entries (about 7 s of the board's interrupts and IDLEs): the budget meter
         * takes the log after a run, and growing it from small sizes cost more than the entries */
        m->caplog = m->caplog ? m->caplog * 2 : 16384;
        m->log = realloc(m->log, (size_t)m->caplog * sizeof(LogEntry));
    }
    LogEntry *e = &m->log[m->nlog++];
    e->kind = kind; e->bit = bit; e->before = before; e->after = after; e->entry = entry;
    e->match = match;
}

/* check_interrupts has something to do: the level-triggered pins sampled, then an enabled
 * interrupt pending and GIE set, with no delay slot or RPTS in the way */
static inline __attribute__((always_inline)) int interrupt_due(Machine *m) {
    uint64_t *R = m->r;
    if (m->cfg.int_pin_level) R[23] |= ~m->pins & 0xF;
    return !m->delay && !m->rpts && (R[23] & R[22] & CPU_INT_MASK) && (R[21] & ST_GIE);
}

/* take the lowest pending enabled interrupt (interrupt_due said there is one) */
static __attribute__((noinline)) int take_interrupt(Machine *m) {
    uint64_t *R = m->r;
    uint64_t pend = R[23] & R[22] & CPU_INT_MASK;
    int bit = __builtin_ctzll(pend);
    R[23] &= ~((uint64_t)1 << bit);
    if (m->cfg.int_pin_level && bit < 4 && !((m->pins >> bit) & 1)) {
        R[23] |= (uint64_t)1 << bit;
        m->ack_at[bit] = m->cycles;
    }
    R[21] &= ~(uint64_t)ST_GIE;
    uint64_t sp = (R[20] + 1) & 0xFFFFFFFFu;
    R[20] = sp;
    m->nacc = 0;
    int64_t before = m->cycles;
    WR((uint32_t)sp & ADDRESS_MASK, m->pc);
    uint32_t vec;
    if (m->cfg.microprocessor) vec = RD(INT_VECTOR_BASE + (uint32_t)bit) & ADDRESS_MASK;
    else vec = BOOT_INT_BRANCH_BASE + (uint32_t)bit;
    int64_t entry;
    if (!m->timed) {
        entry = m->cfg.interrupt_entry_cycles;
    } else {
        if (m->t.ee != m->cycles) timing_sync(&m->t, m->cycles);
        int64_t *fast = m->entry_place ? &m->entry_place_taken : NULL;
        entry = m->idle ? timing_wake(&m->t, m->acc, m->nacc, fast)
                        : timing_interrupt(&m->t, m->acc, m->nacc, fast);
    }
    m->nacc = 0;
    m->cycles += entry;
    m->idle = 0;
    m->pc = vec;
    int64_t match = -1;
    if (m->has_onchip && bit == 8) {        /* TINT0: the timer's last period match */
        Timer *t = &m->oc.timers[0];
        if (t->c0 == 0) match = t->t0;
    }
    logentry(m, LG_INTERRUPT, bit, before, m->cycles, entry, match);
    return 1;
}

/* take a pending interrupt when one is due; 1 when taken (emulator.cpu CPU._check_interrupts) */
static inline __attribute__((always_inline)) int check_interrupts(Machine *m) {
    return interrupt_due(m) ? take_interrupt(m) : 0;
}

static void cpu_set_pin(Machine *m, int n, int level) {
    uint32_t bit = 1u << n;
    uint32_t old = m->pins & bit;
    int64_t now = m->s.now;
    m->pins = (m->pins & ~bit) | (level ? bit : 0);
    if (!level) {
        if (old) { m->low_at[n] = now; m->ack_at[n] = -1; }
        if (m->cfg.int_pin_level || old) {
            if (!(m->has_onchip && dma_interrupt_seen(m, n))) m->r[23] |= bit;
        }
    } else if (!old) {
        int64_t ack = m->ack_at[n];
        if (ack < 0) {
            if (now - m->low_at[n] < m->cfg.int_min_low_cycles) m->r[23] &= ~(uint64_t)bit;
        } else if (m->cfg.int_pin_level && now <= ack + m->cfg.int_ack_delay_cycles) {
            m->r[23] &= ~(uint64_t)bit;
        }
        m->ack_at[n] = -1;
    }
    /* a pin going high (or staying high) only clears IF bits: an interrupt that was not due at
     * the last check is not due now (Machine.lazy_attention, as wreg's) */
    if (level && m->lazy_attention) { m->attention_skipped++; return; }
    attention(m);
}

static void cpu_request_interrupt(Machine *m, int bit) {
    if (!(m->has_onchip && dma_interrupt_seen(m, bit))) m->r[23] |= (uint64_t)1 << bit;
    attention(m);
}

/* ---- events ------------------------------------------------------------------------------- */
static void timer_match(Machine *m, int n);
static void timer_zero_clock(Machine *m, int n);
static void dma_step(Machine *m);

static void py_event(Machine *m, int64_t key);       /* module.c */

static void dispatch(Machine *m, Event *e) {
    switch (e->kind) {
    case EV_TIMER_MATCH: timer_match(m, e->a); break;
    case EV_TIMER_ZERO_CLOCK: timer_zero_clock(m, e->a); break;
    case EV_DMA_STEP: dma_step(m); break;
    case EV_REQUEST_INTERRUPT: cpu_request_interrupt(m, e->a); break;
    case EV_PYTHON: py_event(m, e->b); break;
    default: board_event(m, e); break;
    }
}

static void run_due(Machine *m, int64_t cycle) {
    Sched *s = &m->s;
    while (s->nheap && s->ev[s->heap[0]].cycle <= cycle) {
        int32_t id = heap_pop(s);
        Event e = s->ev[id];
        ev_release(s, id);
        if (e.cancelled) continue;
        s->now = e.cycle;
        dispatch(m, &e);
    }
    if (cycle > s->now) s->now = cycle;
}

static void fire_due(Machine *m) {
    if (sched_next(&m->s) <= m->cycles) run_due(m, m->cycles);
    m->s.now = m->cycles;
}

static __attribute__((noinline)) uint64_t *profile_page(Machine *m, uint32_t p) {
    m->profile[p] = calloc(PAGE_WORDS, sizeof(uint64_t));
    if (m->profile[p]) m->profile_pages[m->nprofile_pages++] = p;
    return m->profile[p];
}

/* ---- one instruction (emulator.cpu CPU._step) --------------------------------------------- */
static int64_t timing_cost(Timing *t, const Op *op, const Access *acc, int nacc, int taken,
                           int steady_tried);

/* emulator.cpu CPU._timed's fast branch, exactly: while the pipeline is canonical (the model's
 * TimingModel.canonical), an instruction with an ideal fetch, no register stall and only
 * internal data accesses whose slots are free costs its base cycles and leaves the pipeline
 * canonical; its accesses take their slots directly (a read when execute of the previous one
 * ends, a write one cycle later).  Returns 0 (and takes nothing) when the full model must time
 * it.  tests/emulator/test_ccore_lockstep.py checks it against the Python core. */
static inline __attribute__((always_inline)) int timing_fast(Machine *m, const Op *op,
                                                              const Access *acc, int n,
                                                              int64_t *cost, const int record) {
    Timing *t = &m->t;
    timing_window(t);
    int64_t ee = t->ee;
    for (int i = 0; i < n; i++) {
        const Access *a = &acc[i];
        int res = a->external ? RES_NONE : block_of(a->addr);
        int64_t c = ee + (a->kind == ACC_WRITE ? 1 : 0);
        if (res < 0 || tl_count(&t->busy[res], c) >= t->capacity[res]) {
            for (int j = 0; j < i; j++) {           /* give back the slots taken */
                const Access *b = &acc[j];
                t->busy[block_of(b->addr)].cnt[(size_t)(ee + (b->kind == ACC_WRITE ? 1 : 0)) & (TL_SIZE - 1)]--;
            }
            return 0;
        }
        tl_add(&t->busy[res], c);
    }
    int base = op->tbase;
    int flush = (op->flags & OPF_FLUSH) != 0;
    int64_t ee2 = ee + base;
    t->d_prev = ee - 1; t->r_prev = ee; t->e_prev = ee + 1; t->ee = ee2;
    if (base != 1 && !flush) t->steady = 0;     /* the shape is left (timing_steady) */
    BaseSplit bs = timing_retire(t, ee2, flush, op->writes, base);
    int64_t b = bs.b, br = bs.br;
    if (record) {             /* a single step's report (the lean loop has nobody to read it) */
        t->last_causes[C_BASE] = b; t->last_causes[C_BRANCH] = br;
        t->last_causes[C_REGISTER] = t->last_causes[C_MEMORY] = 0;
        t->last_causes[C_WAIT] = t->last_causes[C_DMA] = 0;
        t->last_reg_stall = 0; t->last_cache = 0; t->dma_delay = 0;
    }
    t->totals[C_BASE] += b; t->totals[C_BRANCH] += br;
    *cost = base;
    return 1;
}

static inline int step_one(Machine *m) {
    uint32_t pc = m->pc;
    if (m->breakpoints && (m->breakpoints[pc >> 3] >> (pc & 7) & 1) &&
            !(m->break_skip_valid && m->break_skip == pc)) {
        m->break_skip = pc; m->break_skip_valid = 1;
        m->halt_kind = H_BREAK;
        snprintf(m->halt_detail, sizeof m->halt_detail, "breakpoint at 0x%06x", pc);
        return H_BREAK;
    }
    m->break_skip_valid = 0;
    Op tmp;
    const Op *op = get_op(m, pc, &tmp);
    m->s.now = m->cycles;
    int slot = m->delay;
    int fast = 0;
    if (m->timed) {
        Timing *t = &m->t;
        m->nacc = 0;
        int fetch = 1;
        if (m->rpts && pc == (m->r[26] & ADDRESS_MASK)) {
            if (m->rpts_first) m->rpts_first = 0;
            else fetch = 0;
        }
        int fti = -1;
        if (fetch) {
            fti = tinfo(m, pc);
            if (fti >= 0) {
                Access *x = &m->acc[m->nacc++];
                x->addr = pc; x->kind = ACC_FETCH; x->wait = (int16_t)(fti >> 1);
                x->external = (uint8_t)(fti & 1);
            }
        }
        if (t->ee != m->cycles) timing_sync(t, m->cycles);
        int64_t fs = t->d_prev > t->fetch_after ? t->d_prev : t->fetch_after;
        fast = fti < 0 && fs == t->ee - 2 &&
               !((op->flags & OPF_COND_FLUSH) && !t->s.untaken_branch_flushes) &&
               !(op->uses && t->ready[op->uses] >= m->cycles);
    }
    if (slot && (op->flags & OPF_FORBIDDEN_IN_SLOT)) report(m, RP_SLOT, op->word, 0, 0);
    int was_low = m->lowpower;
    uint32_t npc = exec_op(m, op, pc);
    int64_t c;
    if (m->timed) {
        if (!(fast && m->t.ee == m->cycles && timing_fast(m, op, m->acc, m->nacc, &c, 1))) {
            if (m->t.ee != m->cycles) timing_sync(&m->t, m->cycles);
            c = timing_cost(&m->t, op, m->acc, m->nacc, npc != ((pc + 1) & 0xFFFFFFFFu), 0);
        }
        m->nacc = 0;
    } else {
        c = op->cycles;
    }
    if (was_low && m->lowpower) {     /* emulator.cpu CPU._step: the slow clock's instructions */
        if (m->timed) timing_advance(&m->t, c * (m->cfg.lopower_factor - 1));
        c *= m->cfg.lopower_factor;
    }
    if (m->profiling) {
        uint64_t *pp = m->profile[pc >> PAGE_BITS];
        if (!pp) pp = profile_page(m, pc >> PAGE_BITS);
        if (pp) pp[pc & PAGE_MASK] += (uint64_t)c;
    }
    m->cycles += c;
    m->instructions++;
    uint64_t *R = m->r;
    if ((R[21] & ST_RM) && pc == (R[26] & ADDRESS_MASK) && npc == pc + 1) {
        uint64_t rc = (R[27] - 1) & 0xFFFFFFFFu;
        R[27] = rc;
        if (rc < 0x80000000u) npc = (uint32_t)(R[25] & ADDRESS_MASK);
        else {
            R[21] &= ~(uint64_t)ST_RM;
            if (m->rpts) attention(m);     /* RPTS done: interrupts are taken again */
            m->rpts = 0;
        }
    }
    if (slot) {
        m->delay--;
        if (m->delay == 0) {
            attention(m);                  /* the slots are done: interrupts are taken again */
            if (m->delay_target >= 0) {
                npc = (uint32_t)m->delay_target;
                m->delay_target = -1;
            }
        }
    }
    m->pc = npc;
    if (op->flags & OPF_IDLE) logentry(m, LG_IDLE, 0, m->cycles - c, m->cycles, 0, -1);
    if (m->halt_pending) {
        int k = m->halt_pending;
        m->halt_pending = 0;
        m->halt_kind = k;
        return k;
    }
    return H_NONE;
}

/* The external-fetch run: the lean loop's instructions while they are fetched from external
 * memory with a page-wide timing and the cache is off (the firmware runs from EPROM with wait
 * states: nearly every instruction it executes).  Per instruction it does what a pass of the lean
 * loop does, the same steps in the same order, without what this case makes constant: no RPTS
 * (it ends the lean loop), the page's ops, wait-state index and profile row kept while the PC
 * stays on the page.  In the steady shape with t->steady set (timing_steady's: an external fetch
 * on a free bus, at most one internal data access in a free slot, no register stall) it times the
 * instruction inline, timing_steady's arithmetic without the checks t->steady makes redundant;
 * otherwise timing_steady, then timing_cost, as the lean loop.  A page or op that is not ready
 * ends the run before executing (the lean loop then does the instruction): it returns 1 then, 0
 * when it stopped after an instruction.  Machine.steady_block 0 turns it off
 * (tests/emulator/test_ccore_switches.py compares). */
/* The run loops' tail after the instruction at pc (c cycles, ending at cyc) chose npc: at a block
 * repeat's end (ST.RM, pc == RE, going on in line) RC counts down and the loop goes back to RS
 * while RC stays >= 0, else RM is cleared and re_ forgotten (SPRU031 RPTB; also after a call for
 * attention, which may have changed RM/RE/RS/RC: then the live registers decide); an IDLE is
 * logged; m->pc is set.  A macro: the loops keep re_ in a register (an inline function taking
 * its address cost 0.7 % more host instructions). */
#define RUN_TAIL(m, op, pc, npc, re_, cyc, c) do {                                           \
    if (((pc) == (re_) || !(m)->limit) && (npc) == (pc) + 1) {                                \
        uint64_t *R_ = (m)->r;                                                                \
        if ((R_[21] & ST_RM) && (pc) == (R_[26] & ADDRESS_MASK)) {                            \
            uint64_t rc_ = (R_[27] - 1) & 0xFFFFFFFFu;                                        \
            R_[27] = rc_;                                                                     \
            if (rc_ < 0x80000000u) (npc) = (uint32_t)(R_[25] & ADDRESS_MASK);                 \
            else {                                                                            \
                R_[21] &= ~(uint64_t)ST_RM; (re_) = 0xFFFFFFFFu;                              \
                if ((m)->rpts) { (m)->rpts = 0; attention(m); }   /* interrupts again */      \
            }                                                                                 \
        }                                                                                     \
    }                                                                                         \
    (m)->pc = (npc);                                                                          \
    if (((op)->flags & OPF_IDLE) && (m)->logging)                                             \
        logentry((m), LG_IDLE, 0, (cyc) - (c), (cyc), 0, -1);                                 \
} while (0)

typedef struct { uint32_t pg; Op *d; int wi; uint64_t *prof; } PageCache;

/* the external fetch's w + 1 bus slots as counts to add to the ring's 8-byte word (w <= 7) */
static const uint64_t EXT_FETCH_ONES[8] = {
    0x01ull, 0x0101ull, 0x010101ull, 0x01010101ull, 0x0101010101ull, 0x010101010101ull,
    0x01010101010101ull, 0x0101010101010101ull,
};

/* An external (device) data access by an instruction fetched in the steady shape with
 * t->steady set (nothing taken on the external bus from fs = ee - 2 on, no register stall, the
 * caller checked): timing_place_one's arithmetic for this case without its searches.  The fetch
 * takes fs .. fs + w, D starts at fs + w + 1, R at r_start = ee + w; the bus is free from
 * fs + w + 1 on, so a read's slots start at r_start and a write's at e_start (first fit finds
 * them there); -1 before changing anything when a shape is not covered.  Not inlined: inline,
 * it made the steady loop's own code longer (callgrind).  Machine.steady_ext 0 turns it off
 * (tests/emulator/test_ccore_switches.py compares). */
static __attribute__((noinline)) int64_t steady_ext_place(
        Timing *t, int base, int flush, int writes, int w, int64_t cyc, const Access *x) {
    int64_t fs = cyc - 2;
    int64_t r_start = cyc + w;
    int64_t e_start, ee, xs;
    int xn, xextra = 0, wx;
    int64_t x_end = 0;
    if (x->wait >= 32) return -1;
    wx = t->wtab[x->wait];
    if (x->kind == ACC_READ) {
        xn = EXT_READ_CYCLES + wx;
        if (xn > 8) return -1;
        xs = r_start;
        x_end = xs + wx;
        e_start = x_end + 1;                       /* > ee + 1 */
        ee = e_start + base - 1;
    } else {
        xn = EXT_WRITE_CYCLES + wx;
        if (xn + 1 > 8) return -1;
        e_start = cyc + w + 1;
        ee = e_start + base - 1;
        xs = e_start;
        int64_t dur = xn;
        if (xs == t->last_ext_read_end + 1) {
            /* SPRU031 9 (timing_place): a write right after a read takes three cycles */
            xextra = 1;
            dur = EXT_WRITE_AFTER_READ_CYCLES + wx;
        }
        int64_t end = xs + dur - (t->s.posted_write_tail ? 2 : 1);
        if (end > ee) ee = end;
    }
    if (((size_t)xs & (TL_SIZE - 1)) + 8 > TL_SIZE) return -1;
    if (-2 < t->min_lookback) t->min_lookback = -2;   /* fs - ee */
    t->dma_delay = 0;
    t->last_cache = 0;
    ext_take(t, fs, w + 1);
    ext_commit(t, xs, xn, xextra, x->kind == ACC_READ, x_end);
    return place_finish(t, base, flush, writes, fs + w + 1, r_start, e_start, ee, 0, w + wx);
}

/* steady_run's timing of the instruction at pc (npc next, nd data accesses at acc[1..], base and
 * flush as the lean loop decides them): its cycles.  Inlined into three copies, by what is
 * constant at each (a taken flush, an untaken branch's base 1, no flush). */
static inline __attribute__((always_inline)) int64_t steady_time(
        Machine *m, Timing *t, const Op *op, uint32_t pc, uint32_t npc, PageCache *pcache,
        int64_t cyc, int nd, int base, int flush) {
    int w = t->wtab[pcache->wi];
    int64_t c = -1;
    int tried = 0;
    if (__builtin_expect(!t->steady, 0)) {
        if (nd <= 1 && !t->cache.enabled) {
            /* as the lean loop: the steady shape tried, then the full model */
            tried = 1;
            timing_window(t);
            c = timing_steady(t, base, flush, op->uses, op->writes, w, nd ? &m->acc[1] : NULL,
                              1, 0);
        }
    } else if (nd <= 1 && w <= 7 && !t->cache.enabled) {
        /* timing_steady with t->steady set, fs = ee - 2 = cyc - 2 */
        timing_window_at(t, cyc);                 /* (cyc is t->ee here) */
        int64_t fs = cyc - 2;
        int uses = op->uses;
        size_t fi = (size_t)fs & (TL_SIZE - 1);
        if (!(uses && t->ready[uses] > fs + w + 1) && fi + 8 <= TL_SIZE) {
            int64_t es = cyc + w + 1;                             /* e_start */
            int64_t ee = es + base - 1;
            int r = RES_NONE;
            int64_t at = 0;
            int ok = 1;
            if (nd) {
                const Access *x = &m->acc[1];
                if (x->external) {
                    ok = 0;
                    if (m->steady_ext && m->steady_place && t->place_one) {
                        /* the direct placement below, this case's part without searches */
                        c = steady_ext_place(t, base, flush, op->writes, w, cyc, x);
                        if (c >= 0) {
                            t->place_one_taken++; m->steady_place_taken++;
                            m->steady_ext_taken++;
                        }
                    }
                } else {
                    r = block_of(x->addr);
                    at = x->kind == ACC_READ ? es - 1 : es;        /* r_start, e_start */
                    if (r >= 0 && tl_count(&t->busy[r], at) >= t->capacity[r]) ok = 0;
                }
            }
            if (ok) {
                uint64_t word;
                memcpy(&word, t->busy[RES_EXT].cnt + fi, 8);
                word += EXT_FETCH_ONES[w];                     /* the fetch's w + 1 slots */
                memcpy(t->busy[RES_EXT].cnt + fi, &word, 8);
                t->ext_hw = fs + w;
                if (base != 1 && !flush) t->steady = 0;        /* the shape is left */
                if (r >= 0) tl_add(&t->busy[r], at);
                t->d_prev = es - 2; t->r_prev = es - 1; t->e_prev = es; t->ee = ee;
                BaseSplit bs = timing_retire(t, ee, flush, op->writes, base);
                t->totals[C_BASE] += bs.b; t->totals[C_BRANCH] += bs.br; t->totals[C_WAIT] += w;
                m->steady_block_taken++;
                c = w + base;
                return c;
            }
        }
    }
    if (c < 0 && nd <= 1 && w <= 7 && !t->cache.enabled && t->place_one && m->steady_place) {
        /* the direct placement: what timing_cost does for this case (timing_place_fx: the
         * steady shape's second try, which fails wherever the inline one above did, then
         * timing_place_one), without its dispatch; the device accesses and the one or two
         * instructions after each, whose fetch waits for the bus */
        timing_window(t);
        int64_t fs = t->d_prev > t->fetch_after ? t->d_prev : t->fetch_after;
        int64_t f0 = ext_fit(t, fs, w + 1);
        if (f0 >= 0) {
            c = timing_place_one(t, base, flush, op->uses, op->writes, w, fs, f0,
                                 nd ? &m->acc[1] : NULL);
            if (c >= 0) { t->place_one_taken++; m->steady_place_taken++; }
        }
        if (c < 0) {                /* timing_cost's last resort, timing_place */
            Access *x = &m->acc[0];
            x->addr = pc; x->kind = ACC_FETCH; x->wait = (int16_t)pcache->wi; x->external = 1;
            c = timing_place(t, base, flush, op->uses, op->writes, m->acc, m->nacc);
        }
    }
    if (c < 0) {                    /* as the lean loop: the full model */
        Access *x = &m->acc[0];
        x->addr = pc; x->kind = ACC_FETCH; x->wait = (int16_t)pcache->wi; x->external = 1;
        c = timing_cost(t, op, m->acc, m->nacc, npc != ((pc + 1) & 0xFFFFFFFFu), tried);
    }
    return c;
}

static inline __attribute__((always_inline)) int steady_run(Machine *m, int64_t *cycp, int64_t *insp,
                                                             uint32_t *rep, PageCache *pcache,
                                                             const int profiling) {
    Timing *t = &m->t;
    int64_t cyc = *cycp;
    uint32_t re_ = *rep;
    const int ubf = t->s.untaken_branch_flushes;
    int pre = 0;
    /* every placement below keeps t->ee == cyc (an instruction's cycles are its ee's advance) */
    if (t->ee != cyc) timing_sync(t, cyc);
    uint32_t pc = m->pc;
    while (cyc < m->limit) {
        uint32_t pg = pc >> PAGE_BITS;
        if (__builtin_expect(pg != pcache->pg, 0)) {
            Op *d = m->dpage[pg];
            int pt = m->ptinfo[pg];
            if (!d || pt < 0 || !(pt & 1) || (pt >> 1) >= 32) { pre = 1; break; }
            pcache->pg = pg; pcache->d = d; pcache->wi = pt >> 1;
            pcache->prof = profiling ? m->profile[pg] : NULL;   /* made after the first one */
        }
        const Op *op = &pcache->d[pc & PAGE_MASK];
        if (__builtin_expect(!op->h, 0)) { pre = 1; break; }
        m->s.now = cyc;
        m->nacc = 1;                    /* acc[0] is kept for the fetch, the data follow */
        uint32_t npc = exec_op_timed(m, op, pc);
        int nd = m->nacc - 1;
        int base = op->tbase;
        int64_t c;
        if (op->flags & OPF_FLUSH) {    /* an untaken one does not flush unless set so */
            if (npc != pc + 1 || ubf) c = steady_time(m, t, op, pc, npc, pcache, cyc, nd, base, 1);
            else c = steady_time(m, t, op, pc, npc, pcache, cyc, nd, 1, 0);
        } else {
            c = steady_time(m, t, op, pc, npc, pcache, cyc, nd, base, 0);
        }
        if (profiling) {
            uint64_t *pp = pcache->prof;
            if (__builtin_expect(!pp, 0)) {
                pp = m->profile[pg];
                if (!pp) pp = profile_page(m, pg);
                pcache->prof = pp;
            }
            if (pp) pp[pc & PAGE_MASK] += (uint64_t)c;
        }
        cyc += c;
        m->cycles = cyc;
        m->instructions++;
        /* RUN_TAIL when it has nothing to do: not the block's end, no call for attention (which
         * an IDLE always makes) and the loop goes on */
        if (__builtin_expect(pc != re_ && cyc < m->limit, 1)) { m->pc = pc = npc; continue; }
        RUN_TAIL(m, op, pc, npc, re_, cyc, c);
        pc = m->pc;
    }
    m->nacc = 0;
    *cycp = cyc; *insp = m->instructions; *rep = re_;
    return pre;
}

static __attribute__((noinline)) int steady_run_prof(Machine *m, int64_t *cycp, int64_t *insp,
                                                     uint32_t *rep, PageCache *pcache) {
    return steady_run(m, cycp, insp, rep, pcache, 1);
}

static __attribute__((noinline)) int steady_run_plain(Machine *m, int64_t *cycp, int64_t *insp,
                                                      uint32_t *rep, PageCache *pcache) {
    return steady_run(m, cycp, insp, rep, pcache, 0);
}

/* The external-fetch run takes the PC: an instruction fetched from external memory (its page's
 * timing known, ptinfo >= 0 with the external bit), the run on, no RPTS, the cache off (the
 * timed loops' test before they enter it) */
static inline __attribute__((always_inline)) int steady_run_here(const Machine *m) {
    int ptx = m->ptinfo[m->pc >> PAGE_BITS];
    return ptx >= 0 && (ptx & 1) && m->steady_block && !m->rpts && !m->t.cache.enabled;
}

/* the external-fetch run with or without the budget profile: 1 when it stopped before an
 * instruction it cannot do */
static inline __attribute__((always_inline)) int steady_run_either(
        Machine *m, int64_t *cycp, int64_t *insp, uint32_t *rep, PageCache *pcache) {
    return m->profiling ? steady_run_prof(m, cycp, insp, rep, pcache)
                        : steady_run_plain(m, cycp, insp, rep, pcache);
}

/* the block repeat's end address while ST.RM is set, else none (the run loops keep it) */
static inline uint32_t repeat_end(const Machine *m) {
    return (m->r[21] & ST_RM) ? (uint32_t)(m->r[26] & ADDRESS_MASK) : 0xFFFFFFFFu;
}

/* The lean loop: what step_one does for an ordinary instruction or an RPTS repeat and nothing
 * else (no delay slot, breakpoint, low power or access log: each of those calls for attention,
 * which ends this loop, and step_one takes over).  `timed` is a constant at each call, so there
 * are two copies, with and without the timing model. */
static inline __attribute__((always_inline)) void lean_loop(Machine *m, const int timed,
                                                            PageCache *pc_) {
    uint32_t re_ = repeat_end(m);
    Op tmp;
    Timing *t = &m->t;
    int64_t cyc = m->cycles, ins = m->instructions;
    /* a conditional flushing instruction leaves the canonical pipeline (timing_fast) unless an
     * untaken one flushes too */
    const unsigned cond_flush_slow = t->s.untaken_branch_flushes ? 0 : OPF_COND_FLUSH;
    PageCache pcache = *pc_;
    while (cyc < m->limit) {
        if (timed && steady_run_here(m)) {
            int pre = steady_run_either(m, &cyc, &ins, &re_, &pcache);
            if (!pre || cyc >= m->limit) continue;
        }
        uint32_t pc = m->pc;
        const Op *op = get_op(m, pc, &tmp);
        m->s.now = cyc;
        int fast = 0;
        int fti = -1;
        if (timed) {
            m->nacc = 1;                /* acc[0] is kept for the fetch, the data follow */
            /* an RPTS repeat is not fetched again (as step_one) */
            if (!m->rpts || pc != (m->r[26] & ADDRESS_MASK) || m->rpts_first) {
                if (m->rpts && pc == (m->r[26] & ADDRESS_MASK)) m->rpts_first = 0;
                fti = tinfo(m, pc);
            }
            if (t->ee != cyc) timing_sync(t, cyc);
            int64_t fs = t->d_prev > t->fetch_after ? t->d_prev : t->fetch_after;
            fast = fti < 0 && fs == t->ee - 2 && !(op->flags & cond_flush_slow) &&
                   !(op->uses && t->ready[op->uses] >= cyc);
        }
        if ((op->flags & OPF_NOP) && m->rpts && pc == (m->r[26] & ADDRESS_MASK) &&
                (timed ? fast : 1)) {
            /* RPTS of a plain NOP: the repeats left (RC + 1 while RC >= 0), up to the next event,
             * in one step; each is what one pass of this loop does: its cycles (timed: the
             * canonical pipeline's one cycle, timing_fast), RC - 1, the block end at the last */
            uint64_t *R = m->r;
            int64_t rc = (int64_t)(R[27] & 0xFFFFFFFFu);
            int64_t left = rc < 0x80000000LL ? rc + 1 : 1;
            int64_t each = timed ? op->tbase : op->cycles;
            int64_t room = (m->limit - cyc + each - 1) / each;
            int64_t k = left < room ? left : room;
            if (k < 1) k = 1;
            int64_t c = k * each;
            if (timed) {
                int64_t ee = t->ee + c;
                t->d_prev = ee - 2; t->r_prev = ee - 1; t->e_prev = ee; t->ee = ee;
                t->instructions += k;
                t->last_causes[C_BASE] = each; t->last_causes[C_BRANCH] = 0;
                t->last_causes[C_REGISTER] = t->last_causes[C_MEMORY] = 0;
                t->last_causes[C_WAIT] = t->last_causes[C_DMA] = 0;
                t->last_reg_stall = 0; t->last_cache = 0; t->dma_delay = 0;
                t->totals[C_BASE] += c;
                timing_window(t);
            }
            if (m->profiling) {
                uint64_t *pp = m->profile[pc >> PAGE_BITS];
                if (!pp) pp = profile_page(m, pc >> PAGE_BITS);
                if (pp) pp[pc & PAGE_MASK] += (uint64_t)c;
            }
            m->s.now = cyc + c - each;
            cyc += c;
            ins += k;
            m->cycles = cyc;
            m->instructions = ins;
            R[27] = (uint64_t)(rc - k) & 0xFFFFFFFFu;
            if (k == left) {
                R[21] &= ~(uint64_t)ST_RM; re_ = 0xFFFFFFFFu;
                m->rpts = 0; attention(m);                    /* interrupts again */
                m->pc = (pc + 1) & ADDRESS_MASK;
            }
            m->nacc = 0;
            continue;
        }
        /* timed: the access log is off here (cpu_run) and nacc starts at 1 (CTX_TIMED) */
        uint32_t npc = timed ? exec_op_timed(m, op, pc) : exec_op(m, op, pc);
        int64_t c;
        if (timed) {
            int nd = m->nacc - 1;       /* data accesses, at acc[1..] */
            int taken = npc != ((pc + 1) & 0xFFFFFFFFu);
            c = -1;
            int tried = 0;
            if (fti >= 0 && (fti & 1) && nd <= 1 && !t->cache.enabled && (fti >> 1) < 32) {
                tried = 1;
                /* an external fetch in the steady shape: timing_cost's first case, inline */
                int it_flush = (op->flags & OPF_FLUSH) != 0;
                int flush = it_flush && (taken || t->s.untaken_branch_flushes);
                timing_window(t);
                c = timing_steady(t, (flush || !it_flush) ? op->tbase : 1, flush, op->uses,
                                  op->writes, t->wtab[fti >> 1], nd ? &m->acc[1] : NULL, 1, 0);
            }
            if (c < 0) {
                if (fti >= 0) {
                    Access *x = &m->acc[0];
                    x->addr = pc; x->kind = ACC_FETCH; x->wait = (int16_t)(fti >> 1);
                    x->external = (uint8_t)(fti & 1);
                    if (!(fast && timing_fast(m, op, m->acc, m->nacc, &c, 0)))
                        c = timing_cost(t, op, m->acc, m->nacc, taken, tried);
                } else if (!(fast && timing_fast(m, op, m->acc + 1, nd, &c, 0))) {
                    c = timing_cost(t, op, m->acc + 1, nd, taken, 0);
                }
            }
            m->nacc = 0;
        } else {
            c = op->cycles;
        }
        if (m->profiling) {
            uint64_t *pp = m->profile[pc >> PAGE_BITS];
            if (!pp) pp = profile_page(m, pc >> PAGE_BITS);
            if (pp) pp[pc & PAGE_MASK] += (uint64_t)c;
        }
        cyc += c;
        m->cycles = cyc;
        m->instructions = ++ins;
        RUN_TAIL(m, op, pc, npc, re_, cyc, c);
    }
    *pc_ = pcache;
}

/* run until a halt (its H_ code) or until max_cycles more cycles (H_NONE); max_cycles < 0 means
 * no limit (emulator.cpu CPU.run) */
static int cpu_run(Machine *m, int64_t max_cycles, int single) {
    int64_t end = max_cycles < 0 ? NEVER : m->cycles + max_cycles;
    jmp_buf jb;
    jmp_buf *saved = m->fault;
    m->fault = &jb;
    if (setjmp(jb)) {
        m->fault = saved;
        m->halt_pending = 0;
        return m->halt_kind;
    }
    /* the external-fetch run's page (steady_run) kept from one lean loop to the next, until a
     * Python event (which may change the memory map, the decoded pages or the profile) */
    PageCache pcache = {0xFFFFFFFFu, NULL, 0, NULL};
    int64_t py_events = m->py_events;
    for (;;) {
        if (m->halt_pending) {
            int k = m->halt_pending;
            m->halt_pending = 0;
            m->halt_kind = k;
            m->fault = saved;
            return k;
        }
        int64_t nxt = sched_next(&m->s);
        if (nxt <= m->cycles) { fire_due(m); continue; }
        int taken = check_interrupts(m);
        if (m->halt_pending) continue;
        if (taken && single) { m->fault = saved; return H_STEPPED; }
        if (m->cycles >= end) { m->fault = saved; return H_NONE; }
        if (m->idle) {
            int64_t target = nxt < end ? nxt : end;
            if (target >= NEVER) {
                m->halt_kind = H_IDLE;
                snprintf(m->halt_detail, sizeof m->halt_detail, "IDLE with nothing left to wake it");
                m->fault = saved;
                return H_IDLE;
            }
            m->cycles = target;
            m->s.now = target;
            continue;
        }
        m->limit = nxt < end ? nxt : end;
        if (!single && !m->breakpoints && !m->delay && !m->lowpower && !m->log_accesses) {
            if (m->py_events != py_events) {
                py_events = m->py_events;
                pcache.pg = 0xFFFFFFFFu;
            }
            if (m->timed) {
                /* the external-fetch run straight from here when it takes the PC (the lean
                 * loop's first test, which it would make on entry): the lean loop only when the
                 * run stops before an instruction it cannot do, short of the limit */
                if (steady_run_here(m)) {
                    int64_t cyc = m->cycles, ins = m->instructions;
                    uint32_t re_ = repeat_end(m);
                    if (!steady_run_either(m, &cyc, &ins, &re_, &pcache) || cyc >= m->limit)
                        continue;
                }
                lean_loop(m, 1, &pcache);
            } else {
                lean_loop(m, 0, &pcache);
            }
            continue;
        }
        while (m->cycles < m->limit) {
            int k = step_one(m);
            if (k == H_REPORTS && single) k = H_STEPPED;     /* the instruction is done */
            if (k) { m->fault = saved; return k; }
            if (single) { m->fault = saved; return H_STEPPED; }
        }
    }
}

/* one instruction as CPU.step(): due events, a pending interrupt, then the instruction */
static int cpu_step(Machine *m) {
    jmp_buf jb;
    jmp_buf *saved = m->fault;
    m->fault = &jb;
    if (setjmp(jb)) {
        m->fault = saved;
        m->halt_pending = 0;
        return m->halt_kind;
    }
    fire_due(m);
    check_interrupts(m);
    int k = H_NONE;
    if (!m->idle) k = step_one(m);
    if (k == H_REPORTS) k = H_NONE;          /* CPU.step drains the reports after every step */
    if (m->halt_pending == H_REPORTS) m->halt_pending = 0;
    m->fault = saved;
    return k;
}
