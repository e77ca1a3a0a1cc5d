"""Asynchronous serial lines at bit level, a generic oversampling receiver, and the host ends.

A `SerialLine` is one wire (TxD of one end, RxD of the other).  Its level is a step function of
emulated time: mark (1, idle) unless a transmitter has planned a character on it.  Transmitters plan a
whole character (its bit cells) when they start it, always at or after the present moment, so the
past of a line never changes and a receiver can sample it afterwards.  Time on a line is exact:
integer ticks of the board's time base (peripherals/timebase.py: every bit cell, sampling-clock
period and CPU cycle is a whole number of ticks), so a sample that falls on a bit-cell edge is
decided the same way every run.  The devices use the `*_at` methods, in ticks; the methods without
`_at` (level, find, drive, release, set_break) take seconds on a line that has a time base (any
exact number; a step asked for between two ticks is put on the next tick, which no receiver can
tell apart, as every receiver samples on whole ticks) and plain numbers on a line without one.

`AsyncReceiver` samples a line the way a UART receiver with an x1/x16/x64 sampling clock does: it
notices the start bit on the first clock edge that sees the line low, (x16/x64) checks it again half a
bit later, then takes one sample per bit cell in the middle of each cell of ITS OWN clock.  Both the
8251A model and the host end use it, each with its own clock, so a baud or format mismatch produces the
garbage and framing errors a real receiver would see.

The host end (`HostEnd`) stands for the PC or the inclinometer at the far end of a line pair: it decodes
what the 8251A transmits at the host's own `LineSettings`, and serialises a list of timestamped bytes
at those settings onto the 8251A's receive line.

Lazy host decoding (HOST_DECODES_LAZILY): what the host decodes affects nothing the CPU sees, so the
host's receiver puts its sampling events (start check, stop sample, end of a break) on a queue of
its own instead of the board's scheduler, and runs that queue up to the board's present cycle when
someone looks (`HostEnd.received`, `close()`) and just before its line changes.  The queue runs the
same receiver code at the same cycles as the scheduler would, and the line's waveform it reads is
the one the eager receiver would have read: a device changes a line at sched.now = c only after
every event due at or before c has fired (the CPU runs an instruction at cycle c only when no event
at or before c is pending, emulator/cpu.py's run loop; tests call devices between run_due calls),
and the lazy queue is run up to and including c before the change.  So values, errors, times and
order are identical; tests/peripherals/test_timebase.py compares the two ways.

Cost per character: integer arithmetic, one planned waveform, the 8251A's two scheduler events
(transfer, stop bit end) when it transmits, the receiver's two when it receives; the host end's
decoding adds no scheduler event, and a character planned whole at the host's own cell and
format it decodes in closed form, without sampling (HOST_CLOSED_FORM, HostEnd._closed_form).
"""
from __future__ import annotations

import re
from bisect import bisect_left, bisect_right
from collections import deque
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Callable, Iterable, NamedTuple

from emulator.sched import Scheduler

from .timebase import MAX_TICKS, timebase_of, whole_hz

MARK = 1    # idle level, stop bits, logic 1 data
SPACE = 0   # start bit, logic 0 data, break

PARITIES = ("none", "odd", "even")
STOP_BITS = (1, 1.5, 2)

#: oversampling factor of the host's receiver (a PC UART of the 8250/16550 family samples at 16x)
HOST_OVERSAMPLING = 16
#: the host end's receiver decodes on demand (module docstring); False: scheduler events per
#: character, as the 8251A's receiver does (results are the same either way)
HOST_DECODES_LAZILY = True
#: the lazy host end decodes a character the line planned whole (SerialLine.drive_frame_at) at
#: its own cell and format in closed form: its samples fall in the middle of its cells, so they
#: read the planned levels, and the character is the host's once its stop-bit sample has
#: passed; anything else (another cell or format, a break, a cut, cells planned one by one)
#: goes back to the sampling receiver where it stands (HostEnd._closed_form).  Not a hardware
#: fact: the same characters with less work (off: the receiver samples each one;
#: tests/peripherals/test_timebase.py compares the lazy and eager host ends)
HOST_CLOSED_FORM = True
#: a line keeps at most this many steps before it forgets those its reader has passed
LINE_HISTORY_STEPS = 1024
#: a receive feed file is at most this many bytes (our choice: a `time_s byte` line is about 16
#: bytes, so 16 MiB is about a million bytes of host traffic, over 15 minutes of continuous
#: 9600-baud data, while the parsed list (about 200 bytes an item) stays under 1 GiB even for the
#: shortest lines; a larger file, or an endless one such as a FIFO or /dev/zero, is refused)
MAX_FEED_BYTES = 16 << 20
#: a feed time's decimal exponent is within +-this (our choice: far beyond any tick or run
#: length; Fraction("1e999999999") would otherwise build a billion-digit integer)
MAX_FEED_TIME_EXPONENT = 1000


class SerialFeedError(ValueError):
    """A receive feed (list or file of timestamped bytes) is malformed; the message names the place."""


@dataclass(frozen=True)
class LineSettings:
    """Line format of one end: baud rate, data bits (5-8), parity, stop bits (1, 1.5 or 2)."""
    baud: float
    data_bits: int = 8
    parity: str = "none"
    stop_bits: float = 1

    def __post_init__(self):
        if not (self.baud > 0):
            raise ValueError(f"baud must be > 0, not {self.baud!r}")
        if self.data_bits not in (5, 6, 7, 8):
            raise ValueError(f"data_bits must be 5..8, not {self.data_bits!r}")
        if self.parity not in PARITIES:
            raise ValueError(f"parity must be one of {PARITIES}, not {self.parity!r}")
        if self.stop_bits not in STOP_BITS:
            raise ValueError(f"stop_bits must be 1, 1.5 or 2, not {self.stop_bits!r}")

    @property
    def cells(self) -> Fraction:
        """Frame length in bit cells: start + data + parity + stop."""
        return 1 + self.data_bits + (self.parity != "none") + Fraction(self.stop_bits)


def timebase_rates(name: str, settings: LineSettings) -> list[tuple[str, int]]:
    """The rates a host end at `settings` needs in the time base: its x16 sampling clock (whose
    period times 8 and 24 are the half cell and 1.5 stop bits) and, for the record, the half cell."""
    baud = whole_hz(settings.baud, f"{name} host baud")
    return [(f"{name} host baud x {HOST_OVERSAMPLING} (sampling clock)", HOST_OVERSAMPLING * baud),
            (f"{name} host baud x 2 (half a bit cell)", 2 * baud)]


def parity_bit(value: int, data_bits: int, parity: str) -> int:
    """The parity bit that makes the count of ones (data + parity) even or odd."""
    ones = bin(value & ((1 << data_bits) - 1)).count("1")
    return ones & 1 if parity == "even" else 1 - (ones & 1)


def stop_length(cell, stop_bits: float):
    """Length of the stop bits: 1, 1.5 or 2 cells (a cell in ticks: 1.5 cells must be whole)."""
    if stop_bits == 1:
        return cell
    if stop_bits == 2:
        return 2 * cell
    if isinstance(cell, int):
        if cell % 2:
            raise ValueError(f"1.5 stop bits of a {cell}-tick cell is not a whole number of ticks")
        return cell // 2 * 3
    return cell * Fraction(stop_bits)


def frame_cells(value: int, data_bits: int, parity: str, stop_bits: float,
                cell) -> list[tuple[int, object]]:
    """The (level, duration) cells of one character: start bit, data LSB first, parity, stop."""
    cells = [(SPACE, cell)]
    cells += [((value >> i) & 1, cell) for i in range(data_bits)]
    if parity != "none":
        cells.append((parity_bit(value, data_bits, parity), cell))
    cells.append((MARK, stop_length(cell, stop_bits)))
    return cells


_SHAPES: dict[tuple[int, int, str], tuple[int, tuple[tuple[int, int], ...]]] = {}


def frame_shape(value: int, data_bits: int, parity: str) -> tuple[int, tuple[tuple[int, int], ...]]:
    """One character as (n, changes): n cells before the stop bits (start + data + parity), and
    its level changes as (cell number, level) pairs: (0, SPACE) for the start bit, then each cell
    whose level differs from the one before, the stop bits' MARK (cell n) included.  Levels
    alternate.  Cached (at most 256 values x 4 lengths x 3 parities)."""
    key = (value, data_bits, parity)
    shape = _SHAPES.get(key)
    if shape is None:
        levels = [lv for lv, _ in frame_cells(value, data_bits, parity, 1, 1)]
        changes = [(0, SPACE)]
        for k in range(1, len(levels)):
            if levels[k] != changes[-1][1]:
                changes.append((k, levels[k]))
        shape = _SHAPES[key] = (len(levels) - 1, tuple(changes))
    return shape


#: a received character's data levels (LSB first) -> its value (at most 2**8 of each length)
_DATA_VALUES: dict[tuple, int] = {}


def _levels_char(levels, data_bits: int, parity: str) -> tuple[int, bool]:
    """(value, parity error) of a character read as `levels`: one level a cell, start bit
    first, then the data (LSB first), the parity bit, the stop bit."""
    data = tuple(levels[1:1 + data_bits])
    value = _DATA_VALUES.get(data)
    if value is None:
        value = 0
        for i, level in enumerate(data):
            value |= level << i             # (the first data bit is the LSB; MARK is a 1)
        _DATA_VALUES[data] = value
    pe = parity != "none" and levels[1 + data_bits] != parity_bit(value, data_bits, parity)
    return value, pe


def _step(ts: list, vs: list, t, level) -> None:
    """Append a step to a step function whose last step is at or before t."""
    if ts and ts[-1] == t:
        ts.pop()
        vs.pop()
    if not vs or vs[-1] != level:
        ts.append(t)
        vs.append(level)


def _at(ts: list, vs: list, t):
    return vs[max(bisect_right(ts, t) - 1, 0)]


class SerialLine:
    """One wire: a data waveform (planned by the transmitter) and a break override (SBRK).
    Steps are kept alternating (no two equal levels in a row), in both waveforms."""

    def __init__(self, name: str = "line", timebase=None):
        self.name = name
        #: the time base of the `*_at` methods' ticks (None: the methods without _at take the same
        #: plain numbers)
        self.timebase = timebase
        self._t: list = [0]
        self._v: list[int] = [MARK]
        self._bt: list = [0]
        self._bv: list[bool] = [False]
        #: called (no arguments) after every change of the planned waveform
        self.listeners: list[Callable[[], None]] = []
        #: called (no arguments) just before every change (a lazy reader catches up first)
        self.before_change: list[Callable[[], None]] = []
        #: earliest time a reader may still sample (its receiver sets it); None = nobody reads
        self.horizon = None
        #: the characters planned whole since (t0, end, shape, cell, stop), for a reader that
        #: decodes them in closed form (HostEnd's lazy receiver: HOST_CLOSED_FORM), kept while
        #: their steps are on the line as planned; None: not kept (or no longer: a break, or
        #: cells planned one by one)
        self.frames: deque | None = None

    # -- reading (ticks) --------------------------------------------------------------------
    def level_at(self, t) -> int:
        bv = self._bv
        if (bv[0] if len(bv) == 1 else _at(self._bt, bv, t)):
            return SPACE
        return self._v[max(bisect_right(self._t, t) - 1, 0)]

    def levels_at(self, times: list) -> list[int]:
        """level_at of each time (ascending), in one pass when no break is planned."""
        bv = self._bv
        if len(bv) == 1 and not bv[0] and self._t[0] <= times[0]:
            ts, vs = self._t, self._v
            return [vs[bisect_right(ts, s) - 1] for s in times]
        return [self.level_at(s) for s in times]

    def find_at(self, t_from, want: int):
        """Earliest time >= t_from at which the line is at `want`, or None if it never is (as planned
        now: after its last step a line stays where it is)."""
        bt, bv = self._bt, self._bv
        j = bisect_right(bt, t_from)
        if j == len(bt):                           # the break stays as it is from t_from on
            if bv[j - 1] if j else bv[0]:
                return t_from if want == SPACE else None
            ts, vs = self._t, self._v
            i = bisect_right(ts, t_from)
            if (vs[i - 1] if i else vs[0]) == want:
                return t_from
            return ts[i] if i < len(ts) else None    # steps alternate: the next one is `want`
        points = [t_from]
        points += self._t[bisect_right(self._t, t_from):]
        points += bt[j:]
        for t in sorted(points):
            if self.level_at(t) == want:
                return t
        return None

    # -- planning (transmitters; ticks) -----------------------------------------------------
    def drive_at(self, t0, cells: Iterable[tuple[int, object]]):
        """From t0 on the line shows `cells` one after another, then mark; anything planned from t0
        on is replaced.  Returns the end time of the last cell."""
        cells = list(cells)
        self.appending = False
        for hook in self.before_change:
            hook()
        frames = self.frames
        if frames is not None:
            if cells:
                self.frames = None          # (not characters this line knows the shape of)
            else:
                while frames and frames[-1][1] > t0:
                    frames.pop()            # cut short from t0 on (a transmitter reset)
        ts, vs = self._t, self._v
        i = bisect_left(ts, t0)
        del ts[i:], vs[i:]
        t = t0
        for level, duration in cells:
            _step(ts, vs, t, level)
            t += duration
        _step(ts, vs, t, MARK)
        self._planned(t0)
        return t

    def drive_frame_at(self, t0: int, shape: tuple, cell: int, stop: int) -> int:
        """drive_at(t0, the character whose frame_shape() is `shape`, cells of `cell` ticks, stop
        bits of `stop` ticks), without building its cell list.  Returns the end of the stop bits."""
        # (a character after everything planned adds to the line: a lazy reader may stay as
        # it is, HostEnd._before_change)
        self.appending = not self._t or t0 > self._t[-1]
        for hook in self.before_change:
            hook()
        ts, vs = self._t, self._v
        i = bisect_left(ts, t0)
        del ts[i:], vs[i:]
        n, changes = shape
        end = t0 + n * cell + stop
        frames = self.frames
        if frames is not None:
            while frames and frames[-1][1] > t0:
                frames.pop()                # replaced from t0 on
            if vs and vs[-1] == SPACE or self.probing:
                # (its start bit joins the space before it; a waveform recorder takes the
                # steps, and the line no longer forgets the characters with them)
                self.frames = None
            else:
                frames.append((t0, end, shape, cell, stop))
        if not vs or vs[-1] != SPACE:               # the start bit (changes[0])
            ts.append(t0)
            vs.append(SPACE)
        for k, level in changes[1:]:
            ts.append(t0 + k * cell)
            vs.append(level)
        self._planned(t0)
        return end

    def release_at(self, t) -> None:
        """Mark from t on (a transmitter reset mid-character cuts it short here)."""
        self.drive_at(t, ())

    def set_break_at(self, t, on: bool) -> None:
        """Force the line to space from t on (on=True) or stop forcing it (on=False)."""
        self.appending = False
        for hook in self.before_change:
            hook()
        bt, bv = self._bt, self._bv
        i = bisect_left(bt, t)
        del bt[i:], bv[i:]
        _step(bt, bv, t, bool(on))
        if len(bt) > 1:
            self.frames = None              # (a break overrides the characters)
        self._changed()

    def prune(self, t) -> None:
        """Forget steps that ended before t (nobody will look before t again); not while a
        waveform recorder takes the history itself (take)."""
        if self.probing:
            return
        ts = self._t
        i = bisect_right(ts, t) - 1
        if i > 0:
            del ts[:i], self._v[:i]
        frames = self.frames
        while frames and frames[0][1] <= t:
            frames.popleft()
        bt = self._bt
        if len(bt) > 1:                         # (one step: nothing before it to forget)
            i = bisect_right(bt, t) - 1
            if i > 0:
                del bt[:i], self._bv[:i]

    #: a waveform recorder (frontend/vcd.py) takes the history: no pruning meanwhile
    probing = False
    #: while the before_change hooks run: whether the change comes after everything planned
    #: (a whole character, drive_frame_at), so that nothing planned before changes
    appending = False

    def take(self, until: int, horizon: bool = True) -> tuple[list, list, int]:
        """The data waveform's steps at or before tick `until` (or the receiver's horizon, where
        it hunts for the next start bit, if earlier: it needs the steps from there on), handed
        over and forgotten but the last (the level from then on); and the tick used.  The
        break override is not used by this board.  Lazy host ends catch up first (the caller);
        horizon=False: at a run's end, everything up to `until`."""
        if horizon and self.horizon is not None and self.horizon < until:
            until = self.horizon
        i = bisect_right(self._t, until)
        ts, vs = self._t[:i], self._v[:i]
        if i > 1:
            del self._t[:i - 1], self._v[:i - 1]
        return ts, vs, until

    def _planned(self, t0) -> None:
        if len(self._t) > LINE_HISTORY_STEPS:       # bound the history on long runs
            self.prune(self.horizon if self.horizon is not None else t0)
        self._changed()

    def _changed(self) -> None:
        for listener in tuple(self.listeners):
            listener()

    # -- the same in seconds (lines with a time base) ---------------------------------------
    def _in(self, t):
        tb = self.timebase
        return t if tb is None else tb.ticks_at_or_after(t)

    def _out(self, t):
        tb = self.timebase
        return t if tb is None or t is None else tb.exact_seconds(t)

    def level(self, t) -> int:
        return self.level_at(self._in(t))

    def find(self, t_from, want: int):
        return self._out(self.find_at(self._in(t_from), want))

    def drive(self, t0, cells: Iterable[tuple[int, object]]):
        tb = self.timebase
        if tb is None:
            return self.drive_at(t0, cells)
        t = Fraction(t0)
        start = prev = tb.ticks_at_or_after(t)
        ticks = []
        for level, duration in cells:
            t += Fraction(duration)
            edge = tb.ticks_at_or_after(t)
            ticks.append((level, edge - prev))
            prev = edge
        return tb.exact_seconds(self.drive_at(start, ticks))

    def release(self, t) -> None:
        self.release_at(self._in(t))

    def set_break(self, t, on: bool) -> None:
        self.set_break_at(self._in(t), on)


class ReceivedChar(NamedTuple):
    """One character a receiver sampled (a named tuple: one is made per character)."""
    value: int
    parity_error: bool
    framing_error: bool
    stop_sample: int           # tick of the stop-bit sample
    all_space: bool            # every sample of the frame was space (a break in progress)


class AsyncReceiver:
    """Samples a SerialLine with its own clock (period, phase origin, x1/x16/x64 factor).  Its
    sampling events go to `queue` (default: the scheduler; the host end's lazy queue otherwise)."""

    def __init__(self, sched, line: SerialLine, on_char: Callable[[ReceivedChar], None],
                 on_mark: Callable[[], None] | None = None, queue=None):
        self.sched = sched
        self.queue = sched if queue is None else queue
        self.line = line
        self.on_char = on_char
        self.on_mark = on_mark       # called when the line returns to mark after an all-space frame
        tb = timebase_of(sched)
        self._tpc = tb.ticks_per_cycle
        self.enabled = False
        self._period = tb.ticks_per_s          # a clock until configure() gives the real one
        self._origin = 0
        self._factor = 16
        self._data_bits = 8
        self._parity = "none"
        self._validate = True
        self._ev = None
        self._ev_mark = None
        self._waiting_from: int | None = None
        self._in_break = False
        self._break_from = 0
        self._samples: list[int] = []
        self._frame = (8, "none")
        line.listeners.append(self._line_changed)

    def configure(self, period: int, origin: int, factor: int, data_bits: int,
                  parity: str) -> None:
        """Clock period and phase (ticks), factor 1/16/64, frame format.  A character already
        being sampled keeps the timing it started with; the new settings apply from the next one."""
        self._period = int(period)
        self._origin = int(origin)
        self._factor = int(factor)
        self._data_bits = int(data_bits)
        self._parity = parity
        self._validate = factor > 1     # x1 has no half-bit start check (8251A data sheet)

    def enable(self, t: int) -> None:
        if self.enabled:
            return
        self.enabled = True
        self._hunt(t)

    def disable(self) -> None:
        self.enabled = False
        self.queue.cancel(self._ev)
        self.queue.cancel(self._ev_mark)
        self._ev = self._ev_mark = None
        self._waiting_from = None
        self._in_break = False
        self.line.horizon = None

    # -- internals --------------------------------------------------------------------------
    def _cycle(self, t: int) -> int:
        return -(-t // self._tpc)

    def _next_edge(self, t: int) -> int:
        o, p = self._origin, self._period
        return o + -(-(t - o) // p) * p

    def _line_changed(self) -> None:
        if self.enabled and self._waiting_from is not None:
            self._hunt(self._waiting_from)
        if self.enabled and self._in_break and self._ev_mark is None:
            self._watch_mark(self._break_from)

    def _watch_mark(self, t_from: int) -> None:
        t_mark = self.line.find_at(t_from, MARK)
        if t_mark is not None:
            self._ev_mark = self.queue.at(self._cycle(t_mark), self._mark_seen)

    def _mark_seen(self) -> None:
        self._ev_mark = None
        self._in_break = False
        if self.on_mark is not None:
            self.on_mark()

    def _hunt(self, t_from: int) -> None:
        """Look for the next start bit at or after t_from and plan its samples."""
        self._waiting_from = None
        line = self.line
        line.horizon = t_from
        line.prune(t_from)
        t = t_from
        while True:
            t_space = line.find_at(t, SPACE)
            if t_space is None:
                self._waiting_from = t          # nothing planned yet: wait for the line to change
                return
            t_det = self._next_edge(t_space)
            if line.level_at(t_det) == SPACE:
                break
            t = t_det                          # a space shorter than one clock: not seen
        f, p = self._factor, self._period
        first = t_det + (f // 2 * p if f > 1 else 0)
        step = f * p
        n = 1 + self._data_bits + (self._parity != "none") + 1
        self._frame = (self._data_bits, self._parity)      # this character's format
        self._samples = list(range(first, first + n * step, step))
        if self._validate:
            self._ev = self.queue.at(self._cycle(first), self._check_start)
        else:
            self._ev = self.queue.at(self._cycle(self._samples[-1]), self._finish)

    def _check_start(self) -> None:
        s0 = self._samples[0]
        if self.line.level_at(s0) != SPACE:     # false start bit (8251A: checked at its centre)
            self._ev = None
            self._hunt(s0)
            return
        self._ev = self.queue.at(self._cycle(self._samples[-1]), self._finish)

    def _finish(self) -> None:
        self._ev = None
        samples = self._samples
        levels = self.line.levels_at(samples)
        bits, parity = self._frame
        value, pe = _levels_char(levels, bits, parity)
        stop = samples[-1]
        all_space = not any(levels)
        char = ReceivedChar(value, pe, levels[-1] == SPACE, stop, all_space)
        if all_space and not self._in_break:
            self._in_break = True
            self._break_from = stop
            self._watch_mark(stop)
        self.on_char(char)
        if self.enabled:
            self._hunt(stop)


# --------------------------------------------------------------------------------------------
# Host ends
# --------------------------------------------------------------------------------------------

_tuple_new = tuple.__new__


def _closed_char(shape: tuple, data_bits: int, parity: str) -> tuple[int, bool, bool]:
    """(value, framing error, parity error) a receiver of `data_bits` and `parity` reads from
    the character frame_shape() gave as `shape`, one sample in each cell and one in the stop
    bits (as AsyncReceiver._finish)."""
    n, changes = shape
    levels = []
    level = MARK
    k = 0
    for cell in range(n + 1):
        while k < len(changes) and changes[k][0] <= cell:
            level = changes[k][1]
            k += 1
        levels.append(level)
    value, pe = _levels_char(levels, data_bits, parity)
    return value, levels[-1] == SPACE, pe


class HostByte(NamedTuple):
    """One character decoded by the host: `time_s` is the end of its stop bit as the host sees it
    (a named tuple: one is made per character)."""
    time_s: float
    value: int
    framing_error: bool = False
    parity_error: bool = False


class HostTransmitter:
    """Serialises (time_s, byte) items onto a line at the host's settings, in order; a byte due while
    the previous one is still on the wire follows it back to back.

    Feed times are exact seconds; a character starts on the tick at or after its time (ceil: every
    receiver samples on whole ticks, so this changes no sample), and the event that starts it is at
    the cycle at or before the exact time (floor), as before the time base existed."""

    def __init__(self, sched, line: SerialLine, settings: LineSettings):
        self.sched = sched
        self.line = line
        self.settings = settings
        tb = self._tb = timebase_of(sched)
        self._tpc = tb.ticks_per_cycle
        baud = whole_hz(settings.baud, "host baud")
        self._cell = tb.per(baud, f"host baud {baud}")
        self._stop = stop_length(self._cell, settings.stop_bits)
        #: (start tick, cycle at or before the exact time, byte, exact time for sorting)
        self._queue: list[tuple[int, int, int, Fraction]] = []
        self._next = 0
        self._busy_until = 0
        self._ev = None
        self._sent: list[tuple[int, int, int]] = []

    @property
    def sent(self) -> list[tuple[Fraction, Fraction, int]]:
        """(start_s, end_s, byte) of every character put on the line, exact seconds (reports and
        tests)."""
        f = self._tb.exact_seconds
        return [(f(a), f(b), v) for a, b, v in self._sent]

    def feed(self, items: Iterable[tuple[float | Fraction | str, int]], where: str = "feed") -> None:
        """Queue timestamped bytes.  Times in seconds (number, Fraction or decimal string);
        a byte must fit the host's data bits."""
        new = []
        limit = 1 << self.settings.data_bits
        tb = self._tb
        half_clkin = tb.clkin_hz           # cycles = seconds x CLKIN / 2
        for i, item in enumerate(items):
            try:
                t, b = item
                t = Fraction(t)
            except (TypeError, ValueError, ZeroDivisionError):
                raise SerialFeedError(f"{where}: item {i}: expected (time_s, byte), got {item!r}") from None
            if t < 0:
                raise SerialFeedError(f"{where}: item {i}: negative time {t}")
            ticks = tb.ticks_at_or_after(t)
            if ticks >= MAX_TICKS:
                raise SerialFeedError(f"{where}: item {i}: time {float(t):g} s is beyond the "
                                      f"devices' time base (at most {tb.max_seconds:.0f} s)")
            if not isinstance(b, int) or not 0 <= b < limit:
                raise SerialFeedError(f"{where}: item {i}: byte {b!r} does not fit "
                                      f"{self.settings.data_bits} data bits")
            cycle = t.numerator * half_clkin // (2 * t.denominator)
            new.append((ticks, cycle, b, t))
        pending = self._queue[self._next:] + new
        # by exact time, stable (equal times keep their order); the tick decides all but ties
        pending.sort(key=lambda it: (it[0], it[3]))
        self._queue = pending
        self._next = 0
        self._plan()

    def stop(self) -> None:
        """Drop whatever is still queued (a character already on the wire finishes)."""
        self.sched.cancel(self._ev)
        self._ev = None
        self._queue = []
        self._next = 0

    def _plan(self) -> None:
        self.sched.cancel(self._ev)
        self._ev = None
        if self._next >= len(self._queue):
            return
        ticks, cycle, _, _ = self._queue[self._next]
        busy = self._busy_until
        if busy >= ticks:                           # (busy is a tick: >= the exact time too)
            cycle = busy // self._tpc
        self._ev = self.sched.at(cycle, self._send)

    def _send(self) -> None:
        self._ev = None
        ticks, _, b, _ = self._queue[self._next]
        self._next += 1
        t0 = max(ticks, self._busy_until, self.sched.now * self._tpc)
        s = self.settings
        end = self.line.drive_frame_at(t0, frame_shape(b, s.data_bits, s.parity), self._cell,
                                       self._stop)
        self._busy_until = end
        self._sent.append((t0, end, b))
        if self._next > 256:                        # keep the queue short on long feeds
            del self._queue[:self._next]
            self._next = 0
        self._plan()


class HostEnd:
    """The far end of one 8251A: decodes `rx_line` (the 8251A's TxD) and drives `tx_line` (its RxD),
    both at the host's own settings.  lazy: decode on demand (HOST_DECODES_LAZILY, the default)
    or with scheduler events."""

    def __init__(self, sched, rx_line: SerialLine, tx_line: SerialLine, settings: LineSettings,
                 lazy: bool | None = None):
        self.sched = sched
        self.settings = settings
        tb = timebase_of(sched)
        self.lazy = HOST_DECODES_LAZILY if lazy is None else bool(lazy)
        self._received: list[HostByte] = []
        self._queue = Scheduler(sched.clock_hz) if self.lazy else sched
        self._receiver = AsyncReceiver(sched, rx_line, self._on_char, queue=self._queue)
        s = settings
        baud = whole_hz(s.baud, "host baud")
        clock = tb.per(HOST_OVERSAMPLING * baud, f"host baud {baud} x {HOST_OVERSAMPLING}")
        self._receiver.configure(clock, 0, HOST_OVERSAMPLING, s.data_bits, s.parity)
        self._receiver.enable(sched.now * tb.ticks_per_cycle)
        self._half_cell = tb.per(2 * baud, f"host baud {baud} x 2")
        self._ticks_per_s = tb.ticks_per_s
        self._tpc = tb.ticks_per_cycle
        #: closed form (HOST_CLOSED_FORM): the stop-bit sample of the last character it decoded
        #: while the receiver is left waiting, None while the receiver samples
        self._owned = None
        self._closed = self.lazy and HOST_CLOSED_FORM
        # (its numbers, from the receiver's clock and format, which stay as configured above:
        # the clock period p, the cells before the stop bits, a character's cell 16 p, the
        # shortest stop bits 9 p, the stop-bit sample's distance from the start bit's edge)
        cells = 1 + s.data_bits + (s.parity != "none")
        self._cf = (clock, cells, 16 * clock, 9 * clock, 8 * clock + 16 * clock * cells)
        #: a character's shape -> (value, framing error, parity error) at the host's format
        self._chars: dict = {}
        if self.lazy:
            rx_line.before_change.append(self._before_change)
            if self._closed:
                rx_line.frames = deque()
        self.transmitter = HostTransmitter(sched, tx_line, settings)

    @property
    def received(self) -> list[HostByte]:
        """Every character the host decoded, in order: each whose stop-bit sample lies at or
        before the scheduler's present cycle."""
        self.catch_up()
        return self._received

    def catch_up(self) -> None:
        """Run the lazy receiver up to the scheduler's present cycle (no-op when eager)."""
        q = self._queue
        if q is not self.sched:
            if self._closed:
                self._closed_form(self.sched.now)
            q.run_due(self.sched.now)

    def _before_change(self) -> None:
        """The line is about to change: caught up, the receiver sampling again first unless the
        change only adds a character after everything planned (the closed form goes on), so
        that what it samples up to now it samples on the line as it is."""
        now = self.sched.now
        if self._closed:
            self._closed_form(now)
            if self._owned is not None and not self._receiver.line.appending:
                self._give_back()
        self._queue.run_due(now)

    def _give_back(self) -> None:
        """The receiver where the closed form leaves it: hunting from the last stop-bit sample
        (the start bit of a character it has not decoded is found there again)."""
        last, self._owned = self._owned, None
        self._receiver._hunt(last)

    def _closed_form(self, now: int) -> None:
        """HOST_CLOSED_FORM: the characters the line planned whole whose stop-bit samples are
        at or before cycle `now`, decoded as the receiver would: with the host's x16 clock of
        period p and a character of cell 16 p, the start bit is seen at the first clock edge
        t_det at or after its start t0 (t_det - t0 < p), and sample k at t_det + 8 p + 16 p k
        lies 8 p .. 9 p into cell k; the stop-bit sample lies that far into the stop bits when
        they last 9 p or more (and the next character starts after they end).  Taken over
        where the receiver has found a start bit that such a character planned."""
        rx = self._receiver
        line = rx.line
        frames = line.frames
        if frames is None:
            if self._owned is not None:
                self._give_back()               # (the line no longer keeps them)
            return
        if not frames:
            return
        p, n, cell16, stop9, span = self._cf
        o = rx._origin
        last = self._owned
        if last is None:
            ev = rx._ev
            if ev is None or ev.cancelled or not rx.enabled or rx._in_break or \
                    rx._ev_mark is not None or rx._period != p or \
                    rx._factor != HOST_OVERSAMPLING or len(rx._samples) != n + 1:
                return
            first = rx._samples[0]
            while frames and frames[0][1] <= first:
                frames.popleft()                # (before the one being sampled)
            if not frames:
                return
            t0, _, shape, cell, stop = frames[0]
            if cell != cell16 or shape[0] != n or stop < stop9 or \
                    rx._next_edge(t0) + 8 * p != first:
                return
            self._queue.cancel(ev)
            rx._ev = None
            last = t0                           # (a hunt from there finds it again)
        tpc = self._tpc
        received = self._received
        chars = self._chars
        while frames:
            t0, _, shape, cell, stop = frames[0]
            if cell != cell16 or shape[0] != n or stop < stop9:
                self._owned = last
                self._give_back()
                return
            stop_s = o + -(-(t0 - o) // p) * p + span      # (t_det: rx._next_edge(t0))
            if -(-stop_s // tpc) > now:
                break                           # (its stop-bit sample is still to come)
            got = chars.get(shape)
            if got is None:
                got = chars[shape] = _closed_char(shape, rx._data_bits, rx._parity)
            # (a HostByte made as the tuple it is, without its __new__'s Python frame)
            received.append(_tuple_new(HostByte, ((stop_s + self._half_cell) / self._ticks_per_s,
                                                  *got)))
            frames.popleft()
            last = stop_s
        self._owned = last
        line.horizon = last

    def _on_char(self, ch: ReceivedChar) -> None:
        self._received.append(HostByte((ch.stop_sample + self._half_cell) / self._ticks_per_s,
                                       ch.value, ch.framing_error, ch.parity_error))

    def feed(self, items, where: str = "feed") -> None:
        self.transmitter.feed(items, where)

    def close(self) -> None:
        """Stop decoding and sending (the host end is unplugged)."""
        self.catch_up()
        rx = self._receiver
        self._owned = None
        rx.disable()
        rx.line.listeners.remove(rx._line_changed)
        if self.lazy:
            rx.line.before_change.remove(self._before_change)
            if self._closed:
                rx.line.frames = None
        self.transmitter.stop()

    def received_bytes(self) -> bytes:
        return bytes(b.value for b in self.received)


#: the exponent of a decimal time (\d: Fraction takes any script's digits, and so does this)
_FEED_EXPONENT = re.compile(r"[eE][-+]?([\d_]+)\Z")


def _exponent_too_large(digits: str) -> bool:
    digits = digits.replace("_", "").lstrip("0")
    return (len(digits) > len(str(MAX_FEED_TIME_EXPONENT))
            or int(digits or "0") > MAX_FEED_TIME_EXPONENT)


def read_feed_file(path: str | Path) -> list[tuple[Fraction, int]]:
    """Read a receive feed: one `time_s byte` pair a line (byte decimal or 0xNN), `#` comments.
    Times are read exactly (decimal strings as Fractions; HostTransmitter.feed puts them on the
    tick grid).  Errors name the file and line (SerialFeedError)."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_FEED_BYTES + 1)
    except OSError as e:
        raise SerialFeedError(f"{path}: cannot read: {e.strerror or e}") from None
    if len(data) > MAX_FEED_BYTES:
        raise SerialFeedError(f"{path}: feed file is larger than {MAX_FEED_BYTES >> 20} MiB "
                              f"(MAX_FEED_BYTES)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise SerialFeedError(f"{path}: not UTF-8 text (byte offset {e.start})") from None
    items = []
    # lines end at LF, CR LF or CR (str.splitlines would also break at \v, \f, \x1c.., \x85,
    # \u2028, and the line numbers in messages would disagree with an editor's)
    for no, raw in enumerate(re.split(r"\r\n?|\n", text), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) != 2:
            raise SerialFeedError(f"{path}:{no}: expected 'time_s byte', got {raw.strip()!r}")
        exp = _FEED_EXPONENT.search(parts[0])
        if exp and _exponent_too_large(exp.group(1)):
            raise SerialFeedError(f"{path}:{no}: bad time {parts[0]!r}: the exponent is beyond "
                                  f"+-{MAX_FEED_TIME_EXPONENT} (MAX_FEED_TIME_EXPONENT)")
        try:
            t = Fraction(parts[0])
        except (ValueError, ZeroDivisionError):
            raise SerialFeedError(f"{path}:{no}: bad time {parts[0]!r}") from None
        try:
            b = int(parts[1], 0)
        except ValueError:
            raise SerialFeedError(f"{path}:{no}: bad byte {parts[1]!r}") from None
        if t < 0 or not 0 <= b <= 0xFF:
            raise SerialFeedError(f"{path}:{no}: time must be >= 0 and byte 0..255")
        items.append((t, b))
    return items
