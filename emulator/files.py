"""Files and folders written beside their destination and renamed into place, so that a reader
sees the old one or the new one, never a part, and an interrupt leaves nothing behind.

Ctrl-C is raised between any two bytecodes, also inside tempfile.mkstemp after it made the file
and before it returns the name: a caller never learns of that file and cannot remove it.  Here
the random name is handed to the caller before the file (or folder) exists (create_beside), so
a caller that keeps it and removes it on any exception leaves none behind.  The image writer,
the firmware build, the trace writer and the output folders use these.
"""
from __future__ import annotations

import contextlib
import errno
import os


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


#: the process's umask, read once at import (os.umask can only be read by setting it): the mode
#: new files and folders get where the writers set it themselves
UMASK = _umask()
#: random names tried before giving up (our choice: a random 64-bit name is free at the first try
#: but for another writer's file or a folder full of them)
TEMPORARY_NAME_TRIES = 10000
#: os.open's flag for a file without newline translation (Windows; 0 elsewhere)
O_BINARY = getattr(os, "O_BINARY", 0)


def create_beside(path, note, tag: str = "tmp", folder: bool = False) -> int | None:
    """A new private file (0o600; a folder, 0o700, when `folder`) with a random name
    `.NAME.RANDOM.TAG` beside `path`, with `note(name)` called before it exists and
    `note(None)` when that name turns out to be somebody else's.  The file's descriptor (None
    for a folder); OSError reaches the caller."""
    path = os.fspath(path)
    parent = os.path.dirname(os.path.abspath(path))
    base = os.path.basename(path)
    for _ in range(TEMPORARY_NAME_TRIES):
        name = os.path.join(parent, f".{base}.{os.urandom(8).hex()}.{tag}")
        note(name)
        try:
            if folder:
                os.mkdir(name, 0o700)
                return None
            return os.open(name, os.O_WRONLY | os.O_CREAT | os.O_EXCL | O_BINARY, 0o600)
        except FileExistsError:
            note(None)                      # somebody else's: not ours to remove
    raise FileExistsError(errno.EEXIST, "no free temporary name", parent)


@contextlib.contextmanager
def replacing(path, mode: int | None = None):
    """A binary file to write in place of `path`: a temporary file beside it (create_beside),
    renamed over `path` (with `mode`, default 0o666 less the umask) when the `with` body ends
    normally, else removed (a symlink at `path` is replaced, not followed).  OSError reaches the
    caller."""
    path = os.fspath(path)
    tmp = [None]
    try:
        fd = create_beside(path, lambda name: tmp.__setitem__(0, name))
        with os.fdopen(fd, "wb") as f:
            yield f
        os.chmod(tmp[0], 0o666 & ~UMASK if mode is None else mode)
        os.replace(tmp[0], path)
        tmp[0] = None
    finally:
        if tmp[0] is not None:
            try:
                os.unlink(tmp[0])
            except OSError:
                pass
