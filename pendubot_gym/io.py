"""Atomic file output: a result is either wholly written or not at all."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

__all__ = ["atomic_path", "check_output_folder", "check_writable", "write_json_atomic"]

#: Virtual file systems: what is "written" there is a request to the kernel.
VIRTUAL = ("/proc", "/sys")


def check_writable(path: str | os.PathLike, suffix: str | None = None) -> Path:
    """``path`` as a Path if :class:`atomic_path` can write a file there, else a
    ValueError that says why, to call before the work whose result goes there.

    Refused: a name that does not end in ``suffix`` (e.g. ``".json"``; any case), an
    existing folder or other non-regular file (a device such as ``/dev/null``), a path
    under a file or under ``/proc`` or ``/sys``, and a folder in which no file can be
    created (tried with a temporary file in the nearest existing folder, removed at
    once). Missing folders are not created here (``atomic_path`` creates them).
    """
    p = Path(path)
    if suffix is not None and p.suffix.lower() != suffix.lower():
        raise ValueError(f"{p}: the file written is {suffix}, so the name must end in {suffix}")
    full = Path(os.path.abspath(p))
    if any(full == Path(v) or Path(v) in full.parents for v in VIRTUAL):
        raise ValueError(f"{p} is under {full.parts[0]}{full.parts[1]}, a virtual file system")
    if p.is_dir():
        raise ValueError(f"{p} is a folder: give a file name (ending in {suffix or 'a suffix'})")
    if p.exists() and not p.is_file():
        raise ValueError(f"{p} exists and is not a regular file: choose another path")
    folder = full.parent
    while not folder.exists():
        folder = folder.parent
    if not folder.is_dir():
        raise ValueError(f"{p} is under {folder}, which is a file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".check.", suffix=".tmp", dir=folder)
    except OSError as e:
        raise ValueError(f"{p}: no file can be created in {folder} ({e.strerror})") from None
    os.close(fd)
    os.unlink(probe)
    return p


class atomic_path:
    """Context manager yielding a temporary path in the target's folder, renamed on success.

    >>> with atomic_path("out/results.json") as tmp:
    ...     Path(tmp).write_text("{}")
    """

    def __init__(self, path: str | os.PathLike, suffix: str = "") -> None:
        self.path = Path(path)
        self.suffix = suffix or self.path.suffix

    def __enter__(self) -> Path:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(
            prefix=f".{self.path.name}.", suffix=self.suffix + ".tmp", dir=self.path.parent
        )
        os.close(fd)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the usual permissions
        self.tmp = Path(tmp)
        return self.tmp

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            os.replace(self.tmp, self.path)
        else:
            self.tmp.unlink(missing_ok=True)


def check_output_folder(folder, names, option: str = "--out") -> Path:
    """``folder`` as a Path if each file of ``names`` (file names with their suffixes)
    can be written into it (:func:`check_writable`), else a ValueError whose message
    starts with the command-line ``option`` that gave the folder."""
    if not folder:
        raise ValueError(f"{option} must name a folder")
    for name in names:
        try:
            check_writable(Path(folder) / name, Path(name).suffix)
        except ValueError as e:
            raise ValueError(f"{option}: {e}; choose another folder") from None
    return Path(folder)


def write_json_atomic(path: str | os.PathLike, data: Any) -> Path:
    """Write ``data`` as indented JSON to ``path`` atomically; returns the path."""
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(data, f, indent=2, allow_nan=False)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
    return Path(path)
