"""The C31 timing model: pipeline conflicts, external-bus costs, wait states, the cache.

The CPU executes an instruction and then asks this model what it cost:

    model = TimingModel(TimingSettings())
    cycles, causes = model.cost(decoded, pc, accesses, taken=True)

`accesses` lists the memory accesses of that one instruction as `(address, kind, wait, external)`
tuples: kind FETCH / READ / WRITE, `wait` the region's ready wait states (its RDY logic; the bus
control register's software wait states are combined with it here, see `wait_states()`), and
`external` whether the address is on the primary (external) bus.  `causes` maps a cause ("base",
"branch", "register", "memory", "wait") to cycles and sums to `cycles`.  docs/timing.md describes
the wiring.

How it works.  SPRU031 8.1: four stages, fetch (F), decode (D), read (R), execute (E), each one
instruction at a time, one cycle each when nothing conflicts.  The model keeps, for the previous
instruction, the cycle at which it entered D, R and E and the cycle its E finished, and places the
new instruction stage by stage:

  F  when the F stage is free (the previous instruction has entered D) and, after a standard
     branch, when the branch lets fetching resume; the fetch itself takes a memory slot;
  D  after F, when D is free; its address generation waits for the register groups it uses to be
     written (register conflicts, SPRU031 8.2.2);
  R  after D, when R is free; every operand read takes a memory slot;
  E  after R, when E is free; it lasts the instruction's base cycles; writes take memory slots.

Memory slots come from per-resource timelines: the external bus serves one access per cycle (a read
1 + wait cycles, a write 2 + wait, 3 + wait right after a read), each internal RAM block and the
cache two accesses per cycle.  Accesses are placed in the order the model meets them, which is the
order of TI's priorities where it matters: an instruction's operand accesses are placed before the
fetches of the instructions after it, so data wins over program fetch (SPRU031 8.2.3).

Speed (hot path: one call per instruction).  The static facts of an instruction word (base cycles,
register groups used/written, branch class) are computed once per word and cached; a call with no
conflict allocates nothing but the few timeline entries and returns a shared causes dict.

Every rule is a row of `RULES` (id, source, statement, cost, setting).  Where TI's text is silent
or unclear the choice is a field of `TimingSettings` named in the row.
"""
from __future__ import annotations

from bisect import bisect_left
from dataclasses import dataclass
from itertools import repeat

from .asm.operands import Direct, Indirect, Reg
from .bus import PERIPH_END, PERIPH_START, RAM0_END, RAM0_START, RAM1_END, RAM1_START
from .isa import AR_REGS, REG_BK, REG_DP, REG_IR0, REG_IR1, REG_NUM, REG_SP, ST_CE, ST_CF
from .onchip import SWW_MASK, SWW_SHIFT, WTCNT_MASK, WTCNT_SHIFT

# --------------------------------------------------------------------------------------------------
# Access kinds and register groups
# --------------------------------------------------------------------------------------------------
FETCH, READ, WRITE = "f", "r", "w"

#: SPRU031 8.2.2 (p. 8-6, manualsdump.com page 242): the three register groups whose write blocks
#: address generation "until the instruction execution is completed"
GROUP_AR, GROUP_DP, GROUP_SP = 1, 2, 4
GROUP_NAMES = {GROUP_AR: "AR0-7/IR0/IR1/BK", GROUP_DP: "DP", GROUP_SP: "SP"}
REG_GROUP = {n: GROUP_AR for n in (*AR_REGS, REG_IR0, REG_IR1, REG_BK)}
REG_GROUP[REG_DP] = GROUP_DP
REG_GROUP[REG_SP] = GROUP_SP
#: MASKS_WITH[w]: every group mask sharing a group with the written mask w (ready times only grow,
#: so a write at t makes every mask that contains a written group ready at t + 1)
MASKS_WITH = tuple(tuple(m for m in range(1, 8) if m & w) for w in range(8))

# --------------------------------------------------------------------------------------------------
# Hardware facts
# --------------------------------------------------------------------------------------------------
#: SPRU031 9 (primary bus cycles): a zero-wait read takes one H1 cycle, a write two, and a write
#: that immediately follows a read three.
EXT_READ_CYCLES = 1
EXT_WRITE_CYCLES = 2
EXT_WRITE_AFTER_READ_CYCLES = 3
#: SPRU031 2.x / 8.2.3: each internal RAM block (and the cache) supports two accesses per cycle;
#: the external bus one.
INTERNAL_ACCESSES_PER_CYCLE = 2
EXTERNAL_ACCESSES_PER_CYCLE = 1
#: SPRU031 8.2.2 / 7.2: a standard branch empties the pipeline: the branch's execute covers its
#: base cycles and fetching resumes two cycles before it ends (F, D, R of the target overlap).
FLUSH_REFILL = 2
#: SPRU031 4.3.1: 64 words in two 32-word segments; the 19 MSBs of an address select the segment
#: (segment start address), the 5 LSBs the word; one present bit per word.
CACHE_SEGMENTS = 2
CACHE_SEGMENT_WORDS = 32
CACHE_OFFSET_BITS = 5
#: semantics that empty the pipeline when they have more than one base cycle (SPRU031 7.2:
#: standard branches, calls, returns, traps and repeats; delayed forms have 1 cycle in the table)
FLUSH_SEMS = frozenset({"br", "call", "bcond", "dbcond", "callcond", "trapcond", "reticond",
                        "retscond", "rpts", "rptb", "swi"})
#: semantics whose stack-pointer use is address generation in decode (SPRU031 8.1, p. 8-2,
#: manualshive.com page 238: "the decode unit controls ... the stack pointer when PUSH to/POP from
#: the stack occurs")
SP_SEMS = frozenset({"push", "pushf", "pop", "popf", "call", "callcond", "trapcond", "reticond",
                     "retscond", "swi"})

#: SPRU031 7.6 (interrupt processing): taking an interrupt is a CALL-like flush (vector read, PC
#: push).  UNCONFIRMED: TI's latency figure was not found; 4 cycles like CALL.  The one source of
#: the figure: TimingSettings' default and the CPU's untimed entry cost both read it.
INTERRUPT_ENTRY_CYCLES = 4

# resources of the memory timelines (RES_NONE: ideal memory, never contended; see _block)
RES_NONE = -1
RES_EXT, RES_RAM0, RES_RAM1, RES_CACHE, RES_PERIPH = 0, 1, 2, 3, 4
RES_CAPACITY = (EXTERNAL_ACCESSES_PER_CYCLE, INTERNAL_ACCESSES_PER_CYCLE,
                INTERNAL_ACCESSES_PER_CYCLE, INTERNAL_ACCESSES_PER_CYCLE, 1)
CAUSES = ("base", "branch", "register", "memory", "wait")
#: cycles a CPU access waited for a slot the DMA held (rule dma.steal); `totals` gets this key
#: only once the DMA has stolen a cycle (the run summary lists ALL_CAUSES)
DMA_CAUSE = "dma"
ALL_CAUSES = CAUSES + (DMA_CAUSE,)


# --------------------------------------------------------------------------------------------------
# Settings (TI silent or unclear: each is named in a rule row)
# --------------------------------------------------------------------------------------------------
@dataclass
class TimingSettings:
    #: a standard conditional branch/call/return/trap whose condition is false costs what the
    #: table says (True) or one cycle (False).  SPRU031 13 gives one "Cycles" figure (4 or 5) with
    #: no not-taken case, and the fetch unit cannot know the condition before execute.
    untaken_branch_flushes: bool = True
    #: the last cycle of an external write holds only the bus, not the execute stage (True); TI
    #: gives bus cycles, not when execute may finish.
    posted_write_tail: bool = True
    #: SWW 10 / 11 read as gates on the active-low ready signals: AND = ready when either is ready
    #: (fewer wait states), OR = ready when both are (more).  TI names the gates, not the polarity;
    #: with this reading the reset value (SWW 11, WTCNT 7) gives at least 7 wait states.
    sww_active_low: bool = True
    #: model the instruction cache (False: every external fetch goes to the bus)
    cache_modelled: bool = True
    #: CF (cache freeze) also freezes the LRU order; SPRU031 4.3 says the contents are not
    #: modified and is silent on LRU.
    freeze_lru: bool = True
    #: accesses per cycle on the peripheral bus (0x808000-0x8097FF): TI gives no figure; one.
    peripheral_accesses_per_cycle: int = 1
    #: DBcond decrements its AR in decode (ARAU), so a write to that AR group just before it is a
    #: register conflict (True).  SPRU031 13 DBcond does not say which unit decrements.
    dbcond_ar_in_decode: bool = True
    #: cycles of interrupt entry (a CALL-like flush, the vector read and PC push are accesses).
    #: UNCONFIRMED: TI's latency figure was not found; the CPU's INTERRUPT_ENTRY_CYCLES is 4.
    interrupt_entry_cycles: int = INTERRUPT_ENTRY_CYCLES
    #: extra cycles when an interrupt ends IDLE, beyond the interrupt entry: TI silent; none.
    idle_wakeup_cycles: int = 0
    #: build human-readable notes (`last_notes`) for --trace-cycles (off: no allocation)
    notes: bool = False


# --------------------------------------------------------------------------------------------------
# The timing table
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Rule:
    id: str
    source: str
    statement: str
    cost: str
    setting: str = ""          # name of the TimingSettings field where TI is ambiguous
    why: str = ""              # one sentence: why that default


RULES: tuple[Rule, ...] = (
    # ---- base costs per instruction class
    Rule("base.single", "SPRU031 8.1, 13 'Cycles'",
         "Every instruction not listed below executes in one cycle when nothing conflicts.", "1"),
    Rule("base.parallel", "SPRU031 13 (parallel instructions)",
         "Parallel instructions (op || ST, MPY || ADD, LD || LD, ST || ST) take one cycle.", "1"),
    Rule("base.rpts", "SPRU031 13 RPTS, 7.1",
         "RPTS flushes the pipeline: 4 cycles; the repeated instruction is fetched once and then "
         "costs one cycle (plus its own operand costs) per execution.", "4, then 1 per repeat"),
    Rule("base.rptb", "SPRU031 13 RPTB, 7.1",
         "RPTB flushes the pipeline: 4 cycles; the jump from RE back to RS costs nothing.",
         "4, loop 0"),
    Rule("base.lopower", "SPRU031 13 LOPOWER, C31 data sheet",
         "LOPOWER divides H1 by 16 instead of 2: cycle counts are unchanged, each lasts 8 times "
         "longer (the CPU's LOPOWER_FACTOR).", "x8 duration"),
    Rule("base.idle", "SPRU031 13 IDLE",
         "IDLE takes one cycle and stops until an interrupt; the wake-up is the interrupt entry "
         "plus idle_wakeup_cycles.", "1 (+ entry)", "idle_wakeup_cycles",
         "TI gives no wake-up cost beyond servicing the interrupt."),
    # ---- branch conflicts
    Rule("branch.standard", "SPRU031 7.2, 8.2.1 example 8-1, 13 BR/Bcond/DBcond",
         "BR, Bcond, DBcond (taken) empty the pipeline: 4 cycles, 3 of them lost.", "4"),
    Rule("branch.call", "SPRU031 13 CALL, CALLcond",
         "CALL takes 4 cycles; CALLcond 5 (both flush).", "4 / 5"),
    Rule("branch.return", "SPRU031 13 RETScond, RETIcond",
         "RETScond and RETIcond (taken) take 4 cycles (flush).", "4"),
    Rule("branch.trap", "SPRU031 13 TRAPcond",
         "TRAPcond (taken) takes 5 cycles (flush).", "5"),
    Rule("branch.delayed", "SPRU031 7.2, 8.2.1 example 8-2 (p. 8-6), 13 BRD/BcondD/DBcondD",
         "Delayed branches do not flush: 1 cycle; the three following instructions execute.",
         "1"),
    Rule("branch.untaken", "SPRU031 13 Bcond 'Cycles 4'",
         "A standard conditional branch, call, return or trap whose condition is false costs the "
         "table's cycles.", "4 / 5", "untaken_branch_flushes",
         "TI gives one Cycles figure without a not-taken case."),
    Rule("branch.refetch", "SPRU031 8.2.1",
         "After a flush the target is fetched two cycles before the branch ends, so its fetch "
         "wait states are not hidden.", "+ target fetch wait"),
    # ---- register conflicts
    Rule("register.next", "SPRU031 8.2.2 (p. 8-6) example 8-3",
         "An instruction that writes a group ({AR0-7, IR0, IR1, BK}, {DP}, {SP}) in execute "
         "stalls the decode of the next instruction using that group for addressing.", "+2"),
    Rule("register.second", "SPRU031 8.2.2",
         "The second instruction after the write waits one cycle.", "+1"),
    Rule("register.arau", "SPRU031 8.1, 8.3",
         "AR updates made by indirect addressing (ARAU, in decode) and SP updates of PUSH, POP, "
         "CALL, RETS, RETI, TRAP do not conflict.", "0"),
    Rule("register.dbcond", "SPRU031 13 DBcond",
         "DBcond's AR counts as address generation in decode.", "+2/+1",
         "dbcond_ar_in_decode", "TI does not say which unit decrements the AR."),
    Rule("register.after_flush", "SPRU031 8.2.1/8.2.2",
         "A write before a standard branch is complete before the target decodes.", "0"),
    # ---- memory conflicts
    Rule("memory.external_one", "SPRU031 8.2.3",
         "The external bus serves one access per cycle.", "+1 per extra access"),
    Rule("memory.fetch_vs_data", "SPRU031 8.2.3",
         "A program fetch from external memory waits while data accesses use the bus (data has "
         "priority).", "+1 per data access"),
    Rule("memory.external_write", "SPRU031 9 (primary bus cycles)",
         "An external write holds the bus 2 cycles; its last cycle overlaps the next "
         "instruction.", "bus 2", "posted_write_tail",
         "TI gives bus cycles, not when execute may complete."),
    Rule("memory.write_after_read", "SPRU031 9 (primary bus cycles)",
         "An external write immediately after an external read holds the bus 3 cycles.",
         "bus 3"),
    Rule("memory.internal_two", "SPRU031 2.x, 8.2.3",
         "Each internal RAM block and the cache serve two accesses per cycle; a third waits.",
         "+1"),
    Rule("memory.parallel_external", "SPRU031 8.2.3",
         "A parallel instruction with two external operands needs two bus cycles.", "+1"),
    Rule("memory.internal_fetch", "SPRU031 8.2.3",
         "A fetch from an internal RAM block competes with operand accesses to that block.",
         "+1 if a third access"),
    Rule("memory.peripheral", "SPRU031 2.x (peripheral bus)",
         "Peripheral registers: one access per cycle, region wait states.", "+1 if two",
         "peripheral_accesses_per_cycle", "TI gives no figure."),
    # ---- wait states
    Rule("wait.access", "SPRU031 9 (wait states)",
         "Each wait state adds one cycle to an external access.", "+w"),
    Rule("wait.sww", "SPRU031 9 primary bus control (SWW, WTCNT)",
         "SWW 00: external RDY; 01: WTCNT; 10: AND of the ready signals; 11: OR.", "w",
         "sww_active_low", "TI names the gates, not the polarity."),
    Rule("wait.internal", "SPRU031 9",
         "Internal RAM, the cache and on-chip registers take no wait states.", "0"),
    # ---- the cache
    Rule("cache.hit", "SPRU031 4.3",
         "An external fetch found in the cache takes no bus cycle and no wait state.", "0"),
    Rule("cache.miss", "SPRU031 4.3.2",
         "A miss fetches from external memory and, unless frozen, stores the word; a segment "
         "miss replaces the least recently used segment and clears its present bits.", "bus + w"),
    Rule("cache.control", "SPRU031 4.3.3 (ST CE, CF, CC)",
         "CE = 0: no caching; CF = 1: contents frozen; CC = 1: all present bits cleared.", "-",
         "freeze_lru", "TI says nothing about LRU while frozen."),
    Rule("cache.internal", "SPRU031 4.3",
         "Fetches from internal memory never use the cache.", "0"),
    # ---- DMA
    Rule("dma.steal", "SPRU031 12.3 (DMA), 8.2.3",
         "A DMA access takes a slot of the resource it uses (external bus: read 1 + w, write "
         "2 + w; internal block or peripheral: 1) after the CPU's accesses already placed; a CPU "
         "access that finds the slot taken waits (cause dma).", "+1 per stolen slot",
         "", "The C31 has no DMA priority bits (the C32's PRI); chosen: the CPU first."),
    # ---- interrupts
    Rule("interrupt.entry", "SPRU031 7.6 (interrupt processing)",
         "Taking an interrupt flushes like a CALL; the vector read and PC push are accesses.",
         "interrupt_entry_cycles", "interrupt_entry_cycles", "TI's latency figure not found."),
    Rule("interrupt.delayed_slots", "SPRU031 7.2",
         "Interrupts wait until the three instructions after a delayed branch have run (CPU).",
         "-"),
)
RULE_IDS = {r.id for r in RULES}


# --------------------------------------------------------------------------------------------------
# Static facts of one instruction word
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class InstrTiming:
    base: int                 # table cycles (Form.cycles)
    flush: bool               # a standard branch/call/return/trap/repeat
    uses: int                 # register groups used for address generation (decode)
    writes: int               # register groups written in execute
    use_names: str = ""       # for notes


def instr_timing(decoded, dbcond_ar_in_decode: bool = True) -> InstrTiming:
    """Base cycles, flush class and register-group use of a decoded instruction (SPRU031 8.2)."""
    form = decoded.form
    if form is None:
        return InstrTiming(1, False, 0, 0)
    sem = form.sem
    uses = 0
    names = []
    for op in decoded.ops:
        if isinstance(op, Indirect):
            uses |= GROUP_AR
            names.append(f"AR{op.ar}")
        elif isinstance(op, Direct):
            uses |= GROUP_DP
            names.append("DP")
    if sem in SP_SEMS:
        uses |= GROUP_SP
        names.append("SP")
    writes = 0
    for role in form.writes:
        if sem == "dbcond" and role == "ar":
            continue                      # decremented by the ARAU in decode, not in execute
        op = decoded.raw.get(role)
        if isinstance(op, Reg):
            writes |= REG_GROUP.get(REG_NUM.get(op.name, -1), 0)
    if sem == "dbcond" and dbcond_ar_in_decode:
        uses |= GROUP_AR
        ar = decoded.raw.get("ar")
        names.append(ar.name.upper() if isinstance(ar, Reg) else "AR")
    flush = sem in FLUSH_SEMS and form.cycles > 1
    return InstrTiming(form.cycles, flush, uses, writes, "/".join(dict.fromkeys(names)))


def combine_wait(sww: int, wtcnt: int, rdy: int, active_low: bool = True) -> int:
    """Wait states of one external access from SWW, WTCNT and the board's RDY wait states
    (SPRU031 9, primary bus control): 0 external RDY, 1 WTCNT, 2 AND, 3 OR of the two readies.
    With active-low ready signals AND is ready when either is (min), OR when both are (max)."""
    if sww == 0:
        return rdy
    if sww == 1:
        return wtcnt
    either, both = min(wtcnt, rdy), max(wtcnt, rdy)
    if sww == 2:
        return either if active_low else both
    return both if active_low else either


# --------------------------------------------------------------------------------------------------
# The instruction cache (SPRU031 4.3)
# --------------------------------------------------------------------------------------------------
class InstructionCache:
    """Two 32-word segments: segment start address (addr >> 5), 32 present bits, LRU order."""

    def __init__(self, freeze_lru: bool = True):
        self.freeze_lru = freeze_lru
        self.enabled = False          # ST.CE, 0 at reset (SPRU031 3.1.7: ST cleared)
        self.frozen = False           # ST.CF
        self.reset()

    def reset(self) -> None:
        self.ssa = [-1] * CACHE_SEGMENTS
        self.present = [0] * CACHE_SEGMENTS
        self.mru = 0
        self.hits = 0
        self.misses = 0

    def clear(self) -> None:
        """CC = 1: every present bit cleared (SPRU031 4.3.3)."""
        self.present = [0] * CACHE_SEGMENTS

    def fetch(self, address: int) -> bool:
        """One external program fetch; True if the cache served it.  Updates the cache."""
        if not self.enabled:
            return False
        tag = address >> CACHE_OFFSET_BITS
        bit = 1 << (address & (CACHE_SEGMENT_WORDS - 1))
        update = not self.frozen
        for i in range(CACHE_SEGMENTS):
            if self.ssa[i] == tag:
                if self.present[i] & bit:
                    self.hits += 1
                    if update or not self.freeze_lru:
                        self.mru = i
                    return True
                self.misses += 1
                if update:
                    self.present[i] |= bit
                    self.mru = i
                return False
        self.misses += 1
        if update:
            victim = 1 - self.mru             # least recently used of the two
            self.ssa[victim] = tag
            self.present[victim] = bit
            self.mru = victim
        return False


# --------------------------------------------------------------------------------------------------
# The model
# --------------------------------------------------------------------------------------------------
#: the timelines drop entries more than _PRUNE_KEEP cycles behind the pipeline every
#: PRUNE_EVERY placements (nothing is placed that far back)
PRUNE_EVERY = 256
_WTAB = 32                    # wait_states() table size (region RDY wait states 0..31)
_PRUNE_KEEP = 64
#: the CPU's timed loop places the firmware's common shape itself (CPU._timed's steady path;
#: TimingModel.steady_path, off: every instruction the loop cannot charge itself goes to `cost`).
#: Not a hardware fact: the same placement found with less work (tests/emulator/
#: test_timing_steady.py runs programs both ways and compares every instruction's cycles).
STEADY_PATH = True
#: _prune finds the entries to keep by sorting the keys and bisecting (C-level work), and on the
#: external bus, where nothing is taken after _ext_hw, by looking at the cycles from the first
#: kept to _ext_hw, instead of a comprehension over every entry (off: the comprehension).  Not a
#: hardware fact: the same entries are kept either way.
SORTED_PRUNE = True
#: _alloc on the external bus (one access per cycle; a present entry is a taken cycle) when the
#: bus is taken somewhere from `start` on: the first run of free cycles found from the list of
#: the taken ones (one C-level filter) instead of a walk cycle by cycle (off: the walk).  The
#: same answer, the same DMA delay (the walk meets each taken cycle before the answer once).
EXT_FULL_RUN = True


def base_split(base: int, flush: bool) -> tuple[int, int]:
    """An instruction's base cycles as the causes (base, branch): a flush's refill, FLUSH_REFILL
    + 1 cycles, counts as branch, leaving at least one base cycle."""
    if not flush:
        return base, 0
    if base > FLUSH_REFILL + 1:
        return base - FLUSH_REFILL - 1, FLUSH_REFILL + 1
    return 1, base - 1


def _page_blocks() -> list:
    """TimingModel._block of every 1K page (the internal blocks and the peripheral bus are whole
    pages; checked here)."""
    from .bus import NUM_PAGES, PAGE_BITS, PAGE_MASK
    out = []
    for p in range(NUM_PAGES):
        lo = p << PAGE_BITS
        res = TimingModel._block(lo)
        assert TimingModel._block(lo + PAGE_MASK) == res, hex(lo)
        out.append(res)
    return out


class TimingModel:
    """Stateful per-instruction cost: see the module docstring and docs/timing.md."""

    def __init__(self, settings: TimingSettings | None = None):
        self.settings = settings or TimingSettings()
        self.cache = InstructionCache(self.settings.freeze_lru)
        self._capacity = list(RES_CAPACITY)
        self._capacity[RES_PERIPH] = max(1, int(self.settings.peripheral_accesses_per_cycle))
        self._info: dict[int, InstrTiming] = {}
        self._base_causes: dict = {}
        self.sww = None               # None: bus control not applied (region waits used as given)
        self.wtcnt = 0
        self._wtab = list(range(_WTAB))
        self.totals = dict.fromkeys(CAUSES, 0)
        self.instructions = 0
        self.last_notes: tuple = ()
        self.steady_path = STEADY_PATH
        #: instructions the CPU's steady path placed (a count for tests and profiles)
        self.steady_instructions = 0
        self.sorted_prune = SORTED_PRUNE
        self.ext_full_run = EXT_FULL_RUN
        self.reset()

    # -- state -------------------------------------------------------------------------------
    def reset(self) -> None:
        """Empty timelines; the pipeline as if straight-line internal code had run up to cycle 0:
        the previous instruction entered D at -2, R at -1, E at 0 and finished E at 0."""
        self._d_prev, self._r_prev, self._e_prev, self._ee = -2, -1, 0, 0
        self._fetch_after = -(1 << 40)          # earliest fetch after a flush
        #: indexed by a mask of groups: the first cycle in which decode may use all of them (the
        #: CPU's fast loop reads and writes this same list; see MASKS_WITH)
        self._ready = [-(1 << 40)] * 8
        self._busy = [dict() for _ in RES_CAPACITY]
        self._dma = [dict() for _ in RES_CAPACITY]     # slots the DMA holds (cause "dma")
        self._dma_delay = 0
        self._last_ext_read_end = -(1 << 40)
        #: the last external-bus cycle any access (CPU or DMA) has taken (place_steady: the bus
        #: is free from a cycle after it)
        self._ext_hw = -(1 << 40)
        self._calls = 0
        self._dma_calls = 0           # DMA accesses since the DMA's own prune (dma_access)

    def advance(self, cycles: int) -> None:
        """`cycles` passed with no instruction (IDLE, a halted CPU): the pipeline drains."""
        if cycles > 0:
            self.sync(self._ee + cycles)

    def sync(self, t: int) -> None:
        """The previous instruction finished E at cycle `t` in straight-line flow: the pipeline is
        canonical (D at t - 2, R at t - 1, E at t).  The CPU calls this after instructions it
        timed itself (ideal fetch and data, no stall: exactly what `cost` gives, see `canonical`);
        conflict windows (`_ready`) and bus reservations are absolute cycles and stay."""
        self._d_prev, self._r_prev, self._e_prev, self._ee = t - 2, t - 1, t, t

    def note_fast(self, instructions: int, cycles: int, flushes: int) -> None:
        """Totals of instructions the CPU charged itself (see `canonical`): their cycles are
        base cycles, FLUSH_REFILL + 1 of each flushing one "branch" (as `_place` splits them)."""
        if instructions:
            br = (FLUSH_REFILL + 1) * flushes
            self.totals["base"] += cycles - br
            self.totals["branch"] += br
            self.instructions += instructions

    def canonical(self) -> bool:
        """True when the next instruction, if its fetch and data are ideal memory and it does not
        stall on a register group, starts E at `_ee + 1` and leaves the pipeline canonical again:
        then its cost is its base cycles plus the register stall `max(0, ready + 1 - _ee)`, which
        the CPU computes inline (hot path).  Holds when fetching may start at `_ee - 2`."""
        fs = self._d_prev if self._d_prev > self._fetch_after else self._fetch_after
        return fs == self._ee - 2

    # -- control registers -------------------------------------------------------------------
    def set_cache_mode(self, enabled: bool, frozen: bool = False) -> None:
        self.cache.enabled = bool(enabled) and self.settings.cache_modelled
        self.cache.frozen = bool(frozen)

    def st_written(self, st: int) -> None:
        """The CPU wrote ST: CE and CF select the cache mode (CC is handled by cache_clear)."""
        self.set_cache_mode(bool(st & ST_CE), bool(st & ST_CF))

    def cache_clear(self) -> None:
        self.cache.clear()

    def set_bus_control(self, sww: int, wtcnt: int) -> None:
        """SWW and WTCNT of the primary bus control register; from now on external accesses
        combine them with the region wait states (`combine_wait`)."""
        self.sww, self.wtcnt = sww & 3, wtcnt & 7
        low = self.settings.sww_active_low
        self._wtab = [combine_wait(self.sww, self.wtcnt, rdy, low) for rdy in range(_WTAB)]

    def bus_control_written(self, value: int) -> None:
        self.set_bus_control((value >> SWW_SHIFT) & SWW_MASK, (value >> WTCNT_SHIFT) & WTCNT_MASK)

    def wait_states(self, rdy: int) -> int:
        """Wait states of one external access whose region's RDY gives `rdy` (hot path: a table
        lookup, rebuilt when the bus control register is written)."""
        if rdy < _WTAB:
            return self._wtab[rdy]
        if self.sww is None:
            return rdy
        return combine_wait(self.sww, self.wtcnt, rdy, self.settings.sww_active_low)

    # -- timelines ---------------------------------------------------------------------------
    def _alloc(self, res: int, start: int, dur: int) -> int:
        """First cycle >= start from which `res` has room for `dur` consecutive cycles; taken."""
        busy = self._busy[res]
        # the common cases first: the external bus free from `start` on (nothing is taken after
        # _ext_hw; capacity one), one slot with room
        if res == RES_EXT:
            hw = self._ext_hw
            if start > hw:
                for k in range(start, start + dur):
                    busy[k] = 1
                self._ext_hw = start + dur - 1
                return start
            if self.ext_full_run:
                # the walk below, from the taken cycles start .. hw (one C-level filter): the
                # first run of `dur` free cycles (the bus is free after hw); every taken cycle
                # before it the walk meets once (a DMA-held one counts as dma)
                taken = list(filter(busy.__contains__, range(start, hw + 1)))
                s = start
                if len(taken) != hw + 1 - start:
                    for k in taken:
                        if k - s >= dur:
                            break
                        s = k + 1
                else:
                    s = hw + 1
                dma = self._dma[RES_EXT]
                if dma:
                    self._dma_delay += sum(map(bool, map(dma.get, range(start, s), repeat(0))))
                for k in range(s, s + dur):
                    busy[k] = 1
                if s + dur - 1 > hw:
                    self._ext_hw = s + dur - 1
                return s
        elif dur == 1:
            k = busy.get(start, 0)
            if k < self._capacity[res]:
                busy[start] = k + 1
                return start
        cap = self._capacity[res]
        c = start
        while True:
            for k in range(c, c + dur):
                if busy.get(k, 0) >= cap:
                    c = k + 1
                    if self._dma[res].get(k):
                        self._dma_delay += 1
                    break
            else:
                for k in range(c, c + dur):
                    busy[k] = busy.get(k, 0) + 1
                if res == RES_EXT and c + dur > self._ext_hw:
                    self._ext_hw = c + dur - 1
                return c

    @staticmethod
    def _block(address: int) -> int:
        """Resource of an internal (not external-bus) address: RAM0, RAM1, the peripheral bus, or
        RES_NONE for any other address: ideal memory (the bare runner's default flat RAM: zero
        wait, conflict-free; the issue's "zero-wait, conflict-free memory")."""
        if RAM0_START <= address <= RAM1_END:
            return RES_RAM0 if address <= RAM0_END else RES_RAM1
        if PERIPH_START <= address <= PERIPH_END:
            return RES_PERIPH
        return RES_NONE

    def place_internal(self, address: int, cycle: int) -> int:
        """The CPU's fast loop: take one slot of the internal block holding `address` at `cycle`
        if it is free and return the resource (>= 0; `unplace` gives it back), else -1 (then the
        instruction goes to `cost`).  In a canonical pipeline (`canonical`) `cost` would place an
        ideal-fetch instruction's reads at `_ee` and its writes at `_ee + 1` without delay when
        the slot is free, so this is the same placement."""
        res = self._block(address)
        busy = self._busy[res]
        k = busy.get(cycle, 0)
        if k >= self._capacity[res]:
            return -1
        busy[cycle] = k + 1
        self._calls += 1
        if self._calls >= PRUNE_EVERY:
            self._calls = 0
            self._prune()
        return res

    def unplace(self, res: int, cycle: int) -> None:
        busy = self._busy[res]
        busy[cycle] -= 1

    def dma_access(self, address: int, kind: str, cycle: int, info) -> int:
        """One DMA access from `cycle` (rule dma.steal): it takes the first free slots of its
        resource, after the CPU's accesses already placed; returns the cycle after it.  `info`
        is the CPU's (wait, external) of the address, None for ideal memory (1 cycle)."""
        if info is None:
            return cycle + 1
        rdy, external = info
        if external:
            res = RES_EXT
            dur = (EXT_READ_CYCLES if kind == READ else EXT_WRITE_CYCLES) + self.wait_states(rdy)
        else:
            res = self._block(address)
            if res < 0:
                return cycle + 1
            dur = 1
        s = self._alloc(res, cycle, dur)
        self._dma_delay = 0
        slots = self._dma[res]
        for k in range(s, s + dur):
            slots[k] = slots.get(k, 0) + 1
        self._dma_calls += 1
        if self._dma_calls >= PRUNE_EVERY:
            self._dma_calls = 0
            if cycle > self._ee:
                # the DMA goes on while the CPU idles, its pipeline (_ee) left where it stopped:
                # what lies more than _PRUNE_KEEP behind the DMA's present goes, as the CPU's
                # placements prune behind theirs (the CPU syncs to its present, at or after
                # this cycle, before it places anything again), so that a long idle with the
                # DMA running keeps the timelines small
                self._prune(cycle)
        return s + dur

    def _prune(self, at: int | None = None) -> None:
        # in place (the CPU's timed loop holds the external bus's dict); most entries go, so the
        # few kept are copied rather than the many deleted one by one; behind the pipeline, or
        # behind `at`, a later cycle (the DMA's present while the CPU idles: dma_access)
        keep = (self._ee if at is None else at) - _PRUNE_KEEP
        if self.sorted_prune:
            ext = self._busy[RES_EXT]
            dma_ext = self._dma[RES_EXT]
            hw = self._ext_hw
            for busy in (*self._dma, *self._busy):
                if (busy is ext or busy is dma_ext) and len(busy) > hw + 1 - keep:
                    # the external bus: nothing is taken after _ext_hw, so the entries kept are
                    # those of keep .. _ext_hw (a few dozen), found without sorting the many
                    kept = {k: busy[k] for k in range(keep, hw + 1) if k in busy}
                    busy.clear()
                    busy.update(kept)
                elif busy:
                    ks = sorted(busy)
                    i = bisect_left(ks, keep)
                    if i:
                        tail = ks[i:]
                        kept = dict(zip(tail, map(busy.__getitem__, tail)))
                        busy.clear()
                        busy.update(kept)
            return
        for busy in (*self._dma, *self._busy):
            if busy:
                kept = {k: v for k, v in busy.items() if k >= keep}
                busy.clear()
                busy.update(kept)

    # -- the per-instruction call ------------------------------------------------------------
    def info(self, decoded) -> InstrTiming:
        word = decoded.word
        it = self._info.get(word)
        if it is None:
            it = self._info[word] = instr_timing(decoded, self.settings.dbcond_ar_in_decode)
        return it

    def cost(self, decoded, pc: int, accesses=(), taken: bool = True):
        """Cycles of one executed instruction and their causes (see the module docstring).
        `taken`: for a conditional branch/call/return/trap, whether the condition was true."""
        it = self._info.get(decoded.word)
        if it is None:
            it = self.info(decoded)
        flush = it.flush and (taken or self.settings.untaken_branch_flushes)
        base = it.base if flush or not it.flush else 1
        return self._place(base, flush, it.uses, it.writes, accesses, it.use_names)

    def steady_shape(self) -> bool:
        """True when the CPU's steady path may place the next instruction (emulator/cpu.py
        CPU._timed): fetching may start at `_ee - 2`, D and R of the previous instruction leave
        room for a fetch of any wait states there (`_r_prev <= _ee - 1`, `_e_prev <= _ee`), and
        the external bus is free from `_ee - 2` on (nothing taken after `_ext_hw`)."""
        fs = self._ee - 2
        dp = self._d_prev
        fa = self._fetch_after
        return (dp if dp > fa else fa) == fs and self._r_prev <= fs + 1 and \
            self._e_prev <= fs + 2 and self._ext_hw < fs

    def nop_shape(self) -> bool:
        """True when an instruction with no fetch, no data access, no register group and one
        base cycle (an RPTS-repeated NOP) costs one cycle and leaves the pipeline as
        `sync(_ee + 1)` does, so in this shape again: fetching may start at `_ee - 2` and the
        previous D and R ended by `_ee - 1` and `_ee` (`_place`: D at _ee - 1, R at _ee, E at
        _ee + 1)."""
        dp = self._d_prev
        fa = self._fetch_after
        return (dp if dp > fa else fa) == self._ee - 2 and self._r_prev <= self._ee - 1 and \
            self._e_prev <= self._ee

    def note_nops(self, k: int) -> None:
        """`k` instructions placed in `nop_shape` (CPU._rpts_nops): one base cycle each."""
        self.sync(self._ee + k)
        self.totals["base"] += k
        self.instructions += k
        self._calls += k
        if self._calls >= PRUNE_EVERY:
            self._calls = 0
            self._prune()

    def note_steady(self, instructions: int, base: int, branch: int, wait: int) -> None:
        """Totals of the instructions the CPU's steady path placed (their causes are base,
        branch and wait only)."""
        t = self.totals
        t["base"] += base
        t["branch"] += branch
        t["wait"] += wait
        self.instructions += instructions
        self.steady_instructions += instructions

    def note_placed(self, instructions: int, base: int, wait: int, memory: int) -> None:
        """Totals of the instructions the CPU's timed loop placed with _place's arithmetic for
        their case (CPU._timed, AFTER_READ): counted as the model's own (`instructions`)."""
        t = self.totals
        t["base"] += base
        t["wait"] += wait
        t["memory"] += memory
        self.instructions += instructions

    def interrupt(self, accesses=()):
        """Interrupt entry (vector read and PC push in `accesses`): a CALL-like flush."""
        n = self.settings.interrupt_entry_cycles
        return self._place(n, n > FLUSH_REFILL, GROUP_SP, 0, accesses, "SP")

    def wake(self, accesses=()):
        """An interrupt ends IDLE: interrupt entry plus idle_wakeup_cycles."""
        cyc, causes = self.interrupt(accesses)
        extra = self.settings.idle_wakeup_cycles
        if extra:
            self.advance(extra)
            causes = dict(causes)
            causes["base"] = causes.get("base", 0) + extra
            self.totals["base"] += extra
            cyc += extra
        return cyc, causes

    def _advance(self, d_start, r_start, e_start, ee, flush, writes) -> None:
        """The state for the next instruction after one placed with these stages and end."""
        self._d_prev, self._r_prev, self._e_prev, self._ee = d_start, r_start, e_start, ee
        if flush:
            self._fetch_after = ee - FLUSH_REFILL
        if writes:
            ready = self._ready
            for m in MASKS_WITH[writes]:
                ready[m] = ee + 1
        self._calls += 1
        if self._calls >= PRUNE_EVERY:
            self._calls = 0
            self._prune()
        self.instructions += 1

    def _split(self, extra: int, reg_stall: int, waits: int) -> tuple[int, int, int, int]:
        """An instruction's cycles beyond its base as (register, dma, wait, memory): the
        register stall first, then the DMA's delay, then wait states, the rest memory."""
        rg = reg_stall if reg_stall < extra else extra
        rest = extra - rg
        dm = self._dma_delay if self._dma_delay < rest else rest
        rest -= dm
        wt = waits if waits < rest else rest
        return rg, dm, wt, rest - wt

    def _add_totals(self, b, br, rg, dm, wt, mem) -> None:
        t = self.totals
        t["base"] += b
        t["branch"] += br
        t["register"] += rg
        if dm:
            t["dma"] = t.get("dma", 0) + dm
        t["wait"] += wt
        t["memory"] += mem

    def place_fetch(self, base, flush, uses, writes, rdy):
        """`_place(base, flush, uses, writes, [its fetch], "", lean=True)` for an instruction
        whose only access is its fetch, external with RDY wait states `rdy` (< _WTAB), the cache
        off and notes off (the CPU's timed loop): the same arithmetic for that case, without the
        access loop; returns (cycles, canonical(), steady_shape()) after it."""
        self._dma_delay = 0
        fs = self._d_prev if self._d_prev > self._fetch_after else self._fetch_after
        w = self._wtab[rdy]
        if fs > self._ext_hw:
            # _alloc's first case: the external bus free from fs on
            busy = self._busy[RES_EXT]
            for k in range(fs, fs + EXT_READ_CYCLES + w):
                busy[k] = 1
            self._ext_hw = fs + EXT_READ_CYCLES + w - 1
            f_end = fs + w
        else:
            f_end = self._alloc(RES_EXT, fs, EXT_READ_CYCLES + w) + w
        d_start = f_end + 1 if f_end + 1 > self._r_prev else self._r_prev
        d_work = d_start
        if uses:
            ready = self._ready[uses]
            if ready > d_work:
                d_work = ready
        r_start = d_work + 1 if d_work + 1 > self._e_prev else self._e_prev
        e_start = r_start + 1 if r_start + 1 > self._ee + 1 else self._ee + 1
        ee = e_start + base - 1
        cycles = ee - self._ee
        self._advance(d_start, r_start, e_start, ee, flush, writes)
        b, br = base_split(base, flush)
        extra = cycles - base
        if extra:
            self._add_totals(b, br, *self._split(extra, d_work - d_start, w))
        else:
            t = self.totals
            t["base"] += b
            t["branch"] += br
        # canonical() and steady_shape() of the state left
        fs = d_start if d_start > self._fetch_after else self._fetch_after
        if fs != ee - 2:
            return cycles, False, False
        return cycles, True, r_start <= fs + 1 and e_start <= fs + 2 and self._ext_hw < fs

    def _place(self, base, flush, uses, writes, accesses, use_names, lean=False):
        """Place one instruction (or interrupt entry); (cycles, causes).  `lean` (the CPU's timed
        loop, notes off): the causes go to `totals` only and None is returned for them."""
        notes = [] if self.settings.notes else None
        wtab = self._wtab
        self._dma_delay = 0
        # F: when the F stage is free and fetching is allowed
        fs = self._d_prev if self._d_prev > self._fetch_after else self._fetch_after
        f_end = fs
        waits = 0
        reads = ()
        wrs = ()
        if accesses:
            reads = []
            wrs = []
            for acc in accesses:
                kind = acc[1]
                if kind == FETCH:
                    address, _, rdy, external = acc
                    if external:
                        if self.cache.fetch(address):
                            s = self._alloc(RES_CACHE, fs, 1)
                            f_end = s
                            if notes is not None:
                                notes.append("cache hit")
                        else:
                            w = wtab[rdy] if rdy < _WTAB else self.wait_states(rdy)
                            s = self._alloc(RES_EXT, fs, EXT_READ_CYCLES + w)
                            f_end = s + w
                            waits += w
                            if notes is not None and self.cache.enabled:
                                notes.append("cache miss")
                    else:
                        res = self._block(address)
                        f_end = self._alloc(res, fs, 1) if res >= 0 else fs
                elif kind == READ:
                    reads.append(acc)
                else:
                    wrs.append(acc)
        # D: after F, when D is free; address generation waits for the register groups
        d_start = f_end + 1 if f_end + 1 > self._r_prev else self._r_prev
        d_work = d_start
        reg_stall = 0
        if uses:
            ready = self._ready[uses]
            if ready > d_work:
                d_work = ready
            reg_stall = d_work - d_start
            if reg_stall and notes is not None:
                notes.append(f"+{reg_stall} register conflict {use_names}")
        # R: after D, when R is free; operand reads
        r_start = d_work + 1 if d_work + 1 > self._e_prev else self._e_prev
        r_end = r_start
        for address, _, rdy, external in reads:
            if external:
                w = wtab[rdy] if rdy < _WTAB else self.wait_states(rdy)
                s = self._alloc(RES_EXT, r_start, EXT_READ_CYCLES + w)
                end = s + w
                waits += w
                self._last_ext_read_end = end
            else:
                res = self._block(address)
                end = self._alloc(res, r_start, 1) if res >= 0 else r_start
            if end > r_end:
                r_end = end
        # E: after R, when E is free; lasts the base cycles; writes
        e_start = r_end + 1 if r_end + 1 > self._ee + 1 else self._ee + 1
        ee = e_start + base - 1
        for address, _, rdy, external in wrs:
            if external:
                w = wtab[rdy] if rdy < _WTAB else self.wait_states(rdy)
                s = self._alloc(RES_EXT, e_start, EXT_WRITE_CYCLES + w)
                if s == self._last_ext_read_end + 1:
                    # SPRU031 9: a write right after a read takes three cycles
                    k = s + EXT_WRITE_CYCLES + w
                    busy = self._busy[RES_EXT]
                    busy[k] = busy.get(k, 0) + 1
                    if k > self._ext_hw:
                        self._ext_hw = k
                    dur = EXT_WRITE_AFTER_READ_CYCLES + w
                else:
                    dur = EXT_WRITE_CYCLES + w
                waits += w
                end = s + dur - (2 if self.settings.posted_write_tail else 1)
            else:
                res = self._block(address)
                end = self._alloc(res, e_start, 1) if res >= 0 else e_start
            if end > ee:
                ee = end
        cycles = ee - self._ee
        self._advance(d_start, r_start, e_start, ee, flush, writes)
        # causes
        b, br = base_split(base, flush)
        extra = cycles - base
        if extra == 0 and notes is None:
            key = (b, br)
            causes = self._base_causes.get(key)
            if causes is None:
                causes = self._base_causes[key] = {"base": b, "branch": br} if br else {"base": b}
            t = self.totals
            t["base"] += b
            t["branch"] += br
            return cycles, causes
        rg, dm, wt, mem = self._split(extra, reg_stall, waits)
        if lean and notes is None:
            # the same sums as the causes dict below gives totals
            self._add_totals(b, br, rg, dm, wt, mem)
            return cycles, None
        causes = {"base": b}
        if br:
            causes["branch"] = br
        if rg:
            causes["register"] = rg
        if dm:
            causes["dma"] = dm
            if notes is not None:
                notes.append(f"+{dm} DMA")
        if wt:
            causes["wait"] = wt
            if notes is not None:
                notes.append(f"+{wt} wait")
        if mem:
            causes["memory"] = mem
            if notes is not None:
                notes.append(f"+{mem} memory conflict")
        t = self.totals
        for k, v in causes.items():
            t[k] = t.get(k, 0) + v
        self.last_notes = tuple(notes) if notes is not None else ()
        return cycles, causes


#: the resource of an internal address by its page (the CPU's steady path: one list index)
BLOCK_OF_PAGE = _page_blocks()
