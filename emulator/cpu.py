"""The TMS320C31 CPU: registers, instruction execution, interrupts, repeat and delay-slot state.

Registers (`cpu.r`, a list indexed by `emulator.isa` register numbers): R0-R7 are 40-bit ints
`(exp & 0xFF) << 32 | man32` (exactly the `emulator.fpu` representation); integer instructions use
bits 31-0 and leave 39-32 unchanged (SPRU031 3.1.1: "Bits 39-32 remain unchanged. This is true for
all shift operations").  AR0-AR7, DP, IR0, IR1, BK, SP, ST, IE, IF, IOF, RS, RE, RC are 32-bit.
`cpu.pc` is the 24-bit program counter.

Execution model (speed, the hot path): every instruction word is decoded once (`emulator.decode`)
and turned into Python source for one specialised function (operand modes, registers, constants
and flag rules resolved at compile time), compiled and cached by address in `bus.code_cache`; a
write to that address drops the entry.  A handler returns the next PC; the fast loop in `run()`
only indexes the cache, calls the handler, adds its base cycles and checks the RPTB end address.
Anything unusual (delay slots, RPTS, interrupts, idle, observers, timing model, low-power clock,
breakpoints) makes a handler "call for attention" (`_lim[0] = 0`), which drops to the careful
one-instruction-at-a-time path `_step()`.

Cycle counting: without a timing model, the base cycles of the instruction table (`Form.cycles`).
With `cpu.timing = TimingModel(...)` (docs/timing.md) the CPU hands the model every
instruction's accesses (its fetch with the region's wait states and external flag, the data reads
and writes, none for the repeated fetches of RPTS) and charges what the model says.  Speed: the
timed loop `_timed()` only calls the model for instructions that need it.  An instruction whose
fetch and data are ideal memory (not the external bus, not RAM0/RAM1/the peripheral bus: the bare
runner's flat RAM) and which does not stall costs exactly its base cycles when the model's pipeline
is canonical (`TimingModel.canonical`), and keeps it canonical; the loop charges those inline and
keeps the register-conflict windows (`model._ready`) itself.  The firmware's shape, an uncached
external fetch on a free bus with at most one free internal data slot and no stall, the loop
places itself too (the steady path, `_timed`'s docstring); everything else (a fetch from internal
RAM, an external data access, a register stall, a busy bus) goes to the model's placement.

Settings (named; documentation silent or unclear):
  AR_MODIFY_BITS, OVM_ALL_DESTINATIONS, INTERRUPT_ENTRY_CYCLES, INT_PIN_MODE,
  INT_ACK_DELAY_CYCLES, INT_MIN_LOW_CYCLES, LOPOWER_FACTOR, HALT_ON_IDLE_WITHOUT_IE, SWI_HALTS,
  PAR_LOAD_ORDER, PAR_MPY_NZ.
"""
from __future__ import annotations

import itertools
import re

#: addresses whose compiled handlers are kept (a firmware uses about a thousand; random bytes run
#: as code would add about 2.4 KB each without end): past it the cache is emptied (our choice)
CODE_CACHE_ENTRIES = 16384
#: distinct handler sources kept compiled (most addresses share one), for every CPU of the
#: process: a code object depends on its source only (our choice: a run's second board, a batch
#: worker's next run, compiles nothing it has compiled before)
CODE_OBJECTS_KEPT = 4096
_CODE_OBJECTS: dict[tuple[str, bool], object] = {}     # (source, tidied) -> code

from .decode import Decoded, ShortFloat, Target, decode
from .asm.operands import Direct, Imm, Indirect, Reg
from . import fpu, isa
from . import loops as _loops
from .bus import (ADDRESS_MASK, PAGE_BITS, PAGE_MASK, NUM_PAGES, PERIPH_START, RAM1_END,
                  WORD_MASK, Bus, BusError, CodeCache)
from .timing import (BLOCK_OF_PAGE, EXT_READ_CYCLES, EXT_WRITE_CYCLES, FETCH, FLUSH_REFILL,
                     READ, RES_EXT, RES_RAM0, RES_RAM1, WRITE, base_split,
                     INTERRUPT_ENTRY_CYCLES, MASKS_WITH, PRUNE_EVERY)
from .isa import (INDIRECT_MODES, REG_BK, REG_DP, REG_IE, REG_IF, REG_IOF, REG_IR0, REG_IR1,
                  REG_NUM, REG_RC, REG_RE, REG_RS, REG_SP, REG_ST, ST_C, ST_CC, ST_CE,  # noqa: F401
                  ST_CF, ST_GIE, ST_LUF, ST_LV, ST_MASK, ST_N, ST_OVM, ST_RM, ST_UF, ST_V, ST_Z)

M32 = 0xFFFFFFFF
# CPU._timed's steady path (and its superblocks) take a fetch's bus cycles as fs .. ds - 1, w + 1
# of them, where D starts: that is EXT_READ_CYCLES + w only for a one-cycle read (SPRU031 9)
assert EXT_READ_CYCLES == 1, "the steady path's fetch placement assumes one-cycle reads"
EXP40 = 0xFF00000000

# -- ST bits: emulator.isa (the register file's definition) ---------------------------------------
FLAG_BITS = {"C": ST_C, "V": ST_V, "Z": ST_Z, "N": ST_N, "U": ST_UF}

# -- interrupts (SPRU031 3.1.8/3.1.9, C31: IE/IF bit numbers) -----------------------------------
INT0, INT1, INT2, INT3, XINT0, RINT0, TINT0, TINT1, DINT = 0, 1, 2, 3, 4, 5, 8, 9, 10
#: kinds of CPU.log entries (the compiled core's LG_INTERRUPT / LG_IDLE)
LOG_INTERRUPT, LOG_IDLE = 1, 2
INTERRUPT_NAMES = {0: "INT0", 1: "INT1", 2: "INT2", 3: "INT3", 4: "XINT0", 5: "RINT0",
                   8: "TINT0", 9: "TINT1", 10: "DINT"}
#: CPU interrupt bits of IE/IF (bits 16-26 of IE are the DMA's enables)
CPU_INT_MASK = 0x7FF

# -- vectors (SPRU031 fig. 3-x memory maps; C31 data sheet) --------------------------------------
MODES = ("microprocessor", "bootloader")
RESET_VECTOR = 0x000000              # microprocessor mode: word 0 holds the reset address
#: microprocessor mode: interrupt bit b has its vector (an address) at word b + 1
INT_VECTOR_BASE = 0x000001
TRAP_VECTOR_BASE = 0x000020          # TRAP N: word 0x20 + N
#: boot-loader (microcomputer) mode: branch instructions at 0x809FC1 + b, traps at 0x809FE0 + N
BOOT_INT_BRANCH_BASE = 0x809FC1
BOOT_TRAP_BRANCH_BASE = 0x809FE0

# IOF (SPRU031 3.1.10): 1 I/OXF0, 2 OUTXF0, 3 INXF0, 5 I/OXF1, 6 OUTXF1, 7 INXF1
IOF_IO = (0x02, 0x20)
IOF_OUT = (0x04, 0x40)
IOF_IN = (0x08, 0x80)
IOF_WRITABLE = 0x66

# -- settings ------------------------------------------------------------------------------------
#: Indirect-addressing AR updates: SPRU031 6.x gives the ARAUs 24-bit addresses and DBcond says
#: "the 8 MSBs are unmodified"; chosen: every AR modification is 24-bit, bits 31-24 kept.
AR_MODIFY_BITS = 24
#: OVM saturation: SPRU031 states it for integer results without naming destinations; chosen:
#: applies whatever the destination register (flags still change only for R0-R7).
OVM_ALL_DESTINATIONS = True
#: cycles added when an interrupt is taken without a timing model: emulator.timing's figure (one
#: source; with a model the model's interrupt() gives the cost)
#: The CPU hands each instruction's memory accesses to `cpu.timing` (docs/timing.md)
TIMING_ACCESSES = True
#: INT0-INT3 (active low).  "level" (the C31's behaviour): the IF bit is set while the pin is low
#: and stays set (a latch) until the acknowledge or software clears it; if INTn is still low at the
#: acknowledge the bit "is cleared for only one cycle and then set again" (SPRU031 7.6.5, p. 7-32),
#: so a pin held low is taken again after RETI - "multiple interrupts may be triggered when the
#: signal is active for a long period of time" (TI TechBits on the C32, whose ST INT-config bit
#: adds an edge mode the C30/C31 lack).  "edge": set on the high-to-low transition only (the C32's
#: option; not C31 silicon).
INT_PIN_MODE = "level"
#: Level mode: the pin must still be low more than this many cycles after the acknowledge for the
#: IF bit to come back.  SPRU031 (7-45, C30 silicon note) advises interrupt pulses "between 1 and 2
#: instruction cycles" to be recognised once; TI gives no acknowledge-to-resample figure, so
#: chosen: 2 (a 1- or 2-cycle pulse is taken once, a 3-cycle one that is acknowledged at once
#: twice).
INT_ACK_DELAY_CYCLES = 2
#: A low level must last at least this many cycles to be sampled (SPRU031: the pins are sampled
#: once per H1 cycle; a pin that goes low and high again within the same cycle is not seen).
INT_MIN_LOW_CYCLES = 1
#: LOPOWER: H1 = CLKIN/16 instead of CLKIN/2, so each instruction cycle lasts 8 nominal cycles.
LOPOWER_FACTOR = 8
#: IDLE with no CPU interrupt enabled can never wake up: halt the run ("idle") instead.
HALT_ON_IDLE_WITHOUT_IE = True
#: SWI (an emulator trap on the C3x) stops the run with halt reason "swi".
SWI_HALTS = True
#: LDF||LDF / LDI||LDI with the same destination: chosen: the second (src1 -> dst1) wins.
PAR_LOAD_ORDER = "second-wins"
#: N and Z after MPYF3||ADDF3, MPYF3||SUBF3, MPYI3||ADDI3, MPYI3||SUBI3.  SPRU031 chapter 13's
#: pages for them could not be retrieved (see tests/emulator/test_cpu_parallel_flags.py); chosen:
#: "zero" - N = 0 and Z = 0 (as recalled from those pages' status-bit lists, and as MAME's integer
#: forms do); "add" - N and Z from the add/subtract result.  Either way V = either operation's
#: overflow, UF = either operation's underflow (0 for the integer forms), LV/LUF latch them, C is
#: unaffected.
PAR_MPY_NZ = "zero"

#: semantics that may not sit in a delay slot (SPRU031 8.x / 13: branches, calls, traps, returns,
#: repeats, IDLE)
FORBIDDEN_IN_SLOT = {"br", "brd", "call", "rptb", "bcond", "dbcond", "callcond", "trapcond",
                     "reticond", "retscond", "rpts", "idle", "idle2", "swi"}
SPECIAL_REGS = {REG_ST, REG_IE, REG_IF, REG_IOF, REG_RS, REG_RE, REG_RC}
#: names in a handler's source that may call for attention by nature: such an instruction ends
#: a superblock
_ATTENTION_NAMES = frozenset({"wreg", "dly", "rpts_", "rptb_", "idle_", "reti_", "trap_", "swi_",
                              "lopower_", "interlock_", "illegal_"})


#: RPTS of a NOP without operand: the repeats are charged at once (CPU._rpts_nops; the instance's
#: rpts_nop_batch).  Not a hardware fact: the same cycles with less work (off: one _step each;
#: tests/emulator/test_timing_steady.py runs programs both ways)
RPTS_NOP_BATCH = True
#: the timed loop's steady path keeps the model's state for a run of steady instructions in
#: locals (the external bus cycles its fetches took, the last one's stages) and tells the model
#: when the run ends: before anything else reads or changes the model (a device access, cost(),
#: a prune, a superblock, the loop's end).  Not a hardware fact: the same state with less work
#: (the instance's lazy_steady; off: stored per instruction; tests/emulator/test_superblocks.py
#: runs programs both ways)
LAZY_STEADY = True
#: a write to ST/IE/IF/RE calls for attention (CPU._wreg; the handlers store RS and RC without
#: it: the loops read them live) only when the hot loops would not go on at once after it
#: (CPU._resume): when it may let an interrupt be taken, or changes ST.RM or RE (IOF writes always
#: call).  Not a hardware fact: the same run with fewer ways out of the loop (the instance's
#: quiet_wreg; off: every such write calls; tests/emulator/test_superblocks.py)
QUIET_REGISTER_WRITES = True
#: an INTn pin change, an internal interrupt request or RETI calls for attention (see
#: CPU._interrupt_lines_changed) only when an interrupt may be taken now (or the INTn latch would
#: set an IF bit).  Not a hardware fact: the same run with fewer ways out of the loop (the
#: instance's quiet_lines; off: every one calls; tests/emulator/test_timing_steady.py)
QUIET_INTERRUPT_LINES = True
#: the timed loop gives an instruction whose only access is its external fetch, outside the
#: steady shape, to TimingModel.place_fetch (the model's _place for that case, without its access
#: loop).  Not a hardware fact: the same placement with less work (the instance's
#: place_fetch_only; off: _place; tests/emulator/test_superblocks.py runs programs both ways)
PLACE_FETCH_ONLY = True
#: an external data write in the timed loop's steady shape, and the instruction after an
#: external data access placed there (a device or an EPROM constant: the bus is taken by the
#: access when it would fetch; a read right after it too), are placed by the loop with
#: TimingModel._place's arithmetic for those cases (emulator/loops.py after_write,
#: after_read_check), not by place_fetch or _place.  Not a hardware fact: the same placement
#: with less work (the instance's after_read; off: the model; tests/emulator/test_superblocks.py
#: runs programs both ways and counts pair costs by hand)
AFTER_READ = True
#: timed handlers read and write whole pages of plain internal RAM themselves and record the
#: access for the timing model as CPU._rd_t/_wr_t would (_inline_timed).  Not a hardware fact:
#: the same accesses without the call (the instance's inline_ram; off: _rd_t/_wr_t;
#: tests/emulator/test_superblocks.py runs programs both ways).  Off by default: on the board it
#: saves about 1 % of the steady run and its larger handlers cost about as much to compile in
#: the first emulated second (measured at load 2, robot trace)
INLINE_TIMED_RAM = False
#: after a call for attention the hot loops go on by themselves when run() would start them again
#: at once (CPU._resume; the instance's resume_after_attention).  Not a hardware fact: the same
#: run without the way out and in (off: the loop ends; tests/emulator/test_timing_steady.py)
RESUME_AFTER_ATTENTION = True
#: when the hot loop's limit is an event's cycle, it fires the events due itself and goes on
#: when run() would start it again at once (no interrupt to take, ...: CPU._resume; the
#: instance's events_in_loop).  Not a hardware fact: the same run without the way out and in
#: (off: the loop ends and run() fires them; tests/emulator/test_timing_steady.py)
EVENTS_IN_LOOP = True
#: the hot loops run a delayed branch's slots themselves (untimed: CPU._slots; timed: the loop's
#: own paths, counted down, emulator/loops.py slot_countdown; the instance's slots_in_loop).
#: Not a hardware fact: what run() and `_step` would do, with less work (off: the loop ends and
#: `_step` runs each slot; tests/emulator/test_timing_steady.py)
SLOTS_IN_LOOP = True
#: each handler's source is made smaller before it is compiled (_tidy: copies and literals
#: propagated, assignments nobody reads dropped; the instance's tidy_handlers).  Not a hardware
#: fact: the same results in fewer steps (off: the source as generated;
#: tests/emulator/test_handler_tidy.py)
TIDY_HANDLERS = True
#: the untimed loop keeps the profile (cycles by address, when kept: the budget meter) by
#: straight-line runs: a run is counted once where it ends (CPU._runs), and the counts are
#: folded in with each address's cycles before anything is compiled again or the profile is
#: read, instead of a dict update per instruction (the instance's run_profile).  Not a hardware
#: fact: the same profile with less work (off: per instruction;
#: tests/emulator/test_timing_steady.py)
RUN_PROFILE = True
#: the counted runs are folded into the profile when more first addresses than this wait (our
#: choice: a bound on their memory; a firmware has a few hundred)
RUNS_PENDING = 4096
#: superblocks (CPU._block): a straight-line run of instructions compiled into one function from
#: the handlers' source, its bookkeeping (cycles, instruction count, the timed loop's steady-path
#: placement, profile) summed.  Not a hardware fact: the same run with less work (the instance's
#: superblocks; off: one instruction at a time; tests/emulator/test_superblocks.py runs programs
#: both ways and compares everything).  Off by default: on the board's firmware the blocks are
#: short (about 4.5 instructions between device accesses and calls for attention) and compiling
#: them costs more than they save in a run of a few emulated seconds (measured at load 4-5, 3 s
#: of the robot trace: timed 1.24-1.32x real time off against 1.10-1.18x on, untimed 3.0x against
#: 2.4x; 15 s timed 1.12x against 1.15x); the bench's integer kernel runs 1.4x faster untimed.
#: Since the steady path has its own loop (LAZY_STEADY; blocks run instead of it) they are slower
#: on the board still: 4 s of the robot trace after the first, timed, 0.91x the speed off.
#: Untimed with the profile by runs, blocks tried only where a run starts were measured too (not
#: kept): they ran 52 % of the instructions (5.3 a block) and saved about 0.6 % of the host
#: instructions (callgrind), while the code cache they need (bus.CodeCache, a dict subclass that
#: tells them of dropped entries) costs 3 %
SUPERBLOCKS = False
#: instructions at most in one superblock (our choice)
BLOCK_MAX_INSTRUCTIONS = 32
#: shorter straight runs are left to the loop (a block's call and bookkeeping cost about what
#: the loop spends on a few instructions; our choice)
BLOCK_MIN_INSTRUCTIONS = 2
#: a superblock is built where the loop has come this many times (our choice)
BLOCK_HOT = 64
#: traces (CPU._block with trace=True; the instance's traces): superblocks that go on through
#: branches, calls and returns (along the way the loop last took each one; a guarded exit where
#: it goes the other way), through register writes and internal data accesses that call for
#: attention only when the loop would stop (the trace tests the loop's own limit before each
#: instruction), with the timed loop's steady-path placement summed over the whole trace (the
#: fetch gaps after flushing instructions included).  A trace is built at a branch target the
#: timed loop's steady path has reached TRACE_HOT times; between traces that loop runs as
#: without them (the untimed loop: at a control transfer's next PC).  Not a hardware fact: the
#: same run with less work (off: one instruction at a time; tests/emulator/test_superblocks.py
#: runs programs both ways and compares everything).  Off by default: on the board's firmware
#: they end at its device accesses and external constant reads (the steady shape ends there)
#: and at branches that go both ways, average 8.8 instructions (63 % of the instructions run in
#: them) and cut the timed run from 361 to 285 bytecodes an instruction, but save no time that
#: can be measured (1 s to 4 s of the robot trace, process time, the two alternating in one
#: process at load 4: timed 1.23x against 1.20x real time, untimed 2.61x against 2.94x), and
#: compiling them costs about 0.46 s in the first emulated second (timed; 0.23 s untimed)
TRACES = False
#: instructions at most in one trace (our choice)
TRACE_MAX_INSTRUCTIONS = 64
#: a trace is built where the timed loop has come this many times (our choice)
TRACE_HOT = 16
#: shorter traces are left to the steady path's loop (our choice)
TRACE_MIN_INSTRUCTIONS = 4
_MISSING = object()
#: instruction words -> their decoding, for the untimed delay-slot check of CPU._step (its form
#: and mnemonic depend on the word only)
_SLOT_DECODED: dict = {}
#: instruction words -> whether they are a NOP without an operand (CPU._rpts_nops)
_PLAIN_NOP: dict[int, bool] = {}


class Halt(Exception):
    """Raised by a handler to stop the run before the instruction completes."""

    def __init__(self, reason: str, detail: str = ""):
        self.reason = reason
        self.detail = detail
        super().__init__(f"{reason}: {detail}" if detail else reason)


# -- condition tables: CT[code][st & 0x7F] -> bool -----------------------------------------------
def _cond(code: int, st: int) -> bool:
    c, v, z, n = st & 1, st >> 1 & 1, st >> 2 & 1, st >> 3 & 1
    uf, lv, luf = st >> 4 & 1, st >> 5 & 1, st >> 6 & 1
    return bool({0: 1, 1: c, 2: c | z, 3: (not c) and (not z), 4: not c, 5: z, 6: not z, 7: n,
                 8: n | z, 9: (not n) and (not z), 10: not n, 12: not v, 13: v, 14: not uf,
                 15: uf, 16: not lv, 17: lv, 18: not luf, 19: luf, 20: z | uf}[code])


COND_TABLE = {code: tuple(_cond(code, st) for st in range(128)) for code in isa.CONDITIONS}

_REV12 = [int(f"{i:012b}"[::-1], 2) for i in range(4096)]


def rev24(v: int) -> int:
    return _REV12[v & 0xFFF] << 12 | _REV12[(v >> 12) & 0xFFF]


def _ash(x: int, k: int):
    """ASH (SPRU031 13-71): x (32-bit pattern) shifted by signed k; returns (res, C, V).
    Left: C = last bit out, V = 1 if the signed result does not fit 32 bits.  Right: sign fill."""
    sx = x - ((x & 0x80000000) << 1)
    if k == 0:
        return x, 0, 0
    if k > 0:
        full = sx << k
        c = (x >> (32 - k)) & 1 if k <= 32 else 0
        v = 0 if -0x80000000 <= full <= 0x7FFFFFFF else 1
        return full & M32, c, v
    n = -k
    return (sx >> n) & M32, (sx >> (n - 1)) & 1, 0


def _lsh(x: int, k: int):
    """LSH (SPRU031 13-x): logical shift; returns (res, C, V=0)."""
    if k == 0:
        return x, 0, 0
    if k > 0:
        c = (x >> (32 - k)) & 1 if k <= 32 else 0
        return (x << k) & M32, c, 0
    n = -k
    c = (x >> (n - 1)) & 1 if n <= 32 else 0
    return x >> n, c, 0


def _block_switch(attr: str, doc: str) -> property:
    """A CPU switch that changes which compiled code the hot loops may use: setting it to a new
    value calls CPU._blocks_switched."""
    def get(self) -> bool:
        return getattr(self, attr)

    def set_(self, on: bool) -> None:
        on = bool(on)
        if on != getattr(self, attr):
            setattr(self, attr, on)
            self._blocks_switched()
    return property(get, set_, doc=doc)


class CPU:
    """See the module docstring.  `mode` is the MCBL/MP pin: "microprocessor" or "bootloader"."""
    #: not machine state (emulator/snapshot.py): the debugger's breakpoints and observers, the
    #: run loop built for them, the compiled instructions (the bus drops a changed page's) and
    #: their cycles (_snapshot_taking folds the runs counted with them first), the delay slots
    #: found fit (by cache entry)
    _SNAPSHOT_SKIP = ("breakpoints", "_observers", "_ns", "code", "_cyc_of", "_blocks",
                      "_blk_seen", "_superblocks", "_traces", "_brl", "_trace_ends", "_blk_src",
                      "_trace_prof", "_trace_prof_u", "_slot_ok")

    def __init__(self, bus: Bus, sched, mode: str = "microprocessor", onchip: bool = True):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, not {mode!r}")
        self.bus = bus
        self.sched = sched
        # a device scheduling an event sooner than the run loop's limit makes the loop look again
        sched.on_earlier = self._attention
        self.mode = mode
        self.r = [0] * isa.NUM_REGS
        self.pc = 0
        self.cycles = 0
        self.instructions = 0
        self.code = bus.code_cache
        #: superblocks by (start address, last address allowed or -1); None: none starts there
        self._blocks: dict = {}
        self._blk_seen: dict = {}         # superblock keys not built yet -> times come there
        self._superblocks = False
        self._traces = False
        self._brl: dict = {}              # traces: branch address -> the next PC it last gave
        #: traces end at these addresses: branches that went both ways, instructions the steady
        #: path could not place (a device access, two accesses, a full slot)
        self._trace_ends: set = set()
        self._blk_src: dict = {}          # (address, word) -> its handler's body for blocks
        self._trace_prof = None           # the profile dict the timed traces add to
        self._trace_prof_u = None         # and the untimed ones
        self.block_instructions = 0       # instructions run inside superblocks (tests, profiles)
        self.trace_builds = 0             # traces compiled, and their instructions (profiles)
        self.trace_built_instructions = 0
        self.trace_runs = 0               # traces run (profiles: the average trace's length)
        self.trace_guard_exits = 0        # traces left at a branch that went the other way
        self._lim = [0]
        self.idle = False
        self.lowpower = False
        self.halt_pending = None          # (reason, detail) set by handlers that complete
        self.last_halt = None             # (reason, detail, pc, word) of the last stop
        self._delay = 0                   # delay-slot instructions still to run
        self._delay_target = None         # branch target after the slots (None: not taken)
        self._rpts = False                # RPTS in progress (not interruptible)
        self.pins = 0xF                   # INT0-INT3 levels (1 = high = inactive)
        self._low_at = [0, 0, 0, 0]       # cycle each pin last went low
        self._ack_at = [None] * 4         # cycle of the acknowledge while the pin was low
        self.xf_in = [0, 0]               # levels on XF0/XF1 when configured as inputs
        self.on_xf = None                 # callback(n, level) when an XF output changes
        self.pc_of_current_instruction = 0
        self.breakpoints: set[int] = set()
        self._break_skip = None
        self._timing = None
        self._acc: list = []              # data accesses of the current instruction (timed mode)
        self._acc_pc = 0                  # the instruction that made them
        self._tpages: list = [None] * NUM_PAGES    # timed mode: page -> (wait, external) cache
        self._rpts_first = False          # RPTS: the repeated instruction not yet fetched
        self.rpts_nop_batch = RPTS_NOP_BATCH
        self.lazy_steady = LAZY_STEADY
        self.quiet_wreg = QUIET_REGISTER_WRITES
        self.quiet_lines = QUIET_INTERRUPT_LINES
        self.place_fetch_only = PLACE_FETCH_ONLY
        self.after_read = AFTER_READ
        #: instructions the timed loop placed for the model (AFTER_READ: external writes and the
        #: instructions after external accesses; a count for tests and profiles)
        self.after_read_placed = 0
        self._inline_ram = INLINE_TIMED_RAM
        self.resume_after_attention = RESUME_AFTER_ATTENTION
        self.events_in_loop = EVENTS_IN_LOOP
        self.slots_in_loop = SLOTS_IN_LOOP
        self.tidy_handlers = TIDY_HANDLERS
        self.run_profile = RUN_PROFILE
        self._run_end = 0                 # the cycle run() runs to (the hot loops' events)
        self._fast_mode = False           # the timed loop charges the current instruction itself
        self._placed: list = []           # its internal slots taken directly (see _place)
        self._placed_at = None
        self.last_causes = None           # timed mode: causes of the last instruction (_step)
        self._observers = []
        #: the budget meter's record (enable_budget_log): interrupts taken and IDLEs run, in order,
        #: as (LOG_INTERRUPT, bit, cycles before, cycles after, entry cycles, TINT0's last match
        #: or -1) and (LOG_IDLE, 0, cycles before, cycles after, 0, -1); and cycles per PC
        self.log: list | None = None
        self._profile: dict | None = None
        #: the untimed loop's profile by straight-line runs (RUN_PROFILE): first address -> {last
        #: address: times run}, folded into the profile with each address's cycles as compiled
        #: (_cyc_of) before anything is compiled again or the profile is read
        self._runs: dict[int, dict[int, int]] = {}
        self._cyc_of: dict[int, int] = {}
        #: delay-slot instructions _slots found fit for a slot: address -> the code cache entry
        #: it checked (a new entry, for a changed word, is checked again)
        self._slot_ok: dict[int, tuple] = {}
        self._idle_at = None              # an IDLE ran: its start cycle, to log when it ends
        self.violations: list[str] = []
        self.on_violation = None          # callback(message) (the board's violation context)
        self.timer_hooks = []             # on-chip devices that want to know about LOPOWER etc.
        bus.pc_source = lambda: self.pc_of_current_instruction
        self._ns = self._namespace(observed=False)
        self.superblocks = SUPERBLOCKS
        self.traces = TRACES
        self.periph = None
        if onchip:
            from . import onchip as _onchip
            self.periph = _onchip.attach(self)

    # ------------------------------------------------------------------------------------------
    # public interface
    # ------------------------------------------------------------------------------------------
    def reset(self) -> None:
        """Hardware reset (SPRU031 7.x): registers cleared (ST, IE, IF, IOF = 0), PC from the reset
        vector (microprocessor mode: word 0).  Boot-loader mode starts the boot loader at 0 (the
        board supplies it; a bare run gives --entry)."""
        self.r = [0] * isa.NUM_REGS
        self._ns = self._namespace(observed=bool(self._observers))
        self.code.clear()
        self.idle = False
        self.lowpower = False
        self._delay = 0
        self._delay_target = None
        self._rpts = False
        self.halt_pending = None
        if self.mode == "microprocessor":
            self.pc = self.bus.read(RESET_VECTOR) & ADDRESS_MASK
        else:
            self.pc = 0
        if self.periph is not None:
            self.periph.reset()
        if self._timing is not None:
            self._timing_reset()
        self._attention()

    # -- superblocks ------------------------------------------------------------------------
    #: whether the hot loops build and run superblocks (SUPERBLOCKS); on, the compiled
    #: instructions are kept in a bus.CodeCache, which tells the CPU when one is dropped (blocks
    #: follow); off, a plain dict (its lookups are faster)
    superblocks = _block_switch("_superblocks", "Whether the hot loops build and run "
                                "superblocks (SUPERBLOCKS).")
    #: whether the timed loop builds and runs traces (TRACES)
    traces = _block_switch("_traces", "Whether the timed loop builds and runs traces (TRACES).")

    def _blocks_switched(self) -> None:
        """Superblocks or traces turned on or off: while either is on the compiled instructions
        are kept in a bus.CodeCache, which tells the CPU when one is dropped (blocks follow);
        else a plain dict (its lookups are faster)."""
        on = self._superblocks or self._traces
        old = self.bus.code_cache
        if on and isinstance(old, CodeCache) or not on and not isinstance(old, CodeCache):
            new = old
        else:
            new = None
        if new is None:
            new = CodeCache() if on else {}
            if on:
                new.on_drop = self._code_dropped
            elif isinstance(old, CodeCache):
                old.on_drop = None
            self.bus.code_cache = self.code = new
        for d in self._blocks.values():
            d.clear()
        self._blk_seen.clear()
        self._brl.clear()
        self._trace_ends.clear()
        self._ns = self._namespace(observed=bool(self._observers))
        self._attention()

    @property
    def inline_ram(self) -> bool:
        """Whether timed handlers access plain internal RAM inline (INLINE_TIMED_RAM)."""
        return self._inline_ram

    @inline_ram.setter
    def inline_ram(self, on: bool) -> None:
        self._inline_ram = bool(on)
        self.code.clear()

    # -- the timing model ---------------------------------------------------------------------
    @property
    def timing(self):
        """The timing model (emulator.timing.TimingModel) or None (base cycles only)."""
        return self._timing

    @timing.setter
    def timing(self, model) -> None:
        self._timing = model
        self._tpages = [None] * NUM_PAGES
        self._acc.clear()
        self._ns = self._namespace(observed=bool(self._observers))
        self.code.clear()
        if model is not None:
            model.sync(self.cycles)
            self._timing_apply()
        self._attention()

    def _timing_reset(self) -> None:
        """CPU reset: the model's pipeline and windows are emptied (the cache keeps its words,
        SPRU031 4.3: only CC clears it), then ST (CE = CF = 0) and the bus control register's
        reset value are applied."""
        self._timing.reset()
        self._timing.advance(self.cycles)
        self._timing_apply()

    def _timing_apply(self) -> None:
        model = self._timing
        model.st_written(self.r[REG_ST])
        if self.periph is not None:
            model.bus_control_written(self.periph.bus_control)

    def _tinfo(self, a: int):
        """(wait, external) of the region holding `a` for the timing model, or None when the
        access is to ideal memory (not external, outside RAM0/RAM1 and the peripheral bus): the
        model ignores those.  Cached per page when one region covers the whole page."""
        p = a >> PAGE_BITS
        ti = self._tpages[p]
        if ti is not None:
            return ti[0]
        r = self.bus.region_at(a)
        if r is None:
            info = None
        elif r.external:
            info = (r.wait_states, True)
        elif PERIPH_START <= a <= RAM1_END:
            info = (r.wait_states, False)
        else:
            info = None
        if r is not None and r.start <= p << PAGE_BITS and (p << PAGE_BITS) + PAGE_MASK <= r.end:
            self._tpages[p] = (info,)
        return info

    def set_pin(self, n: int, level: int) -> None:
        """Drive INTn (n = 0..3); level 0 asserts (the pins are active low)."""
        bit = 1 << n
        old = self.pins & bit
        now = self.sched.now
        self.pins = (self.pins & ~bit) | (bit if level else 0)
        if not level:
            if old:
                self._low_at[n] = now
                self._ack_at[n] = None
            if INT_PIN_MODE == "level" or old:
                if not (self.periph is not None and self.periph.dma.interrupt_seen(n)):
                    self.r[REG_IF] |= bit
        elif not old:
            ack = self._ack_at[n]
            if ack is None:
                if now - self._low_at[n] < INT_MIN_LOW_CYCLES:
                    self.r[REG_IF] &= ~bit         # too short to be sampled
            elif INT_PIN_MODE == "level" and now <= ack + INT_ACK_DELAY_CYCLES:
                self.r[REG_IF] &= ~bit             # gone before the acknowledge resampled it
            self._ack_at[n] = None
        self._interrupt_lines_changed()

    def request_interrupt(self, bit: int) -> None:
        """An internal source (timer, DMA, serial port) sets its IF bit (unless the DMA takes it
        as its synchronisation event, emulator.onchip.Dma.interrupt_seen)."""
        if not (self.periph is not None and self.periph.dma.interrupt_seen(bit)):
            self.r[REG_IF] |= 1 << bit
        self._interrupt_lines_changed()

    def set_xf_input(self, n: int, level: int) -> None:
        self.xf_in[n] = 1 if level else 0
        self._refresh_iof()

    def xf_output(self, n: int):
        """Level driven on XFn, or None when the pin is an input."""
        iof = self.r[REG_IOF]
        if not iof & IOF_IO[n]:
            return None
        return 1 if iof & IOF_OUT[n] else 0

    def observe(self, callback) -> None:
        """Register callback(event, *info): ("exec", pc, decoded, cycles) after each instruction,
        ("read"|"write", address, value, region) for every data access, ("interrupt", bit,
        vector_pc) when one is taken.  With no observer the fast path runs and this costs
        nothing."""
        self._observers.append(callback)
        self.bus.observer = self._bus_event
        self._ns = self._namespace(observed=True)
        self.code.clear()
        self._attention()

    def unobserve(self, callback) -> None:
        self._observers.remove(callback)
        if not self._observers:
            self.bus.observer = None
            self._ns = self._namespace(observed=False)
            self.code.clear()

    # -- the budget meter's record (instead of observing every instruction) ------------------
    def enable_budget_log(self) -> None:
        """Keep `log` (interrupts taken, IDLEs run) and `profile` (cycles per PC) from now on;
        the fast loops stay on (frontend/budget.py reads them)."""
        self.log = []
        self.profile = {}
        self._ns = self._namespace(observed=bool(self._observers))
        self.code.clear()
        self._attention()

    def take_log(self) -> list:
        out, self.log = self.log, []
        return out

    def take_log_array(self):
        """take_log as an (n, 6) int64 array: kind, bit, before, after, entry, match."""
        import numpy as np
        return np.asarray(self.take_log(), dtype=np.int64).reshape(-1, 6)

    def take_profile(self) -> dict:
        out, self.profile = self.profile, {}
        return out

    @property
    def profile(self) -> dict | None:
        """Cycles by address (None: not kept), the untimed loop's runs folded in."""
        if self._runs:
            self._fold_runs()
        return self._profile

    @profile.setter
    def profile(self, value: dict | None) -> None:
        if self._runs:
            self._fold_runs()
        self._profile = value

    def _fold_runs(self) -> None:
        """Add the untimed loop's counted runs to the profile: a run from address a to b counted
        k times adds k times each address's cycles (as compiled, _cyc_of) to it."""
        prof = self._profile
        cyc_of = self._cyc_of
        for first, ends in self._runs.items():
            for last, k in ends.items():
                for a in range(first, last + 1):
                    prof[a] = prof.get(a, 0) + k * cyc_of[a]
        self._runs.clear()

    def _snapshot_taking(self) -> None:
        """emulator/snapshot.py is about to record the machine: no runs pending (their cycles
        are the compiled code's, which a snapshot does not hold)."""
        if self._runs:
            self._fold_runs()

    def _log_interrupt(self, bit: int, before: int) -> None:
        match = -1
        if bit == TINT0 and self.periph is not None:
            t = self.periph.timers[0]              # its counter restarted at its last match
            if t.c0 == 0:
                match = t.t0
        self.log.append((LOG_INTERRUPT, bit, before, self.cycles, self.cycles - before, match))

    def _log_idle(self) -> None:
        self.log.append((LOG_IDLE, 0, self._idle_at, self.cycles, 0, -1))
        self._idle_at = None

    def violation(self, what: str) -> None:
        # (sched.now: the instruction's start cycle; self.cycles is the hot loops' only when
        # they leave)
        msg = f"cycle {self.sched.now} PC 0x{self.pc_of_current_instruction:06x}: {what}"
        self.violations.append(msg)
        if self.on_violation:
            self.on_violation(what)

    # register access by name, for tests, the runner and debuggers
    def reg(self, name: str) -> int:
        return self.pc if name.lower() == "pc" else self.r[REG_NUM[name.lower()]]

    def set_reg(self, name: str, value: int) -> None:
        if name.lower() == "pc":
            self.pc = value & ADDRESS_MASK
        else:
            n = REG_NUM[name.lower()]
            self.r[n] = value & ((1 << 40) - 1 if n < 8 else M32)
        self._attention()

    # ------------------------------------------------------------------------------------------
    # running
    # ------------------------------------------------------------------------------------------
    def step(self):
        """Execute one instruction (taking a pending interrupt first, as the hardware would);
        returns a halt reason or None."""
        try:
            self._fire_due()
            self._check_interrupts()
            if self.idle:
                return None
            reason = self._step()
            if self._idle_at is not None:
                self._log_idle()
            return reason
        except Halt as h:
            return self._halt(h.reason, h.detail)
        except BusError as e:
            return self._halt("bus-error", str(e))

    def run(self, max_cycles: int | None = None):
        """Run until a halt (returns its reason: "idle", "illegal", "break", "swi", "bus-error")
        or until `max_cycles` more cycles have passed (returns None).  Scheduler events fire at
        their cycles; an idle CPU jumps straight to the next event."""
        from .sched import NEVER
        sched = self.sched
        end = NEVER if max_cycles is None else self.cycles + max_cycles
        while True:
            if self.halt_pending:
                return self._halt(*self.halt_pending)
            nxt = sched.next_cycle()
            try:
                # (a device event's access, a DMA transfer's, or an interrupt's PC push or
                # vector read that meets a bus error halts the run as an instruction's access
                # does, and as the compiled core does)
                if nxt <= self.cycles:
                    self._fire_due()
                    continue
                self._check_interrupts()
                if self.halt_pending:
                    continue
                if self.cycles >= end:
                    return None
                if self.idle:
                    target = min(nxt, end)
                    if target >= NEVER:
                        return self._halt("idle", "IDLE with nothing left to wake it")
                    self.cycles = target
                    sched.now = target
                    continue
                limit = min(nxt, end)
                if self.cycles >= limit:
                    # the interrupt entry reached the next event's cycle: it fires before the
                    # next instruction starts (as the hot loops' limit makes them wait for it;
                    # _step and the RPTS batch look at no limit)
                    continue
                self._run_end = end
                if len(self._runs) > RUNS_PENDING:
                    self._fold_runs()           # (any time will do: a bound on what waits)
                if self._rpts and self._rpts_nops(limit):
                    pass
                elif self._delay or self._rpts or self._observers or self.lowpower or \
                        self.breakpoints:
                    reason = self._step()
                    if self._idle_at is not None:
                        self._log_idle()
                    if reason:
                        return reason
                elif self._timing is not None:
                    self._timed(limit)
                else:
                    self._fast(limit)
            except Halt as h:
                return self._halt(h.reason, h.detail)
            except BusError as e:
                return self._halt("bus-error", str(e))
            if self._idle_at is not None:
                self._log_idle()

    def request_stop(self, reason: str, detail: str = "") -> None:
        """Stop the run after the current instruction; run() returns `reason` (a violation
        handler asks for it)."""
        self.halt_pending = (reason, detail)
        self._attention()

    def _halt(self, reason, detail=""):
        self.halt_pending = None
        self.last_halt = (reason, detail, self.pc, self.bus.peek(self.pc))
        return reason

    def _fire_due(self):
        sched = self.sched
        if sched.next_cycle() <= self.cycles:
            self.pc_of_current_instruction = self.pc
            sched.run_due(self.cycles)
        sched.now = self.cycles

    def _attention(self):
        self._lim[0] = 0

    def _check_interrupts(self):
        r = self.r
        if INT_PIN_MODE == "level":
            r[REG_IF] |= ~self.pins & 0xF
        if self._delay or self._rpts:
            return
        pend = r[REG_IF] & r[REG_IE] & CPU_INT_MASK
        if not pend or not r[REG_ST] & ST_GIE:
            return
        bit = (pend & -pend).bit_length() - 1
        r[REG_IF] &= ~(1 << bit)
        if INT_PIN_MODE == "level":
            # SPRU031 7.6.5 (p. 7-32): a level-triggered INTn still low at the acknowledge has
            # its IF bit cleared for one cycle only, then set again (set here at once, so that
            # every run path - fast loop, timed loop, careful step - latches it the same way)
            if bit < 4 and not self.pins >> bit & 1:
                r[REG_IF] |= 1 << bit
                self._ack_at[bit] = self.cycles
        r[REG_ST] &= ~ST_GIE
        sp = (r[REG_SP] + 1) & M32
        r[REG_SP] = sp
        self.pc_of_current_instruction = self.pc
        before = self.cycles
        model = self._timing
        if model is not None:
            self._acc.clear()
            self._note(sp & ADDRESS_MASK, WRITE)
        self.bus.write(sp & ADDRESS_MASK, self.pc)
        if self.mode == "microprocessor":
            self._note(INT_VECTOR_BASE + bit, READ)
            vec = self.bus.read(INT_VECTOR_BASE + bit) & ADDRESS_MASK
        else:
            vec = BOOT_INT_BRANCH_BASE + bit
        if model is None:
            self.cycles += INTERRUPT_ENTRY_CYCLES
        else:
            if model._ee != self.cycles:
                model.sync(self.cycles)     # cycles went by without the model: see _timed()
            cyc, self.last_causes = (model.wake if self.idle else model.interrupt)(self._acc)
            self._acc.clear()
            self.cycles += cyc
        self.idle = False
        self.pc = vec
        if self.log is not None:
            self._log_interrupt(bit, before)
        for cb in self._observers:
            cb("interrupt", bit, vec)

    def _entry(self, pc):
        try:
            return self.code[pc]
        except KeyError:
            return self._compile(pc)

    def _block_end(self) -> tuple[int, int]:
        """(RE, RE + 1) while a block repeat is on (ST.RM), else (-5, -5): what the hot loops
        compare each instruction's address and next address with."""
        r = self.r
        if r[REG_ST] & ST_RM:
            re_ = r[REG_RE] & ADDRESS_MASK
            return re_, re_ + 1
        return -5, -5

    # the hot loops, generated from the templates of emulator/loops.py with their repeated
    # pieces (the RPTB block end, the steady path's pending bus cycles, ...) written once
    # and inlined (`python -m emulator.loops` prints their source)
    _fast = _loops.method("_fast", globals())

    def _resume(self, limit: int, cycle: int, slots: bool = False) -> int:
        """The hot loops after a call for attention (`_lim[0] = 0`) at `cycle`: the limit to go
        on with when run()'s loop would start the same loop again at once - no halt, IDLE, delay
        slot, RPTS, observer, breakpoint or LOPOWER, no interrupt to take, no event due - else 0
        (the loop ends).  What run() would do on the way when no event is due, the INTn level
        latch of `_check_interrupts`, is done here; `limit` becomes the next event's cycle if
        that is sooner (a device scheduled one).  `slots`: the caller runs delay slots itself
        (the timed loop) while the repeat mode is off, so pending ones do not end it."""
        if not self.resume_after_attention or self.halt_pending or self.idle or \
                self._delay and (not slots or self.r[REG_ST] & ST_RM) or \
                self._rpts or self._observers or self.lowpower or self.breakpoints:
            return 0
        nxt = self.sched.next_cycle()
        if nxt < limit:
            limit = nxt
        if cycle >= limit:
            return 0
        r = self.r
        if INT_PIN_MODE == "level":
            r[REG_IF] |= ~self.pins & 0xF
        if r[REG_IF] & r[REG_IE] & CPU_INT_MASK and r[REG_ST] & ST_GIE:
            return 0
        return limit

    def _slots(self, pc: int, cycle: int, end: int) -> tuple[int, int, int]:
        """The untimed hot loop after a delayed branch (the slots start at pc, at `cycle`): the
        slots run here one after another as run() would give each to `_step` - no interrupt
        between them, the events due before each fired - while each is an ordinary one: no
        halt, IDLE, RPTS, observer, breakpoint or LOPOWER, not a block repeat's end (ST.RM off),
        not an instruction a slot may not hold (that one's violation is `_step`'s).  The slots
        left, if any, go to `_step` as before (self._delay says how many).  Returns (the PC to go
        on at, the cycle, the instructions run); `end` is the run's end (run()'s)."""
        if not self.slots_in_loop:
            return pc, cycle, 0
        r = self.r
        hc = self.code
        sched = self.sched
        prof = self._profile
        slot_ok = self._slot_ok
        k = 0
        while self._delay:
            if self.halt_pending or self.idle or self._rpts or self._observers or \
                    self.lowpower or self.breakpoints or r[REG_ST] & ST_RM or cycle >= end:
                break
            entry = hc.get(pc)
            if (entry is None or slot_ok.get(pc) is not entry) and not self._slot_fits(pc):
                break
            if INT_PIN_MODE == "level":
                r[REG_IF] |= ~self.pins & 0xF       # as run()'s _check_interrupts before each
            if sched.next_cycle() <= cycle:
                self.pc = pc
                self.cycles = cycle
                self.pc_of_current_instruction = pc
                sched.run_due(cycle)
                continue                    # (the checks again: an event may have halted)
            if entry is None:
                break                       # (compiled by `_step`: none while a run is counted)
            h, c = entry
            self.pc_of_current_instruction = pc
            sched.now = cycle
            npc = h()
            if prof is not None:
                prof[pc] = prof.get(pc, 0) + c
            cycle += c
            k += 1
            # the delayed branch's own handler set _delay = 3; each slot counts down
            self._delay -= 1
            if self._delay == 0 and self._delay_target is not None:
                npc = self._delay_target
                self._delay_target = None
            pc = npc
        self.pc = pc
        self.cycles = cycle
        return pc, cycle, k

    _timed = _loops.method("_timed", globals())
    _rptb_end = _loops.method("_rptb_end", globals())

    def _slot_fits(self, pc: int) -> bool:
        """Whether the instruction at pc may run in a delay slot (`_step` reports one that may
        not, FORBIDDEN_IN_SLOT); one found fit is remembered with its cache entry (made again
        when the word changes)."""
        entry = self.code.get(pc)
        if entry is None or self._slot_ok.get(pc) is not entry:
            d = self._slot_decoded(pc)
            if d.form is not None and d.form.sem in FORBIDDEN_IN_SLOT:
                return False
            if entry is not None:
                self._slot_ok[pc] = entry
        return True

    def _rpts_nops(self, limit: int) -> bool:
        """RPTS of a plain NOP (no operand): each repeat costs one cycle and changes nothing but
        RC, the cycles and the profile (with a timing model: when the pipeline is in
        TimingModel.nop_shape, which such a repeat keeps), so the repeats up to the last one
        (which ends the repeat mode as `_step`'s block end does), or to `limit` (the next event
        or the end of the run), are charged at once, as `_step` would one at a time.  With a
        timing model the first repeat, which fetches the NOP (SPRU031 7.1), is placed by the
        model first, as `_step` places it.  False (nothing done) when the case does not hold."""
        r = self.r
        pc = self.pc
        rc = r[REG_RC]
        if not self.rpts_nop_batch or self._delay or self._observers or self.lowpower or \
                self.breakpoints or not 0 <= rc < 0x80000000 or \
                pc != r[REG_RE] & ADDRESS_MASK or not r[REG_ST] & ST_RM or self.halt_pending:
            return False
        word = self.bus.peek(pc)
        plain = _PLAIN_NOP.get(word)
        if plain is None:
            d = decode(word, pc)
            plain = _PLAIN_NOP[word] = d.form is not None and d.form.sem == "nop" and \
                d.form.cycles == 1 and not isinstance(d.raw.get("src"), Indirect)
        if not plain:
            return False
        model = self._timing
        first = self._rpts_first and model is not None
        if first:
            # the first repeat, with its fetch: as _step runs it
            entry = self._entry(pc)
            d, fetch = entry[5][:2]
            self._rpts_first = False
            self.pc_of_current_instruction = pc
            self.sched.now = self.cycles
            acc = self._acc
            acc.clear()
            if fetch is not None:
                acc.append(fetch)
            entry[0]()
            if model._ee != self.cycles:
                model.sync(self.cycles)
            c, self.last_causes = model.cost(d, pc, acc, False)
            acc.clear()
            if self._profile is not None:
                self._profile[pc] = self._profile.get(pc, 0) + c
            self.cycles += c
            self.instructions += 1
            if not self._rpts_count(pc, 1):
                return True
            rc = r[REG_RC]
        k = min(rc + 1, limit - self.cycles)
        if k < 1:
            return first
        if model is not None:
            if model._ee != self.cycles:
                model.sync(self.cycles)
            if not model.nop_shape():
                return first
            model.note_nops(k)
        self.pc_of_current_instruction = pc
        self.sched.now = self.cycles + k - 1         # as after the last of them
        if self._profile is not None:
            self._profile[pc] = self._profile.get(pc, 0) + k
        self.cycles += k
        self.instructions += k
        self._rpts_count(pc, k)
        return True

    def _rpts_count(self, pc: int, k: int) -> bool:
        """`k` repeats of the RPTS instruction at pc done (RC >= k - 1): RC counts them down,
        and when the last is among them the repeat mode ends and the PC goes on (`_rptb_end`'s
        block end, k at a time).  Whether the repeat goes on."""
        r = self.r
        rc = r[REG_RC] - k
        r[REG_RC] = rc & M32
        if rc >= 0:
            return True
        r[REG_ST] &= ~ST_RM
        self._rpts = False
        self.pc = (pc + 1) & ADDRESS_MASK
        return False

    def _step(self):
        """One instruction with every check: delay slots, RPTS, breakpoints, observers, timing."""
        pc = self.pc
        if pc in self.breakpoints and self._break_skip != pc:
            self._break_skip = pc
            return self._halt("break", f"breakpoint at 0x{pc:06x}")
        self._break_skip = None
        entry = self._entry(pc)
        h, c = entry[0], entry[1]
        self.pc_of_current_instruction = pc
        self.sched.now = self.cycles
        slot = self._delay
        model = self._timing
        d = None
        if model is not None:
            d, fetch = entry[5][:2]
            acc = self._acc
            acc.clear()
            if self._rpts and pc == self.r[REG_RE] & ADDRESS_MASK:
                # SPRU031 7.1: RPTS fetches the repeated instruction once
                if self._rpts_first:
                    self._rpts_first = False
                else:
                    fetch = None
            if fetch is not None:
                acc.append(fetch)
        elif self._observers:
            d = decode(self.bus.peek(pc), pc)
        elif slot:
            d = self._slot_decoded(pc)
        if slot and d.form is not None and d.form.sem in FORBIDDEN_IN_SLOT:
            self.violation(f"{d.mnemonic} in a delay slot (not allowed, SPRU031 13)")
        was_low = self.lowpower
        npc = h()
        if model is not None:
            if model._ee != self.cycles:
                model.sync(self.cycles)
            c, self.last_causes = model.cost(d, pc, acc, npc != pc + 1)
            acc.clear()
        if was_low and self.lowpower:
            # LOWPOWER_FACTOR applies to instructions run at the slow clock: not LOPOWER itself
            # (the fast loop has charged it before the clock changes) nor MAXSPEED, which
            # takes effect at once (tests/emulator/test_cpu.py test_lopower_slows_cycles)
            if model is not None:
                model.advance(c * (LOPOWER_FACTOR - 1))
            c *= LOPOWER_FACTOR
        if self._profile is not None:
            self._profile[pc] = self._profile.get(pc, 0) + c
        self.cycles += c
        self.instructions += 1
        if self.r[REG_ST] & ST_RM:
            npc = self._rptb_end(pc, npc)
        if slot:
            # the delayed branch's own handler set _delay = 3; each slot counts down
            self._delay -= 1
            if self._delay == 0 and self._delay_target is not None:
                npc = self._delay_target
                self._delay_target = None
        self.pc = npc
        if self._observers:
            for cb in self._observers:
                cb("exec", pc, d, c)
        if self.halt_pending:
            return self._halt(*self.halt_pending)
        return None

    # ------------------------------------------------------------------------------------------
    # helpers called from generated handlers (not on the hot path of ordinary instructions)
    # ------------------------------------------------------------------------------------------
    def _slot_decoded(self, pc: int) -> Decoded:
        """The decoding of the word at pc for the delay-slot check (only its form and mnemonic
        are used: decoded once per instruction word)."""
        word = self.bus.peek(pc)
        d = _SLOT_DECODED.get(word)
        if d is None:
            d = decode(word, pc)
            if len(_SLOT_DECODED) < CODE_CACHE_ENTRIES:
                _SLOT_DECODED[word] = d
        return d

    def _bus_event(self, kind, a, v, region):
        ev = "read" if kind == "r" else "write"
        for cb in self._observers:
            cb(ev, a, v, region)

    def _rd(self, a, pc):
        self.pc_of_current_instruction = pc
        return self.bus.read(a)

    def _wr(self, a, v, pc):
        self.pc_of_current_instruction = pc
        self.bus.write(a, v)

    def _rd_t(self, a, pc):
        """Timed mode: a read off the inline path; recorded unless it is ideal memory."""
        self.pc_of_current_instruction = pc
        ti = self._tpages[a >> PAGE_BITS]
        ti = self._tinfo(a) if ti is None else ti[0]
        if ti is None:
            v = self.bus.read(a)
            if self._trp is not None:
                self._trp[a >> PAGE_BITS] = self.bus.rpages[a >> PAGE_BITS]
            return v
        acc = (a, READ, ti[0], ti[1])
        if not self._fast_mode or ti[1] or not self._place(acc, 0):
            self._acc.append(acc)
        p = self.bus.rpages[a >> PAGE_BITS]
        return p[a & PAGE_MASK] if p is not None and self._trp is not None else self.bus.read(a)

    def _wr_t(self, a, v, pc):
        """Timed mode: a write off the inline path; recorded unless it is ideal memory."""
        self.pc_of_current_instruction = pc
        pg = a >> PAGE_BITS
        ti = self._tpages[pg]
        ti = self._tinfo(a) if ti is None else ti[0]
        page = self.bus.wpages[pg] if self._twp is not None else None
        if page is not None:
            # a whole page of plain writable memory, not observed: what Bus.write does there
            page[a & PAGE_MASK] = v & WORD_MASK
            if a in self.code:
                del self.code[a]
        else:
            self.bus.write(a, v)
        if ti is None:
            if self._trp is not None:
                p = a >> PAGE_BITS
                self._trp[p] = self.bus.rpages[p]
                self._twp[p] = self.bus.wpages[p]
            return
        acc = (a, WRITE, ti[0], ti[1])
        if not self._fast_mode or ti[1] or not self._place(acc, 1):
            self._acc.append(acc)

    def _place(self, acc, offset):
        """Fast loop, internal RAM or peripheral access: take its slot in the model directly (a
        read at the cycle the instruction starts, a write one later, as `cost` would in a
        canonical pipeline); on a full slot give back this instruction's earlier slots and
        return False, so that the whole instruction goes to the model."""
        now = self.sched.now
        pc = self.pc_of_current_instruction
        placed = self._placed
        if self._placed_at != (pc, now):
            self._placed_at = (pc, now)
            placed.clear()
        if self._acc:
            return False
        model = self._timing
        res = model.place_internal(acc[0], now + offset)
        if res >= 0:
            placed.append((res, now + offset, acc))
            return True
        for res, cyc, a in placed:
            model.unplace(res, cyc)
            self._acc.append(a)
        placed.clear()
        return False

    def _note(self, a, kind):
        """Record an access made outside the generated handlers (vector reads, PC pushes)."""
        if self._timing is not None:
            ti = self._tinfo(a)
            if ti is not None:
                self._acc.append((a, kind, ti[0], ti[1]))

    def _wreg(self, n, v):
        """Writes to ST/IE/IF/IOF/RS/RE/RC: side effects, and the fast loop re-reads its state."""
        r = self.r
        v &= M32
        old = r[n]
        if n == REG_ST:
            v &= ST_MASK
            if v & ST_CC:
                # SPRU031 4.4: CC = 1 clears the cache; it always reads as 0
                if self._timing is not None:
                    self._timing.cache_clear()
                v &= ~ST_CC
            if v & ST_RM and r[REG_RC] in (0, M32) and not r[REG_ST] & ST_RM:
                # SPRU031 7.1.7: RM cannot be set to 1 if RC is 0 or -1
                v &= ~ST_RM
            if not v & ST_RM:
                self._rpts = False
            r[REG_ST] = v
            if self._timing is not None:
                self._timing.st_written(v)
        elif n == REG_IOF:
            old = r[REG_IOF]
            r[REG_IOF] = v & IOF_WRITABLE
            self._refresh_iof()
            self._xf_changed(old)
        elif n == REG_IF and INT_PIN_MODE == "level":
            # SPRU031 7.6.5: software may clear an IF bit, but a level-triggered INTn that is
            # still low sets it again (the next cycle; here at once, see _check_interrupts)
            r[n] = v | (~self.pins & 0xF)
        else:
            r[n] = v
        if self.quiet_wreg and n != REG_IOF:
            # QUIET_REGISTER_WRITES: the hot loops need to look again only when this write may
            # let an interrupt be taken (or the INTn latch of _check_interrupts would set an IF
            # bit) or moves the block-repeat end they compare with (ST.RM, RE); RS and RC they
            # read live
            if not self._interrupt_may_be_taken() and \
                    (n != REG_ST or not (old ^ r[REG_ST]) & ST_RM) and \
                    (n != REG_RE or old == r[REG_RE]):
                return
        self._attention()

    def _interrupt_may_be_taken(self) -> bool:
        """Whether run() would do anything about interrupts now: the INTn latch of
        _check_interrupts would set an IF bit, or an enabled one is pending with GIE set (the
        hot loops need a call for attention only then, or for other reasons)."""
        r = self.r
        iff = r[REG_IF]
        return bool(INT_PIN_MODE == "level" and ~self.pins & 0xF & ~iff or
                    iff & r[REG_IE] & CPU_INT_MASK and r[REG_ST] & ST_GIE)

    def _interrupt_lines_changed(self) -> None:
        """An INTn pin, an internal interrupt request or RETI's GIE changed what interrupts may
        do: a call for attention when the hot loops must look (QUIET_INTERRUPT_LINES: only when
        an interrupt may be taken now; the rest of what they look at does not change)."""
        if not self.quiet_lines or self._interrupt_may_be_taken():
            self._attention()

    def _refresh_iof(self):
        r = self.r
        v = r[REG_IOF] & IOF_WRITABLE
        for k in (0, 1):
            if not v & IOF_IO[k] and self.xf_in[k]:
                v |= IOF_IN[k]
        r[REG_IOF] = v

    def _xf_changed(self, old):
        if self.on_xf is None:
            return
        for k in (0, 1):
            before = (old & IOF_OUT[k]) if old & IOF_IO[k] else None
            now = self.xf_output(k)
            if (before is None) != (now is None) or (before and 1) != now:
                self.on_xf(k, now)

    def _set_xf0(self, level):
        """Interlocked instructions drive XF0 when it is an output (SPRU031 7.4)."""
        r = self.r
        old = r[REG_IOF]
        if old & IOF_IO[0]:
            r[REG_IOF] = (old & ~IOF_OUT[0]) | (IOF_OUT[0] if level else 0)
            self._xf_changed(old)

    def _interlock(self, kind):
        """LDFI/LDII (kind "load"), STFI/STII ("store"), SIGI ("sigi") on a single processor:
        XF0 goes low for loads and SIGI and high after stores; the load waits while XF1 reads
        1 - on a single-processor board nothing ever releases it, which is reported."""
        if kind in ("load", "sigi"):
            self._set_xf0(0)
            if self.xf_in[1] and not self.r[REG_IOF] & IOF_IO[1]:
                self.violation(f"interlocked {kind} waits for XF1 = 0, which never comes")
            if kind == "sigi":
                self._set_xf0(1)
        else:
            self._set_xf0(1)

    def _delayed(self, target):
        """Called by BRD/BcondD/DBcondD: the next three instructions run, then PC = target
        (None when the branch is not taken).  Interrupts wait for the slots (SPRU031 7.x)."""
        self._delay = 3
        self._delay_target = target
        self._attention()

    def _rpts_start(self, count, nxt):
        r = self.r
        r[REG_RC] = count & M32
        r[REG_RS] = nxt
        r[REG_RE] = nxt
        r[REG_ST] |= ST_RM
        self._rpts = True
        self._rpts_first = True
        self._attention()

    def _rptb_start(self, nxt, end):
        r = self.r
        r[REG_RS] = nxt
        r[REG_RE] = end
        r[REG_ST] |= ST_RM
        self._attention()

    def _idle(self, nxt, kind="idle"):
        """IDLE: 1 -> GIE, then wait for an interrupt (SPRU031 13 IDLE)."""
        if self.log is not None and kind == "idle":
            self._idle_at = self.sched.now            # the cycle this IDLE started
        self.r[REG_ST] |= ST_GIE
        if HALT_ON_IDLE_WITHOUT_IE and not self.r[REG_IE] & CPU_INT_MASK:
            self.halt_pending = ("idle", f"{kind.upper()} with IE = 0")
        else:
            self.idle = True
        self._attention()
        return nxt

    def _reti(self, pc):
        self.r[REG_ST] |= ST_GIE
        self._interrupt_lines_changed()
        return pc & ADDRESS_MASK

    def _trap(self, n, nxt):
        r = self.r
        r[REG_ST] &= ~ST_GIE
        sp = (r[REG_SP] + 1) & M32
        r[REG_SP] = sp
        self.bus.write(sp & ADDRESS_MASK, nxt)
        self._note(sp & ADDRESS_MASK, WRITE)
        if self.mode == "microprocessor":
            self._note(TRAP_VECTOR_BASE + n, READ)
            return self.bus.read(TRAP_VECTOR_BASE + n) & ADDRESS_MASK
        return BOOT_TRAP_BRANCH_BASE + n

    def _swi(self, nxt):
        if SWI_HALTS:
            self.halt_pending = ("swi", "SWI executed")
            self._attention()
        return nxt

    def _lopower(self, on):
        self.lowpower = on
        self._attention()

    def _illegal(self, pc, word, reason):
        raise Halt("illegal", f"0x{word:08x} at 0x{pc:06x}: {reason}")

    # ------------------------------------------------------------------------------------------
    # compiling
    # ------------------------------------------------------------------------------------------
    def _namespace(self, observed: bool) -> dict:
        slow = [None] * NUM_PAGES
        timed = self._timing is not None
        rp = slow if observed else self.bus.rpages
        wp = slow if observed else self.bus.wpages
        self._trp = self._twp = None
        if timed and not observed:
            # timed mode: only ideal-memory pages stay on the inline path; every other access
            # goes through _rd_t/_wr_t, which record it for the model
            rp, wp = [None] * NUM_PAGES, [None] * NUM_PAGES
            for p in list(self.bus._pages):
                if self._tinfo(p << PAGE_BITS) is None:
                    rp[p] = self.bus.rpages[p]
                    wp[p] = self.bus.wpages[p]
            self._trp, self._twp = rp, wp
        # superblocks (timed): whole pages of plain internal RAM, read or written there with the
        # slot taken as the steady path would: (page, resource, (wait, external), capacity)
        self._irp, self._iwp = [None] * NUM_PAGES, [None] * NUM_PAGES
        if timed and not observed:
            model = self._timing
            for p in list(self.bus._pages):
                ti = self._tpages[p]
                res = BLOCK_OF_PAGE[p]
                if ti is None or ti[0] is None or ti[0][1] or res not in (RES_RAM0, RES_RAM1):
                    continue
                cap = model._capacity[res]
                if self.bus.rpages[p] is not None:
                    self._irp[p] = (self.bus.rpages[p], res, ti[0], cap)
                if self.bus.wpages[p] is not None:
                    self._iwp[p] = (self.bus.wpages[p], res, ti[0], cap)
        return {
            "r": self.r, "hc": self.code,
            "rp": rp, "wp": wp,
            "rd": self._rd_t if timed else self._rd, "wr": self._wr_t if timed else self._wr,
            "wreg": self._wreg,
            "circ": self._circ, "bitrev": self._bitrev, "ash": _ash, "lsh": _lsh,
            "s2e": fpu.single_to_ext, "e2s": fpu.ext_to_single,
            "addf": fpu.addf, "subf": fpu.subf, "mpyf": fpu.mpyf, "cmpf": fpu.cmpf,
            "absf": fpu.absf, "negf": fpu.negf, "norm": fpu.norm, "rnd": fpu.rnd,
            "fix": fpu.fix, "float_": fpu.float_, "ldf_flags": fpu.ldf_flags,
            "lde": fpu.lde, "ldm": fpu.ldm,
            "dly": self._delayed, "rpts_": self._rpts_start, "rptb_": self._rptb_start,
            "idle_": self._idle, "reti_": self._reti, "trap_": self._trap, "swi_": self._swi,
            "lopower_": self._lopower, "interlock_": self._interlock, "illegal_": self._illegal,
            "_cpu": self, "_acc": self._acc, "_irp": self._irp, "_iwp": self._iwp,
            **{f"CT{c}": t for c, t in COND_TABLE.items()},
        }

    # -- superblocks ------------------------------------------------------------------------
    def _code_dropped(self, a) -> None:
        """The bus dropped the compiled instruction at `a` (None: all of them): every superblock
        goes (they are few and rebuilt where run again), and a running one ends after the
        instruction that wrote (self-modifying code runs as written)."""
        blocks = self._blocks
        if any(blocks.values()):
            for d in blocks.values():
                d.clear()
            self._blk_seen.clear()
            self._attention()

    def _snapshot_restored(self, changed) -> None:
        """emulator/snapshot.py put the machine back: superblocks hold what they read at build
        time (the wait table's values, the pages), so they go and are built again."""
        for d in self._blocks.values():
            d.clear()
        self._blk_seen.clear()

    def _block_table(self, timed: bool, prof, trace: bool = False) -> dict:
        """The superblocks (or traces) of one kind of loop (timed or not, profile kept or not)
        by start address, or (start, RE) for one cut at a block-repeat end; None: none starts
        there."""
        key = (timed, prof is not None, trace)
        d = self._blocks.get(key)
        if d is None:
            d = self._blocks[key] = {}
        return d

    def _block_at(self, blocks: dict, pc: int, re_: int, timed: bool, prof, trace=False):
        """The superblock the loop runs at `pc` (`blocks`: its _block_table), the one cut at a
        block-repeat end `re_` when that falls inside it (before its last instruction); None
        when there is none (yet)."""
        b = blocks.get(pc, _MISSING)
        if b is _MISSING:
            b = self._block(pc, -1, timed, prof, trace)
        if b is not None and re_ in b[1]:
            b = blocks.get((pc, re_), _MISSING)
            if b is _MISSING:
                b = self._block(pc, re_, timed, prof, trace)
        return b

    def _block(self, pc: int, stop: int, timed: bool, prof, trace=False):
        """The superblock at (pc, stop) once the loop has come there BLOCK_HOT times (compiling
        one costs about what a few hundred of its instructions do; traces: TRACE_HOT), else
        None; kept in the table of its kind (_block_table)."""
        table = self._block_table(timed, prof, trace)
        key = pc if stop < 0 else (pc, stop)
        seen = self._blk_seen
        skey = (trace, key)
        k = seen.get(skey, 0) + 1
        if k < (TRACE_HOT if trace else BLOCK_HOT):
            seen[skey] = k
            return None
        seen.pop(skey, None)
        b = table[key] = self._block_build(pc, stop, timed, prof, trace)
        if b is not None and trace:
            self.trace_builds += 1
            self.trace_built_instructions += len(b[4])
        return b

    def _block_build(self, pc: int, stop: int, timed: bool, prof, trace: bool = False):
        """Build the superblock starting at `pc` (see SUPERBLOCKS), ending at `stop` at the latest
        when stop >= 0 (a block-repeat end): a tuple (function, first, last address, prefix
        table, addresses, entries), or None when fewer than two instructions qualify.

        A block is a straight-line run: it ends with a control transfer or anything that may
        call for attention by nature (ST/IE/IF/IOF/RS/RE/RC writes, delayed branches, repeats,
        IDLE, traps, returns), at a page boundary, before an instruction that is not compiled
        from plain memory, and at BLOCK_MAX_INSTRUCTIONS.  Timed (CPU._timed's steady path only):
        every fetch external with RDY wait states in the model's table, no register stall inside
        the block (the static part; the rest is checked against `_ready` when it starts), and an
        instruction with more than one base cycle last.  The function (`_c0` the start cycle):
        returns None when it may not run whole (an instruction would start at or after the
        loop's limit, the model's wait table changed, a register stall), else (j, npc, failed):
        j instructions done (their bookkeeping is the prefix table's row j), the next PC, and
        whether instruction j ran its handler but is not in the steady shape (its data access is
        external, two accesses, or a full slot): the loop places it as it would have."""
        hc = self.code
        bus = self.bus
        model = self._timing if timed else None
        saved_pc = self.pc_of_current_instruction
        items = []
        page = pc >> PAGE_BITS
        a = pc
        s = 0                               # start cycle of the instruction, from the block's
        last_write: dict = {}               # mask -> ready (relative) written inside the block
        prechecks = []                      # (mask, relative D) for _ready before the block
        cap = TRACE_MAX_INSTRUCTIONS if trace else BLOCK_MAX_INSTRUCTIONS
        brl = self._brl
        srcs = self._blk_src
        ends = self._trace_ends
        try:
            while len(items) < cap and (trace or a >> PAGE_BITS == page):
                region = bus.region_at(a)
                if region is None or region.device is not None:
                    break
                e = hc.get(a)
                if e is None:
                    e = self._compile(a)
                d = e[5][0] if timed else decode(bus.peek(a), a)
                if d.form is None:
                    break
                skey = (a, d.word)
                got = srcs.get(skey)
                if got is None:
                    src = _generate(d)
                    body = _simplify([ln[4:] for ln in src.splitlines()[1:]])
                    rets = [i for i, ln in enumerate(body) if ln.lstrip().startswith("return")]
                    inline = len(rets) == 1 and rets[0] == len(body) - 1 and \
                        body[-1].startswith("return ")
                    names = frozenset(re.findall(r"[A-Za-z_][A-Za-z_0-9]*", src))
                    if len(srcs) >= CODE_CACHE_ENTRIES:
                        srcs.clear()
                    srcs[skey] = (body, inline, names)
                else:
                    body, inline, names = got
                nxt = (a + 1) & ADDRESS_MASK
                special = bool(names & _ATTENTION_NAMES)
                mem = bool(names & {"rd", "wr"})
                # traces: where the trace goes on after this instruction (None: it ends here)
                follow = None
                if not inline:
                    end = True
                elif not trace:
                    end = special or body[-1] != f"return {nxt}"
                else:
                    end = bool(names & _ATTENTION_NAMES - {"wreg"})
                    ret = body[-1][len("return "):]
                    if ret.isdigit():
                        follow = int(ret)
                    else:
                        follow = brl.get(a)
                    if follow is None or follow == pc or a in ends:
                        end = True
                # 1: sched.now for a device or helper, 2: may call for attention (a device, a
                # helper, a plain write that drops a compiled instruction)
                touches = (1 if mem or special else 0) | (2 if mem or special or "wp" in names
                                                          else 0)
                if timed:
                    x = e[5]
                    if x[1] is None or x[4] < 0 or \
                            x[3] and not model.settings.untaken_branch_flushes:
                        break
                    wt = model._wtab[x[4]]
                    base = x[2]
                    ds = s + wt - 1
                    es = ds + 2
                    ee = es + base - 1
                    u = e[2]
                    if u:
                        wv = last_write.get(u)
                        if wv is None:
                            prechecks.append((u, ds))
                        elif wv > ds:
                            break                   # a register stall: the loop's path
                    for m in e[3]:
                        last_write[m] = ee + 1
                    cost = wt + base
                    if (x[3] and not trace) or (base > 1 and not x[3]):
                        end = True
                    if mem:
                        if trace:
                            nb = _inline_internal(body, ds, es, s)
                            if nb is not body:
                                # sched.now is set where a device may be reached
                                body = nb
                                if not special:
                                    touches &= ~1
                        else:
                            body = _inline_internal(body, ds, es)
                    info = (wt, base, x[3], ds, es, ee, e[3])
                else:
                    cost = e[1]
                    info = None
                if end or a == stop:
                    follow = None
                items.append((a, e, body, inline, mem, touches, cost, s, info, follow,
                              "wreg" in names))
                s += cost
                if end or a == stop:
                    break
                a = nxt if follow is None else follow
        finally:
            self.pc_of_current_instruction = saved_pc
        if len(items) < (TRACE_MIN_INSTRUCTIONS if trace else BLOCK_MIN_INSTRUCTIONS):
            return None
        if trace:
            return self._trace_compile(items, timed, prof, prechecks)
        return self._block_compile(items, timed, prof is not None, prechecks)

    def _block_compile(self, items, timed: bool, withprof: bool, prechecks):
        """The superblock's function and prefix table (see _block)."""
        L = len(items)
        out = ["def make(_model, _WT, _sched, _H, _chk, _cpu, _irp, _iwp):"]
        if timed:
            out.append(" def blk(_c0, _lim, _ready, _busy, _acc, _pf):")
        else:
            out.append(" def blk(_c0, _lim, _pf):")
        ind = "  "
        last_start = items[-1][7]
        tests = [f"_c0 + {last_start} >= _lim[0]"]
        if timed:
            tests.append("_model._wtab is not _WT")
            for u, ds in prechecks:
                tests.append(f"_ready[{u}] > _c0 + {ds}")
        out.append(ind + "if " + " or ".join(tests) + ":")
        out.append(ind + " return None")
        handlers = []
        lines = []                      # the first source line of each instruction
        for k, (a, e, body, inline, mem, touches, cost, st, info, _f, _w) in enumerate(items):
            last = k == L - 1
            nxt = (a + 1) & ADDRESS_MASK
            lines.append(len(out) + 1)
            if touches & 1:
                out.append(ind + f"_sched.now = _c0 + {st}")
            if inline:
                for ln in body[:-1]:
                    out.append(ind + ln)
                if last:
                    out.append(ind + "_npc = " + body[-1][len("return "):])
            else:
                handlers.append(e[0])
                out.append(ind + f"_npc = _H[{len(handlers) - 1}]()")
            npc = "_npc" if last else str(nxt)
            if timed and mem:
                out.append(ind + f"if _acc and _chk(_acc, _c0 + {info[3]}, _WT):")
                out.append(ind + f" return {k}, {npc}, True")
            if withprof:
                out.append(ind + f"_pf[{a}] = _pf.get({a}, 0) + {cost}")
            if touches and not last:
                out.append(ind + "if not _lim[0]:")
                out.append(ind + f" return {k + 1}, {nxt}, False")
        out.append(ind + f"return {L}, _npc, False")
        return self._block_made(out, "block", items, timed, handlers, lines)

    def _trace_compile(self, items, timed: bool, prof, prechecks):
        """A trace's function and prefix table (TRACES; the superblock's, see _block): before
        each instruction the loop's own test (its start before the limit, which a call for
        attention sets to 0: `_L` is read again after each instruction that may call); after a
        branch whose next PC is not the one the trace follows, a guarded exit with that
        instruction done (its placement does not depend on its way: untaken branches flush too,
        see _block_build); an instruction that may write ST exits before its placement when the
        cache came on (the loop's steady path would not place it either).  The profile: its
        counts are added in place where the PC is a key of the loop's profile already (the same
        dict, `_PF`: the key order cannot change), else as the loop adds them."""
        L = len(items)
        withprof = prof is not None
        out = ["def make(_model, _WT, _sched, _H, _chk, _cpu, _irp, _iwp, _brl, _cache, _PF):"]
        if timed:
            out.append(" def blk(_c0, _lim, _ready, _busy, _acc, _pf):")
        else:
            out.append(" def blk(_c0, _lim, _pf):")
        ind = "  "
        tests = []
        if timed:
            tests.append("_model._wtab is not _WT")
        if withprof:
            tests.append("_pf is not _PF")
        if timed:
            for u, ds in prechecks:
                tests.append(f"_ready[{u}] > _c0 + {ds}")
        if tests:
            out.append(ind + "if " + " or ".join(tests) + ":")
            out.append(ind + " return None")
        out.append(ind + "_L = _lim[0] - _c0")
        handlers = []
        lines = []                      # the first source line of each instruction
        for k, (a, e, body, inline, mem, touches, cost, st, info, follow, wst) in \
                enumerate(items):
            last = k == L - 1
            if k:
                out.append(ind + f"if {st} >= _L:")
                out.append(ind + f" return {k}, {a}, False")
            lines.append(len(out) + 1)
            if touches & 1:
                out.append(ind + f"_sched.now = _c0 + {st}")
            if inline:
                for ln in body[:-1]:
                    out.append(ind + ln)
                ret = body[-1][len("return "):]
                if ret.isdigit():
                    npc = ret
                else:
                    out.append(ind + "_npc = " + ret)
                    npc = "_npc"
            else:
                handlers.append(e[0])
                out.append(ind + f"_npc = _H[{len(handlers) - 1}]()")
                npc = "_npc"
            if timed and mem:
                out.append(ind + f"if _acc and _chk(_acc, _c0 + {info[3]}, _WT):")
                out.append(ind + f" return {k}, {npc}, True")
            if timed and wst:
                out.append(ind + "if _cache.enabled:")
                out.append(ind + f" return {k}, {npc}, True")
            if withprof:
                if a in prof:
                    out.append(ind + f"_pf[{a}] += {cost}")
                else:
                    out.append(ind + f"_pf[{a}] = _pf.get({a}, 0) + {cost}")
            if last:
                out.append(ind + f"return {L}, {npc}, False")
                break
            if npc == "_npc":
                out.append(ind + f"if _npc != {follow}:")
                out.append(ind + f"  _cpu._trace_end({a}, _npc)")
                out.append(ind + f"  return {k + 1}, _npc, False")
            if touches:
                out.append(ind + "_L = _lim[0] - _c0")
        return self._block_made(out, "trace", items, timed, handlers, lines,
                                (self._brl, self._timing.cache if timed else None, prof))

    def _block_made(self, out, what, items, timed, handlers, lines, more=()):
        """A superblock's or trace's source lines `out` (its make() factory) compiled and made:
        (the function, the addresses it covers but its last, the last, its prefix table
        (_block_prefix), the addresses, their compiled entries, the lines)."""
        out.append(" return blk")
        src = "\n".join(out) + "\n"
        pre = self._block_prefix(items, timed)
        loc: dict = {}
        exec(compile(src, f"<c3x {what} 0x{items[0][0]:06x}>", "exec"), self._ns, loc)
        model = self._timing
        fn = loc["make"](model, model._wtab if timed else None, self.sched, tuple(handlers),
                         self._blk_check, self, self._irp, self._iwp, *more)
        return (fn, frozenset(it[0] for it in items[:-1]), items[-1][0], pre,
                tuple(it[0] for it in items), tuple(it[1] for it in items), tuple(lines))

    def _trace_end(self, a: int, npc=None) -> None:
        """Traces learn where to end: at `a`, a branch that went the other way (`npc` now its
        last next PC) or an instruction the steady path could not place; the traces that go on
        past it are dropped (built again shorter where the loop comes again)."""
        if npc is not None:
            self._brl[a] = npc
            self.trace_guard_exits += 1
        if a in self._trace_ends:
            return
        self._trace_ends.add(a)
        for (timed, withprof, trace), d in self._blocks.items():
            if trace:
                for key in [k for k, b in d.items() if b is not None and a in b[1]]:
                    del d[key]

    @staticmethod
    def _block_prefix(items, timed: bool) -> list:
        """A superblock's prefix table: row j, the bookkeeping of its first j instructions
        (untimed: their cycles; timed: cycles, the last one's D, E and end, where the next fetch
        may start after the last flush (relative, None: none), the register windows written,
        the steady path's base, branch and wait cycles, whether the next may take the steady
        path, the last one's start, and the external bus cycles the fetches took: runs
        (start, end) relative to the first's start, apart after a flushing instruction of more
        than one cycle, where the next fetch starts late)."""
        pre = [None]
        if timed:
            sb = sbr = sw = 0
            rw: dict = {}
            fa = None
            runs: list = []
            for it in items:
                st = it[7]
                wt, base, flush, ds, es, ee, wmasks = it[8]
                b1, b2 = base_split(base, True) if flush else (base, 0)
                sb += b1
                sbr += b2
                sw += wt
                for m in wmasks:
                    rw[m] = ee + 1
                if flush:
                    fa = ee - FLUSH_REFILL
                if runs and runs[-1][1] == st - 2:
                    runs[-1] = (runs[-1][0], ds)
                else:
                    runs.append((st - 2, ds))
                steady_after = True if flush else base == 1
                # (the lazy form of the runs: None for one, else the first one's end, the
                # middle ones, the last one's start)
                gaps = None if len(runs) == 1 else (runs[0][1], tuple(runs[1:-1]), runs[-1][0])
                pre.append((ee, ds, es, ee, fa, tuple(rw.items()), sb, sbr, sw,
                            steady_after, st, tuple(runs), gaps))
        else:
            pre = [0]
            for it in items:
                pre.append(it[7] + it[6])
        return pre

    def _blk_check(self, acc, ds, wtab) -> bool:
        """A superblock's instruction made data accesses (`acc`, not ideal memory) and its D
        stage is at `ds`: True when the steady path may not place it (the timed loop's test:
        two accesses, an external one, a full internal slot, the wait table changed by the
        instruction); else its slot is taken (a read at R = ds + 1, a write at E = ds + 2) and
        `acc` emptied, as the steady path does."""
        model = self._timing
        if len(acc) > 1 or model._wtab is not wtab:
            return True
        a = acc[0]
        if a[3]:
            return True
        res = BLOCK_OF_PAGE[a[0] >> PAGE_BITS]
        if res >= 0:
            at = ds + 1 if a[1] == READ else ds + 2
            b = model._busy[res]
            k = b.get(at, 0)
            if k >= model._capacity[res]:
                return True
            b[at] = k + 1
        acc.clear()
        return False

    def _blk_index(self, b, tb) -> int:
        """The instruction of superblock `b` whose handler code raised (traceback `tb`)."""
        while tb is not None and tb.tb_frame.f_code is not b[0].__code__:
            tb = tb.tb_next
        line = tb.tb_lineno if tb is not None else 0
        k = 0
        for i, first in enumerate(b[6]):
            if line >= first:
                k = i
        return k

    def _circ(self, x, step):
        """Circular modify (SPRU031 6.7): index = K LSBs of ARn where 2^K > BK; the algorithm of
        6-23 applied literally (steps larger than BK are outside TI's rules; the same arithmetic
        is applied and the index keeps its K bits)."""
        bk = self.r[REG_BK]
        m = (1 << bk.bit_length()) - 1
        s = (x & m) + step
        if s >= bk:
            s -= bk
        elif s < 0:
            s += bk
        return (x & ~m & M32) | (s & m)

    def _bitrev(self, x, ir0):
        """*ARn++(IR0)B: IR0 added with the carry propagated from MSB to LSB over the 24 address
        bits (SPRU031 6.8)."""
        return (x & 0xFF000000) | rev24((rev24(x & 0xFFFFFF) + rev24(ir0 & 0xFFFFFF)) & 0xFFFFFF)

    def _compile(self, pc: int):
        """Decode the word at pc and build its handler; cached unless it came from a device.  (The
        untimed loop's counted runs are folded into the profile first: their cycles are the
        code's as it was compiled.)"""
        if self._runs:
            self._fold_runs()
        bus = self.bus
        self.pc_of_current_instruction = pc     # a fetch the bus reports is this instruction's
        region = bus.region_at(pc)
        word = bus.read(pc) if region is None or region.device is not None else bus.peek(pc)
        d = decode(word, pc)
        src = _generate(d)
        if self._trp is not None and self._inline_ram:
            src = _inline_timed(src)
        tidy = self.tidy_handlers
        code = _CODE_OBJECTS.get((src, tidy))
        if code is None:
            code = compile(_tidy(src) if tidy else src, f"<c3x 0x{pc:06x}>", "exec")
            if len(_CODE_OBJECTS) >= CODE_OBJECTS_KEPT:
                _CODE_OBJECTS.clear()
            _CODE_OBJECTS[src, tidy] = code
        loc = {}
        exec(code, self._ns, loc)
        h = loc["h"]
        cycles = d.form.cycles if d.form is not None else 1
        model = self._timing
        if model is None:
            entry = (h, cycles)
        else:
            # timed entry: (handler, base cycles, groups used, masks written, slow, (decoded,
            # fetch access or None for ideal memory)); slow = the model must time it
            it = model.info(d)
            ti = self._tinfo(pc)
            fetch = None if ti is None else (pc, FETCH, ti[0], ti[1])
            dynamic = it.flush and not model.settings.untaken_branch_flushes and d.cond > 0
            # (... (decoded, fetch, table cycles, flush, the fetch's RDY wait states when the
            # timed loop's steady path may place it: an external fetch, else -1, groups written,
            # ...))
            srdy = fetch[2] if fetch is not None and fetch[3] and fetch[2] < len(model._wtab) \
                else -1
            # (... and the branch part of its base cycles when it flushes, base_split)
            # (... and, for the steady path's own loop, srdy, table cycles and flush again: one
            # unpacking gives them)
            entry = (h, cycles, it.uses, MASKS_WITH[it.writes], fetch is not None or dynamic,
                     (d, fetch, it.base, it.flush, srdy, it.writes,
                      base_split(it.base, True)[1] if it.flush else 0), srdy, it.base, it.flush)
        if len(self._cyc_of) >= CODE_CACHE_ENTRIES:
            # evicted whole: compiled again where run again (_cyc_of holds every cached address,
            # and those run from devices, so it counts both; no run is pending: folded above)
            self.code.clear()
            self._cyc_of.clear()
            self._slot_ok.clear()
        if region is not None and region.device is None:
            self.code[pc] = entry
        self._cyc_of[pc] = cycles
        return entry


# ==================================================================================================
# Code generation: one Python function per instruction word
# ==================================================================================================
_RD_SITE = re.compile(r"^( *)p = rp\[(\w+) >> 10\]\n\1(\w+) = p\[\2 & 1023\] if p is not None "
                      r"else rd\(\2, (\d+)\)$", re.M)
_WR_SITE = re.compile(r"^( *)p = wp\[(\w+) >> 10\]\n\1if p is None:\n\1    wr\(\2, (.+), (\d+)\)\n"
                      r"\1else:\n\1    p\[\2 & 1023\] = \3\n\1    if \2 in hc: del hc\[\2\]$", re.M)


def _inline_internal(body: list, ds: int, es: int, st: int | None = None) -> list:
    """A timed superblock's or trace's instruction with one data access (its source's one rd or
    wr site): that access, when it is to plain internal RAM (CPU._irp/_iwp), done in place with
    its slot taken as the steady path would (a read at R = ds + 1, a write at E = ds + 2); on a
    full slot it is recorded as _rd_t/_wr_t would, for the loop.  A superblock's (st None) looks
    for ideal memory (rp/wp) first; a trace's (TRACES) for internal RAM first (the pages of
    _irp/_iwp and of rp/wp are apart: timed, rp/wp hold ideal memory only) and sets sched.now
    (to the instruction's start `st`) only where rd/wr may reach a device.  The body itself when
    it has not exactly one such site."""
    text = "\n".join(body)
    if text.count("rd(") + text.count("wr(") != 1:
        return body
    trace = st is not None

    def slot(pad, pc, at, a, kind):
        """The access's slot at cycle `at` taken, or the access recorded for the loop."""
        return (f"{pad}_cpu.pc_of_current_instruction = {pc}",
                f"{pad}_b = _busy[q[1]]; _n = _b.get({at}, 0)",
                f"{pad}if _n < q[3]: _b[{at}] = _n + 1",
                f"{pad}else: _acc.append(({a}, {kind!r}) + q[2])")

    def device(pad):
        return (f"{pad}_sched.now = _c0 + {st}",) if trace else ()

    def rd(m):
        i, a, v, pc = m.group(1), m.group(2), m.group(3), m.group(4)
        ram = (*slot("", pc, f"_c0 + {ds + 1}", a, READ), f"{v} = q[0][{a} & 1023]")
        ideal = (f"{v} = p[{a} & 1023]",)
        dev = (*device(""), f"{v} = rd({a}, {pc})")
        lines = (f"q = _irp[{a} >> 10]", "if q is not None:", *("    " + x for x in ram),
                 "else:", f"    p = rp[{a} >> 10]", "    if p is not None:",
                 *("        " + x for x in ideal), "    else:", *("        " + x for x in dev)
                 ) if trace else (
                 f"p = rp[{a} >> 10]", "if p is not None:", *("    " + x for x in ideal),
                 "else:", f"    q = _irp[{a} >> 10]", "    if q is None:",
                 *("        " + x for x in dev), "    else:", *("        " + x for x in ram))
        return "\n".join(i + ln for ln in lines)

    def wr(m):
        i, a, v, pc = m.group(1), m.group(2), m.group(3), m.group(4)
        ram = (f"q[0][{a} & 1023] = ({v}) & 0xFFFFFFFF", f"if {a} in hc: del hc[{a}]",
               *slot("", pc, f"_c0 + {es}", a, WRITE))
        ideal = (f"p[{a} & 1023] = {v}", f"if {a} in hc: del hc[{a}]")
        dev = (*device(""), f"wr({a}, {v}, {pc})")
        lines = (f"q = _iwp[{a} >> 10]", "if q is not None:", *("    " + x for x in ram),
                 "else:", f"    p = wp[{a} >> 10]", "    if p is None:",
                 *("        " + x for x in dev), "    else:", *("        " + x for x in ideal)
                 ) if trace else (
                 f"p = wp[{a} >> 10]", "if p is None:", f"    q = _iwp[{a} >> 10]",
                 "    if q is None:", *("        " + x for x in dev), "    else:",
                 *("        " + x for x in ram), "else:", *("    " + x for x in ideal))
        return "\n".join(i + ln for ln in lines)
    new, k1 = _RD_SITE.subn(rd, text)
    new, k2 = _WR_SITE.subn(wr, new)
    return new.split("\n") if k1 + k2 == 1 else body


def _inline_timed(src: str) -> str:
    """A timed handler's source (INLINE_TIMED_RAM) with each data access to a whole page of plain
    internal RAM (CPU._irp/_iwp) done in place and recorded in `_acc` as CPU._rd_t/_wr_t do
    outside the timed loop's fast branch (`_fast_mode`: there _rd_t/_wr_t still take the slot).
    Other sources are left alone."""
    def rd(m):
        i, a, v, pc = m.group(1), m.group(2), m.group(3), m.group(4)
        return "\n".join(i + ln for ln in (
            f"p = rp[{a} >> 10]",
            "if p is not None:",
            f"    {v} = p[{a} & 1023]",
            "else:",
            f"    q = _irp[{a} >> 10]",
            "    if q is None or _cpu._fast_mode:",
            f"        {v} = rd({a}, {pc})",
            "    else:",
            f"        _cpu.pc_of_current_instruction = {pc}",
            f"        _acc.append(({a}, {READ!r}) + q[2])",
            f"        {v} = q[0][{a} & 1023]"))

    def wr(m):
        i, a, v, pc = m.group(1), m.group(2), m.group(3), m.group(4)
        return "\n".join(i + ln for ln in (
            f"p = wp[{a} >> 10]",
            "if p is None:",
            f"    q = _iwp[{a} >> 10]",
            "    if q is None or _cpu._fast_mode:",
            f"        wr({a}, {v}, {pc})",
            "    else:",
            f"        _cpu.pc_of_current_instruction = {pc}",
            f"        q[0][{a} & 1023] = ({v}) & 0xFFFFFFFF",
            f"        if {a} in hc: del hc[{a}]",
            f"        _acc.append(({a}, {WRITE!r}) + q[2])",
            "else:",
            f"    p[{a} & 1023] = {v}",
            f"    if {a} in hc: del hc[{a}]"))
    src = _RD_SITE.sub(rd, src)
    return _WR_SITE.sub(wr, src)


_SIMPLE_ASSIGN = re.compile(r"^([a-z]+[0-9]+) = ([a-z]+[0-9]+|0x[0-9a-fA-F]+|[0-9]+)$")
#: a generated temporary's name (a word of letters then digits)
_TEMP_WORD = re.compile(r"\b[a-z]+[0-9]+\b")
#: the temporaries a line assigns (`t = ...`, `t1, t2 = ...`)
_ASSIGNED = re.compile(r"(?:^|, |\b)([a-z]+[0-9]+)(?=(?:, [a-z]+[0-9]+)* = )")


def _simplify(body: list) -> list:
    """A handler's body (its lines, the final return included) smaller: a generated temporary
    assigned once, unconditionally, a literal or another such temporary is replaced by it where
    it is read (Python folds what becomes constant) and its line dropped.  Exact: such a
    temporary is never written again, and the handlers' temporaries are local to one
    instruction.  One pass: a line is rewritten with the replacements found above it."""
    assigned: dict = {}
    for ln in body:
        for name in _ASSIGNED.findall(ln):
            assigned[name] = assigned.get(name, 0) + 1
    subs: dict = {}
    out = []
    for ln in body:
        if subs:
            ln = _TEMP_WORD.sub(lambda m: subs.get(m.group(), m.group()), ln)
        m = _SIMPLE_ASSIGN.match(ln)
        if m is not None and assigned.get(m.group(1)) == 1:
            val = m.group(2)
            if not _TEMP_WORD.fullmatch(val) or assigned.get(val) == 1:
                subs[m.group(1)] = val
                continue
        out.append(ln)
    return out


_ASSIGN_TO = re.compile(r"^( *)([a-z]+[0-9]+) = (.*)$")
_CALL = re.compile(r"[A-Za-z_][A-Za-z_0-9]*\(")


def _drop_dead(body: list) -> list:
    """`body` without the assignments to a generated temporary that nothing reads: a line
    `t = expr` at the body's level, or the only line of an `if cond:` (dropped with it), where
    neither expr nor cond calls anything (so has no effect but its value: the handlers' names
    are locals, registers and literals; a call may read a device).  Exact: the value is never
    read.  (CMPI's result, for one: its flags are all it keeps.)"""
    body = list(body)
    while True:
        targets: dict = {}
        for i, ln in enumerate(body):
            m = _ASSIGN_TO.match(ln)
            if m:
                targets.setdefault(m.group(2), []).append(i)
        seen: dict = {}
        for ln in body:
            for w in _TEMP_WORD.findall(ln):
                seen[w] = seen.get(w, 0) + 1
        drop = set()
        for name, where in targets.items():
            if seen.get(name, 0) > len(where):         # read somewhere
                continue
            lines = set()
            for i in where:
                ind, rhs = _ASSIGN_TO.match(body[i]).group(1, 3)
                if _CALL.search(rhs):
                    break
                if not ind:
                    lines.add(i)
                    continue
                outer = ind[:-4]
                head = body[i - 1] if i else ""
                after = body[i + 1] if i + 1 < len(body) else ""
                if head.startswith(outer + "if ") and head.endswith(":") and \
                        len(head) - len(head.lstrip()) == len(outer) and \
                        not _CALL.search(head) and len(after) - len(after.lstrip()) < len(ind):
                    lines.update((i - 1, i))
                    continue
                break
            else:
                drop |= lines
        if not drop:
            return body
        body = [ln for i, ln in enumerate(body) if i not in drop]


def _tidy(src: str) -> str:
    """A handler's source (`def h():` and its body), smaller for the same result: `_simplify`,
    then `_drop_dead`."""
    lines = src.splitlines()
    body = _drop_dead(_simplify([ln[4:] for ln in lines[1:]]))
    return lines[0] + "\n" + "".join(f"    {ln}\n" for ln in body)


def _flagmask(flags: str) -> int:
    m = 0
    for ch in flags:
        m |= FLAG_BITS[ch]
    return m


class _Gen:
    def __init__(self, d: Decoded):
        self.d = d
        self.pc = d.address
        self.nxt = (d.address + 1) & ADDRESS_MASK
        self.lines: list[str] = []
        self.n = 0
        #: the bits a flag word may hold (C 1, V 2, Z 4, N 8, UF 16), where the code that made
        #: it says (set_flags: no latch of a bit the word never holds)
        self.nf_bits: dict[str, int] = {}

    def tmp(self, p="t"):
        self.n += 1
        return f"{p}{self.n}"

    def emit(self, s, indent=0):
        self.lines.append("    " * indent + s)

    # -- addressing -------------------------------------------------------------------------
    def ea(self, op) -> str:
        a = self.tmp("a")
        if isinstance(op, Direct):
            self.emit(f"{a} = (r[16] & 0xFF) << 16 | {op.address & 0xFFFF:#x}")
            return a
        assert isinstance(op, Indirect), op
        kind, dk = INDIRECT_MODES[op.mode]
        n = 8 + op.ar
        d = {"d": str(op.disp), "ir0": "r[17]", "ir1": "r[18]"}.get(dk, "0")
        if AR_MODIFY_BITS == 24:
            def upd(expr):
                return f"r[{n}] & 0xFF000000 | (({expr}) & 0xFFFFFF)"
        else:
            def upd(expr):
                return f"({expr}) & 0xFFFFFFFF"
        if kind == "*":
            self.emit(f"{a} = r[{n}] & 0xFFFFFF")
        elif kind == "+":
            self.emit(f"{a} = (r[{n}] + {d}) & 0xFFFFFF")
        elif kind == "-":
            self.emit(f"{a} = (r[{n}] - {d}) & 0xFFFFFF")
        elif kind == "++pre":
            self.emit(f"r[{n}] = {upd(f'r[{n}] + {d}')}")
            self.emit(f"{a} = r[{n}] & 0xFFFFFF")
        elif kind == "--pre":
            self.emit(f"r[{n}] = {upd(f'r[{n}] - {d}')}")
            self.emit(f"{a} = r[{n}] & 0xFFFFFF")
        elif kind == "++":
            self.emit(f"{a} = r[{n}] & 0xFFFFFF")
            self.emit(f"r[{n}] = {upd(f'r[{n}] + {d}')}")
        elif kind == "--":
            self.emit(f"{a} = r[{n}] & 0xFFFFFF")
            self.emit(f"r[{n}] = {upd(f'r[{n}] - {d}')}")
        elif kind == "++%":
            self.emit(f"{a} = r[{n}] & 0xFFFFFF")
            self.emit(f"r[{n}] = circ(r[{n}], {d})")
        elif kind == "--%":
            self.emit(f"{a} = r[{n}] & 0xFFFFFF")
            self.emit(f"r[{n}] = circ(r[{n}], -{d})")
        elif kind == "b":
            self.emit(f"{a} = r[{n}] & 0xFFFFFF")
            self.emit(f"r[{n}] = bitrev(r[{n}], r[17])")
        else:
            raise AssertionError(kind)
        return a

    def read_mem(self, a) -> str:
        v = self.tmp("m")
        self.emit(f"p = rp[{a} >> {PAGE_BITS}]")
        self.emit(f"{v} = p[{a} & {PAGE_MASK}] if p is not None else rd({a}, {self.pc})")
        return v

    def write_mem(self, a, vexpr) -> None:
        self.emit(f"p = wp[{a} >> {PAGE_BITS}]")
        self.emit("if p is None:")
        self.emit(f"wr({a}, {vexpr}, {self.pc})", 1)
        self.emit("else:")
        self.emit(f"p[{a} & {PAGE_MASK}] = {vexpr}", 1)
        self.emit(f"if {a} in hc: del hc[{a}]", 1)

    # -- operand values -----------------------------------------------------------------------
    def int_src(self, op) -> str:
        if isinstance(op, Reg):
            n = REG_NUM[op.name]
            return _LOW32.format(n) if n < 8 else f"r[{n}]"
        if isinstance(op, Imm):
            return f"{int(op.value) & M32:#x}"
        if isinstance(op, ShortFloat):
            return f"{op.bits:#x}"
        return self.read_mem(self.ea(op))

    def flt_src(self, op) -> str:
        if isinstance(op, Reg):
            return f"r[{REG_NUM[op.name]}]"
        if isinstance(op, ShortFloat):
            return f"{fpu.short_to_ext(op.bits):#x}"
        if isinstance(op, Imm):
            return f"{fpu.short_to_ext(int(op.value) & 0xFFFF):#x}"
        v = self.read_mem(self.ea(op))
        f = self.tmp("f")
        self.emit(f"{f} = s2e({v})")
        return f

    def int_dst(self, n: int, expr: str) -> None:
        self.emit(_int_dst_line(n, expr))

    def set_flags(self, mask: int, nf: str) -> None:
        """ST's bits `mask` from the flag word nf, V and UF also latched into LV and LUF; bits
        nf is known never to hold (nf_bits) need no masking or latch."""
        if not mask:
            return
        bits = self.nf_bits.get(nf, 0x1F)
        latch = ""
        if mask & ST_V and bits & 2:
            latch += f" | ({nf} & 2) << 4"
        if mask & ST_UF and bits & 16:
            latch += f" | ({nf} & 16) << 2"
        word = nf if not bits & ~mask else f"({nf} & {mask:#x})"
        self.emit(f"r[21] = r[21] & {~mask & M32:#x} | {word}{latch}")

    # -- integer ALU ------------------------------------------------------------------------------
    def int_op(self, kind: str, x: str, y: str, flags: bool) -> tuple[str, str | None]:
        """Emit code for res = x OP y; returns (res var, flag var or None)."""
        e = self.emit
        res, nf = self.tmp("res"), (self.tmp("nf") if flags else None)
        X, Y = self.tmp("x"), self.tmp("y")
        self._u32(X, x)
        self._u32(Y, y)
        zn = _zn(res)
        if kind in isa.INT_ARITH:
            self._int_arith(isa.INT_ARITH[kind], X, Y, res, nf, _literal(x), _literal(y))
        elif kind in ("and", "andn", "or", "xor", "not"):
            expr = {"and": f"{X} & {Y}", "andn": f"{X} & ({Y} ^ 0xFFFFFFFF)",
                    "or": f"{X} | {Y}", "xor": f"{X} ^ {Y}", "not": f"{Y} ^ 0xFFFFFFFF"}[kind]
            e(f"{res} = {expr}")
            if flags:
                e(f"{nf} = {zn}")
                self.nf_bits[nf] = 0xC
        elif kind in ("ash", "lsh"):
            c, v = self.tmp("c"), self.tmp("v")
            e(f"{res}, {c}, {v} = {kind}({X}, (({Y} & 0x7F) ^ 0x40) - 0x40)")
            if flags:
                e(f"{nf} = {c} | {v} << 1 | {zn}")      # (_ash/_lsh: c and v are 0 or 1)
                self.nf_bits[nf] = 0xF
        elif kind in ("rol", "rolc", "ror", "rorc"):
            expr = {"rol": f"({X} << 1 | {X} >> 31) & 0xFFFFFFFF",
                    "rolc": f"({X} << 1 | (r[21] & 1)) & 0xFFFFFFFF",
                    "ror": f"{X} >> 1 | ({X} & 1) << 31",
                    "rorc": f"{X} >> 1 | (r[21] & 1) << 31"}[kind]
            cout = f"{X} >> 31" if kind.startswith("rol") else f"{X} & 1"
            e(f"{res} = {expr}")
            if flags:
                e(f"{nf} = ({cout}) | {zn}")
                self.nf_bits[nf] = 0xD
        elif kind == "subc":
            t = self.tmp("t")
            e(f"{t} = {X} - {Y}")
            e(f"{res} = (({t} << 1) | 1) & 0xFFFFFFFF if {t} >= 0 else ({X} << 1) & 0xFFFFFFFF")
        elif kind == "ld":
            e(f"{res} = {Y}")
            if flags:
                e(f"{nf} = {zn}")
                self.nf_bits[nf] = 0xC
        else:
            raise AssertionError(kind)
        return res, nf

    def _u32(self, name: str, expr: str) -> None:
        """name = expr, a 32-bit operand; R0-R7's low 32 bits (int_src) are masked only where
        bits 39-32 are set (no new int object otherwise)."""
        m = _REG_LOW32.fullmatch(expr)
        if m:
            self.emit(f"{name} = r[{m.group(1)}]")
            self.emit(f"if {name} > 0xFFFFFFFF:")
            self.emit(f"{name} = {name} & 0xFFFFFFFF", 1)
        else:
            self.emit(f"{name} = {expr}")

    def _int_arith(self, op: "isa.IntArith", X: str, Y: str, res: str, nf: str | None,
                   xv: int | None = None, yv: int | None = None) -> None:
        """res (and, when nf is given, the flag bits nf) of an emulator.isa.IntArith: the
        infinitely precise result, then the stored value (saturated under OVM) and the flags the
        table's rule gives (isa.IntArith's docstring; INT_OVERFLOW_Z, INT_OVM_CARRY).  xv, yv:
        an operand's value when it is a literal (its signed value is written as one)."""
        e = self.emit
        names = {}
        for name, expr in (("sx", _signed32(X, xv)), ("sy", _signed32(Y, yv)),
                           ("ux", X), ("uy", Y),
                           ("sx24", f"((({X} & 0xFFFFFF) ^ 0x800000) - 0x800000)"),
                           ("sy24", f"((({Y} & 0xFFFFFF) ^ 0x800000) - 0x800000)"),
                           ("cin", "(r[21] & 1)")):
            names[name] = expr

        def py(expr: str) -> str:
            expr = re.sub(r"\b(sx24|sy24|sx|sy|ux|uy|cin)\b", lambda m: names[m.group(1)], expr)
            return expr.replace("ABS(", "abs(")
        t = self.tmp("t")
        e(f"{t} = {py(op.exact)}")
        e(f"{res} = {t} & 0xFFFFFFFF")
        sat = f"{res} = 0x7FFFFFFF if {t} > 0 else 0x80000000"
        fits = f"-0x80000000 <= {t} <= 0x7FFFFFFF"
        if nf is None:
            if OVM_ALL_DESTINATIONS:
                e(f"if r[21] & 0x80 and not {fits}:")
                e(sat, 1)
            return
        e(f"v = 0 if {fits} else 1")
        carry = ""
        if op.carry:
            c = self.tmp("c")
            e(f"{c} = {py(op.carry)}")
            carry = f"{c} | "
        e("if v and r[21] & 0x80:")
        e(sat, 1)
        if op.carry and isa.INT_OVM_CARRY == "clear":
            e(f"{c} = 0", 1)
        if isa.INT_OVERFLOW_Z == "exact":
            # Z and N of the exact result (the fewest operations)
            e(f"{nf} = {carry}v << 1 | (8 if {t} < 0 else 0 if {t} else 4)")
        else:
            e(f"{nf} = {carry}v << 1 | ({res} == 0) << 2 | ({t} < 0) << 3")
        self.nf_bits[nf] = 0xF if carry else 0xE       # (the carry rules give 0 or 1)

    # -- float ALU ---------------------------------------------------------------------------------
    def flt_op(self, kind: str, x: str | None, y: str) -> tuple[str, str]:
        res, nf = self.tmp("res"), self.tmp("nf")
        if kind in ("addf", "subf", "mpyf"):
            self.emit(f"{res}, {nf} = {kind}({x}, {y})")
        elif kind in ("absf", "negf", "norm", "rnd"):
            self.emit(f"{res}, {nf} = {kind}({y})")
        elif kind == "ldf":
            self.emit(f"{res} = {y}")
            self.emit(f"{nf} = ldf_flags({res})")
            self.nf_bits[nf] = 0xC                  # (fpu.ldf_flags: N and Z)
        else:
            raise AssertionError(kind)
        return res, nf

    def cond(self) -> str | None:
        c = self.d.cond
        if c <= 0:
            return None
        return f"CT{c}[r[21] & 0x7F]"


# integer semantics -> (alu kind, operand roles (x, y) for 2-operand forms)
_INT2 = {
    "addi": ("add", "dst", "src"), "addc": ("addc", "dst", "src"), "subi": ("sub", "dst", "src"),
    "subb": ("subb", "dst", "src"), "subri": ("sub", "src", "dst"),
    "subrb": ("subb", "src", "dst"), "cmpi": ("sub", "src2", "src"),
    "negi": ("sub", None, "src"), "negb": ("subb", None, "src"), "mpyi": ("mpy", "dst", "src"),
    "absi": ("abs", None, "src"), "and": ("and", "dst", "src"), "andn": ("andn", "dst", "src"),
    "or": ("or", "dst", "src"), "xor": ("xor", "dst", "src"), "not": ("not", None, "src"),
    "tstb": ("and", "src2", "src"), "ash": ("ash", "dst", "src"), "lsh": ("lsh", "dst", "src"),
    "subc": ("subc", "dst", "src"), "ldi": ("ld", None, "src"), "ldii": ("ld", None, "src"),
    "ldicond": ("ld", None, "src"),
    "rol": ("rol", "dst", None), "rolc": ("rolc", "dst", None), "ror": ("ror", "dst", None),
    "rorc": ("rorc", "dst", None),
}
_INT3 = {"addc3": "addc", "addi3": "add", "and3": "and", "andn3": "andn", "ash3": "ash",
         "cmpi3": "sub", "lsh3": "lsh", "mpyi3": "mpy", "or3": "or", "subb3": "subb",
         "subi3": "sub", "tstb3": "and", "xor3": "xor"}
_COMPARES = {"cmpi", "tstb", "cmpi3", "tstb3", "cmpf", "cmpf3"}
_FLT2 = {"addf": ("addf", "dst", "src"), "subf": ("subf", "dst", "src"),
         "subrf": ("subf", "src", "dst"), "mpyf": ("mpyf", "dst", "src"),
         "absf": ("absf", None, "src"), "negf": ("negf", None, "src"),
         "norm": ("norm", None, "src"), "rnd": ("rnd", None, "src"), "ldf": ("ldf", None, "src"),
         "ldfi": ("ldf", None, "src"), "ldfcond": ("ldf", None, "src")}
_FLT3 = {"addf3": "addf", "subf3": "subf", "mpyf3": "mpyf"}


#: int_src's form of R0-R7's low 32 bits, and a pattern that finds it (_Gen._u32)
_LOW32 = "(r[{}] & 0xFFFFFFFF)"
_REG_LOW32 = re.compile(re.escape(_LOW32).replace(re.escape("{}"), "([0-7])"))


def _literal(expr: str) -> int | None:
    """The value of an operand that is an integer literal (int_src), else None."""
    try:
        return int(expr, 0)
    except ValueError:
        return None


def _signed32(name: str, value: int | None) -> str:
    """The signed value of the 32-bit operand `name` (two's complement; a literal's written as
    its value; else the subtraction only for a negative one: no new int object otherwise)."""
    if value is not None:
        return str(value - (value >> 31 << 32))
    return f"({name} if {name} < 0x80000000 else {name} - 0x100000000)"


def _zn(v: str) -> str:
    """The flag word (Z 4, N 8) of a 32-bit value `v`: Z when it is 0, else N from bit 31 (in
    the form with the fewest operations; parenthesized, for use inside an expression)."""
    return f"({v} >> 28 & 8 if {v} else 4)"


def _regnum(op) -> int:
    return REG_NUM[op.name]


def _generate(d: Decoded) -> str:
    g = _Gen(d)
    f = d.form
    if f is None:
        g.emit(f"illegal_({d.address}, {d.word}, {d.illegal!r})")
        g.emit(f"return {g.nxt}")
    else:
        _gen_body(g, f, d)
        kind = isa.INTERLOCKED.get(f.sem)
        if kind is not None:
            # after the instruction's own work, before its return (its only one)
            assert g.lines[-1] == f"return {g.nxt}", g.lines
            g.lines.insert(len(g.lines) - 1, f"interlock_({kind!r})")
    body = "\n".join("    " + ln for ln in g.lines)
    return f"def h():\n{body}\n"


def _gen_body(g: _Gen, f, d: Decoded) -> None:
    sem = f.sem
    raw = d.raw
    e = g.emit
    nxt = g.nxt
    mask = _flagmask(f.flags)

    if f.group == "par-st" and sem not in ("stf||stf", "sti||sti", "ldf||ldf", "ldi||ldi"):
        _gen_par_store(g, f, d, mask)
        return
    if f.group == "par-mpy":
        _gen_par_mpy(g, f, d, mask)
        return

    if sem in _INT2 and f.group in ("2op", "cond-load"):
        kind, xr, yr = _INT2[sem]
        dst_op = raw.get("dst") or raw.get("src2")
        dn = _regnum(dst_op)
        x = g.int_src(raw[xr]) if xr else "0"
        y = g.int_src(raw[yr]) if yr else "0"
        flags = bool(mask) and (sem in _COMPARES or dn < 8)
        if sem == "ldicond":
            res, _ = g.int_op(kind, x, y, False)
            c = g.cond()
            if c:
                e(f"if {c}:")
                g.lines.append("    " + _int_dst_line(dn, res))
            else:
                g.int_dst(dn, res)
            e(f"return {nxt}")
            return
        res, nf = g.int_op(kind, x, y, flags)
        if sem not in _COMPARES:
            g.int_dst(dn, res)
        if flags:
            g.set_flags(mask, nf)
        e(f"return {nxt}")
        return

    if sem in _INT3:
        kind = _INT3[sem]
        x = g.int_src(raw["src1"])
        y = g.int_src(raw["src2"])
        dn = _regnum(raw["dst"]) if "dst" in raw else -1
        flags = bool(mask) and (sem in _COMPARES or 0 <= dn < 8)
        res, nf = g.int_op(kind, x, y, flags)
        if dn >= 0:
            g.int_dst(dn, res)
        if flags:
            g.set_flags(mask, nf)
        e(f"return {nxt}")
        return

    if sem in _FLT2 and f.group in ("2op", "cond-load"):
        kind, xr, yr = _FLT2[sem]
        dn = _regnum(raw["dst"])
        x = g.flt_src(raw[xr]) if xr else None
        y = g.flt_src(raw[yr])
        if sem == "ldfcond":
            c = g.cond()
            if c:
                e(f"if {c}:")
                e(f"r[{dn}] = {y}", 1)
            else:
                e(f"r[{dn}] = {y}")
            e(f"return {nxt}")
            return
        res, nf = g.flt_op(kind, x, y)
        e(f"r[{dn}] = {res}")
        g.set_flags(mask, nf)
        e(f"return {nxt}")
        return

    if sem in _FLT3:
        x = g.flt_src(raw["src1"])
        y = g.flt_src(raw["src2"])
        res, nf = g.flt_op(_FLT3[sem], x, y)
        e(f"r[{_regnum(raw['dst'])}] = {res}")
        g.set_flags(mask, nf)
        e(f"return {nxt}")
        return

    if sem in ("cmpf", "cmpf3"):
        if sem == "cmpf":
            x, y = g.flt_src(raw["src2"]), g.flt_src(raw["src"])
        else:
            x, y = g.flt_src(raw["src1"]), g.flt_src(raw["src2"])
        e(f"nf = cmpf({x}, {y})")
        g.set_flags(mask, "nf")
        e(f"return {nxt}")
        return

    if sem == "fix":
        y = g.flt_src(raw["src"])
        dn = _regnum(raw["dst"])
        e(f"res, nf = fix({y})")
        g.int_dst(dn, "res")
        if dn < 8:
            g.set_flags(mask, "nf")
        e(f"return {nxt}")
        return
    if sem == "float":
        y = g.int_src(raw["src"])
        e(f"res, nf = float_({y})")
        e(f"r[{_regnum(raw['dst'])}] = res")
        g.set_flags(mask, "nf")
        e(f"return {nxt}")
        return
    if sem in ("lde", "ldm"):
        y = g.flt_src(raw["src"])
        dn = _regnum(raw["dst"])
        e(f"r[{dn}] = {sem}(r[{dn}], {y})")
        if mask:
            e(f"nf = ldf_flags(r[{dn}])")
            g.set_flags(mask, "nf")
        e(f"return {nxt}")
        return

    if sem in ("sti", "stii", "stf", "stfi"):
        if sem.startswith("stf"):
            e(f"sv = e2s(r[{_regnum(raw['src'])}])")
        else:
            g._u32("sv", g.int_src(raw["src"]))
        a = g.ea(raw["dst"])
        g.write_mem(a, "sv")
        e(f"return {nxt}")
        return
    if sem in ("push", "pushf"):
        if sem == "pushf":
            e(f"sv = e2s(r[{_regnum(raw['src'])}])")
        else:
            g._u32("sv", g.int_src(raw["src"]))
        e("r[20] = (r[20] + 1) & 0xFFFFFFFF")
        e("a = r[20] & 0xFFFFFF")
        g.write_mem("a", "sv")
        e(f"return {nxt}")
        return
    if sem in ("pop", "popf"):
        dn = _regnum(raw["dst"])
        e("a = r[20] & 0xFFFFFF")
        v = g.read_mem("a")
        e("r[20] = (r[20] - 1) & 0xFFFFFFFF")
        if sem == "popf":
            e(f"r[{dn}] = s2e({v})")
            e(f"nf = ldf_flags(r[{dn}])")
            g.nf_bits["nf"] = 0xC                   # (fpu.ldf_flags: N and Z)
            g.set_flags(mask, "nf")
        else:
            g.int_dst(dn, v)
            if dn < 8 and mask:
                e(f"nf = {_zn(v)}")
                g.nf_bits["nf"] = 0xC
                g.set_flags(mask, "nf")
        e(f"return {nxt}")
        return

    if sem in ("stf||stf", "sti||sti"):
        conv = "e2s" if sem == "stf||stf" else ""
        n2, n1 = _regnum(raw["src2"]), _regnum(raw["src1"])
        mask32 = "" if conv else " & 0xFFFFFFFF"
        e(f"v2 = {conv}(r[{n2}]{mask32})" if conv else f"v2 = r[{n2}]{mask32}")
        e(f"v1 = {conv}(r[{n1}])" if conv else f"v1 = r[{n1}]{mask32}")
        a2 = g.ea(raw["dst2"])
        a1 = g.ea(raw["dst1"])
        g.write_mem(a2, "v2")
        g.write_mem(a1, "v1")
        e(f"return {nxt}")
        return
    if sem in ("ldf||ldf", "ldi||ldi"):
        a2 = g.ea(raw["src2"])
        a1 = g.ea(raw["src1"])
        m2 = g.read_mem(a2)
        m1 = g.read_mem(a1)
        n2, n1 = _regnum(raw["dst2"]), _regnum(raw["dst1"])
        if sem == "ldf||ldf":
            e(f"r[{n2}] = s2e({m2})")
            e(f"r[{n1}] = s2e({m1})")
            if mask:
                e(f"nf = ldf_flags(r[{n1}])")
        else:
            e(_r40_store(n2, m2))
            e(_r40_store(n1, m1))
            if mask:
                e(f"nf = {_zn(m1)}")
        g.nf_bits["nf"] = 0xC                       # (N and Z, either way)
        g.set_flags(mask, "nf")
        e(f"return {nxt}")
        return

    # ---- program control ---------------------------------------------------------------------
    if sem == "br":
        e(f"return {raw['target'].address}")
        return
    if sem == "brd":
        e(f"dly({raw['target'].address})")
        e(f"return {nxt}")
        return
    if sem in ("bcond", "dbcond", "callcond"):
        t = raw["target"]
        tgt = f"{t.address}" if isinstance(t, Target) else f"(r[{_regnum(t)}] & 0xFFFFFF)"
        c = g.cond()
        test = c or "True"
        if sem == "dbcond":
            n = _regnum(raw["ar"])
            e(f"x = r[{n}]")
            e(f"r[{n}] = x & 0xFF000000 | ((x - 1) & 0xFFFFFF)")
            test = f"({test}) and not r[{n}] & 0x800000"
        delayed = f.cycles == 1 and f.name.endswith("d")
        if sem == "callcond":
            e(f"if {test}:")
            e("r[20] = (r[20] + 1) & 0xFFFFFFFF", 1)
            e("a = r[20] & 0xFFFFFF", 1)
            body = _Gen(d)
            body.write_mem("a", str(nxt))
            for ln in body.lines:
                e(ln, 1)
            e(f"return {tgt}", 1)
            e(f"return {nxt}")
            return
        if delayed:
            e(f"dly({tgt} if {test} else None)")
            e(f"return {nxt}")
        else:
            e(f"return {tgt} if {test} else {nxt}")
        return
    if sem == "call":
        e("r[20] = (r[20] + 1) & 0xFFFFFFFF")
        e("a = r[20] & 0xFFFFFF")
        g.write_mem("a", str(nxt))
        e(f"return {raw['target'].address}")
        return
    if sem == "trapcond":
        c = g.cond()
        n = int(raw["n"].value)
        if c:
            e(f"if not {c}:")
            e(f"return {nxt}", 1)
        e(f"return trap_({n}, {nxt})")
        return
    if sem in ("reticond", "retscond"):
        c = g.cond()
        if c:
            e(f"if not {c}:")
            e(f"return {nxt}", 1)
        e("a = r[20] & 0xFFFFFF")
        v = g.read_mem("a")
        e("r[20] = (r[20] - 1) & 0xFFFFFFFF")
        if sem == "reticond":
            e(f"return reti_({v})")
        else:
            e(f"return {v} & 0xFFFFFF")
        return
    if sem == "rptb":
        e(f"rptb_({nxt}, {raw['target'].address})")
        e(f"return {nxt}")
        return
    if sem == "rpts":
        y = g.int_src(raw["src"])
        e(f"rpts_({y}, {nxt})")
        e(f"return {nxt}")
        return
    if sem == "nop":
        op = raw.get("src")
        if isinstance(op, Indirect):
            g.ea(op)
        e(f"return {nxt}")
        return
    if sem == "iack":
        g.read_mem(g.ea(raw["src"]))
        e(f"return {nxt}")
        return
    if sem in ("idle", "idle2"):
        e(f"return idle_({nxt}, {sem!r})")
        return
    if sem in ("lopower", "maxspeed"):
        e(f"lopower_({sem == 'lopower'})")
        e(f"return {nxt}")
        return
    if sem == "sigi":
        e(f"return {nxt}")
        return
    if sem == "swi":
        e(f"return swi_({nxt})")
        return
    raise AssertionError(f"no semantics for {sem!r}")


def _r40_store(n: int, expr: str) -> str:
    """An integer result `expr` (32 bits, a name or literal) into R0-R7, whose bits 39-32 stay
    (SPRU031 3.1.1, see the module docstring): stored as it is where they are 0 (no new int
    object), else merged."""
    return f"r[{n}] = {expr} if r[{n}] <= 0xFFFFFFFF else r[{n}] & 0xFF00000000 | {expr}"


def _int_dst_line(n: int, expr: str) -> str:
    """The store of an integer result into register n: R0-R7 keep their bits 39-32; RS and RC
    are stored as they are (CPU._wreg would only store them: no side effect, and the hot loops
    read them live), the other special registers go through _wreg."""
    if n < 8:
        return _r40_store(n, expr)
    if n in (REG_RS, REG_RC):
        return f"r[{n}] = ({expr}) & 0xFFFFFFFF"
    if n in SPECIAL_REGS:
        return f"wreg({n}, {expr})"
    return f"r[{n}] = {expr}"


_PAR_INT = {"absi": ("abs", False), "fix": (None, False), "ldi": ("ld", False),
            "negi": ("sub", False), "not": ("not", False), "addi3": ("add", True),
            "and3": ("and", True), "mpyi3": ("mpy", True), "or3": ("or", True),
            "xor3": ("xor", True), "ash3": ("ash", True), "lsh3": ("lsh", True),
            "subi3": ("sub", True)}
_PAR_FLT = {"absf": "absf", "float": None, "ldf": "ldf", "negf": "negf", "addf3": "addf",
            "mpyf3": "mpyf", "subf3": "subf"}


def _gen_par_store(g: _Gen, f, d: Decoded, mask: int) -> None:
    """op || STF/STI: operands are read first, the store sees the old register values, then the
    operation's result is written (SPRU031 13, parallel instructions)."""
    raw = d.raw
    e = g.emit
    sem = f.sem
    dn = _regnum(raw["dst1"])
    binary = "src1" in raw
    commutative = f.note == "commutative"
    if sem in _PAR_INT:
        kind, _ = _PAR_INT[sem]
        y2 = g.int_src(raw["src2"])
        if binary:
            y1 = g.int_src(raw["src1"])
            # dst1 = src1 OP src2 (commutative) / src2 OP src1 (ASH3, LSH3, SUBI3)
            x, y = (y1, y2) if commutative else (y2, y1)
        else:
            x, y = "0", y2
        if sem == "fix":
            f2 = g.tmp("f")
            e(f"{f2} = s2e({y2})")
            e(f"res, nf = fix({f2})")
            res, nf = "res", "nf"
        else:
            res, nf = g.int_op(kind, x, y, True)
        is_float_dst = False
    else:
        kind = _PAR_FLT[sem]
        if sem == "float":
            y = g.int_src(raw["src2"])
            e(f"res, nf = float_({y})")
            res, nf = "res", "nf"
        else:
            y2 = g.flt_src(raw["src2"])
            if binary:
                y1 = g.flt_src(raw["src1"])
                x, y = (y1, y2) if commutative else (y2, y1)
            else:
                x, y = None, y2
            res, nf = g.flt_op(kind, x, y)
        is_float_dst = True
    sn = _regnum(raw["src3"])
    if f.name.endswith("stf"):
        e(f"sv = e2s(r[{sn}])")
    else:
        e(f"sv = r[{sn}] & 0xFFFFFFFF")
    a = g.ea(raw["dst2"])
    g.write_mem(a, "sv")
    if is_float_dst:
        e(f"r[{dn}] = {res}")
    else:
        e(_r40_store(dn, res))
    g.set_flags(mask, nf)
    e(f"return {g.nxt}")


def _gen_par_mpy(g: _Gen, f, d: Decoded, mask: int) -> None:
    """MPYF3||ADDF3 etc.: written `mpy a, b, d1 || add c, d, d2`; d1 = a * b, d2 = d + c (or
    d - c).  Flags: N and Z as PAR_MPY_NZ says; V and UF set if either operation
    overflows/underflows; C unaffected (the form's flags column has no C)."""
    ops = d.ops
    e = g.emit
    a, b, d1, c, dd, d2 = ops
    mname, aname = f.sem.split("||")
    is_float = mname == "mpyf3"
    rd_ = g.flt_src if is_float else g.int_src
    va, vb, vc, vd = rd_(a), rd_(b), rd_(c), rd_(dd)
    n1, n2 = _regnum(d1), _regnum(d2)
    if is_float:
        e(f"m, fm = mpyf({va}, {vb})")
        op = "addf" if aname == "addf3" else "subf"
        e(f"s, fs = {op}({vd}, {vc})")
        e(f"r[{n1}] = m")
        e(f"r[{n2}] = s")
        nz = "(fs & 0xC) | " if PAR_MPY_NZ == "add" else ""
        e(f"nf = {nz}((fm | fs) & 0x12)")
    else:
        m, fm = g.int_op("mpy", va, vb, True)
        s, fs = g.int_op("add" if aname == "addi3" else "sub", vd, vc, True)
        e(_r40_store(n1, m))
        e(_r40_store(n2, s))
        nz = f"({fs} & 0xC) | " if PAR_MPY_NZ == "add" else ""
        e(f"nf = {nz}(({fm} | {fs}) & 0x2)")
    g.set_flags(mask, "nf")
    e(f"return {g.nxt}")
