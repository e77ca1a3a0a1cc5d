"""`python -m emulator batch`: the cross product of its inputs, parallel runs whose results do not
depend on the worker or the order, the report (runs.csv, summary.txt, junit.xml), resuming, a
worker that dies, a bad SPEC refused before anything runs, and the same rows on a Dask cluster."""
import csv
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from frontend import batch
from frontend.board_run import board_spec, load_program, _parser, run_board
from traces import STANDARD

SECONDS = "1.5"
ROBOT, STATIC = str(STANDARD["robot"]), str(STANDARD["static"])


def _rows(out: Path):
    with open(out / "runs.csv", newline="") as f:
        return list(csv.DictReader(f))


def _strip(rows):
    return [{k: v for k, v in r.items() if k not in ("wall_s", "outputs")} for r in rows]


def _spec(tmp_path, text):
    p = tmp_path / "spec.toml"
    p.write_text(text)
    return str(p)


SPEC = f"""
traces = [{ROBOT!r}, {STATIC!r}]
generate = {{profile = "robot", seeds = "3..4", seconds = 51}}
seconds = {SECONDS}
golden = true
"""


@pytest.fixture(scope="module")
def two_jobs(tmp_path_factory):
    d = tmp_path_factory.mktemp("batch")
    out = d / "out"
    rc = batch.main([_spec(d, SPEC), "--out", str(out), "--jobs", "2"])
    return rc, out, d


def test_cross_product_and_report(two_jobs):
    rc, out, _ = two_jobs
    assert rc == 0
    rows = _rows(out)
    assert [r["trace"] for r in rows] == [ROBOT, STATIC, "generated robot", "generated robot"]
    assert [r["seed"] for r in rows] == ["", "", "3", "4"]
    assert [r["golden"] for r in rows] == ["ok", "ok", "", ""]     # standard traces only
    assert all(r["failed"] == "0" and r["seconds"] == SECONDS for r in rows)
    assert len({r["key"] for r in rows}) == 4
    junit = ET.parse(out / "junit.xml").getroot()
    assert junit.get("tests") == "4" and junit.get("failures") == "0"
    assert len(junit.findall("testcase")) == 4
    text = (out / "summary.txt").read_text()
    assert text.startswith("4 runs, 0 failed\n") and "worst tick:" in text


def test_rows_are_what_a_single_run_gives(two_jobs):
    _, out, _ = two_jobs
    spec = board_spec(None, None)
    image = load_program(_parser().parse_args([]), spec)
    run = run_board(spec, image, ROBOT, float(SECONDS))
    row = _rows(out)[0]
    assert int(row["worst_cycles"]) == run.report["max_cycles"]
    assert int(row["frames"]) == len(run.frames)
    assert int(row["violations"]) == 0


def test_one_worker_gives_the_same_rows(two_jobs, tmp_path):
    _, out, d = two_jobs
    one = tmp_path / "one"
    assert batch.main([_spec(tmp_path, SPEC), "--out", str(one), "--jobs", "1"]) == 0
    assert _strip(_rows(one)) == _strip(_rows(out))


def test_resume_runs_only_what_is_missing(two_jobs, tmp_path):
    _, out, _ = two_jobs
    again = tmp_path / "again"
    again.mkdir()
    rows = _rows(out)
    with open(again / "runs.csv", "w", newline="") as f:        # as if interrupted after 3 runs
        w = csv.DictWriter(f, batch.RUN_COLUMNS, lineterminator="\n")
        w.writeheader()
        w.writerows([rows[0], rows[1], rows[3]])
    assert batch.main([_spec(tmp_path, SPEC), "--out", str(again), "--jobs", "1"]) == 0
    got = _rows(again)
    assert [r["key"] for r in got] == [r["key"] for r in rows]     # back in run order
    assert got[0] == rows[0] and got[1] == rows[1] and got[3] == rows[3]   # not run again
    assert _strip([got[2]]) == _strip([rows[2]])


def _dies_on_static(task):
    if task["trace"] == STATIC:
        os._exit(3)                                   # the worker process dies
    return _real_run_task(task)


_real_run_task = batch.run_task


def test_a_worker_that_dies_costs_only_its_run(tmp_path, monkeypatch):
    monkeypatch.setattr(batch, "run_task", _dies_on_static)
    out = tmp_path / "o"
    spec = _spec(tmp_path, f"traces = [{ROBOT!r}, {STATIC!r}]\nseconds = 0.5\n")
    assert batch.main([spec, "--out", str(out), "--jobs", "1"]) == 1
    rows = _rows(out)
    assert rows[0]["failed"] == "0"
    assert rows[1]["failed"] == "1" and rows[1]["reason"] == f"worker died ({batch.TRIES} tries)"
    junit = ET.parse(out / "junit.xml").getroot()
    assert junit.get("failures") == "1"
    assert junit.findall("testcase")[1].find("failure").get("message").startswith("worker died")


def test_with_and_without_the_compass_side_by_side(tmp_path):
    out = tmp_path / "o"
    assert batch.main([_spec(tmp_path, f"traces = [{ROBOT!r}]\ncompass = ['on', 'off']\n"),
                       "--seconds", "5.6", "--out", str(out), "--golden"]) == 0
    on, off = _rows(out)
    assert (on["compass"], off["compass"]) == ("on", "off") and on["key"] != off["key"]
    assert on["golden"] == "ok" and off["golden"] == ""        # the goldens have the compass
    # roll and pitch: the same algorithm; the compass's receive interrupt delays a tick's
    # conversions by microseconds now and then (TINT0 waits for INT2), a code differs here and there
    assert float(on["rms_roll"]) == pytest.approx(float(off["rms_roll"]), abs=0.002)
    # the board file's compass by default: the same run as "on"
    out2 = tmp_path / "o2"
    assert batch.main(["--trace", ROBOT, "--seconds", "5.6", "--out", str(out2)]) == 0
    (dflt,) = _rows(out2)
    assert dflt["compass"] == "" and dflt["rms_yaw"] == on["rms_yaw"]


def test_a_failing_run_exits_1_and_is_listed(tmp_path, capsys):
    src = tmp_path / "stuck.asm"
    src.write_text('        .sect ".vectors"\n        .word start\n        .text\n'
                   'start:  br start\n')
    out = tmp_path / "o"
    assert batch.main(["--trace", ROBOT, "--firmware", str(src), "--seconds", "0.1", "--out",
                       str(out)]) == 1
    text = capsys.readouterr().out
    assert "1 runs, 1 failed" in text and "no complete tick" in text


@pytest.mark.parametrize("spec_text, argv, message", [
    ("tracez = []\n", [], "unknown key 'tracez'"),
    ("traces = ['/nonexistent/*.csv.gz']\n", [], "matches no file"),
    ("traces = [%r]\nboards = ['/nonexistent.toml']\n" % ROBOT, [], "nonexistent.toml"),
    ("traces = [%r]\nseconds = 100\n" % ROBOT, [], "holds only 56.6 s"),
    ("generate = {profile = 'robot', seeds = '5..1'}\n", [], "generate.seeds"),
    ("generate = {profile = 'nope', seeds = '1'}\n", [], "is not a profile"),
    ("traces = [%r]\n" % ROBOT, ["--jobs", "0"], "--jobs must be >= 1"),
    ("traces = [%r]\ndefines = ['A=1']\n" % ROBOT, [], "defines apply to firmware sources"),
    ("traces = [%r]\ncompass = ['maybe']\n" % ROBOT, [], "compass 'maybe': must be 'on' or 'off'"),
])
def test_bad_spec_refused_before_anything_runs(tmp_path, capsys, spec_text, argv, message):
    out = tmp_path / "o"
    assert batch.main([_spec(tmp_path, spec_text), "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not out.exists()


def test_on_a_dask_cluster_the_same_rows(two_jobs, tmp_path):
    distributed = pytest.importorskip("distributed")
    _, out, _ = two_jobs
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        dout = tmp_path / "dask"
        assert batch.main([_spec(tmp_path, SPEC), "--out", str(dout), "--scheduler",
                           cluster.scheduler_address]) == 0
    assert _strip(_rows(dout)) == _strip(_rows(out))


def test_keep_outputs_writes_each_runs_files_and_the_drawn_trace(tmp_path):
    from traces.format import read_trace
    from traces.generate import generate_trace
    out = tmp_path / "o"
    assert batch.main(["--generate", "robot:5:51", "--seconds", "0.5", "--out", str(out),
                       "--keep-outputs", "--jobs", "1"]) == 0
    row = _rows(out)[0]
    folder = Path(row["outputs"])
    assert folder == out / "runs" / row["key"]
    assert (folder / "summary.txt").is_file() and (folder / "frames.csv").is_file()
    kept = read_trace(folder / batch.KEPT_TRACE)
    drawn = generate_trace("robot", 5, 51)
    assert len(kept.t) == len(drawn.t)
    assert abs(kept.columns["acc_x"][:1000] - drawn.columns["acc_x"][:1000]).max() < 1e-5


def test_a_second_batch_into_the_same_folder_is_refused(tmp_path, capsys):
    import fcntl
    out = tmp_path / "o"
    out.mkdir()
    fd = os.open(out / batch.LOCK_FILE, os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        assert batch.main(["--trace", ROBOT, "--seconds", "0.1", "--out", str(out)]) == 2
        assert "another run is writing into it" in capsys.readouterr().err
        assert not (out / "runs.csv").exists()
    finally:
        os.close(fd)
    assert batch.main(["--trace", ROBOT, "--seconds", "0.1", "--out", str(out)]) == 0
