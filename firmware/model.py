"""Reference model of the IMU firmware: the paper's algorithm, tick by tick, in double precision.

The board's firmware (C31 assembly) does exactly what `run_model` does, in the same order, with the
same constants (read from `firmware/constants.asm`, the one place they live), in C3x single
precision.  Tests compare the emulated firmware's serial frames with `model_frames`.

One tick (100 Hz), inputs: six converter codes in channel order acc_x, acc_y, acc_z, gyro_x,
gyro_y, gyro_z.  Every state variable starts at zero.  Angles are kept in radians.

 1. volts   v = (code - ADC_ZERO_CODE) * ADC_LSB_V  (exact in single precision: 12-bit integer
            times 5 * 2^-11); this is the converter's code centre, see `code_to_volts`.
 2. accel   a = v * acc_g_per_v  (g; 1/2.5 V/g, Table 1; accelerometers are not debiased, 4.2.1).
 3. static  per channel, in 32-bit integers (so firmware and model agree bit for bit):
            d = (code - code_prev) << DERIV_FRAC_BITS  (code_prev = code on tick 0),
            D += (d - D) >> DERIV_SHIFT  (an arithmetic shift: floor, like C3x ASH),
            cnt = min(cnt + 1, STATIC_TICKS) if |D| <= band else 0; static = cnt >= STATIC_TICKS;
            the accelerometer (gyro) class is static when all three of its channels are.
 4. Aa      eq. (5): roll_a = -asin(lim(a_y)), pitch_a = asin(lim(a_x)), lim() clips to +-1 g;
            the ACC_LIMITED status bit compares |v| > acc_limit_v (exact volts, same in SP).
 5. Aaf     eq. (6): Aaf = one_minus_tt * Aa + TT * Aaf.
 6. while calibrating (tick < CAL_TICKS): gsum += v (gyros; exact in single: a sum of 450 values
            on a 5 * 2^-11 grid below 5 V stays below 2^24 grid steps); roll/pitch = Ag = Aaf;
            Agf, yaw, rates, acceleration, velocity, position stay 0; on the last calibration
            tick bias = gsum * cal_recip.
    after:  w = (v - bias) * gyro_rad_per_v (rad/s);
            eq. (4) with the previous tick's roll r, pitch p:
              t = wy sin r + wz cos r;  c = cos p held to |c| >= COS_PITCH_MIN;  ic = 1/c
              roll' = wx + sin p * ic * t;  pitch' = wy cos r - wz sin r;  yaw' = t * ic
            trapezoidal integration: dAg = (rate + rate_prev) * half_dt, rate_prev = rate.
            (Trapezoid, not rectangle: a right-endpoint sum leads the true angle by half a tick,
            0.24 deg at the robot profile's 48 deg/s; the trapezoid is exact for rates linear
            over the tick and costs one add per axis.)
            eq. (6): Agf = TT * (dAg + Agf)   [= TT (Ag[k]-Ag[k-1]) + TT Agf[k-1] with the
            gyro's own increment, so resets of Ag never inject a step into Agf]
            Table 4 (roll and pitch; `switching=False` gives the complementary filter alone):
              accel static, gyro static   Ag = Aaf                 (reset from the accelerometers)
              accel static, gyro dynamic  as static/static if SD_AS_SS else as dynamic/dynamic
              accel dynamic, gyro static  Ag = Ag + dAg            (gyro alone); if DS_RESEED
                                          also Aaf = Ag - Agf
              accel dynamic, gyro dynamic Ag = Agf + Aaf           (complementary filter)
            roll, pitch = Ag (Ang = Ag in every row); yaw = yaw + dAg_yaw (gyro alone), wrapped
            to [-pi, pi) by one conditional add/subtract of 2 pi.
 7. eq. (1)-(3): C = DCM(roll, pitch, yaw) (body to reference, Z-Y-X); f = C a; f_z += 1 (g);
            acc = f * G_MPS2; vel += (acc + acc_prev) * half_dt; pos += (vel + vel_prev) * half_dt
            (only after calibration; the reference frame is north-east-down with north = the
            heading at the end of calibration, so x/y/z = surge/sway/heave of the start heading).
 8. frame   on ticks n with n % FRAME_DIVISOR == 0 (see firmware/frames.py).

The enhanced estimator (`run_model(codes, estimator="enhanced")`, class EnhancedState, constants
in firmware/enhanced.asm) replaces step 6's roll/pitch copy and Table 4's roll and pitch; every
other step is the same.

Single precision: the places where C3x 32-bit floats could matter are marked "SP:" below.  The
largest is any long-running accumulator (yaw, Ag in the gyro-only row, velocity, position): a
32-bit store truncates (floors) the 40-bit register, a bias of half an ulp per tick (yaw near
180 deg: 1.2e-7 rad per tick, about 0.4 deg in 10 min; measured with every operation truncated:
0.02 deg over the turn profile's minute at 90 deg); the firmware should RND before storing
accumulators, or keep them in extended registers.  Roll and pitch agree within 0.0003 deg.

The math is sin, cos, asin and reciprocals (tan p = sin p * (1/cos p)); no sqrt is needed.  The
only divisions are the reciprocals listed in `Derived`, computed once at start-up, and 1/cos p per
tick.  Speed: `run_model` is a plain Python loop over ticks (hot path: about 12 us per tick; keep
it free of numpy scalar arithmetic, which is several times slower than `math`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from firmware import frames as fr
from firmware.constants import (CONSTANTS_PATH, ESTIMATORS, Constants,  # noqa: F401 - its API
                                ConstantsError, read_constants)

#: the enhanced estimator's constants (read only by the enhanced variant, ESTIMATOR = 1)
ENHANCED_CONSTANTS_PATH = Path(__file__).with_name("enhanced.asm")

CHANNELS = ("acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z")

#: Table 4 rows, the value of result["mode"]
MODE_SS, MODE_SD, MODE_DS, MODE_DD = 0, 1, 2, 3
MODE_NAMES = {MODE_SS: "accel static, gyro static", MODE_SD: "accel static, gyro dynamic",
              MODE_DS: "accel dynamic, gyro static", MODE_DD: "accel dynamic, gyro dynamic"}


class ModelError(ValueError):
    """Bad input to the model (message names the row/column)."""


# --------------------------------------------------------------------------------------------
# parameters
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Derived:
    """Constants the firmware computes once at start-up, in this order (one SP op each):
    dt = recip(float(TICK_HZ)); half_dt = dt * 0.5; one_minus_tt = 1.0 - TT;
    acc_g_per_v = recip(ACC_SCALE_V_PER_G); rad_per_deg = PI * recip(180.0);
    deg_per_rad = 180.0 * recip(PI); gyro_rad_per_v = recip(GYRO_SCALE_V_PER_DPS) * rad_per_deg;
    cal_recip = recip(float(CAL_TICKS)); two_pi = PI + PI;
    acc_limit_v = ACC_LIMIT_G * ACC_SCALE_V_PER_G (2.5 V: exact, so the ACC_LIMITED flag, which
    compares |volts| > acc_limit_v, is the same in single and double precision)."""
    dt: float
    half_dt: float
    one_minus_tt: float
    acc_g_per_v: float
    rad_per_deg: float
    deg_per_rad: float
    gyro_rad_per_v: float
    cal_recip: float
    two_pi: float
    acc_limit_v: float


@dataclass(frozen=True)
class ModelParams:
    """The algorithm's settings.  `from_constants()` reads them from constants.asm; tests vary
    them with dataclasses.replace().  `switching` is a model-only switch: False runs the
    complementary filter of eq. (6) alone (no Table 4), the baseline of the shuttle target."""
    tick_hz: int
    cal_ticks: int
    static_ticks: int
    adc_zero_code: int
    adc_code_mask: int
    sd_as_ss: bool
    ds_reseed: bool
    frame_divisor: int
    adc_lsb_v: float
    acc_scale_v_per_g: float
    gyro_zero_v: float
    gyro_scale_v_per_dps: float
    tt: float
    acc_limit_g: float
    g_mps2: float
    pi: float
    cos_pitch_min: float
    deriv_shift: int
    deriv_frac_bits: int
    acc_band_fp: int
    gyro_band_fp: int
    switching: bool = True

    @classmethod
    def from_constants(cls, consts: Constants | None = None) -> "ModelParams":
        c = consts if consts is not None else read_constants()
        kw = {}
        for f in fields(cls):
            if f.name == "switching":
                continue
            name = f.name.upper()
            try:
                value = c[name]
            except KeyError:
                raise ConstantsError(f"{c.path}: missing constant {name}") from None
            if f.type == "bool":
                value = bool(value)
            kw[f.name] = value
        return cls(**kw)

    def derived(self) -> Derived:
        dt = 1.0 / float(self.tick_hz)
        rad_per_deg = self.pi * (1.0 / 180.0)
        return Derived(
            dt=dt, half_dt=dt * 0.5, one_minus_tt=1.0 - self.tt,
            acc_g_per_v=1.0 / self.acc_scale_v_per_g,
            rad_per_deg=rad_per_deg, deg_per_rad=180.0 * (1.0 / self.pi),
            gyro_rad_per_v=(1.0 / self.gyro_scale_v_per_dps) * rad_per_deg,
            cal_recip=1.0 / float(self.cal_ticks), two_pi=self.pi + self.pi,
            acc_limit_v=self.acc_limit_g * self.acc_scale_v_per_g)


_DEFAULT_PARAMS: ModelParams | None = None


def default_params() -> ModelParams:
    global _DEFAULT_PARAMS
    if _DEFAULT_PARAMS is None:
        _DEFAULT_PARAMS = ModelParams.from_constants()
    return _DEFAULT_PARAMS


# --------------------------------------------------------------------------------------------
# converter codes
# --------------------------------------------------------------------------------------------
def code_to_volts(code, lsb_v: float, zero_code: int):
    """Volts at the centre of converter code(s): (code - zero_code) * lsb_v.

    The inverse of the AD1671's transfer function (peripherals.ad1671.volts_to_code): for a
    bipolar range of +-FS in offset binary the data sheet's code is floor((V + FS)/LSB + 1/2),
    so code c spans [(c - 1/2) LSB - FS, (c + 1/2) LSB - FS) and its centre is (c - 2^11) LSB for
    FS = 2^11 LSB.  This is the expression the firmware evaluates (exact in single precision)."""
    return (np.asarray(code, dtype=np.float64) - zero_code) * lsb_v


def board_adc(board_path=None) -> tuple[str, str]:
    """(range_name, coding) of the converter in a board file (default: the paper's board,
    peripherals/boards/imu1996.toml): the converter's settings live there, not here."""
    from peripherals import boardspec  # noqa: PLC0415 - another part; imported where used
    spec = boardspec.load_board(board_path) if board_path else boardspec.load_board()
    for dev in spec.devices.values():
        if dev.kind == "ad1671":
            return dev.config.range_name, dev.config.coding
    raise ModelError(f"{spec.path}: the board has no AD1671 converter")


def codes_from_volts(t, volts: dict, tick_times, channel_offset_s: float = 20e-6,
                     range_name: str | None = None, coding: str | None = None):
    """Converter codes for a trace without the emulator: each channel linearly interpolated at
    tick_time + i * channel_offset_s (i = channel index, the multiplexer's scan order) and put
    through peripherals.ad1671.volts_to_code (the board's range and coding unless given).
    Returns (codes N x 6 int64, otr N x 6 bool)."""
    from peripherals import ad1671  # noqa: PLC0415 - another part; imported where used
    if range_name is None or coding is None:
        r, c = board_adc()
        range_name = range_name or r
        coding = coding or c
    t = np.asarray(t, dtype=np.float64)
    tick_times = np.asarray(tick_times, dtype=np.float64)
    n = len(tick_times)
    codes = np.zeros((n, 6), dtype=np.int64)
    otr = np.zeros((n, 6), dtype=bool)
    for i, name in enumerate(CHANNELS):
        ts = tick_times + i * channel_offset_s
        if n and (ts[0] < t[0] or ts[-1] > t[-1]):
            raise ModelError(f"channel {name}: sample times {ts[0]:.6f}..{ts[-1]:.6f} s outside "
                             f"the trace's {t[0]:.6f}..{t[-1]:.6f} s")
        v = np.interp(ts, t, np.asarray(volts[name], dtype=np.float64))
        codes[:, i], otr[:, i] = ad1671.volts_to_code(v, range_name, coding)
    return codes, otr


def codes_from_trace(trace, tick_hz: int | None = None, channel_offset_s: float = 20e-6,
                     seconds: float | None = None):
    """(tick_times, codes, otr) for a traces.format.Trace: ticks every 1/tick_hz from the
    trace's first sample, as many as fit with the last channel's offset."""
    tick_hz = tick_hz or default_params().tick_hz
    t = trace.t
    span = t[-1] - t[0] - 5 * channel_offset_s
    if seconds is not None:
        span = min(span, seconds)
    n = int(math.floor(span * tick_hz + 1e-9)) + 1
    tick_times = t[0] + np.arange(n) / tick_hz
    volts = {name: trace.channel(name) for name in CHANNELS}
    codes, otr = codes_from_volts(t, volts, tick_times, channel_offset_s)
    return tick_times, codes, otr


# --------------------------------------------------------------------------------------------
# the model
# --------------------------------------------------------------------------------------------
def _check_codes(codes, p: ModelParams) -> np.ndarray:
    arr = np.asarray(codes)
    if arr.ndim != 2 or arr.shape[1] != 6:
        raise ModelError(f"codes: expected an N x 6 array (channels {', '.join(CHANNELS)}), "
                         f"got shape {arr.shape}")
    if arr.shape[0] == 0:
        raise ModelError("codes: no ticks")
    if not np.issubdtype(arr.dtype, np.integer):
        if not np.all(np.isfinite(arr)) or not np.all(arr == np.round(arr)):
            bad = np.argwhere(~np.isfinite(arr) | (arr != np.round(arr)))[0]
            raise ModelError(f"codes: row {bad[0]}, column {bad[1]} ({CHANNELS[bad[1]]}): "
                             f"{float(arr[bad[0], bad[1]])!r} is not an integer code")
    arr = arr.astype(np.int64)
    out = (arr < 0) | (arr > p.adc_code_mask)
    if out.any():
        bad = np.argwhere(out)[0]
        raise ModelError(f"codes: row {bad[0]}, column {bad[1]} ({CHANNELS[bad[1]]}): code "
                         f"{arr[bad[0], bad[1]]} outside 0..{p.adc_code_mask}")
    return arr


def _per_tick_flags(flags, n: int, name: str, width: int) -> np.ndarray:
    """Optional per-tick input flags -> bool array of shape (n,) (any over the width)."""
    if flags is None:
        return np.zeros(n, dtype=bool)
    arr = np.asarray(flags, dtype=bool)
    if arr.shape[0] != n or (arr.ndim == 2 and arr.shape[1] != width) or arr.ndim > 2:
        raise ModelError(f"{name}: expected {n} rows" + (f" x {width}" if width > 1 else "")
                         + f", got shape {arr.shape}")
    return arr.any(axis=1) if arr.ndim == 2 else arr


def static_detect(codes: np.ndarray, p: ModelParams):
    """Step 3: per-channel static flags (N x 6 bool) and the filtered derivatives D (N x 6, in
    LSB per tick: the fixed-point value / 2^DERIV_FRAC_BITS).  Integer arithmetic throughout;
    Python's >> on negative ints is a floor, as the C3x's arithmetic shift."""
    n = len(codes)
    shift = p.deriv_shift
    frac = p.deriv_frac_bits
    bands = [p.acc_band_fp] * 3 + [p.gyro_band_fp] * 3
    need = p.static_ticks
    rows = codes.tolist()
    prev = rows[0][:]                  # tick 0: code_prev = code, so d = 0
    dd = [0] * 6
    cnt = [0] * 6
    st_rows = [[False] * 6 for _ in range(n)]
    d_rows = [[0] * 6 for _ in range(n)]
    for t in range(n):
        row = rows[t]
        srow = st_rows[t]
        drow = d_rows[t]
        for i in range(6):
            dv = dd[i] + ((((row[i] - prev[i]) << frac) - dd[i]) >> shift)
            dd[i] = dv
            if -bands[i] <= dv <= bands[i]:
                if cnt[i] < need:
                    cnt[i] += 1
            else:
                cnt[i] = 0
            srow[i] = cnt[i] >= need
            drow[i] = dv
        prev = row
    return np.array(st_rows, dtype=bool), np.array(d_rows, dtype=np.float64) / (1 << frac)


def euler_rates(wx: float, wy: float, wz: float, sr: float, cr: float, sp: float, cp: float,
                cos_min: float) -> tuple[float, float, float]:
    """Eq. (4): Euler angle rates from body rates (rad/s), given sin/cos of roll and pitch.
    cos(pitch) is held to |c| >= cos_min (sign kept; 0 counts as positive); tan(pitch) is
    sin(pitch) * (1/c), so the only division is one reciprocal."""
    c = cp
    if c >= 0.0:
        if c < cos_min:
            c = cos_min
    elif c > -cos_min:
        c = -cos_min
    ic = 1.0 / c                           # the firmware's reciprocal routine
    tq = wy * sr + wz * cr
    return wx + sp * ic * tq, wy * cr - wz * sr, tq * ic


def body_to_reference(sr: float, cr: float, sp: float, cp: float, sy: float, cy: float,
                      bx: float, by: float, bz: float) -> tuple[float, float, float]:
    """Eqs. (1)-(2): C_b^r (C_r^b = C_yaw C_pitch C_roll transposed, Z-Y-X Euler angles) applied
    to a body-frame vector.  Rows of C_b^r:
      [cy cp,  cy sp sr - sy cr,  cy sp cr + sy sr]
      [sy cp,  sy sp sr + cy cr,  sy sp cr - cy sr]
      [-sp,    cp sr,             cp cr           ]"""
    return (cy * cp * bx + (cy * sp * sr - sy * cr) * by + (cy * sp * cr + sy * sr) * bz,
            sy * cp * bx + (sy * sp * sr + cy * cr) * by + (sy * sp * cr - cy * sr) * bz,
            -sp * bx + cp * sr * by + cp * cr * bz)


class EnhancedState:
    """The enhanced roll/pitch estimator (firmware/enhanced.asm documents it and holds its
    constants; imu.asm's `est` routine does exactly this, in this order, in single precision).
    `step` runs once per tick after the paper's steps 1-7 and returns (roll, pitch) in rad."""

    def __init__(self, d: Derived, consts: Constants | None = None):
        c = consts if consts is not None else read_constants(ENHANCED_CONSTANTS_PATH)
        self.rest_ticks = c["EST_REST_TICKS"]
        self.klp, self.kp, self.acc_slope = c["EST_KLP"], c["EST_KP"], c["EST_ACC_SLOPE"]
        self.kp_hi, self.hi_slope, self.decay = c["EST_KP_HI"], c["EST_HI_SLOPE"], c["EST_DECAY"]
        self.rate_slope, self.kp_rest = c["EST_RATE_SLOPE"], c["EST_KP_REST"]
        self.kb_rest, self.a_min2 = c["EST_KB_REST"], c["EST_A_MIN2"]
        self.kf, self.kp_f = c["EST_KF"], c["EST_KP_F"]
        # derived at start-up (the firmware's order): the rest bands squared
        self.rest_w2 = c["EST_REST_W"] * c["EST_REST_W"]
        self.rest_a2 = c["EST_REST_A"] * c["EST_REST_A"]
        self.omt, self.dt = d.one_minus_tt, d.dt
        self.u = [0.0, 0.0, -1.0]
        self.f = [0.0, 0.0, 0.0]
        self.alp = [0.0, 0.0, 0.0]
        self.wlp = [0.0, 0.0, 0.0]
        self.eb = [0.0, 0.0, 0.0]
        self.wprev = [0.0, 0.0, 0.0]
        self.devf = 0.0
        self.cnt = 0
        self.rest = False
        self.ka = self.kf_gain = 0.0

    def _towards(self, v) -> list:
        """(v / |v|) x u, the rate that turns u towards v (0 when |v|^2 < EST_A_MIN2)."""
        u = self.u
        n2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
        if n2 < self.a_min2:
            return [0.0, 0.0, 0.0]
        s = 1.0 / math.sqrt(n2)
        a0, a1, a2 = v[0] * s, v[1] * s, v[2] * s
        return [a1 * u[2] - a2 * u[1], a2 * u[0] - a0 * u[2], a0 * u[1] - a1 * u[0]]

    def _rotate(self, x, w) -> None:
        """x += (x x w) dt: a body-axes vector fixed in space, turned by the body rate w."""
        d0 = x[1] * w[2] - x[2] * w[1]
        d1 = x[2] * w[0] - x[0] * w[2]
        d2 = x[0] * w[1] - x[1] * w[0]
        x[0] = x[0] + d0 * self.dt
        x[1] = x[1] + d1 * self.dt
        x[2] = x[2] + d2 * self.dt

    def step(self, calibrating: bool, a, w, ds: bool, pi: float) -> tuple[float, float]:
        """a: accelerations (g), w: body rates (rad/s, the paper's calibrated bias removed;
        unused while calibrating), ds: the paper's "accelerometers dynamic, gyros static" row."""
        alp, u, f = self.alp, self.u, self.f
        g = self.omt if calibrating else self.klp
        for i in range(3):
            alp[i] = alp[i] + (a[i] - alp[i]) * g
        if calibrating:
            for i in range(3):
                f[i] = a[i]
            m2 = alp[0] * alp[0] + alp[1] * alp[1] + alp[2] * alp[2]
            if m2 > 0.0:
                s = 1.0 / math.sqrt(m2)
                for i in range(3):
                    u[i] = alp[i] * s
        else:
            wlp, eb = self.wlp, self.eb
            wc = [w[i] - eb[i] for i in range(3)]
            for i in range(3):
                wlp[i] = wlp[i] + (wc[i] - wlp[i]) * self.klp
            r2 = wlp[0] * wlp[0] + wlp[1] * wlp[1] + wlp[2] * wlp[2]
            d0, d1, d2 = a[0] - alp[0], a[1] - alp[1], a[2] - alp[2]
            q2 = d0 * d0 + d1 * d1 + d2 * d2
            if r2 < self.rest_w2 and q2 < self.rest_a2:
                if self.cnt < self.rest_ticks:
                    self.cnt += 1
            else:
                self.cnt = 0
            rest = self.cnt >= self.rest_ticks
            # f: the specific force low-passed in the inertial frame (turned with the gyros)
            self._rotate(f, wc)
            for i in range(3):
                f[i] = f[i] + (a[i] - f[i]) * self.kf
            n2 = a[0] * a[0] + a[1] * a[1] + a[2] * a[2]
            na = math.sqrt(n2)
            dev = abs(na - 1.0)
            wa = max(0.0, 1.0 - self.acc_slope * dev)
            wn = math.sqrt(wc[0] * wc[0] + wc[1] * wc[1] + wc[2] * wc[2])
            ww = max(0.0, 1.0 - self.rate_slope * wn)
            self.devf = self.devf * self.decay
            if dev > self.devf:
                self.devf = dev
            hi = max(0.0, 1.0 - self.hi_slope * self.devf)
            ka = (self.kp * wa + self.kp_hi * hi) * ww
            kf = self.kp_f * ww
            if ds:
                ka = kf = 0.0
            if rest:
                if ka < self.kp_rest:
                    ka = self.kp_rest
                for i in range(3):
                    eb[i] = eb[i] + wlp[i] * self.kb_rest
            self.rest, self.ka, self.kf_gain = rest, ka, kf
            ea = self._towards(a)
            ef = self._towards(f)
            wp = self.wprev
            r = [(wc[i] + wp[i]) * 0.5 + ka * ea[i] + kf * ef[i] for i in range(3)]
            self.wprev = wc
            self._rotate(u, r)
            s = (3.0 - (u[0] * u[0] + u[1] * u[1] + u[2] * u[2])) * 0.5   # back to |u| = 1
            for i in range(3):
                u[i] = u[i] * s
        pitch = math.asin(min(1.0, max(-1.0, u[0])))
        c2 = u[1] * u[1] + u[2] * u[2]
        if c2 > 0.0:
            roll = math.asin(min(1.0, max(-1.0, -u[1] * (1.0 / math.sqrt(c2)))))
            if u[2] > 0.0:                                  # upside down: the other half
                roll = (pi - roll) if roll >= 0.0 else (-pi - roll)
        else:
            roll = 0.0
        return roll, pitch


def run_model(codes, params: ModelParams | None = None, otr=None, uart2_overrun=None,
              compass=None, estimator: str = "paper") -> dict:
    """Run the firmware's algorithm on converter codes (N x 6, channel order CHANNELS).

    compass: optional N byte strings, what UART 2 brought before each tick's timer interrupt
    (firmware.heading.arrivals_per_tick); the heading is then fused with the compass as the
    firmware does (firmware/heading.py) and the frames become compass frames once a word came.

    otr: optional N x 6 (or N) out-of-range flags from the converter; uart2_overrun: optional N
    flags (an overrun seen on UART 2 during that tick).  Returns a dict of per-tick arrays:
    t (s, tick n at n * dt), roll/pitch/yaw (deg), roll_rate/pitch_rate/yaw_rate (deg/s),
    Ag/Aa/Agf/Aaf (N x 2: roll, pitch; deg), mode (MODE_*), acc_static, gyro_static (N bool),
    static (N x 6 bool), D (N x 6), calibrating (N bool), acc_limited (N bool), gyro_bias_v
    (3 volts, NaN until calibrated), acc/vel/pos (N x 3, m/s^2, m/s, m: surge, sway, heave in
    the reference frame), status (N int: the frame status word had a frame been sent after that
    tick, sticky bits covering that tick only), and frames (list of bytes, firmware/frames.py).

    estimator: "paper" (Table 4, the default) or "enhanced" (EnhancedState replaces Table 4's
    roll and pitch; everything else, the yaw and the compass included, is the same).
    """
    p = params if params is not None else default_params()
    d = p.derived()
    codes = _check_codes(codes, p)
    if estimator not in ESTIMATORS:
        raise ModelError(f"estimator: {estimator!r} is not one of {', '.join(ESTIMATORS)}")
    est = EnhancedState(d) if estimator == "enhanced" else None
    n = len(codes)
    otr_t = _per_tick_flags(otr, n, "otr", 6)
    ovr_t = _per_tick_flags(uart2_overrun, n, "uart2_overrun", 1)

    # --- stateless steps 1, 2, 4 (vectorised; same values the loop would compute) -------------
    v = code_to_volts(codes, p.adc_lsb_v, p.adc_zero_code)
    acc_g = v[:, :3] * d.acc_g_per_v
    lim = p.acc_limit_g
    lim_v = d.acc_limit_v                  # the flag compares exact volts (same in SP)
    acc_limited = (np.abs(v[:, 0]) > lim_v) | (np.abs(v[:, 1]) > lim_v)
    roll_a = -np.arcsin(np.clip(acc_g[:, 1], -lim, lim))    # eq. (5), G = 1 g: a is in g
    pitch_a = np.arcsin(np.clip(acc_g[:, 0], -lim, lim))
    static, dvals = static_detect(codes, p)                  # step 3
    acc_static = static[:, :3].all(axis=1)
    gyro_static = static[:, 3:].all(axis=1)

    # --- sequential steps 5-7 --------------------------------------------------------------------
    tt, omt, hdt = p.tt, d.one_minus_tt, d.half_dt
    grpv = d.gyro_rad_per_v
    cmin = p.cos_pitch_min
    pi, two_pi = p.pi, d.two_pi
    g = p.g_mps2
    sd_as_ss, ds_reseed, switching = p.sd_as_ss, p.ds_reseed, p.switching
    cal = p.cal_ticks

    va = v[:, 3:].tolist()
    ab = acc_g.tolist()
    ra = roll_a.tolist()
    pa = pitch_a.tolist()
    ast = acc_static.tolist()
    gst = gyro_static.tolist()

    cm = None
    if compass is not None:
        from firmware.heading import CompassModel
        if len(compass) != n:
            raise ModelError(f"compass: {len(compass)} ticks of bytes for {n} ticks of codes")
        cm = CompassModel(read_constants(), d.rad_per_deg, pi, two_pi)
    o_cseen = [False] * n
    o_ch = [0.0] * n
    o_cbits = [0] * n
    roll = pitch = yaw = 0.0
    aaf_r = aaf_p = 0.0
    agf_r = agf_p = 0.0
    rp_r = rp_p = rp_y = 0.0               # previous tick's Euler rates
    bias = [0.0, 0.0, 0.0]
    gsum = [0.0, 0.0, 0.0]
    ap = [0.0, 0.0, 0.0]                   # previous tick's acceleration
    vel = [0.0, 0.0, 0.0]
    pos = [0.0, 0.0, 0.0]
    sr = cr = sp = cp = sy = 0.0           # trig of the previous tick's angles
    cr = cp = cy = 1.0

    o_roll = [0.0] * n
    o_pitch = [0.0] * n
    o_yaw = [0.0] * n
    o_rate = [(0.0, 0.0, 0.0)] * n
    o_ag = [(0.0, 0.0)] * n
    o_agf = [(0.0, 0.0)] * n
    o_aaf = [(0.0, 0.0)] * n
    o_mode = [MODE_SS] * n
    o_acc = [(0.0, 0.0, 0.0)] * n
    o_vel = [(0.0, 0.0, 0.0)] * n
    o_pos = [(0.0, 0.0, 0.0)] * n

    for k in range(n):
        if cm is not None:
            # the compass bytes before this tick, a few parsed, whole words fused
            yaw = cm.take(k, compass[k], yaw)
            if k == cal:
                yaw = cm.at_calibration_end(yaw)
            o_cbits[k] = cm.sticky | (4 if cm.lost(k) else 0)
            cm.sticky = 0
        # step 5: eq. (6) accelerometer low-pass
        aaf_r = omt * ra[k] + tt * aaf_r
        aaf_p = omt * pa[k] + tt * aaf_p
        s_acc, s_gyro = ast[k], gst[k]
        if s_acc:
            mode = MODE_SS if s_gyro else MODE_SD
        else:
            mode = MODE_DS if s_gyro else MODE_DD
        o_mode[k] = mode
        if k < cal:
            # step 6, calibration: SP: exact sums (see module docstring)
            vg = va[k]
            gsum[0] += vg[0]
            gsum[1] += vg[1]
            gsum[2] += vg[2]
            if k == cal - 1:
                bias = [gsum[0] * d.cal_recip, gsum[1] * d.cal_recip, gsum[2] * d.cal_recip]
            roll, pitch = aaf_r, aaf_p
            if est is not None:
                roll, pitch = est.step(True, ab[k], None, False, pi)
            o_ag[k] = (roll, pitch)
            o_agf[k] = (0.0, 0.0)
        else:
            vg = va[k]
            wx = (vg[0] - bias[0]) * grpv
            wy = (vg[1] - bias[1]) * grpv
            wz = (vg[2] - bias[2]) * grpv
            # eq. (4) with the previous tick's roll/pitch (sr, cr, sp, cp)
            r_r, r_p, r_y = euler_rates(wx, wy, wz, sr, cr, sp, cp, cmin)
            dr = (r_r + rp_r) * hdt                # trapezoid
            dp = (r_p + rp_p) * hdt
            dy = (r_y + rp_y) * hdt
            rp_r, rp_p, rp_y = r_r, r_p, r_y
            agf_r = tt * (dr + agf_r)              # eq. (6) high-passed gyro angle
            agf_p = tt * (dp + agf_p)
            if est is not None:
                row = -1                           # Table 4 not used
                roll, pitch = est.step(False, ab[k], (wx, wy, wz), mode == MODE_DS, pi)
            elif not switching:
                row = MODE_DD
            elif mode == MODE_SD:
                row = MODE_SS if sd_as_ss else MODE_DD
            else:
                row = mode
            if row == MODE_SS:
                # accel static, gyro static: Ang = Ag = Aaf (gyro angle reset, x/y only)
                roll, pitch = aaf_r, aaf_p
            elif row == MODE_DS:
                # accel dynamic, gyro static: Ang = Ag, the gyro alone
                roll += dr                         # SP: long accumulation, RND before storing
                pitch += dp
                if ds_reseed:
                    aaf_r = roll - agf_r
                    aaf_p = pitch - agf_p
            elif row == MODE_DD:
                # dynamic/dynamic: Ang = Ag = Agf + Aaf, the complementary filter
                roll = agf_r + aaf_r
                pitch = agf_p + aaf_p
            if cm is not None and cm.seen:
                dy += cm.drift                     # the compass's drift correction
            yaw += dy                              # SP: long accumulation, RND before storing
            if yaw >= pi:
                yaw -= two_pi
            elif yaw < -pi:
                yaw += two_pi
            if cm is not None:
                cm.store(k, yaw)
            o_ag[k] = (roll, pitch)
            o_agf[k] = (agf_r, agf_p)
            o_rate[k] = (r_r, r_p, r_y)
        o_aaf[k] = (aaf_r, aaf_p)
        # trig of this tick's angles: the DCM below and eq. (4) of the next tick
        sr, cr = math.sin(roll), math.cos(roll)
        sp, cp = math.sin(pitch), math.cos(pitch)
        sy, cy = math.sin(yaw), math.cos(yaw)
        if k >= cal:
            # step 7: eqs. (1)-(3), body -> reference (Z-Y-X), gravity removed, integrated
            bx, by, bz = ab[k]
            fx, fy, fz = body_to_reference(sr, cr, sp, cp, sy, cy, bx, by, bz)
            acc = (fx * g, fy * g, (fz + 1.0) * g)
            nv = [vel[i] + (acc[i] + ap[i]) * hdt for i in range(3)]
            pos = [pos[i] + (nv[i] + vel[i]) * hdt for i in range(3)]   # SP: RND before storing
            vel = nv
            ap = list(acc)
            o_acc[k] = acc
            o_vel[k] = tuple(vel)
            o_pos[k] = tuple(pos)
        o_roll[k] = roll
        o_pitch[k] = pitch
        o_yaw[k] = yaw
        if cm is not None:
            o_cseen[k] = cm.seen
            o_ch[k] = cm.h

    deg = d.deg_per_rad
    res = {
        "t": np.arange(n) * d.dt,
        "roll": np.array(o_roll) * deg,
        "pitch": np.array(o_pitch) * deg,
        "yaw": np.array(o_yaw) * deg,
    }
    rates = np.array(o_rate) * deg
    res["roll_rate"], res["pitch_rate"], res["yaw_rate"] = rates[:, 0], rates[:, 1], rates[:, 2]
    res["Ag"] = np.array(o_ag) * deg
    res["Aa"] = np.stack([roll_a, pitch_a], axis=1) * deg
    res["Agf"] = np.array(o_agf) * deg
    res["Aaf"] = np.array(o_aaf) * deg
    res["mode"] = np.array(o_mode, dtype=np.int8)
    res["acc_static"] = acc_static
    res["gyro_static"] = gyro_static
    res["static"] = static
    res["D"] = dvals
    res["calibrating"] = np.arange(n) < cal
    res["acc_limited"] = acc_limited
    res["gyro_bias_v"] = np.array(bias) if n >= cal else np.full(3, np.nan)
    res["acc"] = np.array(o_acc)
    res["vel"] = np.array(o_vel)
    res["pos"] = np.array(o_pos)
    res["otr"] = otr_t
    res["uart2_overrun"] = ovr_t
    #: per tick: a compass word seen since reset, the last well-formed heading (deg), and the
    #: compass bits (1 fused, 2 refused during the tick; 4 lost)
    res["compass_seen"] = np.array(o_cseen, dtype=bool)
    res["compass"] = np.array(o_ch) * deg
    res["compass_bits"] = np.array(o_cbits, dtype=np.int64)
    res["compass_model"] = cm
    res["status"] = fr.status_words(res)
    res["frames"] = fr.frames_from_model(res, p.frame_divisor)
    return res


def model_frames(codes, params: ModelParams | None = None, otr=None, uart2_overrun=None,
                 compass=None) -> list[bytes]:
    """The serial frames the firmware sends for these codes, one bytes object per frame."""
    return run_model(codes, params, otr=otr, uart2_overrun=uart2_overrun,
                     compass=compass)["frames"]


# --------------------------------------------------------------------------------------------
# accuracy against truth (used by the tests, the README figures and the firmware's own tests)
# --------------------------------------------------------------------------------------------
def wrap_deg(x):
    """Angles (deg) wrapped to [-180, 180)."""
    return (np.asarray(x, dtype=np.float64) + 180.0) % 360.0 - 180.0


def _rms(x) -> float:
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if len(x) else float("nan")


def truth_at(trace, tick_times) -> dict:
    """true_roll/pitch/yaw (deg; NaN where unknown) and moving (bool) at the tick times, linearly
    interpolated (yaw through its unwrapped form); missing columns are all NaN / False."""
    out = {}
    t = trace.t
    for name in ("true_roll", "true_pitch", "true_yaw"):
        if trace.has(name):
            y = trace.channel(name)
            if name == "true_yaw":
                ok = np.isfinite(y)
                y = y.copy()
                y[ok] = np.degrees(np.unwrap(np.radians(y[ok])))
            out[name] = np.interp(tick_times, t, y)
        else:
            out[name] = np.full(len(tick_times), np.nan)
    if trace.has("moving"):
        mv = trace.channel("moving")
        out["moving"] = np.interp(tick_times, t, np.nan_to_num(mv)) > 0.5
    else:
        out["moving"] = np.zeros(len(tick_times), dtype=bool)
    return out


def accuracy(angles: dict, tick_times, truth: dict, cal_ticks: int | None = None,
             tick_hz: int | None = None) -> dict:
    """Figures of an estimate against truth, from the end of calibration on.
    angles: roll, pitch, yaw arrays (deg) at tick_times; truth: from truth_at().
    Returns rms/max errors per angle, the static drift (mean of the last minute minus the mean of
    the first minute), the yaw drift rate (deg/min, least squares of the yaw error), and for each
    return to the starting attitude (an excursion of one or more moves after which the true
    roll, pitch and yaw are back within 1 deg) the worst deviation of roll and pitch from their
    pre-move value (mean over the 0.5 s before the excursion) from 2 s after the return to the
    next move (at most 3 s): `roll_return_worst`, `pitch_return_worst`, `returns`."""
    p = default_params()
    cal = p.cal_ticks if cal_ticks is None else cal_ticks
    hz = p.tick_hz if tick_hz is None else tick_hz
    tk = np.asarray(tick_times, dtype=np.float64)
    after = np.arange(len(tk)) >= cal
    out = {}
    for a in ("roll", "pitch", "yaw"):
        err = wrap_deg(np.asarray(angles[a]) - truth["true_" + a])
        if a == "yaw":      # heading is relative: remove the offset at the end of calibration
            e0 = err[cal] if len(err) > cal and np.isfinite(err[cal]) else 0.0
            err = wrap_deg(err - e0)
        e = err[after]
        out[a + "_rms"] = _rms(e)
        out[a + "_max"] = float(np.nanmax(np.abs(e))) if np.isfinite(e).any() else float("nan")
        est = np.asarray(angles[a])[after]
        minute = 60 * hz
        if len(est) >= 2 * minute:
            out[a + "_drift"] = float(np.mean(est[-minute:]) - np.mean(est[:minute]))
        if a == "yaw":
            ok = np.isfinite(e)
            if ok.sum() > 2:
                tt = tk[after][ok]
                ue = np.degrees(np.unwrap(np.radians(e[ok])))
                out["yaw_drift_deg_per_min"] = float(np.polyfit(tt, ue, 1)[0] * 60.0)
    # returns: an excursion starts when the unit starts moving from rest and ends at the first
    # end of motion where the true attitude (roll, pitch, yaw) is back within 1 deg of where it
    # started; then roll and pitch must be back near their own pre-move value
    mv = np.asarray(truth["moving"], dtype=bool)
    edges = np.flatnonzero(np.diff(mv.astype(np.int8)))
    starts = [i + 1 for i in edges if not mv[i]]
    ends = [i + 1 for i in edges if mv[i]]
    half = hz // 2
    worst = {"roll": [], "pitch": []}

    def attitude(lo, hi):
        return [np.nanmean(truth["true_" + a][lo:hi]) for a in ("roll", "pitch", "yaw")]

    origin = None
    for e in ends:
        if origin is None:
            before = [x for x in starts if x < e]
            if not before:
                continue
            origin = before[-1]
        s0 = origin
        if s0 - half < cal:
            origin = None
            continue
        here, there = attitude(e, e + half), attitude(s0 - half, s0)
        diff = [abs(float(wrap_deg(h - t))) for h, t in zip(here, there)]
        if not all(d <= 1.0 for d in diff if np.isfinite(d)):
            continue                           # still away: the excursion goes on
        origin = None
        nxt = [x for x in starts if x > e]
        stop = min(nxt[0] if nxt else len(tk), e + 5 * hz)
        lo = e + 2 * hz
        if lo >= stop:
            continue
        for a in ("roll", "pitch"):
            est = np.asarray(angles[a])
            ref = float(np.mean(est[s0 - half:s0]))
            worst[a].append(float(np.max(np.abs(est[lo:stop] - ref))))
    for a in ("roll", "pitch"):
        out[a + "_return_worst"] = max(worst[a]) if worst[a] else float("nan")
    out["returns"] = len(worst["roll"])
    return out
