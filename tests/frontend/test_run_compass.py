"""`python -m emulator run --compass on|off` with the project's firmware: the files and the
summary with and without the compass; a board file without one refuses --compass on."""
import csv
import json

import pytest

from frontend.board_run import main as run_main
from peripherals.boardspec import DEFAULT_BOARD
from tests.speed import needs_fast_core

pytestmark = needs_fast_core
SECONDS = "6"


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("compass")
    out = {}
    for mode in ("on", "off"):
        rc = run_main(["--seconds", SECONDS, "--out", str(d / mode), "--compass", mode])
        assert rc == 0
        out[mode] = d / mode
    return out


def test_compass_on_fills_the_files(runs, capsys):
    out = runs["on"]
    frames = _rows(out / "frames.csv")
    late = [f for f in frames if float(f["t"]) > 5.0]
    assert late and all(f["compass"] != "" for f in late)
    # t_measured: the tick the frame's data comes from, about 40 ms before its last byte
    for f in frames:
        lag = float(f["t"]) - float(f["t_measured"])
        assert 0.039 < lag < 0.050, lag
    serial = _rows(out / "serial.csv")
    ins = bytes(int(r["byte"]) for r in serial if r["uart"] == "2" and r["dir"] == "in")
    assert ins.count(b"$C") == 44                        # words at 0.51 + k/8 s before 6 s
    summary = (out / "summary.txt").read_text()
    assert "yaw absolute" in summary and "compass: frames with a word fused" in summary
    rep = json.loads((out / "budget.json").read_text())
    for routine in ("pbyte", "cfuse", "isr_rx2"):
        assert rep["routine_totals"][routine] > 0, routine


def test_compass_off_is_the_papers_run(runs):
    out = runs["off"]
    frames = _rows(out / "frames.csv")
    assert all(f["compass"] == "" for f in frames)
    serial = _rows(out / "serial.csv")
    assert not [r for r in serial if r["uart"] == "2"]
    summary = (out / "summary.txt").read_text()
    assert "yaw relative" in summary and "compass:" not in summary
    assert (out / "serial.bin").stat().st_size == 38 * len(frames)


def test_compass_on_without_one_on_the_board_is_refused(tmp_path, capsys):
    text = open(DEFAULT_BOARD).read()
    board = tmp_path / "b.toml"
    board.write_text(text[:text.index("\n[compass]\n")])
    rc = run_main(["--board", str(board), "--seconds", "0.1", "--out", str(tmp_path / "o"),
                   "--compass", "on"])
    assert rc == 2
    assert "no [compass] table" in capsys.readouterr().err
