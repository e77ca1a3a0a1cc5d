"""Golden traces: `python -m emulator golden check|record [TRACE...] [--seconds S] [--image FILE]
[--dir DIR] [--core c|python]`.

A golden file holds what the board did on one standard trace (traces.STANDARD), from its start
to its end: every byte each UART's host end received with its time (end of the stop bit), and the
cycles of every tick (frontend/budget.py: TINT0 to the IDLE that ends the tick).  `record` runs
the board and writes the files; `check` reruns and compares exactly, printing the first
difference: its time, the byte offset in that UART's stream, expected vs got, and the frame
around it (decoded when its checksum holds, else its bytes).  Exit status: 0 all equal, 1 a
difference, 2 a bad argument or file.

Length: `record` runs each whole trace unless --seconds S; `check` runs the seconds its file
holds.  `check --seconds S` runs only the first S seconds and compares them with the file's
beginning (a quick check, e.g. on the slower Python core): what both hold up to S minus
PREFIX_MARGIN_S, bytes by their time and ticks by their end, so nothing the shorter run could not
have finished yet is compared.  Without TRACE every standard trace is used.  The image is the
project's firmware (built when stale) unless --image is given; --core chooses the CPU core
(emulator.core): both must give the same bytes.

File format (UTF-8 text, gzip-compressed with no name or time in its header, so the same run
gives the same file bytes: NAME.golden.gz; a plain NAME.golden is read as well):

    # c31-imu golden v1
    # trace: robot
    # seconds: 56.6
    # board: imu1996 clkin_hz=33333333
    # image: <sha256 of the loaded sections: address and words>
    serial t,uart,byte
    0.049739583,1,165                 <- t with 9 decimals, uart 1 or 2, the byte in decimal
    ...
    ticks start_cycle,cycles
    166666,408
    ...
    end
"""
from __future__ import annotations

import argparse
import gzip
import hashlib
import sys
import zlib
from itertools import repeat
from dataclasses import dataclass, field
from pathlib import Path

from firmware.constants import DEFAULT_ESTIMATOR, ESTIMATORS

MAGIC = "# c31-imu golden v1"
#: where the golden files live (traces/golden/)
GOLDEN_DIR = Path(__file__).resolve().parents[1] / "traces" / "golden"
#: `check --seconds S` compares what both runs hold up to S minus this: longer than any
#: character's decoding and any tick (10 ms), so a run ended at S has finished all of it (our
#: choice)
PREFIX_MARGIN_S = 0.02
SUFFIX = ".golden.gz"
PLAIN_SUFFIX = ".golden"
#: the largest golden file read, uncompressed: a 3-hour trace's is about 250 MB (our choice; a
#: gzip bomb or an endless file stops here)
MAX_GOLDEN_BYTES = 512 << 20
#: bytes of context shown around a difference when its frame cannot be decoded
CONTEXT_BYTES = 8


class GoldenError(Exception):
    """A bad golden file or argument (the message names the file and line)."""


@dataclass
class Golden:
    trace: str
    seconds: float
    board: str = ""
    image: str = ""
    serial: list[tuple[str, int, int]] = field(default_factory=list)   # (t text, uart, byte)
    ticks: list[tuple[int, int]] = field(default_factory=list)         # (start cycle, cycles)

    def text(self) -> str:
        lines = [MAGIC, f"# trace: {self.trace}", f"# seconds: {float(self.seconds)!r}",
                 f"# board: {self.board}", f"# image: {self.image}", "serial t,uart,byte"]
        lines += [f"{t},{u},{b}" for t, u, b in self.serial]
        lines.append("ticks start_cycle,cycles")
        lines += [f"{s},{c}" for s, c in self.ticks]
        lines.append("end")
        return "\n".join(lines) + "\n"

    def stream(self, uart: int) -> tuple[bytes, list[str]]:
        rows = [(t, b) for t, u, b in self.serial if u == uart]
        return bytes(b for _, b in rows), [t for t, _ in rows]


def image_id(image) -> str:
    """sha256 over every loaded section's address and words (the firmware's identity)."""
    h = hashlib.sha256()
    for s in sorted(image.loaded_sections(), key=lambda s: s.address):
        h.update(s.address.to_bytes(4, "little"))
        h.update(b"".join((w & 0xFFFFFFFF).to_bytes(4, "little") for w in s.words))
    return h.hexdigest()


def parse(text: str, where: str, header_only: bool = False) -> Golden:
    """The golden file's text as a Golden (GoldenError naming the line of what is wrong);
    header_only: its '# key: value' lines only (the body is neither read nor checked)."""
    if header_only:
        text = text[:text.find("\nserial ") + 1 or None]
    lines = text.split("\n")
    if not lines or lines[0] != MAGIC:
        raise GoldenError(f"{where}:1: not a golden file (first line must be {MAGIC!r})")
    meta = {}
    i = 1
    while i < len(lines) and lines[i].startswith("# "):
        key, sep, value = lines[i][2:].partition(": ")
        if not sep:
            raise GoldenError(f"{where}:{i + 1}: expected '# key: value'")
        meta[key] = value
        i += 1
    for key in ("trace", "seconds"):
        if key not in meta:
            raise GoldenError(f"{where}: header has no '# {key}:' line")
    try:
        seconds = float(meta["seconds"])
    except ValueError:
        raise GoldenError(f"{where}: '# seconds: {meta['seconds']}' is not a number") from None
    g = Golden(meta["trace"], seconds, meta.get("board", ""), meta.get("image", ""))
    if header_only:
        return g

    def expect(n, want):
        if n >= len(lines) or lines[n] != want:
            raise GoldenError(f"{where}:{n + 1}: expected {want!r}")
    expect(i, "serial t,uart,byte")
    i += 1
    try:        # (a stray line starting "ticks" before it fails _columns: the loop reports it)
        j = lines.index("ticks start_cycle,cycles", i)
    except ValueError:
        j = len(lines)
    serial = _columns(lines[i:j], 3, (float, int, int))
    if serial is not None and (not serial[2] or min(serial[2]) >= 0 and max(serial[2]) <= 255):
        g.serial = list(zip(serial[0], serial[1], serial[2]))
        i = j
    while i < len(lines) and not lines[i].startswith("ticks"):
        parts = lines[i].split(",")
        try:
            t, u, b = parts
            float(t)
            u, b = int(u), int(b)
            if not 0 <= b <= 255:
                raise ValueError
        except ValueError:
            raise GoldenError(f"{where}:{i + 1}: expected 't,uart,byte' (byte 0..255), got "
                              f"{lines[i]!r}") from None
        g.serial.append((t, u, b))
        i += 1
    expect(i, "ticks start_cycle,cycles")
    i += 1
    try:
        j = lines.index("end", i)
    except ValueError:
        j = len(lines)
    ticks = _columns(lines[i:j], 2, (int, int))
    if ticks is not None:
        g.ticks = list(zip(ticks[0], ticks[1]))
        i = j
    while i < len(lines) and lines[i] != "end":
        try:
            s, c = (int(x) for x in lines[i].split(","))
        except ValueError:
            raise GoldenError(f"{where}:{i + 1}: expected 'start_cycle,cycles', got "
                              f"{lines[i]!r}") from None
        g.ticks.append((s, c))
        i += 1
    expect(i, "end")
    return g


def _columns(rows: list[str], n: int, kinds) -> list[list] | None:
    """The n comma-separated columns of `rows` when every row has n fields and each converts
    with its kind (float: only checked, the text kept; int: converted), else None (parse's line
    by line loop then says which line is wrong).  The same conversions as that loop, a column at
    a time (a 3-minute trace's file holds a few hundred thousand lines)."""
    if list(map(str.count, rows, repeat(","))).count(n - 1) != len(rows):
        return None
    fields = ",".join(rows).split(",") if rows else []
    cols = [fields[k::n] for k in range(n)]
    try:
        out = []
        for col, kind in zip(cols, kinds):
            conv = list(map(kind, col))
            out.append(col if kind is float else conv)
    except ValueError:
        return None
    return out


def read(path: Path, header_only: bool = False) -> Golden:
    path = Path(path)
    if not path.is_file() and path.name.endswith(SUFFIX):
        plain = path.with_name(path.name[:-len(SUFFIX)] + PLAIN_SUFFIX)
        if plain.is_file():
            path = plain
    try:
        with (gzip.open(path, "rb") if path.name.endswith(".gz") else open(path, "rb")) as f:
            data = f.read(MAX_GOLDEN_BYTES + 1)
        if len(data) > MAX_GOLDEN_BYTES:
            raise GoldenError(f"{path}: larger than {MAX_GOLDEN_BYTES:,} bytes (uncompressed): "
                              f"not a golden file")
        text = data.decode("utf-8")
    except FileNotFoundError:
        raise GoldenError(f"{path}: no golden file (record it: python -m emulator golden "
                          f"record)") from None
    except (OSError, EOFError, gzip.BadGzipFile, zlib.error, UnicodeDecodeError) as e:
        raise GoldenError(f"{path}: cannot read: {e}") from None
    return parse(text, str(path), header_only)


def write(path: Path, g: Golden) -> None:
    """The file's bytes depend only on its content (gzip header without name or time), written
    whole beside it and renamed into place, so a failed write leaves the old file."""
    path = Path(path)
    data = g.text().encode("utf-8")
    if path.name.endswith(".gz"):
        data = gzip.compress(data, compresslevel=9, mtime=0)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    tmp.replace(path)


def prefix(g: Golden, seconds: float) -> Golden:
    """What `g` holds that a run of `seconds` has surely finished: bytes whose time and ticks
    whose end are before seconds - PREFIX_MARGIN_S (see the module docstring)."""
    cut = seconds - PREFIX_MARGIN_S
    clock = _clock(g)
    if clock is None:
        raise GoldenError(f"{g.trace}: the golden file's board line has no clkin_hz")
    end_cycle = cut * clock
    return Golden(g.trace, seconds, g.board, g.image,
                  [row for row in g.serial if float(row[0]) < cut],
                  [tk for tk in g.ticks if tk[0] + tk[1] < end_cycle])


def from_run(run, trace_name: str, seconds: float) -> Golden:
    from . import textout
    from .board_run import _uart_number, serial_table
    times, uarts, which, values = serial_table(run.result)
    numbers = [int(_uart_number(u)) for u in uarts]
    spec = run.spec
    clkin = int(spec.clkin_hz) if spec.clkin_hz == int(spec.clkin_hz) else repr(spec.clkin_hz)
    ticks = run.ticks
    starts = getattr(ticks, "starts", None)
    pairs = (list(zip(starts.tolist(), ticks.cycles.tolist())) if starts is not None
             else [(k.start, k.cycles) for k in ticks])
    return Golden(trace_name, seconds, f"{spec.name} clkin_hz={clkin}",
                  image_id(run.image),
                  list(zip(textout.fixed9_strings(times), [numbers[k] for k in which.tolist()],
                           values.tolist())),
                  pairs)


# ---------------------------------------------------------------------------------------------
# comparing
# ---------------------------------------------------------------------------------------------
def first_difference(want: Golden, got: Golden) -> str | None:
    """A readable description of the first difference, or None when equal."""
    msgs = []                                    # (time, text) per stream; earliest wins
    for uart in sorted({u for _, u, _ in want.serial} | {u for _, u, _ in got.serial}):
        wb, wt = want.stream(uart)
        gb, gt = got.stream(uart)
        n = min(len(wb), len(gb))
        k = next((i for i in range(n) if wb[i] != gb[i] or wt[i] != gt[i]), None)
        if k is None and len(wb) == len(gb):
            continue
        if k is None:
            k = n
            t = (wt if len(wb) > n else gt)[k]
            what = (f"expected {len(wb)} bytes, got {len(gb)}: byte {k} "
                    + (f"missing (expected 0x{wb[k]:02X})" if len(wb) > n
                       else f"extra (got 0x{gb[k]:02X})"))
        else:
            t = min(wt[k], gt[k], key=float)
            what = (f"expected 0x{wb[k]:02X} ({wb[k]}) at t = {wt[k]} s, got 0x{gb[k]:02X} "
                    f"({gb[k]}) at t = {gt[k]} s")
        text = (f"first difference at t = {t} s, uart {uart}, byte offset {k}: {what}\n"
                f"  expected frame: {_frame_around(wb, k)}\n"
                f"  got frame:      {_frame_around(gb, k)}")
        msgs.append((float(t), text))
    n = min(len(want.ticks), len(got.ticks))
    k = next((i for i in range(n) if want.ticks[i] != got.ticks[i]), None)
    if k is not None or len(want.ticks) != len(got.ticks):
        if k is None:
            k = n
            what = f"expected {len(want.ticks)} ticks, got {len(got.ticks)}"
            start = (want.ticks if len(want.ticks) > n else got.ticks)[k][0]
        else:
            (ws, wc), (gs, gc) = want.ticks[k], got.ticks[k]
            what = f"expected start cycle {ws}, {wc} cycles; got start cycle {gs}, {gc} cycles"
            start = min(ws, gs)
        clock = _clock(want) or _clock(got)
        t = start / clock if clock else 0.0
        msgs.append((t, f"first tick difference: tick {k} (t = {t:.9f} s): {what}"))
    if not msgs:
        return None
    msgs.sort(key=lambda m: m[0])
    return "\n".join(m[1] for m in msgs)


def _clock(g: Golden) -> float | None:
    for part in g.board.split():
        if part.startswith("clkin_hz="):
            try:
                return float(part.split("=", 1)[1]) / 2     # H1 = CLKIN / 2
            except ValueError:
                return None
    return None


def _frame_around(data: bytes, offset: int) -> str:
    """The frame containing byte `offset`: decoded when its checksum holds, else its bytes."""
    from firmware.frames import FRAME_LENGTH, SYNC, FrameError, decode_frame
    if offset >= len(data):
        return "(no byte there)"
    start = data.rfind(SYNC, max(0, offset - FRAME_LENGTH + 1), offset + len(SYNC))
    if start >= 0 and start + FRAME_LENGTH <= len(data):
        buf = data[start:start + FRAME_LENGTH]
        try:
            f = decode_frame(buf, offset=start)
            vals = ", ".join(f"{k} {v:g}" for k, v in f.values().items())
            return (f"offset {start}: counter {f.counter}, status 0x{f.status:04X}, {vals}")
        except FrameError as e:
            return f"offset {start}: {buf.hex(' ')} ({e})"
    lo, hi = max(0, offset - CONTEXT_BYTES), min(len(data), offset + CONTEXT_BYTES + 1)
    return f"no frame; bytes {lo}..{hi - 1}: {data[lo:hi].hex(' ')}"


# ---------------------------------------------------------------------------------------------
# command line
# ---------------------------------------------------------------------------------------------
def trace_names(items: list[str]) -> list[str]:
    import traces
    if not items:
        return list(traces.STANDARD)
    for name in items:
        if name not in traces.STANDARD:
            raise GoldenError(f"{name!r} is not a standard trace (choose from "
                              f"{', '.join(traces.STANDARD)})")
    return items


#: the golden files of a firmware variant other than the paper's: NAME.<estimator>.golden.gz
#: (the paper's keep their names, NAME.golden.gz)
def golden_path(directory: Path, name: str, estimator: str = DEFAULT_ESTIMATOR) -> Path:
    tag = "" if estimator == DEFAULT_ESTIMATOR else f".{estimator}"
    return Path(directory) / f"{name}{tag}{SUFFIX}"


def run_trace(name: str, seconds: float | None, image, spec, core: str | None = None):
    """Run the board on standard trace `name` (only the columns the board reads: its sensors
    and, with the compass, what the compass reads)."""
    import traces
    from peripherals.board import sensor_columns
    from peripherals.tcm2 import Tcm2
    from traces.format import TraceError, read_trace

    from .board_run import BoardRunError, run_board
    try:
        trace = read_trace(traces.STANDARD[name],
                           columns=sensor_columns(spec) + Tcm2.columns_wanted())
        return run_board(spec, image, trace, seconds, core=core)
    except (BoardRunError, TraceError) as e:
        raise GoldenError(f"{name}: {e}") from None


def check_one(task: dict) -> dict:
    """Run one standard trace and compare it with its golden file (in a worker of `check`)."""
    from .board_run import board_spec
    name = task["name"]
    try:
        want = read(Path(task["path"]))
        full_s = want.seconds
        run_s = full_s if task["seconds"] is None else task["seconds"]
        run = run_trace(name, run_s, task["image"], board_spec(None, None), task["core"])
    except GoldenError as e:
        return {"name": name, "error": str(e).removeprefix(f"{name}: ")}
    got = from_run(run, name, run_s)
    del run
    import gc
    gc.collect()                         # the board's machine, before the next trace (batch.run_task)
    if run_s < full_s:
        want, got = prefix(want, run_s), prefix(got, run_s)
    span = f"{run_s:g} s" + (f" of {full_s:g}" if run_s < full_s else "")
    return {"name": name, "diff": first_difference(want, got), "bytes": len(got.serial),
            "ticks": len(got.ticks), "span": span, "want_image": want.image,
            "got_image": got.image}


def _parser():
    from .board_run import _Parser
    from emulator.core import add_option
    p = _Parser(prog="python -m emulator golden",
                description="Check or record the golden traces.")
    p.add_argument("action", choices=("check", "record"))
    p.add_argument("traces", nargs="*", metavar="TRACE", help="standard trace names (default all)")
    p.add_argument("--image", metavar="FILE", help="program image (default: the firmware)")
    p.add_argument("--dir", metavar="DIR", help=f"golden folder (default {GOLDEN_DIR})")
    p.add_argument("--seconds", metavar="S",
                   help="record: seconds per trace (default: the whole trace); check: compare "
                        "only the first S seconds with the file's beginning")
    p.add_argument("--jobs", metavar="N", help="check: traces run at once (default: every core)")
    p.add_argument("--estimator", choices=tuple(ESTIMATORS), default=DEFAULT_ESTIMATOR,
                   help="the firmware variant (default paper); the enhanced one's files are "
                        "NAME.enhanced.golden.gz")
    add_option(p)
    return p


def main(argv: list[str]) -> int:
    from emulator.image import ImageError
    from emulator.imagefile import load_image

    from .board_run import (BoardRunError, _number, board_spec, default_image_path,
                            parse_command_line)
    from emulator.core import CoreError, choose
    args = parse_command_line(_parser(), argv, "golden")
    if args is None:
        return 2
    try:
        names = trace_names(args.traces)
        directory = Path(args.dir) if args.dir else GOLDEN_DIR
        seconds = _number(args.seconds, "--seconds", positive=True) \
            if args.seconds is not None else None
        core = choose(args.core)
        spec = board_spec(None, None)
        if args.image and args.estimator != DEFAULT_ESTIMATOR:
            raise GoldenError("--estimator chooses the project's firmware image; not with --image")
        image = load_image(args.image if args.image else
                           str(default_image_path(None, args.estimator)))
        est = args.estimator
        if args.action == "record":
            try:
                directory.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise GoldenError(f"--dir {directory}: {e.strerror or e}") from None
            for name in names:
                run = run_trace(name, seconds, image, spec, core)
                g = from_run(run, name, run.result.seconds)
                path = golden_path(directory, name, est)
                try:
                    write(path, g)
                except OSError as e:
                    raise GoldenError(f"{path}: cannot write: {e.strerror or e}") from None
                print(f"{name}: recorded {len(g.serial)} bytes, {len(g.ticks)} ticks over "
                      f"{g.seconds:g} s -> {path}")
            return 0
        # (the headers here; each worker reads its whole file, a bad line is its error)
        wanted = [(name, read(golden_path(directory, name, est), header_only=True))
                  for name in names]
        for name, want in wanted:
            if seconds is not None and seconds > want.seconds:
                raise GoldenError(f"--seconds {seconds:g}: {golden_path(directory, name, est)} "
                                  f"holds only {want.seconds:g} s")
        tasks = [{"key": name, "index": k, "name": name,
                  "path": str(golden_path(directory, name, est)),
                  "seconds": seconds, "image": image, "core": core}
                 for k, (name, _) in enumerate(wanted)]
        results = {}
        from . import pool
        try:
            jobs = pool.parse_jobs(args.jobs, len(tasks))
        except pool.JobsError as e:
            raise GoldenError(str(e)) from None
        from emulator.core import announce
        announce()
        if jobs > 1:                     # the process pool: every trace in parallel
            pool.rounds(tasks, jobs, lambda r: results.__setitem__(r["name"], r), check_one,
                        lambda t, why: {"name": t["name"], "error": why})
        else:
            for t in tasks:
                results[t["name"]] = check_one(t)
        failed = 0
        for name, _ in wanted:                       # reported in the order asked for
            r = results[name]
            if "error" in r:
                raise GoldenError(f"{name}: {r['error']}")
            if r["diff"] is None:
                print(f"{name}: ok ({r['bytes']} bytes, {r['ticks']} ticks, {r['span']}, "
                      f"{core} core)")
                continue
            failed += 1
            print(f"{name}: DIFFERS from {golden_path(directory, name, est)} ({core} core)\n"
                  f"{r['diff']}")
            if r["want_image"] and r["want_image"] != r["got_image"]:
                print(f"  note: recorded with image {r['want_image'][:12]}, now running "
                      f"{r['got_image'][:12]} (firmware changed? re-record if intended: "
                      f"python -m emulator golden record {name})")
        print(f"{len(wanted) - failed} of {len(wanted)} golden traces match")
        return 1 if failed else 0
    except (GoldenError, BoardRunError, ImageError, CoreError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2

