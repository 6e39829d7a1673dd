"""The Monitor logs of a run's training envs: writing them across resumes, and
keeping them one timeline.

``monitor/env<i>.monitor.csv`` is stable-baselines3's Monitor log of training env
``i``: a JSON header line (``t_start``, s since the epoch; ``env_id``), a line of
column names, then a row per episode (return ``r``, length ``l`` in steps, time
``t`` in s from ``t_start``, and ``run_step``, the run's step count at the
episode's end). A resumed run appends to it; the episodes that a resume from an
earlier checkpoint collects again move to ``env<i>.superseded.csv``.
stable-baselines3 is imported only by :func:`monitored`.
"""

from __future__ import annotations

import csv
import json
import logging
from pathlib import Path

import gymnasium as gym

from pendubot_gym.io import atomic_path

__all__ = [
    "RunStep",
    "log_header",
    "log_path",
    "monitor_keys",
    "monitor_start",
    "monitored",
    "plural",
    "supersede_episodes",
]

logger = logging.getLogger(__name__)


class RunStep(gym.Wrapper):
    """Puts the run's step count after each step into ``info["run_step"]``, for the
    Monitor log: env ``i`` of ``stride`` envs stepped together, built at the run's step
    ``start``, is at ``start + stride * k`` after its ``k``-th step."""

    def __init__(self, env: gym.Env, start: int, stride: int):
        super().__init__(env)
        self.run_step, self.stride = int(start), int(stride)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.run_step += self.stride
        if terminated or truncated:  # the Monitor reads it at an episode's end only
            info["run_step"] = self.run_step
        return obs, reward, terminated, truncated, info


def monitored(env: gym.Env, path: Path, start_step: int, stride: int, resume: bool = False):
    """``env`` behind a Monitor logging to ``path`` (``env<i>``, without the suffix),
    with :class:`RunStep` (env ``i`` of ``stride`` envs, built at the run's step
    ``start_step``). A resumed run appends to its log (a log written before
    ``run_step`` was goes on without it), its times counted from the log's start."""
    from stable_baselines3.common.monitor import Monitor

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    keys = monitor_keys(path) if resume else ("run_step",)
    env = RunStep(env, start_step, stride) if keys else env
    env = Monitor(env, str(path), info_keywords=keys, override_existing=not resume)
    if resume:  # its times go on from the log's start, not from 0
        env.t_start = monitor_start(path, env.t_start)
    return env


def log_header(csv_path: Path) -> tuple[dict, list[str]]:
    """A Monitor log's header: its first line's JSON (``t_start``, ``env_id``) and its
    second line's column names ({} and [] where it has none)."""
    if not csv_path.exists():
        return {}, []
    with open(csv_path, encoding="utf-8") as f:
        first, second = f.readline(), f.readline()
    try:
        meta = json.loads(first.lstrip("#"))
    except ValueError:
        meta = {}
    columns = second.rstrip("\r\n").split(",") if second.strip() else []
    return (meta if isinstance(meta, dict) else {}), columns


def log_path(path: Path) -> Path:
    """The Monitor log of ``path`` (``env<i>``, without the suffix)."""
    return path.with_name(path.name + ".monitor.csv")


def monitor_start(path: Path, default: float) -> float:
    """The ``t_start`` (s since the epoch) in the header of the Monitor log at ``path``
    (``env<i>``, without the suffix), else ``default``. A resumed Monitor appends to
    the log but counts its ``t`` from its own start; counted from the log's,
    ``t_start + t`` (what ``load_results`` sorts the episodes by) keeps rising."""
    start = log_header(log_path(path))[0].get("t_start")
    return float(start) if isinstance(start, (int, float)) else default


def monitor_keys(path: Path) -> tuple[str, ...]:
    """The info keys the Monitor log at ``path`` (``env<i>``, without the suffix)
    records: ``("run_step",)``, or ``()`` for a log written before it was."""
    csv_path = log_path(path)
    if not csv_path.exists():
        return ("run_step",)
    return ("run_step",) if "run_step" in log_header(csv_path)[1] else ()


def supersede_episodes(monitor_dir: Path, step: int) -> None:
    """A resume from the checkpoint at ``step`` collects the steps after it again: the
    Monitor rows of episodes that ended after it move from ``env<i>.monitor.csv`` to
    ``env<i>.superseded.csv`` (both written atomically; stable-baselines3's
    ``load_results`` reads only the first), so the Monitor logs are one timeline."""
    for path in sorted(monitor_dir.glob("*.monitor.csv")):
        columns = log_header(path)[1]
        if "run_step" not in columns:
            continue
        column = columns.index("run_step")
        lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
        keep, late, cut = lines[:2], [], 0
        for line in lines[2:]:
            end = _run_step(line, column)
            if end is None:  # the row a kill cut short: dropped, not appended to
                cut += 1
                continue
            (late if end > step else keep).append(line)
        if not late:
            if cut:
                with atomic_path(path) as tmp:
                    Path(tmp).write_text("".join(keep), encoding="utf-8")
            continue
        logger.warning(
            "--resume from step %d: %s of %s after it moved to its superseded log",
            step,
            plural(len(late), "episode"),
            path.name,
        )
        old = path.with_name(path.name.replace(".monitor.csv", ".superseded.csv"))
        before = old.read_text(encoding="utf-8") if old.exists() else lines[1]
        with atomic_path(old) as tmp:
            Path(tmp).write_text(before + "".join(late), encoding="utf-8")
        with atomic_path(path) as tmp:
            Path(tmp).write_text("".join(keep), encoding="utf-8")


def _run_step(line: str, column: int) -> int | None:
    """The ``run_step`` of a Monitor row, None for a row cut short (no line end, or
    a field missing or unreadable)."""
    if not line.endswith("\n"):
        return None
    fields = next(csv.reader([line]), [])
    try:
        return int(fields[column])
    except (IndexError, ValueError):
        return None


def plural(n: int, noun: str) -> str:
    """``"1 episode"``, ``"3 episodes"``."""
    return f"{n} {noun}{'' if n == 1 else 's'}"
