"""Robustness of the trace tools against bad input and bad luck: writers that replace a file only
when the new one is complete, Ctrl-C and a closed stdout in `python -m traces`, endless inputs
(/dev/zero, gzip bombs) stopped by the reader's size caps, and non-physical voltages refused by
the fast path, the cache and the careful reader alike."""
import gzip
import os
import signal
import subprocess
import sys
import time
import tracemalloc
import zlib
from pathlib import Path

import numpy as np
import pytest

import traces
from tests.interrupts import ctrl_c_after
from traces import cache as C
from traces import cli
from traces import format as F
from traces import generate as G
from traces.format import TraceError, TraceWriter, read_trace, write_trace

ROOT = Path(__file__).resolve().parents[2]
HEADER = "t,acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z"


@pytest.fixture(autouse=True)
def cache_dir(tmp_path, monkeypatch):
    """Every read's cache goes to a folder of its own (not beside the shipped traces)."""
    d = tmp_path / "cache"
    monkeypatch.setenv(C.ENV, str(d))
    return d


def _run(*argv, **kw):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "traces", *argv], capture_output=True, text=True,
                          cwd=ROOT, env=env, timeout=120, **kw)


def _trace_text(rows: int = 50, volts: str = "0.01000,0.02000,-1.00000,2.50000,2.50000,2.50000"):
    body = "".join(f"{k * 0.005:.6f},{volts}\n" for k in range(rows))
    return f"# imu-trace v1\n# source: test\n{HEADER}\n{body}"


def _write_small(path: Path, n: int = 50) -> None:
    t = np.arange(n) * 0.005
    cols = {c: np.full(n, 0.5) for c in F.VOLT_COLUMNS}
    write_trace(path, t, cols, {"source": "test"})


def _listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def _err_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err.strip()


# ---------------------------------------------------------------------------------------------
# writers: a complete file or the old one
# ---------------------------------------------------------------------------------------------
def test_failed_generate_leaves_existing_trace_untouched(tmp_path):
    out = tmp_path / "out" / "robot.csv"
    out.parent.mkdir()
    good = _run("generate", "robot", "-o", str(out), "--seconds", "60", "--rate", "100")
    assert good.returncode == 0, good.stderr
    before = out.read_bytes()
    bad = _run("generate", "robot", "-o", str(out), "--seconds", "60", "--rate", "100",
               "--set", "acc.noise=x1e300")
    assert bad.returncode == 2
    assert bad.stderr == f"error: {out}: NaN voltage in column acc_x at row 6\n"
    assert out.read_bytes() == before
    assert _listing(out.parent) == ["robot.csv"]          # no temporary file left
    read_trace(out)


def test_interrupted_generate_leaves_old_file_and_no_temporary(tmp_path, capsys, monkeypatch):
    out = tmp_path / "t.csv.gz"
    _write_small(out)
    before = out.read_bytes()
    real = G.Generation.chunks

    def chunks_then_ctrl_c(self):
        it = real(self)
        yield next(it)
        raise KeyboardInterrupt

    monkeypatch.setattr(G.Generation, "chunks", chunks_then_ctrl_c)
    rc = cli.main(["generate", "robot", "-o", str(out), "--rate", "100"])
    assert rc == 130
    assert capsys.readouterr().err == "interrupted\n"
    assert out.read_bytes() == before
    assert _listing(tmp_path) == ["t.csv.gz"]
    new = tmp_path / "new.csv"
    assert cli.main(["generate", "robot", "-o", str(new), "--rate", "100"]) == 130
    assert not new.exists() and _listing(tmp_path) == ["t.csv.gz"]


#: the child of the SIGINT test: it notes the SIGINT disposition and mask it inherited (a process
#: started with SIGINT ignored rightly keeps ignoring it, and a test runner's worker may hand
#: that on), makes them the interpreter's usual ones, then runs `python -m traces ARGS`
_SIGINT_CHILD = """
import os, runpy, signal, sys
with open(os.environ["SIGINT_STATE_FILE"], "w") as f:
    f.write(f"inherited handler {signal.getsignal(signal.SIGINT)!r}, blocked "
            f"{sorted(signal.pthread_sigmask(signal.SIG_BLOCK, []))}")
signal.signal(signal.SIGINT, signal.default_int_handler)
signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
sys.argv = ["traces", *sys.argv[1:]]
runpy.run_module("traces", run_name="__main__", alter_sys=True)
"""


def test_sigint_during_generate_exits_130_without_traceback(tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    out = work / "static.csv"
    state = tmp_path / "sigint-state.txt"
    # (faulthandler: a child that does not stop is made to show where it is, below)
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONFAULTHANDLER": "1",
           "SIGINT_STATE_FILE": str(state)}
    p = subprocess.Popen([sys.executable, "-c", _SIGINT_CHILD, "generate", "static", "-o",
                          str(out)], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not any(n.endswith(".tmp") for n in _listing(work)):       # writing has begun
            assert p.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        p.send_signal(signal.SIGINT)
        try:
            _, err = p.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            p.send_signal(signal.SIGABRT)
            _, err = p.communicate(timeout=30)
            pytest.fail(f"still running 60 s after SIGINT ({state.read_text()}); its threads "
                        f"then:\n{err}")
    finally:
        p.kill()
    assert p.returncode == 130
    assert err == "interrupted\n"
    assert _listing(work) == ["cache"] or _listing(work) == []


@pytest.mark.parametrize("where", ["open", "fchmod", "fdopen"])
def test_interrupt_as_the_temporary_file_is_made_leaves_nothing(tmp_path, monkeypatch, where):
    """Ctrl-C is raised between any two bytecodes: here just after the writer's temporary file
    came into being (in the call that made it, or in the next steps of its set-up); the file is
    removed and the destination is untouched."""
    out = tmp_path / "a.csv"
    _write_small(out)
    before = out.read_bytes()
    ctrl_c_after(monkeypatch, where)
    with pytest.raises(KeyboardInterrupt):
        TraceWriter(out, ["t", *F.VOLT_COLUMNS])
    monkeypatch.undo()
    assert _listing(tmp_path) == ["a.csv"] and out.read_bytes() == before


def test_writer_exception_inside_with_keeps_old_file(tmp_path):
    out = tmp_path / "a.csv"
    _write_small(out)
    before = out.read_bytes()
    with pytest.raises(RuntimeError):
        with TraceWriter(out, ["t", *F.VOLT_COLUMNS]) as w:
            w.write(np.arange(10) * 0.005, {c: np.zeros(10) for c in F.VOLT_COLUMNS})
            raise RuntimeError("stop")
    bad = {c: np.zeros(10) for c in F.VOLT_COLUMNS}
    bad["gyro_z"][3] = np.nan
    with pytest.raises(TraceError, match="NaN voltage in column gyro_z at row 4"):
        write_trace(out, np.arange(10) * 0.005, bad)
    assert out.read_bytes() == before
    assert _listing(tmp_path) == ["a.csv"]


def test_written_file_has_usual_permissions(tmp_path):
    out = tmp_path / "a.csv"
    _write_small(out)
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask
    out.chmod(0o640)
    _write_small(out, 60)                  # a replaced file keeps its mode
    assert out.stat().st_mode & 0o777 == 0o640 and len(read_trace(out)) == 60


def test_symlink_destination_is_refused(tmp_path, capsys):
    target = tmp_path / "real.csv"
    _write_small(target)
    before = target.read_bytes()
    link = tmp_path / "link.csv"
    link.symlink_to(target.name)
    rc = cli.main(["generate", "robot", "-o", str(link)])
    assert rc == 2
    assert _err_line(capsys) == (f"error: {link}: is a symbolic link; not writing through it "
                                 f"(remove it or give the real path)")
    assert link.is_symlink() and target.read_bytes() == before
    dangling = tmp_path / "dangling.csv"
    dangling.symlink_to("nowhere.csv")
    with pytest.raises(TraceError, match="is a symbolic link"):
        _write_small(dangling)
    assert not (tmp_path / "nowhere.csv").exists()
    assert _listing(tmp_path) == ["dangling.csv", "link.csv", "real.csv"]


def test_folder_destination_is_refused(tmp_path, capsys):
    assert cli.main(["generate", "robot", "-o", str(tmp_path)]) == 2
    assert _err_line(capsys) == f"error: {tmp_path}: is a folder, not a file"


# ---------------------------------------------------------------------------------------------
# the command line: bad folders, closed stdout
# ---------------------------------------------------------------------------------------------
def test_standard_out_that_is_a_file(tmp_path, capsys):
    f = tmp_path / "plain.txt"
    f.write_text("x")
    assert cli.main(["standard", "--out", str(f)]) == 2
    assert _err_line(capsys) == (f"error: {f}: is not a folder (--out names the folder to write "
                                 f"into)")
    assert cli.main(["standard", "--out", str(f / "sub")]) == 2
    assert _err_line(capsys) == f"error: {f / 'sub'}: cannot make the folder: Not a directory"
    assert f.read_text() == "x"


def test_info_into_a_closed_pipe_ends_quietly(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT), C.ENV: str(tmp_path / "cache")}
    p = subprocess.Popen([sys.executable, "-m", "traces", "info", str(traces.DEFAULT_TRACE)],
                         cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()                  # like `| head` that has already gone: the write fails
    _, err = p.communicate(timeout=120)
    assert err.decode() == ""
    assert p.returncode == cli.EXIT_BROKEN_PIPE == 141


# ---------------------------------------------------------------------------------------------
# endless and huge inputs
# ---------------------------------------------------------------------------------------------
def _bounded(fn, seconds: float = 20.0, megabytes: float = 100.0):
    tracemalloc.start()
    t0 = time.monotonic()
    try:
        with pytest.raises(TraceError) as ei:
            fn()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert time.monotonic() - t0 < seconds
    assert peak < megabytes * 1e6, peak
    return str(ei.value)


@pytest.mark.parametrize("cache", [True, False])
def test_dev_zero_is_a_trace_error(cache):
    msg = _bounded(lambda: read_trace("/dev/zero", cache=cache))
    assert msg == ("/dev/zero:1: missing '# imu-trace v1' first line (found a line longer than "
                   "131072 characters)")


def test_dev_zero_on_the_command_line(capsys):
    assert cli.main(["info", "/dev/zero"]) == 2
    assert _err_line(capsys).startswith("error: /dev/zero:1: missing '# imu-trace v1' first line")


def test_endless_line_after_the_header(tmp_path):
    p = tmp_path / "long.csv"
    p.write_text(_trace_text(5) + "1" * 3_000_000)
    msg = _bounded(lambda: read_trace(p))
    assert msg == f"{p}:9: line longer than 131072 characters"


def _gzip_stream(path: Path, head: bytes, piece: bytes, total: int) -> None:
    """head, then piece repeated to about `total` bytes, as gzip members (one compressed
    megabyte repeated: the file stays small, and a reader must decompress it all)."""
    block = piece * max(1, (1 << 20) // len(piece))
    member = gzip.compress(block, 9, mtime=0)
    with open(path, "wb") as f:
        f.write(gzip.compress(head, mtime=0))
        for _ in range(total // len(block)):
            f.write(member)


def test_gzip_bomb_of_zeros(tmp_path):
    p = tmp_path / "bomb.csv.gz"
    _gzip_stream(p, b"", b"\0", 1 << 30)          # 1 GB of zeros in about 1 MB
    assert p.stat().st_size < 2 << 20
    msg = _bounded(lambda: read_trace(p))
    assert msg.startswith(f"{p}:1: missing '# imu-trace v1' first line")


def test_gzip_bomb_of_comments(tmp_path, monkeypatch):
    assert F.MAX_HEADER_BYTES == 1 << 20
    monkeypatch.setattr(F, "MAX_HEADER_BYTES", 1 << 16)      # the same code path, faster
    p = tmp_path / "bomb.csv.gz"
    _gzip_stream(p, b"# imu-trace v1\n", b"#\n", 1 << 30)
    msg = _bounded(lambda: read_trace(p))
    assert msg == (f"{p}:32770: header (comments) longer than 65536 characters without a header "
                   f"row")


def test_size_cap_of_the_text(tmp_path, monkeypatch):
    """A trace larger than MAX_TRACE_BYTES: a plain file is refused by its size, a gzip file when
    its text passes the cap; fast path and careful reader alike."""
    text = _trace_text(2000)
    plain = tmp_path / "big.csv"
    plain.write_text(text)
    packed = tmp_path / "big.csv.gz"
    packed.write_bytes(gzip.compress(text.encode()))
    monkeypatch.setattr(F, "MAX_TRACE_BYTES", 50_000)
    size = plain.stat().st_size
    for reader in (lambda p: read_trace(p), lambda p: F._Reader(p, None, np.float64).read()):
        with pytest.raises(TraceError) as ei:
            reader(plain)
        assert str(ei.value) == (f"{plain}: {size:,} bytes, larger than 50,000 bytes of text (the "
                                 f"largest trace accepted: 24 h at 1 kHz with 16 columns)")
        with pytest.raises(TraceError) as ei:
            reader(packed)
        assert str(ei.value).startswith(f"{packed}:")
        assert "larger than 50,000 bytes of text" in str(ei.value)
    assert F.MAX_TRACE_BYTES == 50_000
    monkeypatch.undo()
    assert F.MAX_TRACE_BYTES == 24 * 3600 * 1000 * 16 * 12
    assert len(read_trace(packed)) == 2000


def test_many_long_fields_do_not_blow_up_the_careful_reader(tmp_path):
    """numpy's str arrays are as wide as the longest field: chunks are cut by size, not rows."""
    p = tmp_path / "wide.csv"
    row = ",".join(["0"] * 7 + ["1" * 100_000]) + "\n"
    p.write_text("# imu-trace v1\n" + HEADER + ",x\n" + row * 300)
    msg = _bounded(lambda: read_trace(p), megabytes=150)      # was about 1 GB
    assert msg == f"{p}:4: time not increasing: 0.0 s after 0.0 s"


def test_one_long_text_field_among_many_short_ones(tmp_path):
    """An unknown text column as one str array would be 20,001 x 131,000 characters (10 GB)."""
    p = tmp_path / "text.csv"
    rows = [f"{k * 0.005:.6f},0,0,0,0,0,0,{'a' * 131_000 if k == 0 else 'b'}\n"
            for k in range(20_001)]
    p.write_text("# imu-trace v1\n" + HEADER + ",note\n" + "".join(rows))
    tracemalloc.start()
    try:
        tr = read_trace(p)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 200e6, peak
    note = tr.columns["note"]
    assert len(note) == 20_001 and note[0] == "a" * 131_000 and note[1] == "b"
    assert tr.columns["acc_x"].dtype == np.float64


@pytest.mark.parametrize("rest", ["\r", "\n\n", "\r\n\r\n"])
def test_data_of_blank_lines_only(tmp_path, rest):
    """Found by fuzzing: the fast path raised ValueError on a block left empty by blank lines."""
    p = tmp_path / "blank.csv"
    p.write_bytes(f"# imu-trace v1\n{HEADER}\n{rest}".encode())
    for read in (lambda: read_trace(p), lambda: read_trace(p, cache=False),
                 lambda: F._Reader(p, None, np.float64).read()):
        with pytest.raises(TraceError, match=r"needs at least 2 samples, found 0"):
            read()


# ---------------------------------------------------------------------------------------------
# non-physical voltages
# ---------------------------------------------------------------------------------------------
def _bad_volt_file(tmp_path, value: str, column: int = 1) -> Path:
    rows = [[f"{k * 0.005:.6f}", "0.5", "0.5", "-1.0", "2.5", "2.5", "2.5"] for k in range(20)]
    rows[7][column] = value
    p = tmp_path / "bad.csv"
    p.write_text("# imu-trace v1\n" + HEADER + "\n" + "".join(",".join(r) + "\n" for r in rows))
    return p


@pytest.mark.parametrize("value,column,msg", [
    ("1e300", 1, "voltage '1e300' in column acc_x is not a physical value (beyond +-1000 V)"),
    ("-1000.5", 6, "voltage '-1000.5' in column gyro_z is not a physical value (beyond +-1000 V)"),
    ("inf", 3, "voltage 'inf' in column acc_z is not a physical value (beyond +-1000 V)"),
    ("-Infinity", 4, "voltage '-Infinity' in column gyro_x is not a physical value "
                     "(beyond +-1000 V)"),
    ("nan", 2, "NaN voltage ('nan') in column acc_y"),
    ("", 5, "NaN voltage (empty field) in column gyro_y"),
])
def test_non_physical_voltage_same_error_on_every_path(tmp_path, value, column, msg):
    p = _bad_volt_file(tmp_path, value, column)
    want = f"{p}:10: {msg}"
    for read in (lambda: read_trace(p), lambda: read_trace(p, cache=False),
                 lambda: read_trace(p, columns=(), voltages=False),
                 lambda: F._Reader(p, None, np.float64).read()):
        with pytest.raises(TraceError) as ei:
            read()
        assert str(ei.value) == want
    for data in (p.read_bytes(), gzip.compress(p.read_bytes())):
        q = tmp_path / "bad2.csv.gz"
        q.write_bytes(data)
        with pytest.raises(TraceError) as ei:
            read_trace(q)
        assert str(ei.value) == f"{q}:10: {msg}"


def test_every_channel_at_1e300(tmp_path, capsys):
    p = tmp_path / "huge.csv"
    p.write_text(_trace_text(30, ",".join(["1e300"] * 6)))
    assert cli.main(["info", str(p)]) == 2
    assert _err_line(capsys) == (f"error: {p}:4: voltage '1e300' in column acc_x is not a physical "
                                 f"value (beyond +-1000 V)")


def test_limit_itself_is_accepted_and_truth_columns_are_free(tmp_path):
    p = tmp_path / "edge.csv"
    rows = "".join(f"{k * 0.005:.6f},1000,-1000,0,0,0,0,1e300,\n" for k in range(20))
    p.write_text("# imu-trace v1\n" + HEADER + ",true_x,true_y\n" + rows)
    for tr in (read_trace(p), read_trace(p), F._Reader(p, None, np.float64).read()):
        assert tr.columns["acc_x"][0] == 1000 and tr.columns["acc_y"][0] == -1000
        assert tr.columns["true_x"][0] == 1e300 and np.isnan(tr.columns["true_y"]).all()


def test_writer_refuses_non_physical_voltage(tmp_path):
    cols = {c: np.zeros(10) for c in F.VOLT_COLUMNS}
    cols["acc_y"][2] = 1e300
    with pytest.raises(TraceError) as ei:
        write_trace(tmp_path / "w.csv", np.arange(10) * 0.005, cols)
    assert str(ei.value) == (f"{tmp_path / 'w.csv'}: voltage 1e+300 in column acc_y at row 3 is "
                             f"not a physical value (beyond +-1000 V)")
    assert _listing(tmp_path) == []


def test_cached_trace_does_not_bypass_the_limit(tmp_path, cache_dir, monkeypatch):
    """An entry written under other rules (here: a looser limit) is never served."""
    p = tmp_path / "t.csv"
    p.write_text(_trace_text(30, "500,0,0,0,0,0"))
    monkeypatch.setattr(F, "MAX_ABS_VOLTS", 1e4)
    assert read_trace(p).columns["acc_x"][0] == 500         # cached under the looser rules
    assert read_trace(p).digest is not None                  # ... and read back from the cache
    monkeypatch.setattr(F, "MAX_ABS_VOLTS", 100.0)
    with pytest.raises(TraceError, match=r":4: voltage '500' in column acc_x is not a physical "
                                         r"value \(beyond \+-100 V\)"):
        read_trace(p)
    monkeypatch.undo()
    assert F.rules() == F.RULES
    assert read_trace(p).columns["acc_x"][0] == 500
