/* The board's devices in C: a port of peripherals/ (the reference; each function names the Python
 * it mirrors, statement for statement, so that the same firmware sees the same device at the same
 * cycle and tests/peripherals/, tests/emulator/test_ccore_lockstep_programs.py's board run and
 * the golden files agree byte for byte):
 *   serial lines, the oversampling receiver, host ends    peripherals/serialline.py
 *   Intel 8251A                                           peripherals/usart8251.py
 *   BAUD port                                             peripherals/baud.py
 *   ADG506A multiplexer, AD1671 converter                 peripherals/adg506.py, ad1671.py
 *   status and LED ports, the open bus                    peripherals/ports.py, board.py
 *   the trace's linear interpolation                      traces/format.py Trace.sampler
 * Time: CPU cycles on the scheduler, integer ticks of the board's time base on the serial side
 * (peripherals/timebase.py).  Violations are reports (codes and numbers); their messages are
 * written by the Python device modules (peripherals/cboard.py formats them with those functions).
 * Two fast paths give the same answers in fewer steps, each with a switch (board_set_flag) and a
 * both-ways board test (tests/emulator/test_ccore_switches.py): line_walk (a line without a
 * break: the receiver walks the data waveform alone) and host_check (a host end's receiver queues
 * no event for a character; host_catch_up runs its start-bit check and its finish when due).
 */
#include "core.h"
#include <math.h>
#include <stdlib.h>

/* codes and numbers shared with Python: gen_devices.h (peripherals/cgen.py) */
#include "gen_devices.h"

/* every report of a device carries its device's name index in c */

enum { EV_RX_CHECK = EV_DEVICE_BASE, EV_RX_FINISH, EV_RX_MARK, EV_US_TRANSFER, EV_US_SENT,
       EV_HOST_SEND, EV_ADC_DONE };

#define MAXDEV 16

/* the levels are bits in a word here (frame_shape, line_levels_at) */
_Static_assert(MARK == 1 && SPACE == 0, "serialline.py's MARK and SPACE are 1 and 0");

/* ---- step functions (serialline.py _step / _at) ------------------------------------------ */
/* the steps are t[0 .. n - 1], v[0 .. n - 1]; the allocations start off entries before t and v
 * (pruning moves t and v forward instead of the steps back), cap entries from t and v on */
typedef struct { int64_t *t; uint8_t *v; int n, cap, off; } Steps;

/* room for `need` steps from t on: the pruned entries are taken back first, then it grows */
static __attribute__((noinline)) void steps_reserve(Steps *s, int need) {
    if (s->off) {
        int64_t *t0 = s->t - s->off; uint8_t *v0 = s->v - s->off;
        memmove(t0, s->t, (size_t)s->n * sizeof(int64_t));
        memmove(v0, s->v, (size_t)s->n);
        s->t = t0; s->v = v0; s->cap += s->off; s->off = 0;
        if (need <= s->cap) return;
    }
    int cap = s->cap > 64 ? s->cap : 64;         /* a few characters' steps between compactions */
    while (cap < need) cap *= 2;
    s->t = realloc(s->t, (size_t)cap * sizeof(int64_t));
    s->v = realloc(s->v, (size_t)cap);
    s->cap = cap;
}

static void steps_free(Steps *s) {
    free(s->t - s->off); free(s->v - s->off);
    s->t = NULL; s->v = NULL; s->n = s->cap = s->off = 0;
}

static void steps_push(Steps *s, int64_t t, uint8_t v) {
    if (s->n == s->cap) steps_reserve(s, s->n + 1);
    s->t[s->n] = t; s->v[s->n] = v; s->n++;
}

static void steps_step(Steps *s, int64_t t, uint8_t level) {
    if (s->n && s->t[s->n - 1] == t) s->n--;
    if (!s->n || s->v[s->n - 1] != level) steps_push(s, t, level);
}

/* Python's bisect over a waveform's (strictly increasing) step times.  The receivers prune the
 * history to the step at their horizon, so most waveforms hold a handful of steps: up to
 * STEPS_SCAN of them a scan gives the same index in fewer instructions (bisect_right is asked
 * about times near the horizon, the first steps; bisect_left about the end, where a character or
 * a break is planned) */
#define STEPS_SCAN 16

static inline int bisect_right(const Steps *s, int64_t t) {
    int n = s->n;
    if (n <= STEPS_SCAN) {
        int i = 0;
        while (i < n && s->t[i] <= t) i++;
        return i;
    }
    int lo = 0, hi = n;
    while (lo < hi) { int mid = (lo + hi) / 2; if (t < s->t[mid]) hi = mid; else lo = mid + 1; }
    return lo;
}

static inline int bisect_left(const Steps *s, int64_t t) {
    int n = s->n;
    if (n <= STEPS_SCAN) {
        while (n > 0 && s->t[n - 1] >= t) n--;
        return n;
    }
    int lo = 0, hi = n;
    while (lo < hi) { int mid = (lo + hi) / 2; if (s->t[mid] < t) lo = mid + 1; else hi = mid; }
    return lo;
}

static inline uint8_t steps_at(const Steps *s, int64_t t) {
    int i = bisect_right(s, t) - 1;
    return s->v[i < 0 ? 0 : i];
}

/* drops the steps before the last one at or before t; returns bisect_right(s, t) of what is
 * left (1 when anything was dropped: the step kept is the one at or before t) */
static inline __attribute__((always_inline)) int steps_prune(Steps *s, int64_t t) {
    int br = bisect_right(s, t), i = br - 1;
    if (i > 0) {
        s->t += i; s->v += i; s->off += i; s->cap -= i; s->n -= i;
        return 1;
    }
    return br;
}

/* ---- the board's state ------------------------------------------------------------------- */
typedef struct {
    Steps d, b;                 /* the data waveform and the break override */
    int listeners[4], nl;       /* receivers told after a change */
    int before[4], nb;          /* host ends that catch up before a change */
    int has_horizon; int64_t horizon;
} Line;

typedef struct {
    int line, queue;            /* queue: 0 the board's scheduler, h + 1 host end h's own */
    int owner_usart, owner_host;   /* the one that gets the characters (-1 the other) */
    int enabled;
    int64_t period, origin; int factor, data_bits, parity, validate;
    int64_t ev, ev_mark;
    int waiting; int64_t waiting_from;
    int in_break; int64_t break_from;
    int64_t sample0, sample_step; int nsamples;   /* the samples (AsyncReceiver._samples):
                                                     sample0 + k sample_step, k < nsamples */
    int frame_bits, frame_parity;
    int merged; int64_t check_cycle, finish_cycle;
                                /* a host end's receiver (host_check): 1 its start-bit check is
                                   due at check_cycle, then its finish at finish_cycle, 2 the
                                   finish alone is due; host_catch_up runs them (no event) */
} Receiver;

typedef struct {
    int64_t *ticks, *cycles; uint8_t *bytes; int n, next, cap;
    int64_t busy_until;
    int64_t ev;
    int line;
    int64_t cell, stop;
    int data_bits, parity;
    int64_t nsent;
} HostTx;

typedef struct { int64_t stop; uint8_t value, fe, pe; } RxChar;

typedef struct {
    Sched q;                    /* the lazy receiver's own queue (serialline.py HostEnd) */
    int receiver;
    int line;                   /* the line it decodes */
    RxChar *rx; int64_t nrx, caprx;   /* character k (0 .. nrx - 1) is rx[k - rx_base] */
    int64_t rx_read;            /* Python has read characters 0 .. rx_read - 1 */
    int64_t rx_base;            /* the ones before rx_base are freed (Python holds them) */
    int tx;                     /* HostTx index */
    int closed;
} Host;

enum { EXPECT_MODE, EXPECT_SYNC1, EXPECT_SYNC2, EXPECT_COMMAND };

typedef struct {
    int name;
    uint32_t data_addr, control_addr;
    int baud;
    int tx_line, rx_line, receiver, host;
    uint32_t fill;
    int64_t recovery;           /* ticks */
    int cts_asserted, dsr_asserted, internal_reset_full;
    int64_t txc_a[3], txc_b[3]; /* the TxC limits at x1, x16, x64 as exact ratios a / b */
    int64_t last_write; int has_last_write;
    int64_t txc_reported_div, txc_reported_factor, txc_checked_div, txc_checked_factor;
    int sync_reported;
    int64_t tx_events[16]; int ntx_events;
    int expect, sync_mode, sync_count, factor, data_bits, parity;
    int stop_code;              /* 1, 3 (1.5) or 2 */
    uint32_t cmd;
    int has_holding; uint32_t holding;
    int has_plan; int64_t plan_start, plan_end, plan_ev_transfer, plan_ev_end;
    int64_t tx_busy_until;
    uint32_t rx_buf, st;
    int prev_all_space;
    int pins_valid; uint32_t pins;   /* the levels last put on the lines (us_levels bits) */
    int line_ids[4];            /* board lines of txrdy, rxrdy, txempty, syndet */
} Usart;

typedef struct {
    int name; uint32_t fill;
    int64_t osc; int64_t osc_ticks;
    uint32_t latch;
    int64_t origin_ticks, period_ticks;
    int clients[4], nclients;
} Baud;

typedef struct {                /* traces/format.py Trace.sampler over one column */
    const double *t, *x; int64_t n; int64_t i;
} Sampler;

typedef struct {
    int kind;                   /* 0 not connected, 1 sensor (column index), 2 fixed volts */
    int column; double volts; double r_source;
} MuxInput;

typedef struct {
    int name; uint32_t fill;
    double t_transition, r_on, c_load;
    MuxInput inputs[16];
    int input_no, enabled;
    double t_switch, v_hold, step_v;
} Mux;

typedef struct {
    int name; uint32_t fill;
    uint32_t data_addr, start_addr;
    int mux;
    double lsb, bottom, under_at, over_at; int twos;
    int64_t conv_cycles;
    int busy, dav, otr; uint32_t word;
    uint32_t pend_word; int pend_otr;
    int64_t ev;
    int dav_line_valid, dav_line; int line_id;
    int logging;
    struct AdcLog { int64_t cycle; double volts; uint16_t word; uint8_t input, otr; } *log;
    int64_t nlog, caplog;
    int64_t log_read;           /* Python has read log[0 .. log_read) */
} Adc;


typedef struct {
    int name; uint32_t fill;
    int bits[32], sig[32], dev[32], nbits;
    /* the read's plan (status_plan, at the first read): the devices the bits come from, each
     * read once as a word of its levels (an 8251A's us_levels, an AD1671's adc_levels), and
     * for each device the port's bits that show its level j (put[device][j]) */
    int planned, nsrc, src_dev[32], src_adc[32]; uint32_t put[32][4];
} StatusPort;

typedef struct {
    int name; uint32_t fill, mask, value;
    int64_t (*log)[2]; int64_t nlog, caplog;
    int64_t log_read;           /* Python has read log[0 .. log_read) */
} LedPort;


typedef struct { int kind, index; } DevReg;

typedef struct {
    int64_t tpc, ticks_per_s;   /* the time base */
    double clock_hz;
    Line lines[2 * MAXDEV]; int nlines;
    Receiver rx[2 * MAXDEV]; int nrx;
    HostTx htx[MAXDEV]; int nhtx;
    Host hosts[MAXDEV]; int nhosts;
    Usart us[MAXDEV]; int nus;
    Baud baud[MAXDEV]; int nbaud;
    Mux mux[MAXDEV]; int nmux;
    Adc adc[MAXDEV]; int nadc;
    StatusPort status[MAXDEV]; int nstatus;
    LedPort led[MAXDEV]; int nled;
    DevReg regs[64]; int nregs;
    int open_name; uint32_t open_fill;
    /* board lines (BoardContext.lines / line_pins), in the order they were first set */
    int nblines; uint8_t blevel[64]; uint8_t bset[64]; int bpins[64][4]; int nbpins[64];
    int border[64]; int nborder;
    int attached;               /* BoardContext.cpu is set: set_line drives the pins */
    /* the trace */
    Sampler samplers[16]; int nsamplers;
    double trace_t0, trace_t1; int first_sample, has_trace; double no_trace_volts;
    double unconnected_volts;
    /* the trace's arrays, owned by Python (buffers kept alive there) */
    /* the signals' record for waveforms (frontend/vcd.py) while probing: board lines, chip
     * selects, multiplexer settings, conversions; the serial lines keep their whole history */
    int probing;
    struct Probe { int64_t tick; int32_t sig, value; } *probe; int64_t nprobe, capprobe;
    /* the switch of the receivers' walks on a line without a break (rx_hunt, line_levels_at:
     * the data waveform alone, an index walking forward; line_levels_at: each step sets the
     * samples from the first one at or after it) and how often they were taken: on (1,
     * the default) or off (set_flag "line_walk": the tests' comparison with the general searches) */
    int line_walk; int64_t line_walk_taken;
    /* the switch of the host ends' characters without events (host_check): on (1, the default)
     * or off (set_flag "host_check": the tests' comparison with a check event and a finish event) */
    int host_check; int64_t host_check_taken;
} Board;

/* Probe.sig >> 16 is a PK_* kind (gen_devices.h, from peripherals/cboard.py) */

static void probe(Machine *m, int kind, int index, int value) {
    Board *b = (Board *)m->board;
    if (b->nprobe == b->capprobe) {
        int64_t cap = b->capprobe ? 2 * b->capprobe : 4096;
        struct Probe *p = realloc(b->probe, (size_t)cap * sizeof *p);
        if (!p) return;                         /* out of memory: the record stops growing */
        b->probe = p; b->capprobe = cap;
    }
    struct Probe *e = &b->probe[b->nprobe++];
    e->tick = m->s.now * b->tpc; e->sig = kind << 16 | index; e->value = value;
}

#define B ((Board *)m->board)

static int64_t q_at(Machine *m, int queue, int64_t cycle, int kind, int32_t a, int64_t b) {
    if (queue == 0) return m_sched_at(m, cycle, kind, a, b);
    return sched_at(&B->hosts[queue - 1].q, cycle, kind, a, b, NULL);
}

static void q_cancel(Machine *m, int queue, int64_t h) {
    if (queue == 0) sched_cancel(&m->s, h);
    else sched_cancel(&B->hosts[queue - 1].q, h);
}

/* a / b correctly rounded to the nearest double, ties to even: what Python's int / int gives
 * (peripherals/timebase.py TimeBase.seconds), for 0 <= a < 2^63, 0 < b < 2^63 */
static double exact_ratio(int64_t a, int64_t b) {
    if (a <= 0) return 0.0;
    int la = 64 - __builtin_clzll((uint64_t)a), lb = 64 - __builtin_clzll((uint64_t)b);
    int k = 55 + lb - la;                 /* the quotient gets 55 or 56 bits */
    unsigned __int128 num = (unsigned __int128)(uint64_t)a;
    unsigned __int128 den = (unsigned __int128)(uint64_t)b;
    if (k >= 0) num <<= k; else den <<= -k;
    unsigned __int128 q = num / den, r = num - q * den;
    uint64_t qh = (uint64_t)(q >> 64), ql = (uint64_t)q;        /* q > 0: its bit length */
    int lq = qh ? 128 - __builtin_clzll(qh) : 64 - __builtin_clzll(ql);
    int extra = lq - 53;
    uint64_t mant = (uint64_t)(q >> extra);
    uint64_t rem = (uint64_t)(q & ((((unsigned __int128)1) << extra) - 1));
    uint64_t half = (uint64_t)1 << (extra - 1);
    if (rem > half || (rem == half && (r != 0 || (mant & 1)))) mant++;
    return ldexp((double)mant, extra - k);
}

static inline int64_t ceil_div(int64_t a, int64_t b) {
    return a >= 0 ? (a + b - 1) / b : -((-a) / b);
}

static void dev_report(Machine *m, int kind, int name, int64_t a, int64_t b, double x, double y,
                       double z) {
    report_full(m, kind, a, b, name, x, y, z);
}

static void xf_probe(Machine *m) {
    if (B->probing) probe(m, PK_IOF, 0, (int32_t)(m->r[24] & 0xFFFFFFFF));
}

/* ---- board lines (peripherals/board.py BoardContext.set_line) -------------------------------- */
static void cpu_set_pin(Machine *m, int n, int level);

static void set_line(Machine *m, int id, int level) {
    Board *b = B;
    level = level != 0;
    if (b->probing && (!b->bset[id] || b->blevel[id] != level)) probe(m, PK_LINE, id, level);
    if (!b->bset[id]) { b->bset[id] = 1; b->border[b->nborder++] = id; }
    b->blevel[id] = (uint8_t)level;
    if (!b->attached) return;
    for (int k = 0; k < b->nbpins[id]; k++) cpu_set_pin(m, b->bpins[id][k], level ? 0 : 1);
}

/* ---- serial lines (serialline.py SerialLine) ---------------------------------------------- */
static void host_catch_up(Machine *m, int h);
static void rx_line_changed(Machine *m, int r);

static uint8_t line_level_at(const Line *l, int64_t t) {
    if (l->b.n == 1 ? l->b.v[0] : steps_at(&l->b, t)) return SPACE;
    return steps_at(&l->d, t);
}

/* line_level_at at the n times first + k step (2 <= n <= 16: a receiver's samples), as bits:
 * bit k is the level at the time k.  One bisection per waveform, then a walk (the index of the
 * last step at or before t only moves forward as t grows) */
static inline int steps_walk(const Steps *s, int i, int64_t t) {
    while (i < s->n && s->t[i] <= t) i++;
    return i;
}

static uint32_t line_levels_at(Board *b, const Line *l, int64_t first, int64_t step, int n) {
    const Steps *bt = &l->b, *d = &l->d;
    uint32_t w = 0;
    if (bt->n == 1 && b->line_walk) {            /* the break override is one level throughout */
        b->line_walk_taken++;
        if (bt->v[0]) return 0;                  /* SPACE at every time */
        /* the level at the first time, then each later step up to the last one sets the
         * times from the first one at or after it: k = ceil((t - first) / step) */
        int64_t last = first + (n - 1) * step;
        int i = bisect_right(d, first), nd = d->n;
        uint32_t all = (1u << n) - 1;
        w = d->v[i - 1 < 0 ? 0 : i - 1] ? all : 0;
        for (; i < nd && d->t[i] <= last; i++) {
            uint32_t from = all & ~((1u << ((d->t[i] - first + step - 1) / step)) - 1);
            w = d->v[i] ? w | from : w & ~from;
        }
        return w;
    }
    int j = bisect_right(bt, first);
    int i = bisect_right(d, first);
    for (int k = 0; k < n; k++) {
        int64_t t = first + k * step;
        j = steps_walk(bt, j, t);
        if (bt->v[j - 1 < 0 ? 0 : j - 1]) continue;          /* SPACE */
        i = steps_walk(d, i, t);
        w |= (uint32_t)d->v[i - 1 < 0 ? 0 : i - 1] << k;
    }
    return w;
}

/* earliest time >= t_from at which the line is at `want`; 0 when it never is */
static int line_find_at(const Line *l, int64_t t_from, int want, int64_t *out) {
    const Steps *bt = &l->b, *ts = &l->d;
    int j = bisect_right(bt, t_from);
    if (j == bt->n) {
        if (j ? bt->v[j - 1] : bt->v[0]) {
            if (want == SPACE) { *out = t_from; return 1; }
            return 0;
        }
        int i = bisect_right(ts, t_from);
        if ((i ? ts->v[i - 1] : ts->v[0]) == want) { *out = t_from; return 1; }
        if (i < ts->n) { *out = ts->t[i]; return 1; }
        return 0;
    }
    /* t_from, then the later steps of both waveforms, in order */
    if (line_level_at(l, t_from) == want) { *out = t_from; return 1; }
    int i = bisect_right(ts, t_from);
    while (i < ts->n || j < bt->n) {
        int64_t t;
        if (j >= bt->n || (i < ts->n && ts->t[i] <= bt->t[j])) t = ts->t[i++];
        else t = bt->t[j++];
        if (line_level_at(l, t) == want) { *out = t; return 1; }
    }
    return 0;
}

static void line_changed(Machine *m, int li) {
    /* the listeners are the line's receivers, fixed when the board is built (new_receiver) */
    const Line *l = &B->lines[li];
    for (int k = 0; k < l->nl; k++) rx_line_changed(m, l->listeners[k]);
}

static void line_before(Machine *m, int li) {
    Line *l = &B->lines[li];
    for (int k = 0; k < l->nb; k++) host_catch_up(m, l->before[k]);
}

/* returns bisect_right(data waveform, t) after the pruning */
static inline __attribute__((always_inline)) int line_prune(Line *l, int64_t t) {
    int i = steps_prune(&l->d, t);
    if (l->b.n > 1) steps_prune(&l->b, t);      /* one step: nothing before it to drop */
    return i;
}

static inline __attribute__((always_inline)) void line_planned(Machine *m, int li, int64_t t0) {
    Line *l = &B->lines[li];
    if (l->d.n > LINE_HISTORY_STEPS && !B->probing)      /* probing: Python takes it */
        line_prune(l, l->has_horizon ? l->horizon : t0);
    line_changed(m, li);
}

static int64_t line_release_at(Machine *m, int li, int64_t t0) {
    line_before(m, li);
    Line *l = &B->lines[li];
    l->d.n = bisect_left(&l->d, t0);
    steps_step(&l->d, t0, MARK);
    line_planned(m, li, t0);
    return t0;
}

/* serialline.py frame_shape: the level changes of one character, as bits: bit k of w is the
 * level of cell k (start SPACE, the data bits LSB first, the parity bit, the stop MARK), bit k of
 * ch says cell k's level differs from cell k - 1's (cell 0, the start bit, is changes[0]); n is
 * the cells before the stop bits */
typedef struct { uint32_t w, ch; int n; } Shape;

static int parity_bit(uint32_t value, int bits, int parity) {   /* PARITY_ODD or PARITY_EVEN */
    int ones = __builtin_popcount(value & ((1u << bits) - 1));
    return parity == PARITY_EVEN ? (ones & 1) : 1 - (ones & 1);
}

static inline void frame_shape(uint32_t value, int bits, int parity, Shape *s) {
    int nl = bits + 2 + (parity != 0);
    uint32_t w = (value & ((1u << bits) - 1)) << 1;
    if (parity) w |= (uint32_t)parity_bit(value, bits, parity) << (bits + 1);
    w |= 1u << (nl - 1);                         /* MARK == 1, SPACE == 0 (gen_devices.h) */
    s->w = w;
    s->ch = (w ^ (w << 1)) & ((1u << nl) - 2u);
    s->n = nl - 1;
}

static int64_t line_drive_frame_at(Machine *m, int li, int64_t t0, const Shape *sh, int64_t cell,
                                   int64_t stop) {
    line_before(m, li);
    Line *l = &B->lines[li];
    Steps *d = &l->d;
    int n = bisect_left(d, t0);
    d->n = n;
    int need = n + 2 + sh->n;                    /* the start bit and at most sh->n + 1 changes */
    if (need > d->cap) steps_reserve(d, need);
    int64_t *ts = d->t; uint8_t *vs = d->v;
    if (!n || vs[n - 1] != SPACE) { ts[n] = t0; vs[n] = SPACE; n++; }   /* the start bit */
    uint32_t ch = sh->ch, w = sh->w;
    while (ch) {
        int k = __builtin_ctz(ch);
        ts[n] = t0 + k * cell; vs[n] = (uint8_t)((w >> k) & 1); n++;
        ch &= ch - 1;
    }
    d->n = n;
    line_planned(m, li, t0);
    return t0 + sh->n * cell + stop;
}

static void line_set_break_at(Machine *m, int li, int64_t t, int on) {
    line_before(m, li);
    Line *l = &B->lines[li];
    l->b.n = bisect_left(&l->b, t);
    steps_step(&l->b, t, (uint8_t)(on != 0));
    line_changed(m, li);
}

static int64_t stop_length(int64_t cell, int stop_code) {   /* 1 -> 1, 2 -> 2, 3 -> 1.5 cells */
    if (stop_code == 1) return cell;
    if (stop_code == 2) return 2 * cell;
    return cell / 2 * 3;
}

/* ---- the oversampling receiver (serialline.py AsyncReceiver) ------------------------------- */
static void usart_on_rx_char(Machine *m, int u, uint32_t value, int pe, int fe, int all_space);
static void usart_on_rx_mark(Machine *m, int u);
static void host_on_char(Machine *m, int h, int64_t stop, uint32_t value, int pe, int fe);

static inline int64_t rx_cycle(Machine *m, int64_t t) { return ceil_div(t, B->tpc); }

static void rx_hunt(Machine *m, int r, int64_t t_from) {
    Receiver *x = &B->rx[r];
    Line *l = &B->lines[x->line];
    x->waiting = 0;
    l->has_horizon = 1; l->horizon = t_from;
    int i0 = B->probing ? -1 : line_prune(l, t_from);  /* probing: Python takes the history */
    int64_t t = t_from, t_det;
    if (l->b.n == 1 && !l->b.v[0] && B->line_walk) {
        B->line_walk_taken++;
        /* no break on the line: line_find_at and line_level_at on the data waveform alone, its
         * index walking forward with t (the waveform alternates, so the step after a MARK is a
         * SPACE) */
        const Steps *d = &l->d;
        int i = i0 >= 0 ? i0 : bisect_right(d, t);       /* t == t_from */
        for (;;) {
            int64_t t_space;
            if (d->v[i ? i - 1 : 0] == SPACE) t_space = t;
            else if (i < d->n) t_space = d->t[i];
            else { x->waiting = 1; x->waiting_from = t; return; }
            t_det = x->origin + ceil_div(t_space - x->origin, x->period) * x->period;
            i = steps_walk(d, i, t_det);
            if (d->v[i ? i - 1 : 0] == SPACE) break;
            t = t_det;
        }
    } else {
        for (;;) {
            int64_t t_space;
            if (!line_find_at(l, t, SPACE, &t_space)) { x->waiting = 1; x->waiting_from = t; return; }
            t_det = x->origin + ceil_div(t_space - x->origin, x->period) * x->period;
            if (line_level_at(l, t_det) == SPACE) break;
            t = t_det;
        }
    }
    int64_t first = t_det + (x->factor > 1 ? (int64_t)(x->factor / 2) * x->period : 0);
    int64_t step = (int64_t)x->factor * x->period;
    int n = 1 + x->data_bits + (x->parity != 0) + 1;
    x->frame_bits = x->data_bits; x->frame_parity = x->parity;
    x->nsamples = n; x->sample0 = first; x->sample_step = step;
    int64_t last = first + (n - 1) * step;
    if (x->validate && x->queue && !x->in_break && B->host_check) {
        /* a host end's receiver (its own queue, where nothing else is pending while it is not in
         * a break): no event; the check due at check_cycle, then the finish at finish_cycle,
         * run by host_catch_up before anything at or after them; the cycles as the two events
         * would have them (sched_at: not before the queue's now) */
        Sched *q = &B->hosts[x->queue - 1].q;
        int64_t cc = rx_cycle(m, first), fc = rx_cycle(m, last);
        if (cc < q->now) cc = q->now;
        if (fc < cc) fc = cc;
        x->merged = 1; x->check_cycle = cc; x->finish_cycle = fc;
        x->ev = -1;
        B->host_check_taken++;
    } else if (x->validate) {
        x->ev = q_at(m, x->queue, rx_cycle(m, first), EV_RX_CHECK, r, 0);
    } else {
        x->ev = q_at(m, x->queue, rx_cycle(m, last), EV_RX_FINISH, r, 0);
    }
}

static void rx_watch_mark(Machine *m, int r, int64_t t_from) {
    Receiver *x = &B->rx[r];
    int64_t tm;
    if (line_find_at(&B->lines[x->line], t_from, MARK, &tm))
        x->ev_mark = q_at(m, x->queue, rx_cycle(m, tm), EV_RX_MARK, r, 0);
}

static void rx_line_changed(Machine *m, int r) {
    Receiver *x = &B->rx[r];
    if (x->enabled && x->waiting) rx_hunt(m, r, x->waiting_from);
    if (x->enabled && x->in_break && x->ev_mark < 0) rx_watch_mark(m, r, x->break_from);
}

static void rx_configure(Receiver *x, int64_t period, int64_t origin, int factor, int bits,
                         int parity) {
    x->period = period; x->origin = origin; x->factor = factor; x->data_bits = bits;
    x->parity = parity; x->validate = factor > 1;
}

static void rx_enable(Machine *m, int r, int64_t t) {
    Receiver *x = &B->rx[r];
    if (x->enabled) return;
    x->enabled = 1;
    rx_hunt(m, r, t);
}

static void rx_disable(Machine *m, int r) {
    Receiver *x = &B->rx[r];
    x->enabled = 0;
    q_cancel(m, x->queue, x->ev);
    q_cancel(m, x->queue, x->ev_mark);
    x->ev = x->ev_mark = -1;
    x->merged = 0;
    x->waiting = 0;
    x->in_break = 0;
    B->lines[x->line].has_horizon = 0;
}

static void rx_mark_seen(Machine *m, int r) {
    Receiver *x = &B->rx[r];
    x->ev_mark = -1;
    x->in_break = 0;
    if (x->owner_usart >= 0) usart_on_rx_mark(m, x->owner_usart);
}

static void rx_check_start(Machine *m, int r) {
    Receiver *x = &B->rx[r];
    int64_t s0 = x->sample0;
    if (line_level_at(&B->lines[x->line], s0) != SPACE) { x->ev = -1; rx_hunt(m, r, s0); return; }
    x->ev = q_at(m, x->queue, rx_cycle(m, s0 + (x->nsamples - 1) * x->sample_step), EV_RX_FINISH,
                 r, 0);
}

static void rx_finish(Machine *m, int r) {
    Receiver *x = &B->rx[r];
    x->ev = -1;
    const Line *l = &B->lines[x->line];
    int n = x->nsamples;
    uint32_t lv = line_levels_at(B, l, x->sample0, x->sample_step, n);   /* bit k: sample k's */
    int bits = x->frame_bits, parity = x->frame_parity;
    uint32_t value = (lv >> 1) & ((1u << bits) - 1);
    int pe = 0;
    if (parity) pe = (int)((lv >> (1 + bits)) & 1) != parity_bit(value, bits, parity);
    int64_t stop = x->sample0 + (n - 1) * x->sample_step;
    int all_space = lv == 0;                     /* SPACE == 0 */
    int fe = !((lv >> (n - 1)) & 1);
    if (all_space && !x->in_break) {
        x->in_break = 1;
        x->break_from = stop;
        rx_watch_mark(m, r, stop);
    }
    if (x->owner_usart >= 0) usart_on_rx_char(m, x->owner_usart, value, pe, fe, all_space);
    else host_on_char(m, x->owner_host, stop, value, pe, fe);
    x = &B->rx[r];
    if (x->enabled) rx_hunt(m, r, stop);
}

/* ---- host ends (serialline.py HostTransmitter, HostEnd) ----------------------------------- */
static void htx_plan(Machine *m, int k) {
    HostTx *h = &B->htx[k];
    sched_cancel(&m->s, h->ev);
    h->ev = -1;
    if (h->next >= h->n) return;
    int64_t cycle = h->cycles[h->next];
    if (h->busy_until >= h->ticks[h->next]) cycle = h->busy_until / B->tpc;
    h->ev = m_sched_at(m, cycle, EV_HOST_SEND, k, 0);
}

static void htx_send(Machine *m, int k) {
    HostTx *h = &B->htx[k];
    h->ev = -1;
    int64_t ticks = h->ticks[h->next];
    uint32_t b = h->bytes[h->next];
    h->next++;
    int64_t t0 = ticks;
    if (h->busy_until > t0) t0 = h->busy_until;
    if (m->s.now * B->tpc > t0) t0 = m->s.now * B->tpc;
    Shape sh;
    frame_shape(b, h->data_bits, h->parity, &sh);
    int64_t end = line_drive_frame_at(m, h->line, t0, &sh, h->cell, h->stop);
    h = &B->htx[k];
    h->busy_until = end;
    h->nsent++;
    htx_plan(m, k);
}

/* a host end's pending start-bit check (rx_hunt: merged 1): rx_check_start at its cycle; the
 * finish it would schedule is due at finish_cycle already (dropped when the start was false) */
static void host_check(Machine *m, int r, Sched *q) {
    Receiver *x = &B->rx[r];
    x->merged = 2;
    q->now = x->check_cycle;
    int64_t s0 = x->sample0;
    if (line_level_at(&B->lines[x->line], s0) != SPACE) {
        x->merged = 0;
        rx_hunt(m, r, s0);
    }
}

static void host_catch_up(Machine *m, int hi) {
    Host *h = &B->hosts[hi];
    Sched *q = &h->q;
    int64_t cycle = m->s.now;
    int r = h->receiver;
    /* emulator.sched Scheduler.run_due on the host's own queue; a merged check is due before
     * the finish that follows it, and nothing is queued meanwhile */
    for (;;) {
        Receiver *x = &B->rx[r];
        if (x->merged == 1 && x->check_cycle <= cycle) {
            host_check(m, r, q);
            h = &B->hosts[hi];
            q = &h->q;
            continue;
        }
        if (x->merged == 2 && x->finish_cycle <= cycle) {
            x->merged = 0;
            q->now = x->finish_cycle;
            rx_finish(m, r);
            h = &B->hosts[hi];
            q = &h->q;
            continue;
        }
        if (!(q->nheap && q->ev[q->heap[0]].cycle <= cycle)) break;
        int32_t id = heap_pop(q);
        Event e = q->ev[id];
        ev_release(q, id);
        if (e.cancelled) continue;
        q->now = e.cycle;
        board_event(m, &e);
        h = &B->hosts[hi];
        q = &h->q;
    }
    if (cycle > q->now) q->now = cycle;
}

static void host_on_char(Machine *m, int hi, int64_t stop, uint32_t value, int pe, int fe) {
    Host *h = &B->hosts[hi];
    if (h->nrx - h->rx_base == h->caprx) {
        h->caprx = h->caprx ? h->caprx * 2 : 256;
        h->rx = realloc(h->rx, (size_t)h->caprx * sizeof(RxChar));
    }
    RxChar *c = &h->rx[h->nrx++ - h->rx_base];
    c->stop = stop; c->value = (uint8_t)value; c->fe = (uint8_t)fe; c->pe = (uint8_t)pe;
}

/* ---- the 8251A (usart8251.py Usart8251) ----------------------------------------------------- */

/* the four outputs as bits (bit i: txrdy, rxrdy, txempty, syndet, the order of line_ids) */
static inline uint32_t us_levels(const Usart *u) {
    /* txrdy: TxRDY, TxEN and CTS; rxrdy: RxRDY and RxE; txempty; syndet (the status bits'
     * places, gen_devices.h, let each be shifted into its own) */
    _Static_assert(ST_TXRDY == 1 && CMD_TXEN == 1 && ST_RXRDY == 2 && CMD_RXE == 4
                   && ST_TXEMPTY == 4 && ST_SYNDET == 64, "us_levels' shifts");
    uint32_t st = u->st, cmd = u->cmd;
    return (st & cmd & (u->cts_asserted != 0))
         | (st & (cmd >> 1) & 2)
         | (st & 4)
         | ((st >> 3) & 8);
}

static void us_update_pins(Machine *m, int k) {
    Usart *u = &B->us[k];
    uint32_t lv = us_levels(u), old = u->pins;
    int was = u->pins_valid;
    if (was && lv == old) return;
    u->pins = lv;
    u->pins_valid = 1;
    uint32_t ch = was ? lv ^ old : 0xF;
    for (int i = 0; i < 4; i++)
        if ((ch >> i) & 1) set_line(m, B->us[k].line_ids[i], (lv >> i) & 1);
}

static inline int64_t us_now(Machine *m) { return m->s.now * B->tpc; }

static void us_configure_receiver(Machine *m, int k) {
    Usart *u = &B->us[k];
    if (!u->factor) return;
    Baud *b = &B->baud[u->baud];
    rx_configure(&B->rx[u->receiver], b->period_ticks, b->origin_ticks, u->factor, u->data_bits,
                 u->parity);
}

static __attribute__((noinline)) void us_check_txc_now(Machine *m, int k, int64_t div) {
    Usart *u = &B->us[k];
    Baud *b = &B->baud[u->baud];
    u->txc_checked_div = div; u->txc_checked_factor = u->factor;
    int li = u->factor == 1 ? 0 : u->factor == 16 ? 1 : 2;
    /* baud.py txc_above: osc / N > a / b  <=>  osc b > a N, exactly */
    int above = (__int128)b->osc * u->txc_b[li] > (__int128)u->txc_a[li] * div;
    if (above && !(div == u->txc_reported_div && u->factor == u->txc_reported_factor)) {
        u->txc_reported_div = div; u->txc_reported_factor = u->factor;
        dev_report(m, RD_US_TXC, u->name, div, u->factor, 0, 0, 0);
    }
}

/* the TxC check when the divisor or the factor changed since the last one */
static inline void us_check_txc(Machine *m, int k) {
    Usart *u = &B->us[k];
    if (!u->factor) return;
    uint32_t latch = B->baud[u->baud].latch & 0xFF;
    int64_t div = latch ? latch : 256;
    if (div == u->txc_checked_div && u->factor == u->txc_checked_factor) return;
    us_check_txc_now(m, k, div);
}

static void us_plan_character(Machine *m, int k, int64_t start) {
    Usart *u = &B->us[k];
    Baud *b = &B->baud[u->baud];
    int64_t cell = u->factor * b->period_ticks;
    Shape sh;
    frame_shape(u->holding, u->data_bits, u->parity, &sh);
    int64_t end = line_drive_frame_at(m, u->tx_line, start, &sh, cell, stop_length(cell, u->stop_code));
    u = &B->us[k];
    int64_t ev_transfer = m_sched_at(m, rx_cycle(m, start), EV_US_TRANSFER, k, 0);
    int64_t ev_end = m_sched_at(m, rx_cycle(m, end), EV_US_SENT, k, end);
    /* keep the pending ones (usart8251.py _tx_events); cancel() of a fired one does nothing */
    int n = 0;
    for (int i = 0; i < u->ntx_events; i++) {
        int64_t h = u->tx_events[i];
        int32_t id = (int32_t)(h & 0xFFFFFFFF);
        if (m->s.ev[id].live && (m->s.ev[id].gen & 0x3FFFFFFFu) == (uint32_t)(h >> 32) &&
                !m->s.ev[id].cancelled)
            u->tx_events[n++] = h;
    }
    u->ntx_events = n;
    if (u->ntx_events > 14) u->ntx_events = 14;     /* never: at most two characters pend */
    u->tx_events[u->ntx_events++] = ev_transfer;
    u->tx_events[u->ntx_events++] = ev_end;
    u->has_plan = 1; u->plan_start = start; u->plan_end = end;
    u->plan_ev_transfer = ev_transfer; u->plan_ev_end = ev_end;
    u->tx_busy_until = end;
    us_check_txc(m, k);
}

static void us_try_start(Machine *m, int k) {
    Usart *u = &B->us[k];
    if (!u->has_holding || u->has_plan || !u->factor || !(u->cmd & CMD_TXEN) || !u->cts_asserted)
        return;
    Baud *b = &B->baud[u->baud];
    int64_t t = us_now(m);
    int64_t edge = b->origin_ticks + ceil_div(t - b->origin_ticks, b->period_ticks) * b->period_ticks;
    int64_t start = edge > u->tx_busy_until ? edge : u->tx_busy_until;
    us_plan_character(m, k, start);
}

static void us_reset(Machine *m, int k) {
    Usart *u = &B->us[k];
    int64_t now = us_now(m);
    for (int i = 0; i < u->ntx_events; i++) sched_cancel(&m->s, u->tx_events[i]);
    u->ntx_events = 0;
    line_set_break_at(m, u->tx_line, now, 0);
    line_release_at(m, u->tx_line, now);
    rx_disable(m, u->receiver);
    u = &B->us[k];
    u->expect = EXPECT_MODE; u->sync_mode = 0; u->factor = 0; u->data_bits = 8; u->parity = 0;
    u->stop_code = 1; u->cmd = 0; u->has_holding = 0; u->has_plan = 0;
    u->tx_busy_until = now; u->rx_buf = 0;
    u->st = ST_TXRDY | ST_TXEMPTY;
    u->prev_all_space = 0;
    us_update_pins(m, k);
}

static void us_write_mode(Machine *m, int k, uint32_t v) {
    Usart *u = &B->us[k];
    int factor_bits = v & 3;
    u->data_bits = 5 + ((v >> 2) & 3);
    u->parity = (v & 0x10) ? ((v & 0x20) ? 2 : 1) : 0;
    if (factor_bits == 0) {
        u->sync_mode = 1; u->factor = 0; u->sync_count = (v & 0x80) ? 1 : 2;
        u->expect = EXPECT_SYNC1;
        return;
    }
    u->sync_mode = 0;
    u->factor = factor_bits == 1 ? 1 : factor_bits == 2 ? 16 : 64;
    int sb = (int)(v >> 6);
    int code;
    if (sb == 0) {
        dev_report(m, RD_US_MODE_STOP, u->name, v, 0, 0, 0, 0);
        code = 1;
    } else {
        code = sb == 1 ? 1 : sb == 2 ? 3 : 2;     /* 1, 1.5, 2 stop bits */
    }
    u->stop_code = code;
    u->expect = EXPECT_COMMAND;
    us_configure_receiver(m, k);
    us_check_txc(m, k);
}

static void us_write_command(Machine *m, int k, uint32_t v) {
    Usart *u = &B->us[k];
    if (v & CMD_IR) {
        if (u->internal_reset_full) us_reset(m, k);
        else u->expect = EXPECT_MODE;
        return;
    }
    if (u->sync_mode && (v & (CMD_TXEN | CMD_RXE)) && !u->sync_reported) {
        u->sync_reported = 1;
        dev_report(m, RD_US_SYNC, u->name, 0, 0, 0, 0, 0);
    }
    uint32_t old = u->cmd;
    u->cmd = v;
    int64_t now = us_now(m);
    if (v & CMD_ER) u->st &= ~(uint32_t)(ST_PE | ST_OE | ST_FE);
    if ((v ^ old) & CMD_SBRK) line_set_break_at(m, u->tx_line, now, (v & CMD_SBRK) != 0);
    u = &B->us[k];
    if ((v ^ old) & CMD_RXE) {
        if ((v & CMD_RXE) && u->factor) {
            us_configure_receiver(m, k);
            rx_enable(m, u->receiver, now);
        } else if (!(v & CMD_RXE)) {
            rx_disable(m, u->receiver);
        }
    }
    if (v & CMD_TXEN) us_try_start(m, k);
    us_update_pins(m, k);
}

static void us_write_control(Machine *m, int k, uint32_t v) {
    Usart *u = &B->us[k];
    if (u->expect == EXPECT_MODE) us_write_mode(m, k, v);
    else if (u->expect == EXPECT_SYNC1) u->expect = u->sync_count == 2 ? EXPECT_SYNC2 : EXPECT_COMMAND;
    else if (u->expect == EXPECT_SYNC2) u->expect = EXPECT_COMMAND;
    else us_write_command(m, k, v);
}

static void us_write_data(Machine *m, int k, uint32_t v) {
    Usart *u = &B->us[k];
    if (u->has_holding) {
        dev_report(m, RD_US_DATA_WHILE_FULL, u->name, v, u->holding, 0, 0, 0);
        u->holding = v;
        if (u->has_plan) {
            sched_cancel(&m->s, u->plan_ev_transfer);
            sched_cancel(&m->s, u->plan_ev_end);
            u->has_plan = 0;
            u->tx_busy_until = u->plan_start;
            us_plan_character(m, k, u->plan_start);
        }
        return;
    }
    u->has_holding = 1; u->holding = v;
    u->st &= ~(uint32_t)ST_TXRDY;
    if (u->cmd & CMD_TXEN) u->st &= ~(uint32_t)ST_TXEMPTY;
    us_try_start(m, k);
    us_update_pins(m, k);
}

static uint32_t us_read(Machine *m, int k, int control) {
    Usart *u = &B->us[k];
    if (!control) {
        u->st &= ~(uint32_t)ST_RXRDY;
        us_update_pins(m, k);
        return u->rx_buf | u->fill;
    }
    return u->st | (u->dsr_asserted ? ST_DSR : 0) | u->fill;
}

static void us_write(Machine *m, int k, int control, uint32_t value) {
    Usart *u = &B->us[k];
    value &= 0xFF;
    int64_t now = m->s.now;
    if (u->has_last_write && u->recovery) {
        int64_t gap = (now - u->last_write) * B->tpc;
        if (gap < u->recovery) dev_report(m, RD_US_RECOVERY, u->name, gap, u->recovery, 0, 0, 0);
    }
    u->has_last_write = 1; u->last_write = now;
    if (!control) us_write_data(m, k, value);
    else us_write_control(m, k, value);
}

static void us_on_transfer(Machine *m, int k) {
    Usart *u = &B->us[k];
    u->has_holding = 0; u->has_plan = 0;
    u->st |= ST_TXRDY;
    u->st &= ~(uint32_t)ST_TXEMPTY;
    us_update_pins(m, k);
}

static void us_on_char_sent(Machine *m, int k, int64_t end) {
    Usart *u = &B->us[k];
    if (u->tx_busy_until == end && !u->has_plan) {
        u->st |= ST_TXEMPTY;
        us_update_pins(m, k);
    }
}

static void usart_on_rx_char(Machine *m, int k, uint32_t value, int pe, int fe, int all_space) {
    Usart *u = &B->us[k];
    if (u->st & ST_RXRDY) {
        u->st |= ST_OE;
        dev_report(m, RD_US_OVERRUN, u->name, value, u->rx_buf, 0, 0, 0);
    }
    u->rx_buf = value;
    u->st |= ST_RXRDY;
    if (pe) u->st |= ST_PE;
    if (fe) u->st |= ST_FE;
    if (all_space) {
        if (u->prev_all_space) u->st |= ST_SYNDET;
        u->prev_all_space = 1;
    } else {
        u->prev_all_space = 0;
    }
    us_update_pins(m, k);
}

static void usart_on_rx_mark(Machine *m, int k) {
    Usart *u = &B->us[k];
    u->prev_all_space = 0;
    if (u->st & ST_SYNDET) {
        u->st &= ~(uint32_t)ST_SYNDET;
        us_update_pins(m, k);
    }
}

/* ---- the BAUD port (baud.py BaudPort) ------------------------------------------------------ */
static void baud_write(Machine *m, int k, uint32_t value) {
    Baud *b = &B->baud[k];
    b->latch = value & 0xFF;
    b->origin_ticks = m->s.now * B->tpc;
    int64_t div = b->latch ? b->latch : 256;
    b->period_ticks = div * b->osc_ticks;
    for (int i = 0; i < b->nclients; i++) {
        int u = B->baud[k].clients[i];
        us_configure_receiver(m, u);
        us_check_txc(m, u);
    }
}

/* ---- the trace (traces/format.py Trace.sampler) --------------------------------------------- */
static double sampler_at(Sampler *s, double ts) {
    int64_t i = s->i;
    double t0 = s->t[i], t1 = s->t[i + 1];
    if (!(t0 <= ts && ts <= t1)) {
        /* the board never asks outside [t_first, t_last] (board.py clamps to the last sample) */
        if (ts > t1 && i + 2 < s->n && ts <= s->t[i + 2]) {
            i += 1;
        } else {
            /* bisect_right(t, ts) - 1.  t is strictly increasing (traces/format.py checks), so
             * forward of t[i] the bisection may start from i: a gallop to a bracket, then the
             * bisection inside it (the A/D conversions step a few samples at a time) */
            int64_t lo = 0, hi = s->n;
            if (ts >= t0) {
                int64_t step = 2;
                lo = i + 1;                      /* t[lo] <= ts (ts > t1) */
                while (lo + step < s->n && s->t[lo + step] <= ts) { lo += step; step *= 2; }
                lo += 1;                         /* the answer's bisect_right is >= lo */
                hi = lo - 1 + step < s->n ? lo - 1 + step : s->n;
            }
            while (lo < hi) { int64_t mid = (lo + hi) / 2; if (ts < s->t[mid]) hi = mid; else lo = mid + 1; }
            i = lo - 1;
            if (i >= s->n - 1) i = s->n - 2;
            if (i < 0) i = 0;
        }
        s->i = i;
        t0 = s->t[i]; t1 = s->t[i + 1];
    }
    double x0 = s->x[i];
    return x0 + (s->x[i + 1] - x0) * (ts - t0) / (t1 - t0);
}

/* peripherals/devices.py analog_source + board.py Board._sensor_volts */
static double analog(Machine *m, const Mux *x, int n) {
    const MuxInput *in = &x->inputs[n & 15];
    if (in->kind == 0) return B->unconnected_volts;
    if (in->kind == 2) return in->volts;
    if (!B->has_trace) return B->no_trace_volts;
    double t = (double)m->s.now / m->s.clock_hz;
    if (B->first_sample) t += B->trace_t0;
    return sampler_at(&B->samplers[in->column], t < B->trace_t1 ? t : B->trace_t1);
}

/* ---- ADG506A (adg506.py Adg506) --------------------------------------------------------------- */

static inline double mux_now(Machine *m) { return (double)m->s.now / m->s.clock_hz; }

static inline double mux_tau(const Mux *x, int n) {
    const MuxInput *in = &x->inputs[n];
    double r_src = in->kind ? in->r_source : 0.0;
    return (r_src + x->r_on) * x->c_load;
}

/* (value, the input voltage it read: *has_vin) */
static double mux_output(Machine *m, Mux *x, double *vin, int *has_vin) {
    *has_vin = 0;
    if (!x->enabled) return x->v_hold;
    double dt = mux_now(m) - x->t_switch - x->t_transition;
    if (dt < 0) return x->v_hold;
    double v_in = analog(m, x, x->input_no);
    double tau = mux_tau(x, x->input_no);
    *vin = v_in; *has_vin = 1;
    if (tau <= 0) return v_in;
    double q = dt / tau;
    double decay = q >= RC_UNDERFLOW ? 0.0 : exp(-q);
    return v_in + (x->v_hold - v_in) * decay;
}

static void mux_write(Machine *m, int k, uint32_t value) {
    Mux *x = &B->mux[k];
    int n = value & 0xF, en = (value & 0x10) != 0;
    if (n == x->input_no && en == x->enabled) return;
    if (B->probing) probe(m, PK_MUX, k, n | en << 4);
    double vin; int hv;
    double v_now = mux_output(m, x, &vin, &hv);
    if (en && (!x->enabled || n != x->input_no)) {
        x->t_switch = mux_now(m);
        x->v_hold = v_now;
        x->step_v = fabs(analog(m, x, n) - v_now);
    } else if (!en) {
        x->v_hold = v_now;
    }
    x->input_no = n;
    x->enabled = en;
}

/* ---- AD1671 (ad1671.py Ad1671) ---------------------------------------------------------------- */
static void adc_set_dav_line(Machine *m, int k) {
    Adc *a = &B->adc[k];
    if (!a->dav_line_valid || a->dav_line != a->dav) {
        a->dav_line_valid = 1;
        a->dav_line = a->dav;
        set_line(m, a->line_id, a->dav);
    }
}

static void adc_start(Machine *m, int k) {
    Adc *a = &B->adc[k];
    if (a->busy) { dev_report(m, RD_ADC_BUSY, a->name, 0, 0, 0, 0, 0); return; }
    double tol = a->lsb / 2;
    Mux *x = &B->mux[a->mux];
    /* adg506.py sample(tol) */
    int n = x->input_no;
    double vin; int hv;
    double v = mux_output(m, x, &vin, &hv);
    double target = !x->enabled ? v : (hv ? vin : analog(m, x, n));
    double err = v - target;
    int connected = x->inputs[n].kind != 0;
    int settled = fabs(err) <= tol;
    if (!x->enabled) dev_report(m, RD_ADC_MUX_OFF, a->name, 0, 0, 0, 0, 0);
    else if (!connected) dev_report(m, RD_ADC_NOT_CONNECTED, a->name, n, 0, 0, 0, 0);
    else if (!settled) {            /* the report's numbers (only it reads them) */
        double since = mux_now(m) - x->t_switch;
        double needed = x->t_transition;
        if (x->step_v > tol) needed += mux_tau(x, n) * log(x->step_v / tol);
        dev_report(m, RD_ADC_NOT_SETTLED, a->name, n, 0, since, err, needed);
    }
    /* ad1671.py _scalar_code (finite volts; a trace never gives others) */
    uint32_t word; int otr;
    if (isfinite(v)) {
        double q = floor((v - a->bottom) / a->lsb + 0.5);
        word = q < 0 ? 0 : q > 4095 ? 4095 : (uint32_t)q;
        if (a->twos) word ^= 0x800;
        otr = v <= a->under_at || v >= a->over_at;
    } else {
        word = v > 0 ? 4095 : 0;
        if (a->twos) word ^= 0x800;
        otr = 1;
    }
    a->pend_word = word; a->pend_otr = otr;
    if (a->logging) {
        if (a->nlog == a->caplog) {
            a->caplog = a->caplog ? a->caplog * 2 : 1024;
            a->log = realloc(a->log, (size_t)a->caplog * sizeof *a->log);
        }
        struct AdcLog *e = &a->log[a->nlog++];
        e->cycle = m->s.now; e->input = (uint8_t)n; e->volts = v; e->word = (uint16_t)word;
        e->otr = (uint8_t)otr;
    }
    a->busy = 1;
    a->dav = 0;
    if (B->probing) probe(m, PK_ADC, k, 1);
    adc_set_dav_line(m, k);
    a = &B->adc[k];
    a->ev = m_sched_at(m, m->s.now + a->conv_cycles, EV_ADC_DONE, k, 0);
}

static void adc_done(Machine *m, int k) {
    Adc *a = &B->adc[k];
    a->ev = -1;
    a->word = a->pend_word; a->otr = a->pend_otr;
    a->busy = 0;
    a->dav = 1;
    if (B->probing) probe(m, PK_ADC, k, 0);
    adc_set_dav_line(m, k);
}

static uint32_t adc_read(Machine *m, int k, int start, uint32_t addr) {
    Adc *a = &B->adc[k];
    if (start) {
        dev_report(m, RD_ADC_READ_START, a->name, addr, 0, 0, 0, 0);
        return a->fill ? 0xFFFFFFFFu : 0;
    }
    if (!a->dav) dev_report(m, RD_ADC_NOT_VALID, a->name, a->busy, a->word, 0, 0, 0);
    return a->word | a->fill;
}

/* ---- status and LED ports (ports.py), the open bus (board.py OpenBus) ------------------------ */
/* an AD1671's signals as bits: bit sig - SIG_ADC_BUSY is signal sig (busy, dav, otr) */
static inline uint32_t adc_levels(const Adc *a) {
    _Static_assert(SIG_ADC_DAV == SIG_ADC_BUSY + 1 && SIG_ADC_OTR == SIG_ADC_BUSY + 2,
                   "the converter's signals are in the order of adc_levels");
    return (uint32_t)(a->busy != 0) | (uint32_t)(a->dav != 0) << 1 | (uint32_t)(a->otr != 0) << 2;
}

static void status_plan(StatusPort *p) {
    p->nsrc = 0;
    memset(p->put, 0, sizeof p->put);
    for (int i = 0; i < p->nbits; i++) {
        int adc = p->sig[i] < SIG_US_TXRDY, s = 0;
        while (s < p->nsrc && !(p->src_dev[s] == p->dev[i] && p->src_adc[s] == adc)) s++;
        if (s == p->nsrc) { p->src_dev[s] = p->dev[i]; p->src_adc[s] = adc; p->nsrc++; }
        p->put[s][p->sig[i] - (adc ? SIG_ADC_BUSY : SIG_US_TXRDY)] |= 1u << p->bits[i];
    }
    p->planned = 1;
}

static uint32_t status_read(Machine *m, int k) {
    StatusPort *p = &B->status[k];
    if (!p->planned) status_plan(p);
    uint32_t v = 0;
    for (int s = 0; s < p->nsrc; s++) {
        uint32_t w = p->src_adc[s] ? adc_levels(&B->adc[p->src_dev[s]]) : us_levels(&B->us[p->src_dev[s]]);
        const uint32_t *put = p->put[s];
        v |= (put[0] & -(w & 1)) | (put[1] & -((w >> 1) & 1)) | (put[2] & -((w >> 2) & 1))
           | (put[3] & -((w >> 3) & 1));
    }
    return v | p->fill;
}

static void led_write(Machine *m, int k, uint32_t value) {
    LedPort *p = &B->led[k];
    uint32_t v = value & p->mask;
    if (v != p->value) {
        p->value = v;
        if (p->nlog == p->caplog) {
            p->caplog = p->caplog ? p->caplog * 2 : 256;
            p->log = realloc(p->log, (size_t)p->caplog * sizeof *p->log);
        }
        p->log[p->nlog][0] = m->s.now; p->log[p->nlog][1] = v;
        p->nlog++;
    }
}

/* ---- the CPU side's entry points ------------------------------------------------------------ */
static int board_read(Machine *m, int dev, uint32_t a, uint32_t *v) {
    DevReg *r = &B->regs[dev];
    if (B->probing) probe(m, PK_CS, dev, 1);
    switch (r->kind) {
    case DK_USART_DATA: *v = us_read(m, r->index, 0); break;
    case DK_USART_CONTROL: *v = us_read(m, r->index, 1); break;
    case DK_BAUD:
        dev_report(m, RD_BAUD_READ, B->baud[r->index].name, a, 0, 0, 0, 0);
        *v = B->baud[r->index].fill; break;
    case DK_MUX:
        dev_report(m, RD_MUX_READ, B->mux[r->index].name, a, 0, 0, 0, 0);
        *v = B->mux[r->index].fill; break;
    case DK_ADC_DATA: *v = adc_read(m, r->index, 0, a); break;
    case DK_ADC_START: *v = adc_read(m, r->index, 1, a); break;
    case DK_STATUS: *v = status_read(m, r->index); break;
    case DK_LED:
        dev_report(m, RD_LED_READ, B->led[r->index].name, a, 0, 0, 0, 0);
        *v = B->led[r->index].fill; break;
    default:
        dev_report(m, RD_OPEN_READ, B->open_name, a, 0, 0, 0, 0);
        *v = B->open_fill; break;
    }
    return 1;
}

static void board_write(Machine *m, int dev, uint32_t a, uint32_t v) {
    DevReg *r = &B->regs[dev];
    if (B->probing) probe(m, PK_CS, dev, 2);
    switch (r->kind) {
    case DK_USART_DATA: us_write(m, r->index, 0, v); break;
    case DK_USART_CONTROL: us_write(m, r->index, 1, v); break;
    case DK_BAUD: baud_write(m, r->index, v); break;
    case DK_MUX: mux_write(m, r->index, v); break;
    case DK_ADC_DATA: dev_report(m, RD_ADC_WRITE_DATA, B->adc[r->index].name, a, 0, 0, 0, 0); break;
    case DK_ADC_START: adc_start(m, r->index); break;
    case DK_STATUS: dev_report(m, RD_STATUS_WRITE, B->status[r->index].name, a, v, 0, 0, 0); break;
    case DK_LED: led_write(m, r->index, v); break;
    default: dev_report(m, RD_OPEN_WRITE, B->open_name, a, v, 0, 0, 0); break;
    }
}

static int board_peek(Machine *m, int dev, uint32_t a, uint32_t *v) {
    (void)m; (void)dev; (void)a; *v = 0;
    return 1;                       /* board devices have no peek: bus.py reads 0 */
}

static void board_event(Machine *m, Event *e) {
    switch (e->kind) {
    case EV_RX_CHECK: rx_check_start(m, e->a); break;
    case EV_RX_FINISH: rx_finish(m, e->a); break;
    case EV_RX_MARK: rx_mark_seen(m, e->a); break;
    case EV_US_TRANSFER: us_on_transfer(m, e->a); break;
    case EV_US_SENT: us_on_char_sent(m, e->a, e->b); break;
    case EV_HOST_SEND: htx_send(m, e->a); break;
    case EV_ADC_DONE: adc_done(m, e->a); break;
    default: break;
    }
}

static void board_line(Machine *m) { (void)m; }

static void board_free(Machine *m) {
    Board *b = (Board *)m->board;
    if (!b) return;
    for (int i = 0; i < b->nlines; i++) {
        steps_free(&b->lines[i].d); steps_free(&b->lines[i].b);
    }
    for (int i = 0; i < b->nhtx; i++) { free(b->htx[i].ticks); free(b->htx[i].cycles); free(b->htx[i].bytes); }
    for (int i = 0; i < b->nhosts; i++) { free(b->hosts[i].rx); sched_free(&b->hosts[i].q); }
    for (int i = 0; i < b->nadc; i++) free(b->adc[i].log);
    for (int i = 0; i < b->nled; i++) free(b->led[i].log);
    free(b->probe);
    free(b);
    m->board = NULL;
}

/* ---- construction (peripherals/cboard.py calls these in devices.py's build order) ----------- */
static int new_line(Machine *m) {
    Board *b = B;
    int li = b->nlines++;
    Line *l = &b->lines[li];
    memset(l, 0, sizeof *l);
    steps_push(&l->d, 0, MARK);
    steps_push(&l->b, 0, 0);
    return li;
}

static int new_receiver(Machine *m, int line, int queue, int owner_usart, int owner_host) {
    Board *b = B;
    int r = b->nrx++;
    Receiver *x = &b->rx[r];
    memset(x, 0, sizeof *x);
    x->line = line; x->queue = queue; x->owner_usart = owner_usart; x->owner_host = owner_host;
    x->ev = x->ev_mark = -1;
    x->period = b->ticks_per_s; x->origin = 0; x->factor = 16; x->data_bits = 8; x->parity = 0;
    x->validate = 1; x->frame_bits = 8;
    Line *l = &b->lines[line];
    l->listeners[l->nl++] = r;
    return r;
}

static int new_host(Machine *m, int rx_line, int tx_line, int64_t clock, int bits, int parity,
                    int64_t cell, int64_t stop) {
    Board *b = B;
    int hi = b->nhosts++;
    Host *h = &b->hosts[hi];
    memset(h, 0, sizeof *h);
    sched_init(&h->q, m->s.clock_hz);
    h->line = rx_line;
    h->receiver = new_receiver(m, rx_line, hi + 1, -1, hi);
    rx_configure(&B->rx[B->hosts[hi].receiver], clock, 0, 16, bits, parity);
    rx_enable(m, B->hosts[hi].receiver, m->s.now * B->tpc);
    Line *l = &B->lines[rx_line];
    l->before[l->nb++] = hi;
    int k = B->nhtx++;
    HostTx *t = &B->htx[k];
    memset(t, 0, sizeof *t);
    t->ev = -1; t->line = tx_line; t->cell = cell; t->stop = stop; t->data_bits = bits;
    t->parity = parity;
    B->hosts[hi].tx = k;
    return hi;
}

/* usart8251.py Usart8251.__init__: lines, its receiver, the host end, BAUD attach, reset */
static int board_add_usart(Machine *m, int name, uint32_t data_addr, uint32_t control_addr,
                           int baud, uint32_t fill, int64_t recovery, int cts, int dsr, int irf,
                           const int64_t txc_a[3], const int64_t txc_b[3], int64_t host_clock,
                           int host_bits, int host_parity, int64_t host_cell, int64_t host_stop,
                           const int line_ids[4]) {
    Board *b = B;
    int k = b->nus++;
    Usart *u = &b->us[k];
    memset(u, 0, sizeof *u);
    u->name = name; u->data_addr = data_addr; u->control_addr = control_addr; u->baud = baud;
    u->fill = fill; u->recovery = recovery; u->cts_asserted = cts; u->dsr_asserted = dsr;
    u->internal_reset_full = irf;
    for (int i = 0; i < 3; i++) { u->txc_a[i] = txc_a[i]; u->txc_b[i] = txc_b[i]; }
    for (int i = 0; i < 4; i++) u->line_ids[i] = line_ids[i];
    u->txc_reported_div = u->txc_checked_div = -1;
    u->tx_line = new_line(m);
    u->rx_line = new_line(m);
    B->us[k].receiver = new_receiver(m, B->us[k].rx_line, 0, k, -1);
    int hi = new_host(m, B->us[k].tx_line, B->us[k].rx_line, host_clock, host_bits, host_parity,
                      host_cell, host_stop);
    B->us[k].host = hi;
    Baud *bp = &B->baud[baud];
    bp->clients[bp->nclients++] = k;
    us_reset(m, k);
    return k;
}

static int board_add_baud(Machine *m, int name, int64_t osc, int64_t osc_ticks, uint32_t latch,
                          uint32_t fill) {
    Board *b = B;
    int k = b->nbaud++;
    Baud *p = &b->baud[k];
    memset(p, 0, sizeof *p);
    p->name = name; p->osc = osc; p->osc_ticks = osc_ticks; p->latch = latch & 0xFF; p->fill = fill;
    p->origin_ticks = 0;
    p->period_ticks = (p->latch ? p->latch : 256) * osc_ticks;
    return k;
}

static void board_apply_lines(Machine *m) {
    Board *b = B;
    b->attached = 1;
    for (int i = 0; i < b->nborder; i++) set_line(m, b->border[i], b->blevel[b->border[i]]);
}

static int board_init(Machine *m, int64_t tpc, int64_t ticks_per_s) {
    if (m->board) return -1;
    Board *b = calloc(1, sizeof(Board));
    if (!b) return -1;
    m->board = b;
    b->tpc = tpc; b->ticks_per_s = ticks_per_s; b->clock_hz = m->s.clock_hz;
    b->line_walk = 1;
    b->host_check = 1;
    return 0;
}

/* the board's switches (PyMachine.set_flag): 1 when `name` is one */
static int board_set_flag(Machine *m, const char *name, long long v) {
    if (!m->board) return 0;
    if (!strcmp(name, "line_walk")) { B->line_walk = v != 0; return 1; }
    if (!strcmp(name, "host_check")) { B->host_check = v != 0; return 1; }
    return 0;
}
