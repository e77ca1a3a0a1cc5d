"""The run's long output files (serial.csv, leds.csv, frames.csv) against a reference writer:
one Python format call per value and csv.writer, the way the files are defined (the module
docstring of frontend/board_run.py), on the project's firmware with a trace that has occluded
truth (empty cells) and with blocks small enough that every file spans several."""
import csv
import io
import math

import pytest

from frontend import board_run as br
from frontend import textout
from firmware.frames import FIELD_NAMES

BROAD = "traces/broad/broad-14_undisturbed_slow_translation_with_breaks_B.csv.gz"


def _csv(header, rows) -> bytes:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue().encode()


def _num(v):
    return "{:.6g}".format(v) if math.isfinite(v) else ""


def reference_files(run):
    r = run.result
    rows = sorted([(b.time_s, b.uart, d, b.value) for d, table in (("out", r.serial),
                                                                   ("in", r.received))
                   for bs in table.values() for b in bs], key=lambda x: x[:3])
    serial = _csv(["t", "uart", "dir", "byte"],
                  [["{:.9f}".format(t), u.replace("uart", ""), d, v] for t, u, d, v in rows])
    leds = _csv(["t", "cycle", "value"],
                [["{:.9f}".format(c.time_s), c.cycle, c.value] for c in r.leds])
    frames = list(run.frames)
    measured = br.measured_times(run, frames)
    truth = br.truth_at(run.trace, measured)
    out = []
    for i, f in enumerate(frames):
        out.append(["{:.9f}".format(f.t), "{:.9f}".format(measured[i]),
                    *(_num(getattr(f, n)) for n in FIELD_NAMES), f.status,
                    "" if f.compass is None else _num(f.compass),
                    *(_num(float(truth[c][i])) for c in ("true_roll", "true_pitch", "true_yaw"))])
    frames_csv = _csv(["t", "t_measured", *FIELD_NAMES, "status", "compass", "true_roll",
                       "true_pitch", "true_yaw"], out)
    return {"serial.csv": serial, "leds.csv": leds, "frames.csv": frames_csv}


@pytest.fixture(scope="module")
def broad_run():
    spec = br.board_spec(None, None)
    image = br.load_program(br._parser().parse_args([]), spec)
    return br.run_board(spec, image, BROAD, 8.0)


@pytest.mark.parametrize("block", [textout.BLOCK_LINES, 7])
def test_long_files_match_the_reference_writer(broad_run, tmp_path, monkeypatch, block):
    monkeypatch.setattr(textout, "BLOCK_LINES", block)
    monkeypatch.setattr(br, "FRAME_BLOCK_LINES", min(block, br.FRAME_BLOCK_LINES))
    br.write_outputs(tmp_path, broad_run, "summary")
    want = reference_files(broad_run)
    assert b",," in want["frames.csv"]              # the trace's truth has gaps: empty cells
    for name, data in want.items():
        assert (tmp_path / name).read_bytes() == data, name
    assert not list(tmp_path.glob(".*.tmp"))          # every file renamed into place


def test_output_replaces_a_symlink_instead_of_following_it(broad_run, tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.txt").symlink_to(victim)
    br.write_outputs(out, broad_run, "summary")
    assert victim.read_text() == "keep me"
    assert not (out / "summary.txt").is_symlink()


@pytest.mark.parametrize("unsorted,chunk", [(False, 1 << 20), (False, 7), (True, 1 << 20)])
def test_serial_table_is_the_stable_sort_by_time_then_uart(monkeypatch, unsorted, chunk):
    # the reference: Python's sorted() of (time, stream name, place in its stream); streams with
    # many equal times within and across them (and, unsorted, one out of time order: the sort)
    import types

    import numpy as np

    from peripherals.board import SerialStream
    rng = np.random.default_rng(5)
    monkeypatch.setattr(br, "MERGE_CHUNK", chunk)

    def stream(name, n):
        t = np.sort(rng.integers(0, 40, n)) / 8.0
        if unsorted and name == "uart2":
            t = t[::-1].copy()
        return SerialStream(name, t, rng.integers(0, 256, n), np.zeros(n), np.zeros(n))
    result = types.SimpleNamespace(
        serial={"uart2": stream("uart2", 300), "uart1": stream("uart1", 500)},
        received={"uart2": stream("uart2", 200), "uart1": stream("uart1", 1)})
    times, uarts, which, values = br.serial_table(result, inbound=True)
    table = {**{(n, "out"): s for n, s in result.serial.items()},
             **{(n, "in"): s for n, s in result.received.items()}}
    want = sorted(((float(t), name, i, int(v)) for name, s in table.items()
                   for i, (t, v) in enumerate(zip(s.times, s.values))),
                  key=lambda r: (r[0], r[1]))
    got = [(t, uarts[w], int(v)) for t, w, v in zip(times.tolist(), which.tolist(), values)]
    assert got == [(t, name, v) for t, name, _, v in want]
    assert len(got) == 1001
