"""The paper's experiments as motion profiles, built from exactly differentiable pieces.

Every profile starts with INITIAL_REST_S at rest (the firmware averages its gyro bias over the first
4.5 s) and ends at rest.  The unit sits "level or slightly tilted": roll and pitch at rest are drawn
uniformly within +-BASE_TILT_DEG from the profile's random stream, yaw starts at 0.

- static        Fig. 2: at rest for the whole length (default 3 hours).
- robot         Fig. 3: +-40 deg about x, then y, then z, at 0.3 Hz and constant angular speed
                (a triangle wave with short rounded turns, as an industrial robot moves), rests
                between the axes.
- hand-return   Fig. 4: by hand to an arbitrary angle quickly, back quickly or slowly; each of
                roll, pitch, yaw once each way.
- irregular     Fig. 5: 28 s of random hand-like motion (rotation and a little translation), then
                put back where it started.
- shuttle       level or slightly tilted, back and forth along x at 0.1-0.2 g with little rotation
                (the nose dips when braking), bouts of about 15 s separated by rests of about 6 s:
                a vehicle that accelerates, cruises, brakes and stops, then does it in reverse.
- shuttle-long  the same bouts back to back without rests for 80 s (a gyro-only phase that long
                drifts by physics).
- turn          a 90 deg yaw turn, then a minute at rest (heading drift).

Choices the paper leaves open are the named constants below.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from . import kinematics
from .format import TraceError
from .rng import Rng
from .sensors import STANDARD_GRAVITY
from .trajectory import Axis, PiecewisePoly, Trajectory, corner_cut

#: Rest at the start of every profile (at least 6 s; firmware calibrates over 4.5 s).
INITIAL_REST_S = 8.0
#: Rest after the last motion when the length is not given.
FINAL_REST_S = 8.0
#: Shortest rest after the last motion when --seconds is given.
MIN_FINAL_REST_S = 2.0
#: Attitude at rest: roll and pitch uniform within +-BASE_TILT_DEG ("level or slightly tilted").
BASE_TILT_DEG = 2.0

STATIC_DEFAULT_S = 3 * 3600.0          # Fig. 2: about 3 hours

ROBOT_AMPLITUDE_DEG = 40.0             # Fig. 3: +-40 deg
ROBOT_FREQUENCY_HZ = 0.3               # Fig. 3: about 0.3 Hz
ROBOT_CYCLES = 3                       # CHOSEN: cycles per axis
ROBOT_BLEND_S = 0.1                    # CHOSEN: half-length of each rounded turn of the robot
ROBOT_REST_S = 5.0                     # CHOSEN: rest between axes

HAND_ANGLE_DEG = (20.0, 40.0)          # CHOSEN: range of the "arbitrary angle" (random sign)
HAND_PEAK_RATE_DPS = 70.0              # CHOSEN: quick moves peak near 70 deg/s (gyro range 90)
HAND_MIN_QUICK_S = 0.5
HAND_HOLD_S = (1.5, 3.0)
HAND_SLOW_S = (3.0, 5.0)
HAND_REST_S = 6.0                      # rest after each return (static detection needs 1.5 s)

IRREGULAR_MOTION_S = 28.0              # Fig. 5: 28 s
IRREGULAR_KNOT_S = (0.35, 0.8)         # CHOSEN: time between hand "decisions"
IRREGULAR_STEP_DEG = (12.0, 12.0, 15.0)    # CHOSEN: random-walk step of roll, pitch, yaw
IRREGULAR_LIMIT_DEG = (40.0, 40.0, 60.0)
IRREGULAR_STEP_M = 0.04                # CHOSEN: hand translation step and limit
IRREGULAR_LIMIT_M = 0.15
IRREGULAR_RETURN_S = 1.5               # the final "put back" move
IRREGULAR_MAX_RATE_DPS = 80.0          # motion is scaled down until inside these
IRREGULAR_MAX_ACCEL_G = 1.0

SHUTTLE_ACCEL_G = (0.1, 0.2)           # the paper's shuttle runs: about 0.1-0.2 g
SHUTTLE_PULSE_S = (1.5, 2.5)           # CHOSEN: one acceleration or braking phase
SHUTTLE_CRUISE_S = (2.0, 4.0)
SHUTTLE_PAUSE_S = (0.5, 1.5)           # stop at the far end before reversing
SHUTTLE_RAMP_S = 0.4                   # jerk-limited acceleration ramps (cubic smoothstep)
SHUTTLE_REST_S = (5.0, 7.0)            # rests of about 6 s
SHUTTLE_BOUTS = 4
SHUTTLE_PITCH_DEG_PER_M_S2 = 0.3       # CHOSEN: nose up accelerating, down braking
SHUTTLE_LONG_MOTION_S = 80.0           # 80 s without rests
SHUTTLE_BOUT_S = 15.0                  # bouts of about 15 s

TURN_DEG = 90.0
TURN_RATE_DPS = 30.0
TURN_BLEND_S = 0.3
TURN_REST_S = 60.0


class ProfileError(TraceError):
    """A profile cannot be built as asked (names the profile and the argument)."""


@dataclass(frozen=True)
class Profile:
    name: str
    figure: str
    build: Callable[[Rng, float | None], tuple[Trajectory, str]]


def _base(rng: Rng) -> tuple[float, float]:
    return (rng.uniform(None, -BASE_TILT_DEG, BASE_TILT_DEG),
            rng.uniform(None, -BASE_TILT_DEG, BASE_TILT_DEG))


def _finish(name: str, axes: dict[str, Axis | PiecewisePoly], motion_end: float,
            seconds: float | None, default_rest: float = FINAL_REST_S) -> Trajectory:
    if seconds is None:
        seconds = motion_end + default_rest
    elif seconds < motion_end + MIN_FINAL_REST_S:
        raise ProfileError(f"profile {name}: --seconds {seconds:g} is too short, the motion "
                           f"needs at least {motion_end + MIN_FINAL_REST_S:g} s")
    polys = {k: (v.poly() if isinstance(v, Axis) else v) for k, v in axes.items()}
    return Trajectory(duration=float(seconds), **polys)


def _still(t0: float, value: float) -> Axis:
    return Axis(t0, value)


# --- static ------------------------------------------------------------------------------------
def build_static(rng: Rng, seconds: float | None):
    roll0, pitch0 = _base(rng)
    seconds = STATIC_DEFAULT_S if seconds is None else seconds
    if seconds < INITIAL_REST_S:
        raise ProfileError(f"profile static: --seconds must be at least {INITIAL_REST_S:g}")
    axes = {"roll": _still(0, roll0), "pitch": _still(0, pitch0), "yaw": _still(0, 0.0),
            "x": _still(0, 0), "y": _still(0, 0), "z": _still(0, 0)}
    traj = _finish("static", axes, 0.0, seconds)
    return traj, f"at rest for {seconds:g} s, roll {roll0:.3f} deg, pitch {pitch0:.3f} deg"


# --- robot -------------------------------------------------------------------------------------
def robot_speed(amplitude=ROBOT_AMPLITUDE_DEG, freq=ROBOT_FREQUENCY_HZ, blend=ROBOT_BLEND_S):
    """Constant angular speed giving peaks of exactly +-amplitude at `freq`.

    A triangle wave through waypoints +-A' at speed v has period 4 A' / v; the rounded turns stop
    short of the waypoints by corner_cut = 3 v blend / 8, so A' = A + 3 v blend / 8, and
    v = 4 f A' gives v = 4 f A / (1 - 3 f blend / 2)."""
    return 4 * freq * amplitude / (1 - 1.5 * freq * blend)


def build_robot(rng: Rng, seconds: float | None):
    roll0, pitch0 = _base(rng)
    v = robot_speed()
    peak = ROBOT_AMPLITUDE_DEG + corner_cut(v, ROBOT_BLEND_S)
    axes = {"roll": Axis(0, roll0), "pitch": Axis(0, pitch0), "yaw": Axis(0, 0.0)}
    t = INITIAL_REST_S
    for k, name in enumerate(("roll", "pitch", "yaw")):
        ax = axes[name]
        base = ax.value
        ax.hold_until(t)
        pts = [base + peak]
        for _ in range(ROBOT_CYCLES - 1):
            pts += [base - peak, base + peak]
        pts += [base - peak, base]
        ax.run(pts, v, ROBOT_BLEND_S)
        t = ax.now + (ROBOT_REST_S if k < 2 else 0.0)
    for ax in axes.values():
        ax.hold_until(t)
    axes.update(x=_still(0, 0), y=_still(0, 0), z=_still(0, 0))
    traj = _finish("robot", axes, t, seconds)
    return traj, (f"+-{ROBOT_AMPLITUDE_DEG:g} deg about x, then y, then z, {ROBOT_CYCLES} cycles "
                  f"at {ROBOT_FREQUENCY_HZ:g} Hz, constant speed {v:.3f} deg/s with "
                  f"{2 * ROBOT_BLEND_S:g} s turns, {ROBOT_REST_S:g} s rests between axes")


# --- hand-return -------------------------------------------------------------------------------
def _quick(angle: float) -> float:
    """Duration of a quick minimum-jerk move peaking at HAND_PEAK_RATE_DPS (peak = 1.875 A / T)."""
    return max(HAND_MIN_QUICK_S, 1.875 * abs(angle) / HAND_PEAK_RATE_DPS)


def build_hand_return(rng: Rng, seconds: float | None):
    roll0, pitch0 = _base(rng)
    axes = {"roll": Axis(0, roll0), "pitch": Axis(0, pitch0), "yaw": Axis(0, 0.0)}
    t = INITIAL_REST_S
    moves = []
    for name in ("roll", "pitch", "yaw"):
        for style in ("quick", "slow"):
            ax = axes[name]
            base = ax.value
            a = rng.uniform(None, *HAND_ANGLE_DEG) * (1 if rng.uniform() < 0.5 else -1)
            go = _quick(a) * rng.uniform(None, 1.0, 1.2)
            hold = rng.uniform(None, *HAND_HOLD_S)
            back = _quick(a) * rng.uniform(None, 1.0, 1.2) if style == "quick" \
                else rng.uniform(None, *HAND_SLOW_S)
            ax.hold_until(t)
            ax.move_to(base + a, go).hold(hold).move_to(base, back)
            moves.append(f"{name} {a:+.1f} deg in {go:.2f} s, back {style} in {back:.2f} s")
            t = ax.now + HAND_REST_S
    for ax in axes.values():
        ax.hold_until(t - HAND_REST_S)
    axes.update(x=_still(0, 0), y=_still(0, 0), z=_still(0, 0))
    traj = _finish("hand-return", axes, t - HAND_REST_S, seconds)
    return traj, "moves by hand: " + "; ".join(moves) + f"; {HAND_REST_S:g} s rest after each"


# --- irregular ---------------------------------------------------------------------------------
def _fd(t, p):
    """Knot slopes and curvatures from neighbouring knots (non-uniform central differences)."""
    v = np.zeros_like(p)
    a = np.zeros_like(p)
    s = np.diff(p) / np.diff(t)
    v[1:-1] = (s[:-1] + s[1:]) / 2
    a[1:-1] = 2 * (s[1:] - s[:-1]) / (t[2:] - t[:-2])
    return v, a


def _limits_ok(traj: Trajectory, t0: float, t1: float, gravity=STANDARD_GRAVITY) -> bool:
    t = np.arange(t0, t1, 1e-3)
    s = traj.sample(t)
    r = np.radians
    w = kinematics.body_rates(r(s["roll"]), r(s["pitch"]), r(s["droll"]), r(s["dpitch"]),
                              r(s["dyaw"]))
    w_max = max(float(np.max(np.abs(np.degrees(c)))) for c in w)
    a_max = float(np.max(np.sqrt(s["ax"] ** 2 + s["ay"] ** 2 + s["az"] ** 2))) / gravity
    return w_max <= IRREGULAR_MAX_RATE_DPS and a_max <= IRREGULAR_MAX_ACCEL_G


def build_irregular(rng: Rng, seconds: float | None):
    roll0, pitch0 = _base(rng)
    base = np.array([roll0, pitch0, 0.0, 0.0, 0.0, 0.0])
    t_start = INITIAL_REST_S
    times = [t_start]
    while True:
        nxt = times[-1] + rng.uniform(None, *IRREGULAR_KNOT_S)
        if nxt > t_start + IRREGULAR_MOTION_S:
            break
        times.append(nxt)
    if t_start + IRREGULAR_MOTION_S - times[-1] < IRREGULAR_KNOT_S[0]:
        times.pop()                 # keep the last interval as long as the others
    times.append(t_start + IRREGULAR_MOTION_S)
    times.append(t_start + IRREGULAR_MOTION_S + IRREGULAR_RETURN_S)
    times = np.array(times)
    steps = list(IRREGULAR_STEP_DEG) + [IRREGULAR_STEP_M] * 3
    limits = list(IRREGULAR_LIMIT_DEG) + [IRREGULAR_LIMIT_M] * 3
    offsets = np.zeros((len(times), 6))        # excursion from the start, per knot
    for k in range(1, len(times) - 1):
        for c in range(6):
            offsets[k, c] = float(np.clip(offsets[k - 1, c] + rng.normal() * steps[c],
                                          -limits[c], limits[c]))
    names = ("roll", "pitch", "yaw", "x", "y", "z")
    scale = 1.0
    for _ in range(40):
        polys = {}
        for c, name in enumerate(names):
            p = base[c] + scale * offsets[:, c]
            v, a = _fd(times, p)
            v[-2:] = 0.0       # the put-back move ends the motion at rest
            a[-2:] = 0.0
            v[0] = a[0] = 0.0
            ax = Axis(0, base[c])
            for tk, pk, vk, ak in zip(times, p, v, a):
                ax.knot(tk, pk, vk, ak)
            polys[name] = ax
        traj = _finish("irregular", polys, times[-1], seconds)
        if _limits_ok(traj, t_start, times[-1]):
            break
        scale *= 0.9
    return traj, (f"{IRREGULAR_MOTION_S:g} s of random hand-like motion ({len(times) - 2} "
                  f"knots, excursions scaled by {scale:.3f}), then put back in "
                  f"{IRREGULAR_RETURN_S:g} s")


# --- shuttle -----------------------------------------------------------------------------------
class _Accel:
    """Builds a piecewise-polynomial acceleration profile (m/s^2) out of pulses and pauses."""

    def __init__(self, t0: float):
        self.breaks = [0.0, t0]
        self.coefs = [[0.0]]

    @property
    def now(self) -> float:
        return self.breaks[-1]

    def _seg(self, duration: float, coefs):
        self.breaks.append(self.now + duration)
        self.coefs.append(list(coefs))

    def pause(self, duration: float):
        if duration > 0:
            self._seg(duration, [0.0])

    def pulse(self, a: float, duration: float, ramp: float):
        """Trapezoid of height a and total length `duration` with cubic-smoothstep ramps;
        velocity change a (duration - ramp)."""
        r = ramp
        self._seg(r, [0.0, 0.0, 3 * a / r ** 2, -2 * a / r ** 3])
        if duration > 2 * r:
            self._seg(duration - 2 * r, [a])
        self._seg(r, [a, 0.0, -3 * a / r ** 2, 2 * a / r ** 3])

    def bout(self, a: float, pulse: float, cruise: float, pause: float, ramp: float):
        """Forward: accelerate, cruise, brake to a stop; pause; then the mirror image backward,
        which brings the unit back exactly where the bout started."""
        self.pulse(a, pulse, ramp)
        self.pause(cruise)
        self.pulse(-a, pulse, ramp)
        self.pause(pause)
        self.pulse(-a, pulse, ramp)
        self.pause(cruise)
        self.pulse(a, pulse, ramp)

    def poly(self) -> PiecewisePoly:
        width = max(len(c) for c in self.coefs)
        c = np.zeros((len(self.coefs), width))
        for i, row in enumerate(self.coefs):
            c[i, :len(row)] = row
        return PiecewisePoly(self.breaks, c)


def _bout_params(rng: Rng):
    return dict(a=rng.uniform(None, *SHUTTLE_ACCEL_G) * STANDARD_GRAVITY,
                pulse=rng.uniform(None, *SHUTTLE_PULSE_S),
                cruise=rng.uniform(None, *SHUTTLE_CRUISE_S),
                pause=rng.uniform(None, *SHUTTLE_PAUSE_S))


def _bout_length(b) -> float:
    return 4 * b["pulse"] + 2 * b["cruise"] + b["pause"]


def _shuttle_trajectory(name, rng, acc: _Accel, roll0, pitch0, seconds, notes):
    a = acc.poly()
    x = a.integral(0.0).integral(0.0)
    end = acc.now
    pitch = a.scaled(SHUTTLE_PITCH_DEG_PER_M_S2, pitch0)
    axes = {"roll": _still(0, roll0), "pitch": pitch, "yaw": _still(0, 0.0),
            "x": x, "y": _still(0, 0), "z": _still(0, 0)}
    return _finish(name, axes, end, seconds), notes


def build_shuttle(rng: Rng, seconds: float | None):
    roll0, pitch0 = _base(rng)
    acc = _Accel(INITIAL_REST_S)
    bouts = []
    while True:
        b = _bout_params(rng)
        b["rest"] = rng.uniform(None, *SHUTTLE_REST_S)
        start = acc.now + (bouts[-1]["rest"] if bouts else 0.0)
        if seconds is None:
            if len(bouts) == SHUTTLE_BOUTS:
                break
        elif start + _bout_length(b) + FINAL_REST_S > seconds:
            if not bouts:
                raise ProfileError(f"profile shuttle: --seconds {seconds:g} is too short for "
                                   f"one bout (needs {start + _bout_length(b) + FINAL_REST_S:.1f}"
                                   f" s)")
            break
        if bouts:
            acc.pause(bouts[-1]["rest"])
        acc.bout(b["a"], b["pulse"], b["cruise"], b["pause"], SHUTTLE_RAMP_S)
        bouts.append(b)
    notes = "; ".join(f"{b['a'] / STANDARD_GRAVITY:.3f} g, {_bout_length(b):.1f} s bout, "
                      f"{b['rest']:.1f} s rest" for b in bouts[:-1])
    last = bouts[-1]
    notes += ("; " if notes else "") + f"{last['a'] / STANDARD_GRAVITY:.3f} g, " \
        f"{_bout_length(last):.1f} s bout"
    return _shuttle_trajectory("shuttle", rng, acc, roll0, pitch0, seconds,
                               "back and forth along x: " + notes)


def build_shuttle_long(rng: Rng, seconds: float | None):
    roll0, pitch0 = _base(rng)
    motion = SHUTTLE_LONG_MOTION_S if seconds is None else \
        seconds - INITIAL_REST_S - FINAL_REST_S
    if motion < SHUTTLE_BOUT_S:
        raise ProfileError(f"profile shuttle-long: --seconds must be at least "
                           f"{INITIAL_REST_S + FINAL_REST_S + SHUTTLE_BOUT_S:g}")
    n = max(1, round(motion / SHUTTLE_BOUT_S))
    bouts = []
    for _ in range(n):
        b = _bout_params(rng)
        b["pause"] = 0.0
        bouts.append(b)
    k = motion / sum(_bout_length(b) for b in bouts)      # stretch to the exact motion length
    acc = _Accel(INITIAL_REST_S)
    for b in bouts:
        acc.bout(b["a"], b["pulse"] * k, b["cruise"] * k, 0.0, SHUTTLE_RAMP_S * k)
    total = INITIAL_REST_S + motion + FINAL_REST_S if seconds is None else seconds
    notes = (f"{n} bouts back to back without rests for {motion:g} s, accelerations "
             + ", ".join(f"{b['a'] / STANDARD_GRAVITY:.3f}" for b in bouts) + " g")
    return _shuttle_trajectory("shuttle-long", rng, acc, roll0, pitch0, total, notes)


# --- turn --------------------------------------------------------------------------------------
def build_turn(rng: Rng, seconds: float | None):
    roll0, pitch0 = _base(rng)
    yaw = Axis(0, 0.0).hold_until(INITIAL_REST_S).run([TURN_DEG], TURN_RATE_DPS, TURN_BLEND_S)
    end = yaw.now
    axes = {"roll": _still(0, roll0), "pitch": _still(0, pitch0), "yaw": yaw,
            "x": _still(0, 0), "y": _still(0, 0), "z": _still(0, 0)}
    traj = _finish("turn", axes, end, seconds, default_rest=TURN_REST_S)
    return traj, (f"yaw turn of {TURN_DEG:g} deg at {TURN_RATE_DPS:g} deg/s ending at "
                  f"{end:.2f} s, then at rest")


PROFILES: dict[str, Profile] = {p.name: p for p in [
    Profile("static", "Fig. 2", build_static),
    Profile("robot", "Fig. 3", build_robot),
    Profile("hand-return", "Fig. 4", build_hand_return),
    Profile("irregular", "Fig. 5", build_irregular),
    Profile("shuttle", "Table 4 case accel dynamic, gyro static", build_shuttle),
    Profile("shuttle-long", "Table 4 case, 80 s", build_shuttle_long),
    Profile("turn", "heading drift", build_turn),
]}


def build(name: str, rng: Rng, seconds: float | None) -> tuple[Trajectory, str]:
    try:
        profile = PROFILES[name]
    except KeyError:
        raise ProfileError(f"unknown profile {name!r} (profiles: {', '.join(PROFILES)})") \
            from None
    if seconds is not None and not (math.isfinite(seconds) and seconds > 0):
        raise ProfileError(f"profile {name}: --seconds must be a positive number")
    return profile.build(rng, seconds)
