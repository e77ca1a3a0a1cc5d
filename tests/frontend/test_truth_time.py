"""Truth is compared at the time a frame's data was measured (its tick), not at its stop bit."""
from types import SimpleNamespace

from frontend.board_run import measured_times
from frontend.budget import Tick
from firmware.frames import FRAME_DIVISOR, Frame


def frame(counter, t):
    return Frame(counter, 0, *([0.0] * 15), t=t)


def test_frame_time_is_its_tick_start():
    clock = 1000.0                                   # 1000 cycles per second: tick n starts at n*10
    ticks = [Tick(n * 10, n * 10 + 3) for n in range(4 * FRAME_DIVISOR)]
    run = SimpleNamespace(spec=SimpleNamespace(clock_hz=clock), ticks=ticks)
    frames = [frame(0, 0.05), frame(1, 0.10), frame(3, 0.20)]
    # frame k was built in tick k * FRAME_DIVISOR, which starts at cycle 10 k FRAME_DIVISOR
    assert measured_times(run, frames) == [0.0, 10 * FRAME_DIVISOR / clock,
                                           30 * FRAME_DIVISOR / clock]


def test_frame_beyond_the_metered_ticks_keeps_its_stop_bit_time():
    run = SimpleNamespace(spec=SimpleNamespace(clock_hz=1000.0), ticks=[Tick(0, 3)])
    assert measured_times(run, [frame(0, 0.04), frame(1, 0.09)]) == [0.0, 0.09]


def test_rms_skips_unknown_truth_and_takes_yaw_relative(tmp_path):
    """A 2 s trace at 100 Hz: true roll 10 deg except empty (occluded) samples at 0.50-0.60 s,
    pitch 0, yaw 170 + 20 t deg (wraps past 180 at 0.5 s).  Frames every 50 ms (counter k, tick
    5k at 0.05 k s) report roll 11, pitch 0, yaw 20 t + 5 (the firmware's heading starts near 0).
    By hand: the frames at 0.50, 0.55, 0.60 s interpolate across an empty sample and are left out:
    37 of 40 compared; roll error 1 -> RMS 1; pitch 0; yaw error -165 everywhere, relative to the
    first frame 0 -> RMS 0 (the wrap at 180 must not show)."""
    import numpy as np

    from frontend.board_run import rms_errors
    from traces.format import read_trace, write_trace

    t = np.arange(0, 2.001, 0.01)
    roll = np.full_like(t, 10.0)
    roll[50:61] = np.nan
    yaw = (170 + 20 * t + 180) % 360 - 180
    z = np.zeros_like(t)
    path = tmp_path / "tr.csv"
    write_trace(path, t, {"acc_x": z, "acc_y": z, "acc_z": z - 2.5, "gyro_x": z + 2.5,
                          "gyro_y": z + 2.5, "gyro_z": z + 2.5, "true_roll": roll,
                          "true_pitch": z, "true_yaw": yaw}, {"source": "test"})
    frames = [Frame(k, 0, 11.0, 0.0, 20 * 0.05 * k + 5, *([0.0] * 12), t=0.05 * k + 0.04)
              for k in range(40)]
    ticks = [Tick(n * 10, n * 10 + 3) for n in range(5 * 40)]
    run = SimpleNamespace(spec=SimpleNamespace(clock_hz=1000.0), ticks=ticks, frames=frames,
                          trace=read_trace(path))
    rms = rms_errors(run)
    assert rms["frames"] == 37
    assert abs(rms["roll"] - 1.0) < 1e-9 and abs(rms["pitch"]) < 1e-9 and rms["yaw"] < 1e-6
