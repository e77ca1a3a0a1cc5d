"""`python -m emulator run`: run the firmware on the board against a sensor trace.

    python -m emulator run [--board FILE] [--image FILE | --firmware SRC.asm] [--trace FILE]
                           [--seconds S] [--clock MHZ] [--out DIR] [--budget-limit FRACTION]
                           [--plot] [--feed UART=FILE]... [--define NAME=VALUE]...
                           [--format coff|hex|bin] [--base ADDR]

Defaults: the paper's board (peripherals/boards/imu1996.toml), the project's firmware
(firmware.build.build(): rebuilt from source when the image is stale), the default trace
(traces.DEFAULT_TRACE), the whole trace, output in DEFAULT_OUT.
  --image      a program image (TI COFF .out, Intel HEX, raw binary: emulator.imagefile.load_image)
  --firmware   an assembly source, assembled with the project's assembler the way firmware/build.py
               places the firmware (vectors, .text, .const in the EPROM; .bss in RAM block 0), its
               include path the firmware folder and the generated board.inc; --define NAME=VALUE
               sets assembler symbols
  --clock MHZ  CLKIN in MHz instead of the board file's clkin_hz (H1 = CLKIN / 2)
  --budget-limit FRACTION  exit status 1 when the worst tick exceeds FRACTION of the 10 ms budget
               (default DEFAULT_BUDGET_LIMIT)
  --plot       PNG plots (frontend.plot; needs matplotlib, the `plot` extra)
  --wall       at the end, on stderr: the command's wall time (from its arguments read: the trace
               read, the run, the outputs written) and the process's peak memory (`make
               bench-long`)
  --feed UART=FILE  bytes the far end of UART sends (peripherals.serialline.read_feed_file)

Writes into the output folder (created if missing):
  frames.csv     one row per decoded frame: t (s, end of the frame's last stop bit), the frame's
                 fields in physical units (firmware/frames.py FIELDS), status, and, when the trace
                 has truth, true_roll/true_pitch/true_yaw interpolated from the trace at the
                 time the frame's data was measured (the start of its tick; see measured_times)
  budget.json    the 10 ms budget report (frontend/budget.py)
  serial.bin     UART 1's bytes as the PC decoded them
  serial.csv     t,uart,dir,byte: every byte on the UARTs' lines (t = end of the stop bit, s;
                 uart 1 or 2; dir out = sent by the board, in = sent to it by the far end:
                 the compass, --feed)
  leds.csv       t,cycle,value: every change of the LED latch
  violations.csv cycle,t,pc,device,what (also in budget.json)
  summary.txt    the summary printed at the end
Exit status: 0 clean; 1 when a violation happened or the worst tick exceeds --budget-limit of the
budget; 2 for a bad argument or input file (one message naming the file, no traceback).

Determinism: the run always advances in steps of RUN_STEP_S emulated seconds, on a terminal or
not, so the progress line (stderr, only when it is a terminal) cannot change a byte of the output.
The wall clock is read for the progress line and --bench only.
"""
from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import json
import math
import os
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from emulator.core import CoreError, add_option as add_core_option, choose as choose_core
from firmware.constants import ESTIMATORS

#: output directory when --out is not given (the issue: `out/`)
DEFAULT_OUT = "out"
#: --budget-limit default: the whole 10 ms
DEFAULT_BUDGET_LIMIT = 1.0
#: the UART whose host end is written to serial.bin (the PC link: UART 1)
SERIAL_BIN_UART = "uart1"
#: emulated seconds per run step (our choice; see Determinism above)
RUN_STEP_S = 0.5
#: the budget meter folds the CPU's record in every this many run steps (and at the end): a few
#: thousand entries at a time, so the fold's per-call cost does not add up over hours
METER_UPDATE_STEPS = 64
#: --seconds may pass the trace's last sample by this much (float rounding of its times)
TRACE_END_SLACK_S = 1e-9
#: wall seconds before the progress line appears ("runs longer than a few seconds")
PROGRESS_AFTER_S = 2.0
#: fixed number formats, so the same run gives the same bytes
TIME_FORMAT = "{:.9f}"
VALUE_FORMAT = "{:.6g}"
#: frames whose status has the calibrating bit are left out of the RMS error (the firmware is
#: still averaging the gyro bias then; its angles are not estimates yet)
RMS_SKIPS_CALIBRATING = True


class BoardRunError(Exception):
    """A bad argument or input for the board run (the message names it)."""


class _ArgError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise _ArgError(message)


def parse_command_line(parser, argv, command: str):
    """parser.parse_args(argv), or None after the one line `error: COMMAND: message` on stderr
    (the caller returns status 2)."""
    try:
        return parser.parse_args(argv)
    except _ArgError as e:
        print(f"error: {command}: {e}", file=sys.stderr)
        return None


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="python -m emulator run",
                description="Run the firmware on the IMU board against a sensor trace.")
    p.add_argument("--board", metavar="FILE", help="board file (default: the paper's board)")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--image", metavar="FILE", help="program image (default: the firmware)")
    src.add_argument("--firmware", metavar="SRC.asm", help="assemble this source and run it")
    p.add_argument("--trace", metavar="FILE", help="sensor trace (default: traces.DEFAULT_TRACE)")
    p.add_argument("--seconds", metavar="S", help="emulated seconds (default: the whole trace)")
    p.add_argument("--clock", metavar="MHZ", help="CLKIN in MHz (default: the board file's)")
    p.add_argument("--out", metavar="DIR", default=DEFAULT_OUT)
    p.add_argument("--budget-limit", metavar="FRACTION", default=str(DEFAULT_BUDGET_LIMIT))
    p.add_argument("--max-violations", metavar="N", default=None,
                   help="violations kept in full (the rest are counted by kind)")
    p.add_argument("--stop-after-violations", metavar="N", default=None,
                   help="stop the run after N violations")
    p.add_argument("--plot", action="store_true", help="write PNG plots (needs matplotlib)")
    p.add_argument("--no-timing", action="store_true",
                   help="count the instruction table's base cycles only (no wait states, "
                        "pipeline conflicts or cache)")
    p.add_argument("--feed", metavar="UART=FILE", action="append", default=[])
    p.add_argument("--estimator", choices=tuple(ESTIMATORS), default=None,
                   help="the firmware's roll/pitch estimator (firmware/constants.py ESTIMATORS; "
                        "default paper): which image is built, or the ESTIMATOR define of "
                        "--firmware")
    p.add_argument("--compass", choices=("on", "off"), default=None,
                   help="the compass on its UART (default: on when the board file connects one)")
    p.add_argument("--define", metavar="NAME=VALUE", action="append", default=[],
                   help="assembler symbol for --firmware (repeatable)")
    p.add_argument("--format", choices=("coff", "hex", "bin"))
    p.add_argument("--base", metavar="ADDR")
    p.add_argument("--vcd", metavar="FILE", help="write the board's signals as a Value Change "
                                                 "Dump (frontend/vcd.py; the compiled core)")
    p.add_argument("--signals", metavar="LIST", help="--vcd: only these signals (names or "
                                                     "patterns, comma-separated)")
    p.add_argument("--bench", metavar="RUNS", help="run RUNS times, print the median real-time "
                                                   "factor (emulated s per wall s)")
    p.add_argument("--wall", action="store_true",
                   help="print the whole command's wall time (read, run, outputs) and peak "
                        "memory to stderr at the end (make bench-long)")
    add_core_option(p)
    return p


def _number(text: str, what: str, positive: bool = False) -> float:
    try:
        v = float(text)
    except ValueError:
        raise BoardRunError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(v) or v < 0 or (positive and v == 0):
        raise BoardRunError(f"{what} must be a finite number {'> 0' if positive else '>= 0'}, "
                            f"not {text!r}")
    return v


def _count(text: str | None, what: str, least: int = 0) -> int | None:
    if text is None:
        return None
    try:
        v = int(text, 0)
    except ValueError:
        raise BoardRunError(f"{what}: {text!r} is not a whole number") from None
    if v < least:
        raise BoardRunError(f"{what} must be >= {least}, not {v}")
    return v


# ---------------------------------------------------------------------------------------------
# inputs
# ---------------------------------------------------------------------------------------------
def board_spec(board: str | None, clock_mhz: float | None):
    """The BoardSpec of --board (default board), with CLKIN replaced by --clock."""
    from peripherals.boardspec import DEFAULT_BOARD, BoardSpecError, load_board
    try:
        spec = load_board(board if board else DEFAULT_BOARD)
    except BoardSpecError as e:
        raise BoardRunError(str(e)) from None
    if clock_mhz is not None:
        # The devices' integer time base (peripherals/timebase.py) needs a whole number of Hz, and
        # MHz * 1e6 is rarely one in binary floating point (33.333333 * 1e6 = 33333333.000000004):
        # CLKIN is the nearest Hz (kept a float, as load_board gives it).
        from emulator.run import clkin_problem
        problem = clkin_problem(clock_mhz * 1e6)
        if problem:
            raise BoardRunError(f"--clock: {problem} (--clock is in MHz)")
        clkin = float(round(clock_mhz * 1e6))
        spec = dataclasses.replace(spec, clkin_hz=clkin)
    return spec


def _defines(items: list[str]) -> dict[str, int]:
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            out[name.strip()] = int(value, 0)
        except ValueError:
            raise BoardRunError(f"--define: expected NAME=INTEGER, got {item!r}") from None
        if not sep or not name.strip():
            raise BoardRunError(f"--define: expected NAME=INTEGER, got {item!r}")
    return out


def default_image_path(board: str | None = None, estimator: str | None = None) -> Path:
    """The project's firmware image, (re)built from source when stale (firmware.build)."""
    try:
        from firmware import build as fw
    except ImportError:
        raise BoardRunError("the project's firmware cannot be built here (firmware/build.py "
                            "missing); give --image FILE or --firmware SRC.asm") from None
    if not fw.MAIN_SOURCE.is_file():
        raise BoardRunError(f"{fw.MAIN_SOURCE}: the firmware source is missing; give --image FILE "
                            f"or --firmware SRC.asm")
    try:
        return fw.build(board=board, estimator=estimator or fw.DEFAULT_ESTIMATOR)
    except fw.BuildError as e:
        raise BoardRunError(f"firmware build: {e}") from None


def assemble_firmware(source: str, spec, defines: dict[str, int]):
    """Assemble SRC.asm placed as firmware/build.py places the firmware (its section memories),
    including from the firmware folder and a board.inc generated for this board."""
    import tempfile

    from emulator.asm import assemble_file
    try:
        from firmware import build as fw
    except ImportError:
        raise BoardRunError("--firmware needs firmware/build.py (the section map and board.inc)") \
            from None
    path = Path(source)
    if not path.is_file():
        raise BoardRunError(f"--firmware {source}: no such file")
    mem = {m.name: m for m in spec.memories}
    # the project's firmware tests ESTIMATOR (imu.asm .if): the paper's unless defined
    defines = {**fw.estimator_defines(), **defines}
    try:
        inc = fw.board_include(spec.path)
    except fw.BuildError as e:
        raise BoardRunError(f"firmware build: {e}") from None
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / fw.BOARD_INC).write_text(inc)
        dirs = [str(path.parent), str(fw.FIRMWARE_DIR), tmp]
        sections = {"vectors": mem[fw.VECTORS_MEMORY].start, ".text": mem[fw.CODE_MEMORY].start}
        res = assemble_file(path, sections=sections, include_dirs=dirs, defines=defines)
        if not res.errors:
            text = [s for s in res.image.sections if s.name == ".text"]
            end = text[0].address + len(text[0].words) if text else sections[".text"]
            sections.update({".const": end, ".bss": mem[fw.VARS_MEMORY].start})
            res = assemble_file(path, sections=sections, include_dirs=dirs, defines=defines)
    if res.errors:
        raise BoardRunError("--firmware: assembly failed:\n  " + "\n  ".join(res.errors[:20]))
    return res.image


def load_program(args, spec):
    """The Image to run: --image, --firmware, or the project's firmware."""
    from emulator.imagefile import load_image
    estimator = getattr(args, "estimator", None)     # `run` has the option; the debugger not
    if args.firmware:
        defines = _defines(args.define)
        if estimator:                        # else assemble_firmware's default (the paper's)
            if "ESTIMATOR" in defines:
                raise BoardRunError("--estimator and --define ESTIMATOR=...: give one of them")
            from firmware import build as fw
            defines.update(fw.estimator_defines(estimator))
        return assemble_firmware(args.firmware, spec, defines)
    if args.define:
        raise BoardRunError("--define applies to --firmware only")
    if args.image and estimator:
        raise BoardRunError("--estimator chooses the project's firmware image; not with --image")
    base = None
    if args.base is not None:
        try:
            base = int(args.base, 0)
        except ValueError:
            raise BoardRunError(f"--base: {args.base!r} is not a number") from None
    path = args.image if args.image else default_image_path(args.board, estimator)
    return load_image(str(path), fmt=args.format, base=base)


# ---------------------------------------------------------------------------------------------
# the run
# ---------------------------------------------------------------------------------------------
@dataclass
class BoardRun:
    """Everything one run produced."""
    spec: object
    image: object
    trace: object                 # traces.format.Trace or None
    result: object                # peripherals.board.RunResult
    report: dict                  # budget.json
    frames: list                  # firmware.frames.DecodedStream
    ticks: list                   # frontend.budget.TickTable: every complete tick
    wall_s: float = 0.0           # host seconds (not written to any output file)
    _truth: object = None         # truth at the frames' measurement times (frame_truth)


class Progress:
    """`12.5 / 56.6 s emulated, 3.1x real time` on stderr, only when it is a terminal."""

    def __init__(self, total_s: float, stream=None):
        self.stream = sys.stderr if stream is None else stream
        self.total = total_s
        self.t0 = time.monotonic()
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.shown = False

    def __call__(self, done_s: float) -> None:
        if not self.enabled:
            return
        wall = time.monotonic() - self.t0
        if wall < PROGRESS_AFTER_S and not self.shown:
            return
        self.shown = True
        speed = done_s / wall if wall > 0 else 0.0
        self.stream.write(f"\r{done_s:8.1f} / {self.total:.1f} s emulated, "
                          f"{speed:5.2f}x real time ")
        self.stream.flush()

    def close(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()


def run_board(spec, image, trace, seconds: float | None = None, feeds=(), progress=None,
              timing: bool = True, core: str | None = None, *, max_violations=None,
              stop_after_violations=None, compass: bool | None = None,
              vcd: tuple[str, str | None] | None = None) -> BoardRun:
    """Run `image` on the board `spec` against `trace` (path or Trace) for `seconds` (default:
    the whole trace) and measure the budget.  feeds: (uart, [(t, byte)], where) triples.
    core: emulator.core's choice (None: the default).  compass: the board file's compass
    plugged in (True) or not (False); None: as the board file says.  vcd: (path, signals) to
    write the board's signals as a Value Change Dump (frontend/vcd.py), whole or not at all."""
    from firmware.frames import decode_stream
    from peripherals.board import Board, BoardError

    from .budget import BudgetMeter
    t_wall = time.monotonic()
    try:
        from peripherals.board import MAX_VIOLATIONS_KEPT, STOP_AFTER_VIOLATIONS
        board = Board(spec, trace=trace, timing=timing, core=core, log_conversions=False,
                      max_violations=MAX_VIOLATIONS_KEPT if max_violations is None
                      else max_violations,
                      stop_after_violations=STOP_AFTER_VIOLATIONS if stop_after_violations is None
                      else stop_after_violations, compass=compass)
        run_trace = _with_truth(board.trace, trace)
        if seconds is None:
            seconds = board.trace.duration if board.trace is not None else 0.0
        elif board.trace is not None and seconds > board.trace.duration + TRACE_END_SLACK_S:
            raise BoardRunError(f"--seconds {seconds:g}: {board.trace.path} holds only "
                                f"{board.trace.duration:g} s")
        from peripherals.board import compass_warnings, range_warnings
        warnings = range_warnings(spec, board.trace) + compass_warnings(
            spec, board.trace, board.compass is not None)
        for uart, items, where in feeds:
            board.feed(uart, items, where=where)
        board.load(image)
        meter = BudgetMeter(board.cpu, image)
        probe = None
        if vcd is not None:
            probe = _vcd_probe(board, vcd, meter)
        from emulator.core import announce
        announce()                          # the inputs are good: the run begins
        try:
            result = _run_in_steps(board, seconds, progress, meter, probe)
            if probe is not None:
                probe.close()
                os.replace(probe.tmp, vcd[0])
        finally:
            if probe is not None and os.path.exists(probe.tmp):
                probe.w.fh.close()
                os.unlink(probe.tmp)
    except BoardError as e:
        raise BoardRunError(str(e)) from None
    report = meter.report(result, spec, seconds)
    report["warnings"] = warnings
    uart1 = result.serial.get(SERIAL_BIN_UART)
    if uart1 is None:
        frames = decode_stream(b"", [])
    else:
        frames = decode_stream(uart1.data(), uart1.times)
    report["frames"] = {"decoded": len(frames), "checksum_errors": frames.checksum_errors,
                        "skipped_bytes": frames.skipped_bytes,
                        "missing_by_counter": frames.missing_frames,
                        "per_second": round(len(frames) / seconds, 6) if seconds else 0.0}
    return BoardRun(spec, image, run_trace, result, report, frames, meter.ticks,
                    time.monotonic() - t_wall)


def _vcd_probe(board, vcd, meter):
    """The waveform recorder of --vcd FILE [--signals LIST], writing FILE's temporary twin."""
    from .vcd import BoardProbe, VcdError
    path, signals = vcd
    tmp = f"{path}.tmp{os.getpid()}"
    try:
        probe = BoardProbe(board, tmp, signals, meter)
    except VcdError as e:
        raise BoardRunError(str(e)) from None
    except OSError as e:
        raise BoardRunError(f"--vcd {path}: {e.strerror or e}") from None
    probe.tmp = tmp
    meter.on_log = probe.log
    return probe


def _with_truth(board_trace, trace):
    """The board's trace plus the attitude truth, which the board does not read (it asks only
    for its sensors' columns): read here, once, for frames.csv, the RMS and the plots."""
    import numpy as np

    from traces.format import ATTITUDE_COLUMNS, Trace, TraceError, read_trace
    if board_trace is None or isinstance(trace, Trace):
        return board_trace
    if all(c in board_trace.columns for c in ATTITUDE_COLUMNS):
        return board_trace              # the board read them (the compass's inclinometer does)
    try:
        truth = read_trace(trace, columns=ATTITUDE_COLUMNS, voltages=False)
    except TraceError as e:
        raise BoardRunError(str(e)) from None
    same = truth.digest is not None and truth.digest == board_trace.digest
    if not same and not np.array_equal(truth.t, board_trace.t):
        raise BoardRunError(f"{board_trace.path}: the trace changed while it was read")
    return dataclasses.replace(board_trace, columns={**board_trace.columns, **truth.columns})


def _run_in_steps(board, seconds: float, progress, meter=None, probe=None):
    from peripherals.board import VIOLATION_LIMIT
    """board.run() in RUN_STEP_S steps; after a CPU halt only the devices go on (as Board.run
    does within one call)."""
    done = 0.0
    halt = None
    k = 0
    while True:
        k += 1
        done = min(seconds, k * RUN_STEP_S)
        halt = board.run(done, collect=False)
        if halt == VIOLATION_LIMIT:              # a runaway: the run ends here
            return board.result(board.cpu.cycles / board.sched.clock_hz, halt)
        if meter is not None and k % METER_UPDATE_STEPS == 0:
            meter.update(profile=False)     # the CPU's record of ticks stays short
            for u in board.uarts.values():  # and the compiled host ends' (Python holds them)
                if hasattr(u.host, "collect"):
                    u.host.collect()
        if probe is not None:
            probe.flush()
        if progress:
            progress(done)
        if halt is not None or done >= seconds:
            break
    if done < seconds:                      # halted: the devices run to the end
        end = board.sched.cycles(seconds)
        board.sched.run_due(end)
        board.cpu.cycles = max(board.cpu.cycles, end)
        return board.result(seconds, halt)
    return board.result(done, halt)


# ---------------------------------------------------------------------------------------------
# outputs
# ---------------------------------------------------------------------------------------------
def _uart_number(name: str) -> str:
    digits = "".join(ch for ch in name if ch.isdigit())
    return digits or name


def _write_csv(path: Path, header, rows) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    path.write_text(buf.getvalue(), encoding="utf-8")


def _fmt(v: float) -> str:
    return VALUE_FORMAT.format(v) if math.isfinite(v) else ""


#: frame times interpolated per window of the trace (truth_at)
TRUTH_WINDOW_TIMES = 1 << 14


def truth_at(trace, times):
    """true_roll/pitch/yaw at emulated times (linear interpolation, the board's time origin), or
    None when the trace has no attitude truth.  Yaw is interpolated along the shorter way round
    between its two samples (so a wrap at 180 deg is no jump), then wrapped to [-180, 180); an
    empty (occluded) sample makes the times next to it empty too.  Then the memory of the truth
    columns goes back (traces.cache.release_rows: they may be hours long)."""
    import numpy as np

    from peripherals.board import TRACE_TIME_ORIGIN
    from traces.cache import release_rows
    from traces.format import ATTITUDE_COLUMNS
    if trace is None or not all(trace.has(c) for c in ATTITUDE_COLUMNS):
        return None
    t = np.asarray(times, dtype=np.float64)
    if TRACE_TIME_ORIGIN == "first-sample":
        t = t + float(trace.t[0])
    t = np.clip(t, trace.t[0], trace.t[-1])
    out = {c: np.empty(len(t)) for c in ATTITUDE_COLUMNS}
    n = len(trace.t)
    # a window of the trace at a time (the same numbers as over the whole trace: each time is
    # interpolated between the same two samples), its pages given back behind it, so an hours
    # long trace's truth is never all in memory
    cols = [trace.t, *(trace.columns[c] for c in ATTITUDE_COLUMNS)]
    for a in cols:                              # a pass from the first row: released behind it
        release_rows(a, 0, rewind=True)
    k0 = 0
    while k0 < len(t):
        k1 = min(len(t), k0 + TRUTH_WINDOW_TIMES)
        lo = max(int(np.searchsorted(trace.t, t[k0:k1].min(), side="right")) - 2, 0)
        for a in cols:
            release_rows(a, lo)
        hi = min(int(np.searchsorted(trace.t, t[k0:k1].max(), side="right")) + 2, n)
        tw = np.asarray(trace.t[lo:hi], dtype=np.float64)
        tk = t[k0:k1]
        for c in ATTITUDE_COLUMNS:
            col = np.asarray(trace.columns[c][lo:hi], dtype=np.float64)
            if c == "true_yaw":
                m = len(tw)
                i = np.clip(np.searchsorted(tw, tk, side="right") - 1, 0, max(m - 2, 0))
                j = np.minimum(i + 1, m - 1)
                x0, x1 = tw[i], tw[j]
                y0, y1 = col[i], col[j]
                span = x1 - x0
                frac = np.divide(tk - x0, span, out=np.zeros_like(tk), where=span > 0)
                d = (y1 - y0 + 180.0) % 360.0 - 180.0
                v = y0 + frac * d
                v = (v + 180.0) % 360.0 - 180.0
            else:
                v = np.interp(tk, tw, col)
            out[c][k0:k1] = v
        k0 = k1
    for a in cols:                              # and whoever reads on: from the first row
        release_rows(a, n, rewind=True)
    return out


def frame_truth(run: BoardRun):
    """truth_at the measurement time of every frame (measured_times), computed once per run."""
    if run._truth is None:
        frames = run.frames
        run._truth = (truth_at(run.trace, measured_times(run, frames)) if len(frames) else
                      None, )
    return run._truth[0]


def angle_error(est, true, wrap: bool):
    import numpy as np
    e = np.asarray(est, dtype=np.float64) - np.asarray(true, dtype=np.float64)
    if wrap:
        e = (e + 180.0) % 360.0 - 180.0
    return e


def _column(rows, name: str):
    """One attribute of every frame or tick as an array (DecodedStream.column, TickTable.column,
    or a list of Frame / Tick)."""
    import numpy as np
    if hasattr(rows, "column"):
        return rows.column(name)
    return np.asarray([getattr(r, name) for r in rows])


def measured_times(run: BoardRun, frames) -> list[float]:
    """When each frame's data was measured: the start of the tick the frame was built in (its
    counter times FRAME_DIVISOR indexes the ticks from the first timer interrupt).  Truth is
    compared at that time, not at the frame's stop bit, which comes about 40 ms later (38 bytes
    on the wire) and would count the line's delay as attitude error.  A frame whose tick the
    meter did not see (none in a normal run) falls back to its stop-bit time."""
    import numpy as np

    from firmware.frames import frame_ticks
    if not len(frames):
        return []
    clock = run.spec.clock_hz
    starts = np.asarray(_column(run.ticks, "start"), dtype=np.int64)
    idx = frame_ticks(frames)
    seen = idx < len(starts)
    stop = np.asarray(_column(frames, "t"), dtype=np.float64)
    out = np.where(seen, starts[np.minimum(idx, max(len(starts) - 1, 0))] / clock
                   if len(starts) else 0.0, stop)
    return out.tolist()


def yaw_reference_unknown(trace) -> bool:
    """Whether the trace's true_yaw may be off magnetic/true north by a constant: it has
    magnetometer columns (a recording's own frame, as BROAD's optical one) and its header does
    not say `yaw_reference: north` (the generator's traces say it; a trace without magnetometer
    columns gives the compass its heading from true_yaw, so north by construction)."""
    from traces.format import MAG_COLUMNS
    if trace is None:
        return False
    cols = getattr(trace, "columns", {})
    has_mag = all(c in cols for c in MAG_COLUMNS)
    return has_mag and getattr(trace, "meta", {}).get("yaw_reference", "").strip() != "north"


def circular_mean_deg(e) -> float:
    import numpy as np
    r = np.radians(np.asarray(e, dtype=np.float64))
    return float(np.degrees(np.arctan2(np.mean(np.sin(r)), np.mean(np.cos(r)))))


def rms_errors(run: BoardRun) -> dict | None:
    """RMS of estimate - truth (deg) for roll, pitch, yaw over the frames after calibration whose
    truth is known (recordings such as BROAD leave it empty where the markers were occluded).
    Yaw: without a compass the firmware starts at heading 0, so its error is taken against the
    change of the true heading since the first compared frame ("relative"); with a compass (the
    compass frames) the heading is absolute ("absolute"), after removing the one constant
    offset between the truth's frame and north where the trace does not reference its yaw to
    north ("offset removed", yaw_reference_unknown; out["yaw_offset"] is that offset)."""
    import numpy as np

    from firmware.frames import ST_CALIBRATING
    frames = run.frames
    if not len(frames):
        return None
    truth = frame_truth(run) if isinstance(run, BoardRun) else \
        truth_at(run.trace, measured_times(run, frames))
    if truth is None:
        return None
    status = np.asarray(_column(frames, "status"), dtype=np.int64)
    keep = ~((status & ST_CALIBRATING) != 0) if RMS_SKIPS_CALIBRATING else \
        np.ones(len(status), dtype=bool)
    known = keep.copy()
    for axis in ("roll", "pitch", "yaw"):
        known &= np.isfinite(np.asarray(truth[f"true_{axis}"], dtype=np.float64))
    out = {"frames": int(known.sum())}
    if not known.any():
        return None
    for axis in ("roll", "pitch", "yaw"):
        est = np.asarray(_column(frames, axis), dtype=np.float64)[known]
        tru = np.asarray(truth[f"true_{axis}"], dtype=np.float64)[known]
        e = angle_error(est, tru, wrap=axis == "yaw")
        if axis == "yaw":
            compass = np.isfinite(np.asarray(_column(frames, "compass"), dtype=np.float64))
            if not compass.any():
                out["yaw_mode"] = "relative"
                e = angle_error(e, np.full_like(e, e[0]), wrap=True)
            elif yaw_reference_unknown(run.trace):
                out["yaw_mode"] = "offset removed"
                out["yaw_offset"] = circular_mean_deg(e)
                e = angle_error(e, np.full_like(e, out["yaw_offset"]), wrap=True)
            else:
                out["yaw_mode"] = "absolute"
        out[axis] = float(np.sqrt(np.mean(e * e)))
    return out


def plot_series(run: BoardRun) -> dict:
    """What frontend.plot draws of a run, as plain arrays: each frame at the time its data was
    measured (as frames.csv and the RMS in the summary), its truth and error there, the ticks."""
    frames = run.frames
    t = measured_times(run, frames) if len(frames) else []
    truth = truth_at(run.trace, t) if len(frames) else None
    est = {axis: _column(frames, axis) if len(frames) else [] for axis in ("roll", "pitch", "yaw")}
    error = None if truth is None else {
        axis: angle_error(est[axis], truth[f"true_{axis}"], wrap=axis == "yaw")
        for axis in ("roll", "pitch", "yaw")}
    return {"t": t, "est": est, "truth": truth, "error": error,
            "tick_start": _column(run.ticks, "start"), "tick_cycles": _column(run.ticks, "cycles"),
            "clock_hz": run.report["clock_hz"], "budget_cycles": run.report["budget_cycles"]}


#: bytes placed at a time when serial_table merges the streams (bounds its temporary arrays)
MERGE_CHUNK = 1 << 20


def serial_table(result, inbound: bool = False):
    """Every byte the hosts decoded, in time order (ties by UART name, then as decoded: what
    sorted(..., key=(time, uart)) gives): (times, uarts, which, values) with `uarts` the stream
    names and `which` each byte's index into them.  inbound: also what the far ends sent to the
    board (RunResult.received); the streams are then (name, "out" | "in") pairs."""
    import numpy as np

    from peripherals.board import SerialStream
    table = dict(result.serial)
    if inbound:
        table = {(n, "out"): v for n, v in table.items()}
        table.update({(n, "in"): v for n, v in getattr(result, "received", {}).items()})
    uarts = list(table)
    streams = []
    for name in uarts:
        s = table[name]
        streams.append(s if isinstance(s, SerialStream) else SerialStream(
            name, [b.time_s for b in s], [b.value for b in s], [b.framing_error for b in s],
            [b.parity_error for b in s]))
    if not streams:
        return np.zeros(0), [], np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.uint8)
    # a stable sort by time of the streams in name order: ties by name, then as decoded
    by_name = sorted(range(len(uarts)), key=lambda k: uarts[k])
    ts = [np.asarray(streams[k].times, dtype=np.float64) for k in by_name]
    if not all(len(t) < 2 or not (t[1:] < t[:-1]).any() for t in ts):
        times = np.concatenate(ts)
        which = np.concatenate([np.full(len(streams[k]), k, dtype=np.int16) for k in by_name])
        values = np.concatenate([streams[k].values for k in by_name])
        order = np.argsort(times, kind="stable")
        return times[order], uarts, which[order], values[order]
    # each stream in time order already (decoded so): merged by positions instead, with no
    # sort and no index array of the whole (a 3-hour run's 12 M bytes: a few hundred MB less).
    # Byte e of the j-th stream lands after its own predecessors, the earlier-named streams'
    # bytes at or before its time and the later-named ones' before it.
    n = sum(map(len, ts))
    times = np.empty(n, dtype=np.float64)
    which = np.empty(n, dtype=np.int16)
    values = np.empty(n, dtype=np.uint8)
    for j, k in enumerate(by_name):
        for lo in range(0, len(ts[j]), MERGE_CHUNK):
            part = ts[j][lo:lo + MERGE_CHUNK]
            pos = np.arange(lo, lo + len(part), dtype=np.int64)
            for i, other in enumerate(ts):
                if i != j:
                    pos += np.searchsorted(other, part, side="right" if i < j else "left")
            times[pos] = part
            which[pos] = k
            values[pos] = streams[k].values[lo:lo + MERGE_CHUNK]
    return times, uarts, which, values


def _fmt_column(values) -> list[str]:
    """_fmt of each value, formatted once per distinct bit pattern (a frame field takes few
    values: a 3-hour run's 4.8 million numbers are about half a million patterns)."""
    import numpy as np
    v = np.ascontiguousarray(values, dtype=np.float64)
    bits, which = np.unique(v.view(np.int64), return_inverse=True)    # -0.0 apart from 0.0
    table = [_fmt(x) for x in bits.view(np.float64).tolist()]
    return list(map(table.__getitem__, which.tolist()))


#: frames.csv lines built at a time (a line is some twenty Python strings until it is joined:
#: our choice bounds them to a few MB)
FRAME_BLOCK_LINES = 1 << 13


def _write_atomic(path: Path, data) -> None:
    """The whole file (bytes, or an iterable of byte blocks) written beside `path` and renamed
    over it (never a half-written file; a symlink at `path` is replaced, not followed)."""
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        for block in ([data] if isinstance(data, bytes) else data):
            f.write(block)
    tmp.replace(path)


def _chain(first: bytes, rest):
    yield first
    yield from rest


def write_outputs(out: Path, run: BoardRun, summary_text: str) -> None:
    """Every result file (see the module docstring).  The long ones are built with numpy
    (frontend/textout.py), byte for byte what Python's formatting gives."""
    import numpy as np

    from firmware.frames import FIELD_NAMES

    from . import textout
    assert TIME_FORMAT == "{:.9f}", "textout.fixed9 writes TIME_FORMAT"
    result = run.result
    out.mkdir(parents=True, exist_ok=True)
    uart1 = result.serial.get(SERIAL_BIN_UART)
    _write_atomic(out / "serial.bin", uart1.data() if uart1 is not None else b"")
    times, uarts, which, values = serial_table(result, inbound=True)
    _write_atomic(out / "serial.csv", _chain(b"t,uart,dir,byte\n", textout.csv_blocks(
        [textout.fixed9(times), ",",
         textout.labels([f"{_uart_number(u)},{d}" for u, d in uarts], which), ",",
         textout.ints(values)])))
    leds = result.leds
    if hasattr(leds, "cycles"):                  # peripherals.board.LedChanges: its arrays
        t, cycles, vals = leds.times, leds.cycles, leds.values
    else:
        t = np.fromiter((c.time_s for c in leds), np.float64, len(leds))
        cycles = np.fromiter((c.cycle for c in leds), np.int64, len(leds))
        vals = np.fromiter((c.value for c in leds), np.int64, len(leds))
    _write_atomic(out / "leds.csv", _chain(b"t,cycle,value\n", textout.csv_blocks(
        [textout.fixed9(t), ",", textout.ints(cycles), ",", textout.ints(vals)])))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["cycle", "t", "pc", "device", "what"])
    w.writerows([v.cycle, TIME_FORMAT.format(v.time_s), f"0x{v.pc:06X}", v.device, v.what]
                for v in result.violations)
    _write_atomic(out / "violations.csv", buf.getvalue().encode("utf-8"))
    frames = run.frames
    truth = frame_truth(run) if len(frames) else None
    header = ["t", "t_measured", *FIELD_NAMES, "status", "compass"]
    with_truth = truth is not None or (not len(frames) and truth_at(run.trace, [0.0]) is not None)
    if with_truth:
        header += ["true_roll", "true_pitch", "true_yaw"]

    def frame_blocks():
        yield (",".join(header) + "\n").encode("utf-8")
        n = len(frames)
        full = {name: _column(frames, name) for name in ("t", *FIELD_NAMES, "status",
                                                          "compass")} if n else {}
        measured = np.asarray(measured_times(run, frames), dtype=np.float64) if n else None
        for lo in range(0, n, FRAME_BLOCK_LINES):
            hi = min(n, lo + FRAME_BLOCK_LINES)
            cols = [textout.fixed9_strings(full["t"][lo:hi]),
                    textout.fixed9_strings(measured[lo:hi]),
                    *(_fmt_column(full[name][lo:hi]) for name in FIELD_NAMES),
                    [str(v) for v in np.asarray(full["status"][lo:hi]).tolist()],
                    _fmt_column(full["compass"][lo:hi])]
            if truth is not None:
                cols += [_fmt_column(truth[c][lo:hi]) for c in ("true_roll", "true_pitch",
                                                                 "true_yaw")]
            yield "".join(",".join(r) + "\n" for r in zip(*cols)).encode("utf-8")
    _write_atomic(out / "frames.csv", frame_blocks())
    _write_atomic(out / "budget.json", (json.dumps(run.report, indent=2) + "\n").encode())
    _write_atomic(out / "summary.txt", (summary_text + "\n").encode("utf-8"))


def exceeded(report: dict, limit: float) -> bool:
    """The worst tick is over `limit` of the budget, or a tick overran into the next one."""
    return report["max_cycles"] > limit * report["budget_cycles"] or report["missed_ticks"] > 0


#: a run at least this many tick periods long must complete a tick (TINT0 to IDLE), else it
#: failed: the firmware is stuck or never started its loop (our choice: two, so the first
#: timer interrupt has surely come)
NO_TICK_AFTER_TICKS = 2


def failures(run: BoardRun, limit: float) -> list[str]:
    """Why the run failed (exit status 1), in the order the summary gives them; [] when clean."""
    r, rep = run.result, run.report
    out = []
    total = getattr(r, "violation_count", 0) or len(r.violations)
    if total:
        out.append(f"{total} violation{'s' if total > 1 else ''}")
    if r.halt:
        out.append(f"the CPU halted ({r.halt})")
    if not rep["ticks"] and r.seconds >= NO_TICK_AFTER_TICKS * rep["tick_seconds"]:
        out.append(f"no complete tick in {r.seconds:g} s")
    elif exceeded(rep, limit):
        out.append("over budget")
    return out


def compass_line(run: BoardRun) -> str | None:
    """What the frames say of the compass (status bits 13-15), and what its part of the firmware
    cost (the budget's routine totals: the parser pbyte with pfield and pval, the fusion cfuse,
    the receiver isr_rx2), or None without a compass."""
    import numpy as np

    from firmware.frames import ST_COMPASS_LOST, ST_COMPASS_REJECTED, ST_COMPASS_VALID
    fr = run.frames
    if not len(fr) or not np.isfinite(np.asarray(_column(fr, "compass"), float)).any():
        return None if not getattr(run.result, "received", {}) else \
            "compass: no word fused (frames without the compass heading)"
    st = np.asarray(_column(fr, "status"), dtype=np.int64)
    n = len(st)
    tot = run.report.get("routine_totals", {})
    ticks = max(run.report.get("ticks", 0), 1)
    parse = sum(tot.get(k, 0) for k in ("pbyte", "pfield", "pval"))
    return (f"compass: frames with a word fused {np.count_nonzero(st & ST_COMPASS_VALID)} of {n}, "
            f"with one refused {np.count_nonzero(st & ST_COMPASS_REJECTED)}, lost "
            f"{np.count_nonzero(st & ST_COMPASS_LOST)}; cycles per tick: receive "
            f"{tot.get('isr_rx2', 0) / ticks:.0f}, parse {parse / ticks:.0f}, fuse "
            f"{tot.get('cfuse', 0) / ticks:.0f}")


def summary(run: BoardRun, limit: float = DEFAULT_BUDGET_LIMIT) -> str:
    from .budget import budget_line
    r = run.result
    rep = run.report
    trace = getattr(run.trace, "path", None) or "(no trace)"
    lines = [f"ran {r.seconds:g} s of {trace} on board {run.spec.name} "
             f"(CLKIN {run.spec.clkin_hz / 1e6:g} MHz): {r.cycles:,} cycles, "
             f"{r.instructions:,} instructions" + (f", CPU halted ({r.halt})" if r.halt else "")]
    fr = rep["frames"]
    lines.append(f"frames: {fr['decoded']} decoded ({fr['per_second']:g} per s), "
                 f"{fr['checksum_errors']} checksum errors, {fr['skipped_bytes']} bytes skipped, "
                 f"{fr['missing_by_counter']} missing by counter")
    for uart, bs in r.serial.items():
        bad = (int((bs.framing_errors | bs.parity_errors).sum()) if hasattr(bs, "framing_errors")
               else sum(1 for b in bs if b.framing_error or b.parity_error))
        u = rep["uarts"].get(uart, {})
        lines.append(f"{uart}: {len(bs)} bytes at the host, line {100 * u.get('utilisation', 0):.1f}"
                     f" % busy" + (f", {bad} with framing/parity errors" if bad else "") +
                     (f"; {len(r.received[uart])} bytes from the far end"
                      if uart in getattr(r, "received", {}) else ""))
    line = compass_line(run)
    if line:
        lines.append(line)
    rms = rms_errors(run)
    if rms is not None:
        lines.append(f"RMS error vs truth over {rms['frames']} frames: roll {rms['roll']:.3f}, "
                     f"pitch {rms['pitch']:.3f}, yaw {rms['yaw']:.3f} deg (yaw "
                     f"{rms['yaw_mode']}" + (f" {rms['yaw_offset']:+.2f} deg"
                                             if "yaw_offset" in rms else "") + ")")
    else:
        lines.append("RMS error vs truth: the trace has no attitude truth" if run.frames
                     else "RMS error vs truth: no frames")
    for w in rep.get("warnings", ()):
        lines.append(f"warning: {w}")
    lines.append("budget: " + budget_line(rep))
    lat = rep["interrupt_latency"]
    if lat["count"]:
        lines.append(f"TINT0 latency {lat['min_cycles']}..{lat['max_cycles']} cycles "
                     f"(max {lat['max_us']} us)")
    if rep["ticks"] and exceeded(rep, limit):
        lines.append(f"BUDGET EXCEEDED: worst tick {rep['max_cycles']:,} cycles > {limit:g} x "
                     f"{rep['budget_cycles']:,}")
    lines.append(f"leds: {len(r.leds)} changes")
    total = getattr(r, "violation_count", 0) or len(r.violations)
    lines.append(f"violations: {total}")
    for v in r.violations[:10]:
        lines.append(f"  {v}")
    if len(r.violations) > 10:
        lines.append(f"  ... {len(r.violations) - 10} more in violations.csv")
    dropped = getattr(r, "violations_dropped", None) or {}
    if dropped:
        lines.append(f"  {sum(dropped.values())} not kept (over --max-violations "
                     f"{len(r.violations)}), by kind:")
        for kind, n in sorted(dropped.items(), key=lambda kv: (-kv[1], kv[0]))[:10]:
            lines.append(f"    {n} x {kind}")
    state = getattr(r, "cpu_state", None)
    if state:
        regs = " ".join(f"{k.upper()}={v:08X}" if k != "pc" else f"PC={v:06X}"
                        for k, v in state.items())
        lines.append(f"CPU at the halt: {regs}")
    bad = failures(run, limit)
    lines.append("FAILED: " + "; ".join(bad) if bad else "result: clean")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# command line
# ---------------------------------------------------------------------------------------------
def main(argv: list[str]) -> int:
    from emulator.image import ImageError
    from peripherals.board import BoardError
    from peripherals.serialline import SerialFeedError, read_feed_file

    from .outdir import OutputError, OutputFolder
    from .plot import PlotError
    t_start = time.monotonic()
    args = parse_command_line(_parser(), argv, "run")
    if args is None:
        return 2
    folder = None
    try:
        seconds = _number(args.seconds, "--seconds") if args.seconds is not None else None
        clock = _number(args.clock, "--clock", positive=True) if args.clock is not None else None
        limit = _number(args.budget_limit, "--budget-limit", positive=True)
        keep = _count(args.max_violations, "--max-violations")
        stop_after = _count(args.stop_after_violations, "--stop-after-violations", 1)
        if args.plot:
            from .plot import require_matplotlib
            require_matplotlib()
        spec = board_spec(args.board, clock)
        image = load_program(args, spec)
        trace = args.trace
        if trace is None:
            import traces
            trace = traces.DEFAULT_TRACE
        feeds = []
        for item in args.feed:
            uart, sep, path = item.partition("=")
            if not sep or not path:
                raise BoardRunError(f"--feed: expected UART=FILE, got {item!r}")
            feeds.append((uart, read_feed_file(path), path))
        core = choose_core(args.core)
        compass = None if args.compass is None else args.compass == "on"
        if args.signals is not None and args.vcd is None:
            raise BoardRunError("--signals: only with --vcd FILE")
        if args.bench:
            return _bench(args.bench, spec, image, trace, seconds, feeds, not args.no_timing, core,
                          compass)
        folder = OutputFolder(Path(args.out))             # checked and locked before the run
        progress = Progress(seconds if seconds is not None else 0.0)
        try:
            run = run_board(spec, image, trace, seconds, feeds, progress, not args.no_timing,
                            core, max_violations=keep, stop_after_violations=stop_after,
                            compass=compass,
                            vcd=None if args.vcd is None else (args.vcd, args.signals))
        finally:
            progress.close()
        text = summary(run, limit)
        try:
            write_outputs(folder.staging, run, text)
            if args.plot:
                from .plot import plot_run
                plot_run(plot_series(run), folder.staging)
            folder.commit()
        except OSError as e:
            raise BoardRunError(f"--out {args.out}: {e.strerror or e}") from None
    except (BoardRunError, BoardError, ImageError, SerialFeedError, PlotError, CoreError,
            OutputError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted (the output folder is as it was)", file=sys.stderr)
        return 130
    finally:
        if folder is not None:
            folder.close()
    print(text)
    if args.wall:
        import resource
        peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024   # Linux: KB
        print(f"end to end: {time.monotonic() - t_start:.1f} s wall for {run.result.seconds:g} "
              f"emulated s ({core} core), peak memory {peak_mb:.0f} MB", file=sys.stderr)
    return 1 if failures(run, limit) else 0


def _bench(runs_text: str, spec, image, trace, seconds, feeds, timing=True, core=None,
           compass=None) -> int:
    """--bench RUNS: the median real-time factor (emulated seconds per wall second)."""
    runs = _count(runs_text, "--bench", 1)
    from emulator.core import announce
    announce()
    factors = []
    for _ in range(runs):
        run = run_board(spec, image, trace, seconds, feeds, timing=timing, core=core,
                        compass=compass)
        factors.append(run.result.seconds / run.wall_s if run.wall_s > 0 else float("inf"))
    import resource
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024   # Linux: KB
    from emulator.bench import host_reference_ms
    ref_ms = host_reference_ms()            # after the runs, the host's speed level then
    # (the slowest and fastest run: how far this host's noise moved the figure)
    spread = f", {min(factors):.2f}-{max(factors):.2f}x" if runs > 1 else ""
    print(f"firmware on {getattr(run.trace, 'path', None) or 'no trace'} ({core} core"
          f"{'' if timing else ', no timing model'}"
          f"{', compass on' if run.result.received else ''}): "
          f"{statistics.median(factors):.2f}x real time "
          f"(median of {runs} runs{spread} of {run.result.seconds:g} emulated s; peak memory "
          f"{peak_mb:.0f} MB; host reference {ref_ms:.0f} ms, as emulator bench's)")
    return 0
