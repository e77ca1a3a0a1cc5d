"""The firmware's reference model against hand-computed cases, and its constants file.

Codes used below (AD1671 +-5 V offset binary, 1 LSB = 10 V / 4096 = 0.00244140625 V):
  2048 = 0 V = 0 g on an accelerometer; 1024 = -2.5 V = -1 g (z at rest, z down);
  2048 + 512 = +1.25 V = +0.5 g; 2048 - 256 = -0.625 V = -0.25 g;
  3072 = +2.5 V = a gyro's nominal zero rate (Table 2).
"""
import dataclasses
import math

import numpy as np
import pytest

from firmware import frames as fr
from firmware import model as m

LSB = 10.0 / 4096
DT = 0.01
CAL = 450                    # 4.5 s at 100 Hz (paper 4.2.1)
LEVEL = [2048, 2048, 1024, 3072, 3072, 3072]
P = m.default_params()
# accelerometers always dynamic, gyros always static: the gyro-only row of Table 4, every tick
GYRO_ONLY = dataclasses.replace(P, acc_band_fp=-1, gyro_band_fp=1 << 30)
# both always dynamic: the complementary filter of eq. (6)
BOTH_DYNAMIC = dataclasses.replace(P, acc_band_fp=-1, gyro_band_fp=-1)
# fixed detector settings for the crafted switching cases (independent of the tuned values):
# no low-pass (shift 0: D = d), bands of 2 LSB/tick (accel) and 1 LSB/tick (gyro)
CRAFTED = dataclasses.replace(P, deriv_shift=0, deriv_frac_bits=12, acc_band_fp=2 * 4096,
                              gyro_band_fp=4096)


def rest(n, row=LEVEL):
    return np.tile(np.array(row, dtype=np.int64), (n, 1))


# ---------------------------------------------------------------------------------------------
# constants.asm
# ---------------------------------------------------------------------------------------------
def test_constants_hold_the_papers_numbers():
    c = m.read_constants()
    assert c["TICK_HZ"] == 100                   # paper: 100 Hz sampling
    assert c["CAL_TICKS"] == 450                 # 4.5 s (paper 4.2.1: 4-5 s)
    assert c["STATIC_TICKS"] == 150              # 1.5 s (Table 4 text)
    assert c["TT"] == 0.94                       # eq. (6)
    assert c["ACC_SCALE_V_PER_G"] == 2.5         # Table 1
    assert c["GYRO_ZERO_V"] == 2.5               # Table 2
    assert c["GYRO_SCALE_V_PER_DPS"] == 0.0222   # Table 2
    assert c["ACC_LIMIT_G"] == 1.0               # eq. (5)
    assert c["ADC_LSB_V"] == 10.0 / 2 ** 12      # AD1671 +-5 V, 12 bits
    assert c["ADC_ZERO_CODE"] == 2 ** 11


def test_scale_factors_equal_the_trace_generators():
    sensors = pytest.importorskip("traces.sensors")
    c = m.read_constants()
    assert c["ACC_SCALE_V_PER_G"] == sensors.ACC_SCALE_V_PER_G
    assert c["GYRO_ZERO_V"] == sensors.GYRO_ZERO_V
    assert c["GYRO_SCALE_V_PER_DPS"] == sensors.GYRO_SCALE_V_PER_DPS
    assert c["G_MPS2"] == sensors.STANDARD_GRAVITY


def test_the_assembler_sees_the_same_constants():
    asm = pytest.importorskip("emulator.asm")
    fpu = pytest.importorskip("emulator.fpu")
    c = m.read_constants()
    res = asm.assemble_file(m.CONSTANTS_PATH, sections={".const": 0x1000})
    assert res.errors == []
    syms = res.image.symbols
    words = res.image.words()
    for name, value in c.ints.items():
        assert syms[name].section is None and syms[name].value == value, name
    for name, value in c.floats.items():
        word = words[syms[name].value]
        assert word == fpu.double_to_single(value), name
        assert fpu.single_to_double(word) == pytest.approx(value, rel=2.0 ** -23), name


def write(tmp_path, text):
    p = tmp_path / "c.asm"
    p.write_text(text)
    return p


def test_constants_reader_accepts_exactly_the_documented_shapes(tmp_path):
    p = write(tmp_path, '; comment\n* star comment\n\nA .set 5 ; five\nB .set -3\n'
                        '        .sect ".const"\nX: .float 1.5e-3 ; x\nY: .float -2.\n'
                        '     ; indented comment\n')
    c = m.read_constants(p)
    assert c.ints == {"A": 5, "B": -3}
    assert c.floats == {"X": 0.0015, "Y": -2.0}


@pytest.mark.parametrize("text, line, what", [
    ("A .set 5\nB .set 0x10\n", 2, "not a constant line"),
    ("A .set 5\n  LDI 5, R0\n", 2, "not a constant line"),
    ('X: .float 1.0\n', 1, "before the .sect"),
    ('A .set 1\n .sect ".const"\nA: .float 2.0\n', 3, "defined twice"),
    ('  A .set 1\n', 1, "not a constant line"),
])
def test_constants_reader_errors_name_the_line(tmp_path, text, line, what):
    p = write(tmp_path, text)
    with pytest.raises(m.ConstantsError, match=rf"c\.asm:{line}: .*{what}"):
        m.read_constants(p)


def test_missing_constant_is_named(tmp_path):
    p = write(tmp_path, "TICK_HZ .set 100\n")
    with pytest.raises(m.ConstantsError, match="missing constant CAL_TICKS"):
        m.ModelParams.from_constants(m.read_constants(p))


# ---------------------------------------------------------------------------------------------
# converter codes
# ---------------------------------------------------------------------------------------------
def test_code_centres_by_hand():
    v = m.code_to_volts([0, 1024, 2048, 2560, 4095], P.adc_lsb_v, P.adc_zero_code)
    assert list(v) == [-5.0, -2.5, 0.0, 1.25, 5.0 - LSB]


def test_code_to_volts_inverts_the_converters_transfer_function():
    ad1671 = pytest.importorskip("peripherals.ad1671")
    range_name, coding = m.board_adc()
    assert ad1671.lsb_volts(range_name) == P.adc_lsb_v
    codes = np.arange(4096)
    centres = m.code_to_volts(codes, P.adc_lsb_v, P.adc_zero_code)
    assert np.array_equal(ad1671.volts_to_code(centres, range_name, coding)[0], codes)
    # the code's edges: 0.49 LSB either side is still the code, 0.51 LSB is the neighbour
    inner_lo = ad1671.volts_to_code(centres[1:] - 0.49 * LSB, range_name, coding)[0]
    inner_hi = ad1671.volts_to_code(centres[:-1] + 0.49 * LSB, range_name, coding)[0]
    outer_lo = ad1671.volts_to_code(centres[1:] - 0.51 * LSB, range_name, coding)[0]
    assert np.array_equal(inner_lo, codes[1:]) and np.array_equal(inner_hi, codes[:-1])
    assert np.array_equal(outer_lo, codes[:-1])


# ---------------------------------------------------------------------------------------------
# hand-computed model cases
# ---------------------------------------------------------------------------------------------
def with_gyro(codes, start, channel, delta):
    codes = codes.copy()
    codes[start:, channel] += delta
    return codes


def test_constant_rate_about_x_gives_roll_rate_times_t():
    # gyro_x = zero + 91 LSB from the first tick after calibration:
    # R = 91 * LSB / 0.0222 V/(deg/s) = 10.00781... deg/s.  Trapezoidal integration with a zero
    # previous rate: roll after the m-th rate tick = R dt (1/2 + (m - 1)) = R dt (m - 1/2).
    rate = 91 * LSB / 0.0222
    res = m.run_model(with_gyro(rest(CAL + 500), CAL, 3, 91), GYRO_ONLY)
    mm = np.arange(1, 501)
    assert np.allclose(res["roll"][CAL:], rate * DT * (mm - 0.5), rtol=1e-12, atol=1e-9)
    assert res["roll"][-1] == pytest.approx(rate * 4.995)
    assert np.allclose(res["roll_rate"][CAL:], rate, rtol=1e-12)
    assert np.all(np.abs(res["pitch"][CAL:]) < 1e-9) and np.all(np.abs(res["yaw"][CAL:]) < 1e-9)
    assert np.all(res["roll"][:CAL] == 0.0)


def test_static_tilt_gives_the_asin_angles():
    # acc_x = +0.5 g -> pitch = asin(0.5) = 30 deg; acc_y = -0.25 g -> roll = -asin(-0.25)
    # = 14.477512185929923 deg; acc_z about -cos(30 deg) g (only used by eq. 3)
    row = [2048 + 512, 2048 - 256, 2048 - 887, 3072, 3072, 3072]
    res = m.run_model(rest(600, row))
    assert res["pitch"][-1] == pytest.approx(30.0, abs=1e-9)
    assert res["roll"][-1] == pytest.approx(14.477512185929923, abs=1e-9)
    assert res["mode"][-1] == m.MODE_SS
    assert np.allclose(res["Aa"][:, 1], 30.0) and np.allclose(res["Aa"][:, 0], 14.477512185929923)


def test_one_g_limit_before_asin():
    # acc_x = 1100 LSB * LSB / 2.5 = 1.0742 g -> limited to 1 g -> pitch 90 deg, ACC_LIMITED
    row = [2048 + 1100, 2048, 2048, 3072, 3072, 3072]
    res = m.run_model(rest(10, row))
    assert np.allclose(res["Aa"][:, 1], 90.0, rtol=1e-15)
    assert res["acc_limited"].all()
    assert res["status"][0] & fr.ST_ACC_LIMITED


def test_complementary_filter_step_response_first_ticks():
    # Aa steps to 30 deg at tick 0 from Aaf = 0: Aaf[k] = 0.06 * 30 + 0.94 * Aaf[k-1]
    #   k=0: 1.8;  k=1: 1.8 + 0.94*1.8 = 3.492;  k=2: 1.8 + 0.94*3.492 = 5.08248;
    #   k=3: 1.8 + 0.94*5.08248 = 6.5775312
    row = [2048 + 512, 2048, 1161, 3072, 3072, 3072]
    res = m.run_model(rest(4, row))
    assert np.allclose(res["Aaf"][:, 1], [1.8, 3.492, 5.08248, 6.5775312], rtol=1e-12)
    assert np.allclose(res["pitch"], res["Aaf"][:, 1])     # calibrating: Ang = Aaf


def test_high_passed_gyro_angle_step_response_and_the_sum():
    # a rate step R on x at the first post-calibration tick; gyro increments dAg = R dt / 2, then
    # R dt (trapezoid).  Agf[k] = 0.94 (dAg[k] + Agf[k-1]):
    #   0.94 * 0.5 = 0.47;  0.94 * (1 + 0.47) = 1.3818;  0.94 * (1 + 1.3818) = 2.238892;
    #   0.94 * (1 + 2.238892) = 3.04455848   (in units of R dt)
    rate = 91 * LSB / 0.0222
    res = m.run_model(with_gyro(rest(CAL + 4), CAL, 3, 91), BOTH_DYNAMIC)
    want = np.array([0.47, 1.3818, 2.238892, 3.04455848]) * rate * DT
    assert np.allclose(res["Agf"][CAL:, 0], want, rtol=1e-12)
    # dynamic/dynamic: Ang = Agf + Aaf (Aaf = 0 here, level)
    assert np.allclose(res["roll"][CAL:], res["Agf"][CAL:, 0] + res["Aaf"][CAL:, 0], rtol=1e-12)


def test_derivative_filter_first_ticks_by_hand():
    # DERIV_SHIFT 4, 12 fraction bits: a step of 100 LSB at tick 500 gives d = 100 * 4096 =
    # 409600, then D += (d - D) >> 4 with d = 0 afterwards (floor shifts):
    #   tick 500: 409600 >> 4 = 25600                         -> 6.25 LSB/tick
    #   tick 501: 25600 + floor(-25600/16) = 25600 - 1600 = 24000  -> 5.859375
    #   tick 502: 24000 - 1500 = 22500                        -> 5.4931640625
    #   tick 503: 22500 + floor(-1406.25) = 22500 - 1407 = 21093   -> 5.149658203125
    codes = rest(510)
    codes[500:, 0] += 100
    params = dataclasses.replace(P, deriv_shift=4, deriv_frac_bits=12)
    _, dvals = m.static_detect(codes, params)
    assert list(dvals[499:504, 0]) == [0.0, 6.25, 5.859375, 5.4931640625, 5.149658203125]
    # a falling step of 100 LSB: the floor shows in the fourth value
    #   -25600;  -25600 + floor(25600/16) = -24000;  -24000 + 1500 = -22500;
    #   -22500 + floor(1406.25) = -22500 + 1406 = -21094 -> -5.14990234375
    codes = rest(510)
    codes[500:, 0] -= 100
    _, dvals = m.static_detect(codes, params)
    assert list(dvals[500:504, 0]) == [-6.25, -5.859375, -5.4931640625, -5.14990234375]


def test_switching_rule_transitions_on_a_crafted_input():
    # Detector of CRAFTED: D = d (no low-pass), bands 2 (accel) and 1 (gyro) LSB/tick.
    # Level rest, then acc_x steps by +100 LSB at tick 500 and gyro_y by +20 LSB at tick 800.
    #   tick 0..: d = 0, in band -> count 1 at tick 0 -> static from tick 149 (count 150).
    #   acc_x: d = 100 at tick 500 only -> out of band at 500, in band from 501 -> static again
    #     at 501 + 149 = 650.   gyro_y: d = 20 at 800 -> static again at 801 + 149 = 950.
    codes = rest(1100)
    codes[500:, 0] += 100
    codes[800:, 4] += 20
    res = m.run_model(codes, dataclasses.replace(CRAFTED, ds_reseed=True, sd_as_ss=False))
    acc = res["acc_static"]
    gyro = res["gyro_static"]
    assert not acc[:149].any() and acc[149:500].all()
    assert not acc[500:650].any() and acc[650:].all()
    assert not gyro[:149].any() and gyro[149:800].all()
    assert not gyro[800:950].any() and gyro[950:].all()
    mode = res["mode"]
    assert (mode[149:500] == m.MODE_SS).all()
    assert (mode[500:650] == m.MODE_DS).all()
    assert (mode[650:800] == m.MODE_SS).all()
    assert (mode[800:950] == m.MODE_SD).all()
    assert (mode[950:] == m.MODE_SS).all()
    # accel dynamic, gyro static: the gyro alone (zero rate) holds the attitude while the
    # accelerometers see 100 LSB = 0.0977 g of "tilt" that is really linear acceleration
    assert np.allclose(res["pitch"][500:650], res["pitch"][499], atol=1e-12)
    assert res["Aa"][600, 1] == pytest.approx(math.degrees(math.asin(100 * LSB / 2.5)))
    # back to static/static: reset from the accelerometers.  DS_RESEED held Aaf = Ag - Agf (= 0
    # here) up to tick 649, so from 650 on Aaf relaxes to Aa: Aaf[k] = Aa (1 - 0.94^(k - 649))
    aa = res["Aa"][790, 1]
    assert res["pitch"][790] == pytest.approx(aa * (1 - 0.94 ** 141), abs=1e-9)
    assert res["pitch"][790] == res["Aaf"][790, 1]
    # the per-channel bits in the status word
    st = res["status"]
    acc_x, acc_y, _, gyro_x, _, _ = fr.ST_STATIC_CHANNEL
    assert st[600] & gyro_x and not st[600] & acc_x
    assert st[600] & acc_y and not st[600] & fr.ST_ACC_STATIC


def test_static_gyro_dynamic_choice_is_a_setting():
    codes = rest(1000)
    codes[600:, 4] += 20                        # gyro_y step: static/dynamic on 600..749
    codes[600:, 3] += 5                         # and a small real rate about x meanwhile
    dd = m.run_model(codes, dataclasses.replace(CRAFTED, sd_as_ss=False))
    ss = m.run_model(codes, dataclasses.replace(CRAFTED, sd_as_ss=True))
    k = 700
    assert dd["mode"][k] == ss["mode"][k] == m.MODE_SD
    assert dd["roll"][k] == pytest.approx(dd["Agf"][k, 0] + dd["Aaf"][k, 0], abs=1e-12)
    assert ss["roll"][k] == ss["Aaf"][k, 0]


def test_gyro_bias_is_the_calibration_average():
    # gyro_x alternates 3072/3073 during calibration: mean code 3072.5 ->
    #   bias = (3072.5 - 2048) * LSB = 1024.5 * 0.00244140625 = 2.501220703125 V;
    # gyro_y 3000 -> 952 * LSB = 2.32421875 V; gyro_z 3100 -> 1052 * LSB = 2.568359375 V.
    # After calibration gyro_x = 3073: rate = 0.5 LSB / 0.0222 = 0.05498660... deg/s.
    codes = rest(CAL + 10, [2048, 2048, 1024, 3072, 3000, 3100])
    codes[1:CAL:2, 3] = 3073
    codes[CAL:, 3] = 3073
    res = m.run_model(codes, GYRO_ONLY)
    assert res["gyro_bias_v"] == pytest.approx([2.501220703125, 2.32421875, 2.568359375],
                                               rel=1e-15)
    assert res["roll_rate"][CAL:] == pytest.approx(0.5 * LSB / 0.0222, rel=1e-9)
    assert np.all(np.abs(res["pitch_rate"][CAL:]) < 1e-9)
    assert np.all(np.isnan(m.run_model(rest(10))["gyro_bias_v"]))


def test_yaw_from_the_gyro_wraps_to_plus_minus_180():
    # yaw' = wz cos(roll) / cos(pitch) = wz when level; R = 91 LSB -> 10.0078 deg/s passes
    # 180 deg after about 18 s
    rate = 91 * LSB / 0.0222
    n = 2500
    res = m.run_model(with_gyro(rest(CAL + n), CAL, 5, 91), GYRO_ONLY)
    yaw = res["yaw"][CAL:]
    assert yaw.min() >= -180.0 and yaw.max() < 180.0
    want = rate * DT * (np.arange(1, n + 1) - 0.5)
    assert np.allclose(np.unwrap(np.radians(yaw)), np.radians(want), atol=1e-9)
    assert yaw[-1] < 0                            # 25 s * 10 deg/s = 250 deg -> -110 deg


def test_euler_rates_at_a_hand_point():
    # roll 30 deg, pitch 45 deg: sin r = 0.5, cos r = sqrt(3)/2, tan p = 1, 1/cos p = sqrt(2);
    # w = (1, 2, 3): t = 2*0.5 + 3*0.8660254 = 3.5980762
    #   roll' = 1 + 1 * t = 4.5980762; pitch' = 2*0.8660254 - 3*0.5 = 0.2320508;
    #   yaw' = t * sqrt(2) = 5.0884482
    s2 = math.sqrt(0.5)
    r = m.euler_rates(1.0, 2.0, 3.0, 0.5, math.sqrt(3) / 2, s2, s2, 0.01)
    assert r == pytest.approx((4.5980762, 0.2320508, 5.0884482), abs=1e-7)
    # pitch 90 deg: cos held at 0.01 -> yaw' = t * 100, roll' = wx + 1 * 100 * t
    r = m.euler_rates(0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.01)
    assert r == pytest.approx((100.0, 0.0, 100.0))
    r = m.euler_rates(0.0, 0.0, 1.0, 0.0, 1.0, 1.0, -0.001, 0.01)
    assert r == pytest.approx((-100.0, 0.0, -100.0))


def test_dcm_is_the_transpose_of_roll_pitch_yaw_frame_rotations():
    # independent reference: C_r^b = C_x(roll) C_y(pitch) C_z(yaw) with frame rotations
    # C_x(a) = [[1,0,0],[0,c,s],[0,-s,c]] etc. (Z-Y-X Euler); C_b^r = its transpose
    def cx(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[1, 0, 0], [0, c, s], [0, -s, c]])

    def cy(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])

    def cz(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])

    r, p, y = 0.3, -0.7, 2.1
    cbr = (cx(r) @ cy(p) @ cz(y)).T
    for vec in np.eye(3):
        got = m.body_to_reference(math.sin(r), math.cos(r), math.sin(p), math.cos(p),
                                  math.sin(y), math.cos(y), *vec)
        assert np.allclose(got, cbr @ vec, atol=1e-15)


def test_gravity_removed_at_rest_and_linear_acceleration_integrated():
    res = m.run_model(rest(CAL + 50))
    assert np.all(res["acc"] == 0.0) and np.all(res["vel"] == 0.0) and np.all(res["pos"] == 0.0)
    # level, gyro-only row, acc_x = +128 LSB = 0.3125 V = 0.125 g from the first rate tick:
    # a = 0.125 * 9.80665 = 1.22583125 m/s^2; trapezoid from a zero previous value:
    #   v_m = a dt (m - 1/2);  p_m = dt/2 sum_j (v_j + v_(j-1)) = a dt^2 (m^2 - m + 1/2) / 2
    codes = rest(CAL + 300)
    codes[CAL:, 0] += 128
    res = m.run_model(codes, GYRO_ONLY)
    a = 0.125 * 9.80665
    mm = np.arange(1, 301)
    assert np.allclose(res["acc"][CAL:, 0], a, rtol=1e-12)
    assert np.allclose(res["vel"][CAL:, 0], a * DT * (mm - 0.5), rtol=1e-12)
    assert np.allclose(res["pos"][CAL:, 0], a * DT * DT * (mm ** 2 - mm + 0.5) / 2, rtol=1e-12)
    assert np.all(res["acc"][CAL:, 1:] == 0.0)


def test_model_frames_counters_flags_and_values():
    n = CAL + 10                                # frames after ticks 0, 5, ..., 455: 92 frames
    otr = np.zeros((n, 6), dtype=bool)
    otr[452, 2] = True                          # seen in the frame after tick 455 only
    ovr = np.zeros(n, dtype=bool)
    ovr[446] = True                             # ticks 446..450 -> the frame after tick 450
    res = m.run_model(rest(n), otr=otr, uart2_overrun=ovr)
    out = fr.decode_stream(b"".join(res["frames"]))
    assert len(out) == 92 and out.checksum_errors == 0 and out.skipped_bytes == 0
    assert [f.counter for f in out] == list(range(92))
    assert all(f.calibrating for f in out[:90]) and not out[90].calibrating
    assert [f.counter for f in out if f.adc_out_of_range] == [91]
    assert [f.counter for f in out if f.uart2_overrun] == [90]
    assert not out[0].acc_static and out[30].acc_static and out[30].gyro_static
    assert out[30].channel_static == (True,) * 6
    assert m.model_frames(rest(n)) == m.run_model(rest(n))["frames"]


def test_frame_values_follow_the_model():
    row = [2048 + 512, 2048 - 256, 2048 - 887, 3072, 3072, 3072]
    res = m.run_model(rest(CAL + 100, row))
    out = fr.decode_stream(b"".join(res["frames"]))
    for f in out:
        k = f.counter * fr.FRAME_DIVISOR
        assert abs(f.roll - res["roll"][k]) <= 0.005 + 1e-9
        assert abs(f.pitch - res["pitch"][k]) <= 0.005 + 1e-9
        assert abs(f.acc_heave - res["acc"][k, 2]) <= 0.0005 + 1e-9


def test_bad_codes_are_reported_with_row_and_column():
    with pytest.raises(m.ModelError, match="N x 6"):
        m.run_model(np.zeros((5, 5), dtype=int))
    bad = rest(5)
    bad[3, 4] = 4096
    with pytest.raises(m.ModelError, match=r"row 3, column 4 \(gyro_y\): code 4096"):
        m.run_model(bad)
    with pytest.raises(m.ModelError, match=r"row 0, column 1 \(acc_y\).*not an integer"):
        m.run_model(np.array([[2048, 2048.5, 2048, 3072, 3072, 3072]]))
    with pytest.raises(m.ModelError, match="otr"):
        m.run_model(rest(5), otr=np.zeros((4, 6), dtype=bool))


def test_deterministic_frames():
    codes = rest(CAL + 100)
    codes[CAL:, 3] += 7
    assert m.model_frames(codes) == m.model_frames(codes.copy())


# ---------------------------------------------------------------------------------------------
# the firmware's accuracy targets on the standard traces (checked on the firmware too; the firmware
# follows this model).  They skip cleanly while the standard set is missing.
# ---------------------------------------------------------------------------------------------
_RUNS: dict = {}


def standard_run(name: str, switching: bool = True):
    traces = pytest.importorskip("traces")
    fmt = pytest.importorskip("traces.format")
    path = getattr(traces, "STANDARD", {}).get(name)
    if path is None or not path.exists():
        pytest.skip(f"standard trace {name!r} not there yet")
    key = (name, switching)
    if key not in _RUNS:
        if name not in _RUNS:
            tr = fmt.read_trace(path)
            tk, codes, otr = m.codes_from_trace(tr)
            _RUNS[name] = (tk, codes, otr, m.truth_at(tr, tk))
        tk, codes, otr, truth = _RUNS[name]
        params = dataclasses.replace(P, switching=switching)
        res = m.run_model(codes, params, otr=otr)
        _RUNS[key] = (res, m.accuracy(res, tk, truth))
    return _RUNS[key]


def test_target_robot_roll_and_pitch_rms():
    _, acc = standard_run("robot")
    assert acc["roll_rms"] <= 1.0 and acc["pitch_rms"] <= 1.0, acc


def test_target_shuttle_pitch_rms_and_a_third_of_the_complementary_filter():
    _, acc = standard_run("shuttle")
    _, comp = standard_run("shuttle", switching=False)
    assert acc["pitch_rms"] <= 1.5, acc
    assert acc["pitch_rms"] <= comp["pitch_rms"] / 3, (acc["pitch_rms"], comp["pitch_rms"])


def test_target_static_within_075_deg_and_no_drift():
    res, acc = standard_run("static")
    assert acc["roll_max"] <= 0.75 and acc["pitch_max"] <= 0.75, acc
    assert abs(acc["roll_drift"]) <= 0.2 and abs(acc["pitch_drift"]) <= 0.2, acc
    assert (res["mode"][CAL:] == m.MODE_SS).mean() > 0.99      # at rest means static/static


def test_target_hand_return_back_within_05_deg_in_2_s():
    _, acc = standard_run("hand-return")
    assert acc["returns"] >= 6                 # each of roll, pitch, yaw out and back twice
    assert acc["roll_return_worst"] <= 0.5 and acc["pitch_return_worst"] <= 0.5, acc


def test_every_standard_trace_runs_and_gives_frames():
    traces = pytest.importorskip("traces")
    names = [n for n in ("turn", "irregular", "shuttle-long") if n in getattr(traces, "STANDARD",
                                                                              {})]
    if not names:
        pytest.skip("standard set not there yet")
    for name in names:
        res, acc = standard_run(name)
        assert np.isfinite(res["roll"]).all() and np.isfinite(acc["roll_rms"])
        assert len(res["frames"]) == -(-len(res["roll"]) // fr.FRAME_DIVISOR)
