"""The fast path of the imu-trace reader: the numeric block of a well-formed file, parsed in numpy.

`parse_region(work, lo, hi, ncol, roles)` (or `parse_lines(buf, ncol, roles)` for bytes) takes
whole data lines (each ending in b"\\n") and returns float64 columns, or raises Reject when it
cannot vouch for the input; the careful reader
(traces.format._Reader) then reads the file and either succeeds or names the file and line of the
problem.  The fast path never produces an error message of its own, so every message stays the
careful reader's.

Why not np.loadtxt: its float conversion calls the correctly rounded strtod for every field, about
0.4 us per field on the project's machines (8 us per 18-column row), which puts a 3-hour 1 kHz trace
at over a minute.  Instead:

- The lines are split with vectorised byte comparisons: the separators of a block of n lines must
  be exactly n newlines and n * (ncol - 1) commas with every ncol-th separator a newline, which is
  csv's field count check when the block has no quote character (checked first).
- Each field is loaded as one or two 8-byte words (little-endian; the field's last byte is the top
  byte of the last word) and classified byte-parallel (SWAR: digit, '.', sign) with arithmetic
  that has no carries between bytes for ASCII input.
- A field of the form [+-]digits[.digits] with at most 16 characters is the integer m of its
  digits over 10**k (k digits after the point).  With a point there are at most 15 digits, so m
  and 10**k (k <= 15 < 23) are exact doubles and the IEEE quotient m / 10**k is the correctly
  rounded value of the decimal, which is exactly what Python's float(text) returns (Clinger's
  fast path: W. D. Clinger, "How to Read Floating Point Numbers Accurately", PLDI 1990).  Without
  a point k = 0 and the value is the correctly rounded conversion of the integer m < 10**16.
  '-0.000' gives -0.0, as float() does.
- Any other non-empty field (exponents, 'nan', spaces, long digit strings) is converted with
  Python's float(), as the careful reader does (numpy's str -> float cast calls it too).

Roles: TIME and VOLT fields may not be empty or fail to convert (the careful reader reports those);
OPTIONAL fields may be empty or blank (NaN); UNKNOWN fields may be empty (NaN) but must all be
numbers (otherwise the careful reader keeps the column as text).  A column of a role other than
TIME/VOLT whose content the fast path cannot convert comes back as None; the caller decides.
"""
from __future__ import annotations

import math

import numpy as np

TIME, VOLT, OPTIONAL, UNKNOWN = "time", "volt", "optional", "unknown"

#: part of the cache key (traces.format.RULES): change it when the parser's results could change
VERSION = 1

#: csv.field_size_limit() default; a longer line might hold a field csv refuses
MAX_LINE = 131072


class Reject(Exception):
    """The fast path cannot vouch for this input (the careful reader decides)."""


class FieldCount(Reject):
    """A line of the block does not have the header's number of fields (or is empty)."""


_u = np.uint64
_H = _u(0x8080808080808080)
_LOW7 = _u(0x7F7F7F7F7F7F7F7F)
_ZEROS = _u(0x3030303030303030)          # '0' in every byte
_ADD46 = _u(0x4646464646464646)          # b + 0x46 >= 0x80 iff b >= ':' (0x3A)
_DOT = _u(0x2E2E2E2E2E2E2E2E)
_ZERO0 = _u(0x30)                        # '0' in byte 0
_M8 = _u(0x000000FF000000FF)
_MUL1 = _u(100 + (1000000 << 32))
_MUL2 = _u(1 + (10000 << 32))
_FF = _u(0xFF)
_TEN = _u(10)
_S = {n: _u(n) for n in (1, 3, 7, 8, 16, 32, 56, 63, 64)}
_ALL = _u((1 << 64) - 1)
#: _FIELD[l]: the top l bytes of a word (a field of l <= 8 bytes ending at the word's last byte)
_FIELD = np.array([0] + [((1 << 64) - 1) ^ ((1 << (8 * (8 - l))) - 1) for l in range(1, 9)],
                  dtype=np.uint64)
#: _FIRST[l]: the high bit of that field's first byte (byte 8 - l); 0 for an empty field
_FIRST = np.array([0] + [0x80 << (8 * (8 - l)) for l in range(1, 9)], dtype=np.uint64)
#: _SHIFT[l]: bits to shift the word right to bring the field's first byte to byte 0
_SHIFT = np.array([0] + [8 * (8 - l) for l in range(1, 9)], dtype=np.uint64)
_P10F = np.array([float(10 ** k) for k in range(17)])      # exact doubles (10**k, k <= 22)
_E8 = _u(10 ** 8)
PAD = 16                                                  # bytes before a block (2 words)


def _zero_bytes(y):
    """High bit of every byte of y that is 0x00 (exact: no carry crosses a byte)."""
    return ~(((y & _LOW7) + _LOW7) | y | _LOW7) & _H


def _classify(x, length):
    """The top `length` bytes (0..8) of the words x as a field; the other bytes count as '0'.

    Returns (the bytes with every non-digit replaced by '0', high bits of the non-digit bytes, of
    the '.' bytes, the field's first byte)."""
    fm = _FIELD[length]
    xd = (x & fm) | (_ZEROS & ~fm)
    nondig = (~((xd | _H) - _ZEROS) | (xd + _ADD46)) & _H     # b < '0' or b > '9' (ASCII b)
    dot = _zero_bytes(xd ^ _DOT)
    full = (nondig >> _S[7]) * _FF
    first = (xd >> _SHIFT[length]) & _FF
    return (xd & ~full) | (_ZEROS & full), nondig, dot, first


def _digits(v):
    """The 8 digit values (0..9) in the bytes of each word (first byte most significant) as an
    integer."""
    v = v * _TEN + (v >> _S[8])
    return (((v & _M8) * _MUL1) + (((v >> _S[16]) & _M8) * _MUL2)) >> _S[32]


def _masks(dot):
    """For a word's '.' (high bit of its byte b, or 0): the bits of the bytes before b, after b."""
    low = dot >> _S[7]                                        # lowest bit of byte b
    before = low - (low != 0)
    return before, ~(before | (low * _FF))


def _byte_of(dot):
    """Byte index b of a single high bit 2**(8b + 7) (exact: a power of two converts exactly)."""
    e = (dot.astype(np.float64).view(np.int64) >> 52) - 1023     # 8b + 7
    return e >> 3


def _decimal_fields(lo, hi, length):
    """Values of fields of up to 16 bytes: lo holds each field's last 8 bytes, hi the 8 before (None
    when no field is longer than 8).  Returns (float64 values, mask of the fields the fast rule
    converted exactly)."""
    if hi is None:
        xz, nondig, dot, first = _classify(lo, length)
        minus = first == 45
        sign = (minus | (first == 43)) & (length > 0)
        bad = nondig & ~dot & ~(_FIRST[length] * sign)
        has_dot = dot != 0
        ok = (length <= 8) & (bad == 0) & ((dot & (dot - _S[1])) == 0) \
            & (length > has_dot.view(np.uint8) + sign.view(np.uint8))
        before, after = _masks(dot)
        m = _digits(((xz & after) | ((xz & before) << _S[8]) | _ZERO0) - _ZEROS)
        k = np.where(has_dot, 7 - _byte_of(dot), 0)
    else:
        llo = np.minimum(length, 8)
        lhi = np.clip(length - 8, 0, 8)
        zl, ndl, dotl, fl = _classify(lo, llo)
        zh, ndh, doth, fh = _classify(hi, lhi)
        long_ = lhi > 0
        first = np.where(long_, fh, fl)
        minus = first == 45
        sign = (minus | (first == 43)) & (length > 0)
        sign_lo = _FIRST[llo] * (sign & ~long_)
        sign_hi = _FIRST[lhi] * (sign & long_)
        bad = (ndl & ~dotl & ~sign_lo) | (ndh & ~doth & ~sign_hi)
        in_lo = dotl != 0
        in_hi = doth != 0
        ok = (length <= 16) & (bad == 0) & ((dotl & (dotl - _S[1])) == 0) \
            & ((doth & (doth - _S[1])) == 0) & ~(in_lo & in_hi) \
            & (length > (in_lo | in_hi).view(np.uint8) + sign.view(np.uint8))
        # close the gap of the '.': the digits before it move one byte towards the end, across
        # the two words when the '.' is in the last 8 bytes
        bl, al = _masks(dotl)
        bh, ah = _masks(doth)
        lo2 = np.where(in_lo, (zl & al) | ((zl & bl) << _S[8]) | (zh >> _S[56]), zl)
        hi2 = np.where(in_lo, zh << _S[8], (zh & ah) | ((zh & bh) << _S[8])) | _ZERO0
        m = _digits(hi2 - _ZEROS) * _E8 + _digits(lo2 - _ZEROS)
        k = np.where(in_lo, 7 - _byte_of(dotl), np.where(in_hi, 15 - _byte_of(doth), 0))
    v = m.astype(np.float64) / _P10F[k]
    return np.where(minus, -v, v), ok


def _field_word(x, length):
    """The top `length` bytes (0..8) of the words x, the other bytes '0'; and the bit offset of
    the field's first byte (64 for an empty field: numpy shifts by 64 give 0)."""
    shift = ((8 - length) << 3).view(np.uint64)
    return ((x ^ _ZEROS) & (_ALL << shift)) ^ _ZEROS, shift


def _unsign(x, shift):
    """Replace a leading '-' or '+' (the byte at `shift`) by '0': (word, minus)."""
    first = (x >> shift) & _FF
    minus = first == 45
    sign = minus | (first == 43)
    x += ((_u(0x30) - first) << shift) * sign
    return x, minus, sign


def _nondigits(x):
    """High bits of the bytes of x that are not ASCII digits (x all ASCII)."""
    return (~((x | _H) - _ZEROS) | (x + _ADD46)) & _H


def _fixed_fields(lo, hi, length, k):
    """_decimal_fields for columns whose fields all have their '.' k digits from the end (k per
    column, broadcast over the rows: the writer's fixed formats), with about half the operations.
    A field that does not fit that layout comes back not ok (the caller tries _decimal_fields).
    lo, hi, length: (columns, rows); k: (columns, 1), 0 <= k <= 7 (the '.' is in the last word);
    hi None when no field is longer than 8 bytes."""
    sk = (8 * (7 - k)).astype(np.uint64)                   # bit offset of the '.' byte
    low = _u(1) << sk
    before = low - _u(1)                                    # bytes before the '.'
    after = ~(before | (low * _FF))                         # bytes after it
    if hi is None:
        xl, shift = _field_word(lo, length)
        ok = ((xl >> sk) & _FF) == 0x2E
        xl ^= _u(0x1E) << sk                                # '.' -> '0'
        xl, minus, sign = _unsign(xl, shift)
        ok &= _nondigits(xl) == 0
        xl -= _ZEROS                                        # digit values (no borrow if ok)
        m = _digits((xl & after) | ((xl & before) << _S[8]))
    else:
        long_ = length > 8
        xl, shl = _field_word(lo, np.minimum(length, 8))
        xh, shh = _field_word(hi, np.clip(length - 8, 0, 8))
        ok = ((xl >> sk) & _FF) == 0x2E
        xl ^= _u(0x1E) << sk
        # the sign is the first byte of the field: in hi when the field is longer than 8
        xh, mh, sh = _unsign(xh, shh)
        xl, ml, sl = _unsign(xl, np.where(long_, _S[64], shl))
        minus = mh | ml
        sign = sh | sl
        ok &= (_nondigits(xl) | _nondigits(xh)) == 0
        xl -= _ZEROS
        xh -= _ZEROS
        m = _digits(xh << _S[8]) * _E8 \
            + _digits((xl & after) | ((xl & before) << _S[8]) | (xh >> _S[56]))
    if (k == 0).any():                                      # '5.': a digit before the '.'
        ok &= length > 1 + sign.view(np.uint8)
    v = m.astype(np.float64) / _P10F[k]
    np.negative(v, out=v, where=minus)
    return v, ok


def _plain(work: bytearray, lo: int, hi: int) -> bool:
    """Check work[lo:hi] for what csv reads differently or the byte rules cannot take: a quote,
    a NUL or a non-ASCII byte (Reject).  False when it holds a CR (CRLF is normalised, a lone CR
    rejected, on a copy)."""
    if work.find(b'"', lo, hi) >= 0 or work.find(b"\x00", lo, hi) >= 0 \
            or int(np.frombuffer(work, np.uint8, hi - lo, lo).max()) >= 128:
        raise Reject("quote, NUL or non-ASCII byte")
    return work.find(b"\r", lo, hi) < 0


def drop_blank_lines(buf: bytes) -> bytes | None:
    """The block without its empty lines (csv skips them), or None when it has none.  Only asked
    after parse_block found the field count wrong: searching every block for them would cost more
    than the rest of the check."""
    if b"\n\n" not in buf and not buf.startswith(b"\n"):
        return None
    while b"\n\n" in buf:
        buf = buf.replace(b"\n\n", b"\n")
    return buf[1:] if buf.startswith(b"\n") else buf


def _dot_digits(field: bytes) -> int:
    d = field.rfind(b".")
    return -1 if d < 0 else len(field) - 1 - d


def parse_block(work: bytearray, lo: int, hi: int, ncol: int,
                roles: dict[int, str]) -> tuple[int, dict]:
    """Rows of the block work[lo:hi] (whole lines, each ending in b"\\n", no CR; lo >= PAD and at
    least 16 bytes of work after hi, whatever they hold: fields are read as the 8-byte words around
    them and the bytes outside a field are never used): (row count, {column index: float64 values,
    or None when the fast path cannot convert an OPTIONAL/UNKNOWN column}).  Raises Reject for
    anything else it cannot vouch for."""
    if hi == lo:
        return 0, {j: np.empty(0) for j in roles}
    c = np.frombuffer(work, np.uint8, hi - lo, lo)
    sep = np.flatnonzero((c == 44) | (c == 10))
    n = len(sep) // ncol
    if n == 0 or len(sep) != n * ncol or sep[-1] != hi - lo - 1:
        raise FieldCount
    # the csv field count: every line has ncol - 1 commas, then its newline
    if not (c[sep].reshape(n, ncol) == _pattern(ncol)).all():
        raise FieldCount
    del c
    sep += lo                                              # offsets in work from here on
    ends = sep.reshape(n, ncol).T                          # ends[j]: the separator after field j
    line_end = ends[-1]
    if int(line_end[0]) - lo > MAX_LINE or (n > 1 and int(np.diff(line_end).max()) > MAX_LINE):
        raise Reject("long line")
    words = np.frombuffer(work, dtype="<u8", count=(hi + 16) // 8)
    words1 = words[1:]

    def load(at):
        """The 8 bytes at each byte offset `at` of work, as little-endian words."""
        q = at >> 3
        o = ((at & 7) << 3).view(np.uint64)
        return (words[q] >> o) | ((words1[q] << _S[1]) << (_S[63] - o))

    cols = np.fromiter(roles, dtype=np.int64, count=len(roles))
    end = ends[cols]                                       # (columns, rows)
    start = ends[np.where(cols > 0, cols - 1, ncol - 1)] + 1
    for i in np.flatnonzero(cols == 0).tolist():          # field 0 starts its line
        start[i, 0] = lo
        start[i, 1:] = line_end[:-1] + 1
    length = end - start
    # each column's layout from its first field: digits after the '.', or -1
    k = np.array([_dot_digits(work[s:e]) for s, e in zip(start[:, 0].tolist(),
                                                          end[:, 0].tolist())])
    longest = length.max(axis=1)
    narrow = longest <= 8
    fixed = (k >= 0) & (k <= 7) & (longest <= 16)
    values = np.empty(end.shape)
    ok = np.empty(end.shape, dtype=bool)
    for sel, two in ((fixed & narrow, False), (fixed & ~narrow, True), (~fixed, None)):
        idx = np.flatnonzero(sel)
        if len(idx) == 0:
            continue
        e = end[idx]
        ln = length[idx]
        if two is None:                                    # the general rule
            v, good = _decimal_fields(load(e - 8), load(e - 16) if longest[idx].max() > 8
                                      else None, ln)
        else:
            v, good = _fixed_fields(load(e - 8), load(e - 16) if two else None, ln,
                                    k[idx, None])
        values[idx] = v
        ok[idx] = good
    bad = ~ok
    if bad.any():
        retry = bad & (length > 0) & fixed[:, None]        # off the column's layout: general rule
        if retry.any():
            i, r = np.nonzero(retry)
            e = end[i, r]
            ln = length[i, r]
            v, good = _decimal_fields(load(e - 8), load(e - 16) if ln.max() > 8 else None, ln)
            values[i, r] = v
            ok[i, r] = good
            bad = ~ok
    out = {}
    for i, j in enumerate(cols.tolist()):
        role = roles[j]
        col = values[i]
        if bad[i].any():
            empty = length[i] == 0
            if role in (TIME, VOLT) and empty.any():
                raise Reject("empty required field")
            try:
                for r in np.flatnonzero(bad[i] & ~empty).tolist():
                    s = work[start[i, r]:end[i, r]].decode("ascii")
                    if not s.strip():
                        if role != OPTIONAL:
                            raise ValueError(s)
                        col[r] = math.nan
                    else:
                        col[r] = float(s)
            except ValueError:
                if role in (TIME, VOLT):
                    raise Reject(f"bad number in column {j}") from None
                out[j] = None
                continue
            col[empty] = math.nan
        out[j] = col
    volts = [i for i, j in enumerate(cols.tolist()) if roles[j] == VOLT and out[j] is not None]
    if volts and not np.isfinite(values[volts]).all():
        raise Reject("NaN voltage")
    return n, out


_PATTERNS: dict[int, np.ndarray] = {}


def _pattern(ncol: int) -> np.ndarray:
    """The separators of one line: ncol - 1 commas, then the newline."""
    p = _PATTERNS.get(ncol)
    if p is None:
        p = _PATTERNS[ncol] = np.array([44] * (ncol - 1) + [10], dtype=np.uint8)
    return p


def parse_region(work: bytearray, lo: int, hi: int, ncol: int,
                 roles: dict[int, str]) -> tuple[int, dict]:
    """parse_block of whole lines as read (work[lo:hi], padded as parse_block says): CRLF and
    empty lines are taken as csv takes them (on a copy; the writer makes neither)."""
    if hi <= lo:                       # nothing left, e.g. a block of blank lines only
        return 0, {}
    if not _plain(work, lo, hi):
        text = bytes(work[lo:hi]).replace(b"\r\n", b"\n")
        if b"\r" in text:
            raise Reject("lone CR")                        # a line end to csv
        return parse_lines(text, ncol, roles)
    try:
        return parse_block(work, lo, hi, ncol, roles)
    except FieldCount:
        fixed = drop_blank_lines(bytes(work[lo:hi]))
        if fixed is None:
            raise
    return parse_lines(fixed, ncol, roles)


def parse_lines(buf: bytes, ncol: int, roles: dict[int, str]) -> tuple[int, dict]:
    """parse_region of a bytes block of whole lines."""
    work = bytearray(PAD) + buf + bytearray(16)
    return parse_region(work, PAD, PAD + len(buf), ncol, roles)
