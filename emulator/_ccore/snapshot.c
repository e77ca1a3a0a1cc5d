/* The whole compiled machine as bytes and back: the CPU, its memory, the timing model, the
 * on-chip peripherals, the event queue and the board's devices, lines and host ends.
 *
 * save_state writes plain data only: every pointer of a struct copied into the bytes is cleared
 * and the arrays it points to follow it, so two machines in the same state give the same bytes
 * (the debugger's state hash is a digest of them).  load_state puts a state back into a machine
 * built the same way (the same board file, image regions and trace); its own allocations are
 * kept and resized, and the pointers into Python's buffers (the trace's columns) stay its own.
 *
 * The layout:  header | CPU | memory | timing, on-chip | scheduler | board | logs
 * The logs (reports not yet handed over, the budget meter's log, the access log, the profile,
 * the converter's and LED port's logs) come last: `save_state(False)` leaves them out, which is
 * what the state hash covers (they are outputs that Python drains at times of its own choosing).
 */

#include <stddef.h>

#define SNAP_MAGIC 0x43333153u      /* "S13C" */
#define SNAP_VERSION 1u

typedef struct { uint8_t *p; size_t n, cap; int fail; } Wr;
typedef struct { const uint8_t *p; size_t n, off; int fail; } Rd;

static void w_put(Wr *w, const void *src, size_t n) {
    if (w->fail || !n) return;
    if (w->n + n > w->cap) {
        size_t c = w->cap ? w->cap : 65536;
        while (c < w->n + n) c *= 2;
        uint8_t *q = realloc(w->p, c);
        if (!q) { w->fail = 1; return; }
        w->p = q; w->cap = c;
    }
    memcpy(w->p + w->n, src, n);
    w->n += n;
}

static void r_get(Rd *r, void *dst, size_t n) {
    if (r->fail) return;
    if (r->off + n > r->n) { r->fail = 1; return; }
    memcpy(dst, r->p + r->off, n);
    r->off += n;
}

#define W(x) w_put(w, &(x), sizeof(x))
#define R(x) r_get(r, &(x), sizeof(x))
/* the bytes of a struct from member a up to (not including) member b */
#define SPAN(type, ptr, a, b) ((uint8_t *)(ptr) + offsetof(type, a)), \
                              (offsetof(type, b) - offsetof(type, a))

/* a grown array: count elements of size sz, into *pp (reallocated to at least `room`) */
static void *r_array(Rd *r, void *old, int64_t count, size_t sz, int64_t room) {
    if (r->fail) return old;
    if (count < 0 || (uint64_t)count > (r->n - r->off) / (sz ? sz : 1)) { r->fail = 1; return old; }
    if (room < count) room = count;
    if (room < 1) room = 1;
    void *p = realloc(old, (size_t)room * sz);
    if (!p) { r->fail = 1; return old; }
    r_get(r, p, (size_t)count * sz);
    return p;
}

/* arrays of structs with padding go out field by field (the padding of a reallocated array is
 * whatever the allocator left there: equal states must give equal bytes) */
static void w_events(Wr *w, const Event *v, int64_t n) {
    for (int64_t i = 0; i < n; i++) {
        Event e; memset(&e, 0, sizeof e);
        e.cycle = v[i].cycle; e.seq = v[i].seq; e.kind = v[i].kind; e.a = v[i].a; e.b = v[i].b;
        e.cancelled = v[i].cancelled; e.live = v[i].live; e.gen = v[i].gen;
        W(e);
    }
}

static void w_rxchars(Wr *w, const RxChar *v, int64_t n) {
    for (int64_t i = 0; i < n; i++) {
        RxChar c; memset(&c, 0, sizeof c);
        c.stop = v[i].stop; c.value = v[i].value; c.fe = v[i].fe; c.pe = v[i].pe;
        W(c);
    }
}

static void w_adclog(Wr *w, const struct AdcLog *v, int64_t n) {
    for (int64_t i = 0; i < n; i++) {
        struct AdcLog c; memset(&c, 0, sizeof c);
        c.cycle = v[i].cycle; c.volts = v[i].volts; c.word = v[i].word; c.input = v[i].input;
        c.otr = v[i].otr;
        W(c);
    }
}

static void w_reports(Wr *w, const Report *v, int64_t n) {
    for (int64_t i = 0; i < n; i++) {
        Report c; memset(&c, 0, sizeof c);
        c.kind = v[i].kind; c.cycle = v[i].cycle; c.pc = v[i].pc; c.a = v[i].a; c.b = v[i].b;
        c.c = v[i].c; c.x = v[i].x; c.y = v[i].y; c.z = v[i].z;
        W(c);
    }
}

static void w_acclog(Wr *w, const AccLog *v, int64_t n) {
    for (int64_t i = 0; i < n; i++) {
        AccLog c; memset(&c, 0, sizeof c);
        c.addr = v[i].addr; c.value = v[i].value; c.kind = v[i].kind;
        W(c);
    }
}

/* an append-only array of `total` elements of which the bytes hold [from, total): the first
 * `from` were read by Python and are never read again (their room is kept, not filled) */
static void *r_array_at(Rd *r, void *old, int64_t from, int64_t total, size_t sz) {
    if (r->fail) return old;
    if (from < 0 || total < from || (uint64_t)(total - from) > (r->n - r->off) / (sz ? sz : 1)) {
        r->fail = 1;
        return old;
    }
    void *p = realloc(old, (size_t)(total > 0 ? total : 1) * sz);
    if (!p) { r->fail = 1; return old; }
    r_get(r, (uint8_t *)p + (size_t)from * sz, (size_t)(total - from) * sz);
    return p;
}

/* ---- the scheduler (its pool, free list and heap) ----------------------------------------- */
static void sched_save(Wr *w, const Sched *s) {
    Sched c = *s;
    c.ev = NULL; c.free = NULL; c.heap = NULL;
    W(c);
    w_events(w, s->ev, s->cap);
    w_put(w, s->free, (size_t)s->nfree * sizeof(int32_t));
    w_put(w, s->heap, (size_t)s->nheap * sizeof(int32_t));
}

static void sched_load(Rd *r, Sched *s) {
    Sched c;
    R(c);
    if (r->fail) return;
    Event *ev = s->ev; int32_t *fr = s->free, *heap = s->heap;
    ev = r_array(r, ev, c.cap, sizeof(Event), c.cap);
    fr = r_array(r, fr, c.nfree, sizeof(int32_t), c.cap);
    heap = r_array(r, heap, c.nheap, sizeof(int32_t), c.heapcap);
    double hz = s->clock_hz;
    *s = c;
    s->ev = ev; s->free = fr; s->heap = heap; s->clock_hz = hz;
    if (c.nfree > c.cap || c.nheap > c.heapcap) { r->fail = 1; return; }
    s->top = s->nheap ? s->ev[s->heap[0]].cycle : NEVER;
    sched_top(s);               /* a state saved before the top was kept pending (sched.c) */
}

/* ---- the canonical form (the state hash): what the queue will do, not how it is stored ------
 * Two machines in the same state may hold their events in other slots with other sequence
 * numbers (a debugger's steps schedule and cancel in another order than one long run): the hash
 * form writes the pending events in the order they will fire (cycle, then sequence) without
 * slots, sequence numbers or cancelled entries, and every handle a device keeps as the rank of
 * its event in that order (-1: none, or one that fired or was cancelled).  The run loop's limit
 * and the breakpoint being stepped over are left out too. */
typedef struct { const Sched *s; int32_t *rank; int32_t n; } Canon;

static const Sched *canon_sort_s;
static int canon_cmp(const void *x, const void *y) {
    const Event *a = &canon_sort_s->ev[*(const int32_t *)x], *b = &canon_sort_s->ev[*(const int32_t *)y];
    if (a->cycle != b->cycle) return a->cycle < b->cycle ? -1 : 1;
    return a->seq < b->seq ? -1 : a->seq > b->seq;
}

static int32_t *canon_order(const Sched *s, int32_t *count) {
    int32_t *ids = malloc(((size_t)s->nheap + 1) * sizeof(int32_t));
    int32_t n = 0;
    if (!ids) { *count = 0; return NULL; }
    for (int32_t i = 0; i < s->nheap; i++) {
        const Event *e = &s->ev[s->heap[i]];
        if (e->live && !e->cancelled) ids[n++] = s->heap[i];
    }
    canon_sort_s = s;
    qsort(ids, (size_t)n, sizeof(int32_t), canon_cmp);
    *count = n;
    return ids;
}

static void canon_init(Canon *c, const Sched *s) {
    c->s = s;
    c->rank = malloc(((size_t)s->cap + 1) * sizeof(int32_t));
    if (!c->rank) return;
    for (int32_t i = 0; i < s->cap; i++) c->rank[i] = -1;
    int32_t n = 0;
    int32_t *ids = canon_order(s, &n);
    for (int32_t k = 0; k < n; k++) c->rank[ids[k]] = k;
    c->n = n;
    free(ids);
}

static int64_t canon_h(const Canon *c, int64_t h) {
    if (h < 0 || !c->rank) return -1;
    int32_t id = (int32_t)(h & 0xFFFFFFFF);
    if (id >= c->s->cap) return -1;
    const Event *e = &c->s->ev[id];
    if (!e->live || e->cancelled || (e->gen & 0x3FFFFFFFu) != (uint32_t)(h >> 32)) return -1;
    return c->rank[id];
}

static void sched_save_canonical(Wr *w, const Sched *s) {
    int32_t n = 0;
    int32_t *ids = canon_order(s, &n);
    W(n); W(s->now);
    for (int32_t k = 0; k < n; k++) {
        const Event *e = &s->ev[ids[k]];
        int64_t b = e->kind == EV_PYTHON ? 0 : e->b;     /* a Python callback's key: its own */
        W(e->cycle); W(e->kind); W(e->a); W(b);
    }
    free(ids);
}

/* ---- the board ------------------------------------------------------------------------------ */
static void steps_save(Wr *w, const Steps *s) {
    w_put(w, s->t, (size_t)s->n * sizeof(int64_t));
    w_put(w, s->v, (size_t)s->n);
}

static void steps_load(Rd *r, Steps *live, int n) {
    live->t = r_array(r, live->t - live->off, n, sizeof(int64_t), n < 16 ? 16 : n);
    live->v = r_array(r, live->v - live->off, n, 1, n < 16 ? 16 : n);
    live->n = n; live->cap = n < 16 ? 16 : n; live->off = 0;
}

static void board_save(Wr *w, const Board *b, int logs, const Canon *mc) {
    Board *c = malloc(sizeof *c);
    if (!c) { w->fail = 1; return; }
    memcpy(c, b, sizeof *c);
    for (int i = 0; i < c->nlines; i++) {
        c->lines[i].d.t = NULL; c->lines[i].d.v = NULL; c->lines[i].d.cap = c->lines[i].d.off = 0;
        c->lines[i].b.t = NULL; c->lines[i].b.v = NULL; c->lines[i].b.cap = c->lines[i].b.off = 0;
    }
    for (int i = 0; i < c->nhtx; i++) {
        c->htx[i].ticks = NULL; c->htx[i].cycles = NULL; c->htx[i].bytes = NULL; c->htx[i].cap = 0;
    }
    for (int i = 0; i < c->nhosts; i++) {
        c->hosts[i].q.ev = NULL; c->hosts[i].q.free = NULL; c->hosts[i].q.heap = NULL;
        c->hosts[i].rx = NULL; c->hosts[i].caprx = 0;
        if (mc) c->hosts[i].rx_read = c->hosts[i].rx_base = 0;
    }
    for (int i = 0; i < c->nadc; i++) {
        c->adc[i].log = NULL; c->adc[i].nlog = 0; c->adc[i].caplog = 0; c->adc[i].log_read = 0;
    }
    for (int i = 0; i < c->nled; i++) {
        c->led[i].log = NULL; c->led[i].nlog = 0; c->led[i].caplog = 0; c->led[i].log_read = 0;
    }
    for (int i = 0; i < c->nsamplers; i++) { c->samplers[i].t = NULL; c->samplers[i].x = NULL; }
    c->probe = NULL; c->nprobe = c->capprobe = 0;   /* the waveform record: an output, Python's */
    Canon *hc = NULL;
    if (mc) {                                   /* the handles as ranks (the canonical form) */
        hc = calloc((size_t)(b->nhosts + 1), sizeof(Canon));
        for (int i = 0; hc && i < b->nhosts; i++) canon_init(&hc[i], &b->hosts[i].q);
        for (int i = 0; i < c->nrx; i++) {
            const Canon *q = c->rx[i].queue == 0 ? mc : (hc ? &hc[c->rx[i].queue - 1] : mc);
            c->rx[i].ev = canon_h(q, c->rx[i].ev);
            c->rx[i].ev_mark = canon_h(q, c->rx[i].ev_mark);
        }
        for (int i = 0; i < c->nhtx; i++) {
            c->htx[i].ev = canon_h(mc, c->htx[i].ev);
            c->htx[i].n = c->htx[i].next = 0;        /* the due items follow (below) */
        }
        for (int i = 0; i < c->nus; i++) {
            Usart *u = &c->us[i];
            u->plan_ev_transfer = canon_h(mc, u->plan_ev_transfer);
            u->plan_ev_end = canon_h(mc, u->plan_ev_end);
            int n = 0;
            for (int k = 0; k < u->ntx_events; k++) {
                int64_t r = canon_h(mc, u->tx_events[k]);
                if (r >= 0) u->tx_events[n++] = r;
            }
            for (int k = n; k < 16; k++) u->tx_events[k] = 0;
            u->ntx_events = n;
        }
        for (int i = 0; i < c->nadc; i++) c->adc[i].ev = canon_h(mc, c->adc[i].ev);
        c->line_walk = 1; c->line_walk_taken = 0;     /* the fast paths' switches and counts */
        c->host_check = 1; c->host_check_taken = 0;
        for (int i = 0; i < c->nhosts; i++) {
            Sched *q = &c->hosts[i].q;
            q->cap = q->nfree = q->nheap = q->heapcap = 0; q->seq = 0;
        }
    }
    w_put(w, c, sizeof *c);
    free(c);
    for (int i = 0; i < b->nlines; i++) { steps_save(w, &b->lines[i].d); steps_save(w, &b->lines[i].b); }
    for (int i = 0; i < b->nhtx; i++) {
        const HostTx *h = &b->htx[i];
        int from = 0, to = h->n;
        if (mc) {       /* what the far end has still to send and is due: not how far ahead it
                           was fed, nor what it sent before the last feed */
            int64_t now = mc->s->now * b->tpc;
            from = h->next;
            for (to = from; to < h->n && h->ticks[to] <= now; to++) {}
            int64_t k = to - from;
            W(k);
        }
        w_put(w, h->ticks + from, (size_t)(to - from) * sizeof(int64_t));
        w_put(w, h->cycles + from, (size_t)(to - from) * sizeof(int64_t));
        w_put(w, h->bytes + from, (size_t)(to - from));
    }
    for (int i = 0; i < b->nhosts; i++) {
        if (mc) sched_save_canonical(w, &b->hosts[i].q);
        else sched_save(w, &b->hosts[i].q);
        /* what the PC received: only what Python has not read yet (it keeps the rest itself);
         * the hash form only its count (the bytes are compared as Python reads them) */
        if (!mc) {
            const Host *h = &b->hosts[i];
            w_rxchars(w, h->rx + (h->rx_read - h->rx_base), h->nrx - h->rx_read);
        }
    }
    if (hc) {
        for (int i = 0; i < b->nhosts; i++) free(hc[i].rank);
        free(hc);
    }
    if (!logs) return;
    for (int i = 0; i < b->nadc; i++) {          /* the logs: what Python has not read yet */
        const Adc *a = &b->adc[i];
        W(a->nlog); W(a->log_read);
        w_adclog(w, a->log + a->log_read, a->nlog - a->log_read);
    }
    for (int i = 0; i < b->nled; i++) {
        const LedPort *p = &b->led[i];
        W(p->nlog); W(p->log_read);
        w_put(w, p->log + p->log_read, (size_t)(p->nlog - p->log_read) * sizeof *p->log);
    }
}

static const char *board_load(Rd *r, Board *b, int logs) {
    Board *c = malloc(sizeof *c);
    if (!c) return "out of memory";
    r_get(r, c, sizeof *c);
    if (r->fail) { free(c); return "truncated"; }
    if (c->nlines != b->nlines || c->nrx != b->nrx || c->nhtx != b->nhtx || c->nhosts != b->nhosts
        || c->nus != b->nus || c->nbaud != b->nbaud || c->nmux != b->nmux || c->nadc != b->nadc
        || c->nstatus != b->nstatus || c->nled != b->nled || c->nsamplers != b->nsamplers
        || c->tpc != b->tpc) {
        free(c);
        return "a state of another board";
    }
    /* the live allocations (and the trace's buffers) are kept; the saved fields go over them */
    for (int i = 0; i < b->nlines; i++) {
        Line *l = &b->lines[i]; const Line *s = &c->lines[i];
        Steps d = l->d, bb = l->b;
        *l = *s;
        l->d = d; l->b = bb;
        steps_load(r, &l->d, s->d.n);
        steps_load(r, &l->b, s->b.n);
    }
    for (int i = 0; i < b->nhtx; i++) {
        HostTx *h = &b->htx[i]; const HostTx *s = &c->htx[i];
        int64_t *tk = h->ticks, *cy = h->cycles; uint8_t *by = h->bytes;
        *h = *s;
        h->ticks = r_array(r, tk, s->n, sizeof(int64_t), s->n + 1);
        h->cycles = r_array(r, cy, s->n, sizeof(int64_t), s->n + 1);
        h->bytes = r_array(r, by, s->n, 1, s->n + 1);
        h->cap = s->n + 1;
    }
    for (int i = 0; i < b->nhosts; i++) {
        Host *h = &b->hosts[i]; const Host *s = &c->hosts[i];
        Sched q = h->q; RxChar *rx = h->rx;
        *h = *s;
        h->q = q;
        sched_load(r, &h->q);
        /* the unread ones go to the front: the read ones are Python's (rx_base = rx_read) */
        h->rx = r_array(r, rx, s->nrx - s->rx_read, sizeof(RxChar), s->nrx - s->rx_read);
        h->caprx = s->nrx - s->rx_read > 0 ? s->nrx - s->rx_read : 1;
        h->rx_base = s->rx_read;
    }
    memcpy(b->rx, c->rx, sizeof b->rx);
    memcpy(b->us, c->us, sizeof b->us);
    memcpy(b->baud, c->baud, sizeof b->baud);
    memcpy(b->mux, c->mux, sizeof b->mux);
    memcpy(b->status, c->status, sizeof b->status);
    for (int i = 0; i < b->nadc; i++) {
        struct AdcLog *lg = b->adc[i].log; int64_t nl = b->adc[i].nlog, cl = b->adc[i].caplog;
        b->adc[i] = c->adc[i];
        b->adc[i].log = lg; b->adc[i].nlog = nl; b->adc[i].caplog = cl;
    }
    for (int i = 0; i < b->nled; i++) {
        int64_t (*lg)[2] = b->led[i].log; int64_t nl = b->led[i].nlog, cl = b->led[i].caplog;
        b->led[i] = c->led[i];
        b->led[i].log = lg; b->led[i].nlog = nl; b->led[i].caplog = cl;
    }
    for (int i = 0; i < b->nsamplers; i++) b->samplers[i].i = c->samplers[i].i;
    /* the plain fields after the devices: registers, board lines, the trace's window */
    memcpy(b->regs, c->regs, sizeof b->regs); b->nregs = c->nregs;
    b->open_name = c->open_name; b->open_fill = c->open_fill;
    b->nblines = c->nblines;
    memcpy(b->blevel, c->blevel, sizeof b->blevel); memcpy(b->bset, c->bset, sizeof b->bset);
    memcpy(b->bpins, c->bpins, sizeof b->bpins); memcpy(b->nbpins, c->nbpins, sizeof b->nbpins);
    memcpy(b->border, c->border, sizeof b->border); b->nborder = c->nborder;
    b->attached = c->attached;
    b->trace_t0 = c->trace_t0; b->trace_t1 = c->trace_t1; b->first_sample = c->first_sample;
    b->has_trace = c->has_trace; b->no_trace_volts = c->no_trace_volts;
    b->unconnected_volts = c->unconnected_volts;
    free(c);
    if (!logs) return r->fail ? "truncated" : NULL;
    for (int i = 0; i < b->nadc; i++) {
        int64_t n = 0, rd = 0; R(n); R(rd);
        b->adc[i].log = r_array_at(r, b->adc[i].log, rd, n, sizeof *b->adc[i].log);
        b->adc[i].nlog = n; b->adc[i].log_read = rd; b->adc[i].caplog = n > 0 ? n : 1;
    }
    for (int i = 0; i < b->nled; i++) {
        int64_t n = 0, rd = 0; R(n); R(rd);
        b->led[i].log = r_array_at(r, b->led[i].log, rd, n, sizeof *b->led[i].log);
        b->led[i].nlog = n; b->led[i].log_read = rd; b->led[i].caplog = n > 0 ? n : 1;
    }
    return r->fail ? "truncated" : NULL;
}

/* ---- the machine ------------------------------------------------------------------------------ */
typedef struct {
    uint32_t magic, version;
    uint64_t machine_size, board_size;
    uint32_t has_board, logs;
} SnapHeader;

/* canonical: the state hash's form (no logs; the queue as it will fire: see Canon above) */
static int machine_save(Machine *m, Wr *w, int logs, int canonical) {
    SnapHeader h = {SNAP_MAGIC, SNAP_VERSION, sizeof(Machine), m->board ? sizeof(Board) : 0,
                    m->board != NULL, (uint32_t)logs};
    if (canonical) logs = 0, h.logs = 2;
    if (canonical && m->board)      /* the host ends decode lazily: up to now first, so the hash
                                       does not depend on when someone last read them */
        for (int i = 0; i < ((Board *)m->board)->nhosts; i++) host_catch_up(m, i);
    W(h);
    Machine *c = NULL;
    Canon mc = {0};
    const Machine *src = m;
    if (canonical) {            /* the spans through a copy whose artifacts are cleared */
        c = malloc(sizeof *c);
        if (!c) { w->fail = 1; return -1; }
        memcpy((uint8_t *)c + offsetof(Machine, r), (uint8_t *)m + offsetof(Machine, r),
               offsetof(Machine, regions) - offsetof(Machine, r));
        memcpy((uint8_t *)c + offsetof(Machine, timed), (uint8_t *)m + offsetof(Machine, timed),
               offsetof(Machine, s) - offsetof(Machine, timed));
        canon_init(&mc, &m->s);
        c->limit = 0; c->break_skip_valid = 0; c->break_skip = 0;
        for (int i = 0; i < 2; i++) c->oc.timers[i].event = canon_h(&mc, c->oc.timers[i].event);
        c->oc.dma.event = canon_h(&mc, c->oc.dma.event);
        src = c;
    }
    /* the CPU: registers and run state up to the debugger's breakpoints (kept by each machine) */
    w_put(w, SPAN(Machine, src, r, breakpoints));
    w_put(w, SPAN(Machine, src, cfg, regions));
    /* memory: every page that holds words, by number */
    uint32_t npages = 0;
    for (uint32_t p = 0; p < NUM_PAGES; p++) if (m->pages[p]) npages++;
    W(npages);
    for (uint32_t p = 0; p < NUM_PAGES; p++) {
        if (!m->pages[p]) continue;
        W(p);
        w_put(w, m->pages[p], PAGE_WORDS * sizeof(uint32_t));
    }
    /* the timing model, the pending accesses, the on-chip peripherals */
    w_put(w, SPAN(Machine, src, timed, s));
    if (canonical) sched_save_canonical(w, &m->s);
    else sched_save(w, &m->s);
    if (m->board) board_save(w, (Board *)m->board, logs, canonical ? &mc : NULL);
    free(c);
    free(mc.rank);
    if (logs) {
        W(m->nreports); w_reports(w, m->reports, m->nreports);
        W(m->nlog); w_put(w, m->log, (size_t)m->nlog * sizeof(LogEntry)); W(m->logging);
        W(m->nacclog); w_acclog(w, m->acclog, m->nacclog);
        W(m->log_accesses);
        W(m->profiling); W(m->nprofile_pages);
        for (int j = 0; j < m->nprofile_pages; j++) {
            uint32_t p = m->profile_pages[j];
            W(p);
            w_put(w, m->profile[p], PAGE_WORDS * sizeof(uint64_t));
        }
        w_put(w, m->warned_pages, NUM_PAGES / 8);
    }
    return w->fail ? -1 : 0;
}

static void refresh_page_regions(Machine *m, uint32_t p) {
    uint32_t lo = p << PAGE_BITS, hi = lo + PAGE_MASK;
    for (int i = 0; i < m->nregions; i++)
        if (m->regions[i].start <= hi && m->regions[i].end >= lo) refresh_pages(m, &m->regions[i]);
}

/* NULL on success, else what is wrong with the bytes */
static const char *machine_load(Machine *m, const uint8_t *p, size_t n) {
    Rd rd = {p, n, 0, 0}, *r = &rd;
    SnapHeader h;
    R(h);
    if (r->fail || h.magic != SNAP_MAGIC) return "not a machine state";
    if (h.logs > 1) return "a state hash's form, not a state";
    if (h.version != SNAP_VERSION || h.machine_size != sizeof(Machine)
        || h.board_size != (m->board ? sizeof(Board) : 0) || h.has_board != (m->board != NULL))
        return "a state of another build or board";
    /* check the whole layout before changing anything: read into copies first */
    Machine *c = malloc(sizeof *c);
    if (!c) return "out of memory";
    r_get(r, SPAN(Machine, c, r, breakpoints));
    r_get(r, SPAN(Machine, c, cfg, regions));
    uint32_t npages = 0;
    R(npages);
    if (r->fail || npages > NUM_PAGES) { free(c); return "truncated"; }
    size_t mem_at = r->off;
    for (uint32_t k = 0; k < npages; k++) {
        uint32_t pg = 0;
        R(pg);
        if (r->fail || pg >= NUM_PAGES) { free(c); return "bad page number"; }
        r->off += PAGE_WORDS * sizeof(uint32_t);
        if (r->off > r->n) { free(c); return "truncated"; }
    }
    r_get(r, SPAN(Machine, c, timed, s));
    if (r->fail) { free(c); return "truncated"; }
    /* the state goes in from here on */
    memcpy((uint8_t *)m + offsetof(Machine, r), (uint8_t *)c + offsetof(Machine, r),
           offsetof(Machine, breakpoints) - offsetof(Machine, r));
    memcpy((uint8_t *)m + offsetof(Machine, cfg), (uint8_t *)c + offsetof(Machine, cfg),
           offsetof(Machine, regions) - offsetof(Machine, cfg));
    memcpy((uint8_t *)m + offsetof(Machine, timed), (uint8_t *)c + offsetof(Machine, timed),
           offsetof(Machine, s) - offsetof(Machine, timed));
    free(c);
    size_t after = r->off;
    /* memory: pages the state does not hold read as zeros, as before they were first written */
    uint8_t *held = calloc(NUM_PAGES, 1);
    if (!held) return "out of memory";
    r->off = mem_at;
    for (uint32_t k = 0; k < npages; k++) {
        uint32_t pg = 0;
        R(pg);
        held[pg] = 1;
        int fresh = m->pages[pg] == NULL;
        uint32_t *page = page_alloc(m, pg);
        const uint8_t *src = r->p + r->off;
        if (!page) { free(held); return "out of memory"; }
        if (memcmp(page, src, PAGE_WORDS * sizeof(uint32_t)) != 0) {
            memcpy(page, src, PAGE_WORDS * sizeof(uint32_t));
            if (m->dpage[pg]) memset(m->dpage[pg], 0, PAGE_WORDS * sizeof(Op));   /* decode again */
        }
        r->off += PAGE_WORDS * sizeof(uint32_t);
        if (fresh) refresh_page_regions(m, pg);
    }
    for (uint32_t pg = 0; pg < NUM_PAGES; pg++) {
        if (held[pg] || !m->pages[pg]) continue;
        memset(m->pages[pg], 0, PAGE_WORDS * sizeof(uint32_t));
        if (m->dpage[pg]) memset(m->dpage[pg], 0, PAGE_WORDS * sizeof(Op));
    }
    free(held);
    r->off = after;
    sched_load(r, &m->s);
    if (r->fail) return "truncated";
    if (m->board) {
        const char *e = board_load(r, (Board *)m->board, (int)h.logs);
        if (e) return e;
    }
    if (h.logs) {
        int nrep = 0; R(nrep);
        m->reports = r_array(r, m->reports, nrep, sizeof(Report), nrep);
        m->nreports = nrep; m->capreports = nrep > 0 ? nrep : 1;
        int nlog = 0; R(nlog);
        m->log = r_array(r, m->log, nlog, sizeof(LogEntry), nlog);
        m->nlog = nlog; m->caplog = nlog > 0 ? nlog : 1;
        R(m->logging);
        int nacc = 0; R(nacc);
        m->acclog = r_array(r, m->acclog, nacc, sizeof(AccLog), nacc);
        m->nacclog = nacc; m->capacclog = nacc > 0 ? nacc : 1;
        R(m->log_accesses);
        R(m->profiling);
        int np = 0; R(np);
        if (r->fail || np < 0 || np > (int)NUM_PAGES) return "truncated";
        for (uint32_t pg = 0; pg < NUM_PAGES; pg++)
            if (m->profile[pg]) memset(m->profile[pg], 0, PAGE_WORDS * sizeof(uint64_t));
        for (int j = 0; j < np; j++) {
            uint32_t pg = 0; R(pg);
            if (r->fail || pg >= NUM_PAGES) return "bad profile page";
            if (!m->profile[pg]) {
                m->profile[pg] = calloc(PAGE_WORDS, sizeof(uint64_t));
                if (!m->profile[pg]) return "out of memory";
                m->profile_pages[m->nprofile_pages++] = pg;
            }
            r_get(r, m->profile[pg], PAGE_WORDS * sizeof(uint64_t));
        }
        if (m->warned_pages) r_get(r, m->warned_pages, NUM_PAGES / 8);
    }
    if (r->fail) return "truncated";
    if (r->off != r->n) return "trailing bytes";
    attention(m);
    return NULL;
}
