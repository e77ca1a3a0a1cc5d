"""read_trace's fast path and the parsed-trace cache against the careful line-by-line reader
(traces.format._Reader, which stays as the independent reference and the source of every error
message): same values to the bit, same columns, header comments and errors; a cache that is never
stale, written atomically and never required."""
import gzip
import os
import shutil

import numpy as np
import pytest

import traces
from traces import cache as C
from traces import format as F
from traces.format import TraceError, read_trace, write_trace

HEADER = "t,acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z"


def _careful(path, columns=None, dtype=np.float64):
    return F._Reader(path, columns, dtype).read()


def _assert_same(a, b):
    assert a.path == b.path
    assert a.meta == b.meta
    assert list(a.columns) == list(b.columns)
    assert a.t.dtype == b.t.dtype == np.float64
    assert a.t.tobytes() == b.t.tobytes()
    for name in a.columns:
        x, y = a.columns[name], b.columns[name]
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert x.tobytes() == y.tobytes(), name


@pytest.fixture
def cache_env(monkeypatch):
    monkeypatch.delenv(C.ENV, raising=False)


def _entries(trace_path):
    root = trace_path.parent / C.FOLDER
    return sorted(p for p in root.iterdir()) if root.is_dir() else []


# ---------------------------------------------------------------------------------------------
# the shipped traces: fast path and cache against the careful reader, bit for bit
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(traces.STANDARD))
def test_shipped_traces_bit_identical(tmp_path, cache_env, name):
    src = traces.STANDARD[name]
    path = tmp_path / src.name                       # a copy: the cache goes into tmp_path
    shutil.copyfile(src, path)
    ref = _careful(path)
    _assert_same(read_trace(path, cache=False), ref)
    _assert_same(read_trace(path), ref)              # parses and writes the cache
    assert len(_entries(path)) == 1
    _assert_same(read_trace(path), ref)              # from the cache
    ref32 = _careful(path, (), np.float32)
    _assert_same(read_trace(path, (), np.float32), ref32)
    _assert_same(read_trace(path, (), np.float32, cache=False), ref32)


def test_small_blocks_split_lines_anywhere(tmp_path, monkeypatch, cache_env):
    """Blocks of 61 bytes: every line is cut somewhere; the values cannot change (the first
    4000 rows of a recording, with its empty truth fields: every cut position many times)."""
    import gzip
    src = traces.STANDARD["broad-14_undisturbed_slow_translation_with_breaks_B"]
    with gzip.open(src, "rt", newline="") as f:
        head = "".join(line for _, line in zip(range(4000), f))
    part = tmp_path / "part.csv"
    part.write_text(head, newline="")
    ref = _careful(part)
    monkeypatch.setattr(F, "FAST_BLOCK", 61)
    _assert_same(read_trace(part, cache=False), ref)


def test_text_column_and_odd_fields_read_as_before(tmp_path, cache_env):
    """Files the fast path cannot vouch for (a text column, exponents, a quoted field, CRLF,
    blank lines) come out exactly as the careful reader makes them."""
    texts = [
        "# imu-trace v1\n" + HEADER + ",label\n0.000,0,0,0,2.5,2.5,2.5,start\n"
        "0.001,0,0,0,2.5,2.5,2.5,\n",
        "# imu-trace v1\n" + HEADER + ",true_roll\n0.000,1e-3,0,0,2.5,2.5,2.5,nan\n"
        "0.001, 2.5E+0,0,0,2.5,2.5,2.5,\n0.002,\"0.5\",0,0,2.5,2.5,2.5,1_0\n",
        "# imu-trace v1\r\n\r\n# k: v\r\n" + HEADER + "\r\n0.000,0,0,0,2.5,2.5,2.5\r\n\r\n"
        "\n0.001,0,0,0,2.5,2.5,2.5\r\n",
    ]
    for k, text in enumerate(texts):
        p = tmp_path / f"odd{k}.csv"
        p.write_text(text, newline="")
        _assert_same(read_trace(p), _careful(p))
        _assert_same(read_trace(p, cache=False), _careful(p))


def test_voltages_false_keeps_truth_only(tmp_path, cache_env):
    src = traces.STANDARD["robot"]
    tr = read_trace(src, columns=F.ATTITUDE_COLUMNS, voltages=False, cache=False)
    assert list(tr.columns) == list(F.ATTITUDE_COLUMNS)
    ref = _careful(src, F.ATTITUDE_COLUMNS)
    assert tr.t.tobytes() == ref.t.tobytes()
    for c in F.ATTITUDE_COLUMNS:
        assert tr.columns[c].tobytes() == ref.columns[c].tobytes()


# ---------------------------------------------------------------------------------------------
# errors: the careful reader's messages, whatever the fast path saw
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("rows, msg", [
    ("0.000,0,0,0,2.5,2.5,2.5\n0.001,0,0,0,2.5,,2.5\n",
     ":4: NaN voltage (empty field) in column gyro_y"),
    ("0.000,0,0,0,2.5,2.5,2.5\n0.001,0,0,nan,2.5,2.5,2.5\n", ":4: NaN voltage ('nan') in column acc_z"),
    ("0.000,0,0,0,2.5,2.5,2.5\n0.001,0,0.2x,0,2.5,2.5,2.5\n", ":4: bad number '0.2x' in column acc_y"),
    ("0.000,0,0,0,2.5,2.5,2.5\n0.000,0,0,0,2.5,2.5,2.5\n", ":4: time not increasing"),
    ("0.000,0,0,0,2.5,2.5,2.5\n0.0125,0,0,0,2.5,2.5,2.5\n", ":4: time step of 0.012500 s"),
    ("0.000,0,0,0,2.5,2.5,2.5\n0.001,0,0,0,2.5,2.5\n", ":4: expected 7 fields, found 6"),
    ("0.000,0,0,0,2.5,2.5,2.5\n", ":3: needs at least 2 samples, found 1"),
])
@pytest.mark.parametrize("gz", [False, True])
def test_errors_name_file_and_line(tmp_path, cache_env, rows, msg, gz):
    p = tmp_path / ("bad.csv.gz" if gz else "bad.csv")
    data = ("# imu-trace v1\n" + HEADER + "\n" + rows).encode()
    p.write_bytes(gzip.compress(data) if gz else data)
    with pytest.raises(TraceError) as e:
        read_trace(p)
    assert str(e.value).startswith(f"{p}{msg}")
    assert _entries(p) == [] or not any(q.name.endswith(".npy") for d in _entries(p)
                                        for q in d.iterdir())


def test_header_errors_are_the_careful_readers(tmp_path, cache_env):
    cases = [("# imu-trace v1\n# seed: 1\n# seed: 2\n" + HEADER + "\n", ":3: header key 'seed' repeated"),
             ("# imu-trace v1\nt,acc_x\x00,acc_y\n", ":2: missing column(s) acc_x, acc_z, gyro_x"),
             ("# imu-trace v1\nt," + "a" * 140000 + "\n", ":3: unreadable CSV (field larger"),
             ("# imu-trace v1\r# k: v\n" + HEADER + "\n", ":3: needs at least 2 samples, found 0"),
             ("\ufeff# imu-trace v1\n" + HEADER + ",acc_x\n", ":2: column 'acc_x' appears twice")]
    for k, (text, msg) in enumerate(cases):
        p = tmp_path / f"h{k}.csv"
        p.write_bytes(text.encode())
        with pytest.raises(TraceError) as e:
            read_trace(p)
        with pytest.raises(TraceError) as ref:
            _careful(p)
        assert str(e.value) == str(ref.value) and str(e.value).startswith(f"{p}{msg}"), str(e.value)


def test_error_deep_in_a_long_file(tmp_path, cache_env):
    """A bad field 30,000 lines down (past many fast-path blocks) is still reported at its line."""
    rows = [f"{k * 0.002:.6f},0.1,0.2,-2.5,2.5,2.5,2.5" for k in range(40000)]
    rows[30000] = rows[30000].replace(",0.2,", ",0.2.0,")
    p = tmp_path / "long.csv"
    p.write_text("# imu-trace v1\n" + HEADER + "\n" + "\n".join(rows) + "\n")
    with pytest.raises(TraceError, match=r"long.csv:30003: bad number '0.2.0' in column acc_y"):
        read_trace(p)


# ---------------------------------------------------------------------------------------------
# the cache
# ---------------------------------------------------------------------------------------------
def _sample(tmp_path, n=300, seed=0, name="s.csv.gz"):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.002
    cols = {c: rng.uniform(-2, 2, n) for c in F.VOLT_COLUMNS}
    cols["true_roll"] = rng.uniform(-90, 90, n)
    p = tmp_path / name
    write_trace(p, t, cols, {"source": "test", "seed": str(seed)})
    return p


def test_cache_entry_layout_and_key(tmp_path, cache_env):
    p = _sample(tmp_path)
    read_trace(p)
    (entry,) = _entries(p)
    digest = C.file_digest(p)
    assert entry.name == f"{p.name}.{digest}.{F.RULES}"
    files = sorted(q.name for q in entry.iterdir())
    assert files == ["c0.npy", "c1.npy", "c2.npy", "c3.npy", "c4.npy", "c5.npy", "c6.npy",
                     "c7.npy", "entry.json"]
    a = np.load(entry / "c7.npy")
    assert a.dtype == np.float64 and a.tobytes() == _careful(p).columns["true_roll"].tobytes()


def test_second_read_comes_from_the_cache(tmp_path, cache_env, monkeypatch):
    p = _sample(tmp_path)
    first = read_trace(p)
    monkeypatch.setattr(F._FastReader, "_scan", lambda *a, **k: pytest.fail("parsed again"))
    second = read_trace(p)
    _assert_same(first, second)
    col = second.columns["acc_x"]
    assert C.mapping(col) is not None                # memory-mapped, so its pages can go back
    assert not col.flags.writeable                   # read-only: release_rows drops no write
    with pytest.raises(ValueError):
        col[0] = 99.0
    c = col.copy()
    c[0] = 99.0
    _assert_same(read_trace(p), first)


def test_release_rows_gives_pages_back_and_values_stay(tmp_path, cache_env):
    """After release_rows the process holds fewer resident pages of the column (mincore-free
    check: /proc/self/smaps Rss of the mapping), and reading gives the same values again."""
    import mmap
    import re
    p = _sample(tmp_path, n=50_000)            # a column of about 100 pages
    read_trace(p)
    tr = read_trace(p)
    col = tr.columns["acc_x"]
    want = np.array(col)                             # touches every page
    mm = C.mapping(col)[0]

    def rss_kb():
        text = open("/proc/self/smaps").read()
        addr = np.frombuffer(mm, dtype=np.uint8).ctypes.data
        total = 0
        for m in re.finditer(r"^([0-9a-f]+)-([0-9a-f]+) .*?\nRss:\s+(\d+) kB", text, re.M | re.S):
            lo, hi = int(m.group(1), 16), int(m.group(2), 16)
            if lo <= addr < hi:
                total += int(m.group(3))
        return total
    if not hasattr(mmap, "MADV_DONTNEED") or rss_kb() == 0:
        pytest.skip("no madvise or no /proc smaps here")
    before = rss_kb()
    C.release_rows(col, len(col))
    after = rss_kb()
    assert after < before / 4, (before, after)
    assert np.array_equal(np.array(col), want)       # read from the file again
    # a run reading it again from the start releases again only after a rewind
    C.release_rows(col, len(col))
    assert rss_kb() > before / 2                     # already released once: nothing done
    C.release_rows(col, len(col), rewind=True)
    np.array(col)                                    # the run reads it again ...
    C.release_rows(col, len(col) // 2)               # ... and gives back what it passed
    assert rss_kb() < 0.75 * before, (before, rss_kb())


def test_columns_are_added_as_asked(tmp_path, cache_env):
    p = _sample(tmp_path)
    read_trace(p, columns=())
    (entry,) = _entries(p)
    assert not (entry / "c7.npy").exists()
    _assert_same(read_trace(p), _careful(p))
    assert (entry / "c7.npy").exists()


def test_cache_is_never_stale(tmp_path, cache_env):
    """Other bytes under the same name, size and mtime: the content hash tells them apart."""
    p = _sample(tmp_path, name="s.csv")
    before = read_trace(p)
    st = p.stat()
    data = bytearray(p.read_bytes())
    k = data.rindex(b",") + 2                        # a digit of the last row's true_roll
    data[k] = ord("7") if data[k] != ord("7") else ord("3")
    p.write_bytes(bytes(data))
    os.utime(p, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert p.stat().st_size == st.st_size and p.stat().st_mtime_ns == st.st_mtime_ns
    after = read_trace(p)
    _assert_same(after, _careful(p))
    assert after.columns["true_roll"][-1] != before.columns["true_roll"][-1]
    assert len(_entries(p)) == 1                     # the old entry of this name is gone


def test_unwritable_cache_is_skipped(tmp_path, monkeypatch):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("x")
    monkeypatch.setenv(C.ENV, str(blocker / "cache"))
    p = _sample(tmp_path)
    _assert_same(read_trace(p), _careful(p))
    assert not (tmp_path / C.FOLDER).exists()


def test_cache_can_be_switched_off_or_moved(tmp_path, monkeypatch):
    p = _sample(tmp_path)
    monkeypatch.setenv(C.ENV, "off")
    read_trace(p)
    assert not (tmp_path / C.FOLDER).exists()
    monkeypatch.setenv(C.ENV, str(tmp_path / "elsewhere"))
    _assert_same(read_trace(p), _careful(p))
    assert len(list((tmp_path / "elsewhere").iterdir())) == 1
    monkeypatch.delenv(C.ENV)
    read_trace(p, cache=False)
    assert not (tmp_path / C.FOLDER).exists()


def test_failed_write_leaves_nothing(tmp_path, cache_env, monkeypatch):
    p = _sample(tmp_path)

    def broken(self):
        raise OSError("disk full")

    monkeypatch.setattr(C.ColumnWriter, "finish", broken)
    _assert_same(read_trace(p), _careful(p))          # parsed into memory instead
    root = tmp_path / C.FOLDER
    assert not root.exists() or list(root.iterdir()) == []


def test_file_changing_while_read_is_not_cached(tmp_path, cache_env, monkeypatch):
    """The key is the hash of the bytes parsed: when it differs from the hash the lookup used
    (the file changed in between), nothing is stored under the lookup's key."""
    p = _sample(tmp_path)
    monkeypatch.setattr(C, "file_digest", lambda path: "0" * 64)
    _assert_same(read_trace(p), _careful(p))
    root = tmp_path / C.FOLDER
    assert not root.exists() or list(root.iterdir()) == []


def test_damaged_entry_is_not_used(tmp_path, cache_env):
    p = _sample(tmp_path)
    read_trace(p)
    (entry,) = _entries(p)
    col = entry / "c1.npy"
    col.write_bytes(col.read_bytes()[:200])         # truncated (as by a crash without fsync)
    _assert_same(read_trace(p), _careful(p))
    (entry / "entry.json").write_text("{not json")
    _assert_same(read_trace(p), _careful(p))


def test_no_temporary_files_left(tmp_path, cache_env):
    p = _sample(tmp_path)
    read_trace(p, columns=())
    read_trace(p)
    names = [q.name for q in (tmp_path / C.FOLDER).rglob("*")]
    assert names and not any(n.startswith(".tmp-") for n in names)
