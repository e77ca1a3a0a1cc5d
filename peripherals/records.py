"""What a board run gives back: its error, violations, the bytes each UART's host end decoded,
the LED port's changes and the run's result (peripherals.board.Board makes them; the compiled
board, peripherals.cboard, fills the same types)."""
from __future__ import annotations

from dataclasses import dataclass, field


class BoardError(Exception):
    """A bad board file, image, trace or argument for a board run; the message names the file."""


@dataclass(frozen=True)
class BoardViolation:
    cycle: int
    time_s: float
    pc: int
    device: str
    what: str

    def __str__(self) -> str:
        return f"cycle {self.cycle} ({self.time_s * 1e6:.3f} us) PC 0x{self.pc:06X} " \
               f"{self.device}: {self.what}"


@dataclass(frozen=True)
class SerialByte:
    """A byte the host end of a UART decoded; `time_s` is the end of its stop bit."""
    time_s: float
    uart: str
    value: int
    framing_error: bool = False
    parity_error: bool = False


class _ArraySequence:
    """A sequence of records backed by arrays: len() is the first array's; equality compares
    the records (with another such sequence or a list of the records)."""
    __hash__ = None

    def __len__(self) -> int:
        return len(self._len_of())

    def __eq__(self, other) -> bool:
        try:
            return list(self) == list(other)
        except TypeError:                   # not a sequence
            return NotImplemented


class SerialStream(_ArraySequence):
    """The bytes one UART's host end decoded, in order: a sequence of SerialByte backed by
    arrays (`times` float64 seconds at the end of each stop bit, `values`, `framing_errors`,
    `parity_errors`), so a run of hours costs bytes, not objects.  `data()` gives the values as
    bytes; equality compares the contents (with another stream or a list of SerialByte)."""

    def __init__(self, uart: str, times, values, framing, parity):
        import numpy as np
        self.uart = uart
        self.times = np.asarray(times, dtype=np.float64)
        self.values = np.asarray(values, dtype=np.uint8)
        self.framing_errors = np.asarray(framing, dtype=bool)
        self.parity_errors = np.asarray(parity, dtype=bool)

    @classmethod
    def of(cls, uart: str, host_bytes) -> "SerialStream":
        """From serialline.HostByte objects (the Python devices' host end)."""
        hb = list(host_bytes)
        return cls(uart, [b.time_s for b in hb], [b.value for b in hb],
                   [b.framing_error for b in hb], [b.parity_error for b in hb])

    def _len_of(self):
        return self.values

    def __getitem__(self, k):
        if isinstance(k, slice):
            return SerialStream(self.uart, self.times[k], self.values[k],
                                self.framing_errors[k], self.parity_errors[k])
        return SerialByte(float(self.times[k]), self.uart, int(self.values[k]),
                          bool(self.framing_errors[k]), bool(self.parity_errors[k]))

    def __iter__(self):
        u = self.uart
        for t, v, fe, pe in zip(self.times.tolist(), self.values.tolist(),
                                self.framing_errors.tolist(), self.parity_errors.tolist()):
            yield SerialByte(t, u, v, fe, pe)

    def data(self) -> bytes:
        return self.values.tobytes()


    def __repr__(self) -> str:
        return f"SerialStream({self.uart!r}, {len(self)} bytes)"


@dataclass(frozen=True)
class LedChange:
    time_s: float
    cycle: int
    value: int


class LedChanges(_ArraySequence):
    """The LED port's changes in time order: a sequence of LedChange backed by arrays (`cycles`,
    `values`; `times` = cycles / the CPU clock, as LedChange.time_s), so a run of hours costs
    bytes, not objects.  Equality compares the contents (with another or a list of LedChange)."""

    def __init__(self, cycles, values, clock_hz: float):
        import numpy as np
        self.cycles = np.asarray(cycles, dtype=np.int64)
        self.values = np.asarray(values, dtype=np.int64)
        self.clock_hz = clock_hz

    @property
    def times(self):
        return self.cycles / self.clock_hz

    def _len_of(self):
        return self.cycles

    def __getitem__(self, k):
        if isinstance(k, slice):
            return LedChanges(self.cycles[k], self.values[k], self.clock_hz)
        c = int(self.cycles[k])
        return LedChange(c / self.clock_hz, c, int(self.values[k]))

    def __iter__(self):
        hz = self.clock_hz
        for c, v in zip(self.cycles.tolist(), self.values.tolist()):
            yield LedChange(c / hz, c, v)


    def __repr__(self) -> str:
        return f"LedChanges({len(self)} changes)"


@dataclass
class RunResult:
    seconds: float
    cycles: int
    instructions: int
    halt: str | None                       # None: ran the whole time; else CPU.run's reason
    serial: dict[str, SerialStream] = field(default_factory=dict)
    leds: "LedChanges | list[LedChange]" = field(default_factory=list)
    violations: list[BoardViolation] = field(default_factory=list)
    #: every violation, the kept ones included; and the ones not kept, counted by kind
    violation_count: int = 0
    violations_dropped: dict[str, int] = field(default_factory=dict)
    #: the CPU's registers and PC when it halted (None when it ran to the end)
    cpu_state: dict | None = None
    #: what each UART's far end sent to the board (the compass, --feed), by the end of each
    #: byte's stop bit (only the UARTs that were fed)
    received: dict[str, SerialStream] = field(default_factory=dict)
