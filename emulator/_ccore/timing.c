/* The timing model in C: a port of emulator/timing.py's TimingModel._place and friends (the
 * reference: its docstring and RULES say what each step means).  Timelines are rings indexed by
 * cycle with a tag, so an entry is "present" only for the cycle it was made for; the Python
 * model's dicts prune entries more than _PRUNE_KEEP cycles behind the pipeline, which no
 * allocation ever looks at (Timing.min_lookback records how far back any did).
 */
#include "core.h"


/* The timelines are rings of slot counts over the window lo .. lo + TL_SIZE - 1, which follows
 * the pipeline (timing_window): the model only ever places accesses within a few hundred cycles
 * of its last execute stage (min_lookback / max_ahead record how far), so a cycle's count is the
 * ring entry of its index.  Slots leaving the window are cleared in chunks. */
#define TL_CHUNK 64

static inline int tl_count(const Timeline *t, int64_t c) { return t->cnt[(size_t)c & (TL_SIZE - 1)]; }

static inline void tl_add(Timeline *t, int64_t c) { t->cnt[(size_t)c & (TL_SIZE - 1)]++; }

static void tl_clear(Timeline *t) { memset(t->cnt, 0, sizeof t->cnt); }

static void timing_window_move_to(Timing *t, int64_t c);

/* the window moved on once cycle c is a chunk past its middle: c is the pipeline's last execute
 * end (timing_window), or the DMA's present while the CPU idles (timing_dma_access) */
static inline __attribute__((always_inline)) void timing_window_at(Timing *t, int64_t c) {
    if (__builtin_expect(c >= t->lo + TL_SIZE / 2 + TL_CHUNK, 0)) timing_window_move_to(t, c);
}

static inline __attribute__((always_inline)) void timing_window(Timing *t) {
    timing_window_at(t, t->ee);
}

/* the n counts from ring index i of every busy timeline that can hold a slot (the cache's only
 * once a cache hit took one) */
static inline __attribute__((always_inline)) void busy_clear(Timing *t, size_t i, size_t n) {
    memset(&t->busy[RES_EXT].cnt[i], 0, n);
    memset(&t->busy[RES_RAM0].cnt[i], 0, n);
    memset(&t->busy[RES_RAM1].cnt[i], 0, n);
    memset(&t->busy[RES_PERIPH].cnt[i], 0, n);
    if (t->cache_used) memset(&t->busy[RES_CACHE].cnt[i], 0, n);
}
_Static_assert(NRES == 5, "busy_clear clears the five busy timelines");

/* the window moved up to be centred on cycle c (timing_window_at) */
static void timing_window_move_to(Timing *t, int64_t c) {
    int64_t want = (c - TL_SIZE / 2) & ~(int64_t)(TL_CHUNK - 1);
    if (want <= t->lo) return;
    if (want - t->lo >= TL_SIZE) {
        for (int r = 0; r < NRES; r++) { tl_clear(&t->busy[r]); if (t->dma_used) tl_clear(&t->dma[r]); }
    } else {
        for (int64_t c = t->lo; c < want; c += TL_CHUNK) {
            size_t i = (size_t)c & (TL_SIZE - 1);
            busy_clear(t, i, TL_CHUNK);
            if (t->dma_used)
                for (int r = 0; r < NRES; r++) memset(&t->dma[r].cnt[i], 0, TL_CHUNK);
        }
    }
    t->lo = want;
}

static int combine_wait(int sww, int wtcnt, int rdy, int active_low) {
    if (sww == 0) return rdy;
    if (sww == 1) return wtcnt;
    int either = wtcnt < rdy ? wtcnt : rdy, both = wtcnt > rdy ? wtcnt : rdy;
    if (sww == 2) return active_low ? either : both;
    return active_low ? both : either;
}

static void timing_reset(Timing *t) {
    t->d_prev = -2; t->r_prev = -1; t->e_prev = 0; t->ee = 0;
    t->fetch_after = -((int64_t)1 << 40);
    for (int i = 0; i < 8; i++) t->ready[i] = -((int64_t)1 << 40);
    for (int i = 0; i < NRES; i++) { tl_clear(&t->busy[i]); tl_clear(&t->dma[i]); }
    t->lo = -TL_SIZE / 2;
    t->dma_used = 0;
    t->cache_used = 0;
    t->dma_delay = 0;
    t->last_ext_read_end = -((int64_t)1 << 40);
    t->ext_hw = -((int64_t)1 << 40);
    t->steady = 0;
    t->slot_floor = -((int64_t)1 << 40);
}

static void cache_reset(Cache *c) {
    c->ssa[0] = c->ssa[1] = -1; c->present[0] = c->present[1] = 0; c->mru = 0;
    c->hits = c->misses = 0;
}

static void timing_init(Timing *t, const TimingSettings *s) {
    memset(t, 0, sizeof *t);
    t->s = *s;
    t->cache.freeze_lru = s->freeze_lru;
    cache_reset(&t->cache);
    t->capacity[RES_EXT] = 1;
    t->capacity[RES_RAM0] = 2;
    t->capacity[RES_RAM1] = 2;
    t->capacity[RES_CACHE] = 2;
    t->capacity[RES_PERIPH] = s->peripheral_accesses_per_cycle > 1 ? s->peripheral_accesses_per_cycle : 1;
    t->sww = -1; t->wtcnt = 0;
    for (int i = 0; i < 32; i++) t->wtab[i] = i;
    t->min_lookback = 0;
    t->place_one = 1;
    t->jump_floor = 1;
    timing_reset(t);
}

/* The pipeline jumps to cycle c (idle cycles, a wake-up) past the whole window: instead of
 * clearing every ring (timing_window_move_to), clear only the cycles that can hold a slot.  Without
 * the DMA every slot taken lies at or before the last execute end ee (an internal access ends by
 * its instruction's ee) or, on the external bus, at or before ext_hw; nothing lies below lo.  The
 * rings end as a full clear leaves them. */
static __attribute__((noinline)) void timing_jump(Timing *t, int64_t c) {
    int64_t want = (c - TL_SIZE / 2) & ~(int64_t)(TL_CHUNK - 1);
    int64_t hi = t->ee > t->ext_hw ? t->ee : t->ext_hw;
    if (hi > t->lo + TL_SIZE - 1) hi = t->lo + TL_SIZE - 1;
    /* every placement since the last jump (to cycle j) started at or after its fetch's start,
     * which is at least the d_prev of j, j - 2 (timing_sync): nothing lies below that */
    int64_t from = t->lo;
    if (t->jump_floor && t->slot_floor > t->lo) { from = t->slot_floor; t->jump_floor_taken++; }
    for (int64_t k = from; k <= hi; ) {
        size_t i = (size_t)k & (TL_SIZE - 1);
        size_t n = (size_t)(hi - k + 1);
        if (n > TL_SIZE - i) n = TL_SIZE - i;          /* up to the ring's end, then from 0 */
        busy_clear(t, i, n);
        k += (int64_t)n;
    }
    t->lo = want;
    t->slot_floor = c - 2;
}

static inline void timing_sync(Timing *t, int64_t c) {
    if (c - TL_SIZE / 2 - t->lo >= TL_SIZE + TL_CHUNK && !t->dma_used) timing_jump(t, c);
    else if (c - 2 < t->slot_floor) t->slot_floor = c - 2;    /* back: slots from there on */
    t->d_prev = c - 2; t->r_prev = c - 1; t->e_prev = c; t->ee = c;
    timing_window(t);
}

static inline void timing_window(Timing *t);

static inline void timing_advance(Timing *t, int64_t cycles) {
    if (cycles > 0) timing_sync(t, t->ee + cycles);
}

static void timing_set_bus_control(Timing *t, int sww, int wtcnt) {
    t->sww = sww & 3; t->wtcnt = wtcnt & 7;
    for (int r = 0; r < 32; r++) t->wtab[r] = combine_wait(t->sww, t->wtcnt, r, t->s.sww_active_low);
}

static void timing_bus_control_written(Timing *t, uint32_t value) {
    /* emulator.onchip SWW_SHIFT 3 / SWW_MASK 3, WTCNT_SHIFT 5 / WTCNT_MASK 7 */
    timing_set_bus_control(t, (int)((value >> 3) & 3), (int)((value >> 5) & 7));
}

static inline int wait_states(const Timing *t, int rdy) {
    if (rdy < 32) return t->wtab[rdy];
    if (t->sww < 0) return rdy;
    return combine_wait(t->sww, t->wtcnt, rdy, t->s.sww_active_low);
}

static void timing_st_written(Timing *t, uint64_t st) {
    /* emulator.cpu ST_CE 0x800, ST_CF 0x400 */
    t->cache.enabled = (st & 0x800) && t->s.cache_modelled;
    t->cache.frozen = (st & 0x400) != 0;
}

static int cache_fetch(Cache *c, uint32_t address) {
    if (!c->enabled) return 0;
    int64_t tag = address >> 5;
    uint32_t bit = 1u << (address & 31);
    int update = !c->frozen;
    for (int i = 0; i < 2; i++) {
        if (c->ssa[i] == tag) {
            if (c->present[i] & bit) {
                c->hits++;
                if (update || !c->freeze_lru) c->mru = i;
                return 1;
            }
            c->misses++;
            if (update) { c->present[i] |= bit; c->mru = i; }
            return 0;
        }
    }
    c->misses++;
    if (update) {
        int victim = 1 - c->mru;
        c->ssa[victim] = tag; c->present[victim] = bit; c->mru = victim;
    }
    return 0;
}

static inline int64_t alloc_slots(Timing *t, int res, int64_t start, int dur) {
    Timeline *busy = &t->busy[res];
    int cap = t->capacity[res];
    int64_t c = start;
    for (;;) {
        int ok = 1;
        for (int64_t k = c; k < c + dur; k++) {
            if (tl_count(busy, k) >= cap) {
                c = k + 1;
                if (t->dma_used && tl_count(&t->dma[res], k)) t->dma_delay++;
                ok = 0;
                break;
            }
        }
        if (ok) {
            for (int64_t k = c; k < c + dur; k++) tl_add(busy, k);
            if (res == RES_EXT && c + dur - 1 > t->ext_hw) t->ext_hw = c + dur - 1;
            return c;
        }
    }
}

static inline __attribute__((always_inline)) int block_of(uint32_t a) {
    if (a >= RAM0_START && a <= RAM1_END) return a <= RAM0_END ? RES_RAM0 : RES_RAM1;
    if (a >= PERIPH_START && a <= PERIPH_END) return RES_PERIPH;
    return RES_NONE;
}

/* one instruction (or interrupt entry) placed on the pipeline; returns its cycles and fills
 * t->last_causes */
static inline __attribute__((always_inline)) int64_t alloc1(Timing *t, int res, int64_t start) {
    /* alloc_slots for one slot */
    Timeline *busy = &t->busy[res];
    int cap = t->capacity[res];
    int64_t c = start;
    while (busy->cnt[(size_t)c & (TL_SIZE - 1)] >= cap) {
        if (t->dma_used && tl_count(&t->dma[res], c)) t->dma_delay++;
        c++;
    }
    busy->cnt[(size_t)c & (TL_SIZE - 1)]++;
    return c;
}

/* The decode and read stages of an instruction whose fetch ends at f_end (emulator.timing
 * TimingModel._place): decode starts after the fetch and when the previous decode has moved on,
 * waits for the registers it uses (the register stall), and the read stage follows it when the
 * previous read has moved on.  Returns the read's start; *d_start and *reg_stall are set. */
static inline __attribute__((always_inline)) int64_t stage_starts(
        const Timing *t, int64_t f_end, int uses, int64_t *d_start, int64_t *reg_stall) {
    int64_t d = f_end + 1 > t->r_prev ? f_end + 1 : t->r_prev;
    int64_t d_work = d;
    if (uses && t->ready[uses] > d_work) d_work = t->ready[uses];
    *d_start = d;
    *reg_stall = d_work - d;
    return d_work + 1 > t->e_prev ? d_work + 1 : t->e_prev;
}

/* What every placement does once the instruction's execute end `ee` is known (timing.py
 * _place's tail): a flush holds the next fetch, written register groups are ready a cycle after,
 * and the base cycles are split into base and branch (a flush's refill counts as branch). */
typedef struct { int64_t b, br; } BaseSplit;   /* base cycles as (base, branch) causes */

static inline __attribute__((always_inline)) BaseSplit timing_retire(Timing *t, int64_t ee,
                                                                     int flush, int writes,
                                                                     int64_t base) {
    if (flush) t->fetch_after = ee - FLUSH_REFILL;
    if (writes) {
        /* every group set meeting `writes` (timing.py MASKS_WITH), one group bit at a time */
        int64_t r = ee + 1, *rd = t->ready;
        if (writes & 1) { rd[1] = r; rd[3] = r; rd[5] = r; }
        if (writes & 2) { rd[2] = r; rd[3] = r; rd[6] = r; }
        if (writes & 4) { rd[4] = r; rd[5] = r; rd[6] = r; }
        rd[7] = r;
    }
    t->instructions++;
    BaseSplit s = {base, 0};
    if (flush) {
        s.b = base - FLUSH_REFILL - 1; s.br = FLUSH_REFILL + 1;
        if (s.b < 1) { s.b = 1; s.br = base - 1; }
    }
    return s;
}

static int64_t timing_place(Timing *t, int base, int flush, int uses, int writes,
                            const Access *acc, int nacc) {
    timing_window(t);
    t->dma_delay = 0;
    t->last_cache = 0;
    int64_t fs = t->d_prev > t->fetch_after ? t->d_prev : t->fetch_after;
    int64_t f_end = fs;
    int64_t waits = 0;
    int has_rw = 0;
    /* every slot this call takes lies at or after fs (the self-check of the ring's window) */
    if (fs - t->ee < t->min_lookback) t->min_lookback = fs - t->ee;
    for (int i = 0; i < nacc; i++) {
        const Access *a = &acc[i];
        if (a->kind != ACC_FETCH) { has_rw = 1; continue; }
        if (a->external) {
            if (t->cache.enabled && cache_fetch(&t->cache, a->addr)) {
                f_end = alloc1(t, RES_CACHE, fs);
                t->cache_used = 1;
                t->last_cache = 1;
            } else {
                if (t->cache.enabled) t->last_cache = 2;
                int w = wait_states(t, a->wait);
                int64_t s = alloc_slots(t, RES_EXT, fs, EXT_READ_CYCLES + w);
                f_end = s + w;
                waits += w;
            }
        } else {
            int res = block_of(a->addr);
            f_end = res >= 0 ? alloc1(t, res, fs) : fs;
        }
    }
    int64_t d_start, reg_stall;
    int64_t r_start = stage_starts(t, f_end, uses, &d_start, &reg_stall);
    t->last_reg_stall = reg_stall;
    int64_t r_end = r_start;
    if (has_rw) {
        for (int i = 0; i < nacc; i++) {
            const Access *a = &acc[i];
            if (a->kind != ACC_READ) continue;
            int64_t end;
            if (a->external) {
                int w = wait_states(t, a->wait);
                int64_t s = alloc_slots(t, RES_EXT, r_start, EXT_READ_CYCLES + w);
                end = s + w;
                waits += w;
                t->last_ext_read_end = end;
            } else {
                int res = block_of(a->addr);
                end = res >= 0 ? alloc1(t, res, r_start) : r_start;
            }
            if (end > r_end) r_end = end;
        }
    }
    int64_t e_start = r_end + 1 > t->ee + 1 ? r_end + 1 : t->ee + 1;
    int64_t ee = e_start + base - 1;
    if (has_rw) {
        for (int i = 0; i < nacc; i++) {
            const Access *a = &acc[i];
            if (a->kind != ACC_WRITE) continue;
            int64_t end;
            if (a->external) {
                int w = wait_states(t, a->wait);
                int64_t s = alloc_slots(t, RES_EXT, e_start, EXT_WRITE_CYCLES + w);
                int64_t dur;
                if (s == t->last_ext_read_end + 1) {
                    /* SPRU031 9: a write right after a read takes three cycles */
                    tl_add(&t->busy[RES_EXT], s + EXT_WRITE_CYCLES + w);
                    if (s + EXT_WRITE_CYCLES + w > t->ext_hw) t->ext_hw = s + EXT_WRITE_CYCLES + w;
                    dur = EXT_WRITE_AFTER_READ_CYCLES + w;
                } else {
                    dur = EXT_WRITE_CYCLES + w;
                }
                waits += w;
                end = s + dur - (t->s.posted_write_tail ? 2 : 1);
            } else {
                int res = block_of(a->addr);
                end = res >= 0 ? alloc1(t, res, e_start) : e_start;
            }
            if (end > ee) ee = end;
        }
    }
    int64_t cycles = ee - t->ee;
    t->d_prev = d_start; t->r_prev = r_start; t->e_prev = e_start; t->ee = ee;
    t->steady = 0;
    BaseSplit bs = timing_retire(t, ee, flush, writes, base);
    int64_t b = bs.b, br = bs.br;
    int64_t extra = cycles - base;
    int64_t *lc = t->last_causes;
    lc[C_BASE] = b; lc[C_BRANCH] = br;
    t->totals[C_BASE] += b;
    t->totals[C_BRANCH] += br;
    if (extra == 0) {
        lc[C_REGISTER] = lc[C_MEMORY] = lc[C_WAIT] = lc[C_DMA] = 0;
        return cycles;
    }
    int64_t rg = reg_stall < extra ? reg_stall : extra;
    int64_t rest = extra - rg;
    int64_t dm = t->dma_delay < rest ? t->dma_delay : rest;
    rest -= dm;
    int64_t wt = waits < rest ? waits : rest;
    int64_t mem = rest - wt;
    lc[C_REGISTER] = rg; lc[C_DMA] = dm; lc[C_WAIT] = wt; lc[C_MEMORY] = mem;
    t->totals[C_REGISTER] += rg; t->totals[C_DMA] += dm;
    t->totals[C_WAIT] += wt; t->totals[C_MEMORY] += mem;
    return cycles;
}

/* The first cycle >= start from which the external bus (capacity 1: a slot is free when its
 * count is 0) has n <= 8 consecutive free slots, found as alloc_slots would (its first fit), with
 * the n counts read as one 8-byte word; -1 when that cannot be decided here: the word would wrap
 * around the ring, the search runs long, or a busy slot would have to be asked whether the DMA
 * holds it (its "dma" cause) */
static inline __attribute__((always_inline)) int64_t ext_fit(const Timing *t, int64_t start, int n) {
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
    const uint8_t *ext = t->busy[RES_EXT].cnt;
    uint64_t mask = 0xFFFFFFFFFFFFFFFFull >> (8 * (8 - n));
    for (int tries = 0; tries < 8; tries++, start++) {
        size_t fi = (size_t)start & (TL_SIZE - 1);
        if (fi + 8 > TL_SIZE) return -1;
        uint64_t word;
        memcpy(&word, ext + fi, 8);
        if (!(word & mask)) return start;
        if (t->dma_used) return -1;
    }
#else
    (void)t; (void)start; (void)n;
#endif
    return -1;
}

/* take n <= 8 free external-bus slots from s (ext_fit found them) */
static inline __attribute__((always_inline)) void ext_take(Timing *t, int64_t s, int n) {
    uint8_t *ext = t->busy[RES_EXT].cnt;
    uint64_t word, ones = 0x0101010101010101ull >> (8 * (8 - n));
    size_t fi = (size_t)s & (TL_SIZE - 1);
    memcpy(&word, ext + fi, 8);
    word += ones;
    memcpy(ext + fi, &word, 8);
    if (s + n - 1 > t->ext_hw) t->ext_hw = s + n - 1;
}

/* The steady shape (the firmware's fetch-bound straight line): fetching may start at ee - 2, the
 * external fetch's w + 1 bus slots are free and D, R, E follow the fetch without waiting, with
 * at most one internal data access `x` (NULL: none) whose slot is free.  Then E starts at
 * ee + w + 1 and the instruction costs w + base; a one-cycle one leaves the same shape, and so
 * does a flushing one (its refill sets the next fetch at ee - 2).  The arithmetic of
 * timing_place for this case; -1 (nothing changed) when the case does not hold.
 *
 * t->steady says the shape holds and nothing is taken on the external bus from ee - 2 on (so the
 * fetch's slots are free): then only the register groups and the data slot are checked.  It is
 * set here when the instruction before left that shape with no bus slot beyond its fetch, kept
 * by the ideal-memory paths that keep the shape (timing_fast, the RPTS NOP batch, timing_sync
 * after idle cycles), and cleared by every other placement.  `record`: fill last_causes and
 * friends (a single step's report; the lean loop has nobody to read them). */
/* timing_steady takes the fetch's w + 1 bus slots from fs, EXT_READ_CYCLES + w for a one-cycle
 * read (SPRU031 9), and D starts right after them */
_Static_assert(EXT_READ_CYCLES == 1, "timing_steady's fetch placement assumes one-cycle reads");
static inline __attribute__((always_inline)) int64_t timing_steady(
        Timing *t, int base, int flush, int uses, int writes, int w, const Access *x, int ok,
        const int record) {
    if (!ok || w > 7) return -1;
    int64_t fs = t->ee - 2;
    int steady = t->steady;
    if (!steady) {
        int64_t f = t->d_prev > t->fetch_after ? t->d_prev : t->fetch_after;
        if (f != fs || t->r_prev > fs + w + 1 || t->e_prev > fs + w + 2) return -1;
    }
    if (uses && t->ready[uses] > fs + w + 1) return -1;
    int64_t es = t->ee + w + 1;                           /* e_start */
    int64_t ee = es + base - 1;
    int r = RES_NONE;
    int64_t at = 0;
    if (x) {
        if (x->external) return -1;
        r = block_of(x->addr);
        at = x->kind == ACC_READ ? es - 1 : es;          /* r_start, e_start */
        if (r >= 0 && tl_count(&t->busy[r], at) >= t->capacity[r]) return -1;
    }
    size_t fi = (size_t)fs & (TL_SIZE - 1);
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
    if (fi + 8 > TL_SIZE) return -1;
    uint64_t word;
    memcpy(&word, t->busy[RES_EXT].cnt + fi, 8);
    if (!steady && (word & (0xFFFFFFFFFFFFFFFFull >> (8 * (7 - w))))) return -1;
    word += 0x0101010101010101ull >> (8 * (7 - w));      /* take the fetch's w + 1 slots */
    memcpy(t->busy[RES_EXT].cnt + fi, &word, 8);
#else
    return -1;
#endif
    int was_clear = t->ext_hw < fs;
    /* (a high-water mark: without t->steady an access may hold the bus beyond this fetch, an
     * external write at zero wait states, whose slots come after the next two fetches) */
    if (fs + w > t->ext_hw) t->ext_hw = fs + w;
    t->steady = (steady || (was_clear && !t->dma_used)) && (base == 1 || flush);
    if (record) {
        if (-2 < t->min_lookback) t->min_lookback = -2;    /* fs - ee */
        t->dma_delay = 0;
        t->last_cache = 0;
        t->last_reg_stall = 0;
    }
    if (r >= 0) tl_add(&t->busy[r], at);
    t->d_prev = es - 2; t->r_prev = es - 1; t->e_prev = es; t->ee = ee;
    BaseSplit bs = timing_retire(t, ee, flush, writes, base);
    int64_t b = bs.b, br = bs.br;
    if (record) {
        int64_t *lc = t->last_causes;
        lc[C_BASE] = b; lc[C_BRANCH] = br; lc[C_REGISTER] = 0; lc[C_DMA] = 0; lc[C_WAIT] = w;
        lc[C_MEMORY] = 0;
    }
    t->totals[C_BASE] += b; t->totals[C_BRANCH] += br; t->totals[C_WAIT] += w;
    return w + base;
}

/* The placements' shared steps (timing_place_one, timing_place_fx, timing_place_ix: the same
 * arithmetic as timing_place's for these cases). */

/* An external read from r_start: its wait states (or -1 when it does not fit the ring's window
 * or finds no slots), its slots `xn` from `xs`, its data at `x_end`. */
static inline __attribute__((always_inline)) int ext_read_slots(
        const Timing *t, const Access *x, int64_t r_start, int *xn, int64_t *xs, int64_t *x_end) {
    int wr = x->wait < 32 ? t->wtab[x->wait] : wait_states(t, x->wait);
    if (EXT_READ_CYCLES + wr > 8) return -1;
    *xn = EXT_READ_CYCLES + wr;
    *xs = ext_fit(t, r_start, *xn);
    if (*xs < 0) return -1;
    *x_end = *xs + wr;
    return wr;
}

/* An external read whose slots are free from r_start itself (first fit's first try, where
 * timing_place_fx and timing_place_entry take it): -1 when they are not, else 0 with its slots
 * `xn` from `xs` = r_start, its data at `x_end`, the read stage's end `r_end` and the `waits`
 * counted. */
static inline __attribute__((always_inline)) int ext_read_at(
        const Timing *t, const Access *x, int64_t r_start, int *xn, int64_t *xs, int64_t *x_end,
        int64_t *r_end, int64_t *waits) {
    int wr = x->wait < 32 ? t->wtab[x->wait] : wait_states(t, x->wait);
    *xn = EXT_READ_CYCLES + wr;
    size_t fi = (size_t)r_start & (TL_SIZE - 1);
    if (*xn > 8 || fi + 8 > TL_SIZE) return -1;
#if !(defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__)
    return -1;                          /* the counts read as one little-endian word */
#endif
    uint64_t word;
    memcpy(&word, t->busy[RES_EXT].cnt + fi, 8);
    if (word & (0xFFFFFFFFFFFFFFFFull >> (8 * (8 - *xn)))) return -1;
    *xs = r_start;
    *x_end = r_start + wr;
    *waits += wr;
    if (*x_end > *r_end) *r_end = *x_end;
    return 0;
}

/* An external write from e_start: its wait states (or -1), its slots `xn` from `xs`, one slot
 * more (`xextra`) right after a read, the cycle its E stage lasts to (`end`). */
static inline __attribute__((always_inline)) int ext_write_slots(
        const Timing *t, const Access *x, int64_t e_start, int *xn, int64_t *xs, int *xextra,
        int64_t *end) {
    int ww = x->wait < 32 ? t->wtab[x->wait] : wait_states(t, x->wait);
    if (EXT_WRITE_CYCLES + ww + 1 > 8) return -1;
    *xn = EXT_WRITE_CYCLES + ww;
    *xs = ext_fit(t, e_start, *xn);
    if (*xs < 0) return -1;
    int64_t dur = EXT_WRITE_CYCLES + ww;
    if (*xs == t->last_ext_read_end + 1) {
        /* SPRU031 9 (timing_place): a write right after a read takes three cycles */
        *xextra = 1;
        dur = EXT_WRITE_AFTER_READ_CYCLES + ww;
    }
    *end = *xs + dur - (t->s.posted_write_tail ? 2 : 1);
    return ww;
}

/* The external data access's slots taken (and the read's end kept for a write after it). */
static inline __attribute__((always_inline)) void ext_commit(
        Timing *t, int64_t xs, int xn, int xextra, int is_read, int64_t x_end) {
    ext_take(t, xs, xn);
    if (xextra) {
        tl_add(&t->busy[RES_EXT], xs + xn);
        if (xs + xn > t->ext_hw) t->ext_hw = xs + xn;
    }
    if (is_read) t->last_ext_read_end = x_end;
}

/* The stages set, the instruction retired, its cycles split into causes (the register stall
 * first, then the wait states, the rest memory) and added to the totals: its cycles. */
static inline __attribute__((always_inline)) int64_t place_finish(
        Timing *t, int base, int flush, int writes, int64_t d_start, int64_t r_start,
        int64_t e_start, int64_t ee, int64_t reg_stall, int64_t waits) {
    t->last_reg_stall = reg_stall;
    int64_t cycles = ee - t->ee;
    t->d_prev = d_start; t->r_prev = r_start; t->e_prev = e_start; t->ee = ee;
    t->steady = 0;
    BaseSplit bs = timing_retire(t, ee, flush, writes, base);
    int64_t *lc = t->last_causes;
    int64_t extra = cycles - base;
    int64_t rg = reg_stall < extra ? reg_stall : extra;
    int64_t rest = extra - rg;
    int64_t wt = waits < rest ? waits : rest;
    int64_t mem = rest - wt;
    lc[C_BASE] = bs.b; lc[C_BRANCH] = bs.br; lc[C_REGISTER] = rg; lc[C_DMA] = 0; lc[C_WAIT] = wt;
    lc[C_MEMORY] = mem;
    t->totals[C_BASE] += bs.b; t->totals[C_BRANCH] += bs.br; t->totals[C_REGISTER] += rg;
    t->totals[C_WAIT] += wt; t->totals[C_MEMORY] += mem;
    return cycles;
}

/* timing_place_fx's rest for at most one data access `x` (NULL: none), the firmware's device
 * reads and writes and the instructions after them: the same arithmetic as its loops (which
 * handle up to three) written out for one, without the per-access arrays.  The fetch's w + 1
 * slots were found free from f0; -1 before changing anything when a shape is not covered.
 * Timing.place_one 0 turns it off (timing_place_fx's loops then do the work). */
static inline __attribute__((always_inline)) int64_t timing_place_one(
        Timing *t, int base, int flush, int uses, int writes, int w, int64_t fs, int64_t f0,
        const Access *x) {
    int64_t f_end = f0 + w;
    int64_t waits = w;
    int64_t d_start, reg_stall;
    int64_t r_start = stage_starts(t, f_end, uses, &d_start, &reg_stall);
    int64_t r_end = r_start;
    int r = RES_NONE;                  /* an internal access: its block and cycle */
    int64_t at = 0;
    int xn = 0, xextra = 0;            /* an external one: its slots from xs, +1 slot */
    int64_t xs = -1, x_end = 0;
    int64_t e_start, ee;
    if (x && x->kind == ACC_READ) {
        if (x->external) {
            int wr = ext_read_slots(t, x, r_start, &xn, &xs, &x_end);
            if (wr < 0) return -1;
            waits += wr;
            if (x_end > r_end) r_end = x_end;
        } else {
            r = block_of(x->addr);
            at = r_start;
            if (r >= 0 && tl_count(&t->busy[r], r_start) + 1 > t->capacity[r]) return -1;
        }
        e_start = r_end + 1 > t->ee + 1 ? r_end + 1 : t->ee + 1;
        ee = e_start + base - 1;
    } else {
        e_start = r_end + 1 > t->ee + 1 ? r_end + 1 : t->ee + 1;
        ee = e_start + base - 1;
        if (x) {                       /* a write */
            int64_t end;
            if (x->external) {
                int ww = ext_write_slots(t, x, e_start, &xn, &xs, &xextra, &end);
                if (ww < 0) return -1;
                waits += ww;
            } else {
                r = block_of(x->addr);
                at = e_start;
                end = e_start;
                if (r >= 0 && tl_count(&t->busy[r], e_start) + 1 > t->capacity[r]) return -1;
            }
            if (end > ee) ee = end;
        }
    }
    /* commit: what timing_place would take and set */
    if (fs - t->ee < t->min_lookback) t->min_lookback = fs - t->ee;
    t->dma_delay = 0;
    t->last_cache = 0;
    ext_take(t, f0, w + 1);
    if (r >= 0) tl_add(&t->busy[r], at);
    if (xs >= 0) ext_commit(t, xs, xn, xextra, x->kind == ACC_READ, x_end);
    return place_finish(t, base, flush, writes, d_start, r_start, e_start, ee, reg_stall, waits);
}

/* timing_place for its common shapes, the firmware's: an uncached external fetch, at most one
 * external data access (each found its slots by the same first fit as alloc_slots) and internal
 * data accesses (RAM blocks, peripheral bus) whose slots are free.  The same arithmetic as
 * timing_place, step for step; when a shape is not covered it returns -1 before changing
 * anything and timing_place does the work. */
static inline __attribute__((always_inline)) int64_t timing_place_fx(
        Timing *t, int base, int flush, int uses, int writes, const Access *acc, int nacc,
        int steady_tried) {
    if (t->cache.enabled || nacc > 4 || !acc[0].external || acc[0].kind != ACC_FETCH) return -1;
    int w = acc[0].wait < 32 ? t->wtab[acc[0].wait] : wait_states(t, acc[0].wait);
    if (w > 7) return -1;
    int64_t fs = t->d_prev > t->fetch_after ? t->d_prev : t->fetch_after;
    if (!steady_tried) {
        int64_t c = timing_steady(t, base, flush, uses, writes, w, nacc == 2 ? &acc[1] : NULL,
                                  nacc <= 2, 1);
        if (c >= 0) return c;
    }
    int64_t f0 = ext_fit(t, fs, w + 1);
    if (f0 < 0) return -1;
    if (nacc <= 2 && t->place_one) {
        int64_t c = timing_place_one(t, base, flush, uses, writes, w, fs, f0,
                                     nacc == 2 ? &acc[1] : NULL);
        if (c >= 0) t->place_one_taken++;
        return c;
    }
    int64_t f_end = f0 + w;
    int64_t waits = w;
    int64_t d_start, reg_stall;
    int64_t r_start = stage_starts(t, f_end, uses, &d_start, &reg_stall);
    /* the data accesses in timing_place's order: reads at r_start, then writes at e_start; an
     * internal one needs a free slot of its block (counting the ones before it in this
     * instruction that take the same slot); one external access may wait for its slots */
    int res[3];
    int64_t at[3];
    int xi = -1, xn = 0, xextra = 0;            /* the external access: index, slots, +1 slot */
    int64_t xs = 0, x_end = 0;
    int64_t r_end = r_start;
    for (int i = 1; i < nacc; i++) {
        const Access *x = &acc[i];
        if (x->kind != ACC_READ) continue;
        if (x->external) {             /* its slots free from r_start (first fit's first try) */
            if (xi >= 0 || ext_read_at(t, x, r_start, &xn, &xs, &x_end, &r_end, &waits) < 0)
                return -1;
            xi = i;
            res[i - 1] = RES_EXT;
            continue;
        }
        int r = block_of(x->addr);
        res[i - 1] = r;
        at[i - 1] = r_start;
        if (r < 0) continue;
        int same = 1;
        for (int j = 1; j < i; j++) same += acc[j].kind == ACC_READ && res[j - 1] == r;
        if (tl_count(&t->busy[r], r_start) + same > t->capacity[r]) return -1;
    }
    int64_t e_start = r_end + 1 > t->ee + 1 ? r_end + 1 : t->ee + 1;
    int64_t ee = e_start + base - 1;
    for (int i = 1; i < nacc; i++) {
        const Access *x = &acc[i];
        if (x->kind != ACC_WRITE) continue;
        int64_t end;
        if (x->external) {
            if (xi >= 0) return -1;
            int ww = ext_write_slots(t, x, e_start, &xn, &xs, &xextra, &end);
            if (ww < 0) return -1;
            xi = i;
            waits += ww;
            res[i - 1] = RES_EXT;
        } else {
            int r = block_of(x->addr);
            res[i - 1] = r;
            at[i - 1] = e_start;
            end = e_start;
            if (r >= 0) {
                int same = 1;
                for (int j = 1; j < i; j++)
                    same += acc[j].kind == ACC_WRITE && !acc[j].external && res[j - 1] == r;
                if (tl_count(&t->busy[r], e_start) + same > t->capacity[r]) return -1;
            }
        }
        if (end > ee) ee = end;
    }
    /* commit: what timing_place would take and set */
    if (fs - t->ee < t->min_lookback) t->min_lookback = fs - t->ee;
    t->dma_delay = 0;
    t->last_cache = 0;
    ext_take(t, f0, w + 1);
    for (int i = 1; i < nacc; i++) {
        int r = res[i - 1];
        if (r == RES_EXT) continue;
        if (r >= 0) tl_add(&t->busy[r], at[i - 1]);
    }
    if (xi >= 0) ext_commit(t, xs, xn, xextra, acc[xi].kind == ACC_READ, x_end);
    return place_finish(t, base, flush, writes, d_start, r_start, e_start, ee, reg_stall, waits);
}

/* timing_place for an instruction fetched from ideal memory (no fetch access) whose data
 * accesses are all internal (RAM blocks, peripheral bus) with their slots free: off the
 * canonical pipeline (timing_fast's case), a register stall or the instruction after one.  The
 * same arithmetic as timing_place with f_end = fs and every alloc1 taking its first cycle; -1
 * before changing anything when a slot is taken or an access is external (timing_place then). */
static inline __attribute__((always_inline)) int64_t timing_place_ix(
        Timing *t, int base, int flush, int uses, int writes, const Access *acc, int nacc) {
    if (nacc > 4) return -1;
    int64_t fs = t->d_prev > t->fetch_after ? t->d_prev : t->fetch_after;
    int64_t d_start, reg_stall;
    int64_t r_start = stage_starts(t, fs, uses, &d_start, &reg_stall);
    int64_t e_start = r_start + 1 > t->ee + 1 ? r_start + 1 : t->ee + 1;
    int res[4];
    for (int i = 0; i < nacc; i++) {
        const Access *x = &acc[i];
        if (x->external || x->kind == ACC_FETCH) return -1;
        int r = block_of(x->addr);
        res[i] = r;
        if (r < 0) continue;
        int same = 1;                 /* the ones before it of this instruction in that slot */
        for (int j = 0; j < i; j++) same += acc[j].kind == x->kind && res[j] == r;
        if (tl_count(&t->busy[r], x->kind == ACC_READ ? r_start : e_start) + same > t->capacity[r])
            return -1;
    }
    /* commit: what timing_place would take and set */
    if (fs - t->ee < t->min_lookback) t->min_lookback = fs - t->ee;
    t->dma_delay = 0;
    t->last_cache = 0;
    for (int i = 0; i < nacc; i++)
        if (res[i] >= 0) tl_add(&t->busy[res[i]], acc[i].kind == ACC_READ ? r_start : e_start);
    int64_t ee = e_start + base - 1;  /* an internal write ends at e_start <= ee */
    return place_finish(t, base, flush, writes, d_start, r_start, e_start, ee, reg_stall, 0);
}

/* `steady_tried`: the caller has just tried timing_steady with these very arguments and it
 * failed (the lean loop's inline attempt), so timing_place_fx need not try it again */
static inline int64_t timing_cost(Timing *t, const Op *op, const Access *acc, int nacc, int taken,
                                  int steady_tried) {
    int it_flush = (op->flags & OPF_FLUSH) != 0;
    int flush = it_flush && (taken || t->s.untaken_branch_flushes);
    int base = (flush || !it_flush) ? op->tbase : 1;
    timing_window(t);
    int64_t c = (nacc && acc[0].kind == ACC_FETCH)
        ? timing_place_fx(t, base, flush, op->uses, op->writes, acc, nacc, steady_tried)
        : timing_place_ix(t, base, flush, op->uses, op->writes, acc, nacc);
    if (c >= 0) return c;
    return timing_place(t, base, flush, op->uses, op->writes, acc, nacc);
}

/* timing_place for an interrupt entry's accesses (the PC pushed, the vector read: no fetch, no
 * register written), the board's case: at most two, internal ones (RAM blocks, peripheral bus)
 * whose slots are free and at most one external read whose slots are free from the read stage
 * on (where alloc_slots' first fit takes them).  The same arithmetic as timing_place with f_end = fs; -1 before changing
 * anything when a shape is not covered (an external write, a slot taken, the DMA's slots in the
 * way: timing_place then).  Machine.entry_place 0 turns it off (set_flag "entry_place";
 * tests/emulator/test_ccore_entry_place.py and test_ccore_switches.py compare). */
static inline __attribute__((always_inline)) int64_t timing_place_entry(
        Timing *t, int base, int flush, int uses, const Access *acc, int nacc) {
    if (nacc > 2) return -1;
    int64_t fs = t->d_prev > t->fetch_after ? t->d_prev : t->fetch_after;
    int64_t d_start, reg_stall;
    int64_t r_start = stage_starts(t, fs, uses, &d_start, &reg_stall);
    int64_t r_end = r_start, waits = 0;
    int res[2] = {RES_NONE, RES_NONE};
    int xi = -1, xn = 0;               /* the external read: index, slots from xs, data at x_end */
    int64_t xs = 0, x_end = 0;
    for (int i = 0; i < nacc; i++) {   /* timing_place's order: the reads at r_start */
        const Access *x = &acc[i];
        if (x->kind == ACC_FETCH) return -1;
        if (x->kind != ACC_READ) continue;
        if (x->external) {             /* its slots free from r_start (first fit's first try) */
            if (xi >= 0 || ext_read_at(t, x, r_start, &xn, &xs, &x_end, &r_end, &waits) < 0)
                return -1;
            xi = i;
            continue;
        }
        int r = block_of(x->addr);
        res[i] = r;
        if (r < 0) continue;
        int same = 1 + (i == 1 && acc[0].kind == ACC_READ && res[0] == r);
        if (tl_count(&t->busy[r], r_start) + same > t->capacity[r]) return -1;
    }
    int64_t e_start = r_end + 1 > t->ee + 1 ? r_end + 1 : t->ee + 1;
    for (int i = 0; i < nacc; i++) {   /* then the writes at e_start (each ends there, <= ee) */
        const Access *x = &acc[i];
        if (x->kind != ACC_WRITE) continue;
        if (x->external) return -1;
        int r = block_of(x->addr);
        res[i] = r;
        if (r < 0) continue;
        int same = 1 + (i == 1 && acc[0].kind == ACC_WRITE && !acc[0].external && res[0] == r);
        if (tl_count(&t->busy[r], e_start) + same > t->capacity[r]) return -1;
    }
    /* commit: what timing_place would take and set */
    if (fs - t->ee < t->min_lookback) t->min_lookback = fs - t->ee;
    t->dma_delay = 0;
    t->last_cache = 0;
    for (int i = 0; i < nacc; i++)
        if (res[i] >= 0) tl_add(&t->busy[res[i]], acc[i].kind == ACC_READ ? r_start : e_start);
    if (xi >= 0) ext_commit(t, xs, xn, 0, 1, x_end);
    return place_finish(t, base, flush, 0, d_start, r_start, e_start, e_start + base - 1,
                        reg_stall, waits);
}

/* interrupt entry (emulator.timing TimingModel.interrupt): a CALL-like flush; `fast`: try
 * timing_place_entry first, counting in *fast what it placed (NULL: off) */
static int64_t timing_interrupt(Timing *t, const Access *acc, int nacc, int64_t *fast) {
    int n = t->s.interrupt_entry_cycles;
    if (fast) {
        timing_window(t);
        int64_t c = timing_place_entry(t, n, n > FLUSH_REFILL, GROUP_SP, acc, nacc);
        if (c >= 0) { (*fast)++; return c; }
    }
    return timing_place(t, n, n > FLUSH_REFILL, GROUP_SP, 0, acc, nacc);
}

static int64_t timing_wake(Timing *t, const Access *acc, int nacc, int64_t *fast) {
    int64_t cyc = timing_interrupt(t, acc, nacc, fast);
    int extra = t->s.idle_wakeup_cycles;
    if (extra) {
        timing_advance(t, extra);
        t->last_causes[C_BASE] += extra;
        t->totals[C_BASE] += extra;
        cyc += extra;
    }
    return cyc;
}

/* a DMA access (rule dma.steal): info < 0 ideal memory; else wait << 1 | external */
static int64_t timing_dma_access(Timing *t, uint32_t address, int is_read, int64_t cycle,
                                 int info_ideal, int rdy, int external) {
    if (info_ideal) return cycle + 1;
    int res, dur;
    if (external) {
        res = RES_EXT;
        dur = (is_read ? EXT_READ_CYCLES : EXT_WRITE_CYCLES) + wait_states(t, rdy);
    } else {
        res = block_of(address);
        if (res < 0) return cycle + 1;
        dur = 1;
    }
    /* the DMA goes on while the CPU idles, its pipeline (which the window follows) left where it
     * stopped: the window follows the DMA's own accesses then, so that they never wrap the rings
     * onto earlier cycles (the CPU syncs to its present, at or after this cycle, before it places
     * anything again: what lies below the window then is behind every later placement) */
    timing_window_at(t, cycle > t->ee ? cycle : t->ee);
    if (cycle - t->ee < t->min_lookback) t->min_lookback = cycle - t->ee;
    int64_t s = alloc_slots(t, res, cycle, dur);
    t->dma_delay = 0;
    t->dma_used = 1;
    t->steady = 0;
    for (int64_t k = s; k < s + dur; k++) tl_add(&t->dma[res], k);
    return s + dur;
}
