"""The C31's on-chip peripherals on the peripheral bus (0x808000-0x8097FF) and its internal RAM.

* Timers 0 and 1 (SPRU031 chapter 12.1): global control, counter and period registers; internal
  clock f(H1)/2, pulse and clock modes, GO/HLD, TSTAT, TINTn on the TSTAT 0->1 edge, the
  period/counter boundary cases of 12.1.4.  Event-driven: a timer computes its counter from the
  cycle it was last set and schedules one scheduler event per period match; nothing steps per cycle.
* The primary bus control register (0x808064, reset 0x10F8: SWW, WTCNT), kept and exposed for the
  timing model (`OnChip.bus_control`, `.sww`, `.wtcnt`).
* The DMA controller (SPRU031 12.3): global control, source, destination, transfer counter;
  start/hold/abort/restart, increment/decrement, TC and TCINT (DINT), source/destination
  synchronisation on the interrupts enabled in IE's DMA half, one scheduler event per transfer,
  and its accesses placed on the timing model's buses (cycle stealing, cause "dma").
* Serial port 0 registers (0x808040-0x80804C) as plain registers; taking the port out of reset
  (XRESET/RRESET) or writing its transmit register reports "not connected on this board".

`attach(cpu)` maps internal RAM blocks 0 and 1 and this device on the CPU's bus.
"""
from __future__ import annotations

from .bus import (PERIPH_END, PERIPH_START, RAM0_END, RAM0_START, RAM1_END, RAM1_START)
from .isa import REG_IE, REG_IF

M32 = 0xFFFFFFFF

# -- register addresses (SPRU031 12 / C31 data sheet peripheral map) ------------------------------
DMA_CONTROL, DMA_SOURCE, DMA_DEST, DMA_COUNT = 0x808000, 0x808004, 0x808006, 0x808008
TIMER_BASES = (0x808020, 0x808030)
TIMER_GCR, TIMER_COUNTER, TIMER_PERIOD = 0x0, 0x4, 0x8          # offsets from a timer's base
SERIAL_GLOBAL = 0x808040
SERIAL_REGS = (0x808040, 0x808042, 0x808043, 0x808044, 0x808045, 0x808046, 0x808048, 0x80804C)
SERIAL_TX = 0x808048
BUS_CONTROL = 0x808064

# -- timer global-control bits (SPRU031 fig. 12-2 / table 12-1) ----------------------------------
# Checked (CPU follow-up, point 4): table 12-1 (p. 12-6, manualshive.com page 385) lists C/P,
# CLKSRC, INV, TSTAT in that order after GO/HLD; with CLKSRC at 9 (and GO 6, HLD 7, FUNC 0 from
# code evidence) that puts C/P at 8, INV at 10, TSTAT at 11; "TSTAT ... A write has no effect" (so
# it is not in T_WRITABLE).  I/O, DATOUT, DATIN at 1-3 (bits 4-5 reserved) follow the table's
# order, but the register figure 12-2 itself could not be retrieved: UNCONFIRMED positions.
T_FUNC, T_IO, T_DATOUT, T_DATIN = 1 << 0, 1 << 1, 1 << 2, 1 << 3
T_GO, T_HLD, T_CP, T_CLKSRC, T_INV, T_TSTAT = 1 << 6, 1 << 7, 1 << 8, 1 << 9, 1 << 10, 1 << 11
T_WRITABLE = T_FUNC | T_IO | T_DATOUT | T_GO | T_HLD | T_CP | T_CLKSRC | T_INV
#: SPRU031 12.1.5: the internal timer clock is f(H1)/2 - one count every 2 H1 cycles
TIMER_CYCLES_PER_COUNT = 2
#: cycles from GO to the first count.  TI: "begins incrementing on the next rising edge of the
#: timer input clock"; the phase of that clock is not given - chosen: one full timer clock later.
TIMER_FIRST_COUNT = 2

# -- primary bus control (SPRU031 9.x; MAME's mask and reset value) -------------------------------
BUS_CONTROL_RESET = 0x10F8           # BNKCMP 0x10, WTCNT 7, SWW 11
BUS_CONTROL_WRITABLE = 0x1FFE        # bit 0 HOLDST is read-only
SWW_SHIFT, SWW_MASK = 3, 0x3
WTCNT_SHIFT, WTCNT_MASK = 5, 0x7

# -- serial port global control (SPRU031 12.2, figure 12-x): XRESET 26, RRESET 27.  UNCONFIRMED
# positions read from the register figure as recalled; only used to notice "port enabled".
S_XRESET, S_RRESET = 1 << 26, 1 << 27

TINT_BITS = (8, 9)                   # IF bits TINT0, TINT1 (emulator.cpu.TINT0/TINT1)

# -- DMA global control (SPRU031 12.3.1).  Confirmed: table 12-6 (p. 12-54, manualshive.com page
# 433) gives START as bits 1-0 and STAT as bits 3-2 with the meanings below, and says "when the
# DMA completes a transfer, the START bits remain in 11" (see Dma.tc_stopped).  INCSRC, DECSRC,
# INCDST, DECDST, SYNC, TC, TCINT: UNCONFIRMED positions (the continuation page of table 12-6 and
# the register figure could not be retrieved); one place to correct them.
DMA_START_MASK = 0x3                 # bits 1-0: 00 abort/reset, 01 hold after the current read or
DMA_ABORT, DMA_HOLD_RW, DMA_HOLD_XFER, DMA_RUN = 0, 1, 2, 3      # write, 10 after the transfer,
DMA_STAT_SHIFT = 2                   # 11 start/restart; bits 3-2 STAT (read only): 00 held
STAT_HELD, STAT_HELD_MID, STAT_BUSY = 0, 1, 3                     # between transfers, 01 held
DMA_INCSRC, DMA_DECSRC, DMA_INCDST, DMA_DECDST = 1 << 4, 1 << 5, 1 << 6, 1 << 7  # mid-transfer,
DMA_SYNC_SHIFT = 8                   # 11 busy; bits 9-8 SYNC: 00 none, 01 source, 10 destination,
SYNC_SRC, SYNC_DST = 1, 2            # 11 both
DMA_TC, DMA_TCINT = 1 << 10, 1 << 11
DMA_WRITABLE = 0xFF3                 # STAT is read only
DINT_BIT = 10                        # IF bit of the DMA interrupt (emulator.cpu.DINT)
#: IE bits 16-26 enable interrupt b (IF bit b) as the DMA's synchronisation event (bit b + 16).
#: UNCONFIRMED (FACTS.md: "the DMA-enable half of IE"), as the CPU's CPU_INT_MASK says.
DMA_IE_SHIFT = 16
#: a synchronisation interrupt the DMA takes is cleared in IF when the CPU does not also have it
#: enabled (IE bits 10-0).  TI's text is not at hand; chosen so that one event moves one word.
DMA_SYNC_CLEARS_IF = True
#: cycles of one DMA access when no timing model places it: internal 1; external read 1 + w,
#: write 2 + w (the primary bus cycles, emulator.timing EXT_READ_CYCLES / EXT_WRITE_CYCLES)


class Timer:
    """One C3x timer.  State: `gcr` (without TSTAT), `period`, and the counter as (c0 at t0)."""

    def __init__(self, n: int, chip: "OnChip"):
        self.n = n
        self.chip = chip
        self.reset()

    def reset(self):
        self.gcr = 0
        self.period = 0
        self.c0 = 0                  # counter value at cycle t0
        self.t0 = 0
        self.running = False         # counting (HLD = 1 after a GO or a hold release)
        self.phase = 0               # divide-by-two phase kept while held
        self.tstat = 0               # clock-mode level
        self.pulse_cycle = -1        # pulse mode: TSTAT is 1 during this one H1 cycle
        self.event = None
        self.stuck_high = False      # pulse mode with period 0: TSTAT set and remains set

    # -- time ---------------------------------------------------------------------------------
    @property
    def _now(self):
        return self.chip.cpu.sched.now

    def _counting(self) -> bool:
        # external clock (CLKSRC = 0) has no TCLK source on this model: the counter stands still
        return self.running and bool(self.gcr & T_CLKSRC)

    def counter(self) -> int:
        if not self._counting():
            return self.c0
        ticks = (self._now - self.t0) // TIMER_CYCLES_PER_COUNT
        return (self.c0 + max(ticks, 0)) & M32

    def _rebase(self):
        """Fold elapsed counts into c0/t0 (keeping the divide-by-two phase)."""
        if self._counting():
            now = self._now
            ticks = max((now - self.t0) // TIMER_CYCLES_PER_COUNT, 0)
            self.c0 = (self.c0 + ticks) & M32
            self.t0 += ticks * TIMER_CYCLES_PER_COUNT

    def _schedule(self):
        sched = self.chip.cpu.sched
        sched.cancel(self.event)
        self.event = None
        if not self._counting():
            return
        c, p = self.c0, self.period
        if p == 0:
            if c == 0:
                # SPRU031 12.1.4: period = counter = 0 - pulse mode: TSTAT set and remains set;
                # clock mode: a clock of period 2/f(H1) (a rising edge every 2 H1 cycles)
                if self.gcr & T_CP:
                    self.event = sched.at(self.t0 + 1 if self.t0 + 1 > sched.now else sched.now + 1,
                                          self._zero_clock)
                elif not self.stuck_high:
                    self.stuck_high = True
                    self._edge()
                return
            ticks = (1 << 32) - c                       # rolls over to 0, then as above
        elif c < p:
            ticks = p - c
        else:
            ticks = (1 << 32) - c + p                   # 12.1.4: counts to 0xFFFFFFFF, rolls over
        self.event = sched.at(self.t0 + ticks * TIMER_CYCLES_PER_COUNT, self._match)

    def _match(self):
        """The counter has incremented to the period: it resets to 0 and TSTAT signals."""
        self.event = None
        self.c0 = 0
        self.t0 = self._now
        if self.period == 0:
            self._schedule()
            return
        if self.gcr & T_CP:                               # clock mode: 50 % duty, toggle
            self.tstat ^= 1
            if self.tstat:
                self._edge()
        else:                                             # pulse mode: one H1 cycle high
            self.pulse_cycle = self._now
            self._edge()
        self._schedule()

    def _zero_clock(self):
        self.event = None
        self.tstat ^= 1
        if self.tstat:
            self._edge()
        if self._counting() and self.period == 0 and self.c0 == 0:
            self.event = self.chip.cpu.sched.after(1, self._zero_clock)

    def _edge(self):
        # SPRU031 12.1.2 TSTAT: "This flag sets a CPU interrupt on a transition from 0 to 1"
        self.chip.cpu.request_interrupt(TINT_BITS[self.n])

    def tstat_now(self) -> int:
        if self.gcr & T_CP or (self.period == 0 and self.c0 == 0 and self._counting()):
            return self.tstat if self.gcr & T_CP else int(self.stuck_high)
        return 1 if self.pulse_cycle == self._now else 0

    # -- registers ------------------------------------------------------------------------------
    def read(self, off: int) -> int:
        if off == TIMER_GCR:
            v = self.gcr & ~T_GO
            if self.tstat_now():
                v |= T_TSTAT
            return v
        if off == TIMER_COUNTER:
            return self.counter()
        if off == TIMER_PERIOD:
            return self.period
        return 0

    def write(self, off: int, value: int) -> None:
        value &= M32
        if off == TIMER_GCR:
            self._rebase()
            old = self.gcr
            new = value & T_WRITABLE
            now = self._now
            if not new & T_HLD:
                # HLD = 0: counter and divide-by-two held where they are (SPRU031 table 12-1)
                if self.running:
                    self.phase = (now - self.t0) % TIMER_CYCLES_PER_COUNT
                self.running = False
            elif new & T_GO:
                # GO = 1 with HLD = 1: reset the counter and start (GO self-clears)
                self.c0 = 0
                self.t0 = now + TIMER_FIRST_COUNT - TIMER_CYCLES_PER_COUNT
                self.running = True
                self.stuck_high = False
            elif not self.running and old & T_HLD == 0:
                # hold released: continue where it left off
                self.t0 = now - self.phase
                self.running = True
            self.gcr = new & ~T_GO
            if not self.gcr & T_CP:
                self.tstat = 0
            self._schedule()
        elif off == TIMER_COUNTER:
            self._rebase()
            self.c0 = value
            self.stuck_high = False
            self._schedule()
        elif off == TIMER_PERIOD:
            self._rebase()
            self.period = value
            self._schedule()


class Dma:
    """The C31's one DMA channel.  A transfer is a read of the source then a write of the
    destination; each runs as one scheduler event, so the CPU keeps executing (cycle stealing is
    the timing model's: the DMA's accesses take slots on the buses the CPU contends for)."""

    def __init__(self, chip: "OnChip"):
        self.chip = chip
        self.reset()

    def reset(self):
        self.control = 0
        self.source = 0
        self.dest = 0
        self.count = 0
        self.event = None
        self.held_data = None         # word read, not yet written (held mid-transfer)
        self.waiting = 0              # SYNC_SRC / SYNC_DST: waiting for an interrupt
        self.granted = 0              # synchronisation events received while waiting
        self.transfers = 0
        #: TC = 1 and the counter is 0: the DMA stands still with START left at 11 (SPRU031
        #: table 12-6, p. 12-54: "the START bits remain in 11"; it starts when START is 11 and the
        #: transfer counter is set to a value other than 0, or TC is set to 0)
        self.tc_stopped = False

    # -- registers ------------------------------------------------------------------------
    def read_control(self) -> int:
        if self.running:
            stat = STAT_BUSY
        else:
            stat = STAT_HELD_MID if self.held_data is not None else STAT_HELD
        return (self.control & DMA_WRITABLE) | stat << DMA_STAT_SHIFT

    @property
    def running(self) -> bool:
        return self.control & DMA_START_MASK == DMA_RUN and not self.tc_stopped

    def write_control(self, value: int) -> None:
        was = self.running
        self.control = value & DMA_WRITABLE
        start = self.control & DMA_START_MASK
        if start == DMA_ABORT:
            # SPRU031 table 12-6: 00 - the DMA is reset; a word read but not written is lost
            self.held_data = None
            self.tc_stopped = False
            self._cancel()
        elif start == DMA_RUN:
            # table 12-6: START 11 starts the DMA when the counter is not 0 or TC is 0
            self.tc_stopped = bool(self.control & DMA_TC) and self.count == 0
            if not was and not self.tc_stopped:
                self._schedule(self._now + 1)
        # 01 / 10: the next step sees the START field and holds at its boundary

    def write_count(self, value: int) -> None:
        """Transfer counter written: with START = 11 a non-zero count starts a DMA that TC
        stopped (SPRU031 table 12-6, p. 12-54)."""
        self.count = value & M32
        if self.tc_stopped and self.count:
            self.tc_stopped = False
            self._schedule(self._now + 1)

    # -- running --------------------------------------------------------------------------
    @property
    def _now(self) -> int:
        return self.chip.cpu.sched.now

    def _cancel(self):
        self.chip.cpu.sched.cancel(self.event)
        self.event = None
        self.waiting = 0

    def _schedule(self, cycle: int):
        self.chip.cpu.sched.cancel(self.event)
        self.event = self.chip.cpu.sched.at(cycle, self._step)

    def _sync_mode(self) -> int:
        return (self.control >> DMA_SYNC_SHIFT) & 3

    def interrupt_seen(self, bit: int) -> bool:
        """The CPU's interrupt `bit` was flagged; returns True if the DMA took it as its
        synchronisation event (then, with DMA_SYNC_CLEARS_IF, it is not left for the CPU)."""
        if not self.waiting or not self.running:
            return False
        cpu = self.chip.cpu
        if not cpu.r[REG_IE] >> (DMA_IE_SHIFT + bit) & 1:
            return False
        self.granted |= self.waiting
        self.waiting = 0
        self._schedule(self._now + 1)
        return DMA_SYNC_CLEARS_IF and not cpu.r[REG_IE] >> bit & 1

    def _granted(self, which: int) -> bool:
        """Synchronisation: True if the event for `which` (SYNC_SRC / SYNC_DST) has come (an
        interrupt seen while waiting, or one already flagged and DMA-enabled); else wait."""
        if self.granted & which:
            self.granted &= ~which
            return True
        cpu = self.chip.cpu
        pend = cpu.r[REG_IF] & (cpu.r[REG_IE] >> DMA_IE_SHIFT) & 0x7FF
        if pend:
            bit = (pend & -pend).bit_length() - 1
            if DMA_SYNC_CLEARS_IF and not cpu.r[REG_IE] >> bit & 1:
                cpu.r[REG_IF] &= ~(1 << bit)
            return True
        self.waiting = which
        return False

    def _step(self):
        self.event = None
        if not self.running:
            return
        now = self._now
        c = self.control
        sync = self._sync_mode()
        if self.held_data is None:
            if sync & SYNC_SRC and not self._granted(SYNC_SRC):
                return
            a = self.source & 0xFFFFFF
            self.held_data = self.chip.cpu.bus.read(a)
            now = self.chip.dma_access(a, "r", now)
            self.source = _modify(self.source, c & DMA_INCSRC, c & DMA_DECSRC)
            if c & DMA_START_MASK == DMA_HOLD_RW:
                return                                # held mid-transfer (STAT 01)
        if sync & SYNC_DST and not self._granted(SYNC_DST):
            return
        a = self.dest & 0xFFFFFF
        self.chip.cpu.bus.write(a, self.held_data)
        t = self.chip.dma_access(a, "w", now)
        self.held_data = None
        self.dest = _modify(self.dest, c & DMA_INCDST, c & DMA_DECDST)
        self.count = (self.count - 1) & M32
        self.transfers += 1
        if self.count == 0:
            if c & DMA_TCINT:
                # SPRU031 12.3: TCINT = 1 - the DMA interrupt is set when the counter reaches 0
                # (at the end of the write that made it 0)
                sched = self.chip.cpu.sched
                sched.at(t, self.chip.cpu.request_interrupt, DINT_BIT)
            if c & DMA_TC:
                # TC = 1: the block ends when the counter reaches 0; START stays 11 (SPRU031
                # table 12-6, p. 12-54), STAT reads 00 (held between transfers)
                self.tc_stopped = True
                return
        if c & DMA_START_MASK != DMA_RUN:
            return                                    # 01 / 10: held between transfers
        self._schedule(t)


def _modify(a: int, inc: int, dec: int) -> int:
    """SPRU031 12.3.1: INCxxx / DECxxx; both or neither leave the address unchanged."""
    if inc and not dec:
        return (a + 1) & M32
    if dec and not inc:
        return (a - 1) & M32
    return a


class OnChip:
    """The peripheral-bus device (0x808000-0x8097FF)."""

    def __init__(self, cpu):
        self.cpu = cpu
        self.timers = (Timer(0, self), Timer(1, self))
        self.dma = Dma(self)
        self.reset()

    def reset(self):
        for t in self.timers:
            self.cpu.sched.cancel(t.event)
            t.reset()
        self.bus_control = BUS_CONTROL_RESET
        self.cpu.sched.cancel(self.dma.event)
        self.dma.reset()
        self.serial = {a: 0 for a in SERIAL_REGS}
        self.serial_reported = False

    def dma_access(self, address: int, kind: str, cycle: int) -> int:
        """Place one DMA access starting at `cycle`; returns the cycle after it.  With a timing
        model it takes slots on the model's resources (after the CPU's, which were placed first:
        the CPU has priority, see emulator.timing rule dma.steal); without one it takes the
        fixed bus cycles."""
        cpu = self.cpu
        model = cpu.timing
        if model is not None:
            return model.dma_access(address, kind, cycle, cpu._tinfo(address))
        r = cpu.bus.region_at(address)
        if r is None or not r.external:
            return cycle + 1
        return cycle + (1 if kind == "r" else 2) + r.wait_states

    # timing-model view of the primary bus control register
    @property
    def sww(self) -> int:
        return (self.bus_control >> SWW_SHIFT) & SWW_MASK

    @property
    def wtcnt(self) -> int:
        return (self.bus_control >> WTCNT_SHIFT) & WTCNT_MASK

    def _timer(self, a):
        for t, base in zip(self.timers, TIMER_BASES):
            if base <= a < base + 0x10:
                return t, a - base
        return None, 0

    def peek(self, a: int) -> int:
        return self.read(a)

    def read(self, a: int) -> int:
        t, off = self._timer(a)
        if t is not None:
            return t.read(off)
        if a == BUS_CONTROL:
            return self.bus_control
        if a == DMA_CONTROL:
            return self.dma.read_control()
        if a == DMA_SOURCE:
            return self.dma.source
        if a == DMA_DEST:
            return self.dma.dest
        if a == DMA_COUNT:
            return self.dma.count
        if a in self.serial:
            return self.serial[a]
        return 0                      # reserved peripheral-bus addresses read 0

    def write(self, a: int, value: int) -> None:
        t, off = self._timer(a)
        if t is not None:
            t.write(off, value)
        elif a == BUS_CONTROL:
            self.bus_control = (self.bus_control & ~BUS_CONTROL_WRITABLE) | \
                (value & BUS_CONTROL_WRITABLE)
            if self.cpu.timing is not None:
                self.cpu.timing.bus_control_written(self.bus_control)
        elif a == DMA_CONTROL:
            self.dma.write_control(value)
        elif a == DMA_SOURCE:
            self.dma.source = value & M32
        elif a == DMA_DEST:
            self.dma.dest = value & M32
        elif a == DMA_COUNT:
            self.dma.write_count(value)
        elif a in self.serial:
            self.serial[a] = value & M32
            enabled = (a == SERIAL_GLOBAL and value & (S_XRESET | S_RRESET)) or a == SERIAL_TX
            if enabled and not self.serial_reported:
                self.serial_reported = True
                self.cpu.violation("serial port 0 enabled: not connected on this board")


def attach(cpu) -> OnChip:
    """Map the C31's internal RAM blocks and peripheral bus on cpu.bus; returns the device."""
    chip = OnChip(cpu)
    bus = cpu.bus
    bus.map(PERIPH_START, PERIPH_END, chip, "peripheral bus", external=False)
    bus.map(RAM0_START, RAM0_END, None, "internal RAM0", external=False)
    bus.map(RAM1_START, RAM1_END, None, "internal RAM1", external=False)
    return chip
