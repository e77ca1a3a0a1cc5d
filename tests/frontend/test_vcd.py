"""`run --vcd`: the board's signals as a Value Change Dump, read back with an independent reader
(tests/vcdref.py, written from IEEE Std 1364-2005 clause 18 without seeing the writer), the same
bytes from both cores.

Hand-worked edges (the paper's board file, CLKIN 33,333,333 Hz, so one H1 cycle is 2 / CLKIN =
60.0000024 ns):
- a 9600 bd 8N1 character: the baud port divides the 2.4576 MHz oscillator by the firmware's 16
  and the 8251A runs x16, so one bit is 16 x 16 / 2,457,600 s = 104,166.67 ns; the start bit's
  falling edge, then every level change at a whole number of bit times after it, the stop bit
  from 9 bit times on, and no new start bit before 10 bit times;
- a conversion: the AD1671's 800 ns (data sheet) is 13.3 H1 cycles, so the device is busy for
  the next whole cycle count, 14 cycles = 840 ns, and DAV rises when busy falls;
- TINT0: one H1 cycle high per period (pulse mode, UG 12-6); consecutive pulses 2 x the period
  register apart (the timer counts H1 / 2), the period read from the firmware's own timer.
"""
import subprocess
import sys

import pytest

from emulator import ccore
from tests import vcdref

ROBOT = "traces/standard/robot.csv.gz"
H1_NS = 2e9 / 33_333_333
BIT_NS = 16 * 16 / 2_457_600 * 1e9
#: long enough for the first frame (after the 5th tick) to reach the PC
SECONDS = "0.07"


def _run(tmp_path, *extra, name="board.vcd", seconds=None):
    out = tmp_path / name
    r = subprocess.run([sys.executable, "-m", "emulator", "run", "--trace", ROBOT, "--seconds",
                        seconds or SECONDS, "--out", str(tmp_path / "out"), "--vcd", str(out), *extra],
                       capture_output=True, text=True)
    return r, out


@pytest.fixture(scope="module")
def dump(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("vcd")
    r, out = _run(tmp)
    assert r.returncode in (0, 1), r.stderr
    text = out.read_text()
    return vcdref.parse(text), text, tmp


def test_the_file_declares_the_boards_signals_in_nanoseconds(dump):
    d, _, _ = dump
    assert d.timescale_s == 1e-9
    for name in ("board.cpu.idle", "board.cpu.tint0", "board.cpu.int0", "board.cpu.int3",
                 "board.cpu.xf0", "board.uart1.txd", "board.uart1.rxd", "board.uart1.txrdy",
                 "board.uart1.rxrdy", "board.uart2.txd", "board.mux.addr", "board.mux.en",
                 "board.adc.busy", "board.adc.dav", "board.led.value", "board.cs.uart1.data",
                 "board.cs.adc.start"):
        assert name in d.signals, name
    assert d.signals["board.mux.addr"].width == 4


def test_one_9600_8n1_character_on_uart1(dump, tmp_path):
    d, _, tmp = dump
    falls = d.edges("board.uart1.txd", 0)
    rises = d.edges("board.uart1.txd", 1)
    assert falls, "the board sent nothing"
    t0 = falls[0]
    # every edge of the first character lies on a whole bit time after its start (+- 1 ns)
    edges = sorted(t for t in falls + rises if t0 <= t < t0 + 10 * BIT_NS - BIT_NS / 2)
    for t in edges:
        k = (t - t0) / BIT_NS
        assert abs(k - round(k)) * BIT_NS <= 1.0, (t, k)
    # the data bits, LSB first, sampled mid-bit; the stop bit is mark
    bits = [d.value_at("board.uart1.txd", round(t0 + (k + 0.5) * BIT_NS)) for k in range(10)]
    assert bits[0] == "0" and bits[9] == "1"
    byte = sum(int(b) << i for i, b in enumerate(bits[1:9]))
    later = [t for t in falls if t > t0 + 9 * BIT_NS]          # the next start bit
    assert not later or later[0] >= t0 + 10 * BIT_NS - 1
    # the PC decoded the same byte first (serial.csv: t,uart,dir,byte)
    rows = (tmp / "out" / "serial.csv").read_text().splitlines()[1:]
    first = next(r.split(",") for r in rows if r.split(",")[1:3] == ["1", "out"])
    assert int(first[3]) == byte


def test_a_conversion_is_busy_for_800_ns_rounded_up_to_whole_cycles(dump):
    d, _, _ = dump
    starts = d.edges("board.adc.busy", 1)
    ends = d.edges("board.adc.busy", 0)
    assert len(starts) >= 36                     # six channels a tick, six ticks or more
    want = round(14 * H1_NS)                     # 840 ns
    for s, e in zip(starts, ends):
        assert e - s == pytest.approx(want, abs=1)
        assert d.value_at("board.adc.dav", s) == "0" and d.value_at("board.adc.dav", e) == "1"
        # the start was a write to the converter's start port: its chip select fell then
        assert s in d.edges("board.cs.adc.start", 0)
    # INT3 is DAV inverted (the EPLD: active-low pins)
    assert d.edges("board.cpu.int3", 0) == d.edges("board.adc.dav", 1)


def test_tint0_pulses_one_cycle_a_period(dump):
    d, _, _ = dump
    from frontend.debug import Session
    s = Session(trace=ROBOT)
    s.run_to(seconds=0.015)
    period = s.evaluate("[0x808028]")            # timer 0's period register, as the firmware set it
    rises = d.edges("board.cpu.tint0", 1)
    falls = d.edges("board.cpu.tint0", 0)
    assert len(rises) == len(falls) >= 6         # 10 ms ticks in 70 ms, after the start-up
    for a, b in zip(rises, rises[1:]):
        assert b - a == pytest.approx(2 * period * H1_NS, abs=1)
    for a, b in zip(rises, falls):
        assert b - a == pytest.approx(H1_NS, abs=1)
    # the CPU wakes from IDLE for it: idle falls at or after each pulse
    wake = [t for t in d.edges("board.cpu.idle", 0) if t >= rises[0]]
    assert wake and 0 <= wake[0] - rises[0] < 200 * H1_NS


def test_the_same_run_gives_the_same_file(dump, tmp_path):
    _, text, _ = dump
    _, again = _run(tmp_path, name="again.vcd")
    assert again.read_text() == text


@pytest.fixture(scope="module")
def long_runs(tmp_path_factory):
    """1.2 s: across the board runner's steps (0.5 s), where the recorder takes the lines'
    history while the receivers still read them."""
    tmp = tmp_path_factory.mktemp("vcdlong")
    r, out = _run(tmp, seconds="1.2")
    assert r.returncode in (0, 1), r.stderr
    return tmp, out


def test_a_run_with_a_vcd_sends_what_a_run_without_does(long_runs, tmp_path):
    tmp, out = long_runs
    plain = subprocess.run([sys.executable, "-m", "emulator", "run", "--trace", ROBOT,
                            "--seconds", "1.2", "--out", str(tmp_path / "plain")],
                           capture_output=True, text=True)
    assert plain.returncode in (0, 1), plain.stderr
    for f in ("serial.csv", "frames.csv", "summary.txt"):
        assert (tmp_path / "plain" / f).read_text() == (tmp / "out" / f).read_text(), f
    d = vcdref.parse(out.read_text())            # and the file is whole, in time order
    assert len(d.edges("board.cpu.tint0", 1)) >= 110


def test_signals_chooses_and_bad_options_are_one_line(tmp_path):
    r, out = _run(tmp_path, "--signals", "uart1.*,cpu.tint0")
    assert r.returncode in (0, 1), r.stderr
    d = vcdref.parse(out.read_text())
    assert set(d.signals) == {"board.cpu.tint0", "board.uart1.txd", "board.uart1.rxd",
                              "board.uart1.txrdy", "board.uart1.rxrdy", "board.uart1.txempty",
                              "board.uart1.syndet"}
    r, out = _run(tmp_path, "--signals", "nosuch*", name="bad.vcd")
    assert r.returncode == 2 and not out.exists()
    assert r.stderr.startswith("error: --signals: 'nosuch*' names no signal of this board")
    assert len(r.stderr.splitlines()) == 1
    r = subprocess.run([sys.executable, "-m", "emulator", "run", "--seconds", "0.01",
                        "--signals", "x", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "--signals: only with --vcd FILE" in r.stderr
    r, _ = _run(tmp_path, name="nodir/x.vcd")
    assert r.returncode == 2 and "--vcd " in r.stderr and "nodir" in r.stderr


@pytest.mark.skipif(ccore.extension() is None, reason="the compiled core is not built here")
def test_both_cores_record_the_same_signals_byte_for_byte(long_runs, tmp_path):
    """The compiled devices record in C, the Python devices through taps and line changes: two
    implementations of the same rules, so the files must be the same bytes."""
    _, out = long_runs
    r, py = _run(tmp_path, "--core", "python", name="py.vcd", seconds="1.2")
    assert r.returncode in (0, 1), r.stderr
    assert py.read_text() == out.read_text()
