"""The front end reads the trace's attitude truth itself, once (the board reads only its
sensors' columns), and gets exactly what it had when the board read every column."""
import numpy as np
import pytest

import traces
from frontend import board_run as R
from emulator.imagefile import load_image
from traces import format as F

SECONDS = 0.3


def _run(standin, trace):
    spec = R.board_spec(None, None)
    return R.run_board(spec, load_image(str(standin)), trace, SECONDS, timing=False,
                       compass=False)


def test_truth_read_once_and_equal_to_a_full_read(standin, tmp_path, monkeypatch):
    path = traces.STANDARD["robot"]
    calls = []
    real = F.read_trace

    def counting(p, columns=None, dtype=np.float64, **kw):
        calls.append((tuple(columns) if columns is not None else None, kw.get("voltages", True)))
        return real(p, columns, dtype, **kw)

    monkeypatch.setattr(F, "read_trace", counting)
    run = _run(standin, path)
    # the board's read (its six voltages; the compass unplugged) and the front end's (the
    # attitude truth), no other
    assert calls == [(F.VOLT_COLUMNS, True), (F.ATTITUDE_COLUMNS, False)]
    monkeypatch.setattr(F, "read_trace", real)
    full = F._Reader(path, None, np.float64).read()            # every column, the careful reader
    for c in F.VOLT_COLUMNS + F.ATTITUDE_COLUMNS:
        assert run.trace.columns[c].tobytes() == full.columns[c].tobytes(), c
    old = _run(standin, full)                                  # as before: one Trace with everything
    times = R.measured_times(run, list(run.frames))
    assert len(times) >= 5
    a, b = R.truth_at(run.trace, times), R.truth_at(old.trace, times)
    for c in F.ATTITUDE_COLUMNS:
        assert np.array_equal(a[c], b[c])
    R.write_outputs(tmp_path / "new", run, "x")
    R.write_outputs(tmp_path / "old", old, "x")
    assert (tmp_path / "new" / "frames.csv").read_bytes() == (tmp_path / "old" / "frames.csv").read_bytes()


def test_a_trace_without_truth_still_runs(standin, tmp_path):
    src = F.read_trace(traces.STANDARD["turn"], columns=())
    p = tmp_path / "bare.csv.gz"
    F.write_trace(p, src.t, src.columns, {"source": "test"})
    run = _run(standin, p)
    assert R.truth_at(run.trace, [0.0]) is None
    assert list(run.trace.columns) == list(F.VOLT_COLUMNS)


@pytest.mark.parametrize("window", [1, 7, 1 << 14])
def test_truth_in_windows_is_numpys_interpolation_over_the_whole_trace(monkeypatch, window):
    """truth_at interpolates a window of the trace at a time (an hours-long trace's truth is
    never all in memory): the numbers must be numpy's interp over the whole trace, bit for bit,
    at random times, at the sample times themselves and beyond both ends."""
    tr = F.read_trace(traces.STANDARD["robot"], columns=F.ATTITUDE_COLUMNS)
    rng = np.random.default_rng(7)
    dur = float(tr.t[-1] - tr.t[0])
    times = np.sort(np.concatenate([rng.uniform(-1.0, dur + 1.0, 3000),
                                    (tr.t[::997] - tr.t[0]), [0.0, dur]]))
    monkeypatch.setattr(R, "TRUTH_WINDOW_TIMES", window)
    got = R.truth_at(tr, times)
    t = np.clip(times + float(tr.t[0]), tr.t[0], tr.t[-1])
    for c in ("true_roll", "true_pitch"):
        want = np.interp(t, tr.t, np.asarray(tr.columns[c], dtype=np.float64))
        assert np.array_equal(got[c], want, equal_nan=True), c
    # yaw: the shorter way round between the same two samples, wrapped to [-180, 180)
    y = got["true_yaw"]
    ok = np.isfinite(y)
    assert ok.mean() > 0.99 and (y[ok] >= -180).all() and (y[ok] < 180).all()
    monkeypatch.setattr(R, "TRUTH_WINDOW_TIMES", 1 << 30)
    assert np.array_equal(R.truth_at(tr, times)["true_yaw"], y, equal_nan=True)


def test_has_finds_a_known_value_past_the_first_block():
    col = np.full(200_000, np.nan)
    tr = F.Trace(np.arange(len(col), dtype=np.float64), {"x": col, "y": col.copy()})
    tr.columns["y"][150_001] = 1.0
    assert not tr.has("x") and tr.has("y") and not tr.has("z")
