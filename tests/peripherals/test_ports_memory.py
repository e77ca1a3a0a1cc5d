"""Status port, LED port, BAUD port and memories at register level."""
from fractions import Fraction

import pytest

from peripherals.baud import BaudPort, BaudConfig, divisor_of
from peripherals.context import TestContext
from peripherals.memory import Eprom, LoadError, Sram
from peripherals.ports import LedConfig, LedPort, StatusPort


def test_status_port_bits_and_undriven():
    ctx = TestContext(20e6)
    sig = {"a": False, "b": True}
    st = StatusPort("status", ctx, 0x400020, {0: lambda: sig["a"], 5: lambda: sig["b"]}, width=8)
    assert st.read(0x400020) == 0x20
    sig["a"] = True
    assert st.read(0x400020) == 0x21
    pulled = StatusPort("s", ctx, 0x20, {0: lambda: False}, width=8, undriven=1)
    assert pulled.read(0x20) == 0xFFFFFF00          # D31-D8 undriven -> 1; D7-D0 driven
    st.write(0x400020, 5)
    assert "read-only status port" in ctx.violations[-1].what


def test_led_latch_logs_changes_with_cycles():
    ctx = TestContext(20e6)
    led = LedPort("led", ctx, 0x400040, LedConfig(width=8, reset_value=0))
    ctx.run_until(10)
    led.write(0x400040, 0x101)                      # only D7-D0 are latched
    ctx.run_until(20)
    led.write(0x400040, 0x01)                       # no change: not logged
    ctx.run_until(30)
    led.write(0x400040, 0x80)
    assert led.log == [(10, 0x01), (30, 0x80)] and led.value == 0x80
    assert led.log_since(1) == [(30, 0x80)] and led.log_since(2) == []
    assert led.log_array().tolist() == [[10, 0x01], [30, 0x80]]
    assert led.read(0x400040) == 0 and "write-only LED latch" in ctx.violations[-1].what


def test_the_compiled_led_port_read_in_pieces_is_the_python_ports_log():
    # the firmware's LED changes on the board, the compiled port's log read now and then
    # (log_since from where the last read ended, log_array, log) against the Python port's
    from emulator import ccore
    from frontend.board_run import board_spec, default_image_path
    from emulator.imagefile import load_image
    from peripherals.board import Board, LedChange
    if ccore.unavailable_reason() is not None:
        pytest.skip("no compiled core")
    image = load_image(str(default_image_path()))
    boards = {}
    for core in ("c", "python"):
        b = Board(board_spec(None, None), timing=False, core=core, log_conversions=False)
        b.load(image)
        boards[core] = b
    c_led = next(d for d in boards["c"].devices.values() if d.KIND == "led_port")
    py_led = next(d for d in boards["python"].devices.values() if d.KIND == "led_port")
    pieces = []
    for k in range(1, 5):
        for b in boards.values():
            b.run(0.15 * k, collect=False)
        pieces += c_led.log_since(len(pieces))
        if k == 2:
            assert c_led.log_array().tolist() == [list(e) for e in py_led.log]
    assert len(py_led.log) > 10
    assert pieces == c_led.log == py_led.log
    r = boards["c"].result(0.6)
    hz = boards["c"].sched.clock_hz
    assert list(r.leds) == [LedChange(c / hz, c, v) for c, v in py_led.log]
    assert r.leds[1:3] == list(r.leds)[1:3] and r.leds[-1] == list(r.leds)[-1]


def test_baud_divisor_and_edges():
    # 2.4576 MHz / 16 = 153.6 kHz; 0 wraps to 256: 9.6 kHz
    assert divisor_of(16) == 16 and divisor_of(0) == 256 and divisor_of(0x110) == 16
    ctx = TestContext(20e6)
    b = BaudPort("baud", ctx, 0x400050, BaudConfig(2_457_600, reset_divisor=0))
    assert b.txc_hz == 9600
    ctx.run_until(1000)                             # write at 50 us: the counter restarts there
    b.write(0x400050, 16)
    assert b.txc_hz == 153600 and b.period == Fraction(1, 153600)
    assert b.origin == Fraction(1, 20000)
    assert b.next_edge(Fraction(1, 20000)) == Fraction(1, 20000)
    assert b.next_edge(Fraction(1, 20000) + Fraction(1, 10**9)) == Fraction(1, 20000) + Fraction(1, 153600)
    assert b.read(0x400050) == 0 and "write-only BAUD" in ctx.violations[-1].what


def test_eprom_and_sram():
    ctx = TestContext(20e6)
    rom = Eprom("rom", ctx, 0x40, 0x3F3F)
    assert rom.read(0x40) == 0xFFFFFFFF             # erased
    rom.load(0x40, [1, 2, 3])
    assert [rom.read(a) for a in (0x40, 0x41, 0x42)] == [1, 2, 3]
    rom.write(0x41, 7)
    assert rom.read(0x41) == 2 and "EPROM" in ctx.violations[-1].what
    with pytest.raises(LoadError, match="0x003F3F..0x003F40"):
        rom.load(0x3F3F, [0, 0])
    ram = Sram("ram", ctx, 0x10000, 0x13FFF)
    ram.write(0x13FFF, 0x1_2345_6789)
    assert ram.read(0x13FFF) == 0x2345_6789 and ram.data[-1] == 0x2345_6789
    assert ram.read(0x10000) == 0
