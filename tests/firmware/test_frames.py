"""Serial frame codec: hand-built frames, rounding/saturation, resynchronisation, error counting."""
import math

import pytest

from firmware import frames as f

ZERO = {name: 0.0 for name in f.FIELD_NAMES}


def rec(**kw):
    out = dict(ZERO, counter=0, status=0)
    out.update(kw)
    return out


# A frame built by hand: counter 1, status 0x0001 (calibrating), roll 1.00 deg -> 100 = 0x0064,
# pitch -0.01 deg -> -1 = 0xFFFF, every other field 0.
# Fletcher-16 over bytes 2..35 (00 01 00 01 00 64 FF FF, then 26 zero bytes):
#   byte:  00  01  00  01  00  64   FF   FF
#   sum1:   0   1   1   2   2  102  102  102      (102 + 255) mod 255 = 102
#   sum2:   0   1   2   4   6  108  210   57      (210 + 102) mod 255 = 57
#   26 zeros: sum1 stays 102, sum2 = (57 + 26 * 102) mod 255 = 2709 mod 255 = 159 = 0x9F
#   checksum bytes: 0x9F 0x66 (sum2, then sum1 = 102 = 0x66)
HAND_FRAME = bytes([0xA5, 0x5A, 0x00, 0x01, 0x00, 0x01, 0x00, 0x64, 0xFF, 0xFF] + [0] * 26
                   + [0x9F, 0x66])


def test_hand_built_frame_encodes_exactly():
    assert len(HAND_FRAME) == 38
    assert f.encode_frame(rec(counter=1, status=1, roll=1.0, pitch=-0.01)) == HAND_FRAME


def test_hand_built_frame_decodes():
    fr = f.decode_frame(HAND_FRAME)
    assert fr.counter == 1
    assert fr.calibrating and not fr.acc_static and not fr.saturated
    assert fr.roll == pytest.approx(1.0)
    assert fr.pitch == pytest.approx(-0.01)
    assert all(getattr(fr, n) == 0.0 for n in f.FIELD_NAMES[2:])


def test_fletcher16_known_value():
    # "abcde" = 97 98 99 100 101: sum1 = 495 mod 255 = 240 = 0xF0;
    # running sum1: 97, 195, 294 mod 255 = 39, 139, 240; sum2 = 97+195+39+139+240 = 710 mod 255
    # = 200 = 0xC8 -> 0xC8F0 (the textbook Fletcher-16 check value of "abcde")
    assert f.fletcher16(b"abcde") == 0xC8F0


def test_round_trip_every_field():
    values = dict(roll=-179.99, pitch=45.67, yaw=179.99, roll_rate=-90.01, pitch_rate=12.34,
                  yaw_rate=0.05, acc_surge=1.234, acc_sway=-2.5, acc_heave=9.806,
                  vel_surge=-0.001, vel_sway=32.0, vel_heave=-12.345, pos_surge=300.0,
                  pos_sway=-0.01, pos_heave=1.23)
    b = f.encode_frame(rec(counter=65535, status=0x0ABC, **values))
    fr = f.decode_frame(b)
    assert fr.counter == 65535 and fr.status == 0x0ABC
    for name, scale, _unit in f.FIELDS:
        assert abs(getattr(fr, name) - values[name]) <= 0.5 / scale + 1e-12, name


def test_rounding_is_floor_of_value_plus_half_and_saturation_sets_the_bit():
    # roll 0.005 deg -> floor(0.5 + 0.5) = 1; -0.005 -> floor(-0.5 + 0.5) = 0;
    # -0.015 -> floor(-1.5 + 0.5) = -1; pitch 400 deg -> 40000 clipped to 32767
    b = f.encode_frame(rec(roll=0.005, pitch=400.0, yaw=-0.015, roll_rate=-0.005))
    assert b[6:8] == b"\x00\x01"
    assert b[8:10] == b"\x7f\xff"
    assert b[10:12] == b"\xff\xff"
    assert b[12:14] == b"\x00\x00"
    assert f.decode_frame(b).saturated
    assert not f.decode_frame(f.encode_frame(rec(pitch=327.66))).saturated
    b = f.encode_frame(rec(pos_heave=-1000.0))
    assert b[34:36] == b"\x80\x00" and f.decode_frame(b).saturated


def test_encode_errors():
    with pytest.raises(f.FrameError, match="missing field 'yaw'"):
        d = rec()
        del d["yaw"]
        f.encode_frame(d)
    with pytest.raises(f.FrameError, match="NaN.*'roll'"):
        f.encode_frame(rec(roll=math.nan))
    with pytest.raises(f.FrameError, match="counter"):
        f.encode_frame(rec(counter=70000))


def frame(n, **kw):
    return f.encode_frame(rec(counter=n, roll=n * 0.5, **kw))


def test_resync_after_garbage_and_accounting():
    garbage1 = bytes([0x00, 0xA5, 0x13, 0x5A, 0xFF])             # no sync pair
    garbage2 = bytes([0xA5, 0x5A, 0x01, 0x02])                    # a false sync pair
    data = garbage1 + frame(7) + garbage2 + frame(8) + frame(9)[:20]
    out = f.decode_stream(data)
    assert [fr.counter for fr in out] == [7, 8]
    assert [fr.roll for fr in out] == [3.5, 4.0]
    assert out[0].offset == 5 and out[1].offset == 5 + 38 + 4
    assert out.checksum_errors == 1            # the false sync pair's "frame"
    assert out.skipped_bytes == 5 + 4
    assert out.trailing_bytes == 20
    assert 38 * len(out) + out.skipped_bytes + out.trailing_bytes == len(data) == out.total_bytes


def test_checksum_error_counted_and_next_frame_found():
    bad = bytearray(frame(2))
    bad[7] ^= 0x01                     # one bit of roll flipped
    data = frame(1) + bytes(bad) + frame(3)
    out = f.decode_stream(data)
    assert [fr.counter for fr in out] == [1, 3]
    assert out.checksum_errors == 1
    assert out.skipped_bytes == 38
    assert out.missing_frames == 1     # counter 1 -> 3
    with pytest.raises(f.FrameError, match="checksum"):
        f.decode_frame(bytes(bad), offset=38)


def test_frame_inside_a_corrupt_frame_is_found():
    # a frame cut short (its tail lost) followed directly by a good frame: the scan resumes one
    # byte after the bad sync, so the good frame's own sync is found
    data = frame(4)[:30] + frame(5)
    out = f.decode_stream(data)
    assert [fr.counter for fr in out] == [5]
    assert out.checksum_errors == 1 and out.skipped_bytes == 30


def test_trailing_single_sync_byte_and_empty_stream():
    out = f.decode_stream(frame(1) + b"\xA5")
    assert len(out) == 1 and out.trailing_bytes == 1 and out.skipped_bytes == 0
    out = f.decode_stream(b"")
    assert len(out) == 0 and out.total_bytes == 0
    out = f.decode_stream(b"\x01\x02\x03")
    assert out.skipped_bytes == 3 and out.trailing_bytes == 0


def test_times_stamp_the_last_byte():
    data = b"\x00" + frame(1) + frame(2)
    times = [0.001 * i for i in range(len(data))]
    out = f.decode_stream(data, times)
    assert out[0].t == pytest.approx(times[38]) and out[1].t == pytest.approx(times[76])
    with pytest.raises(f.FrameError, match="times"):
        f.decode_stream(data, times[:-1])


def test_counter_wrap_is_not_a_gap():
    out = f.decode_stream(f.encode_frame(rec(counter=65535)) + f.encode_frame(rec(counter=0)))
    assert out.missing_frames == 0


def test_frame_rate_is_the_highest_at_or_below_80_percent():
    # 9600 bd 8N1: 1 start + 8 data + 1 stop = 10 bit times per byte -> 960 bytes/s
    line_bytes_per_s = 9600 / 10
    def load(divisor):
        return f.FRAME_LENGTH * (f.TICK_HZ / divisor) / line_bytes_per_s
    assert load(f.FRAME_DIVISOR) <= 0.80
    assert load(f.FRAME_DIVISOR - 1) > 0.80
    # 38 bytes at 20 frames/s = 760 bytes/s = 79.17 %
    assert load(f.FRAME_DIVISOR) == pytest.approx(760 / 960)


def test_status_bits_are_distinct_single_bits():
    bits = [f.ST_CALIBRATING, f.ST_ACC_STATIC, f.ST_GYRO_STATIC, *f.ST_STATIC_CHANNEL,
            f.ST_ADC_OTR, f.ST_UART2_OVERRUN, f.ST_ACC_LIMITED, f.ST_SATURATED]
    assert all(b & (b - 1) == 0 for b in bits)
    assert len(set(bits)) == len(bits)
    assert sum(bits) < 0x10000


def test_frame_ticks_unwrap_the_counter():
    data = b"".join(f.encode_frame(rec(counter=c)) for c in (65534, 65535, 0, 2))
    ticks = f.frame_ticks(f.decode_stream(data))
    assert list(ticks) == [65534 * 5, 65535 * 5, 65536 * 5, 65538 * 5]


def test_column_decoder_matches_the_byte_scan_on_damaged_streams():
    """Random streams of frames, garbage, false sync pairs, cut frames and flipped bits: the same
    frames (every field, offset, time) and the same counts as the reference scan."""
    import random

    from tests.firmware.frames_ref import decode_stream_ref
    rnd = random.Random(11)
    for trial in range(300):
        parts = []
        for k in range(rnd.randrange(0, 12)):
            r = rnd.random()
            fr = bytearray(f.encode_frame(rec(counter=rnd.randrange(65536),
                                              status=rnd.randrange(65536),
                                              roll=rnd.uniform(-180, 180),
                                              pos_heave=rnd.uniform(-300, 300))))
            if r < 0.15:
                fr[rnd.randrange(2, 38)] ^= 1 << rnd.randrange(8)      # checksum error
            elif r < 0.25:
                fr = fr[:rnd.randrange(1, 38)]                           # cut short
            elif r < 0.35:
                fr = bytearray(rnd.choice([b"\xA5", b"\x5A", b"\xA5\x5A", b"\x00\xA5\x5A\x01"]))
            elif r < 0.45:
                fr = bytearray(rnd.randrange(256) for _ in range(rnd.randrange(1, 50)))
            parts.append(bytes(fr))
        data = b"".join(parts)
        times = [0.25 * i + trial for i in range(len(data))] if trial % 2 else None
        want, counts = decode_stream_ref(data, times)
        got = f.decode_stream(data, times)
        assert list(got) == want, trial
        for k, v in counts.items():
            assert getattr(got, k) == v, (trial, k)
        assert len(got) == len(want)
        if want:
            assert got[-1] == want[-1] and got[1:] == want[1:]
