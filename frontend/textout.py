"""Fast, exact text for the front end's long outputs (serial.csv, leds.csv, golden files): numpy
builds the lines, byte for byte what Python's own formatting gives.

    fixed_ns(times)                 # float seconds -> int64 nanoseconds, as "{:.9f}" rounds them
    fixed9_strings(times)           # ["0.049739583", ...] ("{:.9f}".format of each)
    csv_lines([fixed9(t), ",", ints(u), ",", ints(b)])   # bytes of the lines, "\n" after each

A part is a separator (str), `ints(array)` (non-negative integers in decimal), `fixed9(array)`
(seconds with 9 decimals) or `labels(names, index)` (names[index] on each line).  A run of hours writes millions of lines: this is what keeps that to
seconds (one Python format call per value would be most of the run's time).
"""
from __future__ import annotations

import numpy as np

#: lines built per block (bounds the temporary arrays: a few hundred bytes per line in all)
BLOCK_LINES = 1 << 16
_P10 = 10 ** np.arange(20, dtype=np.uint64)


def _seconds(times) -> np.ndarray:
    """times as float64 seconds, or ValueError when one is not finite or is negative."""
    t = np.asarray(times, dtype=np.float64)
    if t.size and not (np.all(np.isfinite(t)) and t.min() >= 0):
        raise ValueError("fixed_ns: times must be finite and >= 0")
    return t


def fixed_ns(times) -> np.ndarray:
    """The integer n with "{:.9f}".format(t) == n / 10^9 written out, for each t >= 0.

    t x 10^9 in float64 is within half an ulp of the exact product (an ulp is below 2^-8 up to
    2^44 ns, 4.8 hours), so rounding it to an integer is the exact decimal rounding unless its
    fraction lies within half an ulp of one half; those few (within a whole ulp: a margin, and
    anything past 2^44 ns) are rounded exactly from the float's own ratio, as "{:.9f}" does: to
    the nearest, a tie to the even one (a tie needs a dyadic time, e.g. 2^-10 s)."""
    t = _seconds(times)
    x = t * 1e9
    n = np.rint(x)
    frac = x - np.floor(x)
    doubt = (np.abs(frac - 0.5) <= np.spacing(x)) | (x >= 2.0 ** 44)
    out = n.astype(np.int64)
    for i, v in zip(np.flatnonzero(doubt).tolist(), t[doubt].tolist()):
        num, den = v.as_integer_ratio()
        q, r = divmod(num * 1_000_000_000, den)
        out[i] = q + (2 * r > den or 2 * r == den and q & 1)
    return out


def fixed9_strings(times) -> list[str]:
    """"{:.9f}".format(t) for each t (>= 0), built from fixed_ns."""
    ns = fixed_ns(times)
    return [f"{v // 1_000_000_000}.{v % 1_000_000_000:09d}" for v in ns.tolist()]


class _Part:
    __slots__ = ("kind", "values")

    def __init__(self, kind: str, values):
        self.kind = kind
        self.values = values


def ints(values) -> _Part:
    """A column of non-negative integers, in decimal (converted a block at a time)."""
    v = np.asarray(values)
    if v.size and v.min() < 0:
        raise ValueError("ints: values must be >= 0")
    return _Part("int", v)


def labels(names, index) -> _Part:
    """A column of text chosen per line: names[index[i]] (ASCII names)."""
    idx = np.asarray(index)
    if idx.dtype.kind not in "iu":          # (an integer index is kept as it is: no copy)
        idx = idx.astype(np.int64)
    table = [str(n).encode("ascii") for n in names]
    if idx.size and (idx.min() < 0 or idx.max() >= len(table)):
        raise ValueError("labels: index out of range")
    return _Part("label", (table, idx))


def fixed9(times) -> _Part:
    """A column of seconds written as "{:.9f}" (fixed_ns a block at a time: a long file's
    column is not converted whole)."""
    return _Part("fixed9", _seconds(times))


def _digits(v: np.ndarray, min_width: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(chars, mask): each value's decimal digits right-aligned in a (n, width) uint8 matrix and
    which cells hold a digit (at least min_width of them: leading zeros up to it)."""
    n = v.shape[0]
    width = max(min_width, len(str(int(v.max()))) if n else 1)
    chars = np.empty((n, width), dtype=np.uint8)
    q = v
    ten = np.uint64(10)
    for k in range(width - 1, -1, -1):                   # by a scalar: numpy's fast division
        q, chars[:, k] = np.divmod(q, ten)
    chars += 48
    if width == min_width:
        return chars, np.ones((n, width), dtype=bool)    # every cell: leading zeros included
    ndig = np.ones(n, dtype=np.int64)
    for k in range(1, width):
        ndig += v >= _P10[k]
    ndig = np.maximum(ndig, min_width)
    mask = np.arange(width)[None, :] >= (width - ndig)[:, None]
    return chars, mask


def csv_lines(parts) -> bytes:
    """The lines made of `parts` (see the module docstring), each ending in "\\n"."""
    return b"".join(csv_blocks(parts))


def csv_blocks(parts):
    """csv_lines as a sequence of byte blocks of at most BLOCK_LINES lines each (to write a long
    file without holding it whole)."""
    parts = [p if isinstance(p, _Part) else _Part("sep", str(p).encode("ascii")) for p in parts]
    cols = [p for p in parts if p.kind != "sep"]
    if not cols:
        raise ValueError("csv_lines: no column")
    def rows(p):
        return len(p.values[1]) if p.kind == "label" else len(p.values)
    n = rows(cols[0])
    if any(rows(p) != n for p in cols):
        raise ValueError("csv_lines: columns of different lengths")
    for lo in range(0, n, BLOCK_LINES):
        hi = min(n, lo + BLOCK_LINES)
        m = hi - lo
        chars, masks = [], []
        for p in parts:
            if p.kind == "sep":
                sep = np.frombuffer(p.values, dtype=np.uint8)
                chars.append(np.broadcast_to(sep, (m, len(sep))))
                masks.append(np.ones((m, len(sep)), dtype=bool))
            elif p.kind == "label":
                table, idx = p.values
                width = max(1, max(len(t) for t in table))
                mat = np.zeros((len(table), width), dtype=np.uint8)
                lens = np.zeros(len(table), dtype=np.int64)
                for k, t in enumerate(table):
                    mat[k, :len(t)] = np.frombuffer(t, dtype=np.uint8)
                    lens[k] = len(t)
                sel = idx[lo:hi]
                chars.append(mat[sel])
                masks.append(np.arange(width)[None, :] < lens[sel][:, None])
            elif p.kind == "int":
                c, k = _digits(p.values[lo:hi].astype(np.uint64))
                chars.append(c)
                masks.append(k)
            else:                                        # fixed9: seconds, ".", 9 decimals
                v = fixed_ns(p.values[lo:hi]).astype(np.uint64)
                c, k = _digits(v // np.uint64(10 ** 9))
                chars.append(c)
                masks.append(k)
                chars.append(np.full((m, 1), ord("."), dtype=np.uint8))
                masks.append(np.ones((m, 1), dtype=bool))
                c, k = _digits(v % np.uint64(10 ** 9), min_width=9)
                chars.append(c[:, -9:])
                masks.append(np.ones((m, 9), dtype=bool))
        chars.append(np.full((m, 1), ord("\n"), dtype=np.uint8))
        masks.append(np.ones((m, 1), dtype=bool))
        block = np.hstack(chars)
        keep = np.hstack(masks)
        yield block[keep].tobytes()
