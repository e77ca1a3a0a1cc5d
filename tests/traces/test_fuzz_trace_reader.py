"""Property-based fuzzing of read_trace: arbitrary bytes and text, and mutations of a small valid
trace (the head of the shipped robot trace, plain and gzip), must give a Trace or a TraceError,
never another exception, with bounded memory (tracemalloc peak under 200 MB).  The fast path (with
and without the cache) and the careful reader must agree: the same error message, or the same
values to the bit.

Examples per test: FUZZ_EXAMPLES (environment; default a CI run of a few seconds per test).
Derandomized, so a CI failure repeats.
`FUZZ_EXAMPLES=5000 pytest tests/traces/test_fuzz_trace_reader.py` runs a longer search.
"""
import gzip
import os
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import traces
from traces import cache as C
from traces import format as F
from traces.format import Trace, TraceError, read_trace

EXAMPLES = int(os.environ.get("FUZZ_EXAMPLES", "50"))
PEAK_LIMIT = 200e6

FUZZ = settings(max_examples=EXAMPLES, derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _seed_text() -> bytes:
    """The shipped robot trace's header comments, header row and first 40 rows."""
    with gzip.open(traces.DEFAULT_TRACE, "rb") as f:
        lines = []
        for line in f:
            lines.append(line)
            if sum(not ln.startswith(b"#") for ln in lines) > 41:
                break
    keep = [ln for ln in lines if ln.startswith(b"#")][:6]          # a few comments suffice
    body = [ln for ln in lines if not ln.startswith(b"#")]
    return b"".join(keep + body[:41])


SEED = _seed_text()
SEED_LINES = SEED.splitlines(keepends=True)

TOKENS = [b"", b" ", b"nan", b"NaN", b"inf", b"-inf", b"1e300", b"-1e300", b"1000", b"1000.00001",
          b"1e-320", b"-0", b"-0.0", b"0x10", b"1_0", b"\xd9\xa1", b"+1", b"1.", b".5", b"-.5",
          b"1e5", b"9" * 20, b"0." + b"1" * 30, b'"1"', b'"', b"\r", b"\r\n", b"\n", b",", b"\x00",
          b"\xff", b"\xef\xbb\xbf", b"#", b"# imu-trace v1", b"t", b"acc_x", b"true_roll",
          b"0.010000", b"0.0100000", b"1e-3", b"  2.5  ", b"2.5\t"]


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz")
    old = os.environ.get(C.ENV)
    os.environ[C.ENV] = str(d / "cache")
    fsync = os.fsync
    os.fsync = lambda fd: None           # the cache's durability is not under test: no disk waits
    tracemalloc.start()
    try:
        yield d
    finally:
        tracemalloc.stop()
        os.fsync = fsync
    if old is None:
        os.environ.pop(C.ENV, None)
    else:
        os.environ[C.ENV] = old


def _outcome(read):
    try:
        tr = read()
    except TraceError as e:
        return ("error", str(e))
    assert isinstance(tr, Trace)
    return ("trace", tr)


def _same(a, b):
    """Outcomes a and b agree: the same error message or the same data to the bit."""
    assert a[0] == b[0], (a, b)
    if a[0] == "error":
        assert a[1] == b[1]
        return
    x, y = a[1], b[1]
    assert x.meta == y.meta and list(x.columns) == list(y.columns)
    assert x.t.tobytes() == y.t.tobytes()
    for name in x.columns:
        u, v = x.columns[name], y.columns[name]
        assert u.dtype == v.dtype and u.shape == v.shape, name
        if u.dtype.kind in "fc":
            assert u.tobytes() == v.tobytes(), name
        else:
            assert list(u) == list(v), name


def _check(work: Path, data: bytes, name: str = "f.csv"):
    """read_trace on `data`: a Trace or a TraceError, the same on every path, bounded memory."""
    p = work / name
    p.write_bytes(data)
    tracemalloc.reset_peak()
    careful = _outcome(lambda: F._Reader(p, None, np.float64).read())
    fast = _outcome(lambda: read_trace(p, cache=False))
    cached = _outcome(lambda: read_trace(p))          # writes the cache when it can vouch
    again = _outcome(lambda: read_trace(p))           # from the cache
    assert tracemalloc.get_traced_memory()[1] < PEAK_LIMIT
    for o in (fast, cached, again):
        _same(o, careful)
    if careful[0] == "trace":
        tr = careful[1]
        assert len(tr) >= 2 and np.all(np.diff(tr.t) > 0)
        for c in F.VOLT_COLUMNS:
            assert np.all(np.abs(tr.columns[c]) <= F.MAX_ABS_VOLTS)
    else:
        assert careful[1].startswith(f"{p}:") or careful[1].startswith(f"{p} ")
        assert "\n" not in careful[1]
    return careful


def test_seed_is_a_valid_trace(work):
    kind, tr = _check(work, SEED)
    assert kind == "trace" and len(tr) == 40 and "true_roll" in tr.columns


@FUZZ
@given(data=st.binary(max_size=3000))
def test_arbitrary_bytes(work, data):
    _check(work, data)


@FUZZ
@given(text=st.text(max_size=1500), magic=st.booleans(), header=st.booleans())
@example(text="\r", magic=True, header=True)      # found: a block of blank lines only (fastcsv)
def test_arbitrary_text(work, text, magic, header):
    head = (F.MAGIC + "\n" if magic else "") + (
        "t,acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z\n" if header else "")
    _check(work, (head + text).encode("utf-8", "surrogatepass"))


_line_ops = st.one_of(
    st.tuples(st.just("drop"), st.integers(0, 60)),
    st.tuples(st.just("dup"), st.integers(0, 60)),
    st.tuples(st.just("swap"), st.integers(0, 60), st.integers(0, 60)),
    st.tuples(st.just("field"), st.integers(0, 60), st.integers(0, 20), st.sampled_from(TOKENS)),
    st.tuples(st.just("field"), st.integers(0, 60), st.integers(0, 20), st.binary(max_size=12)),
    st.tuples(st.just("byte"), st.integers(0, 10 ** 6), st.binary(min_size=0, max_size=3)),
    st.tuples(st.just("delete"), st.integers(0, 10 ** 6), st.integers(1, 50)),
    st.tuples(st.just("cut"), st.integers(0, 10 ** 6)),
)


def _mutate(ops) -> bytes:
    lines = list(SEED_LINES)
    for op in ops:
        kind = op[0]
        if kind in ("drop", "dup") and lines:
            i = op[1] % len(lines)
            lines[i:i + 1] = [] if kind == "drop" else [lines[i], lines[i]]
        elif kind == "swap" and lines:
            i, j = op[1] % len(lines), op[2] % len(lines)
            lines[i], lines[j] = lines[j], lines[i]
        elif kind == "field" and lines:
            i = op[1] % len(lines)
            end = b"\n" if lines[i].endswith(b"\n") else b""
            fields = lines[i][:len(lines[i]) - len(end)].split(b",")
            fields[op[2] % len(fields)] = op[3]
            lines[i] = b",".join(fields) + end
        else:
            data = b"".join(lines)
            k = op[1] % (len(data) + 1)
            if kind == "byte":
                data = data[:k] + op[2] + data[k + 1:]
            elif kind == "delete":
                data = data[:k] + data[k + op[2]:]
            else:
                data = data[:k]
            lines = data.splitlines(keepends=True)
    return b"".join(lines)


@FUZZ
@given(ops=st.lists(_line_ops, min_size=1, max_size=6))
def test_mutated_trace(work, ops):
    _check(work, _mutate(ops))


@FUZZ
@given(ops=st.lists(_line_ops, max_size=4),
       damage=st.lists(st.tuples(st.integers(0, 10 ** 6), st.binary(max_size=2)), max_size=3),
       cut=st.one_of(st.none(), st.integers(0, 10 ** 6)))
def test_mutated_gzip_trace(work, ops, damage, cut):
    data = bytearray(gzip.compress(_mutate(ops), 6, mtime=0))
    for at, b in damage:
        k = at % len(data)
        data[k:k + len(b)] = b
    if cut is not None:
        data = data[:cut % (len(data) + 1)]
    _check(work, bytes(data), "f.csv.gz")
