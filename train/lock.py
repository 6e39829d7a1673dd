"""The lock on a run folder: one writer at a time.

A run holds an OS advisory lock (``fcntl.flock``) on ``<run>/.lock`` for its whole
life; a second run into the same folder is refused with a ValueError that names
the holder's process id. The OS releases the lock when its process ends, however
it ends (a ``kill -9`` too), so a killed run never blocks its own resume. On a
system without ``fcntl`` (Windows) runs are not locked.
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path

#: The POSIX file locks (None where there are none: Windows).
fcntl = importlib.import_module("fcntl") if os.name == "posix" else None

__all__ = ["LOCK_NAME", "RunLock"]

#: The lock file in a run folder.
LOCK_NAME = ".lock"


class RunLock:
    """The exclusive lock on the run folder ``run_dir`` (which must exist), as a
    context manager: ``with RunLock(out): ...``. Taking it fails at once, with a
    ValueError, if another process (or another ``RunLock`` of this one) holds it."""

    def __init__(self, run_dir: str | os.PathLike) -> None:
        self.path = Path(run_dir) / LOCK_NAME
        self._fd: int | None = None

    def acquire(self) -> None:
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                holder = os.read(fd, 64).decode(errors="replace").strip() or "?"
                os.close(fd)
                raise ValueError(
                    f"{self.path.parent} is in use by another run (process {holder}): "
                    "wait for it to end, or give another --out"
                ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the file releases the lock
            self._fd = None

    def __enter__(self) -> RunLock:
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()
