"""ADG506A 16-channel analog multiplexer behind the multiplexer port (Table 3: 0x400060).

Port (write-only EPLD latch driving the ADG506A's address and enable pins; the paper gives only the
address, the bit layout is this design's choice):
    bits 3-0  A3-A0   channel address n; EN = 1 connects source S(n+1) to the drain D
    bit  4    EN      0 = all switches off (ADG506A truth table)
    bits 31-5 ignored
The latch is cleared at reset: EN = 0, address 0.  Reading the port is a violation.

Analog behaviour (the board file holds the numbers; ADG506A figures from the ADG50x data sheets):
- switching (a new address while enabled, or EN rising) is break-before-make: for tTRANSITION the new
  switch is not yet on and the old one already off, so the output D floats at the voltage it had;
- then D charges towards the new input through (source resistance + on-resistance) into the load
  capacitance (drain capacitance + converter input + wiring): an RC step,
      v(t) = v_in + (v_hold - v_in) * exp(-(t - t_on) / tau),  tau = (R_source + R_on) * C_load.
  v_in is the input's voltage at t (ctx.analog at sched.now): the sensor moves negligibly in the
  microseconds of settling, so its change during the step is not modelled.
- with EN = 0 the output floats and keeps its last voltage (leakage neglected).
The converter asks `sample()` at its track-and-hold instant; `sample()` reports whether the output has
settled to the tolerance the converter gives (1/2 LSB), how far off it is, and how long settling to
that tolerance takes from the switch.

Cost: `sample()` reads the input's voltage once (the settled target is the same ctx.analog value the
blend uses), and the exponential is skipped where it is exactly 0.0 in floating point (RC_UNDERFLOW:
long after a switch), the blend then being v_in + (v_hold - v_in) * 0.0 as before.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

from . import messages

ADDR_MASK = 0x0F
EN_BIT = 0x10
CHANNELS = 16
#: exp(-x) is exactly 0.0 for x >= this (IEEE double: exp(-800) ~ 2^-1154, below half the
#: smallest subnormal 2^-1074, so it rounds to zero; the libm underflows from x ~ 745.13 on)
RC_UNDERFLOW = 800.0


@dataclass(frozen=True)
class MuxInput:
    """What one source pin S(n+1) is wired to: a named sensor signal (from the trace) or a fixed
    voltage; and the resistance of the source driving it."""
    sensor: str | None = None
    volts: float | None = None
    r_source_ohm: float = 0.0
    label: str = ""


@dataclass(frozen=True)
class MuxConfig:
    t_transition_s: float = 300e-9    # ADG506A tTRANSITION (max)
    r_on_ohm: float = 450.0           # ADG506A R_ON (max)
    c_load_f: float = 50e-12          # C_D(ON) + converter input + wiring
    inputs: dict[int, MuxInput] = field(default_factory=dict)   # unlisted inputs: not connected


class MuxSample(NamedTuple):
    """The multiplexer's output at a converter's sampling instant (a named tuple: one is made
    per conversion)."""
    volts: float           # output voltage at the sample instant, not-yet-settled blend included
    input_no: int
    enabled: bool
    connected: bool
    settled: bool          # within the tolerance of the fully settled value
    error_v: float         # volts - (fully settled value)
    since_switch_s: float  # time since the last switching started
    needed_s: float        # time from switching to settle within the tolerance


class Adg506:
    KIND = "adg506"
    REGISTERS = ("control",)
    LINES: tuple[str, ...] = ()
    SIGNALS: tuple[str, ...] = ()

    def __init__(self, name: str, ctx, address: int, config: MuxConfig = MuxConfig(),
                 undriven: int = 0):
        self.name = name
        self.ctx = ctx
        self.sched = ctx.sched
        self.address = address
        self.config = config
        self._fill = 0xFFFFFFFF if undriven else 0
        self.input_no = 0
        self.enabled = False
        self._t_switch = 0.0          # seconds: when the last switching started
        self._v_hold = 0.0            # output voltage at that moment
        self._step_v = 0.0            # size of the step the RC is settling (for needed_s)
        self._taus: dict[int, float] = {}   # input -> its RC time constant (_tau)

    def _now(self, now: int | None = None) -> float:
        return (self.sched.now if now is None else now) / self.sched.clock_hz

    def _tau(self, n: int) -> float:
        tau = self._taus.get(n)
        if tau is None:                         # (the configuration's, worked out once)
            src = self.config.inputs.get(n)
            r_src = src.r_source_ohm if src is not None else 0.0
            tau = self._taus[n] = (r_src + self.config.r_on_ohm) * self.config.c_load_f
        return tau

    # -- bus side -------------------------------------------------------------------------------
    def read(self, addr: int) -> int:
        self.ctx.violation(self.name, messages.mux_read(addr))
        return self._fill

    def write(self, addr: int, value: int) -> None:
        n = value & ADDR_MASK
        en = bool(value & EN_BIT)
        if n == self.input_no and en == self.enabled:
            return                                # same switch stays on: nothing moves
        v_now = self.value()
        if en and (not self.enabled or n != self.input_no):
            self._t_switch = self._now()
            self._v_hold = v_now
            self._step_v = abs(self._input_volts(n) - v_now)
        elif not en:
            self._v_hold = v_now
        self.input_no = n
        self.enabled = en

    # -- analog side ----------------------------------------------------------------------------
    def _input_volts(self, n: int) -> float:
        return float(self.ctx.analog(n))

    def value(self, now: int | None = None) -> float:
        """Output (drain) voltage at cycle `now` (default sched.now), the not-yet-settled blend
        included.  The input's own voltage is ctx.analog's, i.e. the one at sched.now."""
        return self._output(now)[0]

    def _output(self, now: int | None = None) -> tuple[float, float | None]:
        """(value(now), the input voltage it read, or None when it read none)."""
        if not self.enabled:
            return self._v_hold, None
        dt = self._now(now) - self._t_switch - self.config.t_transition_s
        if dt < 0:
            return self._v_hold, None
        v_in = self._input_volts(self.input_no)
        tau = self._tau(self.input_no)
        if tau <= 0:
            return v_in, v_in
        x = dt / tau
        decay = 0.0 if x >= RC_UNDERFLOW else math.exp(-x)
        return v_in + (self._v_hold - v_in) * decay, v_in

    def settle_time(self, step_v: float, tolerance_v: float, n: int | None = None) -> float:
        """Time from switching until a step of step_v has settled to within tolerance_v."""
        n = self.input_no if n is None else n
        t = self.config.t_transition_s
        if step_v > tolerance_v:
            t += self._tau(n) * math.log(step_v / tolerance_v)
        return t

    def sample(self, tolerance_v: float) -> MuxSample:
        """The output at the converter's sampling instant and whether it has settled."""
        v, v_in = self._output()
        return self._sample_of(v, v_in, tolerance_v)

    def sample_volts(self, tolerance_v: float) -> tuple[float, MuxSample | None]:
        """The converter's hot path: (the output at its sampling instant, None) when the sample
        is good - the switch on, an input connected, settled within the tolerance - else (the
        output, sample()'s MuxSample, to say what is wrong); the input read once either way."""
        v, v_in = self._output()
        if v_in is not None and abs(v - v_in) <= tolerance_v and \
                self.input_no in self.config.inputs:
            return v, None                      # (v_in is read only with the switch on)
        return v, self._sample_of(v, v_in, tolerance_v)

    def _sample_of(self, v: float, v_in: float | None, tolerance_v: float) -> MuxSample:
        """sample() from the output `v` and the input voltage `v_in` _output() read (None: it
        read none)."""
        n = self.input_no
        if not self.enabled:
            target = v
        else:
            target = v_in if v_in is not None else self._input_volts(n)
        err = v - target
        since = self._now() - self._t_switch
        needed = self.settle_time(self._step_v, tolerance_v)
        return MuxSample(volts=v, input_no=n, enabled=self.enabled,
                         connected=n in self.config.inputs, settled=abs(err) <= tolerance_v,
                         error_v=err, since_switch_s=since, needed_s=needed)
