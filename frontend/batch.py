"""`python -m emulator batch`: many board runs at once, on every core or on a Dask cluster, with
one report.

    python -m emulator batch SPEC.toml [--out DIR] [--jobs N | --scheduler ADDRESS]
    python -m emulator batch --trace GLOB... [--board FILE...] [--image FILE... | --firmware SRC...]
                             [--define K=V[,K=V]...]... [--generate PROFILE:SEEDS:SECONDS]
                             [--seconds S] [--golden] [--keep-outputs] [--plot]

SPEC (TOML), every key optional, the command line adds to it:

    traces   = ["traces/standard/*.csv.gz"]       # files or globs (a glob that matches nothing
                                                  # is an error)
    boards   = ["peripherals/boards/imu1996.toml"]  # default: the paper's board
    images   = ["firmware/build/imu.out"]         # or firmware = ["my.asm"]; default: the
    firmware = []                                 #   project's firmware
    defines  = ["GAIN=3", "GAIN=4,SHIFT=2"]       # firmware variants (one assembly each)
    generate = {profile = "robot", seeds = "1..1000", seconds = 60}
    seconds  = 60                                 # per run (default: the whole trace)
    budget_limit = 1.0
    golden   = false                              # compare standard traces with their goldens
    timing   = true
    core     = "c"
    compass  = ["on", "off"]                      # each run with the compass and without
                                                  # (default: as the board file says)

The runs are the cross product of traces (files, then generated ones: one per seed, the sensor
error terms drawn per seed exactly as `traces generate PROFILE --seed N` draws them, kept in
memory), boards, programs, define variants and compass settings.  Each run is keyed by a hash
of its inputs (the trace's content or its generator settings, the board file's bytes, the image's words, the
seconds and settings), so a batch started again with the same --out skips what runs.csv holds.

Written into --out (default DEFAULT_OUT):
  runs.csv    one row per run (RUN_COLUMNS), appended as runs finish (the resume journal) and
              rewritten in run order at the end
  summary.txt worst tick over all runs and the run that produced it, percentiles of the worst
              tick and of the RMS errors, the failed runs
  junit.xml   one test case per run: failed on a violation, a halt, an over-budget tick, no tick,
              a golden difference, or a lost worker
  plots       with --plot: histograms of the worst tick and the RMS errors (matplotlib)
  runs/KEY/   the run's own output files, with --keep-outputs (and a generated run's trace,
              KEPT_TRACE: otherwise generated traces live only in the worker's memory)
Exit status: 0 every run clean, 1 a run failed (the first few are listed), 2 a bad SPEC or
option (before anything runs), 130 Ctrl-C (runs.csv keeps what finished).

Parallel: --jobs N worker processes (default: every core); --scheduler ADDRESS sends the same
tasks to a running Dask distributed scheduler (the `dask` extra).  A worker that dies loses only
its current runs; each is tried once more, then reported as failed.  A run's results depend only
on its inputs, never on the worker or the order.
"""
from __future__ import annotations

import argparse
import csv
import dataclasses
import gc
import glob
import hashlib
import io
import json
import math
import os
import sys
import time
import tomllib
from pathlib import Path

from . import pool
from .pool import TRIES

DEFAULT_OUT = "batch-out"
#: the columns of runs.csv, in order
RUN_COLUMNS = ("key", "index", "trace", "seed", "board", "program", "defines", "compass",
               "seconds",
               "worst_cycles", "median_cycles", "p99_cycles", "budget_cycles", "headroom",
               "missed_ticks", "violations", "rms_roll", "rms_pitch", "rms_yaw", "frames",
               "golden", "failed", "reason", "wall_s", "outputs")
SPEC_KEYS = {"traces", "boards", "images", "firmware", "defines", "generate", "seconds",
             "budget_limit", "golden", "timing", "core", "compass"}
COMPASS_VALUES = ("on", "off")
GENERATE_KEYS = {"profile", "seeds", "seconds"}
#: the lock file in --out (held while a batch writes there)
LOCK_FILE = ".batch.lock"
#: with --keep-outputs, a generated run's trace is written here in its folder
KEPT_TRACE = "trace.csv.gz"
#: failed runs listed on the terminal and in summary.txt
SHOW_FAILED = 10
#: a hash of this many hex digits keys a run (64 bits: no collision in any batch we can run)
KEY_DIGITS = 16


class BatchError(Exception):
    """A bad SPEC or option (the message names the key, file or option)."""


# ---------------------------------------------------------------------------------------------
# the SPEC
# ---------------------------------------------------------------------------------------------
@dataclasses.dataclass
class Spec:
    traces: list = dataclasses.field(default_factory=list)
    boards: list = dataclasses.field(default_factory=list)
    images: list = dataclasses.field(default_factory=list)
    firmware: list = dataclasses.field(default_factory=list)
    defines: list = dataclasses.field(default_factory=list)
    generate: dict | None = None
    seconds: float | None = None
    budget_limit: float = 1.0
    golden: bool = False
    timing: bool = True
    core: str | None = None
    compass: list = dataclasses.field(default_factory=list)
    where: str = "the command line"


def _list_of_str(v, key, where):
    if isinstance(v, str):
        return [v]
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        raise BatchError(f"{where}: '{key}' must be a string or a list of strings")
    return list(v)


def read_spec(path: str) -> Spec:
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BatchError(f"{p}: no such SPEC file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise BatchError(f"{p}: cannot read: {e}") from None
    except tomllib.TOMLDecodeError as e:
        raise BatchError(f"{p}: not TOML: {e}") from None
    unknown = sorted(set(data) - SPEC_KEYS)
    if unknown:
        raise BatchError(f"{p}: unknown key{'s' if len(unknown) > 1 else ''} "
                         f"{', '.join(map(repr, unknown))} (known: {', '.join(sorted(SPEC_KEYS))})")
    s = Spec(where=str(p))
    for key in ("traces", "boards", "images", "firmware", "defines", "compass"):
        if key in data:
            setattr(s, key, _list_of_str(data[key], key, p))
    _check_compass(s.compass, p)
    if "generate" in data:
        g = data["generate"]
        if not isinstance(g, dict):
            raise BatchError(f"{p}: 'generate' must be a table {{profile, seeds, seconds}}")
        bad = sorted(set(g) - GENERATE_KEYS)
        if bad:
            raise BatchError(f"{p}: generate: unknown key {bad[0]!r} (known: profile, seeds, "
                             f"seconds)")
        s.generate = dict(g)
    for key, kind in (("seconds", (int, float)), ("budget_limit", (int, float)),
                      ("golden", bool), ("timing", bool), ("core", str)):
        if key in data:
            v = data[key]
            if not isinstance(v, kind) or (kind != bool and isinstance(v, bool)):
                raise BatchError(f"{p}: '{key}' has the wrong type ({type(v).__name__})")
            setattr(s, key, float(v) if kind == (int, float) else v)
    return s


def _check_compass(values, where) -> None:
    bad = [v for v in values if v not in COMPASS_VALUES]
    if bad:
        raise BatchError(f"{where}: compass {bad[0]!r}: must be 'on' or 'off'")


def _seeds(text, where) -> list[int]:
    """"1..1000", "7", "1,5,9" or a list of integers."""
    if isinstance(text, int) and not isinstance(text, bool):
        return [text]
    if isinstance(text, list) and all(isinstance(x, int) for x in text):
        return list(text)
    out = []
    try:
        for part in str(text).split(","):
            a, sep, b = part.strip().partition("..")
            lo, hi = int(a), int(b) if sep else int(a)
            if hi < lo or hi - lo > 10_000_000:
                raise ValueError
            out.extend(range(lo, hi + 1))
    except ValueError:
        raise BatchError(f"{where}: generate.seeds: {text!r} is not 'A..B', 'N' or 'A,B,...' "
                         f"(A <= B)") from None
    return out


def _defines(text: str, where: str) -> dict[str, int]:
    out = {}
    for item in text.split(","):
        name, sep, value = item.strip().partition("=")
        if not sep or not name:
            raise BatchError(f"{where}: define {text!r}: expected NAME=VALUE[,NAME=VALUE]")
        try:
            out[name] = int(value, 0)
        except ValueError:
            raise BatchError(f"{where}: define {text!r}: {value!r} is not an integer") from None
    return out


def _file_hash(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def plan(spec: Spec, golden_dir: Path | None = None) -> list[dict]:
    """The runs of `spec`, each a task dict (picklable; run_task's input), in a fixed order.
    Everything that can be wrong with the inputs is found here, before any run."""
    from emulator.image import ImageError
    from emulator.imagefile import load_image
    from peripherals.boardspec import DEFAULT_BOARD, BoardSpecError, load_board
    from traces import STANDARD
    from traces.format import TraceError, read_trace

    from .board_run import BoardRunError, assemble_firmware, default_image_path
    from .golden import GOLDEN_DIR, golden_path, image_id
    where = spec.where
    # traces
    trace_items = []
    for pattern in spec.traces:
        paths = sorted(glob.glob(pattern)) if any(c in pattern for c in "*?[") else [pattern]
        if not paths:
            raise BatchError(f"{where}: traces: {pattern!r} matches no file")
        for path in paths:
            try:
                tr = read_trace(path, columns=())
            except TraceError as e:
                raise BatchError(str(e)) from None
            ident = tr.digest or _file_hash(Path(path))
            standard = next((n for n, p in STANDARD.items() if Path(p).resolve() ==
                             Path(path).resolve()), None)
            trace_items.append({"trace": path, "generate": None, "trace_id": ident,
                                "standard": standard, "duration": tr.duration})
    if spec.generate is not None:
        from traces.profiles import PROFILES
        g = spec.generate
        profile = g.get("profile")
        if profile not in PROFILES:
            raise BatchError(f"{where}: generate.profile: {profile!r} is not a profile (choose "
                             f"from {', '.join(PROFILES)})")
        seconds = g.get("seconds")
        if seconds is not None and (isinstance(seconds, bool) or not isinstance(
                seconds, (int, float)) or not 0 < seconds <= 86400):
            raise BatchError(f"{where}: generate.seconds must be a number of seconds in "
                             f"(0, 86400], not {seconds!r}")
        from traces.format import TraceError as _TraceError
        from traces.generate import Generation
        for seed in _seeds(g.get("seeds", 0), where):
            gen = {"profile": profile, "seed": seed, "seconds": seconds}
            try:                                   # the generator's own checks, before any run
                Generation(profile, seed, seconds)
            except _TraceError as e:
                raise BatchError(f"{where}: generate: seed {seed}: {e}") from None
            trace_items.append({"trace": None, "generate": gen,
                                "trace_id": json.dumps(gen, sort_keys=True), "standard": None,
                                "duration": None})
    if not trace_items:
        raise BatchError(f"{where}: no traces (give traces = [...] / --trace, or generate)")
    # boards
    boards = []
    for b in spec.boards or [str(DEFAULT_BOARD)]:
        try:
            bs = load_board(b)
        except BoardSpecError as e:
            raise BatchError(str(e)) from None
        boards.append((b, bs, _file_hash(Path(b))))
    # programs: (label, Image) per board
    if spec.images and spec.firmware:
        raise BatchError(f"{where}: give images or firmware, not both")
    if spec.defines and not spec.firmware:
        raise BatchError(f"{where}: defines apply to firmware sources only")
    variants = [_defines(d, where) for d in spec.defines] or [{}]
    programs = {}                                  # board path -> [(label, defines, Image)]
    for bpath, bs, _ in boards:
        progs = []
        try:
            if spec.firmware:
                for src in spec.firmware:
                    for dv in variants:
                        progs.append((src, dv, assemble_firmware(src, bs, dv)))
            else:
                for img in spec.images or [str(default_image_path(bpath))]:
                    progs.append((img, {}, load_image(img)))
        except (BoardRunError, ImageError) as e:
            raise BatchError(str(e)) from None
        programs[bpath] = progs
    if spec.seconds is not None and not (math.isfinite(spec.seconds) and spec.seconds > 0):
        raise BatchError(f"{where}: seconds must be a number > 0, not {spec.seconds!r}")
    gdir = Path(golden_dir) if golden_dir else GOLDEN_DIR
    tasks = []
    for tr in trace_items:
        if spec.seconds is not None and tr["duration"] is not None and \
                spec.seconds > tr["duration"] + 1e-9:
            raise BatchError(f"{where}: seconds {spec.seconds:g}: {tr['trace']} holds only "
                             f"{tr['duration']:g} s")
        for bpath, bs, bhash, compass in [(*b, c) for b in boards
                                          for c in (spec.compass or [None])]:
            for label, dv, image in programs[bpath]:
                golden = None
                if spec.golden and tr["standard"] is not None and compass != "off":
                    golden = str(golden_path(gdir, tr["standard"]))
                ident = {"trace": tr["trace_id"], "board": bhash, "image": image_id(image),
                         "seconds": spec.seconds, "limit": spec.budget_limit,
                         "timing": spec.timing, "golden": golden is not None}
                if compass is not None:
                    ident["compass"] = compass
                key = hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()
                tasks.append({"key": key[:KEY_DIGITS], "index": len(tasks), "trace": tr["trace"],
                              "generate": tr["generate"], "board": bpath, "program": label,
                              "defines": dv, "image": image, "seconds": spec.seconds,
                              "limit": spec.budget_limit, "timing": spec.timing,
                              "core": spec.core, "golden": golden, "compass": compass,
                              "golden_name": tr["standard"], "keep": None})
    keys = [t["key"] for t in tasks]
    if len(set(keys)) != len(keys):
        raise BatchError(f"{where}: the same run is listed twice (same trace, board, program and "
                         f"settings)")
    return tasks


# ---------------------------------------------------------------------------------------------
# one run (in a worker)
# ---------------------------------------------------------------------------------------------
def run_task(task: dict) -> dict:
    """Run one task (plan's dict) and return its runs.csv row (a dict of RUN_COLUMNS).  The
    board's machine is freed before the next task (its callbacks make a cycle the collector
    would reach only now and then, holding megabytes each time)."""
    try:
        return _run_task(task)
    finally:
        gc.collect()


def _run_task(task: dict) -> dict:
    from .board_run import (BoardRunError, board_spec, failures, rms_errors, summary,
                            write_outputs)
    t_wall = time.monotonic()
    row = {c: "" for c in RUN_COLUMNS}
    gen = task["generate"]
    row.update(key=task["key"], index=task["index"], board=task["board"],
               program=task["program"],
               defines=",".join(f"{k}={v}" for k, v in sorted(task["defines"].items())),
               compass=task.get("compass") or "",
               trace=task["trace"] or f"generated {gen['profile']}",
               seed="" if gen is None else gen["seed"])
    try:
        spec = board_spec(task["board"], None)
        if gen is not None:
            from traces.generate import generate_trace
            trace = generate_trace(gen["profile"], gen["seed"], gen["seconds"])
        else:
            trace = task["trace"]
        run = _run_board(spec, task, trace)
    except (BoardRunError, OSError) as e:
        row.update(failed=1, reason=f"error: {e}", wall_s=f"{time.monotonic() - t_wall:.3f}")
        return row
    rep = run.report
    bad = failures(run, task["limit"])
    rms = rms_errors(run)
    row.update(seconds=repr(run.result.seconds), worst_cycles=rep["max_cycles"],
               median_cycles=rep["median_cycles"], p99_cycles=rep["p99_cycles"],
               budget_cycles=rep["budget_cycles"], headroom=f"{rep['headroom']:.6f}",
               missed_ticks=rep["missed_ticks"],
               violations=run.result.violation_count or len(run.result.violations),
               frames=len(run.frames))
    if rms is not None:
        row.update(rms_roll=f"{rms['roll']:.6f}", rms_pitch=f"{rms['pitch']:.6f}",
                   rms_yaw=f"{rms['yaw']:.6f}")
    if task["golden"]:
        verdict = _golden_verdict(task, run)
        row["golden"] = "ok" if verdict is None else "differs"
        if verdict is not None:
            bad.append(f"golden: {verdict.splitlines()[0]}")
    if task["keep"]:
        out = Path(task["keep"])
        write_outputs(out, run, summary(run, task["limit"]))
        if gen is not None:                  # the drawn trace too, as `traces generate` writes it
            from traces.generate import generate
            generate(gen["profile"], out / KEPT_TRACE, gen["seed"], gen["seconds"])
        row["outputs"] = str(out)
    row.update(failed=int(bool(bad)), reason="; ".join(bad))
    row["wall_s"] = f"{time.monotonic() - t_wall:.3f}"
    return row


def _run_board(spec, task, trace):
    from .board_run import run_board
    c = task.get("compass")
    return run_board(spec, task["image"], trace, task["seconds"], timing=task["timing"],
                     core=task["core"], compass=None if c is None else c == "on")


def _golden_verdict(task, run) -> str | None:
    """None when the run equals its golden file (its prefix for a shorter run), else the first
    difference; a missing or damaged file is a difference that says so."""
    from . import golden
    try:
        want = golden.read(Path(task["golden"]))
    except golden.GoldenError as e:
        return str(e)
    got = golden.from_run(run, task["golden_name"], run.result.seconds)
    if run.result.seconds < want.seconds:
        want, got = golden.prefix(want, run.result.seconds), golden.prefix(got, run.result.seconds)
    return golden.first_difference(want, got)


# ---------------------------------------------------------------------------------------------
# running many
# ---------------------------------------------------------------------------------------------
def _dask_run(tasks, address, on_row):
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise BatchError("--scheduler needs Dask distributed: pip install .[dask]") from None
    try:
        client = Client(address, timeout="10s")
    except (OSError, TimeoutError) as e:
        raise BatchError(f"--scheduler {address}: cannot connect: {e}") from None
    try:
        futures = {client.submit(run_task, t, key=f"c31-run-{t['key']}", retries=TRIES - 1,
                                 pure=False): t for t in tasks}
        for f in as_completed(futures):
            t = futures[f]
            try:
                row = f.result()
            except Exception as e:             # the worker died on every try, or a bug
                row = _failed_row(t, f"error: {type(e).__name__}: {e}")
            on_row(row)
    finally:
        client.close()


def _failed_row(t, reason):
    row = {c: "" for c in RUN_COLUMNS}
    gen = t["generate"]
    row.update(key=t["key"], index=t["index"], board=t["board"], program=t["program"],
               compass=t.get("compass") or "", trace=t["trace"] or f"generated {gen['profile']}",
               seed="" if gen is None else gen["seed"], failed=1, reason=reason)
    return row


class _Journal:
    """runs.csv as the run goes: one row appended (and flushed to disk) per finished run."""

    def __init__(self, path: Path):
        self.path = path
        self.rows: dict[str, dict] = {}
        if path.is_file():
            with open(path, newline="", encoding="utf-8") as f:
                r = csv.DictReader(f)
                if r.fieldnames != list(RUN_COLUMNS):
                    raise BatchError(f"{path}: not this batch's runs.csv (columns differ): "
                                     f"give another --out")
                for row in r:
                    if row.get("reason", "").startswith("worker died") or \
                            row.get("reason", "").startswith("error: "):
                        continue                   # runs that did not finish run again
                    self.rows[row["key"]] = row
        self._rewrite()
        self.f = open(path, "a", newline="", encoding="utf-8")
        self.w = csv.DictWriter(self.f, RUN_COLUMNS, lineterminator="\n")

    def _rewrite(self, order=None):
        rows = list(self.rows.values())
        if order is not None:
            rows.sort(key=lambda r: order.get(r["key"], 1 << 60))
        buf = io.StringIO()
        w = csv.DictWriter(buf, RUN_COLUMNS, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
        tmp = self.path.with_name(f".{self.path.name}.tmp")
        tmp.write_text(buf.getvalue(), encoding="utf-8")
        tmp.replace(self.path)

    def add(self, row: dict) -> None:
        self.rows[row["key"]] = {k: str(row[k]) for k in RUN_COLUMNS}
        self.w.writerow(self.rows[row["key"]])
        self.f.flush()
        os.fsync(self.f.fileno())

    def close(self, order=None) -> None:
        self.f.close()
        self._rewrite(order)


class _Progress:
    def __init__(self, total: int, stream=None):
        self.stream = stream or sys.stderr
        self.on = self.stream.isatty()
        self.total = total
        self.done = self.failed = 0
        self.t0 = time.monotonic()

    def __call__(self, failed: bool) -> None:
        self.done += 1
        self.failed += failed
        if not self.on:
            return
        el = time.monotonic() - self.t0
        left = el / self.done * (self.total - self.done)
        self.stream.write(f"\r{self.done}/{self.total} runs, {self.failed} failed, about "
                          f"{left:.0f} s left ")
        self.stream.flush()

    def close(self):
        if self.on:
            self.stream.write("\n")


# ---------------------------------------------------------------------------------------------
# the report
# ---------------------------------------------------------------------------------------------
def _percentiles(values, ps=(5, 50, 95, 100)):
    import numpy as np
    v = np.asarray(values, dtype=np.float64)
    return {p: float(np.percentile(v, p, method="inverted_cdf")) for p in ps} if len(v) else {}


def summary_text(rows: list[dict]) -> str:
    def num(r, k):
        return float(r[k]) if r.get(k, "") not in ("", None) else None
    n = len(rows)
    failed = [r for r in rows if str(r["failed"]) == "1"]
    lines = [f"{n} runs, {len(failed)} failed"]
    ticks = [(num(r, "worst_cycles"), r) for r in rows if num(r, "worst_cycles") is not None]
    if ticks:
        w, r = max(ticks, key=lambda x: (x[0], -int(x[1]["index"])))
        b = num(r, "budget_cycles")
        lines.append(f"worst tick: {int(w):,} of {int(b):,} cycles ({100 * w / b:.1f} %) in run "
                     f"{r['key']} ({r['trace']}" + (f" seed {r['seed']}" if r["seed"] else "") +
                     f", {r['board']}, {r['program']}" +
                     (f" {r['defines']}" if r["defines"] else "") + ")")
        pc = _percentiles([t for t, _ in ticks])
        lines.append("worst tick per run (cycles): " + ", ".join(
            f"p{p} {v:,.0f}" for p, v in pc.items()))
    for axis in ("roll", "pitch", "yaw"):
        vals = [num(r, f"rms_{axis}") for r in rows if num(r, f"rms_{axis}") is not None]
        if vals:
            pc = _percentiles(vals)
            lines.append(f"RMS {axis} (deg) over {len(vals)} runs: " + ", ".join(
                f"p{p} {v:.3f}" for p, v in pc.items()))
    if failed:
        lines.append("failed runs:")
        for r in failed[:SHOW_FAILED]:
            lines.append(f"  {r['key']} {r['trace']}" + (f" seed {r['seed']}" if r["seed"] else "")
                         + f": {r['reason']}")
        if len(failed) > SHOW_FAILED:
            lines.append(f"  ... {len(failed) - SHOW_FAILED} more in runs.csv")
    return "\n".join(lines)


def junit_xml(rows: list[dict]) -> str:
    from xml.sax.saxutils import quoteattr
    failed = sum(1 for r in rows if str(r["failed"]) == "1")
    total = sum(float(r["wall_s"] or 0) for r in rows)
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           f'<testsuite name="c31-imu batch" tests="{len(rows)}" failures="{failed}" errors="0" '
           f'time="{total:.3f}">']
    for r in rows:
        name = f"{r['key']} {r['trace']}" + (f" seed {r['seed']}" if r["seed"] else "")
        case = (f'  <testcase classname={quoteattr(r["board"] + " " + r["program"])} '
                f'name={quoteattr(name)} time="{float(r["wall_s"] or 0):.3f}"')
        if str(r["failed"]) == "1":
            out.append(case + ">")
            out.append(f"    <failure message={quoteattr(r['reason'])}/>")
            out.append("  </testcase>")
        else:
            out.append(case + "/>")
    out.append("</testsuite>")
    return "\n".join(out) + "\n"


def _plots(rows, out: Path) -> None:
    from .plot import require_matplotlib
    plt = require_matplotlib()
    vals = [float(r["worst_cycles"]) for r in rows if r["worst_cycles"] != ""]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    axes[0].hist(vals, bins=40)
    axes[0].set_xlabel("worst tick per run (cycles)")
    axes[0].set_ylabel("runs")
    for axis in ("roll", "pitch", "yaw"):
        v = [float(r[f"rms_{axis}"]) for r in rows if r[f"rms_{axis}"] != ""]
        if v:
            axes[1].hist(v, bins=40, alpha=0.6, label=axis)
    axes[1].set_xlabel("RMS error (deg)")
    axes[1].legend()
    fig.tight_layout()
    fig.savefig(out / "histograms.png", metadata={"Software": "c31-imu frontend.batch"})
    plt.close(fig)


# ---------------------------------------------------------------------------------------------
# command line
# ---------------------------------------------------------------------------------------------
def _parser():
    from .board_run import _Parser
    from emulator.core import add_option
    p = _Parser(prog="python -m emulator batch", description="Many board runs, one report.")
    p.add_argument("spec", nargs="?", metavar="SPEC.toml")
    p.add_argument("--trace", action="append", default=[], metavar="GLOB")
    p.add_argument("--board", action="append", default=[], metavar="FILE")
    p.add_argument("--image", action="append", default=[], metavar="FILE")
    p.add_argument("--firmware", action="append", default=[], metavar="SRC")
    p.add_argument("--define", action="append", default=[], metavar="K=V[,K=V]")
    p.add_argument("--generate", metavar="PROFILE:SEEDS[:SECONDS]")
    p.add_argument("--seconds", metavar="S")
    p.add_argument("--budget-limit", metavar="FRACTION")
    p.add_argument("--golden", action="store_true", help="compare with the golden files")
    p.add_argument("--golden-dir", metavar="DIR")
    p.add_argument("--no-timing", action="store_true")
    p.add_argument("--compass", action="append", default=[], choices=COMPASS_VALUES,
                   help="run with (on) or without (off) the compass; twice: both")
    p.add_argument("--out", default=DEFAULT_OUT)
    p.add_argument("--jobs", metavar="N", help="worker processes (default: every core)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a Dask distributed scheduler")
    p.add_argument("--keep-outputs", action="store_true", help="each run's files in runs/KEY/")
    p.add_argument("--plot", action="store_true")
    add_option(p)
    return p


def spec_from_args(args) -> Spec:
    from .board_run import _number
    spec = read_spec(args.spec) if args.spec else Spec()
    spec.traces += args.trace
    spec.boards += args.board
    spec.images += args.image
    spec.firmware += args.firmware
    spec.defines += args.define
    spec.compass += args.compass
    if args.generate:
        parts = args.generate.split(":")
        if len(parts) not in (2, 3):
            raise BatchError(f"--generate: expected PROFILE:SEEDS[:SECONDS], got "
                             f"{args.generate!r}")
        g = {"profile": parts[0], "seeds": parts[1]}
        if len(parts) == 3:
            g["seconds"] = _number(parts[2], "--generate SECONDS", positive=True)
        spec.generate = g
    if args.seconds is not None:
        spec.seconds = _number(args.seconds, "--seconds", positive=True)
    if args.budget_limit is not None:
        spec.budget_limit = _number(args.budget_limit, "--budget-limit", positive=True)
    if args.golden:
        spec.golden = True
    if args.no_timing:
        spec.timing = False
    if args.core:
        spec.core = args.core
    return spec


def run_batch(tasks, out: Path, jobs: int | None = None, scheduler: str | None = None,
              keep_outputs: bool = False, plot: bool = False, progress_stream=None) -> list[dict]:
    """Run the tasks not yet in out/runs.csv, write the report, return every row (run order).
    A second batch into the same folder at the same time is refused (a lock file in it)."""
    from .outdir import OutputError, lock
    out.mkdir(parents=True, exist_ok=True)
    try:
        fd = lock(out / LOCK_FILE, f"--out {out}")
    except OutputError as e:
        raise BatchError(str(e)) from None
    try:
        return _run_locked(tasks, out, jobs, scheduler, keep_outputs, plot, progress_stream)
    finally:
        os.close(fd)


def _run_locked(tasks, out, jobs, scheduler, keep_outputs, plot, progress_stream):
    journal = _Journal(out / "runs.csv")
    order = {t["key"]: t["index"] for t in tasks}
    todo = [t for t in tasks if t["key"] not in journal.rows]
    for t in todo:
        if keep_outputs:
            t["keep"] = str(out / "runs" / t["key"])
    progress = _Progress(len(todo), progress_stream)

    def on_row(row):
        journal.add(row)
        progress(str(row["failed"]) == "1")
    try:
        if scheduler:
            _dask_run(todo, scheduler, on_row)
        elif todo:
            pool.rounds(todo, jobs or os.cpu_count() or 1, on_row, run_task, _failed_row)
    finally:
        progress.close()
        journal.close(order)
    rows = sorted((r for r in journal.rows.values() if r["key"] in order),
                  key=lambda r: order[r["key"]])
    _write(out / "summary.txt", summary_text(rows) + "\n")
    _write(out / "junit.xml", junit_xml(rows))
    if plot and rows:
        _plots(rows, out)
    return rows


def _write(path: Path, text: str) -> None:
    from .board_run import _write_atomic
    _write_atomic(path, text.encode("utf-8"))


def parse_jobs(text: str | None, tasks: int) -> int:
    """--jobs (frontend.pool.parse_jobs) as a BatchError."""
    try:
        return pool.parse_jobs(text, tasks)
    except pool.JobsError as e:
        raise BatchError(str(e)) from None


def main(argv: list[str]) -> int:
    from .board_run import BoardRunError, parse_command_line
    from emulator.core import CoreError, choose
    args = parse_command_line(_parser(), argv, "batch")
    if args is None:
        return 2
    try:
        spec = spec_from_args(args)
        spec.core = choose(spec.core)
        parse_jobs(args.jobs, 1)                  # checked before anything runs
        if args.jobs is not None and args.scheduler:
            raise BatchError("give --jobs or --scheduler, not both")
        if args.plot:
            from .plot import require_matplotlib
            require_matplotlib()
        out = Path(args.out)
        if out.exists() and not out.is_dir():
            raise BatchError(f"--out {out}: is a file, not a folder")
        if out.is_symlink():
            raise BatchError(f"--out {out}: is a symbolic link (not followed)")
        tasks = plan(spec, args.golden_dir)
        from emulator.core import announce
        announce()
        rows = run_batch(tasks, out, parse_jobs(args.jobs, len(tasks)), args.scheduler,
                         args.keep_outputs, args.plot)
    except (BatchError, BoardRunError, CoreError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except Exception as e:                     # PlotError and the like
        from .plot import PlotError
        if isinstance(e, PlotError):
            print(f"error: {e}", file=sys.stderr)
            return 2
        raise
    text = summary_text(rows)
    print(text)
    return 1 if any(str(r["failed"]) == "1" for r in rows) else 0
