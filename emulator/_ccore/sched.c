/* The event queue in C: emulator/sched.py's Scheduler (events ordered by cycle, then by the
 * order they were scheduled; cancelled events stay queued and do nothing).  The heap's top is
 * never a cancelled event (sched_top: heap_pop and sched_cancel drop those that come to the top),
 * and the earliest pending cycle is kept (Sched.top) for the run loop to read.
 */
#include "core.h"
#include <stdlib.h>

static int sched_init(Sched *s, double clock_hz) {
    memset(s, 0, sizeof *s);
    s->clock_hz = clock_hz;
    s->top = NEVER;
    s->cap = 64;
    s->ev = calloc((size_t)s->cap, sizeof(Event));
    s->free = calloc((size_t)s->cap, sizeof(int32_t));
    s->heapcap = 64;
    s->heap = calloc((size_t)s->heapcap, sizeof(int32_t));
    if (!s->ev || !s->free || !s->heap) return -1;
    for (int i = s->cap - 1; i >= 0; i--) s->free[s->nfree++] = i;
    return 0;
}

static void sched_free(Sched *s) {
    free(s->ev); free(s->free); free(s->heap);
    s->ev = NULL; s->free = NULL; s->heap = NULL;
}

static inline int ev_less(const Sched *s, int32_t a, int32_t b) {
    const Event *x = &s->ev[a], *y = &s->ev[b];
    return x->cycle < y->cycle || (x->cycle == y->cycle && x->seq < y->seq);
}

/* more room: the pool (and its free list), the heap */
static __attribute__((noinline)) void sched_grow(Sched *s) {
    if (!s->nfree) {
        int old = s->cap;
        s->cap *= 2;
        s->ev = realloc(s->ev, (size_t)s->cap * sizeof(Event));
        s->free = realloc(s->free, (size_t)s->cap * sizeof(int32_t));
        memset(s->ev + old, 0, (size_t)(s->cap - old) * sizeof(Event));
        for (int i = s->cap - 1; i >= old; i--) s->free[s->nfree++] = i;
    }
    if (s->nheap == s->heapcap) {
        s->heapcap *= 2;
        s->heap = realloc(s->heap, (size_t)s->heapcap * sizeof(int32_t));
    }
}

/* the sifts move a hole instead of swapping: the same comparisons and the same heap as the
 * swapping form (keys are unique: no two events share a sequence number), fewer stores */

/* the top out of the heap (its slot is the caller's); not inlined: in the run loop it costs more
 * than the call */
static __attribute__((noinline)) int32_t heap_take(Sched *s) {
    int32_t *h = s->heap;
    int32_t top = h[0];
    int n = --s->nheap;
    int32_t last = h[n];
    int i = 0;
    for (;;) {
        int c = 2 * i + 1;
        if (c >= n) break;
        if (c + 1 < n && ev_less(s, h[c + 1], h[c])) c++;
        if (!ev_less(s, h[c], last)) break;
        h[i] = h[c];
        i = c;
    }
    if (n) h[i] = last;
    s->top = n ? s->ev[h[0]].cycle : NEVER;
    return top;
}

static void ev_release(Sched *s, int32_t id) {
    s->ev[id].live = 0;
    s->ev[id].gen++;
    s->free[s->nfree++] = id;
}

/* the cancelled events at the top are dropped (released): the top is a pending one */
static void sched_top(Sched *s) {
    while (s->nheap && s->ev[s->heap[0]].cancelled) ev_release(s, heap_take(s));
}

/* the earliest event out of the heap (its slot is the caller's to release) */
static inline int32_t heap_pop(Sched *s) {
    int32_t id = heap_take(s);
    if (s->nheap && s->ev[s->heap[0]].cancelled) sched_top(s);
    return id;
}

/* the cycle of the earliest pending event */
static inline int64_t sched_next(const Sched *s) {
    return s->top;
}

/* schedule; returns a handle (generation << 32 | slot) that stays valid for sched_cancel after
 * the slot is reused; *earlier is set when the event is earlier than every pending one */
static int64_t sched_at(Sched *s, int64_t cycle, int32_t kind, int32_t a, int64_t b, int *earlier) {
    if (cycle < s->now) cycle = s->now;
    if (__builtin_expect(!s->nfree || s->nheap == s->heapcap, 0)) sched_grow(s);
    int64_t nxt = sched_next(s);
    int32_t id = s->free[--s->nfree];
    Event *e = &s->ev[id];
    e->cycle = cycle; e->seq = s->seq++; e->kind = kind; e->a = a; e->b = b;
    e->cancelled = 0; e->live = 1;
    if (earlier) *earlier = cycle < nxt;
    /* into the heap (the sift up): its sequence number is the largest yet (seq only grows), so
     * it is less than a parent (ev_less) exactly when its cycle is earlier */
    int i = s->nheap++;
    int32_t *h = s->heap;
    const Event *ev = s->ev;
    while (i > 0) {
        int p = (i - 1) / 2;
        if (cycle >= ev[h[p]].cycle) break;
        h[i] = h[p];
        i = p;
    }
    h[i] = id;
    if (!i) s->top = cycle;
    return ((int64_t)(e->gen & 0x3FFFFFFFu) << 32) | id;
}

static inline void sched_cancel(Sched *s, int64_t h) {
    if (h < 0) return;
    int32_t id = (int32_t)(h & 0xFFFFFFFF);
    if (id < s->cap && s->ev[id].live && (s->ev[id].gen & 0x3FFFFFFFu) == (uint32_t)(h >> 32)) {
        s->ev[id].cancelled = 1;
        if (s->heap[0] == id) sched_top(s);
    }
}
