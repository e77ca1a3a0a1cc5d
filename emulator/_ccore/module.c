/* emulator._c31: the compiled core as a CPython extension type `Machine`.
 *
 * The Python side (emulator/ccore.py) builds a Machine from the same configuration as the Python
 * core (the Bus's regions, the settings of emulator.cpu / emulator.fpu / emulator.isa /
 * emulator.timing / emulator.onchip), gives it a predecoder callback (decoding stays in
 * emulator/decode.py), and reads back registers, cycles, reports and logs.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include "core.h"
#include "timing.c"
#include "sched.c"
#include "onchip.c"
#include "cpu.c"
#include "decode.c"
#include "devices.c"
#include "snapshot.c"

typedef struct {
    PyObject_HEAD
    Machine *m;
    PyObject *predecoder;
    PyObject *event_cb;
    PyObject *keep;                 /* objects whose buffers the board reads (the trace) */
} PyMachine;

/* the predecoder returns (h, cycles, cond, flags, uses, writes, tbase, ((reg, mode, ar, disp,
 * val, fval), ...)) for the word at pc (emulator/ccore.py predecode) */
static int predecode(Machine *m, uint32_t pc, uint32_t word, Op *out) {
    if (m->c_predecode) {
        c_predecode(pc, word, m->c_predecode_dbcond, out);
        m->c_predecoded++;
        return 0;
    }
    PyObject *cb = (PyObject *)m->py_predecode;
    if (!cb) return -1;
    PyObject *res = PyObject_CallFunction(cb, "kk", (unsigned long)pc, (unsigned long)word);
    if (!res) { PyErr_Print(); return -1; }
    unsigned int h, cycles, cond, flags, uses, writes, tbase;
    PyObject *ops;
    if (!PyArg_ParseTuple(res, "IIIIIIIO", &h, &cycles, &cond, &flags, &uses, &writes, &tbase, &ops)) {
        Py_DECREF(res); PyErr_Print(); return -1;
    }
    memset(out, 0, sizeof *out);
    /* a handler id past the table runs op_illegal, its last entry (exec_op indexes directly) */
    out->h = (uint16_t)h > C31_NUM_HANDLERS ? C31_NUM_HANDLERS : (uint16_t)h;
    out->cycles = (uint8_t)cycles; out->cond = (uint8_t)cond;
    out->flags = (uint8_t)flags; out->uses = (uint8_t)uses; out->writes = (uint8_t)writes;
    out->tbase = (uint8_t)tbase; out->word = word;
    Py_ssize_t n = PyTuple_Size(ops);
    for (Py_ssize_t i = 0; i < n && i < 6; i++) {
        unsigned int reg, mode, ar, disp; unsigned long val; unsigned long long fval;
        if (!PyArg_ParseTuple(PyTuple_GET_ITEM(ops, i), "IIIIkK", &reg, &mode, &ar, &disp, &val, &fval)) {
            Py_DECREF(res); PyErr_Print(); return -1;
        }
        out->o[i].reg = (uint8_t)reg; out->o[i].mode = (uint8_t)mode; out->o[i].ar = (uint8_t)ar;
        out->o[i].disp = (uint8_t)disp; out->o[i].val = (uint32_t)val; out->o[i].fval = fval;
    }
    Py_DECREF(res);
    return 0;
}

static void py_event(Machine *m, int64_t key) {
    PyObject *cb = (PyObject *)m->py_event;
    if (!cb) return;
    m->py_events++;
    PyObject *res = PyObject_CallFunction(cb, "L", (long long)key);
    if (!res) { PyErr_Print(); return; }
    Py_DECREF(res);
}

static void machine_free(Machine *m) {
    if (!m) return;
    for (uint32_t p = 0; p < NUM_PAGES; p++) {
        free(m->pages[p]); free(m->dpage[p]); free(m->profile[p]);
    }
    free(m->regions); free(m->reports); free(m->log); free(m->acclog); free(m->breakpoints);
    free(m->warned_pages);
    board_free(m);
    sched_free(&m->s);
    free(m);
}

/* The callbacks (the predecoder, the event handler) reach back to the CCPU that owns this
 * machine: a cycle only the garbage collector can break, so the type takes part in it. */
static int PyMachine_traverse(PyMachine *self, visitproc visit, void *arg) {
    Py_VISIT(self->predecoder);
    Py_VISIT(self->event_cb);
    Py_VISIT(self->keep);
    return 0;
}

static int PyMachine_clear(PyMachine *self) {
    if (self->m) { self->m->py_predecode = NULL; self->m->py_event = NULL; }
    Py_CLEAR(self->predecoder);
    Py_CLEAR(self->event_cb);
    Py_CLEAR(self->keep);
    return 0;
}

static void PyMachine_dealloc(PyMachine *self) {
    PyObject_GC_UnTrack(self);
    PyMachine_clear(self);
    machine_free(self->m);
    self->m = NULL;
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static int get_int(PyObject *d, const char *key, int *out) {
    PyObject *v = PyDict_GetItemString(d, key);
    if (!v) { PyErr_Format(PyExc_KeyError, "missing setting %s", key); return -1; }
    long x = PyLong_AsLong(v);
    if (x == -1 && PyErr_Occurred()) return -1;
    *out = (int)x;
    return 0;
}

static int get_u32(PyObject *d, const char *key, uint32_t *out) {
    int x;
    if (get_int(d, key, &x) < 0) return -1;
    *out = (uint32_t)x;
    return 0;
}

static PyObject *set_layout(PyObject *mod, PyObject *args) {
    (void)mod;
    PyObject *d;
    if (!PyArg_ParseTuple(args, "O!", &PyDict_Type, &d)) return NULL;
#define U(k) if (get_u32(d, #k, &L.k) < 0) return NULL;
#define I(k) if (get_int(d, #k, &L.k) < 0) return NULL;
    U(dma_control) U(dma_source) U(dma_dest) U(dma_count) U(timer_gcr) U(timer_counter)
    U(timer_period) U(serial_global) U(serial_tx) U(bus_control)
    U(t_func) U(t_io) U(t_datout) U(t_datin) U(t_go) U(t_hld) U(t_cp) U(t_clksrc) U(t_inv)
    U(t_tstat) U(t_writable) I(timer_cycles_per_count) I(timer_first_count)
    U(bus_control_reset) U(bus_control_writable) U(s_xreset) U(s_rreset)
    U(dma_start_mask) I(dma_abort) I(dma_hold_rw) I(dma_hold_xfer) I(dma_run) I(dma_stat_shift)
    I(stat_held) I(stat_held_mid) I(stat_busy) U(dma_incsrc) U(dma_decsrc) U(dma_incdst)
    U(dma_decdst) I(dma_sync_shift) I(sync_src) I(sync_dst) U(dma_tc) U(dma_tcint)
    U(dma_writable) I(dint_bit) I(dma_ie_shift)
#undef U
#undef I
    PyObject *tb = PyDict_GetItemString(d, "timer_base");
    PyObject *sr = PyDict_GetItemString(d, "serial_regs");
    PyObject *tt = PyDict_GetItemString(d, "tint_bits");
    if (!tb || !sr || !tt) { PyErr_SetString(PyExc_KeyError, "timer_base/serial_regs/tint_bits"); return NULL; }
    for (int i = 0; i < 2; i++) {
        L.timer_base[i] = (uint32_t)PyLong_AsUnsignedLong(PyTuple_GetItem(tb, i));
        L.tint_bits[i] = (int)PyLong_AsLong(PyTuple_GetItem(tt, i));
    }
    for (int i = 0; i < 8; i++) L.serial_regs[i] = (uint32_t)PyLong_AsUnsignedLong(PyTuple_GetItem(sr, i));
    if (PyErr_Occurred()) return NULL;
    Py_RETURN_NONE;
}

static int PyMachine_init(PyMachine *self, PyObject *args, PyObject *kw) {
    (void)kw;
    double clock_hz;
    PyObject *cfg, *pre;
    int onchip;
    if (!PyArg_ParseTuple(args, "dO!Op", &clock_hz, &PyDict_Type, &cfg, &pre, &onchip)) return -1;
    Machine *m = calloc(1, sizeof(Machine));
    if (!m) { PyErr_NoMemory(); return -1; }
    self->m = m;
    m->steady_block = 1;
    m->steady_place = 1;
    m->steady_ext = 1;
    m->lazy_attention = 1;
    m->entry_place = 1;
    Config *c = &m->cfg;
#define CI(k) if (get_int(cfg, #k, &c->k) < 0) return -1;
    CI(ovm_all_destinations) CI(int_overflow_z_exact) CI(int_ovm_carry_clear) CI(par_mpy_nz_add)
    CI(int_pin_level) CI(int_ack_delay_cycles) CI(int_min_low_cycles) CI(lopower_factor)
    CI(halt_on_idle_without_ie) CI(swi_halts) CI(interrupt_entry_cycles) CI(microprocessor)
    CI(unmapped) CI(dma_sync_clears_if)
#undef CI
    if (get_int(cfg, "underflow_exact", &m->fs.underflow_exact) < 0) return -1;
    if (sched_init(&m->s, clock_hz) < 0) { PyErr_NoMemory(); return -1; }
    for (uint32_t p = 0; p < NUM_PAGES; p++) m->ptinfo[p] = -2;
    memset(m->tinfo_addr, 0xFF, sizeof m->tinfo_addr);
    m->warned_pages = calloc(NUM_PAGES / 8, 1);
    m->pins = 0xF;
    for (int i = 0; i < 4; i++) { m->ack_at[i] = -1; m->low_at[i] = 0; }
    m->delay_target = -1;
    m->has_onchip = onchip;
    if (onchip) onchip_reset(m);
    Py_INCREF(pre);
    self->predecoder = pre;
    m->py_predecode = pre;
    return 0;
}

#define SELF_M Machine *m = self->m

static PyObject *PyMachine_map(PyMachine *self, PyObject *args) {
    SELF_M;
    unsigned long start, end;
    int kind, writable, external, wait, device, index, lazy;
    if (!PyArg_ParseTuple(args, "kkiiiiiii", &start, &end, &kind, &writable, &external, &wait,
                          &device, &index, &lazy)) return NULL;
    m->regions = realloc(m->regions, (size_t)(m->nregions + 1) * sizeof(Region));
    int i = m->nregions;
    while (i > 0 && m->regions[i - 1].start > start) { m->regions[i] = m->regions[i - 1]; i--; }
    Region *r = &m->regions[i];
    r->start = (uint32_t)start; r->end = (uint32_t)end; r->kind = (uint8_t)kind;
    r->writable = (uint8_t)writable; r->external = (uint8_t)external; r->wait = wait;
    r->device = device; r->index = index; r->lazy = (uint8_t)lazy;
    m->nregions++;
    memset(m->rcache_key, 0, sizeof m->rcache_key);     /* region_at's cache: the indices moved */
    for (uint32_t p = 0; p < NUM_PAGES; p++) { m->ptinfo[p] = -2; m->ptinfo_mixed[p] = 0; }
    memset(m->tinfo_addr, 0xFF, sizeof m->tinfo_addr);
    if (kind == RK_PLAIN) {
        if (!lazy)
            for (uint32_t p = r->start >> PAGE_BITS; p <= (r->end >> PAGE_BITS); p++) page_alloc(m, p);
        refresh_pages(m, r);
    }
    Py_RETURN_NONE;
}

static PyObject *PyMachine_poke(PyMachine *self, PyObject *args) {
    SELF_M;
    unsigned long a, v;
    if (!PyArg_ParseTuple(args, "kk", &a, &v)) return NULL;
    a &= ADDRESS_MASK;
    Region *r = region_at(m, (uint32_t)a);
    if (!r || r->kind != RK_PLAIN) { PyErr_Format(PyExc_ValueError, "no memory at 0x%06lx", a); return NULL; }
    uint32_t p = (uint32_t)a >> PAGE_BITS;
    int fresh = m->pages[p] == NULL;
    page_alloc(m, p)[a & PAGE_MASK] = (uint32_t)v;
    if (fresh) refresh_pages(m, r);
    invalidate_op(m, (uint32_t)a);
    Py_RETURN_NONE;
}

static PyObject *PyMachine_peek(PyMachine *self, PyObject *args) {
    SELF_M;
    unsigned long a;
    if (!PyArg_ParseTuple(args, "k", &a)) return NULL;
    uint32_t v;
    Region *r = region_at(m, (uint32_t)(a & ADDRESS_MASK));
    if (r && r->kind == RK_DEVICE) { if (board_peek(m, r->device, (uint32_t)a, &v)) return PyLong_FromUnsignedLong(v); }
    return PyLong_FromUnsignedLong(bus_peek(m, (uint32_t)a));
}

/* bus read/write with side effects (the debugger's and tests' way to reach devices) */
static PyObject *PyMachine_read(PyMachine *self, PyObject *args) {
    SELF_M;
    unsigned long a;
    if (!PyArg_ParseTuple(args, "k", &a)) return NULL;
    jmp_buf jb; jmp_buf *saved = m->fault; m->fault = &jb;
    if (setjmp(jb)) { m->fault = saved; PyErr_SetString(PyExc_RuntimeError, m->halt_detail); return NULL; }
    uint32_t v = bus_read(m, (uint32_t)a);
    m->fault = saved;
    return PyLong_FromUnsignedLong(v);
}

static PyObject *PyMachine_write(PyMachine *self, PyObject *args) {
    SELF_M;
    unsigned long a, v;
    if (!PyArg_ParseTuple(args, "kk", &a, &v)) return NULL;
    jmp_buf jb; jmp_buf *saved = m->fault; m->fault = &jb;
    if (setjmp(jb)) { m->fault = saved; PyErr_SetString(PyExc_RuntimeError, m->halt_detail); return NULL; }
    bus_write(m, (uint32_t)a, (uint32_t)v);
    m->fault = saved;
    Py_RETURN_NONE;
}

static PyObject *PyMachine_get_regs(PyMachine *self, PyObject *noargs) {
    (void)noargs;
    SELF_M;
    PyObject *l = PyList_New(28);
    for (int i = 0; i < 28; i++) PyList_SET_ITEM(l, i, PyLong_FromUnsignedLongLong(m->r[i]));
    return l;
}

static PyObject *PyMachine_set_reg(PyMachine *self, PyObject *args) {
    SELF_M;
    int n; unsigned long long v;
    if (!PyArg_ParseTuple(args, "iK", &n, &v)) return NULL;
    if (n < 0 || n >= 28) { PyErr_SetString(PyExc_IndexError, "register"); return NULL; }
    m->r[n] = v;
    attention(m);
    Py_RETURN_NONE;
}

/* CPU.reset(): registers cleared, decoded instructions dropped, PC from the reset vector */
static void timing_reset_cpu(Machine *m) {
    timing_reset(&m->t);
    timing_advance(&m->t, m->cycles);
    timing_st_written(&m->t, m->r[21]);
    if (m->has_onchip) timing_bus_control_written(&m->t, m->oc.bus_control);
}

static PyObject *PyMachine_reset(PyMachine *self, PyObject *noargs) {
    (void)noargs;
    SELF_M;
    memset(m->r, 0, sizeof m->r);
    for (uint32_t p = 0; p < NUM_PAGES; p++) if (m->dpage[p]) memset(m->dpage[p], 0, PAGE_WORDS * sizeof(Op));
    m->idle = 0; m->lowpower = 0; m->delay = 0; m->delay_target = -1; m->rpts = 0;
    m->halt_pending = 0;
    jmp_buf jb; jmp_buf *saved = m->fault; m->fault = &jb;
    if (setjmp(jb)) { m->fault = saved; PyErr_SetString(PyExc_RuntimeError, m->halt_detail); return NULL; }
    if (m->cfg.microprocessor) m->pc = bus_read(m, RESET_VECTOR) & ADDRESS_MASK;
    else m->pc = 0;
    m->fault = saved;
    if (m->has_onchip) onchip_reset(m);
    if (m->timed) timing_reset_cpu(m);
    attention(m);
    Py_RETURN_NONE;
}

static PyObject *PyMachine_set_timing(PyMachine *self, PyObject *args) {
    SELF_M;
    PyObject *d;
    if (!PyArg_ParseTuple(args, "O", &d)) return NULL;
    if (d == Py_None) { m->timed = 0; Py_RETURN_NONE; }
    TimingSettings s;
#define TI(k) if (get_int(d, #k, &s.k) < 0) return NULL;
    TI(untaken_branch_flushes) TI(posted_write_tail) TI(sww_active_low) TI(cache_modelled)
    TI(freeze_lru) TI(peripheral_accesses_per_cycle) TI(dbcond_ar_in_decode)
    TI(interrupt_entry_cycles) TI(idle_wakeup_cycles)
#undef TI
    timing_init(&m->t, &s);
    m->timed = 1;
    for (uint32_t p = 0; p < NUM_PAGES; p++) if (m->dpage[p]) memset(m->dpage[p], 0, PAGE_WORDS * sizeof(Op));
    /* CPU.timing setter: model.sync(cycles), then ST and the bus control register applied */
    timing_sync(&m->t, m->cycles);
    timing_st_written(&m->t, m->r[21]);
    if (m->has_onchip) timing_bus_control_written(&m->t, m->oc.bus_control);
    attention(m);
    Py_RETURN_NONE;
}

static const char *HALT_NAMES[] = {NULL, "idle", "illegal", "break", "swi", "bus-error", "stepped",
                                   "reports"};

static PyObject *halt_result(Machine *m, int k) {
    if (!k) Py_RETURN_NONE;
    return Py_BuildValue("(ss)", HALT_NAMES[k], m->halt_detail);
}

static PyObject *PyMachine_run(PyMachine *self, PyObject *args) {
    SELF_M;
    long long max_cycles;
    int single = 0;
    if (!PyArg_ParseTuple(args, "L|p", &max_cycles, &single)) return NULL;
    int k = cpu_run(m, max_cycles, single);
    if (PyErr_Occurred()) return NULL;
    return halt_result(m, k);
}

static PyObject *PyMachine_step(PyMachine *self, PyObject *noargs) {
    (void)noargs;
    SELF_M;
    int k = cpu_step(m);
    if (PyErr_Occurred()) return NULL;
    return halt_result(m, k);
}

static PyObject *PyMachine_set_pin(PyMachine *self, PyObject *args) {
    SELF_M;
    int n, level;
    if (!PyArg_ParseTuple(args, "ii", &n, &level)) return NULL;
    cpu_set_pin(m, n, level);
    Py_RETURN_NONE;
}

static PyObject *PyMachine_request_interrupt(PyMachine *self, PyObject *args) {
    SELF_M;
    int bit;
    if (!PyArg_ParseTuple(args, "i", &bit)) return NULL;
    cpu_request_interrupt(m, bit);
    Py_RETURN_NONE;
}

static PyObject *PyMachine_timing_totals(PyMachine *self, PyObject *noargs) {
    (void)noargs;
    SELF_M;
    return Py_BuildValue("(LLLLLL)", m->t.totals[0], m->t.totals[1], m->t.totals[2],
                         m->t.totals[3], m->t.totals[4], m->t.totals[5]);
}

static PyObject *PyMachine_last_causes(PyMachine *self, PyObject *noargs) {
    (void)noargs;
    SELF_M;
    int64_t *c = m->t.last_causes;
    return Py_BuildValue("(LLLLLLLi)", c[0], c[1], c[2], c[3], c[4], c[5], m->t.last_reg_stall,
                         m->t.last_cache);
}

static PyObject *PyMachine_timing_state(PyMachine *self, PyObject *noargs) {
    (void)noargs;
    SELF_M;
    Timing *t = &m->t;
    return Py_BuildValue("{sLsLsLsLsLsLsLsLsLsLsLsisisLsLsLsLsLsL}", "d_prev", t->d_prev, "r_prev", t->r_prev,
                         "e_prev", t->e_prev, "ee", t->ee, "fetch_after", t->fetch_after,
                         "instructions", t->instructions, "min_lookback", t->min_lookback,
                         "restarts", t->restarts,
                         "hits", t->cache.hits, "misses", t->cache.misses,
                         "last_ext_read_end", t->last_ext_read_end, "sww", t->sww, "wtcnt", t->wtcnt,
                         "place_one_taken", t->place_one_taken,
                         "jump_floor_taken", t->jump_floor_taken,
                         "steady_block_taken", m->steady_block_taken,
                         "steady_place_taken", m->steady_place_taken,
                         "attention_skipped", m->attention_skipped,
                         "c_predecoded", m->c_predecoded);
}

/* timeline(res, start, n): the timing model's slot counts of resource res (emulator.timing
 * RES_*) for the cycles start .. start + n - 1 as (busy, dma) lists; None for a cycle outside
 * the rings' window (what the Python model's _busy and _dma dicts hold, for tests) */
static PyObject *PyMachine_timeline(PyMachine *self, PyObject *args) {
    SELF_M;
    int res, n;
    long long start;
    if (!PyArg_ParseTuple(args, "iLi", &res, &start, &n)) return NULL;
    if (res < 0 || res >= NRES || n < 0 || n > TL_SIZE) {
        PyErr_SetString(PyExc_ValueError, "timeline: resource or count out of range");
        return NULL;
    }
    Timing *t = &m->t;
    PyObject *busy = PyList_New(n), *dma = PyList_New(n);
    if (!busy || !dma) { Py_XDECREF(busy); Py_XDECREF(dma); return NULL; }
    for (int i = 0; i < n; i++) {
        int64_t c = start + i;
        int in = c >= t->lo && c < t->lo + TL_SIZE;
        size_t k = (size_t)c & (TL_SIZE - 1);
        PyObject *b = in ? PyLong_FromLong(t->busy[res].cnt[k]) : (Py_INCREF(Py_None), Py_None);
        PyObject *d = in ? PyLong_FromLong(t->dma[res].cnt[k]) : (Py_INCREF(Py_None), Py_None);
        PyList_SET_ITEM(busy, i, b);
        PyList_SET_ITEM(dma, i, d);
    }
    return Py_BuildValue("(NN)", busy, dma);
}

/* the count of steady_run's device-access placements from the steady shape (set_flag
 * "steady_ext"); kept out of timing_state, which is the same with it on and off */
static PyObject *PyMachine_steady_ext_taken(PyMachine *self, PyObject *noargs) {
    (void)noargs;
    SELF_M;
    return PyLong_FromLongLong(m->steady_ext_taken);
}

static PyObject *PyMachine_reports(PyMachine *self, PyObject *noargs) {
    (void)noargs;
    SELF_M;
    PyObject *l = PyList_New(m->nreports);
    for (int i = 0; i < m->nreports; i++) {
        Report *r = &m->reports[i];
        PyList_SET_ITEM(l, i, Py_BuildValue("(iLkLLLddd)", r->kind, r->cycle, (unsigned long)r->pc,
                                            r->a, r->b, r->c, r->x, r->y, r->z));
    }
    m->nreports = 0;
    return l;
}

static PyObject *PyMachine_take_log(PyMachine *self, PyObject *noargs) {
    (void)noargs;
    SELF_M;
    PyObject *l = PyList_New(m->nlog);
    for (int i = 0; i < m->nlog; i++) {
        LogEntry *e = &m->log[i];
        PyList_SET_ITEM(l, i, Py_BuildValue("(iiLLLL)", e->kind, e->bit, e->before, e->after,
                                            e->entry, e->match));
    }
    m->nlog = 0;
    return l;
}

/* take_log as bytes: six int64 per entry (kind, bit, before, after, entry, match), native order */
static PyObject *PyMachine_take_log_bytes(PyMachine *self, PyObject *noargs) {
    (void)noargs;
    SELF_M;
    PyObject *b = PyBytes_FromStringAndSize(NULL, (Py_ssize_t)m->nlog * 6 * (Py_ssize_t)sizeof(int64_t));
    if (!b) return NULL;
    int64_t *out = (int64_t *)PyBytes_AS_STRING(b);
    for (int i = 0; i < m->nlog; i++) {
        LogEntry *e = &m->log[i];
        out[6 * i] = e->kind; out[6 * i + 1] = e->bit; out[6 * i + 2] = e->before;
        out[6 * i + 3] = e->after; out[6 * i + 4] = e->entry; out[6 * i + 5] = e->match;
    }
    m->nlog = 0;
    return b;
}

static PyObject *PyMachine_take_accesses(PyMachine *self, PyObject *noargs) {
    (void)noargs;
    SELF_M;
    PyObject *l = PyList_New(m->nacclog);
    for (int i = 0; i < m->nacclog; i++) {
        AccLog *a = &m->acclog[i];
        PyList_SET_ITEM(l, i, Py_BuildValue("(ikk)", a->kind, (unsigned long)a->addr, (unsigned long)a->value));
    }
    m->nacclog = 0;
    return l;
}

static PyObject *PyMachine_take_profile(PyMachine *self, PyObject *noargs) {
    (void)noargs;
    SELF_M;
    PyObject *d = PyDict_New();
    for (int j = 0; j < m->nprofile_pages; j++) {
        uint32_t p = m->profile_pages[j];
        uint64_t *pp = m->profile[p];
        if (!pp) continue;
        for (uint32_t i = 0; i < PAGE_WORDS; i++) {
            if (!pp[i]) continue;
            PyObject *k = PyLong_FromUnsignedLong((p << PAGE_BITS) | i);
            PyObject *v = PyLong_FromUnsignedLongLong(pp[i]);
            PyDict_SetItem(d, k, v);
            Py_DECREF(k); Py_DECREF(v);
            pp[i] = 0;
        }
    }
    return d;
}

static PyObject *PyMachine_set_breakpoint(PyMachine *self, PyObject *args) {
    SELF_M;
    unsigned long a; int on;
    if (!PyArg_ParseTuple(args, "kp", &a, &on)) return NULL;
    a &= ADDRESS_MASK;
    if (!m->breakpoints) {
        if (!on) Py_RETURN_NONE;
        m->breakpoints = calloc((ADDRESS_MASK + 1) / 8, 1);
        if (!m->breakpoints) return PyErr_NoMemory();
    }
    if (on) m->breakpoints[a >> 3] |= (uint8_t)(1u << (a & 7));
    else m->breakpoints[a >> 3] &= (uint8_t)~(1u << (a & 7));
    Py_RETURN_NONE;
}

static PyObject *PyMachine_state(PyMachine *self, PyObject *noargs) {
    (void)noargs;
    SELF_M;
    return Py_BuildValue("{sisisisLsisisisisk}", "idle", m->idle, "lowpower", m->lowpower,
                         "delay", m->delay, "delay_target", m->delay_target, "rpts", m->rpts,
                         "rpts_first", m->rpts_first, "pins", (int)m->pins,
                         "decoded_pages", m->decoded_pages, "pc_cur", (unsigned long)m->pc);
}

/* decode.c's answer for (pc, word) with the setting dbcond_ar_in_decode, in the shape of
 * emulator.ccore.Predecoder's (the tests compare the two) */
static PyObject *PyMachine_predecode_c(PyMachine *self, PyObject *args) {
    (void)self;
    unsigned long pc, word; int dbcond;
    if (!PyArg_ParseTuple(args, "kkp", &pc, &word, &dbcond)) return NULL;
    Op o;
    int n = c_predecode((uint32_t)pc, (uint32_t)word, dbcond, &o);
    PyObject *ops = PyTuple_New(n);
    for (int i = 0; i < n; i++) {
        const Opnd *p = &o.o[i];
        PyTuple_SET_ITEM(ops, i, Py_BuildValue("(IIIIkK)", (unsigned)p->reg, (unsigned)p->mode,
                                               (unsigned)p->ar, (unsigned)p->disp,
                                               (unsigned long)p->val, (unsigned long long)p->fval));
    }
    return Py_BuildValue("(IIIIIIIN)", (unsigned)o.h, (unsigned)o.cycles, (unsigned)o.cond,
                         (unsigned)o.flags, (unsigned)o.uses, (unsigned)o.writes,
                         (unsigned)o.tbase, ops);
}

static PyObject *PyMachine_set_flag(PyMachine *self, PyObject *args) {
    SELF_M;
    const char *name; long long v;
    if (!PyArg_ParseTuple(args, "sL", &name, &v)) return NULL;
    if (!strcmp(name, "logging")) m->logging = (int)v;
    else if (!strcmp(name, "profiling")) m->profiling = (int)v;
    else if (!strcmp(name, "log_accesses")) m->log_accesses = (int)v;
    else if (!strcmp(name, "xf_in0")) { m->xf_in[0] = v != 0; refresh_iof(m); }
    else if (!strcmp(name, "xf_in1")) { m->xf_in[1] = v != 0; refresh_iof(m); }
    else if (!strcmp(name, "idle")) m->idle = (int)v;
    else if (!strcmp(name, "place_one")) m->t.place_one = v != 0;
    else if (!strcmp(name, "jump_floor")) m->t.jump_floor = v != 0;
    else if (!strcmp(name, "steady_block")) m->steady_block = v != 0;
    else if (!strcmp(name, "steady_place")) m->steady_place = v != 0;
    else if (!strcmp(name, "steady_ext")) m->steady_ext = v != 0;
    else if (!strcmp(name, "lazy_attention")) {
        m->lazy_attention = v != 0;
        m->attention_skipped = 0;       /* its count from here (the board's set-up sets pins) */
    }
    else if (!strcmp(name, "c_predecode")) m->c_predecode = v != 0;
    else if (!strcmp(name, "c_predecode_dbcond")) m->c_predecode_dbcond = v != 0;
    else if (!strcmp(name, "entry_place")) m->entry_place = v != 0;
    else if (board_set_flag(m, name, v)) {}
    else { PyErr_Format(PyExc_KeyError, "no flag %s", name); return NULL; }
    attention(m);
    Py_RETURN_NONE;
}

/* the count of interrupt entries timing_place_entry placed (set_flag "entry_place"); kept out
 * of timing_state, which is the same with it on and off */
static PyObject *PyMachine_entry_place_taken(PyMachine *self, PyObject *noargs) {
    (void)noargs;
    SELF_M;
    return PyLong_FromLongLong(m->entry_place_taken);
}

static PyObject *PyMachine_onchip_state(PyMachine *self, PyObject *noargs) {
    (void)noargs;
    SELF_M;
    Timer *t0 = &m->oc.timers[0], *t1 = &m->oc.timers[1];
    Dma *d = &m->oc.dma;
    return Py_BuildValue("{sksks(kkkLi)s(kkkLi)s(kkkkL)}",
                         "bus_control", (unsigned long)m->oc.bus_control,
                         "now", (unsigned long)m->s.now,
                         "timer0", (unsigned long)t0->gcr, (unsigned long)t0->period, (unsigned long)t0->c0, t0->t0, t0->running,
                         "timer1", (unsigned long)t1->gcr, (unsigned long)t1->period, (unsigned long)t1->c0, t1->t0, t1->running,
                         "dma", (unsigned long)d->control, (unsigned long)d->source, (unsigned long)d->dest,
                         (unsigned long)d->count, d->transfers);
}

static PyObject *PyMachine_get_pc(PyMachine *self, void *c) { (void)c; return PyLong_FromUnsignedLong(self->m->pc); }
static int PyMachine_set_pc(PyMachine *self, PyObject *v, void *c) {
    (void)c;
    unsigned long x = PyLong_AsUnsignedLong(v);
    if (PyErr_Occurred()) return -1;
    self->m->pc = (uint32_t)(x & ADDRESS_MASK);
    attention(self->m);
    return 0;
}
static PyObject *PyMachine_get_cycles(PyMachine *self, void *c) { (void)c; return PyLong_FromLongLong(self->m->cycles); }
static int PyMachine_set_cycles(PyMachine *self, PyObject *v, void *c) {
    (void)c;
    long long x = PyLong_AsLongLong(v);
    if (PyErr_Occurred()) return -1;
    self->m->cycles = x;
    return 0;
}
static PyObject *PyMachine_get_instructions(PyMachine *self, void *c) { (void)c; return PyLong_FromLongLong(self->m->instructions); }
static PyObject *PyMachine_get_now(PyMachine *self, void *c) { (void)c; return PyLong_FromLongLong(self->m->s.now); }

static PyObject *PyMachine_set_event_callback(PyMachine *self, PyObject *args) {
    PyObject *cb;
    if (!PyArg_ParseTuple(args, "O", &cb)) return NULL;
    Py_XDECREF(self->event_cb);
    Py_INCREF(cb);
    self->event_cb = cb;
    self->m->py_event = cb;
    Py_RETURN_NONE;
}

static PyObject *PyMachine_schedule(PyMachine *self, PyObject *args) {
    SELF_M;
    long long cycle, key;
    if (!PyArg_ParseTuple(args, "LL", &cycle, &key)) return NULL;
    int64_t h = m_sched_at(m, cycle, EV_PYTHON, 0, key);
    return Py_BuildValue("(LL)", h, m->s.ev[h & 0xFFFFFFFF].cycle);
}

static PyObject *PyMachine_cancel(PyMachine *self, PyObject *args) {
    long long h;
    if (!PyArg_ParseTuple(args, "L", &h)) return NULL;
    sched_cancel(&self->m->s, h);
    Py_RETURN_NONE;
}

static PyObject *PyMachine_set_now(PyMachine *self, PyObject *args) {
    long long now;
    if (!PyArg_ParseTuple(args, "L", &now)) return NULL;
    self->m->s.now = now;
    Py_RETURN_NONE;
}

static PyObject *PyMachine_next_event(PyMachine *self, PyObject *noargs) {
    (void)noargs;
    return PyLong_FromLongLong(sched_next(&self->m->s));
}

static PyObject *PyMachine_run_due(PyMachine *self, PyObject *args) {
    SELF_M;
    long long c;
    if (!PyArg_ParseTuple(args, "L", &c)) return NULL;
    jmp_buf jb; jmp_buf *saved = m->fault; m->fault = &jb;
    if (setjmp(jb)) { m->fault = saved; PyErr_SetString(PyExc_RuntimeError, m->halt_detail); return NULL; }
    run_due(m, c);
    m->fault = saved;
    Py_RETURN_NONE;
}

/* ---- the board (peripherals/cboard.py builds it) ----------------------------------------- */
#define NEED_BOARD if (!m->board) { PyErr_SetString(PyExc_RuntimeError, "no board"); return NULL; }

static PyObject *Pb_init(PyMachine *self, PyObject *args) {
    SELF_M;
    long long tpc, tps; int open_name; unsigned long open_fill; double unconnected, no_trace;
    if (!PyArg_ParseTuple(args, "LLikdd", &tpc, &tps, &open_name, &open_fill, &unconnected, &no_trace))
        return NULL;
    if (board_init(m, tpc, tps) < 0) { PyErr_SetString(PyExc_RuntimeError, "board already built"); return NULL; }
    B->open_name = open_name; B->open_fill = (uint32_t)open_fill;
    B->unconnected_volts = unconnected; B->no_trace_volts = no_trace;
    self->keep = PyList_New(0);
    Py_RETURN_NONE;
}

static PyObject *Pb_line(PyMachine *self, PyObject *args) {
    SELF_M; NEED_BOARD;
    int id; PyObject *pins;
    if (!PyArg_ParseTuple(args, "iO!", &id, &PyTuple_Type, &pins)) return NULL;
    if (id < 0 || id >= 64) { PyErr_SetString(PyExc_IndexError, "line"); return NULL; }
    if (id >= B->nblines) B->nblines = id + 1;
    Py_ssize_t n = PyTuple_Size(pins);
    for (Py_ssize_t i = 0; i < n && i < 4; i++) B->bpins[id][i] = (int)PyLong_AsLong(PyTuple_GetItem(pins, i));
    B->nbpins[id] = (int)(n < 4 ? n : 4);
    Py_RETURN_NONE;
}

static PyObject *Pb_reg(PyMachine *self, PyObject *args) {
    SELF_M; NEED_BOARD;
    int kind, index;
    if (!PyArg_ParseTuple(args, "ii", &kind, &index)) return NULL;
    int id = B->nregs++;
    B->regs[id].kind = kind; B->regs[id].index = index;
    return PyLong_FromLong(id);
}

static PyObject *Pb_baud(PyMachine *self, PyObject *args) {
    SELF_M; NEED_BOARD;
    int name; long long osc, osc_ticks; unsigned long latch, fill;
    if (!PyArg_ParseTuple(args, "iLLkk", &name, &osc, &osc_ticks, &latch, &fill)) return NULL;
    return PyLong_FromLong(board_add_baud(m, name, osc, osc_ticks, (uint32_t)latch, (uint32_t)fill));
}

static PyObject *Pb_usart(PyMachine *self, PyObject *args) {
    SELF_M; NEED_BOARD;
    int name, baud, cts, dsr, irf, hbits, hpar; unsigned long da, ca, fill;
    long long recovery, hclock, hcell, hstop; int64_t ta[3], tb[3]; int lines[4];
    long long a0, a1, a2, b0, b1, b2;
    if (!PyArg_ParseTuple(args, "ikkikLiii(LLL)(LLL)LiiLL(iiii)", &name, &da, &ca, &baud, &fill,
                          &recovery, &cts, &dsr, &irf, &a0, &a1, &a2, &b0, &b1, &b2, &hclock,
                          &hbits, &hpar, &hcell, &hstop, &lines[0], &lines[1], &lines[2], &lines[3]))
        return NULL;
    ta[0] = a0; ta[1] = a1; ta[2] = a2; tb[0] = b0; tb[1] = b1; tb[2] = b2;
    int k = board_add_usart(m, name, (uint32_t)da, (uint32_t)ca, baud, (uint32_t)fill, recovery,
                            cts, dsr, irf, ta, tb, hclock, hbits, hpar, hcell, hstop, lines);
    return PyLong_FromLong(k);
}

static PyObject *Pb_mux(PyMachine *self, PyObject *args) {
    SELF_M; NEED_BOARD;
    int name; unsigned long fill; double tt, ron, cl; PyObject *inputs;
    if (!PyArg_ParseTuple(args, "ikdddO!", &name, &fill, &tt, &ron, &cl, &PyTuple_Type, &inputs)) return NULL;
    int k = B->nmux++;
    Mux *x = &B->mux[k];
    memset(x, 0, sizeof *x);
    x->name = name; x->fill = (uint32_t)fill; x->t_transition = tt; x->r_on = ron; x->c_load = cl;
    for (Py_ssize_t i = 0; i < PyTuple_Size(inputs) && i < 16; i++) {
        int kind, column; double volts, rs;
        if (!PyArg_ParseTuple(PyTuple_GetItem(inputs, i), "iidd", &kind, &column, &volts, &rs)) return NULL;
        x->inputs[i].kind = kind; x->inputs[i].column = column; x->inputs[i].volts = volts;
        x->inputs[i].r_source = rs;
    }
    return PyLong_FromLong(k);
}

static PyObject *Pb_adc(PyMachine *self, PyObject *args) {
    SELF_M; NEED_BOARD;
    int name, mux, twos, line, logging; unsigned long fill, da, sa; double lsb, bottom, under, over;
    long long conv;
    if (!PyArg_ParseTuple(args, "ikkkiddddiLii", &name, &fill, &da, &sa, &mux, &lsb, &bottom, &under,
                          &over, &twos, &conv, &line, &logging)) return NULL;
    int k = B->nadc++;
    Adc *a = &B->adc[k];
    memset(a, 0, sizeof *a);
    a->name = name; a->fill = (uint32_t)fill; a->data_addr = (uint32_t)da; a->start_addr = (uint32_t)sa;
    a->mux = mux; a->lsb = lsb; a->bottom = bottom; a->under_at = under; a->over_at = over;
    a->twos = twos; a->conv_cycles = conv; a->line_id = line; a->logging = logging; a->ev = -1;
    adc_set_dav_line(m, k);
    return PyLong_FromLong(k);
}

static PyObject *Pb_status(PyMachine *self, PyObject *args) {
    SELF_M; NEED_BOARD;
    int name; unsigned long fill; PyObject *bits;
    if (!PyArg_ParseTuple(args, "ikO!", &name, &fill, &PyTuple_Type, &bits)) return NULL;
    int k = B->nstatus++;
    StatusPort *p = &B->status[k];
    memset(p, 0, sizeof *p);
    p->name = name; p->fill = (uint32_t)fill;
    for (Py_ssize_t i = 0; i < PyTuple_Size(bits) && i < 32; i++) {
        int bit, sig, dev;
        if (!PyArg_ParseTuple(PyTuple_GetItem(bits, i), "iii", &bit, &sig, &dev)) return NULL;
        p->bits[i] = bit; p->sig[i] = sig; p->dev[i] = dev; p->nbits++;
    }
    return PyLong_FromLong(k);
}

static PyObject *Pb_led(PyMachine *self, PyObject *args) {
    SELF_M; NEED_BOARD;
    int name; unsigned long fill, mask, value;
    if (!PyArg_ParseTuple(args, "ikkk", &name, &fill, &mask, &value)) return NULL;
    int k = B->nled++;
    LedPort *p = &B->led[k];
    memset(p, 0, sizeof *p);
    p->name = name; p->fill = (uint32_t)fill; p->mask = (uint32_t)mask; p->value = (uint32_t)value & (uint32_t)mask;
    return PyLong_FromLong(k);
}

static PyObject *Pb_apply_lines(PyMachine *self, PyObject *noargs) {
    (void)noargs;
    SELF_M; NEED_BOARD;
    board_apply_lines(m);
    Py_RETURN_NONE;
}

/* the trace: t and the sensor columns as float64 buffers; first_sample: TRACE_TIME_ORIGIN */
static PyObject *Pb_trace(PyMachine *self, PyObject *args) {
    SELF_M; NEED_BOARD;
    PyObject *t, *cols; int first_sample;
    if (!PyArg_ParseTuple(args, "OO!p", &t, &PyTuple_Type, &cols, &first_sample)) return NULL;
    Py_buffer bt;
    if (PyObject_GetBuffer(t, &bt, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) return NULL;
    int64_t n = (int64_t)(bt.len / (Py_ssize_t)sizeof(double));
    const double *tv = bt.buf;
    PyBuffer_Release(&bt);
    if (n < 2) { PyErr_SetString(PyExc_ValueError, "a trace needs two samples"); return NULL; }
    PyList_Append(self->keep, t);
    B->nsamplers = 0;
    for (Py_ssize_t i = 0; i < PyTuple_Size(cols) && i < 16; i++) {
        PyObject *c = PyTuple_GetItem(cols, i);
        Py_buffer bc;
        if (PyObject_GetBuffer(c, &bc, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) return NULL;
        if (bc.len != (Py_ssize_t)(n * (int64_t)sizeof(double))) {
            PyBuffer_Release(&bc);
            PyErr_SetString(PyExc_ValueError, "column length"); return NULL;
        }
        Sampler *s = &B->samplers[B->nsamplers++];
        s->t = tv; s->x = bc.buf; s->n = n; s->i = 0;
        PyBuffer_Release(&bc);
        PyList_Append(self->keep, c);
    }
    B->has_trace = 1;
    B->first_sample = first_sample;
    B->trace_t0 = tv[0]; B->trace_t1 = tv[n - 1];
    Py_RETURN_NONE;
}

/* HostTransmitter.feed: the whole pending queue (ticks, cycle, byte), sorted by the caller */
static PyObject *Pb_feed(PyMachine *self, PyObject *args) {
    SELF_M; NEED_BOARD;
    int host; PyObject *items;
    if (!PyArg_ParseTuple(args, "iO!", &host, &PyList_Type, &items)) return NULL;
    HostTx *h = &B->htx[B->hosts[host].tx];
    Py_ssize_t n = PyList_Size(items);
    h->ticks = realloc(h->ticks, (size_t)(n + 1) * sizeof(int64_t));
    h->cycles = realloc(h->cycles, (size_t)(n + 1) * sizeof(int64_t));
    h->bytes = realloc(h->bytes, (size_t)(n + 1));
    for (Py_ssize_t i = 0; i < n; i++) {
        long long tk, cy; int b;
        if (!PyArg_ParseTuple(PyList_GetItem(items, i), "LLi", &tk, &cy, &b)) return NULL;
        h->ticks[i] = tk; h->cycles[i] = cy; h->bytes[i] = (uint8_t)b;
    }
    h->n = (int)n; h->next = 0;
    htx_plan(m, B->hosts[host].tx);
    Py_RETURN_NONE;
}

/* board_feed of the pending queue grown by words in order, without handing the queue over
 * again: the `drop` bytes sent since the last feed (what board_feed_next said: checked) leave
 * the front, then each (ticks, cycle, bytes) word's bytes are appended at its tick and cycle.
 * The queue is then what board_feed(pending + the words' bytes) would have made it. */
static PyObject *Pb_feed_append(PyMachine *self, PyObject *args) {
    SELF_M; NEED_BOARD;
    int host, drop; PyObject *words;
    if (!PyArg_ParseTuple(args, "iiO!", &host, &drop, &PyList_Type, &words)) return NULL;
    HostTx *h = &B->htx[B->hosts[host].tx];
    if (drop != h->next) {
        PyErr_Format(PyExc_ValueError, "host end %d: %d fed bytes sent, not %d", host, h->next,
                     drop);
        return NULL;
    }
    Py_ssize_t nw = PyList_GET_SIZE(words);
    int64_t add = 0;
    for (Py_ssize_t i = 0; i < nw; i++) {           /* checked whole before the queue changes */
        PyObject *w = PyList_GET_ITEM(words, i);
        if (!PyTuple_Check(w) || PyTuple_GET_SIZE(w) != 3 ||
                !PyBytes_Check(PyTuple_GET_ITEM(w, 2))) {
            PyErr_SetString(PyExc_TypeError, "board_feed_append: (ticks, cycle, bytes) words");
            return NULL;
        }
        PyLong_AsLongLong(PyTuple_GET_ITEM(w, 0));
        PyLong_AsLongLong(PyTuple_GET_ITEM(w, 1));
        if (PyErr_Occurred()) return NULL;
        add += PyBytes_GET_SIZE(PyTuple_GET_ITEM(w, 2));
    }
    int64_t keep = h->n - h->next, n = keep + add;
    if (n >= INT32_MAX) return PyErr_NoMemory();
    if (h->next && keep) {
        memmove(h->ticks, h->ticks + h->next, (size_t)keep * sizeof(int64_t));
        memmove(h->cycles, h->cycles + h->next, (size_t)keep * sizeof(int64_t));
        memmove(h->bytes, h->bytes + h->next, (size_t)keep);
    }
    h->ticks = realloc(h->ticks, (size_t)(n + 1) * sizeof(int64_t));
    h->cycles = realloc(h->cycles, (size_t)(n + 1) * sizeof(int64_t));
    h->bytes = realloc(h->bytes, (size_t)(n + 1));
    int64_t k = keep;
    for (Py_ssize_t i = 0; i < nw; i++) {
        PyObject *w = PyList_GET_ITEM(words, i);
        int64_t tk = PyLong_AsLongLong(PyTuple_GET_ITEM(w, 0));
        int64_t cy = PyLong_AsLongLong(PyTuple_GET_ITEM(w, 1));
        PyObject *b = PyTuple_GET_ITEM(w, 2);
        const uint8_t *p = (const uint8_t *)PyBytes_AS_STRING(b);
        for (Py_ssize_t j = 0, len = PyBytes_GET_SIZE(b); j < len; j++, k++) {
            h->ticks[k] = tk; h->cycles[k] = cy; h->bytes[k] = p[j];
        }
    }
    h->n = (int)n; h->next = 0;
    htx_plan(m, B->hosts[host].tx);
    Py_RETURN_NONE;
}

static PyObject *Pb_feed_next(PyMachine *self, PyObject *args) {
    SELF_M; NEED_BOARD;
    int host;
    if (!PyArg_ParseTuple(args, "i", &host)) return NULL;
    HostTx *h = &B->htx[B->hosts[host].tx];
    return Py_BuildValue("(iiL)", h->next, h->n, h->nsent);
}

/* the host end's decoded characters from index `start` on, as four byte strings: the times
 * (float64 seconds: (stop sample + half a cell) / T, serialline.py HostEnd._on_char, rounded as
 * Python's int / int), the values, framing and parity errors (one byte each) */
/* characters read by Python before the compiled host end moves the rest to the front (our
 * choice: a few pages of them, so a long run's reads cost little and hold little) */
#define RX_FREE_AFTER 4096

static PyObject *Pb_received(PyMachine *self, PyObject *args) {
    SELF_M; NEED_BOARD;
    int host; long long start, half;
    if (!PyArg_ParseTuple(args, "iLL", &host, &start, &half)) return NULL;
    host_catch_up(m, host);
    Host *h = &B->hosts[host];
    if (start < 0) start = 0;
    if (start < h->rx_base) {
        PyErr_Format(PyExc_ValueError, "host end %d: characters before %lld were handed over "
                     "already", host, (long long)h->rx_base);
        return NULL;
    }
    int64_t n = start < h->nrx ? h->nrx - start : 0;
    PyObject *times = PyBytes_FromStringAndSize(NULL, (Py_ssize_t)(n * 8));
    PyObject *vals = PyBytes_FromStringAndSize(NULL, (Py_ssize_t)n);
    PyObject *fe = PyBytes_FromStringAndSize(NULL, (Py_ssize_t)n);
    PyObject *pe = PyBytes_FromStringAndSize(NULL, (Py_ssize_t)n);
    if (!times || !vals || !fe || !pe) return NULL;
    double *tp = (double *)PyBytes_AS_STRING(times);
    char *vp = PyBytes_AS_STRING(vals), *fp = PyBytes_AS_STRING(fe), *pp = PyBytes_AS_STRING(pe);
    for (int64_t i = 0; i < n; i++) {
        RxChar *c = &h->rx[start + i - h->rx_base];
        tp[i] = exact_ratio(c->stop + half, B->ticks_per_s);
        vp[i] = (char)c->value; fp[i] = (char)c->fe; pp[i] = (char)c->pe;
    }
    if (start <= h->rx_read) h->rx_read = h->nrx;       /* read on from where it was */
    if (h->rx_read - h->rx_base >= RX_FREE_AFTER) {    /* Python holds them: free the room */
        int64_t drop = h->rx_read - h->rx_base;
        memmove(h->rx, h->rx + drop, (size_t)(h->nrx - h->rx_read) * sizeof(RxChar));
        h->rx_base = h->rx_read;
    }
    return Py_BuildValue("(NNNN)", times, vals, fe, pe);
}

static PyObject *Pb_exact_ratio(PyObject *mod, PyObject *args) {
    (void)mod;
    long long a, b;
    if (!PyArg_ParseTuple(args, "LL", &a, &b)) return NULL;
    return PyFloat_FromDouble(exact_ratio(a, b));
}

static PyObject *Pb_leds(PyMachine *self, PyObject *args) {
    SELF_M; NEED_BOARD;
    int k; long long start = 0;
    if (!PyArg_ParseTuple(args, "i|L", &k, &start)) return NULL;
    LedPort *p = &B->led[k];
    if (start < 0) start = 0;
    PyObject *l = PyList_New(start < p->nlog ? p->nlog - start : 0);
    for (int64_t i = start; i < p->nlog; i++)
        PyList_SET_ITEM(l, i - start, Py_BuildValue("(LL)", p->log[i][0], p->log[i][1]));
    if (start <= p->log_read) p->log_read = p->nlog;
    return l;
}

static PyObject *Pb_adc_log(PyMachine *self, PyObject *args) {
    SELF_M; NEED_BOARD;
    int k; long long start;
    if (!PyArg_ParseTuple(args, "iL", &k, &start)) return NULL;
    Adc *a = &B->adc[k];
    if (start < 0) start = 0;
    PyObject *l = PyList_New(start < a->nlog ? a->nlog - start : 0);
    for (int64_t i = start; i < a->nlog; i++) {
        struct AdcLog *e = &a->log[i];
        PyList_SET_ITEM(l, i - start, Py_BuildValue("(LidiO)", e->cycle, (int)e->input, e->volts,
                                                    (int)e->word, e->otr ? Py_True : Py_False));
    }
    if (start <= a->log_read) a->log_read = a->nlog;
    return l;
}

static PyObject *Pb_catch_up(PyMachine *self, PyObject *noargs) {
    (void)noargs;
    SELF_M; NEED_BOARD;
    for (int i = 0; i < B->nhosts; i++) host_catch_up(m, i);
    Py_RETURN_NONE;
}

/* waveforms (frontend/vcd.py): probing on/off; the record so far (bytes of (tick, sig, value)
 * rows, int64/int32/int32) handed over and cleared; a serial line's steps up to a tick (or its
 * receiver's horizon, if earlier, unless horizon=False at the run's end: the tick returned) handed
 * over (the last one stays: the level from then on); a UART's (tx line, rx line) */
static PyObject *Pb_probe(PyMachine *self, PyObject *args) {
    SELF_M; NEED_BOARD;
    int on;
    if (!PyArg_ParseTuple(args, "p", &on)) return NULL;
    if (on && !B->probing) {            /* the levels it starts from */
        B->probing = 1;
        for (int i = 0; i < B->nborder; i++) probe(m, PK_LINE, B->border[i], B->blevel[B->border[i]]);
        for (int k = 0; k < B->nmux; k++) probe(m, PK_MUX, k, B->mux[k].input_no | B->mux[k].enabled << 4);
        for (int k = 0; k < B->nadc; k++) probe(m, PK_ADC, k, B->adc[k].busy);
        probe(m, PK_IOF, 0, (int32_t)(m->r[24] & 0xFFFFFFFF));
    }
    B->probing = on;
    Py_RETURN_NONE;
}

static PyObject *Pb_take_probes(PyMachine *self, PyObject *noargs) {
    (void)noargs;
    SELF_M; NEED_BOARD;
    PyObject *out = PyBytes_FromStringAndSize(NULL, (Py_ssize_t)B->nprobe * 16);
    if (!out) return NULL;
    char *p = PyBytes_AS_STRING(out);
    for (int64_t i = 0; i < B->nprobe; i++) {
        memcpy(p + 16 * i, &B->probe[i].tick, 8);
        memcpy(p + 16 * i + 8, &B->probe[i].sig, 4);
        memcpy(p + 16 * i + 12, &B->probe[i].value, 4);
    }
    B->nprobe = 0;
    return out;
}

static PyObject *Pb_take_line(PyMachine *self, PyObject *args) {
    SELF_M; NEED_BOARD;
    int li; long long until; int horizon = 1;
    if (!PyArg_ParseTuple(args, "iL|p", &li, &until, &horizon)) return NULL;
    if (li < 0 || li >= B->nlines) { PyErr_SetString(PyExc_IndexError, "no such line"); return NULL; }
    /* the lazy host ends decode up to now first; a receiver still needs the steps from its
     * horizon (where it hunts for the next start bit) on: only the ones before it go */
    for (int i = 0; i < B->nhosts; i++) host_catch_up(m, i);
    Line *l = &B->lines[li];
    if (horizon && l->has_horizon && l->horizon < until) until = l->horizon;
    /* the data waveform only: a break (the b steps) is not used by this board's devices */
    int n = bisect_right(&l->d, (int64_t)until);
    PyObject *t = PyBytes_FromStringAndSize((const char *)l->d.t, (Py_ssize_t)n * 8);
    PyObject *v = PyBytes_FromStringAndSize((const char *)l->d.v, (Py_ssize_t)n);
    if (n > 1) {
        memmove(l->d.t, l->d.t + n - 1, (size_t)(l->d.n - n + 1) * sizeof(int64_t));
        memmove(l->d.v, l->d.v + n - 1, (size_t)(l->d.n - n + 1));
        l->d.n -= n - 1;
    }
    return Py_BuildValue("(NNL)", t, v, (long long)until);
}

static PyObject *Pb_usart_lines(PyMachine *self, PyObject *args) {
    SELF_M; NEED_BOARD;
    int k;
    if (!PyArg_ParseTuple(args, "i", &k)) return NULL;
    if (k < 0 || k >= B->nus) { PyErr_SetString(PyExc_IndexError, "no such UART"); return NULL; }
    return Py_BuildValue("(ii)", B->us[k].tx_line, B->us[k].rx_line);
}

static PyObject *Pb_device_state(PyMachine *self, PyObject *args) {
    SELF_M; NEED_BOARD;
    const char *kind; int k;
    if (!PyArg_ParseTuple(args, "si", &kind, &k)) return NULL;
    if (!strcmp(kind, "usart")) {
        Usart *u = &B->us[k];
        return Py_BuildValue("{sisisIsisIsIsIsisisisi}", "expect", u->expect, "factor", u->factor,
                             "cmd", u->cmd, "has_holding", u->has_holding, "holding", u->holding,
                             "rx_buf", u->rx_buf, "st", u->st, "data_bits", u->data_bits,
                             "parity", u->parity, "stop_code", u->stop_code, "has_plan", u->has_plan);
    }
    if (!strcmp(kind, "adc")) {
        Adc *a = &B->adc[k];
        return Py_BuildValue("{sisisisIsL}", "busy", a->busy, "dav", a->dav, "otr", a->otr,
                             "word", a->word, "conversions", a->nlog);
    }
    if (!strcmp(kind, "mux")) {
        Mux *x = &B->mux[k];
        return Py_BuildValue("{sisisdsdsd}", "input_no", x->input_no, "enabled", x->enabled,
                             "t_switch", x->t_switch, "v_hold", x->v_hold, "step_v", x->step_v);
    }
    if (!strcmp(kind, "baud")) {
        Baud *b = &B->baud[k];
        return Py_BuildValue("{sIsLsL}", "latch", b->latch, "origin_ticks", b->origin_ticks,
                             "period_ticks", b->period_ticks);
    }
    if (!strcmp(kind, "led")) return Py_BuildValue("{sI}", "value", B->led[k].value);
    if (!strcmp(kind, "line")) return Py_BuildValue("{si}", "level", B->blevel[k]);
    if (!strcmp(kind, "switches"))      /* the board's fast paths: on, and how often taken */
        return Py_BuildValue("{sisLsisL}", "line_walk", B->line_walk,
                             "line_walk_taken", (long long)B->line_walk_taken,
                             "host_check", B->host_check,
                             "host_check_taken", (long long)B->host_check_taken);
    PyErr_SetString(PyExc_KeyError, kind);
    return NULL;
}

#undef BOARD_METHODS
#define BOARD_METHODS \
    {"board_init", (PyCFunction)Pb_init, METH_VARARGS, NULL}, \
    {"board_line", (PyCFunction)Pb_line, METH_VARARGS, NULL}, \
    {"board_reg", (PyCFunction)Pb_reg, METH_VARARGS, NULL}, \
    {"board_baud", (PyCFunction)Pb_baud, METH_VARARGS, NULL}, \
    {"board_usart", (PyCFunction)Pb_usart, METH_VARARGS, NULL}, \
    {"board_mux", (PyCFunction)Pb_mux, METH_VARARGS, NULL}, \
    {"board_adc", (PyCFunction)Pb_adc, METH_VARARGS, NULL}, \
    {"board_status", (PyCFunction)Pb_status, METH_VARARGS, NULL}, \
    {"board_led", (PyCFunction)Pb_led, METH_VARARGS, NULL}, \
    {"board_apply_lines", (PyCFunction)Pb_apply_lines, METH_NOARGS, NULL}, \
    {"board_trace", (PyCFunction)Pb_trace, METH_VARARGS, NULL}, \
    {"board_feed", (PyCFunction)Pb_feed, METH_VARARGS, NULL}, \
    {"board_feed_append", (PyCFunction)Pb_feed_append, METH_VARARGS, NULL}, \
    {"board_feed_next", (PyCFunction)Pb_feed_next, METH_VARARGS, NULL}, \
    {"board_received", (PyCFunction)Pb_received, METH_VARARGS, NULL}, \
    {"board_leds", (PyCFunction)Pb_leds, METH_VARARGS, NULL}, \
    {"board_adc_log", (PyCFunction)Pb_adc_log, METH_VARARGS, NULL}, \
    {"board_catch_up", (PyCFunction)Pb_catch_up, METH_NOARGS, NULL}, \
    {"board_device_state", (PyCFunction)Pb_device_state, METH_VARARGS, NULL}, \
    {"board_probe", (PyCFunction)Pb_probe, METH_VARARGS, NULL}, \
    {"board_take_probes", (PyCFunction)Pb_take_probes, METH_NOARGS, NULL}, \
    {"board_take_line", (PyCFunction)Pb_take_line, METH_VARARGS, NULL}, \
    {"board_usart_lines", (PyCFunction)Pb_usart_lines, METH_VARARGS, NULL},

/* the whole machine as bytes (snapshot.c): save_state(logs=True, canonical=False); logs=False
 * leaves out what Python drains; canonical=True gives the state hash's form (not loadable) */
static PyObject *PyMachine_save_state(PyMachine *self, PyObject *args) {
    SELF_M;
    int logs = 1, canonical = 0;
    if (!PyArg_ParseTuple(args, "|pp", &logs, &canonical)) return NULL;
    Wr w = {0};
    if (machine_save(m, &w, logs, canonical) < 0) { free(w.p); return PyErr_NoMemory(); }
    PyObject *b = PyBytes_FromStringAndSize((const char *)w.p, (Py_ssize_t)w.n);
    free(w.p);
    return b;
}

static PyObject *PyMachine_load_state(PyMachine *self, PyObject *args) {
    SELF_M;
    Py_buffer buf;
    if (!PyArg_ParseTuple(args, "y*", &buf)) return NULL;
    const char *e = machine_load(m, (const uint8_t *)buf.buf, (size_t)buf.len);
    PyBuffer_Release(&buf);
    if (e) { PyErr_Format(PyExc_ValueError, "machine state: %s", e); return NULL; }
    Py_RETURN_NONE;
}

static PyMethodDef PyMachine_methods[] = {
    {"map", (PyCFunction)PyMachine_map, METH_VARARGS, NULL},
    {"poke", (PyCFunction)PyMachine_poke, METH_VARARGS, NULL},
    {"peek", (PyCFunction)PyMachine_peek, METH_VARARGS, NULL},
    {"read", (PyCFunction)PyMachine_read, METH_VARARGS, NULL},
    {"write", (PyCFunction)PyMachine_write, METH_VARARGS, NULL},
    {"regs", (PyCFunction)PyMachine_get_regs, METH_NOARGS, NULL},
    {"set_reg", (PyCFunction)PyMachine_set_reg, METH_VARARGS, NULL},
    {"reset", (PyCFunction)PyMachine_reset, METH_NOARGS, NULL},
    {"set_timing", (PyCFunction)PyMachine_set_timing, METH_VARARGS, NULL},
    {"run", (PyCFunction)PyMachine_run, METH_VARARGS, NULL},
    {"step", (PyCFunction)PyMachine_step, METH_NOARGS, NULL},
    {"set_pin", (PyCFunction)PyMachine_set_pin, METH_VARARGS, NULL},
    {"request_interrupt", (PyCFunction)PyMachine_request_interrupt, METH_VARARGS, NULL},
    {"timing_totals", (PyCFunction)PyMachine_timing_totals, METH_NOARGS, NULL},
    {"last_causes", (PyCFunction)PyMachine_last_causes, METH_NOARGS, NULL},
    {"timing_state", (PyCFunction)PyMachine_timing_state, METH_NOARGS, NULL},
    {"timeline", (PyCFunction)PyMachine_timeline, METH_VARARGS, NULL},
    {"steady_ext_taken", (PyCFunction)PyMachine_steady_ext_taken, METH_NOARGS, NULL},
    {"entry_place_taken", (PyCFunction)PyMachine_entry_place_taken, METH_NOARGS, NULL},
    {"reports", (PyCFunction)PyMachine_reports, METH_NOARGS, NULL},
    {"take_log", (PyCFunction)PyMachine_take_log, METH_NOARGS, NULL},
    {"take_log_bytes", (PyCFunction)PyMachine_take_log_bytes, METH_NOARGS, NULL},
    {"take_accesses", (PyCFunction)PyMachine_take_accesses, METH_NOARGS, NULL},
    {"take_profile", (PyCFunction)PyMachine_take_profile, METH_NOARGS, NULL},
    {"set_breakpoint", (PyCFunction)PyMachine_set_breakpoint, METH_VARARGS, NULL},
    {"state", (PyCFunction)PyMachine_state, METH_NOARGS, NULL},
    {"save_state", (PyCFunction)PyMachine_save_state, METH_VARARGS, NULL},
    {"load_state", (PyCFunction)PyMachine_load_state, METH_VARARGS, NULL},
    {"set_flag", (PyCFunction)PyMachine_set_flag, METH_VARARGS, NULL},
    {"predecode_c", (PyCFunction)PyMachine_predecode_c, METH_VARARGS, NULL},
    {"onchip_state", (PyCFunction)PyMachine_onchip_state, METH_NOARGS, NULL},
    {"next_event", (PyCFunction)PyMachine_next_event, METH_NOARGS, NULL},
    {"set_event_callback", (PyCFunction)PyMachine_set_event_callback, METH_VARARGS, NULL},
    {"schedule", (PyCFunction)PyMachine_schedule, METH_VARARGS, NULL},
    {"cancel", (PyCFunction)PyMachine_cancel, METH_VARARGS, NULL},
    {"set_now", (PyCFunction)PyMachine_set_now, METH_VARARGS, NULL},
    {"run_due", (PyCFunction)PyMachine_run_due, METH_VARARGS, NULL},
    BOARD_METHODS
    {NULL, NULL, 0, NULL}
};

static PyGetSetDef PyMachine_getset[] = {
    {"pc", (getter)PyMachine_get_pc, (setter)PyMachine_set_pc, NULL, NULL},
    {"cycles", (getter)PyMachine_get_cycles, (setter)PyMachine_set_cycles, NULL, NULL},
    {"instructions", (getter)PyMachine_get_instructions, NULL, NULL, NULL},
    {"now", (getter)PyMachine_get_now, NULL, NULL, NULL},
    {NULL, NULL, NULL, NULL, NULL}
};

static PyTypeObject PyMachineType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "emulator._c31.Machine",
    .tp_basicsize = sizeof(PyMachine),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC,
    .tp_traverse = (traverseproc)PyMachine_traverse,
    .tp_clear = (inquiry)PyMachine_clear,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)PyMachine_init,
    .tp_dealloc = (destructor)PyMachine_dealloc,
    .tp_methods = PyMachine_methods,
    .tp_getset = PyMachine_getset,
};

static PyMethodDef module_methods[] = {
    {"set_layout", set_layout, METH_VARARGS, NULL},
    {"exact_ratio", Pb_exact_ratio, METH_VARARGS, NULL},
    {NULL, NULL, 0, NULL}
};

static struct PyModuleDef moddef = {PyModuleDef_HEAD_INIT, "emulator._c31", NULL, -1, module_methods,
                                    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__c31(void) {
    if (PyType_Ready(&PyMachineType) < 0) return NULL;
    PyObject *mod = PyModule_Create(&moddef);
    if (!mod) return NULL;
    Py_INCREF(&PyMachineType);
    PyModule_AddObject(mod, "Machine", (PyObject *)&PyMachineType);
    PyModule_AddStringConstant(mod, "TABLE_HASH", C31_TABLE_HASH);
#ifdef C31_SOURCE_HASH
    PyModule_AddStringConstant(mod, "SOURCE_HASH", C31_SOURCE_HASH);
#endif
    PyModule_AddIntConstant(mod, "NUM_HANDLERS", C31_NUM_HANDLERS);
    PyModule_AddIntConstant(mod, "SIZEOF_OP", (int)sizeof(Op));
    return mod;
}
