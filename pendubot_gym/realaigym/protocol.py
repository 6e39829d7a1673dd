"""The RealAIGym "simulation v2" pendubot leaderboard protocol, scored as the leaderboard scores it.

Protocol (dfki-ric-underactuated-lab, pendubot simulation leaderboard v2):
the ``"realaigym"`` arm (design C.1, model 1.0), torque limit 6 N m, no
friction; RK4 with a 2 ms step (the controller acts every step); 10 s; start
exactly hanging at rest; goal the top. The leaderboard measures q1 from the
hanging position: ``pos1 = q1 + pi/2`` in our convention, ``pos2 = q2``.

Criteria, on samples ``T`` (N,), ``X`` (N, 4) and ``U`` (N, 2) where ``U[k]`` is
applied from ``T[k]`` to ``T[k+1]``:

* swing-up time: the start of the final stretch in which the tip is above
  0.9 (l1 + l2); the stretch must reach the second-to-last sample (the
  leaderboard's loop looks no further); success if there is one;
* energy: ``sum_k |(X[k+1, i] - X[k, i]) U[k, i]|`` over both joints (J);
* torque cost: ``sum_k U[k]^2 dt`` (N^2 m^2 s);
* torque smoothness: std of ``diff(U[:, i])``, summed over the joints (N m);
* velocity cost: ``sum_k |dq[k]|^2 dt`` (rad^2/s);

and the score ``success * (1 - 1/5 sum_i tanh(pi c_i / n_i))`` with
``n = (20 s, 60 J, 20, 0.1, 400)``.
"""

from __future__ import annotations

import csv
import gzip
import zlib
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from pendubot_gym.envs.swingup import HANGING_STATE
from pendubot_gym.episodes import run_episode
from pendubot_gym.io import atomic_path
from pendubot_gym.metrics import REALAIGYM_CRITERIA as CRITERIA
from pendubot_gym.metrics import REALAIGYM_NORMALIZATION as NORMALIZATION
from pendubot_gym.metrics import realaigym_criteria as criteria
from pendubot_gym.metrics import realaigym_score as score

__all__ = [
    "CRITERIA",
    "CSV_COLUMNS",
    "NORMALIZATION",
    "PUBLISHED_SCORES",
    "criteria",
    "make_protocol_env",
    "play_episode",
    "read_trajectory_csv",
    "run_protocol",
    "score",
    "scored",
    "to_realaigym",
    "write_trajectory_csv",
]

PROTOCOL = "realaigym-v2"
DT = 0.002
DURATION = 10.0
#: The protocol's start, exactly hanging at rest (our convention).
HANGING = HANGING_STATE
#: ``PendubotSwingUp-v0`` kwargs of the protocol: the arm, 6 N m, RK4 at 2 ms, 10 s.
ENV_KWARGS = {
    "params": "realaigym",
    "target": "top",
    "dt": DT,
    "substeps": 1,
    "torque_limit": 6.0,
    "episode_time": DURATION,
}
#: Published pendubot scores of the v2 leaderboard to compare with.
PUBLISHED_SCORES = {"best (SAC variant: 1.15 s, 7.67 J)": 0.682, "TVLQR": 0.526, "iLQR-MPC": 0.353}


def make_protocol_env(**kwargs) -> gym.Env:
    """``PendubotSwingUp-v0`` set up as the protocol says (``kwargs``: e.g. ``render_mode``)."""
    return gym.make("PendubotSwingUp-v0", **ENV_KWARGS, **kwargs)


def to_realaigym(X: np.ndarray) -> np.ndarray:
    """States (N, 4) in our convention to the leaderboard's (q1 = 0 hanging)."""
    X = np.array(X, dtype=np.float64)
    X[:, 0] += np.pi / 2
    return X


def run_protocol(policy_factory, start=None, plant: dict | None = None) -> dict[str, Any]:
    """Run one protocol episode of the policy ``policy_factory(env)`` builds.

    ``start`` (4,, our convention; default :data:`HANGING`) and ``plant`` (the
    env's ``set_plant`` kwargs ``mass``, ``length``, ``friction``; the policy keeps
    the nominal model) depart from the protocol, for robustness studies; the
    defaults are the protocol.

    Returns what :func:`play_episode` returns: ``T`` (N,), ``X`` (N, 4) in the
    leaderboard's convention, ``U`` (N, 2) (N = 5001 samples: the start and every
    2 ms step; ``U[k]`` the torque applied from ``T[k]``, ``U[-1]`` repeating the
    last), the criteria and the score.
    """
    env = make_protocol_env()
    try:
        if plant:
            env.unwrapped.set_plant(**plant)
        policy = policy_factory(env)
        return play_episode(policy, env, options={"state": HANGING if start is None else start})
    finally:
        env.close()


def scored(T, X, U) -> dict[str, Any]:
    """The result of a protocol episode from its times (N,), states (N, 4) in our
    convention and shoulder torques (N,) in N m: trajectory, criteria and score."""
    T = np.asarray(T, dtype=np.float64)
    X = to_realaigym(np.asarray(X))
    U = np.column_stack([np.asarray(U), np.zeros(len(U))])
    c = criteria(T, X, U)
    return {"T": T, "X": X, "U": U, "criteria": c, "score": score(c)}


def play_episode(policy, env: gym.Env, seed: int | None = None, options=None) -> dict[str, Any]:
    """One episode of ``policy`` (the stable-baselines3 ``predict`` contract, memory
    passed back) in ``env``, a ``PendubotSwingUp-v0`` env at 2 ms, plain or under a
    :class:`~pendubot_gym.realaigym.torque_rate.TorqueRate` wrapper, scored by the protocol's
    criteria. The trajectory is the true state after every 2 ms step and the torque
    applied there (``info``: ``state`` and ``torque``, or TorqueRate's
    ``protocol_states`` and ``protocol_torques``); ``U[-1]``, which no criterion but
    smoothness sees, repeats the last applied torque. Returns what
    :func:`run_protocol` returns."""
    X, U = [], []

    def record(info_before, memory, obs, info):
        if "protocol_states" in info:
            X.extend(info["protocol_states"])
            U.extend(info["protocol_torques"])
        else:
            X.append(info["state"])
            U.append(info["torque"])

    episode = run_episode(policy, env, seed=seed, options=options, on_step=record)
    X.insert(0, episode["states"][0])
    U.append(U[-1])
    return scored(DT * np.arange(len(X)), X, U)


def write_trajectory_csv(path, T, X, U) -> None:
    """Write ``time,pos1,pos2,vel1,vel2,tau1,tau2`` (the leaderboard's convention), atomically."""
    with atomic_path(path) as tmp:
        with open(tmp, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(["time", "pos1", "pos2", "vel1", "vel2", "tau1", "tau2"])
            for t, x, u in zip(T, X, U, strict=True):
                w.writerow([f"{t:.6f}", *(f"{v:.12g}" for v in x), *(f"{v:.12g}" for v in u)])


#: The columns of a trajectory, in :func:`write_trajectory_csv`'s names and, for each,
#: the names the leaderboard's own files use (``sim_swingup.csv`` and the
#: real-hardware ``trajectory.csv``: the measured positions and velocities and the
#: commanded torques).
CSV_COLUMNS = {
    "time": ("time",),
    "pos1": ("pos1", "pos_meas1"),
    "pos2": ("pos2", "pos_meas2"),
    "vel1": ("vel1", "vel_meas1"),
    "vel2": ("vel2", "vel_meas2"),
    "tau1": ("tau1", "tau_con1"),
    "tau2": ("tau2", "tau_con2"),
}


def read_trajectory_csv(path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A trajectory from a CSV file in the leaderboard's convention (q1 = 0 hanging):
    ``(T, X, U)`` with times (N,) in s, states (N, 4) and torques (N, 2) in N m, as
    :func:`~pendubot_gym.metrics.realaigym_criteria` takes them.

    Reads what :func:`write_trajectory_csv` writes and the leaderboard's files
    (column names in :data:`CSV_COLUMNS`; other columns are ignored); a path ending
    in ``.gz`` is read through gzip. ValueError naming the file if it is not UTF-8
    CSV (a ``.gz`` one: not gzip, corrupt or cut short), a column is missing, a value
    is not a finite number, there are fewer than 3 rows or the times do not increase.
    """
    path = Path(path)
    opener = gzip.open if path.suffix == ".gz" else open
    try:
        with opener(path, "rt", newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except (EOFError, zlib.error, gzip.BadGzipFile, UnicodeDecodeError, csv.Error) as e:
        kind = "gzip-compressed UTF-8 CSV" if path.suffix == ".gz" else "UTF-8 CSV"
        raise ValueError(f"{path}: not a {kind} file ({e})") from None
    if not rows:
        raise ValueError(f"{path}: empty file, expected a header {list(CSV_COLUMNS)}")
    header = [h.strip() for h in rows[0]]
    index = {}
    for name, aliases in CSV_COLUMNS.items():
        found = [header.index(a) for a in aliases if a in header]
        if not found:
            raise ValueError(f"{path}: no column {' or '.join(aliases)}; the header is {header}")
        index[name] = found[0]
    try:
        data = np.array(
            [[float(r[index[name]]) for name in CSV_COLUMNS] for r in rows[1:] if r],
            dtype=np.float64,
        )
    except (ValueError, IndexError) as e:
        raise ValueError(f"{path}: a row is not {len(header)} numbers ({e})") from None
    if data.shape[0] < 3:
        raise ValueError(f"{path}: {data.shape[0]} rows; a trajectory needs at least 3")
    if not np.all(np.isfinite(data)):
        row = int(np.argmax(~np.all(np.isfinite(data), axis=1))) + 2
        raise ValueError(f"{path}: line {row} holds a value that is not finite")
    if not np.all(np.diff(data[:, 0]) > 0):
        row = int(np.argmax(np.diff(data[:, 0]) <= 0)) + 3
        raise ValueError(f"{path}: the times do not increase (line {row})")
    return data[:, 0], data[:, 1:5], data[:, 5:7]
