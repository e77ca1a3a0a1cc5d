"""The firmware with the compass on UART 2: the paper's frames unchanged without it, the parser's
few bytes a tick, hand-made words, the model followed over whole traces, the heading targets
against the traces' truth, the faults, and the budget.

Expected values: tests/data/paper_frames.json (the UART 1 bytes of the paper firmware before
the compass, from the golden files it recorded), the traces' truth, hand-made words with their
checksums by hand, and firmware/constants.asm's settings (CMP_PARSE_PER_TICK...).  Whole-trace
runs need the compiled core (the Python core runs the board at about half of real time)."""
import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

import traces
from frontend.board_run import (angle_error, board_spec, frame_truth, measured_times,
                                rms_errors, run_board)
from firmware import frames
from firmware.model import read_constants
from peripherals.board import Board
from tests.firmware import fwharness as h
from tests.firmware.test_firmware_run import check_against_model
from tests.speed import needs_fast_core

C = read_constants()
compiled = needs_fast_core
PAPER = json.loads((Path(__file__).parents[1] / "data" / "paper_frames.json").read_text())
MAG = {"broad-10_undisturbed_slow_translation_A-mag", "broad-12_undisturbed_slow_translation_C-mag"}


def run(name, seconds=None, compass=None, **fault):
    spec = board_spec(None, None)
    if fault:
        spec = dataclasses.replace(spec, compass=dataclasses.replace(spec.compass, **fault))
    return run_board(spec, h.image(), traces.STANDARD[name], seconds, compass=compass)


def offset_deg(e):
    """The one constant between two heading frames: the angle of the mean unit vector of the
    errors (computed here, not with the run's own helper)."""
    return float(np.degrees(np.angle(np.mean(np.exp(1j * np.radians(e))))))


def heading_errors(r):
    """Frame heading - truth (deg) after calibration where truth is known, with the constant
    offset removed where the trace's yaw is not referenced to north (computed here from the
    truth: the circular mean of the error)."""
    fr = r.frames
    tru = np.asarray(frame_truth(r)["true_yaw"], dtype=np.float64)
    keep = ((fr.column("status") & frames.ST_CALIBRATING) == 0) & np.isfinite(tru)
    e = angle_error(fr.column("yaw")[keep], tru[keep], wrap=True)
    if r.trace.meta.get("yaw_reference") != "north" and "mag_x" in r.trace.columns:
        e = angle_error(e, np.full_like(e, offset_deg(e)), wrap=True)
    return e, np.asarray(measured_times(r, fr))[keep]


# ---------------------------------------------------------------------------------------------
# without a compass: the paper's firmware, byte for byte
# ---------------------------------------------------------------------------------------------
@compiled
@pytest.mark.parametrize("name", ["robot", "static", "broad-10_undisturbed_slow_translation_A"])
def test_frames_without_a_compass_are_the_paper_firmwares(name):
    r = run(name, compass=False)
    want = PAPER[name]
    data = r.result.serial["uart1"].data()[:38 * want["frames"]]
    assert len(data) == 38 * want["frames"]
    assert hashlib.sha256(data).hexdigest() == want["sha256"]
    assert "uart2" not in r.result.received


# ---------------------------------------------------------------------------------------------
# the parser: a few bytes a tick; words by hand
# ---------------------------------------------------------------------------------------------
def word(body: bytes, good: bool = True) -> bytes:
    x = 0
    for b in body:
        x ^= b
    return b"$" + body + b"*" + b"%02X" % (x if good else x ^ 1) + b"\r\n"


def test_the_parser_takes_a_few_bytes_a_tick():
    # 600 bytes back to back from 1.0 s (1.04 ms each: about 9.6 a tick, 0.625 s); the compass
    # unplugged.  Parsing 8 a tick, the backlog grows by 1.6 a tick: past the ring's 64 words
    # after about 40 ticks, so the ring drops some
    b = Board(trace=h.trace("static"), compass=False)
    b.load(h.image())
    b.feed("uart2", [(1.0, 0x41)] * 600)
    sym = h.image().symbols
    tail = sym["rx2_tail"].value
    seen, prev = [], 0
    for k in range(1, 100):
        b.run(1.0 + 0.01 * k)
        now = b.bus.peek(tail)
        seen.append(now - prev)
        prev = now
    assert max(seen) == C["CMP_PARSE_PER_TICK"] == 8     # never more than 8 in a tick
    assert sum(seen) == 600 - b.bus.peek(sym["rx2_dropped"].value)
    assert b.bus.peek(sym["rx2_count"].value) == 600
    # the ring (64) fills as the line brings more than 8 a tick: some bytes are dropped
    assert b.bus.peek(sym["rx2_dropped"].value) > 0


def test_hand_made_words():
    # heading 90.0 deg (true: the firmware takes the compass's heading as it comes), field
    # (20, 0, 45) uT; after calibration the frame's compass field says 90.00 and the yaw
    # starts there; a word with a bad checksum and one with a malformed number are refused
    good = word(b"C90.0P0.0R0.0X20.00Y0.00Z45.00T20.0E000")
    items = []
    for k in range(48):                                  # 0.2 .. 4.9 s: through calibration
        items += [(0.2 + 0.1 * k, c) for c in good]
    items += [(5.0, c) for c in word(b"C10.0P0.0R0.0X20.00Y0.00Z45.00T20.0E000", good=False)]
    items += [(5.2, c) for c in word(b"C10.0P0.0R0.0X20.0.0Y0.00Z45.00T20.0E000")]
    items += [(5.4, c) for c in word(b"C10.0P0.0R0.0X20.00Y0.00Z45.00T20.0E004")]
    r = h.run_firmware("static", 5.8, feeds=(("uart2", tuple(items)),), compass=False)
    check_against_model(r)
    sym = h.image().symbols
    peek = r.board.bus.peek
    assert peek(sym["cmp_badsum"].value) == 2            # the checksum and the malformed word
    assert peek(sym["cmp_refused"].value) == 3           # and the out-of-range error code
    fr = [f for f in r.frames]
    after = [f for f in fr if not f.calibrating]
    assert after and all(f.compass == 90.0 for f in after)
    assert after[0].yaw == pytest.approx(90.0, abs=0.05)
    late = [f for f in fr if f.t is not None and f.t > 5.1]
    assert any(f.status & frames.ST_COMPASS_REJECTED for f in late)


# ---------------------------------------------------------------------------------------------
# whole traces: the model, the targets
# ---------------------------------------------------------------------------------------------
@compiled
@pytest.mark.parametrize("name", ["robot", "irregular",
                                  "broad-10_undisturbed_slow_translation_A-mag"])
def test_whole_trace_follows_the_model_with_the_compass(name):
    r = h.run_firmware(name)
    assert r.result.received["uart2"]
    assert sum(f.compass is not None for f in r.frames) > len(r.frames) - 20
    check_against_model(r)


@compiled
@pytest.mark.parametrize("name", sorted(MAG))
def test_broad_heading_within_2_deg_after_the_offset(name):
    r = run(name)
    e, _ = heading_errors(r)
    rms = float(np.sqrt(np.mean(e * e)))
    assert rms <= 2.0, rms
    assert rms_errors(r)["yaw"] == pytest.approx(rms, abs=1e-9)
    assert rms_errors(r)["yaw_mode"] == "offset removed"
    # the compass alone (its last word's heading, the frame's compass field) is worse
    fr = r.frames
    tru = np.asarray(frame_truth(r)["true_yaw"], dtype=np.float64)
    keep = ((fr.column("status") & frames.ST_CALIBRATING) == 0) & np.isfinite(tru)
    ec = angle_error(fr.column("compass")[keep], tru[keep], wrap=True)
    ec = angle_error(ec, np.full_like(ec, offset_deg(ec)), wrap=True)
    assert rms < float(np.sqrt(np.mean(ec * ec)))


@compiled
@pytest.mark.parametrize("name", ["robot", "turn", "irregular"])
def test_synthetic_heading_within_1_deg(name):
    r = run(name)
    e, _ = heading_errors(r)
    assert float(np.sqrt(np.mean(e * e))) <= 1.0
    assert rms_errors(r)["yaw_mode"] == "absolute"
    assert r.result.violations == []
    assert r.report["max_cycles"] <= 0.5 * r.report["budget_cycles"]


@compiled
def test_static_heading_does_not_drift():
    r = run("static")
    e, t = heading_errors(r)
    first = e[t < t[0] + 60].mean()
    last = e[t > t[-1] - 60].mean()
    assert abs(last - first) <= 0.5, (first, last)
    assert float(np.sqrt(np.mean(e * e))) <= 1.0


# ---------------------------------------------------------------------------------------------
# faults: the gyro holds the heading, the status says so, and it recovers
# ---------------------------------------------------------------------------------------------
@compiled
@pytest.mark.parametrize("fault, bit", [("bad-checksum", frames.ST_COMPASS_REJECTED),
                                        ("stop", frames.ST_COMPASS_LOST),
                                        ("field-step", frames.ST_COMPASS_REJECTED),
                                        ("garbage", frames.ST_COMPASS_LOST)])
def test_compass_faults(fault, bit):
    r = run("robot", fault=fault, fault_start_s=20.0, fault_end_s=30.0)
    fr = r.frames
    st = fr.column("status")
    e, _ = heading_errors(r)
    tm = np.asarray(measured_times(r, fr))
    calib = (st & frames.ST_CALIBRATING) != 0
    e_all = np.full(len(fr), np.nan)
    e_all[~calib & np.isfinite(np.asarray(frame_truth(r)["true_yaw"], dtype=float))] = e
    during = (tm >= 21.5) & (tm < 30.0)
    assert np.all(st[during] & frames.ST_COMPASS_VALID == 0)        # nothing fused
    assert np.count_nonzero(st[during] & bit) > 0.3 * np.count_nonzero(during)
    assert np.nanmax(np.abs(e_all[during])) <= 1.5                   # the gyro holds it
    after = (tm >= 32.0) & (tm < 40.0)
    assert np.count_nonzero(st[after] & frames.ST_COMPASS_VALID) > 0.3 * np.count_nonzero(after)
    assert np.all(st[after] & frames.ST_COMPASS_LOST == 0)
    assert np.nanmax(np.abs(e_all[after])) <= 2.0
    assert r.result.violations == []
