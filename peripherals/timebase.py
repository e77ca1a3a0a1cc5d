"""The devices' integer time base: emulated time in ticks of 1/T second.

The scheduler counts CPU (H1) cycles; the serial side needs finer time (bit cells of the BAUD
oscillator, the host's 16x clock, the 8251A's CLK), and all of it must be exact, so that a sample on
a bit-cell edge is decided the same way every run, in Python now and in a C port later.  So the
devices keep time in integer ticks, T ticks a second, with T chosen when the board is built such
that every duration the devices use is a whole number of ticks:

    duration                                                  T must be a multiple of
    CPU cycle H1 = 2 / CLKIN (SPRU031: one H1 cycle = 2 CLKIN)   CLKIN             (2T/CLKIN whole)
    BAUD port: TxC/RxC period N / osc, a bit cell factor x that,
      half an x16/x64 cell, 1.5 stop bits at x1 (N / (2 osc))    2 osc
    8251A write recovery n tCY = n / clk_hz                      clk_hz
    host end: bit cell 1 / baud, its 16x clock 1 / (16 baud),
      half cells and 1.5 stop bits (8 and 24 clocks)             lcm(16 baud, 2 baud) = 16 baud

    T = lcm(CLKIN, 2 osc of every BAUD port, clk_hz of every 8251A, 16 baud of every host end)
    ticks_per_cycle = 2 T / CLKIN   (whole, because CLKIN divides T)

Each device module says which rates it needs (`timebase_rates()` in baud.py, usart8251.py,
serialline.py); `peripherals.devices.board_timebase(spec)` collects them for a board file.  Every
rate must be a whole number of Hz (TimeBaseError names the setting otherwise).

The paper's board (CLKIN 33 333 333 Hz, 2.4576 MHz oscillator and 8251A CLK, hosts at 9600 bd):
    T = lcm(33 333 333, 4 915 200, 2 457 600, 153 600) = 33 333 333 x 1 638 400
      = 54 613 332 787 200 ticks/s (5.46e13),  ticks_per_cycle = 3 276 800.
(33 333 333 = 3 x 11 111 111 and 4 915 200 = 2^16 x 3 x 5^2 share only the 3.)
The example 40 MHz board (1.8432 MHz oscillator and CLK, hosts at 19 200 and 4 800 bd):
    T = lcm(40 000 000, 3 686 400, 1 843 200, 307 200, 76 800) = 2^14 x 3^2 x 5^7
      = 11 520 000 000 ticks/s,  ticks_per_cycle = 576.

Bound: tick counts stay below MAX_TICKS = 2**62 so that a C port can hold them in int64 with room
for a sum of two.  At 5.46e13 ticks/s that is 84 442 s (23.5 h) of emulated time on the paper's
board (int64's own limit, 2**63, would be 1.95 days); `TimeBase.check()` raises TimeBaseError for anything later (Board.run asks it before a run).

Conversions (all exact integer arithmetic):
    the first cycle at or after tick t  = ceil(t / ticks_per_cycle)   (an event "ready after t")
    tick of cycle c                     = c x ticks_per_cycle
    seconds as a float                  = t / T, Python's int / int: correctly rounded, the same
                                          float as float(Fraction(t, T))
    exact seconds -> ticks              = ceil(seconds x T) (only where outside input is read,
                                          e.g. a feed file's times; see serialline)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Iterable

#: largest tick count the devices may reach (a C port holds ticks in int64)
MAX_TICKS = 1 << 62


class TimeBaseError(ValueError):
    """A rate that is not a whole number of Hz, a duration the time base cannot hold exactly, or a
    time beyond MAX_TICKS; the message names the setting."""


def whole_hz(value, setting: str) -> int:
    """`value` Hz as an int; TimeBaseError naming `setting` unless it is a positive whole number."""
    try:
        ok = value > 0 and value == int(value)
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise TimeBaseError(f"{setting} = {value!r} Hz: the devices' integer time base needs a "
                            f"whole, positive number of Hz")
    return int(value)


@dataclass(frozen=True)
class TimeBase:
    """T = `ticks_per_s`; build with `TimeBase.build()`.  Two time bases are equal when CLKIN and T
    are (the list of rates they were built from is for messages only)."""
    clkin_hz: int
    ticks_per_s: int
    ticks_per_cycle: int
    rates: tuple[tuple[str, int], ...] = field(default=(), compare=False)

    @classmethod
    def build(cls, clkin_hz, rates: Iterable[tuple[str, object]] = ()) -> "TimeBase":
        """T = lcm(CLKIN, every rate); `rates` are (setting name, Hz) pairs."""
        clkin = whole_hz(clkin_hz, "CLKIN (clkin_hz)")
        named = tuple((name, whole_hz(hz, name)) for name, hz in rates)
        t = math.lcm(clkin, *(hz for _, hz in named))
        return cls(clkin, t, 2 * t // clkin, (("CLKIN", clkin),) + named)

    # -- durations -----------------------------------------------------------------------------
    def per(self, hz, setting: str) -> int:
        """Ticks in one period of `hz` (T / hz); TimeBaseError when that is not whole, i.e. the
        rate was not among those T was built from."""
        rate = whole_hz(hz, setting)
        if self.ticks_per_s % rate:
            built = sorted({hz for _, hz in self.rates[1:]}, reverse=True)
            raise TimeBaseError(
                f"{setting} = {rate} Hz: its period is not a whole number of ticks of this time "
                f"base (T = {self.ticks_per_s} ticks/s = lcm of CLKIN {self.clkin_hz} Hz"
                f"{''.join(f', {hz}' for hz in built)} Hz); the board must be built with this "
                f"rate")
        return self.ticks_per_s // rate

    # -- cycles <-> ticks ----------------------------------------------------------------------
    def cycle_at_or_after(self, ticks: int) -> int:
        """The first CPU cycle at or after tick `ticks` (ceil)."""
        return -(-ticks // self.ticks_per_cycle)

    def cycle_at_or_before(self, ticks: int) -> int:
        """The last CPU cycle at or before tick `ticks` (floor)."""
        return ticks // self.ticks_per_cycle

    def ticks_of_cycle(self, cycle: int) -> int:
        return cycle * self.ticks_per_cycle

    # -- seconds -------------------------------------------------------------------------------
    def seconds(self, ticks: int) -> float:
        """Ticks as float seconds, correctly rounded (== float(Fraction(ticks, T)))."""
        return ticks / self.ticks_per_s

    def exact_seconds(self, ticks: int) -> Fraction:
        """Ticks as exact seconds (for reports and tests, not the run path)."""
        return Fraction(ticks, self.ticks_per_s)

    def ticks_at_or_after(self, seconds) -> int:
        """ceil(seconds x T) for an exact number of seconds (int, float, Fraction or a decimal
        string, read exactly): where outside input in seconds meets the tick grid."""
        if type(seconds) is not Fraction:      # (a Fraction, the compass's times: as integers)
            seconds = Fraction(seconds)
        return -(-seconds.numerator * self.ticks_per_s // seconds.denominator)

    # -- range ---------------------------------------------------------------------------------
    @property
    def max_seconds(self) -> float:
        """Emulated seconds that fit below MAX_TICKS."""
        return MAX_TICKS / self.ticks_per_s

    def check(self, ticks: int, what: str) -> int:
        """`ticks`, or TimeBaseError when it reaches MAX_TICKS (what: e.g. 'a run of 5 s')."""
        if ticks >= MAX_TICKS:
            raise TimeBaseError(
                f"{what} reaches {ticks} ticks of the devices' time base ({self.ticks_per_s} "
                f"ticks/s), beyond 2**62 (int64 in a C port): at most {self.max_seconds:.0f} s "
                f"of emulated time on this board")
        return ticks


# ---------------------------------------------------------------------------------------------
# the scheduler's time base
# ---------------------------------------------------------------------------------------------
def clkin_of(sched) -> float:
    """CLKIN of a scheduler counting H1 = CLKIN / 2 cycles."""
    return 2 * sched.clock_hz


def timebase_of(sched) -> TimeBase:
    """The time base the devices on `sched` share (attribute `sched.timebase`).  A board sets it
    before building its devices (peripherals.devices.build_devices).  On a scheduler without
    one, devices built by hand (tests) get `sched.default_timebase(CLKIN)`, once, where the
    scheduler has that: peripherals.context.TestContext's gives the device configurations'
    default rates (peripherals.devices.default_timebase; this module, below every device,
    imports none of them)."""
    tb = getattr(sched, "timebase", None)
    if tb is None:
        default = getattr(sched, "default_timebase", None)
        if default is None:
            raise TimeBaseError("the devices' scheduler has no time base: build them with "
                                "peripherals.devices.build_devices, or on a "
                                "peripherals.context.TestContext")
        tb = default(clkin_of(sched))
        sched.timebase = tb
    return tb


def install(sched, tb: TimeBase) -> TimeBase:
    """Give `sched` the time base `tb` (before any device is built on it)."""
    if tb.clkin_hz != clkin_of(sched):
        raise TimeBaseError(f"time base for CLKIN {tb.clkin_hz} Hz on a scheduler counting "
                            f"H1 = {sched.clock_hz} Hz (CLKIN {clkin_of(sched)} Hz)")
    old = getattr(sched, "timebase", None)
    if old is not None and old != tb:
        raise TimeBaseError(f"this scheduler's devices already run on T = {old.ticks_per_s} "
                            f"ticks/s; a second time base (T = {tb.ticks_per_s}) would disagree")
    sched.timebase = tb
    return tb
