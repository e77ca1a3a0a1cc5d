"""The EPLD's simple ports: the status port (Table 3: 0x400020) and the LED port (0x400040).

Status port (read-only, `width` bits wide, 8 on the paper's board): each bit shows one device signal
named in the board file (`[devices.status] bits`), e.g. "adc.busy", "adc.dav", "adc.otr",
"uart1.txrdy", "uart1.rxrdy".  Bits below `width` with no signal read 0 (the EPLD drives them low);
bits at and above `width` are not driven and read as the board's undriven value.  Writing it is a
violation.  The paper only names the port; the bit assignment is in the board file.

LED port (write-only latch, `width` LEDs on D(width-1)..D0, 1 = LED on): every change of the latched
value is logged with its cycle in `log`; the latch is `reset_value` after reset.  Reading it is a
violation (a latch, not a register).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from . import messages


@dataclass(frozen=True)
class StatusConfig:
    bits: dict[int, str] = field(default_factory=dict)   # bit number -> "device.signal"
    width: int = 8


@dataclass(frozen=True)
class LedConfig:
    width: int = 8
    reset_value: int = 0


class StatusPort:
    KIND = "status_port"
    REGISTERS = ("status",)
    LINES: tuple[str, ...] = ()
    SIGNALS: tuple[str, ...] = ()

    def __init__(self, name: str, ctx, address: int, sources: dict[int, Callable[[], bool]],
                 width: int = 8, undriven: int = 0):
        self.name = name
        self.ctx = ctx
        self.address = address
        self._sources = [(1 << bit, source) for bit, source in sorted(sources.items())]
        self._fill = (0xFFFFFFFF & ~((1 << width) - 1)) if undriven else 0

    def value(self) -> int:
        v = 0
        for bit, source in self._sources:
            if source():
                v |= bit
        return v

    def read(self, addr: int) -> int:
        return self.value() | self._fill

    def write(self, addr: int, value: int) -> None:
        self.ctx.violation(self.name, messages.status_write(addr, value))


class LedPort:
    KIND = "led_port"
    REGISTERS = ("led",)
    LINES: tuple[str, ...] = ()
    SIGNALS: tuple[str, ...] = ()

    def __init__(self, name: str, ctx, address: int, config: LedConfig = LedConfig(),
                 undriven: int = 0):
        self.name = name
        self.ctx = ctx
        self.address = address
        self._mask = (1 << config.width) - 1
        self._fill = 0xFFFFFFFF if undriven else 0
        self.value = config.reset_value & self._mask
        #: (cycle, new value) for every change
        self.log: list[tuple[int, int]] = []

    def log_since(self, start: int) -> list[tuple[int, int]]:
        """The (cycle, value) changes from the start-th on."""
        return self.log[start:]

    def log_array(self):
        """Every change as an (n, 2) int64 array (cycle, value)."""
        import numpy as np
        return np.array(self.log, dtype=np.int64).reshape(-1, 2)

    def read(self, addr: int) -> int:
        self.ctx.violation(self.name, messages.led_read(addr))
        return self._fill

    def write(self, addr: int, value: int) -> None:
        v = value & self._mask
        if v != self.value:
            self.value = v
            self.log.append((self.ctx.sched.now, v))
