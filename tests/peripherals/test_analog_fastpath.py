"""The converter's scalar path and the multiplexer's shortcuts give what the full forms give.

AD1671 facts (module docstring of peripherals/ad1671.py, data sheet Table III): code =
floor((V - bottom) / LSB + 1/2) clipped to 0..4095; OTR at or below bottom - 1/2 LSB, at or above
top - 1/2 LSB (bipolar) or top + 1/2 LSB (unipolar).  On +-5 V: LSB = 10 / 4096 = 0.00244140625 V,
1/2 LSB = 0.001220703125 V (dyadic, so every voltage below is exact in binary).
"""
import math

import numpy as np
import pytest

from peripherals.ad1671 import CODINGS, RANGES, coding_allowed, volts_to_code
from peripherals.adg506 import Adg506, MuxConfig, MuxInput
from peripherals.context import TestContext

HALF = 0.001220703125


@pytest.mark.parametrize("volts, coding, expected", [
    (0.0, "offset_binary", (0x800, False)),        # 5 / LSB + 1/2 = 2048.5 -> 2048
    (0.0, "twos_complement", (0x000, False)),      # MSB inverted
    (-5.0, "offset_binary", (0, False)),           # 0 + 1/2 -> 0; not below -5 - 1/2 LSB
    (-5.0, "twos_complement", (0x800, False)),
    (-5.0 - HALF, "offset_binary", (0, True)),     # the lower OTR threshold itself is out of range
    (-5.0 + HALF, "offset_binary", (1, False)),    # first transition: (n - 1/2) LSB with n = 1
    (5.0 - HALF, "offset_binary", (4095, True)),   # 4095.5 + 1/2 = 4096 -> clipped 4095; OTR
    (5.0 - 3 * HALF, "offset_binary", (4095, False)),   # last transition, 1 1/2 LSB below +5 V
    (5.0 - 3 * HALF - 2 ** -40, "offset_binary", (4094, False)),
    (math.inf, "offset_binary", (4095, True)),
    (-math.inf, "offset_binary", (0, True)),
])
def test_volts_to_code_by_hand(volts, coding, expected):
    got = volts_to_code(volts, "bipolar_5v", coding)
    assert got == expected and type(got[0]) is int and type(got[1]) is bool


def test_unipolar_upper_threshold_by_hand():
    """0..5 V: LSB 5 / 4096 = 0.001220703125; OTR from 5 + 1/2 LSB = 5.0006103515625 on."""
    assert volts_to_code(5.0, "unipolar_5v", "straight_binary") == (4095, False)
    assert volts_to_code(5.0006103515625, "unipolar_5v", "straight_binary") == (4095, True)
    assert volts_to_code(5.0006103515624, "unipolar_5v", "straight_binary") == (4095, False)


def _edges(range_name):
    """Every transition of the range and its float neighbours, the thresholds, odd values."""
    bottom, top = RANGES[range_name]
    lsb = (top - bottom) / 4096
    vs = []
    for n in range(-2, 4100):
        v = bottom + (n - 0.5) * lsb
        vs += [v, math.nextafter(v, -math.inf), math.nextafter(v, math.inf)]
    vs += [0.0, -0.0, 5e-324, -5e-324, 1e300, -1e300, top, bottom, 0.1, -0.1, 2.5, 1 / 3]
    return vs


@pytest.mark.parametrize("range_name", list(RANGES))
def test_scalar_path_equals_the_array_form(range_name):
    for coding in CODINGS:
        if not coding_allowed(range_name, coding):
            continue
        vs = _edges(range_name)
        codes, otrs = volts_to_code(np.array(vs), range_name, coding)
        got = [volts_to_code(v, range_name, coding) for v in vs]
        assert got == [(int(c), bool(o)) for c, o in zip(codes, otrs)]
        # numpy's own float type takes the scalar path too and still returns Python types
        c, o = volts_to_code(np.float64(vs[100]), range_name, coding)
        assert (c, o) == got[100] and type(c) is int and type(o) is bool


def test_nan_goes_the_array_way():
    with np.errstate(invalid="ignore"):
        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            assert volts_to_code(float("nan"), "bipolar_5v", "offset_binary") == \
                volts_to_code(np.array(float("nan")), "bipolar_5v", "offset_binary")


def _mux(analog):
    ctx = TestContext(20e6, analog=analog)
    cfg = MuxConfig(t_transition_s=300e-9, r_on_ohm=450.0, c_load_f=50e-12,
                    inputs={0: MuxInput(volts=1.0), 1: MuxInput(volts=-0.0)})
    return ctx, Adg506("mux", ctx, 0x400060, cfg)


def test_settled_blend_keeps_the_formula_sign():
    """Long after a switch (1 ms = 44 444 tau of 22.5 ns) exp(-t / tau) is 0.0 and the blend is
    v_in + (v_hold - v_in) x 0.0: from 1 V onto an input at -0.0 V that is -0.0 + 0.0 = +0.0
    (IEEE round to nearest), not v_in's -0.0."""
    ctx, mux = _mux({0: 1.0, 1: -0.0})
    mux.write(0x400060, 0x10)             # input 0, EN
    ctx.run_for(1e-3)
    assert mux.value() == 1.0
    mux.write(0x400060, 0x11)             # to input 1: holds 1.0, settles towards -0.0
    ctx.run_for(1e-3)
    v = mux.value()
    assert v == 0.0 and math.copysign(1.0, v) == 1.0


def test_sample_reads_the_input_once():
    calls = []

    def analog(n, t):
        calls.append(n)
        return 1.0 if n == 0 else -1.0
    ctx, mux = _mux(analog)
    mux.write(0x400060, 0x10)
    ctx.run_for(2e-6)
    del calls[:]
    s = mux.sample(HALF)
    assert calls == [0] and s.settled and s.volts == pytest.approx(1.0)


def test_sample_volts_says_what_sample_says():
    """The converter's hot path (Adg506.sample_volts) against sample() at the same instant:
    no MuxSample for a good one (switch on, input connected, settled: the same volts), else
    sample()'s own.  tau = 450 ohm x 50 pF = 22.5 ns: 2 us after switching is 89 tau."""
    calls = []

    def analog(n, t):
        calls.append(n)
        return {0: 1.0, 1: -0.0, 5: 0.3}.get(n, 0.0)
    ctx, mux = _mux(analog)
    seen = []
    for write, wait in ((None, 0.0), (0x10, 100e-9), (None, 2e-6), (0x11, 320e-9), (0x15, 2e-6),
                        (0x05, 1e-6)):
        if write is not None:
            mux.write(0x400060, write)
        ctx.run_for(wait)
        del calls[:]
        v, s = mux.sample_volts(HALF)
        reads = len(calls)
        full = mux.sample(HALF)
        good = full.enabled and full.connected and full.settled
        assert v == full.volts and s == (None if good else full)
        assert reads == (1 if good else len(calls) - reads)     # the input read once either way
        seen.append((good, full.enabled, full.connected, full.settled))
    # off (an open switch holds its output: "settled" on itself); in its 300 ns transition;
    # settled on input 0; on input 1 20 ns after its transition (under a tau: 1 V to 0 V,
    # not within 1/2 LSB); on input 5 (not wired); switched off again
    assert seen == [(False, False, True, True), (False, True, True, False),
                    (True, True, True, True), (False, True, True, False),
                    (False, True, False, True), (False, False, False, True)]
