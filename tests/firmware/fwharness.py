"""Run the built firmware on the emulated board and set it beside the reference model.

    run = run_firmware("robot", seconds=8.0)        # cached per (trace, seconds, options)
    run.frames          # decoded UART 1 frames (firmware.frames.Frame, with times)
    run.codes, run.otr  # the converter's log, one row per tick (channel order)
    run.model           # firmware.model.run_model on those codes
    run.model_frames    # the model's frames, decoded, by counter
    run.tick_cycles     # (observe=True) cycles from each TINT0 interrupt to the next IDLE

The model's input is what the emulated converter actually produced (peripherals/ad1671.py keeps
a log of every conversion: start cycle, input, volts, word, OTR): six conversions per tick, in
the scan order, fed in tick order to firmware.model.run_model; and what UART 2's far end (the
compass, a feed) sent, each byte given to the tick whose timer interrupt (the CPU's record of
its interrupts) came after it (firmware.heading.arrivals_per_tick).  Nothing here comes from
the firmware under test except what it sent on the serial line.
"""
from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass, field

import numpy as np

import traces
from emulator.cpu import LOG_IDLE, LOG_INTERRUPT, TINT0
from emulator.imagefile import load_image
from firmware import frames, model
from firmware.build import build
from peripherals.board import Board
from traces.format import read_trace

#: FULL_TRACES=1 runs the full-length checks (every standard trace to its end, BROAD too)
FULL = os.environ.get("FULL_TRACES", "") not in ("", "0")
#: emulated seconds of each trace in the regular suite: calibration (4.5 s) plus 1 s, so
#: 20 frames after calibration are compared (the whole part stays within about 30 s)
SHORT_SECONDS = 5.5
SCAN = (0, 1, 2, 3, 4, 5)        # multiplexer inputs in the board file's sensor order


@functools.lru_cache(maxsize=None)
def image(estimator: str = "paper"):
    return load_image(build(estimator=estimator))


@functools.lru_cache(maxsize=None)
def trace(name: str):
    return read_trace(traces.STANDARD[name])


@dataclass
class FwRun:
    name: str
    seconds: float
    result: object                       # peripherals.board.RunResult
    board: Board
    frames: frames.DecodedStream
    codes: np.ndarray
    otr: np.ndarray
    tick_times: np.ndarray               # trace time of each tick's first conversion
    model: dict
    model_frames: list
    tick_cycles: list = field(default_factory=list)
    tick_starts: list = field(default_factory=list)

    @property
    def clock_hz(self) -> float:
        return self.board.sched.clock_hz

    def fw_angles(self) -> dict:
        """Firmware roll/pitch/yaw (deg) per decoded frame, and the frame's tick index."""
        ticks = frames.frame_ticks(self.frames)
        return ticks, {a: np.array([getattr(f, a) for f in self.frames]) for a in
                       ("roll", "pitch", "yaw")}


def _ticks_from_log(cpu, starts: list, cycles: list) -> None:
    """Cycles from each TINT0 interrupt to the next IDLE executed (the tick's work, with the
    serial interrupts it let in), from the CPU's own record (CPU.enable_budget_log: both cores
    keep it, and their fast loops stay on)."""
    start = None
    for kind, bit, before, after, entry, match in cpu.take_log():
        if kind == LOG_INTERRUPT and bit == TINT0 and start is None:
            start = after
            starts.append(after)
        elif kind == LOG_IDLE and start is not None:
            cycles.append(after - start)
            start = None


def run_board(name: str, seconds: float, feeds: tuple = (), observe: bool = False,
              observe_from: float = 0.0, compass: bool | None = None,
              estimator: str = "paper"):
    """A board run; with observe, the per-tick cycles from `observe_from` seconds on (the
    observer makes the CPU take its careful path, about half as fast); compass: the board
    file's compass plugged in (None: as the board file says).  When UART 2 receives anything
    the TINT0 cycles are recorded from the start (starts), for the model's compass input."""
    tr = trace(name)
    b = Board(trace=tr, compass=compass)
    b.load(image(estimator))
    for uart, items in feeds:
        b.feed(uart, list(items))
    starts, cycles = [], []
    whole = b.compass is not None or any(uart == "uart2" for uart, _ in feeds)
    if observe or whole:
        if observe_from > 0 and not whole:
            b.run(observe_from)
        b.cpu.enable_budget_log()
    res = b.run(seconds)
    every = starts
    if observe or whole:
        _ticks_from_log(b.cpu, starts, cycles)
        every = list(starts)
        if observe and observe_from > 0 and whole:       # the observed part only
            first = b.sched.cycles(observe_from)
            keep = [k for k, s in enumerate(starts) if s >= first]
            cycles = [cycles[k] for k in keep if k < len(cycles)]
            starts = [starts[k] for k in keep]
        if not observe:
            starts, cycles = [], []
    return b, res, starts, cycles, every


def compass_input(board, result, starts, n_ticks: int):
    """The model's compass input: what UART 2's far end sent, per tick (None when nothing)."""
    from firmware.heading import arrivals_per_tick
    rx = result.received.get("uart2")
    if rx is None:
        return None
    half_bit = 0.5 / board.uarts["uart2"].host.settings.baud
    tick_s = np.asarray(starts[:n_ticks], dtype=np.float64) / board.sched.clock_hz
    assert len(tick_s) == n_ticks, (len(tick_s), n_ticks)
    return arrivals_per_tick(rx.times, rx.values, tick_s, half_bit)


@functools.lru_cache(maxsize=None)
def run_firmware(name: str, seconds: float | None = None, feeds: tuple = (),
                 observe: bool = False, observe_from: float = 0.0,
                 compass: bool | None = None, estimator: str = "paper") -> FwRun:
    """estimator: which firmware image (firmware/constants.py ESTIMATORS) and which model."""
    tr = trace(name)
    if seconds is None:
        seconds = math.floor(tr.duration * 100) / 100
    b, res, starts, cycles, every = run_board(name, seconds, feeds, observe, observe_from,
                                              compass, estimator)
    ser = res.serial["uart1"]
    st = frames.decode_stream(bytes(x.value for x in ser), [x.time_s for x in ser])
    log = b.devices["adc"].log
    n = len(log) // 6
    rows = [log[6 * k: 6 * k + 6] for k in range(n)]
    for k, row in enumerate(rows):
        assert tuple(c[1] for c in row) == SCAN, f"tick {k}: scan order {[c[1] for c in row]}"
    codes = np.array([[c[3] for c in row] for row in rows], dtype=np.int64)
    otr = np.array([[c[4] for c in row] for row in rows], dtype=bool)
    tick_times = float(tr.t[0]) + np.array([row[0][0] for row in rows]) / b.sched.clock_hz
    m = model.run_model(codes, otr=otr, compass=compass_input(b, res, every, n),
                        estimator=estimator)
    mf = [frames.decode_frame(f) for f in m["frames"]]
    return FwRun(name, seconds, res, b, st, codes, otr, tick_times, m, mf, cycles, starts)


def worst_differences(run: FwRun) -> dict:
    """Largest |firmware - model| per frame field over every decoded frame (yaw modulo 360)."""
    worst = dict.fromkeys(frames.FIELD_NAMES, 0.0)
    for f in run.frames:
        m = run.model_frames[f.counter]
        for k in frames.FIELD_NAMES:
            d = abs(getattr(f, k) - getattr(m, k))
            if k == "yaw":
                d = min(d, 360.0 - d)
            worst[k] = max(worst[k], d)
    return worst


def accuracy_vs_truth(run: FwRun) -> dict:
    """model.accuracy on the firmware's frames (20 per second) against the trace's truth at the
    ticks the frames were built after."""
    ticks, ang = run.fw_angles()
    tk = run.tick_times[ticks]
    truth = model.truth_at(trace(run.name), tk)
    p = model.default_params()
    return model.accuracy(ang, tk, truth, cal_ticks=p.cal_ticks // frames.FRAME_DIVISOR,
                          tick_hz=p.tick_hz // frames.FRAME_DIVISOR)


def model_accuracy(run: FwRun, switching: bool = True) -> dict:
    """The model (on the same codes) at the same frame ticks, for comparison."""
    import dataclasses
    p = dataclasses.replace(model.default_params(), switching=switching)
    m = run.model if switching else model.run_model(run.codes, p, otr=run.otr)
    ticks, _ = run.fw_angles()
    tk = run.tick_times[ticks]
    truth = model.truth_at(trace(run.name), tk)
    ang = {a: np.asarray(m[a])[ticks] for a in ("roll", "pitch", "yaw")}
    return model.accuracy(ang, tk, truth, cal_ticks=p.cal_ticks // frames.FRAME_DIVISOR,
                          tick_hz=p.tick_hz // frames.FRAME_DIVISOR)
