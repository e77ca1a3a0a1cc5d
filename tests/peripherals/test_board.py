"""The board wired together: small assembled programs on the paper's board.

Expected values are worked out by hand from the data sheets and the board file
(peripherals/boards/imu1996.toml); none comes from running the board.  Board facts used:
H1 = CLKIN / 2 = 33 333 333 Hz / 2 = 16 666 666.5 Hz (60 ns a cycle); BAUD oscillator 2.4576 MHz,
TxC = RxC = 2.4576 MHz / N; the hosts at 9600 bd 8N1, decoding with x16 oversampling; AD1671 on
+-5 V, offset binary: LSB = 10 V / 4096 = 2.44140625 mV, code = floor((V + 5 V) / LSB + 1/2).
Instruction timing here is the table's base cycles (Board(timing=False), `--no-timing`), so the
working can be done by hand; wait states and pipeline conflicts have their own tests
(tests/emulator/test_timing*.py) and the firmware's budget test runs with them.
"""
from pathlib import Path

import numpy as np
import pytest

from emulator.asm import assemble
from frontend.board_run import main as board_main
from emulator.imagefile import write_coff
from peripherals.board import Board, BoardError
from traces.format import write_trace

PROGRAMS = Path(__file__).with_name("programs")
SECTIONS = {"vectors": 0, ".text": 0x40, ".bss": 0x10000}
BOARD_FILE = Path(__file__).parents[2] / "peripherals" / "boards" / "imu1996.toml"


def assembled(program: str, **defines):
    path = PROGRAMS / program
    res = assemble(path.read_text(), str(path), sections=SECTIONS, defines=defines)
    assert not res.errors, res.errors
    return res.image


def board_with(program: str, trace=None, **defines) -> tuple[Board, dict]:
    image = assembled(program, **defines)
    b = Board(BOARD_FILE, trace=trace, timing=False)
    b.load(image)
    return b, {k: s.value for k, s in image.symbols.items()}


def constant_trace(path: Path, seconds: float = 0.02, **volts) -> Path:
    """A trace at 1 kHz whose six voltage columns are constants (default 0 V)."""
    t = np.arange(int(seconds * 1000) + 1) / 1000.0
    cols = {c: np.full(len(t), volts.get(c, 0.0))
            for c in ("acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z")}
    write_trace(path, t, cols, {"source": "test constant"})
    return path


# ---------------------------------------------------------------------------------------------
# serial
# ---------------------------------------------------------------------------------------------
BIT_9600 = 1 / 9600                  # s
TICK = BIT_9600 / 16                 # one x16 clock period: 6.5104 us (8251A RxC/TxC, host)


def test_echo_over_uart1():
    """Bytes fed to the PC end come back unchanged, each stop bit at a hand-computed time.

    BAUD N = 16: TxC = RxC = 2.4576 MHz / 16 = 153.6 kHz = 16 x 9600.
    Host sends at T (start bit edge).  8251A receiver (x16): start seen at the first RxC edge after
    T (d1 in (0, 1 tick]), centre check 8 ticks later, 8 data samples and the stop sample 16 ticks
    apart: RxRDY at T + d1 + (8 + 9 x 16) ticks = T + d1 + 152 ticks = T + d1 + 989.583 us.  The
    poll loop answers within a few instructions (e < 1 us), the byte moves to the shift register at
    the next TxC edge (d2 in (0, 1 tick]) and is on the wire for 10 bits = 1041.667 us.  The host
    (x16) sees the start d3 in [0, 1 tick) late, samples the stop bit 152 ticks later and reports
    the stop bit's end half a bit (8 ticks) after that sample: start + d3 + 1041.667 us.
    Total: T + 2031.25 us + (d1 + d2 + d3 + e), the excess in (0, 3 ticks + 1 us] = (0, 20.53 us].
    No violation: every 8251A write is >= 4.8 us after the previous one (needs 3.26 us).
    """
    b, _ = board_with("echo.asm", BAUDDIV=16)
    sent = [(0.001, 0x41), (0.003, 0x5A), (0.005, 0x00), (0.007, 0xFF)]
    b.feed("uart1", sent)
    r = b.run(0.010)
    got = r.serial["uart1"]
    assert [s.value for s in got] == [v for _, v in sent]
    assert not any(s.framing_error or s.parity_error for s in got)
    for (t, _), s in zip(sent, got):
        excess = s.time_s - (t + 2031.25e-6)
        assert 0 < excess <= 3 * TICK + 1e-6, (t, s.time_s, excess)
    assert r.violations == []
    assert r.serial["uart2"] == []


@pytest.mark.parametrize("divisor, framing", [(16, False), (20, True)])
def test_wrong_baud_divisor_is_a_framing_error_at_the_host(divisor, framing):
    """The firmware sends 0x00 once.  N = 16 is 9600 bd: the host decodes 0x00 cleanly.
    N = 20 (a wrong divisor): TxC = 2.4576 MHz / 20 = 122.88 kHz, x16 -> 7680 bd, 130.208 us a bit;
    start + 8 zero data bits keep the line low for 9 x 130.208 = 1171.875 us.  The host at 9600
    samples its data bits at <= 6.5 + (8 + 16 k) x 6.5104 us (k = 1..8, the last at 891.9 us) and
    the stop bit at <= 6.5 + 152 x 6.5104 = 996.1 us, all while the line is still low: data 0x00,
    stop bit 0 -> framing error."""
    b, _ = board_with("send.asm", BAUDDIV=divisor, BYTE=0)
    r = b.run(0.005)
    got = r.serial["uart1"]
    assert r.halt == "idle"                     # the firmware stopped; the character still went out
    assert got[0].value == 0x00
    assert got[0].framing_error is framing
    if not framing:
        assert len(got) == 1 and not got[0].parity_error


# ---------------------------------------------------------------------------------------------
# analog: multiplexer and converter
# ---------------------------------------------------------------------------------------------
def test_reference_input_through_mux_and_converter():
    """Input 14 = REFOUT 2.5 V (board file).  MUXWORD = EN (0x10) | 14 = 0x1E; 101 NOPs (>= 6 us,
    settling needs 0.51 us) before the start.  Code = floor((2.5 + 5) / 2.44140625 mV + 1/2)
    = floor(3072.5) = 3072 = 0xC00."""
    b, sym = board_with("adc.asm", MUXWORD=0x1E, SETTLE=100)
    r = b.run(0.0001)
    assert r.halt == "idle"
    assert b.bus.peek(sym["result"]) & 0xFFF == 0xC00
    assert r.violations == []


@pytest.mark.parametrize("sensor, mux_input, volts, code", [
    ("acc_x", 0, 1.25, 0xA00),     # (1.25 + 5) / LSB = 2560.0 -> 2560 = 0xA00
    ("acc_y", 1, -3.0, 0x333),     # 2 / LSB = 819.2 -> floor(819.7) = 819 = 0x333
    ("gyro_x", 3, 4.5, 0xF33),     # 9.5 / LSB = 3891.2 -> floor(3891.7) = 3891 = 0xF33
])
def test_constant_trace_value_through_mux_and_converter(tmp_path, sensor, mux_input, volts, code):
    """A trace holding a constant voltage on one sensor column; the board file wires acc_x/acc_y/
    gyro_x to multiplexer inputs 0/1/3."""
    trace = constant_trace(tmp_path / "c.csv", **{sensor: volts})
    b, sym = board_with("adc.asm", trace=trace, MUXWORD=0x10 | mux_input, SETTLE=100)
    r = b.run(0.0001)
    assert r.halt == "idle"
    assert b.bus.peek(sym["result"]) & 0xFFF == code
    assert r.violations == []


def test_converting_before_the_mux_settles_is_a_violation():
    """The start follows the multiplexer write by one instruction (60 ns): tTRANSITION alone is
    300 ns, so the output still holds its reset value 0 V; the conversion samples that (code
    floor(5 / LSB + 1/2) = 2048 = 0x800, not 0xC00) and the board reports it at the start STI."""
    b, sym = board_with("adc.asm", MUXWORD=0x1E, SETTLE=0)
    r = b.run(0.0001)
    assert b.bus.peek(sym["result"]) & 0xFFF == 0x800
    assert len(r.violations) == 1
    v = r.violations[0]
    assert v.device == "adc" and "not settled" in v.what
    assert v.pc == sym["conv"]
    # LDP, LDI, STI(mux) at cycles 0, 1, 2: the start STI begins at cycle 3
    assert v.cycle == 3 and v.time_s == pytest.approx(3 / 16_666_666.5)


# ---------------------------------------------------------------------------------------------
# memory, timer
# ---------------------------------------------------------------------------------------------
def test_write_to_eprom_is_a_violation_not_a_crash():
    """STI into the ROM region (0x40-0x3F3F, an EPROM): reported with the PC, the word is kept."""
    b, sym = board_with("eprom_write.asm")
    r = b.run(0.0001)
    assert r.halt == "idle"
    assert b.bus.peek(sym["target"]) == 0xCAFE
    assert b.cpu.reg("r1") & 0xFFFFFFFF == 0xCAFE
    assert [(v.device, v.pc) for v in r.violations] == [("bus", sym["bad"])]
    assert "read-only rom" in r.violations[0].what


def test_timer0_interrupt_at_100_hz():
    """Timer 0 clock = H1 / 2 = 8 333 333.25 Hz (SPRU031 12.1.5); 100 Hz -> period 83333 counts
    (0x14585) = 166 666 cycles = 9.99999 ms between TINT0s.  The ISR writes the tick count to the
    LEDs.  Tick k comes at g + k x 166666 with g (GO's cycle plus the ISR's path to its LED store)
    well under 100 cycles; in 0.105 s = 1 750 000 cycles that is k = 1..10 (the 10th <= 1 666 760,
    the 11th >= 1 833 326).  (Over exactly 0.1 s = 1 666 667 cycles the 10th tick would fall within
    g cycles of the end, hence the extra 5 ms.)"""
    b, sym = board_with("timer.asm", PERIOD_HI=1, PERIOD_LO=0x4585)
    r = b.run(0.105)
    assert b.bus.peek(sym["ticks"]) == 10
    assert [c.value for c in r.leds] == list(range(1, 11))
    gaps = {b2.cycle - a.cycle for a, b2 in zip(r.leds, r.leds[1:])}
    assert gaps == {166_666}
    assert 166_666 < r.leds[0].cycle < 166_666 + 100
    assert r.violations == []


# ---------------------------------------------------------------------------------------------
# errors and the command line
# ---------------------------------------------------------------------------------------------
def test_image_outside_memory_is_a_board_error():
    res = assemble(".sect \"io\"\n .word 1\n", "bad.asm", sections={"io": 0x400000})
    with pytest.raises(BoardError, match=r"bad.asm: section io: word 0 at 0x400000"):
        Board(BOARD_FILE).load(res.image)


def test_run_longer_than_the_trace_is_a_board_error(tmp_path):
    b = Board(BOARD_FILE, trace=constant_trace(tmp_path / "c.csv", 0.02), timing=False)
    with pytest.raises(BoardError, match="shorter than"):
        b.run(0.5)


def test_cli_writes_results_and_exits_1_on_violations(tmp_path, capsys):
    trace = constant_trace(tmp_path / "c.csv")
    img = tmp_path / "eprom.out"
    write_coff(assembled("eprom_write.asm"), img)
    out = tmp_path / "out"
    rc = board_main(["--board", str(BOARD_FILE), "--image", str(img), "--trace", str(trace),
                     "--seconds", "0.001", "--out", str(out), "--no-timing"])
    assert rc == 1
    lines = (out / "violations.csv").read_text().splitlines()
    assert lines[0] == "cycle,t,pc,device,what" and len(lines) == 2
    assert lines[1].startswith("2,0.000000120,0x000042,bus,")   # STI at cycle 2 (LDI, LDP first)
    assert (out / "serial.bin").read_bytes() == b""
    assert (out / "leds.csv").read_text() == "t,cycle,value\n"
    assert "violations: 1" in capsys.readouterr().out


def test_cli_echo_with_feed_file(tmp_path):
    trace = constant_trace(tmp_path / "c.csv")
    img = tmp_path / "echo.out"
    write_coff(assembled("echo.asm", BAUDDIV=16), img)
    feed = tmp_path / "feed.txt"
    feed.write_text("# PC bytes\n0.001 0x31\n0.003 50\n")
    out = tmp_path / "out"
    args = ["--board", str(BOARD_FILE), "--image", str(img), "--trace", str(trace),
            "--seconds", "0.006", "--out", str(out), "--feed", f"uart1={feed}", "--no-timing"]
    assert board_main(args) == 0
    assert (out / "serial.bin").read_bytes() == b"12"
    rows = (out / "serial.csv").read_text().splitlines()
    assert rows[0] == "t,uart,dir,byte"           # the run's serial.csv: uart 1 or 2, out or in
    # the feed's two bytes in, each echoed out after its stop bit (10 bits at 9600 bd = 1.04 ms)
    assert [r.split(",")[1:] for r in rows[1:]] == [["1", "in", "49"], ["1", "out", "49"],
                                                    ["1", "in", "50"], ["1", "out", "50"]]
    t = [float(r.split(",")[0]) for r in rows[1:]]
    assert t[0] == pytest.approx(0.001 + 10 / 9600, abs=1e-7)
    assert t[2] == pytest.approx(0.003 + 10 / 9600, abs=1e-7)
    first = (out / "serial.csv").read_bytes()
    assert board_main(args) == 0
    assert (out / "serial.csv").read_bytes() == first          # deterministic


@pytest.mark.parametrize("bad, message", [
    ("board", "TOML"), ("image", "cannot read"), ("trace", "imu-trace"), ("seconds", "--seconds"),
])
def test_cli_bad_inputs_exit_2_with_a_message(tmp_path, capsys, bad, message):
    junk = tmp_path / "junk.txt"
    junk.write_text("not = [valid\n")
    img = tmp_path / "e.out"
    write_coff(assembled("eprom_write.asm"), img)
    args = {"board": str(BOARD_FILE), "image": str(img),
            "trace": str(constant_trace(tmp_path / "c.csv")), "seconds": "0.001"}
    args[bad] = {"board": str(junk), "image": str(tmp_path / "missing.out"), "trace": str(junk),
                 "seconds": "soon"}[bad]
    argv = [x for k, v in args.items() for x in (f"--{k}", v)] + ["--out", str(tmp_path / "o")]
    assert board_main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and "Traceback" not in err


@pytest.mark.parametrize("core", ["c", "python"])
def test_words_fed_in_and_out_of_order_come_back_in_time_order(core):
    """The host end sends fed bytes in time order however they were fed (words in order, a word
    earlier than those queued, single bytes between): each echoed back (the echo test's
    program) in that order.  A word's bytes go back to back: 10 bits each at 9600 bd."""
    from emulator import ccore
    if core == "c" and ccore.unavailable_reason() is not None:
        pytest.skip("no compiled core")
    image = assembled("echo.asm", BAUDDIV=16)
    b = Board(BOARD_FILE, timing=False, core=core)
    b.load(image)
    b.feed_words("uart1", [(0.001, b"AB"), (0.010, b"CD")])
    b.run(0.0005)
    b.feed_words("uart1", [(0.005, b"xy"), (0.020, b"Z")])       # before C..D, after them
    b.feed("uart1", [(0.015, 0x31), (0.0151, 0x32)])
    r = b.run(0.030)
    assert bytes(s.value for s in r.serial["uart1"]) == b"ABxyCD12Z"


def test_words_fed_in_order_leave_the_compiled_queue_a_whole_feed_would(monkeypatch):
    """The compiled host end's queue grown in place (cboard.FEED_APPEND) against handed over whole
    at each feed: the machine's whole state the same bytes after every step (the queue, what was
    sent, the echo), for words in order fed while earlier ones are half sent, an empty word, a
    word out of order and single bytes."""
    from emulator import ccore
    from peripherals import cboard
    if ccore.unavailable_reason() is not None:
        pytest.skip("no compiled core")
    image = assembled("echo.asm", BAUDDIV=16)
    states = {}
    for append in (True, False):
        monkeypatch.setattr(cboard, "FEED_APPEND", append)
        b = Board(BOARD_FILE, timing=False, core="c")
        b.load(image)
        got = []
        b.feed_words("uart1", [(0.001, b"ABC"), (0.002, b"")])
        for k, feed in enumerate([
                lambda: b.feed_words("uart1", [(0.004, b"DE"), (0.004, b"F")]),
                lambda: b.feed_words("uart1", [(0.0041, b"G")]),
                lambda: b.feed_words("uart1", [(0.003, b"xy"), (0.020, b"Z")]),
                lambda: b.feed("uart1", [(0.021, 0x31), (0.0211, 0x32)]),
                lambda: b.feed_words("uart1", [(0.03, b"HI")])]):
            b.run(0.0015 + 0.003 * k)               # C has sent part of the queue
            feed()
            got.append(b.cpu.m.save_state())
        r = b.run(0.06)
        got.append(b.cpu.m.save_state())
        states[append] = (got, bytes(s.value for s in r.serial["uart1"]))
    assert states[True][1] == b"ABCDEFGxyZ12HI"
    assert states[True] == states[False]


def test_uart1_rxrdy_drives_int0():
    """[interrupts] INT0 = "uart1.rxrdy": each byte from the PC interrupts the idling CPU, whose
    ISR copies it to the LEDs.  RxRDY rises T + d1 + 989.583 us after the host's start bit at T
    (see the echo test), d1 in (0, 6.51 us]; the ISR's LED store follows within a few
    instructions (< 1 us)."""
    b, _ = board_with("rx_interrupt.asm", BAUDDIV=16)
    sent = [(0.001, 0x11), (0.003, 0x22), (0.005, 0x33)]
    b.feed("uart1", sent)
    r = b.run(0.0065)
    assert [c.value for c in r.leds] == [0x11, 0x22, 0x33]
    for (t, _), c in zip(sent, r.leds):
        assert 0 < c.time_s - (t + 989.583e-6) <= TICK + 1e-6
    assert r.violations == []


@pytest.mark.parametrize("items", [
    [(-1, 0x41)], [(0.001, 300)], [(1e30, 0x41)], [(-1, 300)], [(1e30, 300)], [("soon", 0x41)],
    [(0.001,)], [(0.001, 0x41), (0.001, -1)], [(0.002, 0x41), (float("nan"), 0x41)]])
def test_both_host_ends_refuse_a_bad_feed_item_with_the_same_message(items):
    # the time's checks (a number, not negative, within the time base) come before the byte's
    from emulator import ccore
    from peripherals.serialline import SerialFeedError
    if ccore.unavailable_reason() is not None:
        pytest.skip("no compiled core")
    said = []
    for core in ("c", "python"):
        b = Board(BOARD_FILE, timing=False, core=core)
        with pytest.raises(SerialFeedError) as e:
            b.feed("uart1", items, where="f.txt")
        said.append(str(e.value))
    assert said[0] == said[1] and said[0].startswith("f.txt: item ")


def test_the_compiled_host_ends_stream_read_in_pieces_is_the_stream_read_once():
    # the firmware's output decoded by the compiled host end, collected and read as a stream
    # now and then during the run (its chunks joined into arrays each time) against read once
    # at the end: the same characters, times and error flags; the arrays are read-only
    from emulator import ccore
    from frontend.board_run import default_image_path
    from emulator.imagefile import load_image
    if ccore.unavailable_reason() is not None:
        pytest.skip("no compiled core")
    image = load_image(str(default_image_path()))
    robot = Path(__file__).parents[2] / "traces" / "standard" / "robot.csv.gz"
    boards = []
    for _ in range(2):
        b = Board(BOARD_FILE, trace=str(robot), timing=False, core="c", log_conversions=False)
        b.load(image)
        boards.append(b)
    a, once = boards
    for k in range(1, 6):
        a.run(k * 0.5, collect=False)
        a.uarts["uart1"].host.collect()
        if k % 2:
            a.serial("uart1")
    once.run(2.5, collect=False)
    sa, so = a.serial("uart1"), once.serial("uart1")
    assert len(so) > 1000
    for f in ("times", "values", "framing_errors", "parity_errors"):
        assert np.array_equal(getattr(sa, f), getattr(so, f)), f
    assert not sa.times.flags.writeable and not sa.values.flags.writeable
