"""`python -m emulator run` end to end on the paper's board with the stand-in firmware
(tests/frontend/programs/standin.asm), and with the project's firmware when it builds.

Hand-computed expectations (board file peripherals/boards/imu1996.toml, firmware/frames.py):
- H1 = 33 333 333 / 2 = 16 666 666.5 Hz; 10 ms = 166 666.665 -> budget 166 667 cycles.
- Timer 0 period 83 333 counts x 2 = 166 666 cycles = 9.99999 ms per tick; the stand-in starts a
  frame after ticks 0, 5, 10, ... (the first TINT0 comes at about 10 ms).
- A frame is 38 bytes of 10 bit cells at 9600 bd = 39.583 ms; so frame j's last stop bit comes
  at about 10 ms + (ISR) + 39.58 ms + 50 ms x j = 49.6..49.9 ms + 50 ms x j, 50 ms apart (5 x 166 666 cycles = 49.9999 ms, +- one x16 clock of 6.51 us from the
  8251A's bit timing).  In 1.0 s: j <= 19, 20 frames.  Line use: 20 x 380 bits / 9600 bd / 1 s
  = 79.2 %.
These counts are in the instruction table's base cycles (`--no-timing`); the last test checks that
the default run charges the board's wait states on top.
"""
import csv
import json
from pathlib import Path

import pytest

from frontend.board_run import main as run_main
from emulator.run import main as run_dispatch
from firmware.frames import FIELD_NAMES

SECONDS = 1.0
OUTPUTS = ("frames.csv", "budget.json", "serial.bin", "serial.csv", "leds.csv", "summary.txt")
BUDGET_KEYS = ("clock_hz", "budget_cycles", "ticks", "min_cycles", "median_cycles", "p99_cycles",
               "max_cycles", "worst_tick_t", "headroom", "routines", "cycles_by_cause",
               "interrupt_latency", "uarts", "violations")


def _rows(path: Path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


@pytest.fixture(scope="module")
def good_run(standin, tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    rc = run_main(["--image", str(standin), "--seconds", str(SECONDS), "--out", str(out),
                   "--no-timing"])
    return rc, out


def test_default_board_and_trace_run_writes_every_file(good_run, capsys):
    rc, out = good_run
    assert rc == 0
    for name in OUTPUTS:
        assert (out / name).is_file(), name


def test_frames_at_the_documented_rate_with_truth(good_run):
    _, out = good_run
    rows = _rows(out / "frames.csv")
    assert rows[0] == ["t", "t_measured", *FIELD_NAMES, "status", "compass", "true_roll",
                       "true_pitch", "true_yaw"]
    t = [float(r[0]) for r in rows[1:]]
    assert len(t) == 20
    assert 0.0496 < t[0] < 0.0500
    for a, b in zip(t, t[1:]):
        assert b - a == pytest.approx(0.05, abs=7e-6)
    # truth of the default trace (robot) is there, finite
    assert all(r[-3] != "" and r[-1] != "" for r in rows[1:])


def test_serial_files_agree(good_run):
    _, out = good_run
    rows = _rows(out / "serial.csv")
    assert rows[0] == ["t", "uart", "dir", "byte"]
    uart1 = [int(r[3]) for r in rows[1:] if r[1] == "1"]
    assert {r[2] for r in rows[1:] if r[1] == "1"} == {"out"}       # nothing sent to the PC end
    # the compass's words on UART 2, in: the board file connects a TCM2 ($C...*hh CR LF)
    uart2 = bytes(int(r[3]) for r in rows[1:] if r[1] == "2" and r[2] == "in")
    assert uart2.startswith(b"$C") and b"*" in uart2 and b"\r\n" in uart2
    assert bytes(uart1) == (out / "serial.bin").read_bytes()
    assert len(uart1) == 20 * 38
    assert uart1[:2] == [0xA5, 0x5A]                 # the documented sync pair
    times = [float(r[0]) for r in rows[1:]]
    assert times == sorted(times)


def test_budget_json_below_the_limit_and_no_violations(good_run):
    _, out = good_run
    rep = json.loads((out / "budget.json").read_text())
    for k in BUDGET_KEYS:
        assert k in rep, k
    assert rep["budget_cycles"] == 166_667
    assert rep["clock_hz"] == 16_666_666.5
    assert rep["ticks"] == 99            # TINT0s at 10 ms .. 0.99 s; the one at 1.0 s is too late
    assert 0 < rep["max_cycles"] < rep["budget_cycles"]
    assert rep["min_cycles"] <= rep["median_cycles"] <= rep["p99_cycles"] <= rep["max_cycles"]
    assert rep["headroom"] == pytest.approx(1 - rep["max_cycles"] / 166_667, abs=1e-6)
    assert rep["violations"] == []
    assert rep["uarts"]["uart1"]["utilisation"] == pytest.approx(20 * 380 / 9600 / SECONDS,
                                                                 abs=1e-6)
    assert "tick" in rep["routines"] and "txisr" in rep["routines"]
    summary = (out / "summary.txt").read_text()
    assert "RMS error vs truth" in summary and "violations: 0" in summary
    assert f"of 166,667 cycles (" in summary


def test_same_inputs_same_bytes(standin, tmp_path, capsys):
    outs = [tmp_path / "a", tmp_path / "b"]
    for out, more in zip(outs, ([], ["--wall"])):     # the default (timed) run, twice from scratch
        assert run_main(["--image", str(standin), "--seconds", "0.3", "--out", str(out)]
                        + more) == 0
    for name in OUTPUTS:
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name
    # --wall adds one line on stderr (make bench-long's figure) and changes no output
    err = capsys.readouterr().err
    assert err.count("end to end: ") == 1 and " s wall for 0.3 emulated s (" in err
    assert "peak memory" in err


def test_reading_the_converter_too_early_is_reported_and_exits_1(broken, tmp_path, capsys):
    out = tmp_path / "o"
    rc = run_main(["--image", str(broken), "--seconds", "0.05", "--out", str(out)])
    assert rc == 1
    text = capsys.readouterr().out
    assert "not settled" in text
    rep = json.loads((out / "budget.json").read_text())
    assert rep["violations"] and rep["violations"][0]["device"] == "adc"
    assert "not settled" in rep["violations"][0]["what"]


def test_budget_limit_gates_the_exit_status(standin, tmp_path, capsys):
    # the stand-in's worst tick is > 0.1 % of 166 667 = 167 cycles (6 conversions alone: > 6 x 30)
    rc = run_main(["--image", str(standin), "--seconds", "0.1", "--out", str(tmp_path),
                   "--budget-limit", "0.001"])
    assert rc == 1
    assert "BUDGET EXCEEDED" in capsys.readouterr().out


def test_other_clock(standin, tmp_path):
    # CLKIN 40 MHz: H1 20 MHz, budget 200 000 cycles
    assert run_main(["--image", str(standin), "--seconds", "0.1", "--out", str(tmp_path),
                     "--clock", "40"]) == 0
    rep = json.loads((tmp_path / "budget.json").read_text())
    assert rep["budget_cycles"] == 200_000 and rep["clock_hz"] == 20e6


@pytest.mark.parametrize("argv, message", [
    (["--image", "missing.out"], "missing.out"),
    (["--seconds", "soon"], "--seconds"),
    (["--clock", "0"], "--clock"),
    (["--budget-limit", "x"], "--budget-limit"),
    (["--trace", "nosuch.csv"], "nosuch.csv"),
    (["--board", "nosuch.toml"], "nosuch.toml"),
    (["--define", "X=1"], "--define"),
    (["--frobnicate"], "unrecognized"),
])
def test_user_errors_exit_2_with_one_message(standin, tmp_path, capsys, argv, message):
    if "--image" not in argv:
        argv = ["--image", str(standin), *argv]
    assert run_main([*argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and "Traceback" not in err


def test_run_without_bare_goes_to_the_board_runner(tmp_path, capsys):
    assert run_dispatch(["--image", str(tmp_path / "nothing.out")]) == 2
    assert "nothing.out" in capsys.readouterr().err


def test_plot_without_matplotlib_says_how_to_install(standin, tmp_path, capsys):
    try:
        import matplotlib  # noqa: F401
        pytest.skip("matplotlib is installed")
    except ImportError:
        pass
    assert run_main(["--image", str(standin), "--seconds", "0.1", "--out", str(tmp_path),
                     "--plot"]) == 2
    assert "matplotlib" in capsys.readouterr().err


def test_plot_writes_three_pngs_when_matplotlib_is_there(standin, tmp_path):
    pytest.importorskip("matplotlib")
    assert run_main(["--image", str(standin), "--seconds", "0.3", "--out", str(tmp_path),
                     "--plot"]) == 0
    for name in ("attitude.png", "error.png", "budget.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name


def test_project_firmware_default_run(tmp_path):
    """The default run (no --image) with the project's firmware: frames at FRAME_DIVISOR ticks
    (20 per s), within the budget, no violations.  Skipped until firmware/imu.asm exists."""
    from firmware import build as fw
    from firmware.frames import FRAME_DIVISOR, TICK_HZ
    if not fw.MAIN_SOURCE.is_file():
        pytest.skip("firmware/imu.asm not written yet")
    out = tmp_path / "o"
    rc = run_main(["--seconds", str(SECONDS), "--out", str(out)])
    rep = json.loads((out / "budget.json").read_text())
    assert rep["violations"] == []
    assert rep["max_cycles"] < rep["budget_cycles"]
    assert rc == 0
    rate = TICK_HZ / FRAME_DIVISOR
    n = len(_rows(out / "frames.csv")) - 1
    assert abs(n - rate * SECONDS) <= 2


class _Stream:
    def __init__(self, tty):
        self.tty = tty
        self.text = ""

    def isatty(self):
        return self.tty

    def write(self, s):
        self.text += s

    def flush(self):
        pass


def test_progress_line_only_on_a_terminal(monkeypatch):
    from frontend import board_run
    monkeypatch.setattr(board_run, "PROGRESS_AFTER_S", 0.0)
    quiet = _Stream(tty=False)
    p = board_run.Progress(10.0, quiet)
    p(5.0)
    p.close()
    assert quiet.text == ""
    tty = _Stream(tty=True)
    p = board_run.Progress(10.0, tty)
    p(5.0)
    p.close()
    assert "5.0 / 10.0 s emulated" in tty.text and "x real time" in tty.text
    assert tty.text.endswith("\n")


def test_project_firmware_variant_reading_the_converter_too_early(tmp_path, capsys):
    """--firmware with a copy of firmware/imu.asm whose settling wait (RPTS MUX_SETTLE_CYCLES;
    NOP) becomes NOP; NOP: the conversion starts 3 cycles (180 ns) after the multiplexer write,
    below the board file's 0.3 us transition time alone, so the converter reports it and the run
    exits 1."""
    from firmware import build as fw
    if not fw.MAIN_SOURCE.is_file():
        pytest.skip("firmware/imu.asm not written yet")
    src = fw.MAIN_SOURCE.read_text()
    wait = "RPTS    MUX_SETTLE_CYCLES"
    assert src.count(wait) == 1, "the firmware's settling wait changed: update this test"
    variant = tmp_path / "imu_early.asm"
    variant.write_text(src.replace(wait, "NOP"))
    out = tmp_path / "o"
    rc = run_main(["--firmware", str(variant), "--seconds", "0.05", "--out", str(out)])
    assert rc == 1
    assert "not settled" in capsys.readouterr().out
    rep = json.loads((out / "budget.json").read_text())
    assert rep["violations"] and all(v["device"] == "adc" for v in rep["violations"])


def test_default_run_charges_wait_states(good_run, standin, tmp_path):
    """The default run uses the timing model: the stand-in runs from EPROM (2 wait states) and
    reads the 8251A (4), so every tick costs more than its base cycles and the report names wait
    states as a cause."""
    _, base_out = good_run
    out = tmp_path / "timed"
    assert run_main(["--image", str(standin), "--seconds", "0.2", "--out", str(out)]) == 0
    timed = json.loads((out / "budget.json").read_text())
    base = json.loads((base_out / "budget.json").read_text())
    assert timed["cycles_by_cause"].get("wait", 0) > 0
    assert base["cycles_by_cause"].get("wait", 0) == 0
    assert timed["min_cycles"] > base["min_cycles"]
