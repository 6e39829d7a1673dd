"""A run's checkpoints, each written as one unit: complete, or not there at all.

A checkpoint is a folder ``checkpoints/<step>/`` (the step zero-padded to 12 digits)
holding the files of the model's state at that step (``model.zip``,
``replay_buffer.pkl``, ``vecnormalize.pkl``, as the run has them) and ``state.json``,
which names each of those files with its size and SHA-256 (its ``files``) beside
the run's own entries (``num_timesteps``, ...). It is written as
``checkpoints/.partial-<step>-*/``, every file flushed to disk, and only then renamed
to its step's name, an atomic switch: a process killed at any moment leaves either
the complete folder or a partial one, never a checkpoint whose files are of
different steps. ``checkpoint`` in the run folder is then switched (also
atomically) to a symbolic link to it, for the readers of ``checkpoint/model.zip``,
and the older checkpoints are removed.

The run's checkpoint is its complete folder of the highest step
(:func:`latest_checkpoint`; a ``checkpoint/`` folder of a run written before these
folders counts too), so a run killed between the switch and the link resumes from
the newest one. :func:`clean` removes what a killed writer left: partial folders,
older checkpoints, temporary files (``.*.tmp``) of the run's atomic writes.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

__all__ = [
    "CHECKPOINTS",
    "LINK",
    "STATE",
    "checkpoint_step",
    "clean",
    "latest_checkpoint",
    "read_state",
    "verify",
    "write_checkpoint",
]

logger = logging.getLogger(__name__)

#: The folder of a run's checkpoints, one subfolder each.
CHECKPOINTS = "checkpoints"
#: The link to the run's checkpoint (a folder in runs written before the checkpoints).
LINK = "checkpoint"
#: The file written last into a checkpoint: the run's state and the files' manifest.
STATE = "state.json"
_PARTIAL = ".partial-"


def _name(step: int) -> str:
    return f"{int(step):012d}"


def checkpoint_step(folder: Path) -> int | None:
    """The step of a complete checkpoint folder's name, None for any other name."""
    name = Path(folder).name
    return int(name) if name.isdigit() else None


def latest_checkpoint(run_dir: Path) -> Path | None:
    """The run's checkpoint: its complete folder of the highest step (a legacy
    ``checkpoint/`` folder with a ``state.json`` counts, at its step), None if none."""
    run_dir = Path(run_dir)
    found = {}
    root = run_dir / CHECKPOINTS
    if root.is_dir():
        for folder in root.iterdir():
            step = checkpoint_step(folder)
            if step is not None and (folder / STATE).is_file():
                found[step] = folder
    legacy = run_dir / LINK
    if legacy.is_dir() and not legacy.is_symlink() and (legacy / STATE).is_file():
        step = int(read_state(legacy).get("num_timesteps", -1))
        found.setdefault(step, legacy)
    return found[max(found)] if found else None


def read_state(folder: Path) -> dict:
    """A checkpoint's ``state.json``."""
    return json.loads((Path(folder) / STATE).read_text(encoding="utf-8"))


def verify(folder: Path) -> dict:
    """The ``state.json`` of the checkpoint ``folder``, once each file it names has
    its recorded size and SHA-256; a ValueError names the first that has not (a
    truncated or damaged copy). A legacy checkpoint (no manifest) is not checked."""
    state = read_state(folder)
    for name, expected in state.get("files", {}).items():
        path = Path(folder) / name
        if not path.is_file():
            raise ValueError(f"checkpoint {folder} is damaged: {name} is missing")
        size = path.stat().st_size
        if size != expected["bytes"] or _sha256(path) != expected["sha256"]:
            raise ValueError(
                f"checkpoint {folder} is damaged: {name} has {size} bytes, not the "
                f"{expected['bytes']} it was written with (truncated or changed since); "
                "put back a complete copy of the folder, or start the run again in a new --out"
            )
    return state


def write_checkpoint(
    run_dir: Path, step: int, files: dict[str, Callable[[Path], None]], state: dict
) -> Path:
    """Write the checkpoint of ``step`` as one unit and make it the run's: each
    ``files[name](path)`` writes its file into a partial folder, then ``state.json``
    (``state`` with ``num_timesteps`` and the files' manifest), then the folder is
    renamed to its step's name and ``checkpoint`` is linked to it; older checkpoints
    are removed. A step that has its checkpoint already keeps it (the model at a step
    is the one checkpointed there). Returns the checkpoint's folder. An error while
    writing (a full disk) removes the partial folder and leaves the run's checkpoint
    as it was."""
    root = Path(run_dir) / CHECKPOINTS
    final = root / _name(step)
    if (final / STATE).is_file():
        return final
    root.mkdir(parents=True, exist_ok=True)
    partial = Path(tempfile.mkdtemp(prefix=f"{_PARTIAL}{_name(step)}-", dir=root))
    try:
        manifest = {}
        for name, write in files.items():
            _write_file(partial / name, write)
            manifest[name] = {
                "bytes": (partial / name).stat().st_size,
                "sha256": _sha256(partial / name),
            }
        body = json.dumps(dict(state, num_timesteps=int(step), files=manifest), indent=2)
        _write_file(partial / STATE, lambda p: Path(p).write_text(body + "\n", encoding="utf-8"))
        _fsync_dir(partial)
        os.rename(partial, final)  # the switch: the checkpoint is complete from here on
        _fsync_dir(root)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    _point_link(Path(run_dir), final)
    _remove_older(root, step)
    return final


def clean(run_dir: Path) -> None:
    """Remove what a killed writer left in ``run_dir``: partial checkpoint folders,
    checkpoints older than the run's, and temporary files of atomic writes
    (``.*.tmp``, in the folder and its ``monitor/``). Only for the run holding the
    folder's lock (:mod:`train.lock`): another writer's files in flight look alike."""
    run_dir = Path(run_dir)
    root = run_dir / CHECKPOINTS
    latest = latest_checkpoint(run_dir)
    if root.is_dir():
        for folder in root.iterdir():
            if folder.name.startswith(_PARTIAL):
                logger.info("removing the partial checkpoint %s", folder)
                shutil.rmtree(folder, ignore_errors=True)
        if latest is not None and latest.parent == root:
            _remove_older(root, checkpoint_step(latest))
    for folder in (run_dir, run_dir / "monitor"):
        if folder.is_dir():
            for tmp in folder.glob(".*.tmp"):
                if tmp.is_file() or tmp.is_symlink():
                    tmp.unlink(missing_ok=True)
    if latest is not None and latest.parent == root:
        _point_link(run_dir, latest)  # a kill between the switch and the link


def _write_file(path: Path, write: Callable[[Path], None]) -> None:
    """``write(path)``, then the file flushed to disk (a checkpoint is complete only
    once its files are on disk, not in the page cache)."""
    write(path)
    with open(path, "rb+") as f:
        os.fsync(f.fileno())


def _point_link(run_dir: Path, folder: Path) -> None:
    """Make ``run_dir/checkpoint`` a relative symbolic link to ``folder``, switched
    atomically (a new link renamed over the old one); a legacy ``checkpoint/`` folder
    is removed first (``folder`` is complete, and newer). Where the file system has no
    symbolic links, there is no link (the checkpoints are read from their folders)."""
    link = run_dir / LINK
    if link.is_dir() and not link.is_symlink():
        shutil.rmtree(link)
    tmp = run_dir / f".{LINK}.{os.getpid()}.link.tmp"
    tmp.unlink(missing_ok=True)
    try:
        os.symlink(os.path.relpath(folder, run_dir), tmp)
    except (OSError, NotImplementedError):
        return
    os.replace(tmp, link)


def _remove_older(root: Path, step: int) -> None:
    """Remove the complete checkpoints in ``root`` of steps below ``step``."""
    for folder in root.iterdir():
        other = checkpoint_step(folder)
        if other is not None and other < step:
            shutil.rmtree(folder, ignore_errors=True)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _fsync_dir(folder: Path) -> None:
    """Flush a folder's entries (a rename in it) to disk, where the OS allows it."""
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
