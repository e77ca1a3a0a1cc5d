"""The inclinometer/compass on UART 2: a Precision Navigation (PNI) TCM2 in continuous output.

Protocol (PNI "TCM2.5 & TCM2.6 User Manual", DOC#1009269, which keeps the TCM2's RS-232
protocol): the standard output word

    $C<compass>P<pitch>R<roll>X<Bx>Y<By>Z<Bz>T<temp>E<error code>*<checksum><cr><lf>

- compass heading 0 to 359.9 deg, resolution 0.1 (c? command); pitch and roll in degrees,
  0.1 resolution (the manual's example `P28.4R-12.4`); Bx, By, Bz in uT with two decimals
  (`X55.11`); temperature 0.1 (`T22.3`); fields not enabled are left out (`ec=` etc.);
- error code: `E` and three hex digits, one bit per condition (the manual's Table 3): third
  digit bit 1 inclinometer out of range (E002), bit 2 magnetometer out of range (E004);
- checksum: the XOR of the bytes between `$` and `*`, two hex digits, most significant first;
- sp= sets the output rate, 1-8 Hz, default 8 Hz (TCM2.5; the TCM2 used a clock divisor);
- the heading is true or magnetic "depending on configuration" (a declination is entered).

What we had to assume (the documents at hand are silent; each is a CompassSpec setting):
- the module powers up in continuous output (go) with every field enabled, at the line
  settings of the board file's uart2 host (9600 8N1), and starts STARTUP_S after reset;
- each word describes the sensors at its sample time and its first byte leaves LATENCY_S after
  it (the computation); the bytes follow back to back;
- the model is the TCM2-50 (tilt range +-50 deg), field range +-80 uT per axis (MAG_RANGE_UT);
- the inclinometer reads the true roll/pitch plus its own error (a bias per axis and white
  noise: TILT_BIAS_DEG, TILT_NOISE_DEG); where the trace's truth is unknown (an occlusion in a
  recording) it reads the accelerometers' tilt instead;
- the distortion flag (E001 in the manual's example) is not modelled;
- where the field cannot be known (no magnetometer columns and the truth's yaw unknown, as in
  a recording's occlusions) no word is sent: the compass seems to stop, and the firmware holds
  the heading with the gyro; a magnetometer value unknown in its columns repeats the last one.
  With neither magnetometer columns nor true_yaw the compass sends nothing (the run's
  summary warns: peripherals.board.compass_warnings).

The heading comes from the trace (traces/magfield.py): its mag_x/y/z columns when it has them,
else the field a magnetometer at the compass would see for the true attitude (earth field,
the board's magnets and coils, soft iron, noise); then tilt compensation with the inclinometer,
plus the declination when the heading is true.

Faults (for tests; FAULTS): bad-checksum (the checksum is wrong), stop (nothing is sent),
garbage (random bytes instead of words), field-step (a magnet passing: the field turned by
fault_step_deg about the vertical, so the heading steps), each from fault_start_s to
fault_end_s.

The firmware sends nothing to the module (continuous output needs no command), so nothing is
answered; the device is a timestamped byte source (`bytes_until`) the board feeds to UART 2's
host end as the run goes on.
"""
from __future__ import annotations

import functools
import math
import operator
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

KIND = "tcm2"
#: sp= range and default (TCM2.5 manual, sp=)
RATE_MIN_HZ, RATE_MAX_HZ, RATE_DEFAULT_HZ = 1, 8, 8
#: our choices (module docstring)
STARTUP_S = 0.5
LATENCY_S = 0.01
TILT_RANGE_DEG = 50.0
MAG_RANGE_UT = 80.0
TILT_BIAS_DEG = (0.1, -0.1)
TILT_NOISE_DEG = 0.05
FAULTS = ("none", "bad-checksum", "stop", "garbage", "field-step")
#: temperature reported when the trace has no temp_c column (degC, our choice)
DEFAULT_TEMP_C = 20.0
#: the block's plain words computed at once (Tcm2._plain_words; off: each by _word).  Not a
#: fact of the compass: the same bytes with less work (tests/peripherals compare both ways)
WORDS_AT_ONCE = True
#: words made at a time: WORDS_FIRST, then twice as many each time up to WORDS_AHEAD (5 s, then
#: up to 50 s at 8 Hz; our choice: a short run makes few in vain, a long one shares the per-block
#: numpy calls among many words)
WORDS_FIRST = 40
WORDS_AHEAD = 400
#: the fields of the output word in order (the manual's standard output)
FIELDS = "CPRXYZTE"


@dataclass(frozen=True)
class CompassSpec:
    """The board file's [compass] table (peripherals/boardspec.py reads it)."""
    uart: str = "uart2"
    part: str = "PNI TCM2-50"
    rate_hz: int = RATE_DEFAULT_HZ
    startup_s: float = STARTUP_S
    latency_s: float = LATENCY_S
    heading: str = "true"                 # "true" (declination added) or "magnetic"
    declination_deg: float | None = None  # None: traces.magfield.EarthField's
    tilt_bias_deg: tuple = TILT_BIAS_DEG
    tilt_noise_deg: float = TILT_NOISE_DEG
    seed: int = 0
    fault: str = "none"
    fault_start_s: float = 0.0
    fault_end_s: float = 0.0
    fault_step_deg: float = 30.0
    connected: bool = True


def parse_spec(t) -> CompassSpec:
    """A boardspec _Table of the [compass] table -> CompassSpec (unknown keys are errors)."""
    kind = t.choice("kind", (KIND,))
    del kind
    spec = CompassSpec(
        uart=t.get("uart", "str", "uart2"),
        part=t.get("part", "str", CompassSpec.part),
        rate_hz=t.number("rate_hz", RATE_MIN_HZ, RATE_MAX_HZ, RATE_DEFAULT_HZ, integer=True),
        startup_s=t.number("startup_s", 0.0, 3600.0, STARTUP_S),
        latency_s=t.number("latency_s", 0.0, 1.0, LATENCY_S),
        heading=t.choice("heading", ("true", "magnetic"), "true"),
        declination_deg=t.number("declination_deg", -180.0, 180.0, None),
        tilt_noise_deg=t.number("tilt_noise_deg", 0.0, 10.0, TILT_NOISE_DEG),
        seed=t.number("seed", 0, 2 ** 32 - 1, 0, integer=True),
        fault=t.choice("fault", FAULTS, "none"),
        fault_start_s=t.number("fault_start_s", 0.0, None, 0.0),
        fault_end_s=t.number("fault_end_s", 0.0, None, 0.0),
        fault_step_deg=t.number("fault_step_deg", -180.0, 180.0, 30.0),
        connected=t.get("connected", "bool", True),
    )
    t.done()
    return spec


def checksum(body: bytes) -> int:
    """XOR of the bytes between '$' and '*' (the manual's NMEA checksum)."""
    return functools.reduce(operator.xor, body, 0)


def sentence(heading_deg, pitch_deg, roll_deg, b_ut, temp_c, error: int,
             bad_checksum: bool = False) -> bytes:
    """One standard output word, every field enabled."""
    h = round(heading_deg % 360.0, 1)
    if h >= 360.0:
        h = 0.0
    body = (f"C{h:.1f}P{pitch_deg:.1f}R{roll_deg:.1f}X{b_ut[0]:.2f}Y{b_ut[1]:.2f}"
            f"Z{b_ut[2]:.2f}T{temp_c:.1f}E{error:03X}").encode("ascii")
    x = checksum(body) ^ (0x55 if bad_checksum else 0)
    return b"$" + body + b"*" + f"{x:02X}".encode("ascii") + b"\r\n"


class Tcm2:
    """The module at the far end of `spec.uart`, reading `trace` (a traces.format.Trace with the
    columns `columns_wanted` names; time 0 = the trace's first sample, as the board's)."""

    def __init__(self, spec: CompassSpec, trace, field_model=None):
        from traces.magfield import BoardField
        from traces.rng import Rng
        self.spec = spec
        self.trace = trace
        self.field = field_model or BoardField()
        self.declination = (self.field.earth.declination_deg if spec.declination_deg is None
                            else spec.declination_deg)
        self._rng = Rng(spec.seed, "tcm2")
        self._fault_rng = Rng(spec.seed, "tcm2 fault")
        self._k = 0                         # the next word to make
        self._ahead: list = []              # words made, not all handed out: from _i on
        self._i = 0
        self._block = 0                     # words made last time (WORDS_FIRST, WORDS_AHEAD)
        self._period = Fraction(1, int(spec.rate_hz))
        self._startup = Fraction(str(spec.startup_s))
        self._latency = Fraction(str(spec.latency_s))
        self._fault = (Fraction(str(spec.fault_start_s)), Fraction(str(spec.fault_end_s)))
        self._t0 = float(trace.t[0]) if trace is not None else 0.0
        self._t_end = float(trace.t[-1]) if trace is not None else 0.0
        self.sentences = 0
        self._last_b = None

    @staticmethod
    def columns_wanted() -> tuple[str, ...]:
        from traces.format import ATTITUDE_COLUMNS, MAG_COLUMNS
        return (*ATTITUDE_COLUMNS, *MAG_COLUMNS, "temp_c")

    def sample_time(self, k: int) -> Fraction:
        """Emulated time of the k-th word's sample (exact); its first byte is latency_s later."""
        # startup a/b + k/rate = (a rate + k b) / (b rate): one Fraction made, not two
        a, b, rate = self._startup.numerator, self._startup.denominator, self._period.denominator
        return Fraction(a * rate + k * b, b * rate)

    def bytes_until(self, t_end: float) -> list[tuple[Fraction, int]]:
        """The (time, byte) items of every word whose first byte is due before t_end (s), not
        given before; a word's bytes share its time (the host end sends them back to back)."""
        return [(t, b) for t, word in self.words_until(t_end) for b in word]

    def words_until(self, t_end: float) -> list[tuple[Fraction, bytes]]:
        """bytes_until by word: (time, the word's bytes), each word not empty.  The words are
        made a block at a time (WORDS_FIRST, WORDS_AHEAD) (numpy over their sample times; the same values however the
        run is cut: the noise is one stream, the words one sequence) and handed out as they fall
        due."""
        if self.trace is None:
            return []
        out: list[tuple[Fraction, bytes]] = []
        t_end = Fraction(t_end)             # exact, as comparing with the float is; converted once
        while True:
            if self._i == len(self._ahead):
                self._block = min(WORDS_AHEAD, max(WORDS_FIRST, 2 * self._block))
                self._ahead, self._i = self._make_words(self._block), 0
                if not self._ahead:
                    return out
            t_send, word, is_sentence = self._ahead[self._i]
            if t_send >= t_end:
                return out
            self._i += 1
            self.sentences += is_sentence
            if word:
                out.append((t_send, word))

    def _make_words(self, most: int) -> list[tuple[Fraction, bytes, bool]]:
        """The next `most` words (fewer at the trace's end) as (send time, bytes, a standard
        word: not garbage); b"" where none is sent."""
        # the k-th sample at (a rate + k b) / (b rate) s (sample_time), in integers: its float is
        # the same correctly rounded quotient as the Fraction's, and the word's send time, that
        # plus the latency c / d, is made as one Fraction
        a, b, rate = self._startup.numerator, self._startup.denominator, self._period.denominator
        c, d = self._latency.numerator, self._latency.denominator
        den = b * rate
        nums = []
        ts_list = []
        k = self._k
        while len(nums) < most:
            num = a * rate + (k + len(nums)) * b
            ts = num / den
            if self._t0 + ts > self._t_end:
                break
            nums.append(num)
            ts_list.append(ts)
        if not nums:
            return []
        self._k += len(nums)
        s = self.spec
        ts = np.array(ts_list)
        # drawn for every word, faults or not (a stream gives the same numbers however cut)
        noise = self._rng.normal(size=(len(nums), 5))
        # (a block may reach past the run's end, onto a trace's last rows, where a repeated time
        # makes 0/0: those words are NaN and never sent, as they would not be made at all)
        with np.errstate(invalid="ignore", divide="ignore"):
            v = self._values(ts)
            # the field model's body field of every word at once (the same numbers as one at a
            # time: elementwise numpy; a word that falls back to the accelerometers' tilt computes
            # its own in _word)
            v["b_model"] = None if v["mag"] is not None else self.field.body_field(
                np.radians(v["roll"]), np.radians(v["pitch"]), np.radians(v["yaw"]), v["f_g"],
                noise[:, :3])
        # what every word reads, as Python floats, once per block (the same values)
        v["b_list"] = (v["mag"] if v["mag"] is not None else v["b_model"]).tolist()
        for name in ("roll", "pitch", "yaw", "temp"):
            v[name + "_list"] = v[name].tolist()
        faults = s.fault != "none"
        plain, heading, pitch_i, roll_i, temp, err = self._plain_words(v, noise) \
            if WORDS_AT_ONCE else ([False] * len(nums),) + (None,) * 5
        b_list = v["b_list"]
        out = []
        send_den = den * d
        for j, num in enumerate(nums):
            in_fault = faults and self._fault[0] <= Fraction(num, den) < self._fault[1]
            if plain[j] and not in_fault:
                b = self._last_b = b_list[j]
                word = sentence(heading[j], pitch_i[j], roll_i[j], b, temp[j], err[j])
            else:
                word = self._word(j, v, noise[j], in_fault)
            garbage = in_fault and s.fault == "garbage"
            out.append((Fraction(num * d + c * den, send_den), word, bool(word) and not garbage))
        return out

    # -- the words ------------------------------------------------------------------------------
    def _column_at(self, name: str, x: np.ndarray, wrap: bool = False) -> np.ndarray:
        """Column `name` at trace times x (ascending), linear between its samples (wrap: an
        angle in degrees, the short way round); NaN where unknown or absent."""
        tr = self.trace
        if name not in tr.columns:         # (not Trace.has: that scans the whole column)
            return np.full(len(x), np.nan)
        t = tr.t
        lo = max(int(np.searchsorted(t, x[0], side="right")) - 1, 0)
        hi = min(int(np.searchsorted(t, x[-1], side="right")) + 1, len(t) - 1)
        tt = np.asarray(t[lo:hi + 1], dtype=np.float64)
        cc = np.asarray(tr.columns[name][lo:hi + 1], dtype=np.float64)
        i = np.clip(np.searchsorted(tt, x, side="right") - 1, 0, len(tt) - 2)
        a, b = cc[i], cc[i + 1]
        if wrap:
            b = a + ((b - a + 180.0) % 360.0 - 180.0)
        f = (x - tt[i]) / (tt[i + 1] - tt[i])
        return a + (b - a) * f

    def _values(self, ts: np.ndarray) -> dict:
        """What the words of these sample times need: the specific force (g), the truth, the
        field (uT; the trace's columns or the model's), the temperature."""
        from traces import sensors as S
        from traces.format import MAG_COLUMNS
        x = self._t0 + ts
        f_g = np.stack([S.acc_g(self._column_at(c, x)) for c in ("acc_x", "acc_y", "acc_z")],
                       axis=1)
        v = {"f_g": f_g, "roll": self._column_at("true_roll", x),
             "pitch": self._column_at("true_pitch", x),
             "yaw": self._column_at("true_yaw", x, wrap=True),
             "temp": self._column_at("temp_c", x)}
        v["mag"] = np.stack([self._column_at(c, x) for c in MAG_COLUMNS], axis=1) \
            if all(c in self.trace.columns for c in MAG_COLUMNS) else None
        return v

    def _plain_words(self, v: dict, noise) -> tuple[list, ...]:
        """What _word computes for the block's plain words - the tilt known, the field finite,
        the heading's truth known or the field from the trace - for all of them at once, with the
        same operations in the same order (elementwise numpy: the same numbers): which words are
        plain, and their heading, pitch, roll, temperature and error bits, as lists."""
        from traces.magfield import tilt_compensated_heading
        s = self.spec
        roll, pitch = v["roll"], v["pitch"]
        b = v["mag"] if v["mag"] is not None else v["b_model"]
        with np.errstate(invalid="ignore"):
            plain = np.isfinite(roll) & np.isfinite(pitch) & np.all(np.isfinite(b), axis=1)
            if v["mag"] is None:
                plain &= np.isfinite(v["yaw"])
            roll_i = roll + s.tilt_bias_deg[0] + s.tilt_noise_deg * noise[:, 3]
            pitch_i = pitch + s.tilt_bias_deg[1] + s.tilt_noise_deg * noise[:, 4]
            heading = np.degrees(tilt_compensated_heading(b, np.radians(roll_i),
                                                          np.radians(pitch_i)))
            if s.heading == "true":
                heading = heading + self.declination
            err = np.where((np.abs(roll_i) > TILT_RANGE_DEG) | (np.abs(pitch_i) > TILT_RANGE_DEG),
                           0x002, 0) | np.where(np.any(np.abs(b) > MAG_RANGE_UT, axis=1), 0x004, 0)
        temp = v["temp"]
        temp = np.where(np.isfinite(temp), temp, DEFAULT_TEMP_C)
        return (plain.tolist(), heading.tolist(), pitch_i.tolist(), roll_i.tolist(),
                temp.tolist(), err.tolist())

    def _word(self, j: int, v: dict, noise, in_fault: bool) -> bytes:
        from traces.magfield import tilt_compensated_heading
        s = self.spec
        if in_fault and s.fault == "stop":
            return b""
        if in_fault and s.fault == "garbage":
            n = int(self._fault_rng.uniform(low=20, high=60))
            return bytes(int(x) for x in self._fault_rng.uniform(size=n, low=0, high=256))
        f_g = v["f_g"][j]
        roll, pitch, yaw = v["roll_list"][j], v["pitch_list"][j], v["yaw_list"][j]
        tilt_from_acc = not math.isfinite(roll) or not math.isfinite(pitch)
        if tilt_from_acc:
            roll = math.degrees(math.atan2(-f_g[1], -f_g[2]))
            pitch = math.degrees(math.atan2(f_g[0], math.hypot(f_g[1], f_g[2])))
        if v["mag"] is None and not math.isfinite(yaw):
            return b""                         # truth unknown here (an occlusion): no word
        if v["mag"] is None and tilt_from_acc:
            r = np.radians
            b = self.field.body_field(r(roll), r(pitch), r(yaw), f_g, noise[:3]).tolist()
        else:                                  # the block's row (the trace's or the model's)
            b = v["b_list"][j]
        if not all(map(math.isfinite, b)):
            if self._last_b is None:
                return b""
            b = self._last_b
        self._last_b = b
        roll_i = roll + s.tilt_bias_deg[0] + s.tilt_noise_deg * noise[3]
        pitch_i = pitch + s.tilt_bias_deg[1] + s.tilt_noise_deg * noise[4]
        heading = math.degrees(float(tilt_compensated_heading(b, math.radians(roll_i),
                                                              math.radians(pitch_i))))
        if s.heading == "true":
            heading += self.declination
        if in_fault and s.fault == "field-step":
            heading += s.fault_step_deg
        err = 0
        if abs(roll_i) > TILT_RANGE_DEG or abs(pitch_i) > TILT_RANGE_DEG:
            err |= 0x002
        if not all(abs(x) <= MAG_RANGE_UT for x in b):
            err |= 0x004
        temp = v["temp_list"][j]
        if not math.isfinite(temp):
            temp = DEFAULT_TEMP_C
        return sentence(heading, pitch_i, roll_i, b, temp, err,
                        bad_checksum=in_fault and s.fault == "bad-checksum")
