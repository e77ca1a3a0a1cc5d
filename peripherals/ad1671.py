"""AD1671 12-bit sampling A/D converter: start port (Table 3: 0x400070) and data port (0x400010).

Data sheet facts used (AD1671, Rev. B):
- on-chip track-and-hold: the input is sampled when a conversion starts (the ENCODE edge; here the
  write to the start port), conversion time 800 ns, then DAV marks valid data;
- input ranges by pin strapping: 0..+2.5 V, 0..+5 V, -2.5..+2.5 V, -5..+5 V;
- output coding: straight binary for the unipolar ranges; offset binary or two's complement (the MSB
  inverted, "using MSB-bar") for the bipolar ranges; OTR flags an input beyond the range, and the code
  then stays at the end code;
- transfer function: the first transition (0 -> 1) lies 1/2 LSB above the bottom of the range
  ("unipolar offset"), the bipolar major carry 1/2 LSB below analog common ("bipolar zero") and the
  last transition 1 1/2 LSB below full scale ("gain error"): code n covers
      [bottom + (n - 1/2) LSB, bottom + (n + 1/2) LSB),   LSB = span / 4096,
  i.e. code = floor((V - bottom) / LSB + 1/2), clamped to 0..4095;
- OTR thresholds from Table III (Output Data Format): below bottom - 1/2 LSB in every range; above
  top - 1/2 LSB in the bipolar ranges (+4.9988 V on +-5 V) and above top + 1/2 LSB in the unipolar
  ones (+5.0006 V on 0..5 V); an input exactly at a threshold is out of range (the table's <= / >=).

Board side (this design; the paper is silent):
- a write to the start port starts a conversion (value ignored); a write while converting is a
  violation and is ignored;
- the data port reads the 12-bit output word in D11-D0 (the pattern on the converter's pins: for two's
  complement 0x800 is -full scale); D31-D12 are not driven and read as the board's undriven value;
- reading before data valid (while converting, or before the first conversion) returns the previous
  word and is a violation;
- status signals for the status port: "busy" (converting), "dav" (data valid; stays until the next
  start), "otr" (of the last completed conversion); line "adc.dav" for an interrupt pin.
- a conversion reports a violation if the multiplexer is disabled, points at an input that is not
  connected, or has not settled to 1/2 LSB (see adg506).

`volts_to_code` takes a float or an array (the firmware's numpy model uses arrays); a finite float
takes a scalar path with the same float64 operations, so the same word and OTR as the array form.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from . import messages

BITS = 12
FULL_CODE = (1 << BITS) - 1       # 4095
MSB = 1 << (BITS - 1)             # 0x800

#: range name -> (bottom V, top V)
RANGES = {
    "unipolar_2v5": (0.0, 2.5),
    "unipolar_5v": (0.0, 5.0),
    "bipolar_2v5": (-2.5, 2.5),
    "bipolar_5v": (-5.0, 5.0),
}
CODINGS = ("straight_binary", "offset_binary", "twos_complement")


def coding_allowed(range_name: str, coding: str) -> bool:
    """Straight binary for unipolar ranges; offset binary or two's complement for bipolar ones."""
    if range_name not in RANGES or coding not in CODINGS:
        return False
    bipolar = RANGES[range_name][0] < 0
    return coding != "straight_binary" if bipolar else coding == "straight_binary"


def lsb_volts(range_name: str) -> float:
    bottom, top = RANGES[range_name]
    return (top - bottom) / (1 << BITS)


def _check(range_name: str, coding: str) -> None:
    if not coding_allowed(range_name, coding):
        raise ValueError(f"AD1671: coding {coding!r} is not available on range {range_name!r}")


def _transfer(range_name: str) -> tuple[float, float, float, float]:
    """(bottom, LSB, OTR at or below, OTR at or above) in volts: Table III's thresholds."""
    bottom, top = RANGES[range_name]
    lsb = (top - bottom) / (1 << BITS)
    over_at = top - 0.5 * lsb if bottom < 0 else top + 0.5 * lsb
    return bottom, lsb, bottom - 0.5 * lsb, over_at


def otr_thresholds(range_name: str) -> tuple[float, float]:
    """(at or below, at or above): the inputs for which the converter sets OTR (Table III)."""
    _, _, under_at, over_at = _transfer(range_name)
    return under_at, over_at


def _scalar_code(v: float, bottom: float, lsb: float, under_at: float, over_at: float,
                 twos: bool) -> tuple[int, bool]:
    """volts_to_code of one finite float: the array form's float64 operations on a Python float
    (IEEE double, the same rounding), floor to an int, clipped to 0..4095."""
    n = math.floor((v - bottom) / lsb + 0.5)
    code = 0 if n < 0 else FULL_CODE if n > FULL_CODE else n
    if twos:
        code ^= MSB
    return code, bool(v <= under_at or v >= over_at)


def volts_to_code(volts, range_name: str, coding: str):
    """Ideal AD1671 transfer function (offset and gain errors zero): (12-bit output word, OTR).

    Accepts a float or a numpy array (then returns two arrays).  See the module docstring for the
    transition points and the Table III out-of-range thresholds."""
    _check(range_name, coding)
    bottom, lsb, under_at, over_at = _transfer(range_name)
    if isinstance(volts, float) and volts - volts == 0.0:      # finite float (np.float64 too)
        return _scalar_code(volts, bottom, lsb, under_at, over_at, coding == "twos_complement")
    v = np.asarray(volts, dtype=float)
    n = np.floor((v - bottom) / lsb + 0.5)
    otr = (v <= under_at) | (v >= over_at)
    code = np.clip(n, 0, FULL_CODE).astype(np.int64)
    if coding == "twos_complement":
        code = code ^ MSB
    if code.ndim == 0:
        return int(code), bool(otr)
    return code, otr


def code_to_volts(code, range_name: str, coding: str):
    """Centre voltage of a 12-bit output word (the inverse the firmware's model uses)."""
    _check(range_name, coding)
    bottom, top = RANGES[range_name]
    lsb = (top - bottom) / (1 << BITS)
    c = np.asarray(code, dtype=np.int64) & FULL_CODE
    if coding == "twos_complement":
        c = c ^ MSB
    v = bottom + c * lsb
    return float(v) if v.ndim == 0 else v


@dataclass(frozen=True)
class AdcConfig:
    range_name: str = "bipolar_5v"
    coding: str = "offset_binary"
    conversion_time_s: float = 800e-9     # AD1671 conversion time


class Ad1671:
    KIND = "ad1671"
    REGISTERS = ("data", "start")
    LINES = ("dav",)
    SIGNALS = ("busy", "dav", "otr")

    def __init__(self, name: str, ctx, data_addr: int, start_addr: int, mux,
                 config: AdcConfig = AdcConfig(), undriven: int = 0):
        _check(config.range_name, config.coding)
        self.name = name
        self.ctx = ctx
        self.sched = ctx.sched
        self.data_addr = data_addr
        self.start_addr = start_addr
        self.mux = mux
        self.config = config
        self._fill = 0xFFFFF000 if undriven else 0
        self.lsb = lsb_volts(config.range_name)
        self._scalar = _transfer(config.range_name) + (config.coding == "twos_complement",)
        self._conv_cycles = self.sched.cycles(config.conversion_time_s)
        self.busy = False
        self.dav = False
        self.otr = False
        self.word = 0                      # last completed conversion
        self._pending = (0, False)
        self._ev = None
        #: (start cycle, input, volts sampled, word, otr) of every conversion, for reports
        self.log: list[tuple[int, int, float, int, bool]] = []
        self._dav_line = None
        self._dav_name = f"{self.name}.dav"
        self._set_dav_line()

    def _set_dav_line(self) -> None:
        if self._dav_line is not self.dav:
            self._dav_line = self.dav
            self.ctx.set_line(self._dav_name, self.dav)

    # -- bus side -------------------------------------------------------------------------------
    def read(self, addr: int) -> int:
        if addr == self.start_addr:
            self.ctx.violation(self.name, messages.adc_read_start(addr))
            return 0xFFFFFFFF if self._fill else 0
        if addr != self.data_addr:
            raise KeyError(f"{self.name}: 0x{addr:06X} is not one of its registers")
        if not self.dav:
            self.ctx.violation(self.name, messages.adc_not_valid(self.busy, self.word))
        return self.word | self._fill

    def write(self, addr: int, value: int) -> None:
        if addr == self.data_addr:
            self.ctx.violation(self.name, messages.adc_write_data(addr))
            return
        if addr != self.start_addr:
            raise KeyError(f"{self.name}: 0x{addr:06X} is not one of its registers")
        self.start()

    # -- conversion -----------------------------------------------------------------------------
    def start(self) -> None:
        if self.busy:
            self.ctx.violation(self.name, messages.adc_busy())
            return
        v, s = self.mux.sample_volts(self.lsb / 2)
        if s is None:
            pass                                # (a good sample: the common case)
        elif not s.enabled:
            self.ctx.violation(self.name, messages.adc_mux_off())
        elif not s.connected:
            self.ctx.violation(self.name, messages.adc_not_connected(s.input_no))
        elif not s.settled:
            self.ctx.violation(self.name, messages.adc_not_settled(
                s.since_switch_s, s.input_no, s.error_v, s.needed_s))
        if isinstance(v, float) and v - v == 0.0:                # finite: the scalar path
            word, otr = _scalar_code(v, *self._scalar)
        else:
            word, otr = volts_to_code(v, self.config.range_name, self.config.coding)
        self._pending = (word, otr)
        self.log.append((self.sched.now, self.mux.input_no, v, word, otr))
        self.busy = True
        self.dav = False
        self._set_dav_line()
        self._ev = self.sched.after(self._conv_cycles, self._done)

    def _done(self) -> None:
        self._ev = None
        self.word, self.otr = self._pending
        self.busy = False
        self.dav = True
        self._set_dav_line()

    def signal(self, name: str):
        if name not in self.SIGNALS:
            raise KeyError(f"{self.name} has no signal {name!r}")
        return functools.partial(getattr, self, name)   # (busy, dav and otr are kept as bools)
