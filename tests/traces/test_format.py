"""imu-trace v1: round trip, sampler, and every validation error (file:line in the message)."""
import gzip
import re

import numpy as np
import pytest

from traces import format as F
from traces.format import Trace, TraceError, TraceRangeError, read_trace, write_trace

HEADER = "t,acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z"


def _write(tmp_path, text, name="x.csv", gz=False):
    p = tmp_path / (name + (".gz" if gz else ""))
    data = text.encode("utf-8")
    p.write_bytes(gzip.compress(data) if gz else data)
    return p


def _rows(n, dt=0.001, t0=0.0):
    return "".join(f"{t0 + k * dt:.6f},0.1,0.2,-2.5,2.5,2.5,2.5\n" for k in range(n))


def _sample_columns(n=50):
    t = np.arange(n) * 0.002
    cols = {
        "acc_x": np.sin(t), "acc_y": np.cos(t), "acc_z": -2.5 + 0.01 * t,
        "gyro_x": 2.5 + t, "gyro_y": 2.5 - t, "gyro_z": np.full(n, 2.5),
        "true_roll": np.where(np.arange(n) % 7 == 3, np.nan, 10 * t),
        "moving": (np.arange(n) > 20).astype(float),
        "extra_numbers": np.arange(n) * 0.5,
    }
    return t, cols


# ---------------------------------------------------------------------------------------------
# round trip
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("suffix", [".csv", ".csv.gz"])
def test_round_trip(tmp_path, suffix):
    t, cols = _sample_columns()
    meta = {"source": "unit test", "rate_hz": "500", "notes": "first free note\nsecond note"}
    path = tmp_path / ("a" + suffix)
    write_trace(path, t, cols, meta)
    tr = read_trace(path)
    assert tr.path == str(path)
    np.testing.assert_array_equal(tr.t, np.round(t, 6))
    # every value comes back as its fixed-format decimal (volts 5 decimals, angles 4)
    for name in ("acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z"):
        np.testing.assert_allclose(tr.columns[name], cols[name], atol=0.5e-5, rtol=0)
    roll = tr.columns["true_roll"]
    assert np.array_equal(np.isnan(roll), np.isnan(cols["true_roll"]))      # empty <-> NaN
    np.testing.assert_allclose(roll[~np.isnan(roll)], cols["true_roll"][~np.isnan(roll)],
                               atol=0.5e-4, rtol=0)
    np.testing.assert_array_equal(tr.columns["moving"], cols["moving"])
    np.testing.assert_allclose(tr.columns["extra_numbers"], cols["extra_numbers"])
    assert tr.meta == meta
    assert list(tr.columns) == ["acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z",
                                "true_roll", "moving", "extra_numbers"]


def test_rewrite_gives_identical_bytes(tmp_path):
    t, cols = _sample_columns()
    a, b = tmp_path / "a.csv.gz", tmp_path / "b.csv.gz"
    write_trace(a, t, cols, {"source": "x"})
    tr = read_trace(a)
    write_trace(b, tr.t, tr.columns, tr.meta)
    assert a.read_bytes() == b.read_bytes()      # gzip header has no name and mtime 0


def test_fixed_formats_in_file(tmp_path):
    t, cols = _sample_columns(3)
    p = tmp_path / "a.csv"
    write_trace(p, t, cols, {})
    lines = p.read_text().splitlines()
    assert lines[0] == "# imu-trace v1"
    assert lines[1] == "t,acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z,true_roll,moving,extra_numbers"
    # row 1: t = 0.002 -> sin = 0.0019999987, cos = 0.999998, -2.5 + 0.00002 = -2.49998
    assert lines[3] == ("0.002000,0.00200,1.00000,-2.49998,2.50200,2.49800,2.50000,0.0200,0,"
                        "0.500000")


def test_unknown_text_column_is_kept(tmp_path):
    p = _write(tmp_path, "# imu-trace v1\n" + HEADER + ",label\n"
               "0.000,0,0,0,2.5,2.5,2.5,start\n0.001,0,0,0,2.5,2.5,2.5,\n")
    tr = read_trace(p)
    assert tr.columns["label"].tolist() == ["start", ""]


def test_columns_selection_and_dtype(tmp_path):
    t, cols = _sample_columns()
    p = tmp_path / "a.csv"
    write_trace(p, t, cols, {})
    tr = read_trace(p, columns=(), dtype=np.float32)
    assert list(tr.columns) == list(F.VOLT_COLUMNS)
    assert tr.columns["acc_x"].dtype == np.float32 and tr.t.dtype == np.float64


def test_chunked_reading_matches(tmp_path, monkeypatch):
    t, cols = _sample_columns(200)
    p = tmp_path / "a.csv"
    write_trace(p, t, cols, {})
    whole = read_trace(p)
    monkeypatch.setattr(F, "CHUNK_ROWS", 7)
    parts = read_trace(p)
    for name in whole.columns:
        np.testing.assert_array_equal(whole.columns[name], parts.columns[name])


def test_duration_and_rate(tmp_path):
    p = _write(tmp_path, "# imu-trace v1\n# rate_hz: 1000\n" + HEADER + "\n" + _rows(11))
    tr = read_trace(p)
    assert tr.duration == pytest.approx(0.010)
    assert tr.rate_hz == pytest.approx(1000.0)
    assert tr.meta["rate_hz"] == "1000"
    assert len(tr) == 11


def test_blank_lines_and_crlf_are_accepted(tmp_path):
    text = "# imu-trace v1\r\n\r\n# k: v\r\n" + HEADER + "\r\n" + _rows(3).replace("\n", "\r\n") \
        + "\r\n"
    tr = read_trace(_write(tmp_path, text))
    assert len(tr) == 3 and tr.meta == {"k": "v"}


# ---------------------------------------------------------------------------------------------
# sampler
# ---------------------------------------------------------------------------------------------
def _trace(t, x):
    return Trace(t=np.asarray(t, float), columns={"acc_x": np.asarray(x, float)}, path="mem")


def test_sampler_interpolates_linearly():
    s = _trace([0.0, 0.01, 0.02, 0.05], [1.0, 2.0, 0.0, 3.0]).sampler("acc_x")
    # hand values: halfway 1 -> 2 is 1.5; a quarter of the way 2 -> 0 is 1.5; 0.03 is 1/3 of
    # the way 0 -> 3 over 0.02 .. 0.05, so 1.0
    assert s(0.005) == pytest.approx(1.5)
    assert s(0.0125) == pytest.approx(1.5)
    assert s(0.03) == pytest.approx(1.0)
    assert s(0.05) == 3.0 and s(0.0) == 1.0 and s(0.01) == 2.0
    assert s(0.001) == pytest.approx(1.1)          # backwards jump falls back to bisection
    assert s(0.049) == pytest.approx(2.9)          # far forward jump


def test_sampler_range_errors():
    s = _trace([1.0, 1.01, 1.02], [0.0, 1.0, 2.0]).sampler("acc_x")
    for bad in (0.999999, 1.0200001, float("nan")):
        with pytest.raises(TraceRangeError, match=r"mem: time .* outside the trace \[1.0, 1.02\]"):
            s(bad)
    assert issubclass(TraceRangeError, TraceError)


def test_sampler_is_fast_for_increasing_scalar_calls():
    import time
    n = 200001
    t = np.arange(n) * 1e-3
    s = _trace(t, np.sin(t)).sampler("acc_x")
    ts = (np.arange(100000) * 1.7e-3 + 0.0003).tolist()
    start = time.perf_counter()
    vals = [s(x) for x in ts]
    elapsed = time.perf_counter() - start

    def plain(x, x0=0.25, x1=0.5, t0=0.0, t1=1.0):     # the interpolation's own arithmetic
        return x0 + (x1 - x0) * (x - t0) / (t1 - t0)
    start = time.perf_counter()
    [plain(x) for x in ts]
    reference = time.perf_counter() - start
    # independent check of a few values: linear interpolation between the two samples
    for x, v in zip(ts[::9999], vals[::9999]):
        i = int(x // 1e-3)
        w = (x - t[i]) / 1e-3
        assert v == pytest.approx(np.sin(t[i]) * (1 - w) + np.sin(t[i + 1]) * w, abs=1e-12)
    # against the same calls of plain arithmetic, so the machine's load does not decide: a
    # search over the whole column per call (numpy interp on 200k samples) is about 1000 times it
    assert elapsed < 30 * reference, f"{elapsed / reference:.1f} times plain arithmetic"


def test_channel_errors():
    tr = _trace([0, 0.001], [0, 1])
    assert tr.channel("t") is tr.t
    with pytest.raises(TraceError, match="mem: no column 'gyro_q'"):
        tr.channel("gyro_q")


# ---------------------------------------------------------------------------------------------
# validation errors: each names file:line
# ---------------------------------------------------------------------------------------------
def _error(tmp_path, text, gz=False):
    p = _write(tmp_path, text, gz=gz)
    with pytest.raises(TraceError) as e:
        read_trace(p)
    return str(e.value), str(p)


@pytest.mark.parametrize("gz", [False, True])
def test_missing_magic_line(tmp_path, gz):
    msg, p = _error(tmp_path, HEADER + "\n" + _rows(3), gz)
    assert msg.startswith(f"{p}:1: missing '# imu-trace v1' first line")


def test_wrong_version(tmp_path):
    msg, p = _error(tmp_path, "# imu-trace v2\n" + HEADER + "\n" + _rows(3))
    assert msg.startswith(f"{p}:1: missing '# imu-trace v1'")


def test_missing_column(tmp_path):
    msg, p = _error(tmp_path, "# imu-trace v1\n# a: b\nt,acc_x,acc_y,gyro_x,gyro_y,gyro_z\n"
                    "0,0,0,2.5,2.5,2.5\n")
    assert msg.startswith(f"{p}:3: missing column(s) acc_z")


def test_duplicate_column(tmp_path):
    msg, p = _error(tmp_path, "# imu-trace v1\n" + HEADER + ",acc_x\n")
    assert msg.startswith(f"{p}:2: column 'acc_x' appears twice")


def test_no_header_row(tmp_path):
    msg, p = _error(tmp_path, "# imu-trace v1\n# only: comments\n")
    assert msg.startswith(f"{p}:2: no header row")


def test_bad_number(tmp_path):
    rows = _rows(5).splitlines()
    rows[3] = rows[3].replace(",0.2,", ",0.2x,")
    msg, p = _error(tmp_path, "# imu-trace v1\n" + HEADER + "\n" + "\n".join(rows) + "\n")
    assert msg == f"{p}:6: bad number '0.2x' in column acc_y"


def test_bad_number_in_optional_column(tmp_path):
    msg, p = _error(tmp_path, "# imu-trace v1\n" + HEADER + ",true_roll\n"
                    "0.000,0,0,0,2.5,2.5,2.5,1.0\n0.001,0,0,0,2.5,2.5,2.5,abc\n")
    assert msg == f"{p}:4: bad number 'abc' in column true_roll"


def test_empty_optional_field_is_nan(tmp_path):
    p = _write(tmp_path, "# imu-trace v1\n" + HEADER + ",true_roll,temp_c\n"
               "0.000,0,0,0,2.5,2.5,2.5,,20\n0.001,0,0,0,2.5,2.5,2.5,1.5, \n")
    tr = read_trace(p)
    assert np.isnan(tr.columns["true_roll"][0]) and tr.columns["true_roll"][1] == 1.5
    assert np.isnan(tr.columns["temp_c"][1])


def test_nan_voltage_empty(tmp_path):
    msg, p = _error(tmp_path, "# imu-trace v1\n" + HEADER + "\n"
                    "0.000,0,0,0,2.5,2.5,2.5\n0.001,0,0,0,2.5,,2.5\n")
    assert msg == f"{p}:4: NaN voltage (empty field) in column gyro_y"


def test_nan_voltage_literal(tmp_path):
    msg, p = _error(tmp_path, "# imu-trace v1\n" + HEADER + "\n"
                    "0.000,0,0,0,2.5,2.5,2.5\n0.001,0,0,nan,2.5,2.5,2.5\n")
    assert msg == f"{p}:4: NaN voltage ('nan') in column acc_z"


def test_non_increasing_time(tmp_path):
    msg, p = _error(tmp_path, "# imu-trace v1\n" + HEADER + "\n" + _rows(3)
                    + "0.001000,0,0,0,2.5,2.5,2.5\n")
    assert msg == f"{p}:6: time not increasing: 0.001 s after 0.002 s"


def test_non_increasing_time_across_chunks(tmp_path, monkeypatch):
    monkeypatch.setattr(F, "CHUNK_ROWS", 3)
    msg, p = _error(tmp_path, "# imu-trace v1\n" + HEADER + "\n" + _rows(3)
                    + "0.002000,0,0,0,2.5,2.5,2.5\n")
    assert msg == f"{p}:6: time not increasing: 0.002 s after 0.002 s"


def test_rate_below_100_hz(tmp_path):
    msg, p = _error(tmp_path, "# imu-trace v1\n" + HEADER + "\n" + _rows(3)
                    + "0.0125,0,0,0,2.5,2.5,2.5\n")
    assert msg.startswith(f"{p}:6: time step of 0.010500 s exceeds 0.01 s")


def test_empty_time(tmp_path):
    msg, p = _error(tmp_path, "# imu-trace v1\n" + HEADER + "\n,0,0,0,2.5,2.5,2.5\n")
    assert msg == f"{p}:3: empty time"


def test_wrong_field_count(tmp_path):
    msg, p = _error(tmp_path, "# imu-trace v1\n" + HEADER + "\n" + _rows(2)
                    + "0.003,0,0,0,2.5,2.5\n")
    assert msg == f"{p}:5: expected 7 fields, found 6"


def test_too_few_samples(tmp_path):
    msg, p = _error(tmp_path, "# imu-trace v1\n" + HEADER + "\n" + _rows(1))
    assert msg == f"{p}:3: needs at least 2 samples, found 1"


def test_repeated_header_key(tmp_path):
    msg, p = _error(tmp_path, "# imu-trace v1\n# seed: 1\n# seed: 2\n" + HEADER + "\n")
    assert msg == f"{p}:3: header key 'seed' repeated (first on line 2)"


def test_not_utf8(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_bytes(b"# imu-trace v1\n" + HEADER.encode() + b"\n0.0,\xff,0,0,2.5,2.5,2.5\n")
    with pytest.raises(TraceError, match=re.escape(str(p)) + r":\d+: not UTF-8"):
        read_trace(p)


def test_damaged_gzip(tmp_path):
    data = gzip.compress(("# imu-trace v1\n" + HEADER + "\n" + _rows(5000)).encode())
    p = tmp_path / "cut.csv.gz"
    p.write_bytes(data[: len(data) // 2])
    with pytest.raises(TraceError, match=re.escape(str(p)) + r":\d+: damaged gzip data"):
        read_trace(p)


def test_missing_file(tmp_path):
    p = tmp_path / "nope.csv"
    with pytest.raises(TraceError, match=re.escape(str(p)) + ": cannot open"):
        read_trace(p)


# ---------------------------------------------------------------------------------------------
# writer errors
# ---------------------------------------------------------------------------------------------
def test_writer_refuses_invalid_data(tmp_path):
    t, cols = _sample_columns(5)
    p = tmp_path / "w.csv"
    bad = dict(cols, acc_x=np.array([0, 1, np.nan, 0, 0.0]))
    with pytest.raises(TraceError, match="NaN voltage in column acc_x at row 3"):
        write_trace(p, t, bad, {})
    with pytest.raises(TraceError, match=r"not strictly increasing .*data row 3"):
        write_trace(p, np.array([0, 1, 1, 2, 3]) * 1e-3, cols, {})
    with pytest.raises(TraceError, match="missing column"):
        write_trace(p, t, {"acc_x": t}, {})
    with pytest.raises(TraceError, match="line break"):
        write_trace(p, t, cols, {"source": "a\nb"})
    with pytest.raises(TraceError, match="bad header key"):
        write_trace(p, t, cols, {"a key": "b"})


def test_non_finite_time(tmp_path):
    msg, p = _error(tmp_path, "# imu-trace v1\n" + HEADER + "\n" + _rows(2)
                    + "inf,0,0,0,2.5,2.5,2.5\n")
    assert msg == f"{p}:5: time is not a finite number (inf)"


def test_sampler_on_float32_column(tmp_path):
    t, cols = _sample_columns()
    p = tmp_path / "a.csv"
    write_trace(p, t, cols, {})
    tr = read_trace(p, dtype=np.float32)
    s = tr.sampler("gyro_x")                     # gyro_x = 2.5 + t, linear: exact in between
    assert s(0.013) == pytest.approx(2.513, abs=1e-6)
