"""Emulated time: one event queue, counted in CPU (H1) cycles.

Every device on the board schedules its future (a character finished, a conversion done, a
multiplexer settled) as an event at an absolute cycle number.  The CPU runs instructions until the
cycle of the next event, then the scheduler fires every event that is due.  Nothing here reads the
wall clock, so a run is a pure function of its inputs.

`now` is the cycle at which the current instruction started; the CPU keeps it current before it
calls any device handler, so a device may read `sched.now` inside read()/write().
Events at the same cycle fire in the order they were scheduled (a sequence number breaks ties), which
keeps runs deterministic.
"""
from __future__ import annotations

import heapq
import itertools

NEVER = 1 << 62   # "no event pending": later than any reachable cycle


class Event:
    """A scheduled callback; keep it to cancel().  Cancelled events stay in the heap but do nothing.
    The heap holds (cycle, seq, event): its order is compared in C (seq is unique, so events
    themselves are never compared; __lt__ gives the same order for a sort of events)."""
    __slots__ = ("cycle", "seq", "callback", "args", "cancelled")

    def __init__(self, cycle: int, seq: int, callback, args):
        self.cycle = cycle
        self.seq = seq
        self.callback = callback
        self.args = args
        self.cancelled = False

    def __lt__(self, other: "Event") -> bool:
        return (self.cycle, self.seq) < (other.cycle, other.seq)


class Scheduler:
    def __init__(self, clock_hz: float):
        #: CPU instruction-cycle rate (H1 = CLKIN / 2), Hz
        self.clock_hz = float(clock_hz)
        self.now = 0
        self._heap: list[tuple[int, int, Event]] = []
        self._seq = itertools.count()
        #: called when an event is scheduled earlier than every pending one: the CPU, whose run
        #: loop went until the old next event, registers its "stop and look again" here
        self.on_earlier = None

    # -- time conversions -------------------------------------------------------------------
    def cycles(self, seconds: float) -> int:
        """Whole cycles in `seconds` (rounded up, so 'ready after t' is never early)."""
        c = seconds * self.clock_hz
        ic = int(c)
        return ic if ic == c else ic + 1

    def seconds(self, cycle: int | None = None) -> float:
        return (self.now if cycle is None else cycle) / self.clock_hz

    # -- events -----------------------------------------------------------------------------
    def at(self, cycle: int, callback, *args) -> Event:
        """Schedule callback(*args) at absolute `cycle` (not before now)."""
        if cycle < self.now:
            cycle = self.now
        cycle = int(cycle)
        seq = next(self._seq)
        ev = Event(cycle, seq, callback, args)
        heap = self._heap
        earlier = False
        if self.on_earlier is not None:
            # cycle < next_cycle(), inline (one call fewer per event)
            while heap and heap[0][2].cancelled:
                heapq.heappop(heap)
            earlier = cycle < heap[0][0] if heap else cycle < NEVER
        heapq.heappush(heap, (cycle, seq, ev))
        if earlier:
            self.on_earlier()
        return ev

    def after(self, cycles: int, callback, *args) -> Event:
        return self.at(self.now + int(cycles), callback, *args)

    @staticmethod
    def cancel(ev: Event | None) -> None:
        if ev is not None:
            ev.cancelled = True

    def next_cycle(self) -> int:
        """Cycle of the earliest pending event, or NEVER."""
        heap = self._heap
        while heap and heap[0][2].cancelled:
            heapq.heappop(heap)
        return heap[0][0] if heap else NEVER

    def run_due(self, cycle: int) -> None:
        """Fire, in order, every event due at or before `cycle`; `now` is each event's cycle while
        it runs and `cycle` afterwards.  Events scheduled by callbacks for <= cycle also fire."""
        heap = self._heap
        while heap and heap[0][0] <= cycle:
            c, _, ev = heapq.heappop(heap)
            if ev.cancelled:
                continue
            self.now = c
            ev.callback(*ev.args)
        if cycle > self.now:
            self.now = cycle
