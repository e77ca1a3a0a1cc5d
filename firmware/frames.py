"""The IMU's serial frame (UART 1, 9600 bd 8N1): encoder, decoder with resynchronisation.

Layout (all multi-byte fields big-endian, i.e. most significant byte sent first; the sync bytes,
length, status bits and scale factors come from firmware/constants.asm, documented in
firmware/README.md):

    offset size  field
     0     2     sync FRAME_SYNC0 FRAME_SYNC1 (0xA5 0x5A)
     2     2     frame counter, uint16 (= tick / FRAME_DIVISOR, wraps at 65536)
     4     2     status word, uint16 (ST_* bits)
     6     2x3   roll, pitch, yaw            int16, 1/FRAME_ANGLE_PER_DEG deg (yaw in [-180, 180))
    12     2x3   roll, pitch, yaw rates      int16, 1/FRAME_RATE_PER_DPS deg/s (eq. 4 rates)
    18     2x3   acceleration surge/sway/heave int16, 1/FRAME_ACC_PER_MPS2 m/s^2 (gravity removed)
    24     2x3   velocity surge/sway/heave   int16, 1/FRAME_VEL_PER_MPS m/s
    30     2x3   position surge/sway/heave   int16, 1/FRAME_POS_PER_M m
    36     2     Fletcher-16 of bytes 2..35: sum1 = sum of bytes mod 255, sum2 = sum of the running
                 sum1 values mod 255 (both start at 0); sent sum2 first, then sum1

The compass frame (FRAME_SYNC1_COMPASS 0x5C, FRAME_LENGTH_COMPASS 40 bytes), sent once the
firmware has heard a compass word: the same 36 bytes, then at 36 the compass heading of the
last well-formed word (int16, 1/FRAME_ANGLE_PER_DEG deg, [-180, 180)), then the Fletcher-16 of
bytes 2..37.  Without a compass it is never sent.

A field is floor(value * scale + 0.5) (C3x FIX is a floor, SPRU031 13-99: so the firmware adds
0.5 then FIXes), clipped to -32768..32767; a clipped field sets ST_SATURATED.

`decode_stream` scans for the sync pair, checks the checksum, and on a bad checksum resumes the
scan one byte after that sync (so a frame starting inside garbage is found); every input byte is
accounted for: in a good frame, skipped, or trailing (an incomplete frame at the end).
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from firmware.constants import read_constants

_C = read_constants()

FRAME_LENGTH: int = _C["FRAME_LENGTH"]
FRAME_DIVISOR: int = _C["FRAME_DIVISOR"]
SYNC = bytes([_C["FRAME_SYNC0"], _C["FRAME_SYNC1"]])
FRAME_LENGTH_COMPASS: int = _C["FRAME_LENGTH_COMPASS"]
SYNC_COMPASS = bytes([_C["FRAME_SYNC0"], _C["FRAME_SYNC1_COMPASS"]])
#: second sync byte -> frame length
LENGTHS = {SYNC[1]: FRAME_LENGTH, SYNC_COMPASS[1]: FRAME_LENGTH_COMPASS}
TICK_HZ: int = _C["TICK_HZ"]

ST_CALIBRATING: int = _C["ST_CALIBRATING"]
ST_ACC_STATIC: int = _C["ST_ACC_STATIC"]
ST_GYRO_STATIC: int = _C["ST_GYRO_STATIC"]
ST_STATIC_CHANNEL: tuple = tuple(_C[n] for n in ("ST_STATIC_ACC_X", "ST_STATIC_ACC_Y",
                                                  "ST_STATIC_ACC_Z", "ST_STATIC_GYRO_X",
                                                  "ST_STATIC_GYRO_Y", "ST_STATIC_GYRO_Z"))
ST_ADC_OTR: int = _C["ST_ADC_OTR"]
ST_UART2_OVERRUN: int = _C["ST_UART2_OVERRUN"]
ST_ACC_LIMITED: int = _C["ST_ACC_LIMITED"]
ST_SATURATED: int = _C["ST_SATURATED"]
ST_COMPASS_VALID: int = _C["ST_COMPASS_VALID"]
ST_COMPASS_REJECTED: int = _C["ST_COMPASS_REJECTED"]
ST_COMPASS_LOST: int = _C["ST_COMPASS_LOST"]

#: the 15 scaled fields in frame order, with their scale (LSB per unit) and unit
FIELDS: tuple = tuple(
    (name, _C[scale], unit) for name, scale, unit in (
        ("roll", "FRAME_ANGLE_PER_DEG", "deg"),
        ("pitch", "FRAME_ANGLE_PER_DEG", "deg"),
        ("yaw", "FRAME_ANGLE_PER_DEG", "deg"),
        ("roll_rate", "FRAME_RATE_PER_DPS", "deg/s"),
        ("pitch_rate", "FRAME_RATE_PER_DPS", "deg/s"),
        ("yaw_rate", "FRAME_RATE_PER_DPS", "deg/s"),
        ("acc_surge", "FRAME_ACC_PER_MPS2", "m/s^2"),
        ("acc_sway", "FRAME_ACC_PER_MPS2", "m/s^2"),
        ("acc_heave", "FRAME_ACC_PER_MPS2", "m/s^2"),
        ("vel_surge", "FRAME_VEL_PER_MPS", "m/s"),
        ("vel_sway", "FRAME_VEL_PER_MPS", "m/s"),
        ("vel_heave", "FRAME_VEL_PER_MPS", "m/s"),
        ("pos_surge", "FRAME_POS_PER_M", "m"),
        ("pos_sway", "FRAME_POS_PER_M", "m"),
        ("pos_heave", "FRAME_POS_PER_M", "m"),
    ))
FIELD_NAMES: tuple = tuple(f[0] for f in FIELDS)
_BODY = slice(2, FRAME_LENGTH - 2)      # the checksummed bytes
assert 6 + 2 * len(FIELDS) + 2 == FRAME_LENGTH, "constants.asm FRAME_LENGTH vs the field list"


class FrameError(ValueError):
    """A frame that cannot be encoded or decoded (message says which field or byte)."""


def fletcher16(data: bytes) -> int:
    """Fletcher-16 (sum2 << 8 | sum1), both sums mod 255, starting at 0."""
    s1 = s2 = 0
    for b in data:
        s1 = (s1 + b) % 255
        s2 = (s2 + s1) % 255
    return (s2 << 8) | s1


@dataclass(frozen=True)
class Frame:
    """One decoded frame: values in physical units (deg, deg/s, m/s^2, m/s, m)."""
    counter: int
    status: int
    roll: float
    pitch: float
    yaw: float
    roll_rate: float
    pitch_rate: float
    yaw_rate: float
    acc_surge: float
    acc_sway: float
    acc_heave: float
    vel_surge: float
    vel_sway: float
    vel_heave: float
    pos_surge: float
    pos_sway: float
    pos_heave: float
    offset: int = -1            # byte offset of the first sync byte in the decoded stream
    t: float | None = None      # time of the frame's last byte (when times were given)
    compass: float | None = None  # the compass frame's compass heading (deg); None: plain frame

    @property
    def calibrating(self) -> bool:
        return bool(self.status & ST_CALIBRATING)

    @property
    def acc_static(self) -> bool:
        return bool(self.status & ST_ACC_STATIC)

    @property
    def gyro_static(self) -> bool:
        return bool(self.status & ST_GYRO_STATIC)

    @property
    def channel_static(self) -> tuple:
        """Static flags of acc_x, acc_y, acc_z, gyro_x, gyro_y, gyro_z."""
        return tuple(bool(self.status & m) for m in ST_STATIC_CHANNEL)

    @property
    def adc_out_of_range(self) -> bool:
        return bool(self.status & ST_ADC_OTR)

    @property
    def uart2_overrun(self) -> bool:
        return bool(self.status & ST_UART2_OVERRUN)

    @property
    def acc_limited(self) -> bool:
        return bool(self.status & ST_ACC_LIMITED)

    @property
    def saturated(self) -> bool:
        return bool(self.status & ST_SATURATED)

    def values(self) -> dict:
        return {name: getattr(self, name) for name in FIELD_NAMES}


def _get(fields, name):
    if isinstance(fields, dict):
        if name not in fields:
            raise FrameError(f"encode_frame: missing field {name!r}")
        return fields[name]
    return getattr(fields, name)


def scale_field(value: float, scale: float) -> tuple[int, bool]:
    """floor(value * scale + 0.5) clipped to int16; returns (int, clipped)."""
    x = float(value) * scale + 0.5
    if math.isnan(x):
        raise FrameError("encode_frame: NaN value")
    if x >= 32767.0:
        return 32767, x >= 32768.0
    if x < -32768.0:
        return -32768, True
    return math.floor(x), False


def encode_frame(fields) -> bytes:
    """Encode one frame from a dict (or a Frame) with `counter`, `status` and the FIELD_NAMES in
    physical units, and `compass` (deg) for a compass frame (absent or None: a plain frame).
    ST_SATURATED is added to the status when a field is clipped."""
    counter = int(_get(fields, "counter"))
    status = int(_get(fields, "status"))
    if not 0 <= counter <= 0xFFFF:
        raise FrameError(f"encode_frame: counter {counter} outside 0..65535")
    if not 0 <= status <= 0xFFFF:
        raise FrameError(f"encode_frame: status {status} outside 0..65535")
    body = bytearray()
    sat = False
    for name, scale, _unit in FIELDS:
        try:
            q, clipped = scale_field(_get(fields, name), scale)
        except FrameError as exc:
            raise FrameError(f"{exc} in field {name!r}") from None
        sat |= clipped
        body += (q & 0xFFFF).to_bytes(2, "big")
    compass = fields.get("compass") if isinstance(fields, dict) else getattr(fields, "compass",
                                                                             None)
    sync = SYNC
    if compass is not None:
        try:
            q, clipped = scale_field(compass, FIELDS[0][1])
        except FrameError as exc:
            raise FrameError(f"{exc} in field 'compass'") from None
        sat |= clipped
        body += (q & 0xFFFF).to_bytes(2, "big")
        sync = SYNC_COMPASS
    if sat:
        status |= ST_SATURATED
    out = bytearray(sync) + counter.to_bytes(2, "big") + status.to_bytes(2, "big") + body
    out += fletcher16(out[2:]).to_bytes(2, "big")
    return bytes(out)


def decode_frame(buf: bytes, offset: int = -1, t: float | None = None) -> Frame:
    """Decode exactly one frame (plain or compass); FrameError on wrong length, sync or checksum."""
    if len(buf) < 2 or buf[0] != SYNC[0] or buf[1] not in LENGTHS:
        raise FrameError(f"frame at offset {offset}: no sync bytes")
    length = LENGTHS[buf[1]]
    if len(buf) != length:
        raise FrameError(f"frame at offset {offset}: {len(buf)} bytes, expected {length}")
    want = fletcher16(buf[2:length - 2])
    got = int.from_bytes(buf[length - 2:], "big")
    if want != got:
        raise FrameError(f"frame at offset {offset}: checksum 0x{got:04X}, computed 0x{want:04X}")
    vals = {}
    for i, (name, scale, _unit) in enumerate(FIELDS):
        q = int.from_bytes(buf[6 + 2 * i: 8 + 2 * i], "big", signed=True)
        vals[name] = q / scale
    compass = None
    if length == FRAME_LENGTH_COMPASS:
        compass = int.from_bytes(buf[36:38], "big", signed=True) / FIELDS[0][1]
    return Frame(counter=int.from_bytes(buf[2:4], "big"), status=int.from_bytes(buf[4:6], "big"),
                 offset=offset, t=t, compass=compass, **vals)


class DecodedStream(Sequence):
    """The good frames of a stream (a sequence of Frame), plus what happened to every other byte:
    skipped_bytes (not in any good frame: garbage, and the bytes of frames with a bad checksum),
    checksum_errors (sync pairs whose frame failed the checksum), trailing_bytes (an incomplete
    frame at the end), missing_frames (counter gaps between consecutive good frames).
    Always: frame_bytes + skipped_bytes + trailing_bytes == total_bytes, frame_bytes the bytes
    of the good frames (FRAME_LENGTH each, FRAME_LENGTH_COMPASS for a compass frame).

    The frames are held as columns (`column(name)`: "counter", "status", "offset", "t",
    "compass" (NaN in a plain frame) or a field name, as numpy arrays), so hours of frames cost
    arrays, not objects; indexing and iteration give Frame objects."""

    def __init__(self, offsets=(), counters=(), statuses=(), values=None, times=None,
                 compass=None):
        self._offset = np.asarray(offsets, dtype=np.int64)
        self._counter = np.asarray(counters, dtype=np.int64)
        self._status = np.asarray(statuses, dtype=np.int64)
        n = len(self._offset)
        self._values = {name: np.asarray(values[name], dtype=np.float64) if values else
                        np.zeros(n) for name in FIELD_NAMES}
        self._t = None if times is None else np.asarray(times, dtype=np.float64)
        self._compass = (np.full(n, np.nan) if compass is None else
                         np.asarray(compass, dtype=np.float64))
        self.total_bytes = 0
        self.skipped_bytes = 0
        self.checksum_errors = 0
        self.trailing_bytes = 0
        self.missing_frames = 0

    def __len__(self) -> int:
        return len(self._offset)

    def column(self, name: str) -> np.ndarray:
        if name == "offset":
            return self._offset
        if name == "counter":
            return self._counter
        if name == "status":
            return self._status
        if name == "t":
            return self._t if self._t is not None else np.full(len(self), np.nan)
        if name == "compass":
            return self._compass
        return self._values[name]

    @property
    def frame_bytes(self) -> int:
        """Bytes in the good frames."""
        return int(len(self) * FRAME_LENGTH +
                   np.count_nonzero(np.isfinite(self._compass)) *
                   (FRAME_LENGTH_COMPASS - FRAME_LENGTH))

    def __getitem__(self, k):
        if isinstance(k, slice):
            out = DecodedStream(self._offset[k], self._counter[k], self._status[k],
                                {n: v[k] for n, v in self._values.items()},
                                None if self._t is None else self._t[k], self._compass[k])
            return out
        if k < 0:
            k += len(self)
        if not 0 <= k < len(self):
            raise IndexError("frame index out of range")
        return Frame(counter=int(self._counter[k]), status=int(self._status[k]),
                     offset=int(self._offset[k]),
                     t=None if self._t is None else float(self._t[k]),
                     compass=None if not math.isfinite(self._compass[k]) else
                     float(self._compass[k]),
                     **{n: float(v[k]) for n, v in self._values.items()})

    def __iter__(self):
        for k in range(len(self)):
            yield self[k]

    def __eq__(self, other) -> bool:
        if isinstance(other, (list, tuple, DecodedStream)):
            return list(self) == list(other)
        return NotImplemented

    def summary(self) -> str:
        return (f"{len(self)} frames, {self.checksum_errors} checksum errors, "
                f"{self.skipped_bytes} bytes skipped, {self.trailing_bytes} trailing, "
                f"{self.missing_frames} frames missing by counter")


def _checksums_ok(arr: np.ndarray, starts: np.ndarray, length: int = FRAME_LENGTH) -> np.ndarray:
    """Whether the frame of `length` bytes at each start has a good Fletcher-16 (fletcher16 on
    the columns: sum1 is the bytes' sum, sum2 the sum of the running sums, i.e. of byte i weighted
    by n - i, mod 255)."""
    ok = np.zeros(len(starts), dtype=bool)
    nb = length - 4
    weights = np.arange(nb, 0, -1, dtype=np.int64)
    for lo in range(0, len(starts), 1 << 16):
        st = starts[lo:lo + (1 << 16)]
        body = arr[st[:, None] + np.arange(2, length - 2)[None, :]].astype(np.int64)
        s1 = body.sum(axis=1) % 255
        s2 = (body * weights).sum(axis=1) % 255
        sent = (arr[st + length - 2].astype(np.int64) << 8) | arr[st + length - 1]
        ok[lo:lo + len(st)] = ((s2 << 8) | s1) == sent
    return ok


def decode_stream(data: bytes, times=None) -> DecodedStream:
    """Decode a byte stream; `times` (optional, one per byte) stamps each frame with the time of
    its last byte.  Resynchronises after garbage; counts, never silently drops, bad data.

    The scan: find the next sync pair at or after the search position; an incomplete frame there
    ends the stream (trailing bytes); a bad checksum counts and the search resumes one byte after
    that sync; a good frame is taken and the search resumes after it.  The sync pairs and their
    checksums are found with numpy, the walk over them is the same decisions in order."""
    data = bytes(data)
    n = len(data)
    if times is not None:
        times = np.asarray(times, dtype=np.float64)
        if times.shape != (n,):
            raise FrameError(f"decode_stream: {len(times)} times for {n} bytes")
    arr = np.frombuffer(data, dtype=np.uint8)
    cand = np.flatnonzero((arr[:-1] == SYNC[0]) & ((arr[1:] == SYNC[1]) |
                                                   (arr[1:] == SYNC_COMPASS[1]))) \
        if n > 1 else np.zeros(0, dtype=np.int64)
    lengths = np.where(arr[cand + 1] == SYNC[1], FRAME_LENGTH, FRAME_LENGTH_COMPASS) \
        if len(cand) else np.zeros(0, dtype=np.int64)
    good = np.zeros(len(cand), dtype=bool)
    for length in (FRAME_LENGTH, FRAME_LENGTH_COMPASS):
        sel = np.flatnonzero((lengths == length) & (cand + length <= n))
        good[sel] = _checksums_ok(arr, cand[sel], length)
    cl, gl, ll = cand.tolist(), good.tolist(), lengths.tolist()
    taken, taken_len = [], []
    errors = skipped = trailing = 0
    pos = 0                          # first byte not yet accounted for
    i, m = 0, len(cl)
    while True:
        if i >= m:
            # an incomplete sync pair may start on the last byte
            tail = n - 1 if n > pos and data[-1] == SYNC[0] else n
            skipped += tail - pos
            trailing = n - tail
            break
        j = cl[i]
        if j + ll[i] > n:
            skipped += j - pos
            trailing = n - j
            break
        if not gl[i]:
            errors += 1
            i += 1
            continue
        taken.append(j)
        taken_len.append(ll[i])
        skipped += j - pos
        pos = j + ll[i]
        i += 1
        while i < m and cl[i] < pos:        # sync pairs inside the frame are not looked at
            i += 1
    st = np.asarray(taken, dtype=np.int64)
    counters = (arr[st + 2].astype(np.int64) << 8) | arr[st + 3]
    statuses = (arr[st + 4].astype(np.int64) << 8) | arr[st + 5]
    values = {}
    for k, (name, scale, _unit) in enumerate(FIELDS):
        q = (arr[st + 6 + 2 * k].astype(np.int64) << 8) | arr[st + 7 + 2 * k]
        q = np.where(q >= 0x8000, q - 0x10000, q)
        values[name] = q.astype(np.float64) / scale
    tl = np.asarray(taken_len, dtype=np.int64)
    comp = np.full(len(st), np.nan)
    cs = st[tl == FRAME_LENGTH_COMPASS]
    if len(cs):
        q = (arr[cs + 36].astype(np.int64) << 8) | arr[cs + 37]
        comp[tl == FRAME_LENGTH_COMPASS] = np.where(q >= 0x8000, q - 0x10000, q) / FIELDS[0][1]
    out = DecodedStream(st, counters, statuses, values,
                        None if times is None else times[st + tl - 1], comp)
    out.total_bytes = n
    out.skipped_bytes = skipped
    out.checksum_errors = errors
    out.trailing_bytes = trailing
    if len(st) > 1:
        out.missing_frames = int(((counters[1:] - counters[:-1] - 1) % 0x10000).sum())
    return out


# --------------------------------------------------------------------------------------------
# from the model's per-tick results to frames
# --------------------------------------------------------------------------------------------
def status_words(res: dict) -> np.ndarray:
    """Per-tick status word (the sticky bits for that tick alone; ST_SATURATED not included)."""
    n = len(res["roll"])
    st = np.zeros(n, dtype=np.int64)
    st |= np.where(res["calibrating"], ST_CALIBRATING, 0)
    st |= np.where(res["acc_static"], ST_ACC_STATIC, 0)
    st |= np.where(res["gyro_static"], ST_GYRO_STATIC, 0)
    for i, m in enumerate(ST_STATIC_CHANNEL):
        st |= np.where(res["static"][:, i], m, 0)
    st |= np.where(res["otr"], ST_ADC_OTR, 0)
    st |= np.where(res["uart2_overrun"], ST_UART2_OVERRUN, 0)
    st |= np.where(res["acc_limited"], ST_ACC_LIMITED, 0)
    bits = res.get("compass_bits")
    if bits is not None:
        st |= np.where(bits & 1, ST_COMPASS_VALID, 0)
        st |= np.where(bits & 2, ST_COMPASS_REJECTED, 0)
        st |= np.where(bits & 4, ST_COMPASS_LOST, 0)
    return st


_STICKY = ST_ADC_OTR | ST_UART2_OVERRUN | ST_ACC_LIMITED | ST_COMPASS_VALID | ST_COMPASS_REJECTED


def frames_from_model(res: dict, divisor: int = FRAME_DIVISOR) -> list[bytes]:
    """Frames after ticks 0, divisor, 2 divisor, ...; sticky bits cover the ticks since the
    previous frame (tick 0 alone for the first)."""
    st = res["status"]
    n = len(st)
    cols = {name: np.asarray(res[name]) for name in ("roll", "pitch", "yaw", "roll_rate",
                                                     "pitch_rate", "yaw_rate")}
    for i, axis in enumerate(("surge", "sway", "heave")):
        cols["acc_" + axis] = res["acc"][:, i]
        cols["vel_" + axis] = res["vel"][:, i]
        cols["pos_" + axis] = res["pos"][:, i]
    lists = {k: v.tolist() for k, v in cols.items()}
    stl = st.tolist()
    seen = res.get("compass_seen")
    seen = seen.tolist() if seen is not None else [False] * n
    heading = res["compass"].tolist() if "compass" in res else [0.0] * n
    out = []
    for k in range(0, n, divisor):
        sticky = 0
        for j in range(max(0, k - divisor + 1), k + 1):
            sticky |= stl[j]
        status = (stl[k] & ~_STICKY) | (sticky & _STICKY)
        rec = {name: lists[name][k] for name in FIELD_NAMES}
        rec["counter"] = (k // divisor) & 0xFFFF
        rec["status"] = status
        if seen[k]:
            rec["compass"] = heading[k]
        out.append(encode_frame(rec))
    return out


def frame_ticks(frames_list) -> np.ndarray:
    """The tick after which each frame was built: its 16-bit counter unwrapped (assuming fewer
    than 65536 frames go missing between two decoded frames) times FRAME_DIVISOR."""
    if isinstance(frames_list, DecodedStream):
        c = frames_list.column("counter")
    else:
        c = np.asarray([fr.counter for fr in frames_list], dtype=np.int64)
    wraps = np.concatenate([[0], np.cumsum(c[1:] < c[:-1])]) if len(c) else c
    return (wraps * 0x10000 + c) * FRAME_DIVISOR
