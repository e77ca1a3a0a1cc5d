"""The frame decoder's reference: the byte-at-a-time scan (bytes.find for the sync pair,
fletcher16 per frame, decode_frame), which firmware/frames.py's column decoder must match."""
from firmware.frames import FRAME_LENGTH, SYNC, _BODY, decode_frame, fletcher16


def decode_stream_ref(data: bytes, times=None):
    """(frames, counts): the list of Frame and the dict of the stream's counts."""
    data = bytes(data)
    n = len(data)
    frames = []
    counts = dict(total_bytes=n, skipped_bytes=0, checksum_errors=0, trailing_bytes=0,
                  missing_frames=0)
    pos = search = 0
    prev = None
    while True:
        j = data.find(SYNC, search)
        if j < 0:
            tail = n - 1 if n > pos and data[-1] == SYNC[0] else n
            counts["skipped_bytes"] += tail - pos
            counts["trailing_bytes"] = n - tail
            break
        if j + FRAME_LENGTH > n:
            counts["skipped_bytes"] += j - pos
            counts["trailing_bytes"] = n - j
            break
        buf = data[j:j + FRAME_LENGTH]
        if fletcher16(buf[_BODY]) != int.from_bytes(buf[FRAME_LENGTH - 2:], "big"):
            counts["checksum_errors"] += 1
            search = j + 1
            continue
        t = float(times[j + FRAME_LENGTH - 1]) if times is not None else None
        fr = decode_frame(buf, offset=j, t=t)
        if prev is not None:
            counts["missing_frames"] += (fr.counter - prev - 1) % 0x10000
        prev = fr.counter
        frames.append(fr)
        counts["skipped_bytes"] += j - pos
        pos = search = j + FRAME_LENGTH
    return frames, counts
