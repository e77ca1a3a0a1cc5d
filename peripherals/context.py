"""The device context (`ctx`) every device is built with, and a small concrete one for tests.

A device sees the board only through its ctx:
    ctx.sched                      emulator.sched.Scheduler: `now` in CPU cycles, at(), after(),
                                   cancel(), cycles(seconds), clock_hz (= CLKIN / 2); and
                                   `sched.timebase`, the devices' integer ticks
                                   (peripherals/timebase.py: set by build_devices from the board
                                   file; TestContext's: the default rates' on first use)
    ctx.violation(device, what)    record a misuse by the firmware (the CPU side adds cycle and PC)
    ctx.set_line(name, level)      drive an output line, e.g. "uart1.rxrdy" (True = pin high /
                                   asserted); the board file says which line drives which INTn
    ctx.analog(input_no) -> float  volts on multiplexer input n at sched.now

`TestContext` implements this with a real Scheduler, a list of violations, a dict of line levels
(plus a log of every change) and analog inputs from a callable f(input_no, t_seconds) or a dict of
constant voltages.  Other parts' tests may use it too.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

from emulator.sched import Scheduler

from .devices import default_timebase


@dataclass(frozen=True)
class Violation:
    cycle: int
    device: str
    what: str


class TestContext:
    __test__ = False            # not a pytest test class

    def __init__(self, clock_hz: float = 20e6,
                 analog: Callable[[int, float], float] | Mapping[int, float] | None = None):
        self.sched = Scheduler(clock_hz)
        #: the time base of devices built by hand on this scheduler (peripherals/timebase.py
        #: timebase_of), unless build_devices installs a board's first
        self.sched.default_timebase = default_timebase
        self.violations: list[Violation] = []
        self.lines: dict[str, bool] = {}
        #: (cycle, line, level) for every set_line call that changed a level
        self.line_log: list[tuple[int, str, bool]] = []
        if analog is None:
            analog = {}
        if isinstance(analog, Mapping):
            table = dict(analog)
            analog = lambda n, t: table.get(n, 0.0)      # noqa: E731
        self._analog = analog

    # -- the ctx interface -------------------------------------------------------------------
    def violation(self, device_name: str, what: str) -> None:
        self.violations.append(Violation(self.sched.now, device_name, what))

    def set_line(self, line_name: str, level: bool) -> None:
        level = bool(level)
        if self.lines.get(line_name) is not level:
            self.line_log.append((self.sched.now, line_name, level))
        self.lines[line_name] = level

    def analog(self, input_no: int) -> float:
        return self._analog(input_no, self.sched.now / self.sched.clock_hz)

    # -- conveniences for tests ----------------------------------------------------------------
    def run_until(self, cycle: int) -> None:
        """Fire every event due up to `cycle` and leave now = cycle (no CPU in between)."""
        self.sched.run_due(cycle)

    def run_for(self, seconds: float) -> None:
        self.run_until(self.sched.now + self.sched.cycles(seconds))

    def line_changes(self, line_name: str) -> list[tuple[int, bool]]:
        return [(c, lv) for c, n, lv in self.line_log if n == line_name]

    def violations_of(self, device_name: str) -> list[Violation]:
        return [v for v in self.violations if v.device == device_name]
