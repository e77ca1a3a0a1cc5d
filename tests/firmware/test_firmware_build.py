"""The firmware build: sections on the board's Table 3 map, board facts derived from the board
file, rebuild only when needed, clean errors."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

from emulator.imagefile import load_image
from firmware import build as fb
from peripherals.boardspec import DEFAULT_BOARD

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("fw") / "imu.out"
    return fb.build(force=True, out=out)


def _sections(image):
    return {s.name: s for s in image.sections}


def test_sections_on_the_table_3_map(built):
    im = load_image(built)
    s = _sections(im)
    # board file (Table 3): vectors 0x00-0x3F, ROM 0x40-0x3F3F, internal RAM 0 0x809800-0x809BFF
    assert s["vectors"].address == 0 and len(s["vectors"].words) == 64
    assert s[".text"].address == 0x40
    assert s[".const"].address == 0x40 + len(s[".text"].words)
    assert s[".const"].address + len(s[".const"].words) - 1 <= 0x3F3F
    assert s[".bss"].address == 0x809800 and s[".bss"].bss
    assert s[".bss"].address + len(s[".bss"].words) - 1 <= 0x809BFF
    # reset vector -> start; TINT0 (word 9) -> the tick ISR; INT0-2 -> the UART ISRs
    words = im.words()
    sym = {n: v.value for n, v in im.symbols.items()}
    assert words[0] == sym["start"]
    assert [words[i] for i in (1, 2, 3, 9)] == [sym["isr_rx1"], sym["isr_tx1"], sym["isr_rx2"],
                                               sym["isr_tick"]]
    assert all(words[i] == sym["isr_spurious"] for i in range(64) if i not in (0, 1, 2, 3, 9))


def test_board_facts_come_from_the_board_file(built):
    inc = (built.parent / fb.BOARD_INC).read_text()
    assert "CLKIN_HZ .set 33333333" in inc                      # imu1996.toml clkin_hz
    assert "IO_ADC_DATA .set 16" in inc                          # 0x400010 - 0x400000
    assert "IO_UART2_CONTROL .set 49" in inc                     # 0x400031
    assert "WAIT_STATES_MAX .set 4" in inc                       # the 8251As' 4 wait states
    # 8251A: 8 tCY of 1/2.4576 MHz = 3.255 us = 54.25 H1 cycles of 60 ns -> 55, + 2 margin
    assert "UART_RECOVERY_CYCLES .set 57" in inc
    # ADG506A: 300 ns + (1000 + 450) ohm * 50 pF * ln(10 V / 1.2207 mV) = 0.3 + 0.653 us
    # = 0.953 us = 15.9 cycles -> 16, + 2 margin
    assert "MUX_SETTLE_CYCLES .set 18" in inc
    sym = load_image(built).symbols
    # timer 0: CLKIN / 4 / 100 Hz = 83333.33 counts -> 83333 (SPRU031 12.1: f(H1)/2 = CLKIN/4)
    assert sym["TIMER0_PERIOD"].value == 83333
    # TxC = 2.4576 MHz / 16 = 153.6 kHz = 16 x 9600 bd
    assert sym["BAUD_DIVISOR"].value == 16
    # bus control: BNKCMP 10h << 8 | WTCNT 4 << 5 | SWW 10b << 3 = 1000h + 80h + 10h
    assert sym["BUS_CONTROL"].value == 0x1090


def test_timer_period_follows_the_clock(tmp_path):
    board = tmp_path / "fast.toml"
    board.write_text(DEFAULT_BOARD.read_text().replace("clkin_hz = 33_333_333",
                                                       "clkin_hz = 40_000_000"))
    out = fb.build(force=True, board=board, out=tmp_path / "imu.out")
    sym = load_image(out).symbols
    assert sym["TIMER0_PERIOD"].value == 100000          # 40 MHz / 4 / 100 Hz, exact
    # 8 / 2.4576 MHz = 3.255 us at 50 ns = 65.1 -> 66 + 2
    assert sym["UART_RECOVERY_CYCLES"].value == 68


def test_rebuild_only_when_a_source_is_newer(tmp_path):
    out = tmp_path / "imu.out"
    fb.build(out=out)
    assert out.is_file() and (tmp_path / "imu.lst").is_file() and (tmp_path / "imu.map").is_file()
    old = fb._newest(fb.SOURCES) - 100
    os.utime(out, (old, old))
    fb.build(out=out)                                    # older than a source: rebuilt
    assert os.path.getmtime(out) > old
    stamp = os.path.getmtime(out) - 1
    os.utime(out, (stamp + 1, stamp + 1))
    fb.build(out=out)                                    # up to date: left alone
    assert os.path.getmtime(out) == stamp + 1


def test_another_board_triggers_a_rebuild(tmp_path):
    out = tmp_path / "imu.out"
    fb.build(out=out)
    board = tmp_path / "fast.toml"
    board.write_text(DEFAULT_BOARD.read_text().replace("clkin_hz = 33_333_333",
                                                       "clkin_hz = 40_000_000"))
    fb.build(out=out, board=board)
    assert load_image(out).symbols["TIMER0_PERIOD"].value == 100000
    fb.build(out=out)
    assert load_image(out).symbols["TIMER0_PERIOD"].value == 83333


def test_a_board_wired_otherwise_is_refused(tmp_path):
    board = tmp_path / "other.toml"
    board.write_text(DEFAULT_BOARD.read_text().replace('INT1 = "uart1.txrdy"',
                                                       'INT1 = "uart2.txrdy"'))
    with pytest.raises(fb.BuildError, match=r"other\.toml.*INT1"):
        fb.build(force=True, board=board, out=tmp_path / "x.out")
    with pytest.raises(fb.BuildError, match="example-40mhz"):
        fb.build(force=True, board=DEFAULT_BOARD.with_name("example-40mhz.toml"),
                 out=tmp_path / "y.out")


def test_cli_builds_and_reports_errors(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = tmp_path / "cli.out"
    p = subprocess.run([sys.executable, "-m", "firmware", "build", "-o", str(out)], cwd=ROOT,
                       capture_output=True, text=True, env=env)
    assert p.returncode == 0, p.stderr
    assert out.is_file() and p.stdout.strip() == str(out)
    p = subprocess.run([sys.executable, "-m", "firmware", "build", "-o", str(out), "--board",
                        str(tmp_path / "missing.toml")], cwd=ROOT, capture_output=True,
                       text=True, env=env)
    assert p.returncode == 2
    assert "missing.toml" in p.stderr and "Traceback" not in p.stderr
