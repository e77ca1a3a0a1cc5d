"""The enhanced estimator (ESTIMATOR = 1, firmware/enhanced.asm): the default build stays the
paper's, the firmware follows its model frame by frame, and it meets its accuracy targets
against the traces' truth.

Expected values: the traces' truth (BROAD: optical motion capture; the generated traces: the
trajectory they were made from), the paper variant run the same way, and the frame's field step
(0.01 deg); nothing from the enhanced model's own figures.
"""
import numpy as np
import pytest

import traces
from emulator.imagefile import load_image
from firmware import build as fw
from firmware import frames
from firmware import model as m
from tests.firmware import fwharness as h
from tests.firmware.test_firmware_run import REL, TOL
from tests.speed import needs_fast_core

NAMES = sorted(traces.STANDARD)
#: a frame's angle field is 0.01 deg: the firmware within one field step of the model
FIELD_STEP_DEG = 0.01
BROAD = "broad-10_undisturbed_slow_translation_A"   # the paper filter's worst: 6.4 / 5.0 deg


def test_the_default_build_is_the_papers_without_the_estimator():
    paper = load_image(fw.build())
    enhanced = load_image(fw.build(estimator="enhanced"))
    assert fw.build() == fw.build(estimator="paper")
    assert "est" not in paper.symbols and "einit" not in paper.symbols
    assert "est" in enhanced.symbols and "einit" in enhanced.symbols
    # the paper's vectors are the same words; the enhanced code is extra
    pv = [s for s in paper.sections if s.name == "vectors"][0].words
    ev = [s for s in enhanced.sections if s.name == "vectors"][0].words
    assert len(pv) == len(ev) == 64
    ptext = [s for s in paper.sections if s.name == ".text"][0].words
    etext = [s for s in enhanced.sections if s.name == ".text"][0].words
    assert len(etext) > len(ptext)


def test_unknown_estimator_is_refused():
    with pytest.raises(fw.BuildError, match="--estimator"):
        fw.build(estimator="kalman")
    with pytest.raises(m.ModelError, match="estimator"):
        m.run_model(np.tile([2048, 2048, 1024, 3072, 3072, 3072], (3, 1)), estimator="kalman")


def test_at_rest_level_the_estimator_reads_zero_and_a_tilt_its_asin():
    # codes by hand: acc_z 1024 = -2.5 V = -1 g (z down at rest), gyros 3072 = 2.5 V = 0 deg/s
    n = 900
    lvl = m.run_model(np.tile([2048, 2048, 1024, 3072, 3072, 3072], (n, 1)),
                      estimator="enhanced")
    assert np.all(np.abs(lvl["roll"]) < 1e-9) and np.all(np.abs(lvl["pitch"]) < 1e-9)
    # acc_x = +0.5 g (2048 + 512), acc_z = -sqrt(0.75) g: pitch = asin(0.5) = 30 deg
    z = 2048 - round(np.sqrt(0.75) * 1024)          # 1161: -0.86621 g
    tilt = m.run_model(np.tile([2560, 2048, z, 3072, 3072, 3072], (n, 1)), estimator="enhanced")
    want = np.degrees(np.arcsin(0.5 / np.hypot(0.5, (2048 - z) / 1024)))
    assert abs(tilt["pitch"][-1] - want) < 1e-6 and abs(tilt["roll"][-1]) < 1e-9
    # upside down (acc_z = +1 g): roll 180 deg, not 0
    inv = m.run_model(np.tile([2048, 2048, 3072, 3072, 3072, 3072], (n, 1)),
                      estimator="enhanced")
    assert abs(abs(inv["roll"][-1]) - 180.0) < 1e-6


def check_against_model(run):
    assert run.result.violations == [], run.result.violations[:5]
    st = run.frames
    assert st.checksum_errors == 0 and st.skipped_bytes == 0 and st.missing_frames == 0
    over = {}
    for f in st:
        mf = run.model_frames[f.counter]
        for k in frames.FIELD_NAMES:
            d = abs(getattr(f, k) - getattr(mf, k))
            if k == "yaw":
                d = min(d, 360.0 - d)
            tol = FIELD_STEP_DEG + 1e-9 if k in ("roll", "pitch") else \
                TOL[k] + REL.get(k, 0.0) * abs(getattr(mf, k))
            if d > tol:
                over.setdefault(k, (f.counter, getattr(f, k), getattr(mf, k)))
        assert f.status == mf.status, (f.counter, f.status, mf.status)
    assert not over, over


@pytest.mark.parametrize("name", NAMES)
def test_every_frame_follows_the_model(name):
    check_against_model(h.run_firmware(name, h.SHORT_SECONDS, estimator="enhanced"))


@pytest.mark.skipif(not h.FULL, reason="full-length traces: set FULL_TRACES=1")
@pytest.mark.parametrize("name", NAMES)
def test_full_trace_every_frame_follows_the_model(name):
    check_against_model(h.run_firmware(name, estimator="enhanced"))


@needs_fast_core
def test_broad_translation_within_1_deg_and_better_than_the_papers():
    enh = h.run_firmware(BROAD, estimator="enhanced")
    check_against_model(enh)
    a = h.accuracy_vs_truth(enh)
    paper = h.accuracy_vs_truth(h.run_firmware(BROAD, estimator="paper"))
    assert a["roll_rms"] <= 1.0 and a["pitch_rms"] <= 1.0, a
    assert paper["roll_rms"] > 2.0 and paper["pitch_rms"] > 2.0, paper   # what it improves on
    assert enh.result.violations == []


@needs_fast_core
def test_robot_no_worse_than_the_papers():
    enh = h.accuracy_vs_truth(h.run_firmware("robot", estimator="enhanced"))
    paper = h.accuracy_vs_truth(h.run_firmware("robot", estimator="paper"))
    assert enh["roll_rms"] <= paper["roll_rms"] and enh["pitch_rms"] <= paper["pitch_rms"], \
        (enh, paper)
    assert enh["roll_rms"] <= 1.0 and enh["pitch_rms"] <= 1.0


@needs_fast_core
def test_enhanced_golden_files_match_their_beginnings(capsys):
    """The enhanced variant's golden files (NAME.enhanced.golden.gz, one per standard trace):
    their first 5 s on the compiled core (the whole files under FULL_TRACES=1); the paper's
    files are checked, unchanged, by tests/frontend/test_golden.py."""
    from frontend import golden
    args = ["check", "--estimator", "enhanced"] + ([] if h.FULL else ["--seconds", "5"])
    rc = golden.main(args)
    out = capsys.readouterr().out
    assert rc == 0, out
    assert out.count(": ok (") == len(golden.trace_names([]))


def test_the_assembler_sees_the_enhanced_constants():
    asm = pytest.importorskip("emulator.asm")
    fpu = pytest.importorskip("emulator.fpu")
    c = m.read_constants(m.ENHANCED_CONSTANTS_PATH)
    res = asm.assemble_file(m.ENHANCED_CONSTANTS_PATH, sections={".const": 0x1000})
    assert res.errors == []
    words = res.image.words()
    for name, value in c.floats.items():
        assert words[res.image.symbols[name].value] == fpu.double_to_single(value), name
    for name, value in c.ints.items():
        assert res.image.symbols[name].value == value, name


def test_run_estimator_option_errors(capsys):
    from frontend.board_run import main
    assert main(["--estimator", "enhanced", "--image", "nothing.out", "--seconds", "1"]) == 2
    assert "--estimator" in capsys.readouterr().err
    assert main(["--estimator", "kalman", "--seconds", "1"]) == 2


# -- navbench ---------------------------------------------------------------------------------
def test_navbench_roll_pitch_from_the_up_direction_by_hand():
    from frontend import navbench
    # body x forward, y right, z down: level up = (0, 0, -1); pitched up 30 deg: the specific
    # force (sin p, -sin r cos p, -cos r cos p) = (0.5, 0, -0.866); rolled 40 deg right
    s, c = np.sin(np.radians(40.0)), np.cos(np.radians(40.0))
    r, p = navbench.roll_pitch_from_up(np.array([[0, 0, -1.0], [0.5, 0, -np.sqrt(0.75)],
                                                 [0, -s, -c], [0, 0, 1.0]]))
    np.testing.assert_allclose(p, [0.0, 30.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(r[:3], [0.0, 0.0, 40.0], atol=1e-9)
    assert abs(abs(r[3]) - 180.0) < 1e-9               # upside down: +-180 deg


def test_navbench_libraries_read_a_30_deg_tilt():
    from frontend import navbench
    libs, _ = navbench.available_libraries()
    if not libs:
        pytest.skip("none of the nav extra's libraries is installed")
    n = 900                                  # at rest, pitched up 30 deg (hand: asin(0.5))
    acc = np.tile([0.5, 0.0, -np.sqrt(0.75)], (n, 1))
    est = navbench.library_estimates(libs, acc, np.zeros((n, 3)), 100.0, 450)
    for label, val in est.items():
        assert not isinstance(val, str), val
        roll, pitch = val
        assert abs(pitch[-1] - 30.0) < 0.05 and abs(roll[-1]) < 0.05, (label, roll[-1], pitch[-1])


def test_navbench_names_missing_libraries_and_bad_traces(monkeypatch, capsys):
    from frontend import navbench
    monkeypatch.setattr(navbench, "available_libraries", lambda: ({}, ["vqf", "ahrs"]))
    assert navbench.main(["no-such-trace"]) == 2
    assert "no-such-trace" in capsys.readouterr().err


# -- the model's targets on the other standard traces (the firmware follows the model within a
# field step: above) --------------------------------------------------------------------------
def _model_accuracy(name: str, estimator: str) -> dict:
    from traces.format import read_trace
    tr = read_trace(traces.STANDARD[name])
    tk, codes, otr = m.codes_from_trace(tr)
    return m.accuracy(m.run_model(codes, otr=otr, estimator=estimator), tk, m.truth_at(tr, tk))


def test_model_shuttle_pitch_within_half_a_degree():
    a = _model_accuracy("shuttle", "enhanced")
    assert a["pitch_rms"] <= 0.5, a


def test_model_static_no_drift_and_no_worse_pitch():
    a = _model_accuracy("static", "enhanced")
    paper = _model_accuracy("static", "paper")
    assert abs(a["roll_drift"]) <= 0.02 and abs(a["pitch_drift"]) <= 0.02, a
    assert a["pitch_max"] <= 0.75 and a["roll_max"] <= 0.75, a
    assert a["pitch_rms"] <= paper["pitch_rms"] + 0.001, (a, paper)


def test_model_hand_return_and_irregular_no_worse_than_the_papers():
    for name in ("hand-return", "irregular"):
        a, paper = _model_accuracy(name, "enhanced"), _model_accuracy(name, "paper")
        assert a["roll_rms"] <= paper["roll_rms"] and a["pitch_rms"] <= paper["pitch_rms"], \
            (name, a, paper)


def test_build_command_estimator_option(tmp_path, capsys):
    out = tmp_path / "e.out"
    assert fw.main(["build", "--estimator", "enhanced", "-o", str(out)]) == 0
    assert "est" in load_image(str(out)).symbols
    with pytest.raises(SystemExit) as e:
        fw.main(["build", "--estimator", "kalman"])
    assert e.value.code == 2
    assert "--estimator" in capsys.readouterr().err
