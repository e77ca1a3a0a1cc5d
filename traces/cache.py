"""The parsed-trace cache: a trace's columns as float64 .npy files, memory-mapped on a second read.

Location: a `.cache/` folder beside the trace (traces/standard/robot.csv.gz ->
traces/standard/.cache/robot.csv.gz.<sha256>.<rules>/), or the folder named by the environment
variable IMU_TRACE_CACHE (`off`, `0` or `no` switch the cache off).  Beside the trace, because the
cache is as big as the uncompressed columns (a 3-hour 1 kHz trace: 86 MB per column) and belongs on
the disk the user chose for the data, it goes away with the data, and nothing is shared between
checkouts or users; a read-only folder simply has no cache.

Key: the SHA-256 of the trace file's bytes (hashed on every read; 0.2 s for a 190 MB 3-hour trace)
plus a tag of the validation rules (traces.format.rules(), computed per read).  A size-and-mtime
key would be cheaper but can be fooled: copies and checkouts keep or reset mtimes, and the writer's
fixed formats make a regenerated trace the same size to the byte.  The bytes hashed are the bytes parsed (the reader
hashes while it decompresses), so an entry always holds the columns of exactly its content.

Entry: a folder with entry.json (rows, header, header comments) and c<j>.npy for each column j of
the header that a read has asked for (float64, shape (rows,), uncompressed).  Columns are added as
later reads ask for them.  Every file appears by an atomic rename of a complete, fsync'ed temporary
file; the entry folder itself by renaming a complete temporary folder.  Any problem with the cache
(unwritable folder, disk full, a damaged entry) makes the reader parse the trace as if there were no
cache: the cache is never required.
"""
from __future__ import annotations

import hashlib
import json
import mmap
import os
import re
import shutil
import tempfile
import time
import weakref
from pathlib import Path

import numpy as np

# tempfile makes private files and folders; the cache's get the usual permissions (UMASK)
from emulator.files import UMASK

ENV = "IMU_TRACE_CACHE"
OFF = ("off", "0", "no", "false")
FOLDER = ".cache"
FORMAT = "imu-trace-cache 1"
HASH_BLOCK = 1 << 20
#: temporary files and folders left by a killed reader are removed after this many seconds
STALE_TMP_S = 3600.0
_NPY_HEADER = 128            # numpy pads a 1-d header to 128 bytes for any length (checked)


#: the mapping behind each memory-mapped column, by id (release_rows gives its pages back):
#: (weak reference to the column, mmap, offset of the values, [bytes released so far])
_MAPS: dict[int, tuple] = {}


def mapping(a) -> tuple | None:
    """(mmap, offset, [released]) of a memory-mapped cache column, else None."""
    e = _MAPS.get(id(a))
    return e[1:] if e is not None and e[0]() is a else None


def _map_column(p: Path, rows: int) -> np.ndarray | None:
    """A float64 .npy column of `rows` values, memory-mapped copy-on-write; None when the file is
    not one."""
    with open(p, "rb") as f:
        major, _minor = np.lib.format.read_magic(f)
        read = np.lib.format.read_array_header_1_0 if major == 1 else \
            np.lib.format.read_array_header_2_0
        shape, fortran, dtype = read(f)
        offset = f.tell()
        if shape != (rows,) or fortran or dtype != np.dtype("<f8"):
            return None
        if os.fstat(f.fileno()).st_size < offset + 8 * rows:
            return None
        if rows == 0:
            return np.zeros(0, dtype=np.float64)
        mm = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_COPY)
    a = np.frombuffer(mm, dtype="<f8", count=rows, offset=offset)
    a.flags.writeable = False       # release_rows would drop a write: the columns are read-only
    key = id(a)
    _MAPS[key] = (weakref.ref(a), mm, offset, [0])
    weakref.finalize(a, _MAPS.pop, key, None)
    return a


def release_rows(a: np.ndarray, rows: int, rewind: bool = False) -> None:
    """Give back the memory of the first `rows` values of `a` when it is a memory-mapped cache
    column (its pages are read from the file again if they are used again); anything else is
    left alone.  Long runs call it behind the time they have reached, so the columns of a
    3-hour trace never all sit in memory; each call releases only what the last one did not.
    rewind=True: a pass over the column ahead of the run (a check of every sample) is done and
    the run will read it from the start again, so later calls start over from row 0."""
    entry = mapping(a)
    if entry is None or not hasattr(mmap, "MADV_DONTNEED"):
        return
    mm, offset, done = entry
    end = (offset + 8 * max(0, min(rows, len(a)))) // mmap.PAGESIZE * mmap.PAGESIZE
    start = offset // mmap.PAGESIZE * mmap.PAGESIZE if rewind else done[0]
    if end > start:
        try:
            mm.madvise(mmap.MADV_DONTNEED, start, end - start)
        except (OSError, ValueError):
            return
    done[0] = offset // mmap.PAGESIZE * mmap.PAGESIZE if rewind else max(done[0], end)


def cache_root(trace: Path) -> Path | None:
    """The folder that holds the cache entries of `trace`, or None when the cache is off."""
    env = os.environ.get(ENV, "").strip()
    if env.lower() in OFF:
        return None
    if env:
        return Path(env).expanduser()
    return trace.parent / FOLDER


#: file_digest's answers in this process, by the file's identity and stat including the change
#: time (a run reads its trace twice, the sensors and the truth; a batch or --bench again per run)
_DIGESTS: dict = {}


def file_digest(path: Path) -> str:
    """SHA-256 of the file's bytes (hex); computed again when the file's stat changed."""
    try:
        st = os.stat(path)
        # (st_ctime_ns: any write or utime moves it, and it cannot be set back)
        key = (os.path.realpath(path), st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns,
               st.st_ctime_ns)
    except OSError:
        key = None
    if key is not None and key in _DIGESTS:
        return _DIGESTS[key]
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while True:
            b = f.read(HASH_BLOCK)
            if not b:
                break
            h.update(b)
    if key is not None:
        if len(_DIGESTS) >= 256:
            _DIGESTS.clear()
        _DIGESTS[key] = h.hexdigest()
    return h.hexdigest()


def _npy_header(rows: int) -> bytes:
    import io
    b = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        b, {"descr": np.lib.format.dtype_to_descr(np.dtype("<f8")), "fortran_order": False,
            "shape": (rows,)})
    return b.getvalue()


class ColumnWriter:
    """One column streamed into a temporary .npy file: append(values) ..., then finish(rows)."""

    def __init__(self, folder: Path):
        fd, name = tempfile.mkstemp(prefix=".tmp-", suffix=".npy", dir=folder)
        self.path = Path(name)
        try:
            os.fchmod(fd, 0o666 & ~UMASK)
        except OSError:
            pass
        self.f = os.fdopen(fd, "wb")
        self.f.write(b"\0" * _NPY_HEADER)
        self.rows = 0

    def append(self, values: np.ndarray) -> None:
        v = np.ascontiguousarray(values, dtype="<f8")
        self.f.write(memoryview(v).cast("B"))
        self.rows += len(v)

    def finish(self) -> Path:
        head = _npy_header(self.rows)
        if len(head) != _NPY_HEADER:
            raise OSError("unexpected .npy header size")
        self.f.seek(0)
        self.f.write(head)
        self.f.flush()
        os.fsync(self.f.fileno())
        self.f.close()
        return self.path

    def discard(self) -> None:
        try:
            self.f.close()
        finally:
            _unlink(self.path)


def _unlink(p: Path) -> None:
    try:
        p.unlink()
    except OSError:
        pass


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


class Entry:
    """The cache entry of one trace content: root/<file name>.<sha256>.<rules tag>/."""

    def __init__(self, root: Path, trace_name: str, digest: str, rules: str):
        self.root = root
        self.trace_name = trace_name
        self.digest = digest
        self.rules = rules
        self.folder = root / f"{trace_name}.{digest}.{rules}"

    # -- reading -----------------------------------------------------------------------------
    def info(self) -> dict | None:
        """entry.json when the entry exists and belongs to this content, else None."""
        try:
            info = json.loads((self.folder / "entry.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        if not isinstance(info, dict) or info.get("format") != FORMAT \
                or info.get("sha256") != self.digest or info.get("rules") != self.rules:
            return None
        if not isinstance(info.get("rows"), int) or not isinstance(info.get("header"), list) \
                or not isinstance(info.get("meta"), dict):
            return None
        return info

    def column(self, j: int, rows: int) -> np.ndarray | None:
        """Column j memory-mapped read-only (the file never changes), or None."""
        p = self.folder / f"c{j}.npy"
        try:
            return _map_column(p, rows)
        except Exception:                    # noqa: BLE001 - a damaged file is just not there
            return None

    # -- writing -----------------------------------------------------------------------------
    def writable_folder(self) -> Path | None:
        """Where new column files go: the entry folder when it exists, else a new temporary
        folder beside it (renamed into place by commit).  None when the cache cannot be written."""
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            if self.folder.is_dir():
                probe = tempfile.mkstemp(prefix=".tmp-", dir=self.folder)
                os.close(probe[0])
                _unlink(Path(probe[1]))
                self._new = None
                return self.folder
            self._new = Path(tempfile.mkdtemp(prefix=".tmp-", dir=self.root))
            os.chmod(self._new, 0o777 & ~UMASK)
            return self._new
        except OSError:
            return None

    def commit(self, info: dict, files: dict[int, Path]) -> bool:
        """Move the finished column files (and, for a new entry, entry.json and the folder) into
        place.  False when that failed; the reader then keeps the data it has."""
        try:
            if self._new is None:
                for j, p in files.items():
                    os.replace(p, self.folder / f"c{j}.npy")
                _fsync_dir(self.folder)
                return True
            folder = self._new
            for j, p in files.items():
                os.replace(p, folder / f"c{j}.npy")
            text = json.dumps({"format": FORMAT, "sha256": self.digest, "rules": self.rules,
                               "source": self.trace_name, **info}, indent=1)
            with open(folder / "entry.json", "w", encoding="utf-8") as f:
                f.write(text + "\n")
                f.flush()
                os.fsync(f.fileno())
            _fsync_dir(folder)
            try:
                os.rename(folder, self.folder)
            except OSError:
                # another reader made the entry first: use theirs, add our columns to it
                if self.info() is None:
                    raise
                for j in files:
                    src = folder / f"c{j}.npy"
                    if not (self.folder / f"c{j}.npy").exists():
                        os.replace(src, self.folder / f"c{j}.npy")
                shutil.rmtree(folder, ignore_errors=True)
            _fsync_dir(self.root)
            self._clean()
            return True
        except OSError:
            self.abandon(files)
            return False

    def abandon(self, files: dict[int, Path] | None = None) -> None:
        for p in (files or {}).values():
            _unlink(p)
        if getattr(self, "_new", None) is not None:
            shutil.rmtree(self._new, ignore_errors=True)

    def _clean(self) -> None:
        """Best effort: drop older entries of the same trace name (only beside the trace, where
        the name identifies the file) and temporary leftovers of killed readers."""
        now = time.time()
        try:
            names = list(os.scandir(self.root)) + list(os.scandir(self.folder))
        except OSError:
            return
        local = os.environ.get(ENV, "").strip() == ""
        mine = re.compile(re.escape(self.trace_name) + r"\.[0-9a-f]{64}\.[0-9a-f]+")
        for d in names:
            try:
                if d.name.startswith(".tmp-"):
                    if now - d.stat(follow_symlinks=False).st_mtime > STALE_TMP_S:
                        if d.is_dir(follow_symlinks=False):
                            shutil.rmtree(d.path, ignore_errors=True)
                        else:
                            os.unlink(d.path)
                elif local and d.name != self.folder.name and mine.fullmatch(d.name) \
                        and d.is_dir(follow_symlinks=False):
                    shutil.rmtree(d.path, ignore_errors=True)
            except OSError:
                pass
