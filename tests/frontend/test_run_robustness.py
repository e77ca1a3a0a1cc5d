"""`python -m emulator run` with bad input and misbehaving firmware: every refusal comes before
the run, with one line and exit status 2; a firmware that fails (violations, halts, never
completes a tick) exits 1; violations cost bounded memory and a runaway stops; the output folder
is all or nothing, locked, and never a symlink's target."""
import fcntl
import os
from pathlib import Path

import pytest

from frontend import board_run, outdir
from frontend.board_run import main as run_main
from peripherals import board as board_mod

CORES = ["python", "c"]

RUNAWAY = """\
        .sect ".vectors"
        .word start
        .text
start:  ldi 0x4000, ar0         ; 0x400000 << 8 = 0x400000: the I/O space's start
        lsh 8, ar0
loop:   sti r0, *ar0++          ; writes everywhere, most of it decoded by nothing
        br loop
"""
STUCK = """\
        .sect ".vectors"
        .word start
        .text
start:  br start                ; never enables the timer: no tick, ever
"""
HALTS = """\
        .sect ".vectors"
        .word start
        .text
start:  idle                    ; IE = 0: nothing can wake it
"""


def _src(tmp_path, name, text):
    p = tmp_path / f"{name}.asm"
    p.write_text(text)
    return str(p)


def _core():
    from emulator import ccore
    return CORES if ccore.extension() is not None else ["python"]


# ---- refused before the run, exit 2 -------------------------------------------------------------
@pytest.mark.parametrize("argv, message", [
    (["--clock", "1e6"], "outside what C31 parts run at (1 to 60 MHz)"),     # Hz given as MHz
    (["--clock", "1e-6"], "outside what C31 parts run at"),
    (["--clock", "61"], "outside what C31 parts run at"),
    (["--seconds", "1e9"], "holds only 56.6 s"),
    (["--seconds", "57"], "holds only 56.6 s"),
    (["--max-violations", "x"], "--max-violations: 'x' is not a whole number"),
    (["--stop-after-violations", "0"], "--stop-after-violations must be >= 1"),
])
def test_bad_options_exit_2_before_running(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    assert run_main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()                          # nothing was run or written


@pytest.mark.parametrize("value, message", [
    ("nan", "must be a finite number, not nan"),
    ("inf", "must be a finite number, not inf"),
    ("1", "outside what C31 parts run at"),
    ("100_000_000", "must be <= 60000000.0"),
])
def test_board_file_clock_checked(tmp_path, capsys, value, message):
    b = tmp_path / "b.toml"
    b.write_text(f'[board]\nname = "x"\nclkin_hz = {value}\n')
    assert run_main(["--board", str(b), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert str(b) in err and "clkin_hz" in err and message in err


def test_out_that_is_a_file_or_symlink_or_someone_elses_folder(tmp_path, capsys, standin):
    f = tmp_path / "file"
    f.write_text("x")
    link = tmp_path / "link"
    target = tmp_path / "target"
    target.mkdir()
    link.symlink_to(target)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    for out, message in ((f, "is a file, not a folder"), (link, "is a symbolic link"),
                         (mine, "a folder that a run did not make")):
        assert run_main(["--image", str(standin), "--seconds", "0.05", "--out", str(out)]) == 2
        assert message in capsys.readouterr().err
    assert f.read_text() == "x" and (mine / "notes.txt").read_text() == "keep"
    assert not list(target.iterdir())


def test_a_second_run_into_the_same_folder_is_refused(tmp_path, capsys, standin):
    out = tmp_path / "out"
    fd = os.open(tmp_path / ".out.lock", os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)                 # another run holds it
    try:
        assert run_main(["--image", str(standin), "--seconds", "0.05", "--out", str(out)]) == 2
        assert "another run is writing into it" in capsys.readouterr().err
    finally:
        os.close(fd)
    assert run_main(["--image", str(standin), "--seconds", "0.05", "--out", str(out)]) == 0


# ---- all or nothing -----------------------------------------------------------------------------
def test_interrupted_or_failed_write_keeps_the_previous_run(tmp_path, capsys, standin,
                                                            monkeypatch):
    out = tmp_path / "out"
    assert run_main(["--image", str(standin), "--seconds", "0.1", "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert outdir.MARKER in before and "summary.txt" in before

    def interrupted(folder, run, text):
        (folder / "frames.csv").write_text("half")
        raise KeyboardInterrupt
    monkeypatch.setattr(board_run, "write_outputs", interrupted)
    assert run_main(["--image", str(standin), "--seconds", "0.2", "--out", str(out)]) == 130
    assert "interrupted" in capsys.readouterr().err

    def broken(folder, run, text):
        (folder / "frames.csv").write_text("half")
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(board_run, "write_outputs", broken)
    assert run_main(["--image", str(standin), "--seconds", "0.2", "--out", str(out)]) == 2
    assert "No space left on device" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".out.")) == \
        [".out.lock"]                              # no staging folder left behind


def _folder_with(path: Path, text: str) -> None:
    with outdir.OutputFolder(path) as folder:
        (folder.staging / "summary.txt").write_text(text)
        folder.commit()


def test_interrupt_as_the_staging_folder_is_made_leaves_nothing(tmp_path, monkeypatch):
    """Ctrl-C just after the staging folder came into being (inside the call that made it):
    no staging folder is left, the old results stay and the lock is free again."""
    from tests.interrupts import ctrl_c_after
    out = tmp_path / "out"
    _folder_with(out, "old")
    ctrl_c_after(monkeypatch, "mkdir")
    with pytest.raises(KeyboardInterrupt):
        outdir.OutputFolder(out)
    monkeypatch.undo()
    assert sorted(p.name for p in tmp_path.iterdir()) == [".out.lock", "out"]
    assert (out / "summary.txt").read_text() == "old"
    _folder_with(out, "new")                       # not locked any more
    assert (out / "summary.txt").read_text() == "new"


def test_interrupt_between_the_commits_two_renames_puts_the_old_folder_back(tmp_path,
                                                                            monkeypatch):
    """The commit moves the old folder aside, then the staged one into place: Ctrl-C between
    the two leaves the old results where they were, and nothing else."""
    from tests.interrupts import ctrl_c_after
    out = tmp_path / "out"
    _folder_with(out, "old")
    with pytest.raises(KeyboardInterrupt):
        with outdir.OutputFolder(out) as folder:
            (folder.staging / "summary.txt").write_text("new")
            ctrl_c_after(monkeypatch, "rename")    # the first rename: the old folder aside
            folder.commit()
    monkeypatch.undo()
    assert sorted(p.name for p in tmp_path.iterdir()) == [".out.lock", "out"]
    assert (out / "summary.txt").read_text() == "old"


def test_a_new_run_replaces_the_folder_whole(tmp_path, standin):
    out = tmp_path / "out"
    assert run_main(["--image", str(standin), "--seconds", "0.1", "--out", str(out)]) == 0
    (out / "stale.png").write_bytes(b"from an older --plot run")
    assert run_main(["--image", str(standin), "--seconds", "0.1", "--out", str(out)]) == 0
    assert not (out / "stale.png").exists()


# ---- failing firmware, exit 1 -------------------------------------------------------------------
@pytest.mark.parametrize("core", _core())
def test_firmware_that_never_ticks_fails(tmp_path, capsys, core):
    out = tmp_path / "o"
    assert run_main(["--firmware", _src(tmp_path, "stuck", STUCK), "--seconds", "0.1",
                     "--out", str(out), "--core", core]) == 1
    text = capsys.readouterr().out
    assert "FAILED: no complete tick in 0.1 s" in text


@pytest.mark.parametrize("core", _core())
def test_firmware_that_halts_fails_with_its_state(tmp_path, capsys, core):
    out = tmp_path / "o"
    assert run_main(["--firmware", _src(tmp_path, "halts", HALTS), "--seconds", "0.05",
                     "--out", str(out), "--core", core]) == 1
    text = capsys.readouterr().out
    assert "the CPU halted (idle)" in text
    assert "CPU at the halt: PC=" in text and " ST=" in text


@pytest.mark.parametrize("core", _core())
def test_runaway_firmware_is_stopped_with_bounded_violations(tmp_path, capsys, core):
    out = tmp_path / "o"
    assert run_main(["--firmware", _src(tmp_path, "runaway", RUNAWAY), "--seconds", "2",
                     "--out", str(out), "--core", core, "--max-violations", "25",
                     "--stop-after-violations", "3000"]) == 1
    text = capsys.readouterr().out
    assert "the CPU halted (violation-limit)" in text
    total = int(text.split("violations: ")[1].split()[0])
    # the compiled core hands its reports over in blocks: it stops at the next block's end
    from emulator.cabi import REPORTS_FLUSH
    assert 3000 <= total <= 3000 + REPORTS_FLUSH
    assert f"{total - 25} not kept (over --max-violations 25), by kind:" in text
    assert "x bus: write of # to #: no memory or device there" in text
    rows = (out / "violations.csv").read_text().splitlines()
    assert len(rows) == 1 + 25


def test_violations_are_kept_up_to_the_limit_then_counted():
    ctx = board_mod.BoardContext(type("S", (), {"now": 0, "clock_hz": 1e6})(), keep=3,
                                 stop_after=10)
    stops = []
    ctx.on_limit = stops.append
    for k in range(12):
        ctx.violation_at("adc", f"read at 0x{k:06X} before {k}.5 us", k, 0x40)
    assert len(ctx.violations) == 3 and ctx.violation_count == 12
    assert ctx.dropped == {"adc: read at # before # us": 9}
    assert stops == ["10 violations"]               # once, when the limit is reached


JUMPS_AWAY = """\
        .sect ".vectors"
        .word start
        .text
start:  br 0x700000             ; into memory nothing decodes: every fetch is a violation
"""


@pytest.mark.skipif(_core() == ["python"], reason="needs the compiled core")
def test_both_cores_report_the_same_violations_of_a_runaway(tmp_path):
    spec = board_run.board_spec(None, None)
    image = board_run.assemble_firmware(_src(tmp_path, "jump", JUMPS_AWAY), spec, {})
    runs = [board_run.run_board(spec, image, None, 0.01, core=core, max_violations=40,
                                stop_after_violations=10_000) for core in CORES]
    vp, vc = (r.result.violations for r in runs)
    assert len(vp) == len(vc) == 40
    assert vp == vc
    assert vp[0].pc == 0x700000 and "read of 0x700000" in vp[0].what


def test_voltages_beyond_the_converter_range_are_warned_per_channel_with_the_first_time():
    import dataclasses

    import numpy as np

    from traces import DEFAULT_TRACE
    from traces.format import read_trace
    tr = read_trace(DEFAULT_TRACE)
    acc = np.array(tr.columns["acc_x"])
    k = int(np.searchsorted(tr.t, tr.t[0] + 0.25))
    acc[k:k + 3] = [7.0, 7.5, 7.0]                 # beyond +5 V on three samples from 0.25 s
    gyro = np.array(tr.columns["gyro_z"])
    gyro[-1] = -6.0                                # and one at the very end
    bent = dataclasses.replace(tr, columns={**tr.columns, "acc_x": acc, "gyro_z": gyro})
    spec = board_run.board_spec(None, None)
    image = board_run.load_program(board_run._parser().parse_args([]), spec)
    run = board_run.run_board(spec, image, bent, 0.5)
    w = run.report["warnings"]
    assert len(w) == 2
    assert w[0].startswith("acc_x beyond adc's") and "in 3 samples from t = 0.250000 s" in w[0]
    assert "max 7.5 V" in w[0] and "clipped, OTR set" in w[0]
    assert w[1].startswith("gyro_z beyond") and "in 1 samples" in w[1] and "min -6 V" in w[1]
    assert "warning: acc_x beyond" in board_run.summary(run)
    clean = board_run.run_board(spec, image, tr, 0.1)
    assert clean.report["warnings"] == []
