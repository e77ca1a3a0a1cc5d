/* The compiled core: machine state (CPU, memory, timing model, on-chip peripherals, scheduler).
 *
 * Everything here mirrors a Python class of the reference implementation, field for field:
 *   CPU registers and run state      emulator/cpu.py   CPU
 *   memory regions and pages         emulator/bus.py   Bus
 *   timing model                     emulator/timing.py TimingModel, InstructionCache
 *   timers, DMA, bus control         emulator/onchip.py
 *   event queue                      emulator/sched.py Scheduler
 * and tests/emulator/test_ccore_lockstep.py runs both implementations side by side.  The state is
 * plain data (no pointers into Python objects) so a machine can be copied for snapshots.
 */
#ifndef C31_CORE_H
#define C31_CORE_H

#include <stdint.h>
#include <string.h>
#include <setjmp.h>
#include "gen_consts.h"
#include "fpu.h"

#define PAGE_WORDS (1u << PAGE_BITS)
#define PAGE_MASK (PAGE_WORDS - 1)
#define NUM_PAGES ((ADDRESS_MASK + 1) >> PAGE_BITS)
#define NEVER (((int64_t)1) << 62)
#define RCACHE 256                      /* region_at's cache (a power of two) */
#define TINFO_CACHE 64                   /* Machine.tinfo_addr: a power of two */

/* ---- predecoded instructions ------------------------------------------------------------ */
typedef struct {
    uint8_t reg;      /* register number (reg fields) */
    uint8_t mode;     /* indirect: modification field 0x00-0x19 */
    uint8_t ar;       /* indirect: AR number */
    uint8_t disp;     /* indirect: displacement */
    uint32_t val;     /* immediate as an integer (32-bit pattern), direct address, target */
    uint64_t fval;    /* immediate as a 40-bit float */
} Opnd;


typedef struct {
    uint16_t h;        /* handler id (gen_ops.h); 0 = not decoded */
    uint8_t cycles;    /* base cycles (Form.cycles) */
    uint8_t cond;      /* condition code, 0 when none */
    uint8_t flags;
    uint8_t uses;      /* timing: register groups used in decode */
    uint8_t writes;    /* timing: register groups written in execute */
    uint8_t tbase;     /* timing: InstrTiming.base */
    uint32_t word;
    Opnd o[6];
    uint8_t pad_[16];  /* to 128 bytes: an op's place in its page is a shift, not a multiply */
} Op;
_Static_assert(sizeof(Op) == 128, "Op is 128 bytes (the run loops index pages of them)");

/* ---- memory regions --------------------------------------------------------------------- */

typedef struct {
    uint32_t start, end;
    uint8_t kind, writable, external, lazy;
    int32_t wait;
    int32_t device;    /* RK_DEVICE: the board device index */
    int32_t index;     /* position in the Python Bus's region list (for messages) */
} Region;

/* ---- timing model ----------------------------------------------------------------------- */
#define TL_SIZE 2048           /* timeline ring (cycles): allocations stay within a few hundred cycles of
                                  the pipeline (Timing.min_lookback/max_ahead check it) */
#define NRES 5
enum { ACC_FETCH = 0, ACC_READ = 1, ACC_WRITE = 2 };

typedef struct { uint8_t cnt[TL_SIZE]; } Timeline;   /* slot counts of cycles lo .. lo + TL_SIZE - 1 */

typedef struct {
    uint32_t addr; uint8_t kind; uint8_t external; int16_t wait;
} Access;

typedef struct {
    int untaken_branch_flushes, posted_write_tail, sww_active_low, cache_modelled, freeze_lru;
    int peripheral_accesses_per_cycle, dbcond_ar_in_decode, interrupt_entry_cycles;
    int idle_wakeup_cycles;
} TimingSettings;

typedef struct {
    int enabled, frozen, freeze_lru;
    int64_t ssa[2];
    uint32_t present[2];
    int mru;
    int64_t hits, misses;
} Cache;

typedef struct {
    TimingSettings s;
    Cache cache;
    int capacity[NRES];
    int sww;                   /* -1: bus control not applied */
    int wtcnt;
    int wtab[32];
    int64_t totals[NCAUSES];
    int64_t instructions;
    int64_t d_prev, r_prev, e_prev, ee, fetch_after, last_ext_read_end;
    int64_t ready[8];
    int64_t dma_delay;
    int64_t min_lookback;      /* smallest (start - ee) an allocation asked for (a self-check) */
    int64_t lo;                /* the timelines hold cycles lo .. lo + TL_SIZE - 1 */
    int dma_used;              /* the DMA timelines hold anything */
    int cache_used;            /* the cache timeline (RES_CACHE) holds anything: the ring
                                  clears skip it until a cache hit takes a slot */
    int64_t restarts;
    Timeline busy[NRES];
    Timeline dma[NRES];
    int64_t last_causes[NCAUSES];
    int64_t last_reg_stall;   /* for --trace-cycles notes: the raw stall and the fetch's */
    int last_cache;           /* cache event: 0 none, 1 hit, 2 miss (cache enabled) */
    int64_t ext_hw;           /* the last external-bus slot ever taken */
    int steady;               /* timing_steady's shape holds and nothing is taken on the external
                                 bus from the next fetch on (ext_hw < ee - 2) */
    int place_one;            /* timing_place_one on (1, the default) or off (set_flag
                                 "place_one": the tests' comparison with the general loops) */
    int64_t place_one_taken;  /* instructions it placed */
    int64_t slot_floor;       /* no slot lies below this cycle (without the DMA): the cycle a
                                 timing_jump went to, less 2 (or lower after a timing_sync back);
                                 the next jump clears from there */
    int jump_floor;           /* timing_jump clears from slot_floor (1, the default) or from lo
                                 (set_flag "jump_floor": the tests' comparison) */
    int64_t jump_floor_taken; /* jumps that cleared less for it */
} Timing;

/* ---- scheduler -------------------------------------------------------------------------- */
enum {
    EV_NONE = 0, EV_TIMER_MATCH, EV_TIMER_ZERO_CLOCK, EV_DMA_STEP, EV_REQUEST_INTERRUPT,
    EV_PYTHON,                 /* a Python callback (emulator.ccore.CScheduler): b = its key */
    EV_DEVICE_BASE = 16        /* board devices' events from here (devices.h) */
};

typedef struct {
    int64_t cycle;
    uint64_t seq;
    int32_t kind, a;
    int64_t b;
    uint8_t cancelled, live;
    uint32_t gen;
} Event;

typedef struct {
    Event *ev;                 /* pool */
    int32_t cap, nfree, *free;
    int32_t *heap, nheap, heapcap;
    uint64_t seq;
    int64_t now;
    double clock_hz;
    int64_t top;               /* the heap top's cycle, NEVER when it is empty (sched.c keeps it) */
} Sched;

/* ---- on-chip peripherals ---------------------------------------------------------------- */
typedef struct {
    uint32_t gcr, period, c0;
    int64_t t0;
    int running, phase, tstat;
    int64_t pulse_cycle;
    int64_t event;              /* scheduler handle, -1 none */
    int stuck_high;
} Timer;

typedef struct {
    uint32_t control, source, dest, count;
    int64_t event;
    int has_held; uint32_t held_data;
    int waiting, granted;
    int64_t transfers;
    int tc_stopped;
} Dma;

typedef struct {
    Timer timers[2];
    Dma dma;
    uint32_t bus_control;
    uint32_t serial[8];
    int serial_reported;
} OnChip;

/* ---- configuration: the Python settings the handlers read (copied at creation) ----------- */
typedef struct {
    int ovm_all_destinations, int_overflow_z_exact, int_ovm_carry_clear, par_mpy_nz_add;
    int int_pin_level, int_ack_delay_cycles, int_min_low_cycles, lopower_factor;
    int halt_on_idle_without_ie, swi_halts, interrupt_entry_cycles, microprocessor;
    int unmapped;              /* 0 error, 1 warn, 2 ignore */
    int dma_sync_clears_if;
} Config;

/* ---- reports for the Python side (violations, warnings, halts) ------------------------- */
/* (codes: emulator/cabi.py, in gen_consts.h) */

typedef struct {
    int32_t kind;
    int64_t cycle;
    uint32_t pc;
    int64_t a, b, c;
    double x, y, z;
} Report;

/* ---- the log the budget meter reads ------------------------------------------------------ */
typedef struct {
    int32_t kind;
    int32_t bit;               /* interrupt bit */
    int64_t before, after;     /* cycles before / after the entry (or the IDLE) */
    int64_t entry;             /* entry cycles */
    int64_t match;             /* TINT0: the timer's last period match (-1 unknown) */
} LogEntry;

typedef struct Machine Machine;

typedef struct {
    uint32_t addr, value;
    uint8_t kind;              /* 0 read, 1 write */
} AccLog;

struct Machine {
    /* CPU */
    uint64_t r[28];
    uint32_t pc;                        /* during an instruction: that instruction's address */
    int64_t cycles, instructions;
    int idle, lowpower;
    int delay; int64_t delay_target;    /* -1: not taken */
    int rpts, rpts_first;
    uint32_t pins;
    int64_t low_at[4], ack_at[4];       /* ack_at -1: none */
    int xf_in[2];
    int64_t limit;                      /* the run loop's limit; 0 = attention */
    int halt_pending; int halt_kind; char halt_detail[256];
    int break_skip_valid; uint32_t break_skip;
    uint8_t *breakpoints;               /* bitmap over 16M addresses or NULL */
    Config cfg;
    fpu_settings fs;
    /* memory */
    Region *regions; int nregions;
    uint32_t rcache_key[RCACHE];        /* region_at's answers by address: key address + 1 (0 empty), */
    int32_t rcache_region[RCACHE];      /* the region's index (-1 none); emptied when a region is mapped */
    uint32_t *pages[NUM_PAGES];
    uint32_t *rpage[NUM_PAGES], *wpage[NUM_PAGES];
    int16_t ptinfo[NUM_PAGES];          /* timing info per page: -2 unknown/mixed, -1 ideal,
                                           else wait << 1 | external (internal: res in RAM map) */
    uint8_t ptinfo_mixed[NUM_PAGES];    /* the page's regions differ in timing: per address */
    uint32_t tinfo_addr[TINFO_CACHE];   /* those per-address answers kept, direct-mapped by the */
    int16_t tinfo_val[TINFO_CACHE];     /* address's low bits (tinfo_addr ~0u: none); a cache of
                                           the regions, cleared with ptinfo (not machine state) */
    Op *dpage[NUM_PAGES];
    int decoded_pages;
    /* timing */
    int timed;
    Timing t;
    Access acc[16]; int nacc;
    /* on-chip */
    OnChip oc;
    int has_onchip;
    /* scheduler */
    Sched s;
    /* reports / logs */
    Report *reports; int nreports, capreports;
    LogEntry *log; int nlog, caplog; int logging;
    uint64_t *profile[NUM_PAGES];       /* cycles per PC (budget's routines), lazily per page */
    uint32_t profile_pages[NUM_PAGES]; int nprofile_pages;
    int profiling;
    AccLog *acclog; int nacclog, capacclog; int log_accesses;
    /* predecoder callback and the board (opaque to the CPU part) */
    void *py_predecode;                 /* PyObject* callable(pc, word) -> tuple */
    void *py_event;                     /* PyObject* callable(key): an EV_PYTHON event fired */
    int64_t py_events;                  /* how many it fired (the run loop's page cache does not
                                           outlive one: Python may change anything) */
    void *board;
    jmp_buf *fault;
    int warned_pages_init; uint8_t *warned_pages;
    /* switches of the fast paths and their counts (not machine state: outside the snapshot's
     * spans, snapshot.c) */
    int steady_block;                   /* cpu.c steady_run on (1, the default) or off
                                           (set_flag "steady_block": the tests' comparison) */
    int64_t steady_block_taken;         /* instructions it timed inline */
    int steady_place;                   /* steady_run's direct placement on (1, the default) or
                                           off (set_flag "steady_place": the tests' comparison) */
    int64_t steady_place_taken;         /* instructions it placed */
    int steady_ext;                     /* steady_run's placement of a device access from the
                                           steady shape on (1, the default) or off (set_flag
                                           "steady_ext": the tests' comparison) */
    int64_t steady_ext_taken;           /* instructions it placed */
    int lazy_attention;                 /* cpu.c wreg calls for attention only when the write may
                                           matter to the run loops (1, the default) or after every
                                           write (set_flag "lazy_attention": the tests' comparison) */
    int64_t attention_skipped;          /* calls for attention it did not make (writes, pins
                                           going high, RETIs, events scheduled earlier) */
    int c_predecode;                    /* decode.c c_predecode for new addresses (1) or the
                                           Python predecoder (0, the default until emulator.ccore
                                           turns it on: set_flag "c_predecode") */
    int c_predecode_dbcond;             /* its timing setting dbcond_ar_in_decode */
    int64_t c_predecoded;               /* answers it gave */
    int entry_place;                    /* timing.c timing_place_entry for an interrupt entry on
                                           (1, the default) or off (set_flag "entry_place": the
                                           tests' comparison with timing_place) */
    int64_t entry_place_taken;          /* entries it placed */
};

#endif
