"""Roll/pitch accuracy and cost of the firmware's estimators beside open-source AHRS libraries:
`python -m frontend.navbench [TRACE...] [--markdown]` (`make navbench`).

For every standard trace (traces.STANDARD: the generated profiles and the BROAD recordings, or
the ones named) it prints the roll and pitch RMS error against the trace's truth of

- the emulated firmware, paper (Table 4) and enhanced (firmware/enhanced.asm) variants: the
  frames the PC decodes (20 per second) after calibration, exactly as `python -m emulator run`
  reports them, with each variant's median and worst tick in cycles (the timing model on,
  33.333 MHz: of 166,667 cycles per 10 ms);
- the libraries of the optional `nav` extra (`pip install -e '.[nav]'`: vqf, ahrs, imufusion),
  fed the same data the firmware sees: the converter's 12-bit codes at the board's 100 Hz ticks
  (firmware.model.codes_from_trace), in g and deg/s or rad/s at the board's scale factors, the
  gyros' bias removed with the firmware's own calibration (the mean of the first CAL_TICKS
  ticks), body axes x forward, y right, z down as the board's; their error is taken at the same
  ticks the frames carry (every FRAME_DIVISOR-th tick from the end of calibration).  Each
  library's quaternion convention is checked, not assumed: the up direction it implies in the
  body must agree with the accelerometers' at the end of calibration (the trace at rest) within
  CONVENTION_CHECK_DEG, else that column says why.  Their settings: VQF's defaults (Laidig and
  Seel 2023); ahrs.filters.Madgwick's and Mahony's defaults; imufusion with x-io's example
  settings (gain 0.5, acceleration rejection 10 deg, rejection timeout 5 s) and the board's
  gyro range.

A library that is not installed is named on one line and its columns are left out; nothing here
is needed by the tests.
"""
from __future__ import annotations

import argparse
import importlib
import math
import sys

import numpy as np

from firmware.constants import ESTIMATORS

#: the libraries of the `nav` extra: import name -> the columns they give
LIBRARIES = {"vqf": ("VQF",), "ahrs": ("Madgwick", "Mahony"), "imufusion": ("imufusion",)}
#: a library's implied up direction at the end of calibration must be this close to the
#: accelerometers' (deg), else its quaternion convention is not the one assumed
CONVENTION_CHECK_DEG = 5.0


def available_libraries() -> tuple[dict, list[str]]:
    found, missing = {}, []
    for name in LIBRARIES:
        try:
            found[name] = importlib.import_module(name)
        except ImportError:
            missing.append(name)
    return found, missing


def _quat_to_matrix(q):
    """Rotation matrices of unit quaternions (N x 4, w x y z): R such that v' = R v."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], -2)


def roll_pitch_from_up(up):
    """Roll and pitch (deg, Z-Y-X in north-east-down) from the up direction in body axes (x
    forward, y right, z down): the specific force at rest, (sin p, -sin r cos p, -cos r cos p)."""
    up = np.asarray(up, dtype=np.float64)
    up = up / np.linalg.norm(up, axis=1, keepdims=True)
    pitch = np.degrees(np.arcsin(np.clip(up[:, 0], -1.0, 1.0)))
    roll = np.degrees(np.arctan2(-up[:, 1], -up[:, 2]))
    return roll, pitch


def _up_from_quaternions(q, acc_ref, label: str):
    """The body-axes up direction of the earth's z (up) axis from a library's quaternions: R^T
    e_z for a sensor-to-earth quaternion, R e_z for earth-to-sensor; the one that agrees with
    the accelerometers at rest (acc_ref, the end of calibration) is taken."""
    r = _quat_to_matrix(q)
    ref = np.asarray(acc_ref, dtype=np.float64)
    ref = ref / np.linalg.norm(ref)
    best = None
    for up in (r[:, 2, :], r[:, :, 2]):            # R^T e_z (row 2 of R), R e_z (column 2)
        cal = up[0] / np.linalg.norm(up[0])
        ang = math.degrees(math.acos(max(-1.0, min(1.0, float(np.dot(cal, ref))))))
        if best is None or ang < best[0]:
            best = (ang, up)
    if best[0] > CONVENTION_CHECK_DEG:
        raise ValueError(f"{label}: its up direction is {best[0]:.1f} deg from the "
                         f"accelerometers' at rest (convention not understood)")
    return best[1]


def library_estimates(libs: dict, acc_g, gyro_dps, hz: float, start: int) -> dict:
    """Roll/pitch (deg) per tick from `start` (the end of calibration) for each library, fed
    from tick 0; a library that fails gives the reason (str) instead."""
    out = {}
    dt = 1.0 / hz
    acc_ref = acc_g[max(0, start - 1)]
    gyr_rad = np.ascontiguousarray(np.radians(gyro_dps))
    acc_ms2 = np.ascontiguousarray(acc_g * 9.80665)

    def keep(label, fn):
        try:
            q = fn()
            out[label] = roll_pitch_from_up(_up_from_quaternions(q[start:], acc_ref, label))
        except Exception as e:                        # noqa: BLE001 - reported in the table
            out[label] = f"{label}: {type(e).__name__}: {e}"

    if "vqf" in libs:
        def run_vqf():
            v = libs["vqf"].VQF(dt)
            return v.updateBatch(gyr_rad, acc_ms2)["quat6D"]
        keep("VQF", run_vqf)
    if "ahrs" in libs:
        filters = importlib.import_module("ahrs.filters")
        keep("Madgwick", lambda: filters.Madgwick(gyr=gyr_rad, acc=acc_ms2, frequency=hz).Q)
        keep("Mahony", lambda: filters.Mahony(gyr=gyr_rad, acc=acc_ms2, frequency=hz).Q)
    if "imufusion" in libs:
        def run_fusion():
            imf = libs["imufusion"]
            a = imf.Ahrs()
            st = imf.AhrsSettings()
            st.convention = imf.CONVENTION_NWU
            st.gain = 0.5
            st.gyroscope_range = board_gyro_range_dps()
            st.acceleration_rejection = 10.0
            st.rejection_timeout = int(5 * hz)
            st.sample_rate = int(hz)
            a.set_settings(st)
            q = np.empty((len(acc_g), 4))
            for k in range(len(acc_g)):
                a.update_no_magnetometer(gyro_dps[k], acc_g[k])
                q[k] = a.get_quaternion()
            return q
        keep("imufusion", run_fusion)
    return out


def board_gyro_range_dps() -> float:
    """The board's gyro range: the converter's +-5 V around the gyros' 2.5 V zero, at their
    scale (constants.asm, Table 2): 2.5 V / 22.2 mV/(deg/s) = 112.6 deg/s."""
    from firmware import model
    p = model.default_params()
    return (5.0 - p.gyro_zero_v) / p.gyro_scale_v_per_dps


def _rms(x) -> float:
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if len(x) else float("nan")


def firmware_row(name: str, estimator: str) -> dict:
    """The emulated firmware variant on the whole trace: roll/pitch RMS of its frames (as the run
    summary), median and worst tick cycles, violations."""
    import traces
    from . import board_run
    from emulator.imagefile import load_image
    from firmware import build
    spec = board_run.board_spec(None, None)
    image = load_image(str(build.build(estimator=estimator)))
    run = board_run.run_board(spec, image, str(traces.STANDARD[name]))
    err = board_run.rms_errors(run) or {}
    rep = run.report
    return {"roll": err.get("roll", float("nan")), "pitch": err.get("pitch", float("nan")),
            "median": rep["median_cycles"], "worst": rep["max_cycles"],
            "budget": rep["budget_cycles"], "violations": len(rep.get("violations", []))}


def library_rows(name: str, libs: dict) -> dict:
    import traces
    from firmware import frames, model
    from traces.format import read_trace
    tr = read_trace(traces.STANDARD[name])
    tk, codes, _ = model.codes_from_trace(tr)
    p = model.default_params()
    v = model.code_to_volts(codes, p.adc_lsb_v, p.adc_zero_code)
    acc_g = v[:, :3] / p.acc_scale_v_per_g
    cal = p.cal_ticks
    bias = v[:cal, 3:].mean(axis=0)                  # the firmware's calibration average
    gyro_dps = (v[:, 3:] - bias) / p.gyro_scale_v_per_dps
    est = library_estimates(libs, acc_g, gyro_dps, float(p.tick_hz), cal)
    truth = model.truth_at(tr, tk)
    pick = np.arange(cal, len(tk)) % frames.FRAME_DIVISOR == 0  # the frames' ticks
    out = {}
    for label, val in est.items():
        if isinstance(val, str):
            out[label] = val
            continue
        r, pt = val
        out[label] = {
            "roll": _rms(model.wrap_deg(r - truth["true_roll"][cal:])[pick]),
            "pitch": _rms(model.wrap_deg(pt - truth["true_pitch"][cal:])[pick])}
    return out


def main(argv=None) -> int:
    import traces
    ap = argparse.ArgumentParser(prog="python -m frontend.navbench", description=__doc__
                                 .split("\n\n")[0])
    ap.add_argument("traces", nargs="*", metavar="TRACE",
                    help="standard trace names (default: all of traces.STANDARD)")
    args = ap.parse_args(argv)
    names = args.traces or list(traces.STANDARD)
    for n in names:
        if n not in traces.STANDARD:
            print(f"navbench: {n!r} is not a standard trace (choose from "
                  f"{', '.join(traces.STANDARD)})", file=sys.stderr)
            return 2
    libs, missing = available_libraries()
    if missing:
        print(f"navbench: not installed: {', '.join(missing)} (make nav-extra); "
              f"their columns are left out")
    labels = [c for lib in LIBRARIES if lib in libs for c in LIBRARIES[lib]]
    head = ["trace", "paper roll/pitch", "enhanced roll/pitch"] + \
        [f"{c} roll/pitch" for c in labels]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    cyc = {e: ([], []) for e in ESTIMATORS}
    notes = []
    budget = None
    for name in names:
        row = [name]
        for e in ESTIMATORS:
            f = firmware_row(name, e)
            budget = f["budget"]
            cyc[e][0].append(f["median"])
            cyc[e][1].append(f["worst"])
            row.append(f"{f['roll']:.2f} / {f['pitch']:.2f}")
            if f["violations"]:
                notes.append(f"{name} {e}: {f['violations']} violations")
        lib = library_rows(name, libs) if libs else {}
        for c in labels:
            val = lib.get(c)
            if isinstance(val, dict):
                row.append(f"{val['roll']:.2f} / {val['pitch']:.2f}")
            else:
                row.append("-")
                if val:
                    notes.append(val)
        print("| " + " | ".join(row) + " |", flush=True)
    print()
    for e in ESTIMATORS:
        med, worst = cyc[e]
        w = max(worst)
        print(f"{e}: median tick {int(np.median(med)):,} cycles (median of the traces' medians), "
              f"worst {w:,} of {budget:,} ({100.0 * w / budget:.1f} %)")
    for n in notes:
        print(f"note: {n}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
