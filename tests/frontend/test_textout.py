"""frontend/textout.py against Python's own formatting ("{:.9f}", str(int)), the reference."""
import numpy as np
import pytest

from frontend import textout


def _times():
    rng = np.random.default_rng(7)
    t = np.concatenate([
        rng.uniform(0, 10800, 20000),                       # a 3-hour run's stop bits
        rng.uniform(0, 1e-6, 2000),
        np.array([0.0, 1e-9, 5e-10, 1.5e-9, 2.5e-9, 0.0499, 0.049739583, 10800.0,
                  np.nextafter(0.5, 1), np.nextafter(0.5, 0), 0.1, 0.2, 0.3, 1 / 3]),
        # exact ties (dyadic times: k x 2^-10 s is a whole number of ns and a half when k is odd)
        np.arange(1, 400, 2) / 1024.0, np.arange(1, 50, 2) / 2048.0 + 7000.0,
        # products x 1e9 that land next to one half (where the fast rounding would be unsure)
        (np.arange(1, 3000) + 0.5) / 1e9,
        (np.arange(1, 3000) * 104167 + 0.5) / 1e9,
        _near_halves(),
    ])
    return t


def _near_halves():
    """Seconds a few ulps either side of a half nanosecond, over 1 ns .. 3 hours: where the
    float product x 10^9 and the exact one may round apart (fixed_ns's band)."""
    rng = np.random.default_rng(11)
    half = (np.floor(10.0 ** rng.uniform(0, 13.03, 4000)) + 0.5) / 1e9
    out = [half]
    for k in range(1, 5):
        out += [half + k * np.spacing(half), half - k * np.spacing(half)]
    return np.concatenate(out)


def test_fixed_ns_matches_python_format():
    t = _times()
    want = [int("{:.9f}".format(v).replace(".", "")) for v in t.tolist()]
    assert textout.fixed_ns(t).tolist() == want


def test_fixed9_strings():
    t = _times()
    assert textout.fixed9_strings(t) == ["{:.9f}".format(v) for v in t.tolist()]


@pytest.mark.parametrize("block", [textout.BLOCK_LINES, 7])
def test_csv_lines_match_python(monkeypatch, block):
    monkeypatch.setattr(textout, "BLOCK_LINES", block)
    rng = np.random.default_rng(1)
    t = np.sort(rng.uniform(0, 5000, 3001))
    u = rng.integers(1, 3, 3001)
    b = rng.integers(0, 256, 3001)
    b[:3] = [0, 9, 10]
    big = rng.integers(0, 2 ** 40, 3001)
    got = textout.csv_lines([textout.fixed9(t), ",", textout.ints(u), ",", textout.ints(b), ";",
                             textout.ints(big)])
    want = "".join(f"{x:.9f},{y},{z};{w}\n" for x, y, z, w in
                   zip(t.tolist(), u.tolist(), b.tolist(), big.tolist())).encode()
    assert got == want


def test_csv_lines_empty_and_errors():
    assert textout.csv_lines([textout.ints(np.array([], dtype=np.int64))]) == b""
    with pytest.raises(ValueError):
        textout.ints([-1])
    with pytest.raises(ValueError):
        textout.fixed_ns([float("nan")])
    with pytest.raises(ValueError):
        textout.csv_lines([textout.ints([1, 2]), ",", textout.ints([1])])


def test_labels_part():
    names = ["1", "host_uart", ""]
    idx = np.array([0, 1, 2, 1, 0, 0], dtype=np.int64)
    got = textout.csv_lines([textout.ints(np.arange(6)), ",", textout.labels(names, idx), "|"])
    want = "".join(f"{i},{names[k]}|\n" for i, k in enumerate(idx.tolist())).encode()
    assert got == want
    with pytest.raises(ValueError):
        textout.labels(names, [3])


def test_frame_values_formatted_once_per_pattern_as_python_formats_each():
    # frames.csv's number columns: "{:.6g}" of each value (Python's own formatting is the
    # reference), "" where not finite; -0.0 is not 0.0 and rounding edges stay exact
    import math

    from frontend.board_run import _fmt_column
    rng = np.random.default_rng(7)
    v = np.concatenate([rng.normal(size=2000) * 10.0 ** rng.integers(-12, 12, 2000),
                        [0.0, -0.0, np.nan, -np.nan, np.inf, -np.inf, 5e-324, -1e-300,
                         123456.5, 999999.5, 0.00012345650, 1e16],
                        np.repeat([1.5, -2.25, 0.1], 700)])
    rng.shuffle(v)
    want = ["{:.6g}".format(x) if math.isfinite(x) else "" for x in v.tolist()]
    assert _fmt_column(v) == want
    assert _fmt_column(np.array([0.0, -0.0, np.nan])) == ["0", "-0", ""]
    assert _fmt_column(np.array([])) == []
