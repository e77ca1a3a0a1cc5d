"""imu-trace v1: recorded sensor voltages over time.

A trace is a UTF-8 CSV file, optionally gzip-compressed:

    # imu-trace v1                      <- first line, exactly
    # key: value                        <- header comments (source, rate_hz, seed, profile, ...)
    # any other comment                 <- free notes
    t,acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z[,optional columns...]
    0.000000,0.01250,...                <- one row per sample

`t` is in seconds, strictly increasing, at least 100 samples per second everywhere; the six voltage
columns are volts at the sensor connectors.  Optional columns: true_roll/pitch/yaw (deg, ZYX Euler
angles of the body in north-east-down), true_x/y/z (m), true_vx/vy/vz (m/s), moving (0/1), temp_c,
mag_x/y/z (a magnetometer's field in body axes, uT; header key `yaw_reference: north` when true_yaw
is measured from north, else it may be off by a constant); an empty field means unknown (NaN), except in `t` and the voltages, which must be finite numbers
with |V| <= MAX_ABS_VOLTS.  Unknown columns are kept (as numbers when every value is one, else as
text) and otherwise ignored.  Input is capped (MAX_TRACE_BYTES of text, MAX_LINE_CHARS per data
line, MAX_HEADER_BYTES of header), so an endless input is a TraceError, not a MemoryError.
Between samples a voltage is interpolated linearly; asking for a time before the first or after
the last sample is an error, not an extrapolation.

Reading has two paths with the same results to the bit.  The fast path (_FastReader) parses the
numeric block in numpy (traces/fastcsv.py) and caches the parsed columns beside the trace
(traces/cache.py): a 3-hour 1 kHz trace reads in about 15 s, then in a fraction of a second as
memory maps.  Whenever it cannot vouch for a file (an error, a text column, quotes, ...) the careful
reader (_Reader: the csv module line by line, rows converted in chunks of CHUNK_ROWS) reads it and
names the file and line of any problem.  Either way a loaded value costs 8 bytes per sample; read
only the columns you need with `columns=` (and `dtype=np.float32` to shrink them further).  The
writer streams (TraceWriter) into a temporary file renamed over the destination when complete, and
formats every number with a fixed printf format, so the bytes do not depend on the numpy version.
"""
from __future__ import annotations

import bisect
import csv
import gzip
import hashlib
import io
import math
import os
import queue
import re
import stat
import threading
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from emulator.files import UMASK, create_beside

from . import cache as _cache
from . import fastcsv

MAGIC = "# imu-trace v1"

VOLT_COLUMNS = ("acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z")
REQUIRED_COLUMNS = ("t",) + VOLT_COLUMNS
ATTITUDE_COLUMNS = ("true_roll", "true_pitch", "true_yaw")
POSITION_COLUMNS = ("true_x", "true_y", "true_z")
VELOCITY_COLUMNS = ("true_vx", "true_vy", "true_vz")
TRUTH_COLUMNS = ATTITUDE_COLUMNS + POSITION_COLUMNS + VELOCITY_COLUMNS + ("moving",)
#: a magnetometer's field in body axes, uT (traces.magfield; BROAD's recordings, `generate --mag`)
MAG_COLUMNS = ("mag_x", "mag_y", "mag_z")
OPTIONAL_COLUMNS = TRUTH_COLUMNS + ("temp_c",) + MAG_COLUMNS
KNOWN_COLUMNS = REQUIRED_COLUMNS + OPTIONAL_COLUMNS

#: Format rule "any rate >= 100 Hz": no gap between samples may exceed 10 ms.  The tolerance covers
#: the 1 microsecond rounding of the `t` column.
MAX_STEP_S = 0.01
MAX_STEP_TOLERANCE_S = 2e-6

#: Rows converted to numbers at a time by the reader (about 2 kB of transient memory per row).
CHUNK_ROWS = 8192
#: ... and at most this many bytes of text arrays per chunk (numpy's str arrays are as wide as the
#: longest field, so a few long fields would otherwise make a chunk's array huge)
CHUNK_TEXT_BYTES = 32 << 20
#: an unknown text column wider than this as one str array is kept as an object array of str
UNKNOWN_TEXT_BYTES = 256 << 20

#: Largest voltage magnitude accepted (CHOSEN: the board's sensors give 0..5 V and nothing at a
#: connector reaches a kilovolt, so a larger value is a units or generator error, not a reading).
MAX_ABS_VOLTS = 1e3

#: Largest trace accepted, in bytes of (decompressed) text: 24 hours at 1 kHz with 16 columns of
#: 12 characters each (about 16.6 GB), well beyond any recording we make (the 3-hour static trace
#: is 0.9 GB).  It stops endless inputs (/dev/zero, a gzip bomb) with an error instead of memory
#: exhaustion.
MAX_TRACE_BYTES = 24 * 3600 * 1000 * 16 * 12
#: Longest data line accepted (csv's default field size limit); the header (magic line, comments,
#: header row) may take at most MAX_HEADER_BYTES characters (the generator writes about 2.6 kB).
MAX_LINE_CHARS = fastcsv.MAX_LINE
MAX_HEADER_BYTES = 1 << 20

#: Fixed printf formats of the writer, per column (volts to 10 microvolts, 1/244 of the board's
#: converter step; angles to 0.1 millidegree; positions to 10 micrometres).  Other columns use
#: DEFAULT_FORMAT unless the caller passes its own.
COLUMN_FORMATS = {
    "t": "%.6f",
    **{c: "%.5f" for c in VOLT_COLUMNS},
    **{c: "%.4f" for c in ATTITUDE_COLUMNS},
    **{c: "%.5f" for c in POSITION_COLUMNS},
    **{c: "%.5f" for c in VELOCITY_COLUMNS},
    "moving": "%.0f",
    "temp_c": "%.3f",
    **{c: "%.3f" for c in MAG_COLUMNS},
}
DEFAULT_FORMAT = "%.6f"

_KEY_RE = re.compile(r"^([A-Za-z0-9_.\-]+):\s?(.*)$")


class TraceError(Exception):
    """A trace file or trace argument is wrong; the message names the file and line."""


class TraceRangeError(TraceError):
    """A voltage was asked for outside the trace's time range [t0, tN]."""


def _where(path, line: int | None = None) -> str:
    return f"{path}:{line}" if line is not None else f"{path}"


class _TooLarge(Exception):
    """More than MAX_TRACE_BYTES of text (raised inside the stream, turned into a TraceError)."""


def _too_large_message() -> str:
    return (f"larger than {MAX_TRACE_BYTES:,} bytes of text (the largest trace accepted: 24 h at "
            f"1 kHz with 16 columns)")


class _CappedStream(io.RawIOBase):
    """A binary stream that raises _TooLarge once more than `limit` bytes have come through."""

    def __init__(self, f, limit: int, also_close=()):
        self.f, self.limit, self.count = f, limit, 0
        self._also_close = also_close

    def readable(self):
        return True

    def readinto(self, b):
        # never ask for more than one byte beyond the limit: a gzip stream decompresses only
        # what is asked for, so a bomb costs at most the limit
        want = min(len(b), self.limit + 1 - self.count)
        if want <= 0:
            raise _TooLarge()
        data = self.f.read(want)
        n = len(data)
        b[:n] = data
        self.count += n
        if self.count > self.limit:
            raise _TooLarge()
        return n

    def close(self):
        try:
            for f in (self.f, *self._also_close):
                f.close()
        finally:
            super().close()


def _check_size(path: Path) -> None:
    """A regular file larger than MAX_TRACE_BYTES is refused before reading (its text can only be
    larger); other files (devices, pipes) are capped while read."""
    try:
        st = os.stat(path)
    except OSError:
        return                                   # the reader reports it
    if stat.S_ISREG(st.st_mode) and st.st_size > MAX_TRACE_BYTES:
        raise TraceError(f"{path}: {st.st_size:,} bytes, " + _too_large_message())


# ---------------------------------------------------------------------------------------------
# the Trace
# ---------------------------------------------------------------------------------------------
@dataclass
class Trace:
    """A trace in memory: sample times, columns by name, header comments."""
    #: a run's input, never changed by it: a snapshot keeps it by reference (emulator/snapshot.py)
    _SNAPSHOT_SHARED = True
    t: np.ndarray
    columns: dict[str, np.ndarray]
    meta: dict[str, str] = field(default_factory=dict)
    path: str | None = None
    #: SHA-256 of the file's bytes when the columns came from the cache (two reads with the same
    #: digest hold the same data), else None
    digest: str | None = None

    @property
    def duration(self) -> float:
        """Seconds from the first to the last sample."""
        return float(self.t[-1] - self.t[0])

    @property
    def rate_hz(self) -> float:
        """Mean sample rate measured from the times ((N - 1) / duration); the header's `rate_hz`
        is only informative and stays in meta."""
        return (len(self.t) - 1) / self.duration

    def __len__(self) -> int:
        return len(self.t)

    def channel(self, name: str) -> np.ndarray:
        """The samples of one column (`t` included)."""
        if name == "t":
            return self.t
        try:
            return self.columns[name]
        except KeyError:
            raise TraceError(f"{_where(self.path)}: no column {name!r} (columns: "
                             f"{', '.join(self.columns)})") from None

    def has(self, name: str) -> bool:
        """True when the column exists and holds at least one known (non-NaN) value."""
        col = self.columns.get(name)
        if col is None or col.dtype.kind not in "fiu":
            return col is not None
        # a block at a time, stopping at the first known value: an hours-long column is not
        # read (or paged in) whole to find that its first sample is known
        for k in range(0, len(col), 1 << 16):
            if np.isfinite(col[k:k + (1 << 16)]).any():
                return True
        return False

    def sampler(self, name: str) -> Callable[[float], float]:
        """A function t_seconds -> value, linearly interpolated between samples.

        Hot path: the board calls it once per A/D conversion.  It keeps the index of the last
        interval and walks forward from it, so calls at increasing times cost O(1); a jump
        backwards or far forward falls back to bisection.  Values come through memoryviews, so each
        call handles plain Python floats only.  Outside [t0, tN] it raises TraceRangeError.
        """
        x = np.ascontiguousarray(self.channel(name))
        if x.dtype not in (np.float64, np.float32):      # float32 columns are not copied
            x = x.astype(np.float64)
        tt = np.ascontiguousarray(self.t, dtype=np.float64)
        tv = memoryview(tt)   # keep the arrays alive through the closure
        xv = memoryview(x)
        n = len(tt)
        t_first = tv[0]
        t_last = tv[n - 1]
        where = _where(self.path)
        state = [0]           # index i of the interval [t[i], t[i+1]] used last

        def sample(ts: float) -> float:
            i = state[0]
            t0 = tv[i]
            t1 = tv[i + 1]
            if not (t0 <= ts <= t1):          # also true for NaN
                if not (t_first <= ts <= t_last):
                    raise TraceRangeError(
                        f"{where}: time {ts!r} s is outside the trace [{t_first}, {t_last}] s")
                if ts > t1 and i + 2 < n and ts <= tv[i + 2]:
                    i += 1
                else:
                    i = bisect.bisect_right(tv, ts) - 1
                    if i >= n - 1:
                        i = n - 2
                state[0] = i
                t0 = tv[i]
                t1 = tv[i + 1]
            x0 = xv[i]
            return x0 + (xv[i + 1] - x0) * (ts - t0) / (t1 - t0)

        sample.__doc__ = f"value of {name!r} at t (s), linear interpolation ({where})"
        return sample


# ---------------------------------------------------------------------------------------------
# reading
# ---------------------------------------------------------------------------------------------
def _open_text(path: Path):
    """Open a trace for reading as text; gzip is recognised by its magic bytes."""
    try:
        raw = open(path, "rb")
    except OSError as e:
        raise TraceError(f"{path}: cannot open: {e.strerror or e}") from None
    buf = io.BufferedReader(raw, 1 << 16)
    head = buf.peek(2)[:2]                      # peek: /dev/stdin and pipes cannot seek
    stream = gzip.GzipFile(fileobj=buf, mode="rb") if head == b"\x1f\x8b" else buf
    capped = io.BufferedReader(
        _CappedStream(stream, MAX_TRACE_BYTES, () if stream is buf else (buf,)), 1 << 16)
    return io.TextIOWrapper(capped, encoding="utf-8", newline="")


class _Reader:
    """One pass over one file: header, then rows in chunks."""

    def __init__(self, path, columns: Iterable[str] | None, dtype):
        self.path = Path(path)
        self.want = None if columns is None else set(columns)
        self.dtype = np.dtype(dtype)
        self.line = 0
        self._reader = None           # the csv reader, once the data rows start
        self._header_line = 0

    def _current_line(self) -> int:
        """Line being read when a low-level error (gzip, UTF-8) interrupted the pass."""
        if self._reader is not None:
            return self._header_line + self._reader.line_num + 1
        return self.line + 1

    def fail(self, msg: str, line: int | None = None) -> TraceError:
        return TraceError(f"{_where(self.path, self.line if line is None else line)}: {msg}")

    def read(self) -> Trace:
        _check_size(self.path)
        f = _open_text(self.path)
        try:
            try:
                return self._read(f)
            except _TooLarge:
                raise self.fail(_too_large_message(), self._current_line()) from None
            except UnicodeDecodeError as e:
                raise self.fail(f"not UTF-8 text ({e.reason})", self._current_line()) from None
            except (EOFError, zlib.error, gzip.BadGzipFile) as e:
                raise self.fail(f"damaged gzip data ({e})", self._current_line()) from None
            except csv.Error as e:
                raise self.fail(f"unreadable CSV ({e})", self._current_line()) from None
            except OSError as e:
                raise self.fail(f"read error: {e}", self._current_line()) from None
        finally:
            f.close()

    # -- header ----------------------------------------------------------------------------
    def _read(self, f) -> Trace:
        header, header_line, meta = self._header(lambda: f.readline(MAX_HEADER_BYTES + 2))
        return self._rows(self._lines(f), header, header_line, meta)

    def _lines(self, f):
        """The data lines, each at most MAX_LINE_CHARS long (a longer one is an error, so an endless
        line cannot fill the memory)."""
        readline = f.readline
        limit = MAX_LINE_CHARS + 2
        while True:
            s = readline(limit)
            if not s:
                return
            if len(s) >= limit - 1 and not s.endswith(("\n", "\r")):
                raise self.fail(f"line longer than {MAX_LINE_CHARS} characters",
                                self._current_line())
            yield s

    def _check_line(self, text: str, size: list) -> None:
        """The header's total size so far (size: [characters so far]); readline() gives at most
        MAX_HEADER_BYTES + 2 characters of a line."""
        size[0] += len(text)
        if size[0] > MAX_HEADER_BYTES:
            raise self.fail(f"header (comments) longer than {MAX_HEADER_BYTES} characters "
                            f"without a header row", self.line)

    def _header(self, readline) -> tuple[list[str], int, dict[str, str]]:
        """The magic line, the comments and the header row, read with readline() (text lines, ""
        at the end): (column names, line number of the header row, header comments)."""
        first = readline()
        self.line = 1
        size = [0]
        if len(first) > MAX_LINE_CHARS and not first.endswith(("\n", "\r")):
            raise self.fail(f"missing {MAGIC!r} first line (found a line longer than "
                            f"{MAX_LINE_CHARS} characters)")
        if first.lstrip("\ufeff").rstrip("\r\n").rstrip() != MAGIC:
            raise self.fail(f"missing {MAGIC!r} first line (found {first[:40].rstrip()!r})")
        meta: dict[str, str] = {}
        notes: list[str] = []
        meta_lines: dict[str, int] = {}
        while True:
            text = readline()
            if text == "":
                raise self.fail("no header row (file ends after the comments)", self.line)
            self.line += 1
            self._check_line(text, size)
            s = text.strip()
            if not s:
                continue
            if s.startswith("#"):
                body = s[1:].strip()
                m = _KEY_RE.match(body)
                if m:
                    key, value = m.group(1), m.group(2).strip()
                    if key in meta_lines:
                        raise self.fail(f"header key {key!r} repeated (first on line "
                                        f"{meta_lines[key]})")
                    meta[key] = value
                    meta_lines[key] = self.line
                elif body:
                    notes.append(body)
                continue
            header = [h.strip() for h in next(csv.reader([s]))]
            break
        if notes:
            meta["notes"] = "\n".join(notes)
        header_line = self.line
        seen: dict[str, int] = {}
        for j, name in enumerate(header):
            if name == "":
                raise self.fail(f"empty column name in header (column {j + 1})")
            if name in seen:
                raise self.fail(f"column {name!r} appears twice in the header")
            seen[name] = j
        missing = [c for c in REQUIRED_COLUMNS if c not in seen]
        if missing:
            raise self.fail(f"missing column(s) {', '.join(missing)} in header "
                            f"(required: {', '.join(REQUIRED_COLUMNS)})")
        return header, header_line, meta

    # -- rows ------------------------------------------------------------------------------
    def _rows(self, f, header: list[str], header_line: int, meta: dict) -> Trace:
        ncol = len(header)
        load = [(j, name) for j, name in enumerate(header)
                if name in REQUIRED_COLUMNS or self.want is None or name in self.want]
        chunks: dict[str, list] = {name: [] for _, name in load}
        # unknown columns stay text until the end, then become numbers if every value is one
        unknown = {name for _, name in load if name not in KNOWN_COLUMNS}
        state = {"last_t": None, "count": 0}
        reader = csv.reader(f)
        self._reader, self._header_line = reader, header_line
        rows: list[list[str]] = []
        lines: list[int] = []
        width = 1                     # the longest field of the chunk so far
        for row in reader:
            line = header_line + reader.line_num
            if len(row) != ncol:
                if not row or (len(row) == 1 and not row[0].strip()):
                    continue            # blank line
                self.line = line
                raise self.fail(f"expected {ncol} fields, found {len(row)}")
            rows.append(row)
            lines.append(line)
            width = max(width, max(map(len, row)))
            if len(rows) >= CHUNK_ROWS or len(rows) * ncol * width * 4 > CHUNK_TEXT_BYTES:
                self._convert(rows, lines, load, chunks, unknown, state)
                rows, lines, width = [], [], 1
        self.line = header_line + reader.line_num
        if rows:
            self._convert(rows, lines, load, chunks, unknown, state)
        if state["count"] < 2:
            raise self.fail(f"needs at least 2 samples, found {state['count']}")
        columns: dict[str, np.ndarray] = {}
        t = None
        for _, name in load:               # one column at a time: peak memory = data + 1 column
            parts = chunks.pop(name)
            if name in unknown:
                # a str array is as wide as its longest field: one long field among many short
                # ones would make it huge, so such a column is kept as Python strings instead
                width = max(p.dtype.itemsize for p in parts)
                if width * sum(len(p) for p in parts) > UNKNOWN_TEXT_BYTES and \
                        any(p.dtype.itemsize < width for p in parts):
                    parts = [p.astype(object) for p in parts]
                arr = np.concatenate(parts)
                try:
                    arr = np.where(arr == "", "nan", arr).astype(self.dtype)
                except ValueError:
                    pass                   # unknown text column: kept as strings
            else:
                arr = np.concatenate(parts)
            del parts
            if name == "t":
                t = arr
            else:
                columns[name] = arr
        return Trace(t=t, columns=columns, meta=meta, path=str(self.path))

    def _convert(self, rows, lines, load, chunks, unknown, state):
        arr = np.array(rows, dtype=str)        # rows all have ncol fields (checked by the caller)
        for j, name in load:
            col = arr[:, j]
            if name in unknown:
                chunks[name].append(col)
                continue
            empty = col == ""
            if empty.any():
                k = int(np.argmax(empty))
                if name == "t":
                    raise self.fail("empty time", lines[k])
                if name in VOLT_COLUMNS:
                    raise self.fail(f"NaN voltage (empty field) in column {name}", lines[k])
                col = np.where(empty, "nan", col)
            try:
                vals = col.astype(np.float64)
            except ValueError:
                vals = self._slow_convert(name, col, lines)
            if name == "t":
                self._check_time(vals, lines, state)
            elif name in VOLT_COLUMNS:
                bad = ~(np.abs(vals) <= MAX_ABS_VOLTS)          # also true for NaN
                if bad.any():
                    k = int(np.argmax(bad))
                    v = float(vals[k])
                    if math.isnan(v):
                        raise self.fail(f"NaN voltage ({str(col[k])!r}) in column {name}",
                                        lines[k])
                    raise self.fail(f"voltage {str(col[k]).strip()!r} in column {name} is not a "
                                    f"physical value (beyond +-{MAX_ABS_VOLTS:g} V)", lines[k])
            chunks[name].append(vals if name == "t" else vals.astype(self.dtype, copy=False))
        state["count"] += len(rows)

    def _slow_convert(self, name, col, lines) -> np.ndarray:
        """Field by field, to name the line of a bad number (blank-but-spaces is empty)."""
        out = np.empty(len(col))
        for k, s in enumerate(col.tolist()):
            if not s.strip():
                if name in REQUIRED_COLUMNS:
                    what = "empty time" if name == "t" else f"NaN voltage (empty field) in column {name}"
                    raise self.fail(what, lines[k])
                out[k] = math.nan
                continue
            try:
                out[k] = float(s)
            except ValueError:
                raise self.fail(f"bad number {s!r} in column {name}", lines[k]) from None
        return out

    def _check_time(self, t, lines, state):
        bad = ~np.isfinite(t)
        if bad.any():
            k = int(np.argmax(bad))
            raise self.fail(f"time is not a finite number ({float(t[k])!r})", lines[k])
        prev = state["last_t"]
        d = np.diff(t) if prev is None else np.diff(t, prepend=prev)
        offset = 1 if prev is None else 0     # d[k] is the step into row k + offset
        nonincr = d <= 0
        if nonincr.any():
            k = int(np.argmax(nonincr)) + offset
            before = float(t[k - 1]) if k > 0 else prev
            raise self.fail(f"time not increasing: {float(t[k])!r} s after {before!r} s",
                            lines[k])
        gap = d > MAX_STEP_S + MAX_STEP_TOLERANCE_S
        if gap.any():
            k = int(np.argmax(gap)) + offset
            raise self.fail(f"time step of {float(d[k - offset]):.6f} s exceeds {MAX_STEP_S} s "
                            f"(format needs a rate of at least {1 / MAX_STEP_S:.0f} Hz)", lines[k])
        state["last_t"] = float(t[-1])


# ---------------------------------------------------------------------------------------------
# the fast path and the cache
# ---------------------------------------------------------------------------------------------
#: decompressed bytes the fast path parses at a time (about 3,800 rows of 18 columns: numpy's
#: temporaries of a block stay in the processor's cache, which measured fastest)
FAST_BLOCK = 1 << 19

#: the rules a cached entry was validated under; part of the cache key (traces/cache.py), so a
#: change of the format's rules or of the fast parser cannot serve columns checked by older ones
def rules() -> str:
    """The tag of the current rules (computed per read, so a changed limit never serves columns
    that were checked against another)."""
    return hashlib.sha256(repr((MAGIC, REQUIRED_COLUMNS, KNOWN_COLUMNS, MAX_STEP_S,
                                MAX_STEP_TOLERANCE_S, MAX_ABS_VOLTS,
                                fastcsv.VERSION)).encode()).hexdigest()[:12]


RULES = rules()


def _role(name: str) -> str:
    if name == "t":
        return fastcsv.TIME
    if name in VOLT_COLUMNS:
        return fastcsv.VOLT
    return fastcsv.OPTIONAL if name in KNOWN_COLUMNS else fastcsv.UNKNOWN


def _times_ok(t: np.ndarray, last: float | None) -> bool:
    """_Reader._check_time's conditions, without the message."""
    if not np.isfinite(t).all():
        return False
    d = np.diff(t) if last is None else np.diff(t, prepend=last)
    return not (d <= 0).any() and not (d > MAX_STEP_S + MAX_STEP_TOLERANCE_S).any()


class _HashingFile(io.RawIOBase):
    """The raw bytes of a file, hashed as they are read (the cache key is the hash of exactly the
    bytes parsed)."""

    def __init__(self, f, h):
        self.f, self.h = f, h

    def readable(self):
        return True

    def readinto(self, b):
        n = self.f.readinto(b)
        if n:
            self.h.update(memoryview(b)[:n])
        return n


class _Column:
    """A column filled block by block: one array of the expected length (untouched pages of
    np.empty cost no memory, so overestimating is free), grown when the guess was short.  No list
    of small blocks: freed small blocks would stay in the process and double the peak."""

    def __init__(self, dtype, rows_hint: int | None):
        self.a = np.empty(max(rows_hint or 0, 1 << 16), dtype=dtype)
        self.n = 0

    def append(self, v: np.ndarray) -> None:
        end = self.n + len(v)
        if end > len(self.a):
            grown = np.empty(max(end, 2 * len(self.a)), dtype=self.a.dtype)
            grown[:self.n] = self.a[:self.n]
            self.a = grown
        self.a[self.n:end] = v
        self.n = end

    def values(self) -> np.ndarray:
        return self.a[:self.n]


def _text_size(path: Path) -> int | None:
    """The file's size as text, for sizing the columns: the gzip trailer's ISIZE (the last
    member's size modulo 2**32; a short guess only costs a copy), else the file size."""
    try:
        with open(path, "rb") as f:
            gz = f.read(2) == b"\x1f\x8b"
            size = f.seek(0, 2)
            if not gz:
                return size
            if size < 18:
                return None
            f.seek(-4, 2)
            return int.from_bytes(f.read(4), "little")
    except OSError:
        return None


class _Blocks:
    """A file's decompressed bytes in FAST_BLOCK pieces, read, hashed (hasher, when given) and
    decompressed by a background thread while the caller parses the previous pieces: zlib and
    hashlib release the GIL, so on two cores the decompression costs almost nothing.  At most
    QUEUE_BLOCKS pieces wait.  Errors of the file or the gzip stream reach the caller as Reject."""

    QUEUE_BLOCKS = 4

    def __init__(self, path: Path, hasher):
        self.size = _text_size(path)
        self._q: queue.Queue = queue.Queue(self.QUEUE_BLOCKS)
        self._stop = threading.Event()
        self._buf = b""
        self._pos = 0
        self._done = False
        self._thread = threading.Thread(target=self._produce, args=(path, hasher), daemon=True,
                                        name="trace-reader")
        self._thread.start()

    def _put(self, item) -> bool:
        while not self._stop.is_set():
            try:
                self._q.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def _produce(self, path: Path, hasher) -> None:
        try:
            with open(path, "rb") as raw:
                src = io.BufferedReader(_HashingFile(raw, hasher) if hasher else raw, 1 << 20)
                gz = src.peek(2)[:2] == b"\x1f\x8b"
                stream = gzip.GzipFile(fileobj=src, mode="rb") if gz else src
                total = 0
                while True:
                    b = stream.read(FAST_BLOCK)
                    total += len(b)
                    if total > MAX_TRACE_BYTES:
                        raise _TooLarge()
                    if not b:
                        while src.read(1 << 20):       # hash to the end, whatever gzip left
                            pass
                        self._put(b"")
                        return
                    if not self._put(b):
                        return
        except Exception as e:                          # noqa: BLE001 - handed to the reader
            self._put(e)
        except BaseException:                           # noqa: BLE001 - e.g. KeyboardInterrupt
            self._put(RuntimeError("reader stopped"))
            raise

    def _next(self) -> bytes:
        if self._done:
            return b""
        item = self._q.get()
        if isinstance(item, Exception):
            self._done = True
            raise fastcsv.Reject(f"read error: {item}")
        if not item:
            self._done = True
        return item

    def readline(self) -> bytes:
        """The next line, or its first MAX_HEADER_BYTES + 2 bytes when it is longer (the header's
        cap then refuses it, as in the careful reader).  The unread rest of the buffer starts at
        self._pos (no copy of the buffer per line: a header of many short lines stays linear)."""
        limit = MAX_HEADER_BYTES + 2
        while True:
            pos = self._pos
            k = self._buf.find(b"\n", pos, pos + limit)
            if k >= 0 or len(self._buf) - pos >= limit:
                end = k + 1 if k >= 0 else pos + limit
                self._pos = end
                return self._buf[pos:end]
            b = self._next()
            rest = self._buf[pos:]
            self._buf, self._pos = rest + b, 0
            if not b:
                self._buf = b""
                return rest

    def read_block(self) -> bytes:
        if self._pos < len(self._buf):
            b, self._buf, self._pos = self._buf[self._pos:], b"", 0
            return b
        self._buf, self._pos = b"", 0
        return self._next()

    def close(self) -> None:
        self._stop.set()
        self._thread.join()


class _FastReader:
    """read_trace's fast path: the cache, else the numeric block parsed by traces.fastcsv.  Raises
    fastcsv.Reject whenever it cannot vouch for the input; read_trace then asks _Reader."""

    def __init__(self, path, columns, dtype, voltages: bool, cache: bool):
        self.path = Path(path)
        self.want = None if columns is None else set(columns)
        self.dtype = np.dtype(dtype)
        self.voltages = voltages
        self.cache = cache

    def _load(self, header: list[str]) -> list[tuple[int, str]]:
        return [(j, name) for j, name in enumerate(header)
                if name in REQUIRED_COLUMNS or self.want is None or name in self.want]

    def read(self) -> Trace:
        try:
            regular = stat.S_ISREG(os.stat(self.path).st_mode)
        except OSError:
            raise fastcsv.Reject("unreadable") from None
        if not regular:                       # a device or pipe: read once, by the careful reader
            raise fastcsv.Reject("not a regular file")
        root = _cache.cache_root(self.path) if self.cache else None
        if root is None:
            return self._from_memory()
        for _ in range(2):                    # a second time if the file changed while read
            try:
                digest = _cache.file_digest(self.path)
            except OSError:
                raise fastcsv.Reject("unreadable") from None
            entry = _cache.Entry(root, self.path.name, digest, rules())
            got = self._from_cache(entry)
            if got is not None:
                return got
        raise fastcsv.Reject("file changes while read")

    def _from_cache(self, entry) -> Trace | None:
        """The trace from the entry, parsing and adding the columns it lacks; None when the file
        changed under the reader."""
        info = entry.info()
        have: dict[int, np.ndarray] = {}
        if info is not None:
            header, rows = info["header"], info["rows"]
            for j, _ in self._load(header):
                a = entry.column(j, rows)
                if a is not None:
                    have[j] = a
            parse = [j for j, _ in self._load(header) if j not in have]
            if not parse:
                return self._trace(header, info["meta"], have, entry.digest)
        folder = entry.writable_folder()
        if folder is None:
            return self._from_memory()
        writers: dict[int, _cache.ColumnWriter] = {}

        def sink(j, rows_hint):
            writers[j] = w = _cache.ColumnWriter(folder)
            return w.append

        h = hashlib.sha256()
        try:
            header, meta, rows = self._scan(
                (lambda hdr: [j for j, _ in self._load(hdr)]) if info is None
                else (lambda hdr: parse if hdr == info["header"] else None),
                sink, h, convert=False)
            files = {j: w.finish() for j, w in writers.items()}
        except BaseException as e:
            for w in writers.values():
                w.discard()
            entry.abandon()
            if isinstance(e, OSError):        # writing the cache failed (disk full, ...)
                return self._from_memory()
            raise
        if h.hexdigest() != entry.digest or (info is not None and rows != info["rows"]):
            entry.abandon(files)
            return None
        if not entry.commit({"rows": rows, "header": header, "meta": meta}, files):
            return self._from_memory()
        for j in files:
            a = entry.column(j, rows)
            if a is None:
                return self._from_memory()
            have[j] = a
        return self._trace(header, meta, have, entry.digest)

    def _from_memory(self) -> Trace:
        cols: dict[int, _Column] = {}

        def sink(j, rows_hint):
            cols[j] = c = _Column(self.dtype if j != time_index[0] else np.float64, rows_hint)
            return c.append

        time_index = [None]

        def choose(hdr):
            time_index[0] = hdr.index("t")
            return [j for j, _ in self._load(hdr)]

        header, meta, rows = self._scan(choose, sink, None, convert=True)
        return self._trace(header, meta, {j: c.values() for j, c in cols.items()})

    def _trace(self, header, meta, arrays: dict[int, np.ndarray], digest=None) -> Trace:
        t = None
        columns: dict[str, np.ndarray] = {}
        for j, name in self._load(header):
            a = arrays[j]
            if name == "t":
                t = a
                continue
            if not self.voltages and name in VOLT_COLUMNS:
                continue
            columns[name] = a if a.dtype == self.dtype else a.astype(self.dtype)
        return Trace(t=t, columns=columns, meta=dict(meta), path=str(self.path), digest=digest)

    def _scan(self, choose, sink, hasher, convert: bool):
        """One pass over the file: header, then the numeric block in FAST_BLOCK pieces.  choose(header)
        gives the column indices to parse (None: reject); sink(j) gives the function that takes
        each block's values of column j.  Returns (header, meta, rows)."""
        blocks = _Blocks(self.path, hasher)
        try:
            return self._scan_stream(blocks, choose, sink, convert)
        finally:
            blocks.close()

    def _scan_stream(self, stream, choose, sink, convert: bool):
        def readline() -> str:
            b = stream.readline()
            if b"\r" in b.replace(b"\r\n", b""):
                raise fastcsv.Reject("lone CR in the header")    # a line end to the text reader
            try:
                return b.decode("utf-8")
            except UnicodeDecodeError:
                raise fastcsv.Reject("not UTF-8") from None

        careful = _Reader(self.path, None, np.float64)
        try:
            header, _, meta = careful._header(readline)
        except (TraceError, csv.Error):                  # the careful reader says what it is
            raise fastcsv.Reject("header") from None
        picked = choose(header)
        if picked is None:
            raise fastcsv.Reject("header changed")
        roles = {j: _role(header[j]) for j in picked}
        take = None
        ncol = len(header)
        time_j = header.index("t") if "t" in [header[j] for j in picked] else None
        to = {j: (self.dtype if convert and header[j] != "t" else None) for j in picked}
        rows = 0
        last_t = None
        # one buffer for every block (new large buffers per block would cost page faults):
        # fastcsv's padding, the unfinished line carried over, the block, 16 bytes of slack
        pad = fastcsv.PAD
        work = bytearray(pad + fastcsv.MAX_LINE + FAST_BLOCK + 16)
        carry = 0
        while True:
            block = stream.read_block()
            if block:
                hi = pad + carry + len(block)
                if hi + 16 > len(work):
                    work.extend(bytes(hi + 16 - len(work)))
                work[pad + carry:hi] = block
                cut = work.rfind(b"\n", pad, hi) + 1
                if cut == 0:
                    carry = hi - pad
                    if carry > fastcsv.MAX_LINE:
                        raise fastcsv.Reject("long line")
                    continue
            elif carry:                        # the last line has no line end
                hi = cut = pad + carry + 1
                work[hi - 1] = 10
            else:
                break
            n, cols = fastcsv.parse_region(work, pad, cut, ncol, roles)
            carry = hi - cut
            work[pad:pad + carry] = work[cut:hi]
            if n:
                if any(v is None for v in cols.values()):
                    raise fastcsv.Reject("a column the fast path cannot convert")
                for j, v in cols.items():
                    if roles[j] == fastcsv.VOLT and not (np.abs(v) <= MAX_ABS_VOLTS).all():
                        raise fastcsv.Reject("voltage beyond the limit")
                if time_j is not None:
                    t = cols[time_j]
                    if not _times_ok(t, last_t):
                        raise fastcsv.Reject("time")
                    last_t = float(t[-1])
                if take is None:       # rows the whole file holds, judged by its first block
                    hint = None if stream.size is None else int(stream.size / (cut - pad) * n * 1.05)
                    take = {j: sink(j, hint) for j in picked}
                for j, v in cols.items():
                    take[j](v if to[j] is None else v.astype(to[j], copy=False))
                rows += n
            if not block:
                break
        if rows < 2:
            raise fastcsv.Reject("fewer than 2 samples")
        return header, meta, rows


def read_trace(path, columns: Iterable[str] | None = None, dtype=np.float64, *,
               voltages: bool = True, cache: bool = True) -> Trace:
    """Read and validate an imu-trace v1 file (plain or gzip).

    columns: names of optional/unknown columns to load (default: all); `t` and the six voltages are
    always loaded and validated.  dtype: storage of every column but `t` (which stays float64).
    voltages=False: the six voltages are validated but left out of the Trace (for a reader of the
    truth columns only).  cache=False: neither use nor write the parsed-trace cache
    (traces/cache.py; the environment variable IMU_TRACE_CACHE=off does the same for every read).
    Raises TraceError with file:line on any problem.

    Well-formed files take the fast path (traces/fastcsv.py, then the cache: the columns come back
    as copy-on-write memory maps of the cache's files); anything it cannot vouch for, every error
    included, is read by the careful line-by-line reader, which names the file and line.  Both give
    the same values to the bit.
    """
    _check_size(Path(path))
    try:
        return _FastReader(path, columns, dtype, voltages, cache).read()
    except fastcsv.Reject:
        pass
    tr = _Reader(path, columns, dtype).read()
    if not voltages:
        for name in VOLT_COLUMNS:
            tr.columns.pop(name, None)
    return tr


# ---------------------------------------------------------------------------------------------
# writing
# ---------------------------------------------------------------------------------------------
def _meta_lines(meta: dict[str, str]) -> list[str]:
    out = [MAGIC]
    for key, value in meta.items():
        if key == "notes":
            continue
        if not re.fullmatch(r"[A-Za-z0-9_.\-]+", str(key)):
            raise TraceError(f"bad header key {key!r} (letters, digits, _ . - only)")
        text = str(value)
        if "\n" in text or "\r" in text:
            raise TraceError(f"header value of {key!r} has a line break")
        out.append(f"# {key}: {text}")
    notes = meta.get("notes")
    if notes:
        for line in str(notes).splitlines():
            if _KEY_RE.match(line.strip()):
                raise TraceError(f"note {line!r} would read back as a 'key: value' comment")
            out.append(f"# {line}" if line.strip() else "#")
    return out


class TraceWriter:
    """Streaming writer: open, write(t, columns) chunk by chunk, close.

    `names` fixes the column order (t first, then at least the six voltages).  Gzip output
    (path ending in .gz) has no name and mtime 0 in its header, so the same rows give the same
    bytes for a given zlib.

    The rows go to a temporary file beside the destination, which close() fsyncs and renames over
    it: a failure or an interrupt (an exception inside `with`, or abort()) leaves an existing file
    untouched and no temporary file behind.  A destination that is a symbolic link is refused
    (writing through it would replace a file elsewhere), as is one that is a folder."""

    def __init__(self, path, names: Iterable[str], meta: dict[str, str] | None = None,
                 formats: dict[str, str] | None = None):
        self.path = Path(path)
        self.names = list(names)
        if not self.names or self.names[0] != "t":
            raise TraceError(f"{self.path}: column 't' must come first")
        missing = [c for c in VOLT_COLUMNS if c not in self.names]
        if missing:
            raise TraceError(f"{self.path}: missing column(s) {', '.join(missing)}")
        if len(set(self.names)) != len(self.names):
            raise TraceError(f"{self.path}: repeated column names")
        fmts = {**COLUMN_FORMATS, **(formats or {})}
        self.fmts = [fmts.get(n, DEFAULT_FORMAT) for n in self.names]
        header = _meta_lines(dict(meta or {}))
        if self.path.is_symlink():
            raise TraceError(f"{self.path}: is a symbolic link; not writing through it (remove it "
                             f"or give the real path)")
        if self.path.is_dir():
            raise TraceError(f"{self.path}: is a folder, not a file")
        self._out = self._bin = self._raw = None
        self._tmp = None
        # the temporary file's name is in self._tmp before the file exists (create_beside), so
        # that abort() removes it after an interrupt at any point from its creation on; after
        # __init__, __del__ and `with` do
        try:
            fd = create_beside(self.path, self._note_temporary)
            try:                            # created private: the old file's mode
                mode = stat.S_IMODE(os.stat(self.path).st_mode)      # or the usual one
            except OSError:
                mode = 0o666 & ~UMASK
            try:
                os.fchmod(fd, mode)
            except OSError:
                pass
            raw = self._raw = os.fdopen(fd, "wb")
            if self.path.suffix == ".gz":
                self._bin = gzip.GzipFile(filename="", fileobj=raw, mode="wb", compresslevel=9,
                                          mtime=0)
            else:
                self._bin = raw
            self._out = io.TextIOWrapper(self._bin, encoding="utf-8", newline="\n")
            self._out.write("\n".join(header) + "\n" + ",".join(self.names) + "\n")
        except OSError as e:
            self.abort()
            raise TraceError(f"{self.path}: cannot write: {e.strerror or e}") from None
        except BaseException:
            self.abort()
            raise
        self._last_us = None
        self.rows = 0

    def _note_temporary(self, name) -> None:
        self._tmp = None if name is None else Path(name)

    def write(self, t, columns: dict[str, np.ndarray]) -> None:
        t = np.asarray(t, dtype=np.float64)
        if t.ndim != 1:
            raise TraceError(f"{self.path}: t must be one-dimensional")
        n = len(t)
        if n == 0:
            return
        us = np.rint(t * 1e6)
        if not np.isfinite(us).all():
            raise TraceError(f"{self.path}: non-finite time at row {self.rows + 1}")
        first = self._last_us is None
        d = np.diff(us) if first else np.diff(us, prepend=self._last_us)
        if (d <= 0).any():
            k = int(np.argmax(d <= 0))            # d[k] is the step into chunk row k + first
            raise TraceError(f"{self.path}: time not strictly increasing at 1 us resolution "
                             f"(data row {self.rows + k + first + 1})")
        self._last_us = us[-1]
        cols = []
        for name, fmt in zip(self.names, self.fmts):
            if name == "t":
                cols.append([fmt % v for v in t.tolist()])
                continue
            if name not in columns:
                raise TraceError(f"{self.path}: no data for column {name!r}")
            a = np.asarray(columns[name])
            if a.shape != (n,):
                raise TraceError(f"{self.path}: column {name!r} has shape {a.shape}, "
                                 f"expected ({n},)")
            if a.dtype.kind in "US":
                cols.append(a.tolist())
                continue
            a = a.astype(np.float64)
            finite = np.isfinite(a)
            if name in VOLT_COLUMNS and not finite.all():
                raise TraceError(f"{self.path}: NaN voltage in column {name} at row "
                                 f"{self.rows + int(np.argmax(~finite)) + 1}")
            if name in VOLT_COLUMNS and not (np.abs(a) <= MAX_ABS_VOLTS).all():
                k = int(np.argmax(~(np.abs(a) <= MAX_ABS_VOLTS)))
                raise TraceError(f"{self.path}: voltage {float(a[k])!r} in column {name} at row "
                                 f"{self.rows + k + 1} is not a physical value (beyond "
                                 f"+-{MAX_ABS_VOLTS:g} V)")
            vals = a.tolist()
            if finite.all():
                cols.append([fmt % v for v in vals])
            else:
                cols.append(["" if not math.isfinite(v) else fmt % v for v in vals])
        self._out.write("\n".join(map(",".join, zip(*cols))) + "\n")
        self.rows += n

    def close(self) -> None:
        """Finish the file and rename it over the destination."""
        if self._out is None:
            return
        try:
            self._out.flush()
            if self._bin is not self._raw:
                self._out.close()      # closes the gzip stream (its trailer), not the file
            self._raw.flush()
            os.fsync(self._raw.fileno())
            self._out.close()
            self._raw.close()
            self._out = None
            os.replace(self._tmp, self.path)
            self._tmp = None
        except OSError as e:
            self.abort()
            raise TraceError(f"{self.path}: cannot write: {e.strerror or e}") from None
        except BaseException:
            self.abort()
            raise

    def abort(self) -> None:
        """Drop the temporary file; the destination stays as it was."""
        for f in (getattr(self, "_out", None), getattr(self, "_bin", None),
                  getattr(self, "_raw", None)):
            if f is not None:
                try:
                    f.close()
                except Exception:            # noqa: BLE001 - only cleaning up
                    pass
        self._out = None
        if self._tmp is not None:
            try:
                self._tmp.unlink()
            except OSError:
                pass
            self._tmp = None

    def __del__(self):
        if getattr(self, "_tmp", None) is not None:     # never closed: not a complete file
            self.abort()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
        else:
            self.abort()


def write_trace(path, t, columns: dict[str, np.ndarray], meta: dict[str, str] | None = None,
                formats: dict[str, str] | None = None) -> None:
    """Write a whole trace: `columns` maps name -> array (the six voltages required; other known
    columns in the standard order, unknown ones after them in the order given)."""
    known = [c for c in KNOWN_COLUMNS[1:] if c in columns]
    extra = [c for c in columns if c not in KNOWN_COLUMNS]
    with TraceWriter(path, ["t"] + known + extra, meta, formats) as w:
        w.write(t, columns)
