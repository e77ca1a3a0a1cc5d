"""The compass at the far end of UART 2 (peripherals/tcm2.py): its words against the PNI TCM2.5/2.6
manual's format and the NMEA checksum, its timing, its heading against hand-worked geometry, its
error codes and its faults; the board feeds it to UART 2 and reports what it sent.

References: the manual's standard output word `$C<compass>P<pitch>R<roll>X<Bx>Y<By>Z<Bz>T<temp>
E<error code>*checksum<cr><lf>`, 0.1 deg heading resolution in 0 .. 359.9, two decimals of uT,
error bits E002 inclinometer / E004 magnetometer out of range, checksum "XOR of the bytes between
'$' and '*', two hex digits, most significant first"; the classic NMEA examples (D. DePriest,
"NMEA data"): $GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47 and
$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6A."""
import dataclasses
import math
import re
from fractions import Fraction

import numpy as np
import pytest

from emulator.asm import assemble
from peripherals import tcm2
from peripherals.board import Board
from traces.format import Trace

WORD = re.compile(rb"\$C(\d{1,3}\.\d)P(-?\d+\.\d)R(-?\d+\.\d)X(-?\d+\.\d\d)Y(-?\d+\.\d\d)"
                  rb"Z(-?\d+\.\d\d)T(-?\d+\.\d)E([0-9A-F]{3})\*([0-9A-F]{2})\r\n")


def xor(body: bytes) -> int:
    x = 0
    for b in body:
        x ^= b
    return x


@pytest.mark.parametrize("body, want", [
    (b"GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,", 0x47),
    (b"GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W", 0x6A),
])
def test_checksum_is_the_nmea_one(body, want):
    assert tcm2.checksum(body) == want


def test_word_format_of_the_manual():
    w = tcm2.sentence(328.3, 28.4, -12.4, (55.11, 12.33, -18.43), 22.3, 0x001)
    # the manual's example, every field enabled
    assert w.startswith(b"$C328.3P28.4R-12.4X55.11Y12.33Z-18.43T22.3E001*")
    m = WORD.fullmatch(w)
    assert m
    body = w[1:w.index(b"*")]
    assert int(m.group(9), 16) == xor(body)
    # 359.96 rounds to 360.0, which the compass reports as 0.0 (valid values 0 .. 359.9)
    assert tcm2.sentence(359.96, 0, 0, (1, 2, 3), 20, 0).startswith(b"$C0.0P")
    assert tcm2.sentence(-10.0, 0, 0, (1, 2, 3), 20, 0).startswith(b"$C350.0P")
    bad = tcm2.sentence(10.0, 0, 0, (1, 2, 3), 20, 0, bad_checksum=True)
    assert int(bad[-4:-2], 16) != xor(bad[1:bad.index(b"*")])


def level_trace(yaw_deg=30.0, seconds=3.0, roll=0.0, pitch=0.0, mag=None):
    """A still body (1 kHz): accelerometers at -1 g on z (2.5 V/g), gyros at 2.5 V."""
    t = np.arange(0, seconds + 1e-9, 0.001)
    n = len(t)
    cols = {"acc_x": np.zeros(n), "acc_y": np.zeros(n), "acc_z": np.full(n, -2.5),
            "gyro_x": np.full(n, 2.5), "gyro_y": np.full(n, 2.5), "gyro_z": np.full(n, 2.5),
            "true_roll": np.full(n, roll), "true_pitch": np.full(n, pitch),
            "true_yaw": np.full(n, yaw_deg)}
    if mag is not None:
        for i, c in enumerate(("mag_x", "mag_y", "mag_z")):
            cols[c] = np.full(n, mag[i])
    return Trace(t=t, columns=cols, meta={}, path="<level>")


def quiet(**kw):
    """A compass with no tilt error of its own."""
    return tcm2.CompassSpec(tilt_bias_deg=(0.0, 0.0), tilt_noise_deg=0.0, **kw)


def words(items):
    data = bytes(b for _, b in items)
    return [WORD.fullmatch(m.group(0)) for m in re.finditer(rb"\$[^$]*?\r\n", data)], data


def test_words_at_8_hz_after_the_start_up_delay_with_their_bytes_together():
    dev = tcm2.Tcm2(quiet(), level_trace())
    items = dev.bytes_until(2.0)
    times = sorted({t for t, _ in items})
    # first byte 0.5 s (start-up) + 10 ms (latency) after reset, then every 1/8 s
    assert times[0] == Fraction(51, 100)
    assert all(b - a == Fraction(1, 8) for a, b in zip(times, times[1:]))
    assert times[-1] < 2.0 and times[-1] + Fraction(1, 8) >= 2.0
    ws, _ = words(items)
    assert len(ws) == len(times) == 12 and all(ws)
    assert dev.bytes_until(2.0) == []                     # nothing is given twice
    more = dev.bytes_until(2.1)
    assert {t for t, _ in more} == {times[-1] + Fraction(1, 8)}


def test_level_heading_is_the_true_heading_without_the_board_field():
    # a field model with no board magnets, coils, soft iron or noise: the tilt-compensated
    # heading of a level body is its yaw (the compass adds the declination back: "true")
    from traces.magfield import BoardField
    clean = BoardField(magnet_moment_am2=0.0, coil_moment_am2_per_g=0.0,
                       soft_iron_scale=(1.0, 1.0, 1.0), noise_ut=0.0)
    for yaw in (0.0, 30.0, 135.0, -100.0):
        dev = tcm2.Tcm2(quiet(), level_trace(yaw), field_model=clean)
        ws, _ = words(dev.bytes_until(1.0))
        h = float(ws[0].group(1))
        assert abs((h - yaw + 180) % 360 - 180) <= 0.05, (yaw, h)
        assert float(ws[0].group(2)) == 0.0 and float(ws[0].group(3)) == 0.0
        # the field it reports: the earth's (49.5 uT) in body axes
        b = [float(ws[0].group(k)) for k in (4, 5, 6)]
        assert math.sqrt(sum(x * x for x in b)) == pytest.approx(49.5, abs=0.01)
        assert ws[0].group(8) == b"000"


def test_magnetic_heading_and_the_declination():
    # level, yaw 30 deg true: magnetic heading = 30 - (-6.5) = 36.5 deg
    from traces.magfield import BoardField
    clean = BoardField(magnet_moment_am2=0.0, coil_moment_am2_per_g=0.0,
                       soft_iron_scale=(1.0, 1.0, 1.0), noise_ut=0.0)
    dev = tcm2.Tcm2(quiet(heading="magnetic"), level_trace(30.0), field_model=clean)
    ws, _ = words(dev.bytes_until(1.0))
    assert float(ws[0].group(1)) == pytest.approx(36.5, abs=0.05)


def test_the_trace_magnetometer_is_tilt_compensated():
    # a body pitched up 30 deg heading north in a field (20, 0, 40) uT (NED): the body sees
    # bx = 20 cos 30 - 40 sin 30 = -2.679, by = 0, bz = 20 sin 30 + 40 cos 30 = 44.641;
    # levelled again by the pitch it points north: heading 0 (plus the -6.5 declination)
    b = (20 * math.cos(math.radians(30)) - 40 * math.sin(math.radians(30)), 0.0,
         20 * math.sin(math.radians(30)) + 40 * math.cos(math.radians(30)))
    tr = level_trace(0.0, pitch=30.0, mag=b)
    dev = tcm2.Tcm2(quiet(heading="magnetic"), tr)
    ws, _ = words(dev.bytes_until(1.0))
    assert float(ws[0].group(1)) in (0.0, 359.9, 0.1)
    assert float(ws[0].group(2)) == 30.0                 # its inclinometer: the pitch
    assert [float(ws[0].group(k)) for k in (4, 5, 6)] == [-2.68, 0.0, 44.64]
    # without compensation the heading would be atan2(0, -2.68) = 180 deg: tilt matters here


def test_error_codes():
    ws, _ = words(tcm2.Tcm2(quiet(), level_trace(roll=60.0)).bytes_until(1.0))
    assert ws[0].group(8) == b"002"                      # tilt beyond the TCM2-50's 50 deg
    ws, _ = words(tcm2.Tcm2(quiet(), level_trace(mag=(90.0, 0.0, 10.0))).bytes_until(1.0))
    assert ws[0].group(8) == b"004"                      # a field beyond 80 uT


def faulty(fault, **kw):
    return tcm2.Tcm2(quiet(fault=fault, fault_start_s=1.0, fault_end_s=2.0, **kw),
                     level_trace(45.0, seconds=3.0))


def test_faults():
    # samples at 0.5 + k/8 s, first bytes 10 ms later, before 3.0 s: k = 0..19; the fault
    # window [1, 2) s holds the samples k = 4..11
    times = sorted({t for t, _ in faulty("stop").bytes_until(3.0)})
    assert not any(Fraction(1) <= t - Fraction(1, 100) < 2 for t in times)   # silent 1-2 s
    assert len(times) == 20 - 8
    _, data = words(faulty("bad-checksum").bytes_until(3.0))
    sums = [(xor(m.group(0)[1:m.group(0).index(b"*")]), int(m.group(9), 16))
            for m in WORD.finditer(data)]
    assert sum(a != b for a, b in sums) == 8 and len(sums) == 20
    assert [a != b for a, b in sums] == [False] * 4 + [True] * 8 + [False] * 8
    ws, data = words(faulty("garbage").bytes_until(3.0))
    assert len(WORD.findall(data)) == 12
    ws, _ = words(faulty("field-step").bytes_until(3.0))
    h = [float(m.group(1)) for m in ws]
    assert h[:4] == [pytest.approx(h[0], abs=0.5)] * 4
    assert h[4:12] == [pytest.approx(h[0] + 30.0, abs=0.5)] * 8
    assert h[12:] == [pytest.approx(h[0], abs=0.5)] * len(h[12:])


# reset vector -> IDLE with no interrupt enabled: the CPU stops, the devices run on (an empty
# memory would have the CPU run through unmapped words, a violation each, at a tenth of real time)
IDLE_IMAGE = assemble(' .sect "vec"\n .word start\n .sect "code"\nstart: IDLE\n', "idle.asm",
                      sections={"vec": 0, "code": 0x40}).image


def test_a_trace_without_heading_truth_or_magnetometer_leaves_it_silent():
    from peripherals.board import compass_warnings
    from peripherals.boardspec import DEFAULT_BOARD, load_board
    tr = level_trace()
    del tr.columns["true_yaw"]
    b = Board(trace=tr, timing=False)
    b.load(IDLE_IMAGE)
    assert "uart2" not in b.run(2.0).received               # nothing was sent
    (w,) = compass_warnings(load_board(DEFAULT_BOARD), tr, True)
    assert "needs mag_x, mag_y, mag_z or true_yaw" in w and "--compass off" in w
    assert compass_warnings(load_board(DEFAULT_BOARD), level_trace(), True) == []


def test_board_feeds_it_and_reports_what_it_sent_as_the_host_transmitter_does():
    tr = level_trace(seconds=2.0)
    got = {}
    for core in ("python", "c"):
        try:
            b = Board(trace=tr, timing=False, core=core)
        except Exception as e:                             # no compiled core here
            pytest.skip(f"{core} core: {e}")
        b.load(IDLE_IMAGE)          # the compass end needs no firmware: the CPU waits
        r = b.run(2.0)
        got[core] = r.received["uart2"]
        if core == "python":
            sent = b.uarts["uart2"].host.transmitter.sent
            ends = [float(e) for _, e, _ in sent if e <= Fraction(2)]
            assert list(r.received["uart2"].times) == ends
    a = got["python"]
    ws, data = words([(0, v) for v in a.values.tolist()])
    assert len(ws) == 12 and all(ws)
    # back to back: 10 bit cells of 1/9600 s per byte inside a word
    d = np.diff(a.times[:20])
    assert np.allclose(d, 10 / 9600, atol=1e-9)
    if "c" in got:
        assert got["c"].values.tobytes() == a.values.tobytes()
        assert np.array_equal(got["c"].times, a.times)


def test_board_file_compass_table_errors(tmp_path):
    from peripherals.boardspec import BoardSpecError, load_board
    from peripherals.boardspec import DEFAULT_BOARD
    text = open(DEFAULT_BOARD).read()
    for old, new, msg in ((b"rate_hz = 8", b"rate_hz = 9", "rate_hz"),
                          (b'uart = "uart2"', b'uart = "uart7"', "uart"),
                          (b'heading = "true"', b'heading = "north"', "heading"),
                          (b'heading = "true"', b'heading = "true"\nfoo = 1', "foo")):
        p = tmp_path / "b.toml"
        p.write_bytes(text.encode().replace(old, new))
        with pytest.raises(BoardSpecError, match=msg) as e:
            load_board(p)
        assert "[compass]" in str(e.value)
    spec = load_board(DEFAULT_BOARD)
    assert dataclasses.asdict(spec.compass)["rate_hz"] == 8


def test_words_do_not_scan_whole_columns(monkeypatch):
    # a 3-hour trace is read a step at a time and its rows given back (traces.cache.release_rows);
    # Trace.has scans a whole column, so the words must not call it
    tr = level_trace(seconds=3.0)
    dev = tcm2.Tcm2(quiet(), tr)

    def scan(self, name):
        raise AssertionError(f"Trace.has({name!r}) while making words")
    monkeypatch.setattr(Trace, "has", scan)
    ws, _ = words(dev.bytes_until(3.0))
    assert len(ws) == 20 and all(ws)


def _varied_trace(mag: bool, seconds=12.0):
    """A body rolling, pitching and turning through the tilt range's edge, with gaps in the
    attitude truth (and in the field when it has one) and fields beyond 80 uT now and then."""
    t = np.arange(0, seconds + 1e-9, 0.001)
    n = len(t)
    roll = 70.0 * np.sin(t / 1.3)
    pitch = 55.0 * np.cos(t / 2.1)
    yaw = (t * 40.0) % 360.0
    for lo, hi in ((2.0, 2.6), (7.3, 7.9)):
        roll[(t >= lo) & (t < hi)] = np.nan
    yaw[(t >= 4.0) & (t < 4.5)] = np.nan
    cols = {"acc_x": 1.25 * np.sin(t), "acc_y": 0.4 * np.cos(t), "acc_z": np.full(n, -2.5),
            "gyro_x": np.full(n, 2.5), "gyro_y": np.full(n, 2.5), "gyro_z": np.full(n, 2.5),
            "true_roll": roll, "true_pitch": pitch, "true_yaw": yaw,
            "temp_c": np.where((t > 5.0) & (t < 5.5), np.nan, 12.0 + t)}
    if mag:
        mx = 30.0 + 60.0 * np.sin(t / 0.7)
        mx[(t >= 9.0) & (t < 9.4)] = np.nan
        cols.update(mag_x=mx, mag_y=20.0 * np.cos(t), mag_z=np.full(n, 40.0))
    return Trace(t=t, columns=cols, meta={}, path="<varied>")


@pytest.mark.parametrize("mag", [False, True])
@pytest.mark.parametrize("fault", ["none", "stop", "garbage", "bad-checksum", "field-step"])
def test_words_at_once_are_the_words_one_at_a_time(monkeypatch, mag, fault):
    # the block's plain words computed at once (WORDS_AT_ONCE) give the same bytes at the same
    # times as _word one by one, through gaps, faults, tilt and field beyond range
    one_by_one = []
    word = tcm2.Tcm2._word

    def counted(self, *a):
        one_by_one.append(1)
        return word(self, *a)
    monkeypatch.setattr(tcm2.Tcm2, "_word", counted)

    def made(at_once):
        monkeypatch.setattr(tcm2, "WORDS_AT_ONCE", at_once)
        spec = tcm2.CompassSpec(fault=fault, fault_start_s=3.0, fault_end_s=6.0)
        dev = tcm2.Tcm2(spec, _varied_trace(mag))
        return [dev.words_until(k * 0.7) for k in range(1, 18)], dev.sentences
    got = made(True)
    at_once_words = len(one_by_one)
    want = made(False)
    assert got == want
    ws = [w for step in want[0] for _, w in step]
    assert len(ws) > 50
    every = len(one_by_one) - at_once_words        # _word for every sample
    assert every >= len(ws) and at_once_words < 0.6 * every
    if fault == "none":     # the cases it went through: out of range, no tilt truth, no word
        assert any(b"E002" in w for w in ws) and any(b"E004" in w for w in ws) == mag


@pytest.mark.parametrize("mag", [False, True])
@pytest.mark.parametrize("fault", ["none", "garbage", "field-step"])
def test_the_words_do_not_depend_on_how_many_are_made_at_a_time(monkeypatch, mag, fault):
    # WORDS_FIRST and WORDS_AHEAD are cost settings: blocks of 1, of 7, of 3 growing to 20 and
    # of 400 words give the same words at the same times and the same count of sentences (the
    # noise one stream, the last field carried)
    def made(ahead, first=None):
        monkeypatch.setattr(tcm2, "WORDS_AHEAD", ahead)
        monkeypatch.setattr(tcm2, "WORDS_FIRST", ahead if first is None else first)
        spec = tcm2.CompassSpec(fault=fault, fault_start_s=3.0, fault_end_s=6.0)
        dev = tcm2.Tcm2(spec, _varied_trace(mag))
        return [dev.words_until(k * 0.7) for k in range(1, 18)], dev.sentences
    want = made(1)
    assert sum(len(step) for step in want[0]) > 50
    assert made(7) == want
    assert made(20, 3) == want
    assert made(400) == want
