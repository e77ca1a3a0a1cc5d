"""The devices' integer time base (peripherals/timebase.py) and the host end's lazy decoding.

Every expected number is worked by hand here.  Factorisations used:
    33 333 333 = 3 x 11 111 111 (11 111 111 = 11 x 73 x 101 x 137: no factor 2 or 5)
    2 457 600 = 2^15 x 3 x 5^2     4 915 200 = 2 x 2 457 600 = 2^16 x 3 x 5^2
    153 600 = 16 x 9600 = 2^11 x 3 x 5^2      19 200 = 2 x 9600 = 2^8 x 3 x 5^2
so on the paper's board T = lcm(33 333 333, 4 915 200, 2 457 600, 153 600, 19 200)
= 33 333 333 x 2^16 x 5^2 = 33 333 333 x 1 638 400 = 54 613 332 787 200 ticks/s, and one H1 cycle
(2 CLKIN periods) = 2 T / 33 333 333 = 2 x 1 638 400 = 3 276 800 ticks.
"""
import random
from fractions import Fraction

import pytest

from frontend.board_run import board_spec
from frontend.board_run import main as run_main
from peripherals import serialline
from peripherals.board import Board, BoardError
from peripherals.boardspec import DEFAULT_BOARD, BoardSpecError, load_board
from peripherals.context import TestContext
from peripherals.devices import board_timebase, build_devices, devices_by_name
from peripherals.serialline import LineSettings, SerialFeedError
from peripherals.timebase import MAX_TICKS, TimeBase, TimeBaseError, timebase_of, whole_hz

EXAMPLE = DEFAULT_BOARD.with_name("example-40mhz.toml")

T_PAPER = 54_613_332_787_200          # 33 333 333 x 1 638 400
TPC_PAPER = 3_276_800                 # 2 x 1 638 400


def test_paper_board_time_base_by_hand():
    tb = board_timebase(load_board(DEFAULT_BOARD))
    assert tb.ticks_per_s == T_PAPER == 33_333_333 * 1_638_400
    assert tb.ticks_per_cycle == TPC_PAPER
    assert tb.clkin_hz == 33_333_333
    # the oscillator period: T / 2 457 600 = 33 333 333 x 1 638 400 / 2 457 600
    # = 33 333 333 x 2 / 3 = 22 222 222 ticks; the host's 16x clock T / 153 600 = 16 x that / 1
    assert tb.per(2_457_600, "osc") == 22_222_222
    assert tb.per(153_600, "host x16") == 355_555_552 == 16 * 22_222_222


def test_example_board_time_base_by_hand():
    """CLKIN 40 MHz = 2^9 x 5^7; 2 x 1.8432 MHz = 3 686 400 = 2^14 x 3^2 x 5^2; CLK 1 843 200;
    hosts 16 x 19 200 = 307 200 = 2^12 x 3 x 5^2 and 16 x 4800 = 76 800 = 2^10 x 3 x 5^2:
    T = 2^14 x 3^2 x 5^7 = 16 384 x 9 x 78 125 = 11 520 000 000; cycle = 2 T / 40e6 = 576 ticks."""
    tb = board_timebase(load_board(EXAMPLE))
    assert tb.ticks_per_s == 11_520_000_000
    assert tb.ticks_per_cycle == 576


def test_cycles_and_seconds_conversions():
    tb = TimeBase.build(33_333_333)            # T = CLKIN: a cycle is 2 ticks
    assert (tb.ticks_per_s, tb.ticks_per_cycle) == (33_333_333, 2)
    tb = board_timebase(load_board(DEFAULT_BOARD))
    assert tb.cycle_at_or_after(0) == 0
    assert tb.cycle_at_or_after(1) == 1 and tb.cycle_at_or_after(TPC_PAPER) == 1
    assert tb.cycle_at_or_after(TPC_PAPER + 1) == 2 and tb.cycle_at_or_before(TPC_PAPER - 1) == 0
    # 1 ms = T / 1000 ticks = 54 613 332 787.2: not whole, so ceil -> 54 613 332 788
    assert tb.ticks_at_or_after("0.001") == 54_613_332_788
    assert tb.ticks_at_or_after(Fraction(1, 1000)) == 54_613_332_788
    # on the grid exactly: that tick; a third of a tick either side of 0: 0 and 1; a float
    # and an int read exactly (0.5 s = T / 2, T even)
    T = tb.ticks_per_s
    assert tb.ticks_at_or_after(Fraction(7, T)) == 7
    assert tb.ticks_at_or_after(Fraction(-1, 3 * T)) == 0
    assert tb.ticks_at_or_after(Fraction(1, 3 * T)) == 1
    assert tb.ticks_at_or_after(0.5) == T // 2 and tb.ticks_at_or_after(2) == 2 * T
    # seconds() is correctly rounded: the same float as the exact fraction gives
    assert tb.seconds(56_888_888_320) == float(Fraction(56_888_888_320, T_PAPER)) == 1 / 960


def _uart1_ready(spec):
    """The board's devices by hand with UART 1 ready to send from cycle 200: BAUD N = 16, mode
    0x4E (x16 8N1) at cycle 0, command 0x37 at 100.  Returns (ctx, devices, uart1)."""
    ctx = TestContext(spec.clock_hz)
    dev = devices_by_name(build_devices(spec, ctx, memories=False))
    u = dev["uart1"]
    dev["baud"].write(0x400050, 16)
    u.write(0x400001, 0x4E)
    ctx.run_until(100)
    u.write(0x400001, 0x37)
    ctx.run_until(200)
    return ctx, dev, u


def test_one_character_at_33_333333_mhz_by_hand():
    """CLKIN 33.333333 MHz (--clock, rounded to 33 333 333 Hz), 2.4576 MHz oscillator, BAUD N = 16,
    mode 0x4E (x16 8N1).  TxC period 16 / 2 457 600 s = 16 x 22 222 222 = 355 555 552 ticks; one
    cell 16 x that = 5 688 888 832 ticks; 10 cells (start, 8 data, stop) = 56 888 888 320 ticks.
    The data write at cycle 200 = tick 200 x 3 276 800 = 655 360 000; next TxC edge (origin 0):
    k = ceil(655 360 000 / 355 555 552) = ceil(1.843) = 2 -> start 711 111 104 ticks, in cycle
    ceil(711 111 104 / 3 276 800) = ceil(217.01) = 218 (TxRDY returns).  End of the stop bit
    711 111 104 + 56 888 888 320 = 57 599 999 424 ticks; 3 276 800 x 17 578 = 57 599 590 400 <
    that <= 3 276 800 x 17 579, so TxEMPTY rises at cycle 17 579 (13.02 us + 1041.67 us =
    1054.6875 us = 17 578.1 cycles of 60 ns).  The host's 16x clock (355 555 552 ticks, origin 0)
    is in phase: its stop sample is at start + 152 x 355 555 552 and the stop bit ends 8 clocks
    later, at the same 57 599 999 424 ticks = 162 x 355 555 552 = 0.0010546875 s exactly."""
    spec = board_spec(None, 33.333333)
    assert spec.clkin_hz == 33_333_333          # rounded to the nearest Hz, not 33333333.000000004
    ctx, dev, u = _uart1_ready(spec)
    tb = timebase_of(ctx.sched)
    assert (tb.ticks_per_s, tb.ticks_per_cycle) == (T_PAPER, TPC_PAPER)
    assert dev["baud"].period_ticks == 355_555_552
    u.write(0x400000, 0xA5)
    ctx.run_until(20000)
    assert ctx.line_changes("uart1.txrdy")[-2:] == [(200, False), (218, True)]
    assert ctx.line_changes("uart1.txempty")[-2:] == [(200, False), (17_579, True)]
    (hb,) = u.host.received
    assert (hb.value, hb.framing_error, hb.parity_error) == (0xA5, False, False)
    assert hb.time_s == 0.0010546875



@pytest.mark.parametrize("lazy, closed", [(False, False), (True, False), (True, True)])
def test_the_host_has_a_character_from_its_stop_bit_sample_on(lazy, closed, monkeypatch):
    """The character above, read at the cycle its host stop-bit sample falls in and the one
    before, by each kind of host end.  The host's 16x clock is the TxC (355 555 552 ticks), so
    the start bit at 711 111 104 ticks is seen at once; the first sample 8 clocks later, at
    3 555 555 520; the stop-bit sample 9 x 16 clocks after that, at 54 755 555 008 ticks, in cycle
    ceil(54 755 555 008 / 3 276 800) = ceil(16 710.07) = 16 711."""
    monkeypatch.setattr(serialline, "HOST_DECODES_LAZILY", lazy)
    monkeypatch.setattr(serialline, "HOST_CLOSED_FORM", closed)
    ctx, _, u = _uart1_ready(board_spec(None, 33.333333))
    u.write(0x400000, 0xA5)
    ctx.run_until(16_710)
    assert u.host.received == []
    ctx.run_until(16_711)
    assert [(b.value, b.time_s) for b in u.host.received] == [(0xA5, 0.0010546875)]

def test_rates_must_be_whole_hz():
    assert whole_hz(2_457_600.0, "osc") == 2_457_600
    with pytest.raises(TimeBaseError, match=r"host baud = 9600\.5 Hz.*whole"):
        whole_hz(9600.5, "host baud")
    with pytest.raises(TimeBaseError, match="CLKIN"):
        TimeBase.build(33.3e6 + 0.25)
    # a rate T was not built for has no whole period
    tb = TimeBase.build(40_000_000, [("osc", 2_457_600)])
    with pytest.raises(TimeBaseError, match=r"host x16 = 1843200 Hz: its period is not a whole"):
        tb.per(1_843_200, "host x16")



def test_devices_by_hand_get_the_default_time_base_only_where_the_scheduler_offers_one():
    from emulator.sched import Scheduler
    from peripherals.baud import BaudConfig, BaudPort
    # a TestContext's scheduler: CLKIN and the default configurations' rates (the default
    # 2.4576 MHz oscillator: 2 osc = 4 915 200 = 2^16 x 3 x 5^2, the hosts' 16 x 9600 = 153 600
    # divide it; CLKIN 20 MHz = 2^8 x 5^7: T = lcm = 2^16 x 3 x 5^7)
    ctx = TestContext(10e6)
    BaudPort("baud", ctx, 0x400050, BaudConfig())
    assert timebase_of(ctx.sched).ticks_per_s == 2**16 * 3 * 5**7
    # a bare scheduler has none to offer: a clear error, not a guess
    bare = TestContext(10e6)
    bare.sched = Scheduler(10e6)
    with pytest.raises(TimeBaseError, match="no time base.*build_devices"):
        BaudPort("baud", bare, 0x400050, BaudConfig())

@pytest.mark.parametrize("old, new, message", [
    ("clk_hz = 2_457_600  ", "clk_hz = 2_457_600.5", r"\[devices.uart1\] key 'clk_hz': must be a whole number of Hz"),
    ("osc_hz = 2_457_600", "osc_hz = 2_457_600.25", r"\[devices.baud\] key 'osc_hz': must be a whole number of Hz"),
    ("clkin_hz = 33_333_333", "clkin_hz = 33_333_333.5", r"\[board\] key 'clkin_hz': must be a whole number of Hz"),
    ("baud = 9600, data_bits = 8, parity = \"none\", stop_bits = 1 }\n\n[devices.uart2]",
     "baud = 9600.5, data_bits = 8, parity = \"none\", stop_bits = 1 }\n\n[devices.uart2]",
     r"\[devices.uart1.host\] key 'baud': must be a whole number of Hz"),
])
def test_board_file_rates_must_be_whole(tmp_path, capsys, old, new, message):
    text = DEFAULT_BOARD.read_text()
    assert text.count(old) == 1, old
    f = tmp_path / "bad.toml"
    f.write_text(text.replace(old, new))
    with pytest.raises(BoardSpecError, match=message):
        load_board(f)
    # the command line: one line naming the file, exit status 2, no traceback
    assert run_main(["--board", str(f), "--seconds", "0.01", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.toml" in err and "Traceback" not in err


def test_a_run_beyond_2_62_ticks_is_refused():
    """2**62 / 54 613 332 787 200 = 84 442.49 s: a run of 84 443 s would need more ticks."""
    b = Board(DEFAULT_BOARD, timing=False)
    with pytest.raises(BoardError, match=r"a run of 84443 s .*2\*\*62.*at most 84442 s"):
        b.run(84_443)
    assert b.timebase.max_seconds == MAX_TICKS / T_PAPER
    with pytest.raises(SerialFeedError, match=r"item 1: time 90000 s is beyond"):
        b.feed("uart1", [(0.001, 0x41), (90_000, 0x42)])


# ---------------------------------------------------------------------------------------------
# lazy host decoding: the same bytes, errors, times and order as the eager receiver
# ---------------------------------------------------------------------------------------------
MODES = (0x4E, 0x4F, 0x4D, 0x7A, 0xDA, 0xBE, 0x7E, 0x42)


def _scenario(seed: int, matched: bool = False):
    """Random firmware-like traffic on both UARTs of the paper's board: BAUD changes (wrong bauds
    give garbage and framing errors at the host), modes, commands with SBRK and IR (a reset cuts a
    character short), data back to back, bytes fed by the hosts, reads of `received` mid-run.
    matched: mostly the hosts' own baud and format (divisor 16, 8N1 x16: the characters the host
    end decodes in closed form), the other settings, resets and breaks now and then."""
    r = random.Random(seed)
    acts, c = [], 0
    bauds = [16] * 12 + [8, 32] if matched else [16, 16, 8, 32, 4, 0, 12]
    modes = (0x4E,) * 12 + MODES if matched else MODES
    cmds = [0x37] * 12 + [0x15, 0x3F, 0x40, 0x27] if matched else [0x37, 0x37, 0x15, 0x3F, 0x40,
                                                                    0x27]
    if matched:
        acts += [(0, "baud", 16), (0, "mode", "uart1", 0x4E), (0, "mode", "uart2", 0x4E),
                 (100, "cmd", "uart1", 0x37), (100, "cmd", "uart2", 0x37)]
        c = 200
    for _ in range(300):
        c += r.choice([0, 1, 60, 70, 200, 3000, 20000, 40000])
        k = r.random()
        u = r.choice(("uart1", "uart2"))
        if k < (0.01 if matched else 0.05):
            acts.append((c, "baud", r.choice(bauds)))
        elif k < (0.04 if matched else 0.15):
            acts.append((c, "mode", u, r.choice(modes)))
        elif k < (0.08 if matched else 0.25):
            acts.append((c, "cmd", u, r.choice(cmds)))
        elif k < 0.7:
            acts.append((c, "data", u, r.randrange(256)))
        elif k < 0.8:
            acts.append((c, "feed", u, [(f"{r.random() * 0.02:.9f}", r.randrange(128))]))
        else:
            acts.append((c, "peek", u))
    return acts, c + 100_000


def _run(seed: int, lazy: bool, monkeypatch, closed: bool = True, matched: bool = False) -> list:
    monkeypatch.setattr(serialline, "HOST_DECODES_LAZILY", lazy)
    monkeypatch.setattr(serialline, "HOST_CLOSED_FORM", closed)
    spec = load_board(DEFAULT_BOARD)
    ctx = TestContext(spec.clock_hz)
    dev = devices_by_name(build_devices(spec, ctx, memories=False))
    seen = []

    def received(u):
        return [(b.time_s, b.value, b.framing_error, b.parity_error) for b in dev[u].host.received]

    acts, end = _scenario(seed, matched)
    for a in acts:
        ctx.run_until(a[0])
        if a[1] == "baud":
            dev["baud"].write(0x400050, a[2])
        elif a[1] in ("mode", "cmd"):
            dev[a[2]].write(dev[a[2]].control_addr, a[3])
        elif a[1] == "data":
            dev[a[2]].write(dev[a[2]].data_addr, a[3])
        elif a[1] == "feed":
            dev[a[2]].host.feed(a[3])
        else:
            seen.append((a[0], received(a[2])))
    ctx.run_until(end)
    assert all(d.host.lazy is lazy for d in (dev["uart1"], dev["uart2"]))
    return [seen, received("uart1"), received("uart2"), ctx.line_log,
            [(v.cycle, v.device, v.what) for v in ctx.violations]]


@pytest.mark.parametrize("seed, matched", [(k, False) for k in range(24)] +
                         [(k, True) for k in range(16)])
def test_lazy_and_eager_host_decode_the_same(seed, matched, monkeypatch):
    """The eager host end (scheduler events), the lazy one sampling every character, and the
    lazy one decoding whole characters in closed form (HOST_CLOSED_FORM) where it may: the
    same characters, times, errors, line changes and violations."""
    eager = _run(seed, False, monkeypatch, matched=matched)
    sampled = _run(seed, True, monkeypatch, closed=False, matched=matched)
    lazy = _run(seed, True, monkeypatch, matched=matched)
    assert lazy == eager
    assert sampled == eager
    assert sum(len(x) for x in eager[1:3]) > 0          # the scenario reached the hosts


def test_the_closed_form_takes_many_characters_and_hands_back(monkeypatch):
    """Over the matched scenarios above the closed form decoded many characters (the HostBytes
    it made), and handed the receiver back (another cell or format, a reset, a break) where it
    could not."""
    made, back = [0], [0]
    new = serialline._tuple_new

    def counted(cls, values):
        made[0] += 1
        return new(cls, values)
    monkeypatch.setattr(serialline, "_tuple_new", counted)
    give_back = serialline.HostEnd._give_back

    def counted_back(self):
        back[0] += 1
        give_back(self)
    monkeypatch.setattr(serialline.HostEnd, "_give_back", counted_back)
    total = 0
    for seed in range(16):
        total += sum(len(x) for x in _run(seed, True, monkeypatch, matched=True)[1:3])
    assert made[0] > total / 4 and back[0] > 10


def test_lazy_host_puts_no_event_on_the_scheduler(monkeypatch):
    """One character from an idle 8251A: the scheduler gets its two events (the byte moves to the
    shift register; the stop bit ends).  An eager host adds two more (start check, stop sample)."""
    counts = {}
    for lazy in (True, False):
        monkeypatch.setattr(serialline, "HOST_DECODES_LAZILY", lazy)
        ctx, _, u = _uart1_ready(load_board(DEFAULT_BOARD))
        n = [0]
        at = ctx.sched.at

        def counting(cycle, cb, *args):
            n[0] += 1
            return at(cycle, cb, *args)
        monkeypatch.setattr(ctx.sched, "at", counting)
        u.write(0x400000, 0x55)
        ctx.run_until(20000)
        assert u.host.received_bytes() == b"\x55"
        counts[lazy] = n[0]
    assert counts == {True: 2, False: 4}


def test_attach_host_at_a_rate_the_board_has_no_ticks_for():
    """57 600 bd x 16 = 921 600 Hz = 2^12 x 3^2 x 5^2, but T has a single factor 3 (33 333 333 =
    3 x 11 111 111, digit sum 8: no second 3; 4 915 200 = 2^16 x 3 x 5^2): refused, and the old
    host end stays plugged in and decoding."""
    spec = load_board(DEFAULT_BOARD)
    ctx = TestContext(spec.clock_hz)
    dev = devices_by_name(build_devices(spec, ctx, memories=False))
    u = dev["uart1"]
    old = u.host
    with pytest.raises(TimeBaseError, match=r"uart1: attach_host: .* = 921600 Hz"):
        u.attach_host(LineSettings(57_600))
    assert u.host is old
    assert u.attach_host(LineSettings(19_200)).settings.baud == 19_200      # 307 200 | T
