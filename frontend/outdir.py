"""An output folder written all or nothing: the files go into a temporary folder beside it, which
replaces the folder only when every file is complete, so the previous run's files stay until then
and a failure, Ctrl-C or a late error leaves them as they were.

    with OutputFolder(Path("out")) as folder:     # checked and locked before the run
        ...run...
        write_files(folder.staging)               # every file into the temporary folder
        folder.commit()                           # then swapped in whole

Refused (OutputError, before anything runs): a path that is a symlink or a file; an existing folder
that is not empty and holds no MARKER (it was not made by a run: replacing it would delete what the
user keeps there); a folder another run is writing into (an flock on a lock file beside it, so a
killed run never leaves a stale lock).
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

from emulator.files import UMASK, create_beside

#: the file that marks a folder as a run's output (so a later run may replace it whole)
MARKER = ".c31-imu-run"


class OutputError(Exception):
    """The output folder cannot be used (the message names it and why)."""


def lock(lock_path: Path, where: str) -> int:
    """An exclusive flock on `lock_path` (made if missing), as an open descriptor to close when
    done; OutputError naming `where` when another process holds it.  The kernel drops it when
    the process dies, so a killed run leaves no stale lock."""
    import fcntl
    fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o666 & ~UMASK)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise OutputError(f"{where}: another run is writing into it") from None
    return fd


class OutputFolder:
    def __init__(self, path: Path | str, what: str = "--out"):
        self.path = Path(path)
        self.what = what
        self.staging: Path | None = None
        self._lock_fd: int | None = None
        p = self.path
        where = f"{what} {p}"
        if p.is_symlink():
            raise OutputError(f"{where}: is a symbolic link (not followed; give the folder itself)")
        if p.exists() and not p.is_dir():
            raise OutputError(f"{where}: is a file, not a folder")
        if p.is_dir():
            try:
                names = [e.name for e in os.scandir(p)]
            except OSError as e:
                raise OutputError(f"{where}: {e.strerror or e}") from None
            if names and MARKER not in names:
                raise OutputError(f"{where}: a folder that a run did not make (no {MARKER} in it) "
                                  f"and not empty: refusing to replace it")
        parent = p.parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
            self._lock(parent / f".{p.name}.lock")
            # (its name noted before it exists: close() removes it after any interrupt)
            create_beside(p, self._note_staging, folder=True)
            os.chmod(self.staging, 0o777 & ~UMASK)
        except OSError as e:
            self.close()
            raise OutputError(f"{where}: cannot write there: {e.strerror or e}") from None
        except BaseException:
            self.close()
            raise

    def _note_staging(self, name) -> None:
        self.staging = None if name is None else Path(name)

    def _lock(self, lock_path: Path) -> None:
        self._lock_fd = lock(lock_path, f"{self.what} {self.path}")

    def commit(self) -> None:
        """Put the staged files in place of the folder (the old one is removed after)."""
        assert self.staging is not None, "commit after close"
        (self.staging / MARKER).write_text("results of a c31-imu run; the next run into this "
                                           "folder replaces it whole\n", encoding="utf-8")
        p = self.path
        old = [None]                        # the old folder goes to old[0]/d, then away
        try:
            if p.is_dir():
                create_beside(p, lambda name: old.__setitem__(0, name), tag="old", folder=True)
                os.rename(p, os.path.join(old[0], "d"))
            os.rename(self.staging, p)
            self.staging = None
        finally:
            if old[0] is not None:
                d = os.path.join(old[0], "d")
                if os.path.isdir(d) and not os.path.lexists(p):
                    os.rename(d, p)         # stopped between the two renames: the old one back
                shutil.rmtree(old[0], ignore_errors=True)

    def close(self) -> None:
        """Remove what was staged but not committed and release the lock."""
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None

    def __enter__(self) -> "OutputFolder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
