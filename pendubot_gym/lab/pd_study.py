"""The lab's joint-1 PD study (NTUA Pendubot exercise, sections 3.1 and 3.2).

``python -m pendubot_gym.lab pd-study [--out DIR] [--preset block_spong] [...]``

The experiment, in simulation on ``PendubotSwingUp-v0`` (the policies run through
:func:`pendubot_gym.episodes.run_episode`, the same code as every evaluation):

* **Step.** The arm starts exactly at the hanging rest position, ``x0 = (-90 deg,
  0, 0, 0)``, and joint 1 is commanded a step of ``+30 deg`` (``--step-deg``):
  ``q1d = -60 deg`` in the model's convention (q1 from the horizontal; the lab's
  ``q1d = 30 deg`` counts from hanging). Link 2 is free. Each run lasts
  ``--duration`` s (5 s) at the env's 5 ms control period, ideal sensing unless
  ``--sensor encoder`` (1024 counts/rev, finite-difference velocity), with the
  10 V torque limit of the ``block_spong`` preset: above ``Kp = 10 V / 0.52 rad =
  19 V/rad`` the step saturates the actuator at first.
* **3.1 (a) The optimal path.** For each ``Kp`` of ``--kp``, the candidate ``Kv``
  are 0 and ``--kv-points`` log-spaced values from ``--kv-min`` to ``--kv-max``,
  then ``--refine`` log-spaced values between the grid neighbours of the first
  choice. The optimal ``Kv`` minimises the overshoot (the textbook one, past the
  final value: :func:`~pendubot_gym.metrics.step_response_metrics`)
  over the candidates *without sustained oscillation*. Ties: every candidate
  within ``--tol`` percentage points (2, the width of the settling band) of the
  minimum counts as minimal, and of those the one with the shortest 2 %
  settling time wins (not settled counts as infinitely long), then the smallest
  ``Kv``. Zero overshoot is reached by a whole range of ``Kv``, and the swinging
  link 2 leaves a small wiggle on ``q1`` at every ``Kv``; the rule picks
  the fastest response whose overshoot is within that floor, near critical damping.
* **Sustained oscillation.** A run oscillates if it diverges (the env's 200
  rad/s bound), if ``q1`` still swings over more than the width of the 2 % band
  of the commanded step (peak to peak about its least-squares line over the last
  second above ``2 x 0.02 x 30 deg = 1.2 deg``; the line removes a slow creep),
  or if the torque chatters (mean ``|u_k - u_(k-1)|`` over
  the last second above :data:`CHATTER` = 25 % of the torque limit). With ``Kv =
  0`` every ``Kp`` oscillates (nothing damps the arm: the presets have no
  friction). The *onset* is the smallest ``Kp`` of the grid at which every
  candidate ``Kv`` oscillates. In continuous time a PD with ``Kv > 0`` on this
  collocated joint is passive and never unstable; what sets the onset is the
  sampling (5 ms, zero-order hold: too large a ``Kv`` chatters at the sampling
  rate), the saturation (a large ``Kp`` turns the PD into a relay that needs a
  large ``Kv`` to brake in time) and, with ``--sensor encoder``, the
  quantisation and the finite-difference velocity. Link 2 swings freely all
  along: the step excites it and only joint 1's damping, through the coupling,
  takes its energy out.
* **3.2 (c, d) Gravity.** The same sweep with PD plus gravity compensation
  (:class:`~pendubot_gym.control.joint_pd.JointPDGravity`, compensation model the
  nominal arm, which is the plant here). Then a point mass at the tip of link 2
  (``--tip-masses`` kg, by :func:`~pendubot_gym.models.pendubot.with_tip_mass`),
  at ``--mass-kp`` and the optimal ``Kv`` of the unloaded arm at that ``Kp``, each
  run ``--mass-duration`` s (15 s: long enough for link 2 to stop swinging, whose
  mean pull on the elbow otherwise biases the final value): PD, PD with
  compensation from the *nominal* model (the unloaded arm: the load is unknown
  to the controller) and from the *plant* model (the load known). At rest link
  2 hangs, so the load's gravity torque on joint 1 is ``m l1 g cos q1``; PD's
  error obeys ``Kp e = theta4 g cos(q1d - e)`` (the table gives this analytic
  value beside the measured one), the nominal compensation leaves ``Kp e = m l1 g
  cos(q1d - e)``, the plant's none.

Writes to ``--out`` (default ``runs/pd_study``): ``optimal_path.csv``,
``grid.csv`` (every run), ``tip_mass.csv``, ``pd_study.md`` (both tables and the
settings), ``summary.json``, and the plots ``optimal_path.png``, ``vs_kp.png``,
``tip_mass.png``, ``step_responses.png``. Angles in the tables are in degrees,
overshoots in percent, times in seconds, gains in V/rad and V s/rad (N m/rad and
N m s/rad for the SI presets).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from scipy.optimize import brentq
from tqdm import tqdm

import pendubot_gym  # noqa: F401  (registers the envs)
from pendubot_gym.control.joint_pd import JointPD, JointPDGravity
from pendubot_gym.envs.swingup import HANGING_STATE
from pendubot_gym.episodes import run_episode
from pendubot_gym.io import atomic_path, check_output_folder, write_json_atomic
from pendubot_gym.metrics import step_response_metrics
from pendubot_gym.models import pendubot as pb

__all__ = [
    "DEFAULT_KP",
    "DEFAULT_TIP_MASSES",
    "StudyConfig",
    "analytic_error",
    "choose_kv",
    "main",
    "optimal_path",
    "simulate_step",
    "tip_mass_study",
]

ENV_ID = "PendubotSwingUp-v0"
#: Proportional gains swept by default (torque unit per rad: V/rad for ``block_spong``).
DEFAULT_KP = (1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000, 20000)
#: Point masses (kg) added at the tip of link 2 by default.
DEFAULT_TIP_MASSES = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
#: Control period (s) of the runs, the env's default (the paper's sampling period).
DT = 0.005
HANGING = np.array(HANGING_STATE)
CONTROLLERS = ("pd", "pd+g")
#: The longest run the command accepts (s): 720 000 control steps.
MAX_DURATION = 3600.0
#: What the command writes into ``--out``.
OUTPUTS = (
    "optimal_path.csv",
    "grid.csv",
    "tip_mass.csv",
    "pd_study.md",
    "summary.json",
    "optimal_path.png",
    "vs_kp.png",
    "tip_mass.png",
    "step_responses.png",
)
#: A run chatters if the mean |u_k - u_(k-1)| over its last second exceeds this
#: fraction of the torque limit (the actuator switching between its limits).
CHATTER = 0.25


@dataclass(frozen=True)
class StudyConfig:
    """Settings of one study (see the module docstring; angles in rad, times in s)."""

    params: pb.PendubotParams
    step: float = math.radians(30.0)
    duration: float = 5.0
    sensor: str = "ideal"
    band: float = 0.02
    tol: float = 2.0

    @property
    def q1d(self) -> float:
        return float(HANGING[0] + self.step)

    @property
    def n_steps(self) -> int:
        return int(round(self.duration / DT))

    def make_env(self, params: pb.PendubotParams | None = None) -> gym.Env:
        return gym.make(
            ENV_ID,
            params=self.params if params is None else params,
            sensor=self.sensor,
            dt=DT,
            episode_time=self.n_steps * DT,
            max_episode_steps=self.n_steps,
        )


def make_controller(
    kind: str, env: gym.Env, kp: float, kv: float, q1d: float, gravity_params=None
) -> JointPD:
    """``"pd"`` or ``"pd+g"`` (compensation model ``gravity_params``, default the env's nominal)."""
    if kind == "pd":
        return JointPD.from_env(env, kp, kv, q1d)
    if kind == "pd+g":
        kw = {} if gravity_params is None else {"gravity_params": gravity_params}
        return JointPDGravity.from_env(env, kp, kv, q1d, **kw)
    raise ValueError(f"controller must be one of {CONTROLLERS}, got {kind!r}")


def simulate_step(env: gym.Env, policy, x0=HANGING) -> dict[str, Any]:
    """One step response from the exact state ``x0``: times (N+1,), states (N+1, 4),
    torques (N,) applied, and ``diverged``."""
    ep = run_episode(policy, env, options={"state": np.asarray(x0, dtype=np.float64)})
    states = np.vstack([ep["states"], ep["info"]["state"][None, :]])
    dt = env.unwrapped.dt
    return {
        "t": dt * np.arange(states.shape[0]),
        "x": states,
        "u": ep["torques"],
        "diverged": ep["diverged"],
    }


def oscillation_amplitude(t: np.ndarray, y: np.ndarray, window: float = 1.0) -> float:
    """Peak to peak of ``y`` about its least-squares line over the last ``window`` s.

    Removing the line keeps a slow monotone creep towards the final value from
    counting as oscillation."""
    sel = t >= t[-1] - window
    tt, yy = t[sel], y[sel]
    slope, intercept = np.polyfit(tt - tt[0], yy, 1)
    return float(np.ptp(yy - (intercept + slope * (tt - tt[0]))))


def run_metrics(run: dict[str, Any], cfg: StudyConfig) -> dict[str, Any]:
    """Step metrics of a run (degrees, percent, seconds), ``max_abs_u`` and ``oscillating``."""
    nan = math.nan
    row: dict[str, Any] = {"diverged": bool(run["diverged"])}
    complete = run["x"].shape[0] == cfg.n_steps + 1 and np.all(np.isfinite(run["x"]))
    if run["diverged"] or not complete:
        row.update(
            overshoot=nan,
            overshoot_target=nan,
            sse_deg=nan,
            final_deg=nan,
            settling_time=nan,
            rise_time=nan,
            p2p_final_deg=nan,
            osc_amp_deg=nan,
            oscillating=True,
        )
    else:
        m = step_response_metrics(
            run["t"], np.degrees(run["x"][:, 0]), math.degrees(cfg.q1d), band=cfg.band
        )
        row.update(
            overshoot=m["overshoot"],
            overshoot_target=m["overshoot_target"],
            sse_deg=m["steady_state_error"],
            final_deg=m["final_value"],
            settling_time=m["settling_time"],
            rise_time=m["rise_time"],
            p2p_final_deg=m["peak_to_peak_final"],
        )
        row["osc_amp_deg"] = oscillation_amplitude(run["t"], np.degrees(run["x"][:, 0]))
        row["oscillating"] = bool(row["osc_amp_deg"] > 2 * cfg.band * math.degrees(cfg.step))
    u = run["u"]
    row["max_abs_u"] = float(np.max(np.abs(u))) if u.size else nan
    n_final = int(round(1.0 / DT))
    row["du_final"] = float(np.mean(np.abs(np.diff(u[-n_final - 1 :])))) if u.size > 1 else nan
    if row["du_final"] > CHATTER * cfg.params.torque_limit:
        row["oscillating"] = True
    return row


def _key(row: dict[str, Any]) -> tuple[float, float]:
    ts = row["settling_time"]
    return (ts if math.isfinite(ts) else math.inf, row["kv"])


def choose_kv(rows: Sequence[dict[str, Any]], tol: float) -> dict[str, Any]:
    """The optimal row: least overshoot among rows without sustained oscillation
    (all rows if every one oscillates), ties within ``tol`` percentage points broken
    by the shortest settling time, then the smallest ``kv``."""
    pool = [r for r in rows if not r["oscillating"]] or list(rows)
    finite = [r for r in pool if math.isfinite(r["overshoot"])]
    if not finite:
        return min(pool, key=lambda r: r["kv"])
    best = min(r["overshoot"] for r in finite)
    return min((r for r in finite if r["overshoot"] <= best + tol), key=_key)


def kv_candidates(kv_min: float, kv_max: float, n: int) -> np.ndarray:
    """0 and ``n`` log-spaced gains from ``kv_min`` to ``kv_max``."""
    return np.concatenate([[0.0], np.geomspace(kv_min, kv_max, n)])


def optimal_path(
    cfg: StudyConfig,
    kps: Sequence[float],
    kvs: np.ndarray,
    refine: int = 6,
    controllers: Sequence[str] = CONTROLLERS,
    progress: Callable[[int], None] | None = None,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Sweep ``kps``; for each, choose ``Kv`` by :func:`choose_kv` over ``kvs`` plus
    ``refine`` values between the neighbours of the first choice.

    Returns ``(path, grid)``: one row per (controller, Kp) with the optimal ``kv``,
    its metrics, ``kv_stable_min``/``kv_stable_max`` (range of candidates without
    sustained oscillation, NaN if none) and ``all_oscillate``; and every run's row.
    ``progress(n)`` is called after each run.
    """
    env = cfg.make_env()
    kvs = np.asarray(kvs, dtype=np.float64)
    path, grid = [], []
    try:
        for kind in controllers:
            for kp in kps:
                rows = []

                def run(kv: float, stage: str, kind=kind, kp=kp, rows=rows) -> None:
                    pol = make_controller(kind, env, kp, kv, cfg.q1d)
                    row = {"controller": kind, "kp": float(kp), "kv": float(kv), "stage": stage}
                    row.update(run_metrics(simulate_step(env, pol), cfg))
                    rows.append(row)
                    if progress is not None:
                        progress(1)

                for kv in kvs:
                    run(kv, "grid")
                first = choose_kv(rows, cfg.tol)
                i = int(np.flatnonzero(kvs == first["kv"])[0])
                lo, hi = kvs[max(i - 1, 0)], kvs[min(i + 1, kvs.size - 1)]
                lo = lo if lo > 0 else kvs[1] / 2 if kvs.size > 1 else hi / 2
                if refine > 0 and hi > lo:
                    for kv in np.geomspace(lo, hi, refine + 2)[1:-1]:
                        run(kv, "refine")
                elif progress is not None:
                    progress(refine)
                best = choose_kv(rows, cfg.tol)
                stable = [r["kv"] for r in rows if not r["oscillating"]]
                path.append(
                    {
                        **best,
                        "kv_stable_min": min(stable) if stable else math.nan,
                        "kv_stable_max": max(stable) if stable else math.nan,
                        "all_oscillate": not stable,
                    }
                )
                grid.extend(rows)
    finally:
        env.close()
    return path, grid


def analytic_error(
    plant: pb.PendubotParams,
    kp: float,
    q1d: float,
    q1_start: float,
    comp: pb.PendubotParams | None = None,
) -> float:
    """Steady-state error ``e = q1d - q1`` (rad) at rest with link 2 hanging.

    At rest ``Kp e + G1_comp(q) = G1_plant(q)`` with ``q = (q1d - e, -pi/2 - q1d
    + e)``: ``comp=None`` is plain PD (``Kp e = theta4 g cos(q1d - e)``), otherwise
    PD with compensation from the model ``comp``. The root between 0 and the step
    ``q1d - q1_start``; NaN if it is not bracketed there.
    """

    def residual_gravity(e: float) -> float:
        q1 = q1d - e
        q = [q1, -math.pi / 2 - q1]
        g = float(pb.gravity_vector(plant, q)[0])
        return g - (0.0 if comp is None else float(pb.gravity_vector(comp, q)[0]))

    def f(e: float) -> float:
        return kp * e - residual_gravity(e)

    a, b = 0.0, q1d - q1_start
    if kp <= 0 or f(a) * f(b) > 0:
        return math.nan
    return float(brentq(f, min(a, b), max(a, b), xtol=1e-12))


def tip_mass_study(
    cfg: StudyConfig,
    masses: Sequence[float],
    kp: float,
    kv: dict[str, float],
    progress: Callable[[int], None] | None = None,
) -> tuple[list[dict[str, Any]], dict[tuple[str, float], dict[str, Any]]]:
    """Step responses at gain ``kp`` with a point mass at the tip of link 2.

    For each mass (kg): PD (``"pd"``, velocity gain ``kv["pd"]``), PD plus
    compensation (``kv["pd+g"]``) from the nominal model, the unloaded
    ``cfg.params`` (``"pd+g nominal"``), and from the plant model, the loaded arm
    (``"pd+g plant"``). Returns one row per (mass, controller) with the metrics and
    the analytic steady-state error ``sse_analytic_deg`` (:func:`analytic_error`);
    and the runs, keyed by (label, mass).
    """
    rows, runs = [], {}
    for m in masses:
        plant = pb.with_tip_mass(cfg.params, float(m))
        env = cfg.make_env(plant)
        try:
            for label, kind, gp in (
                ("pd", "pd", None),
                ("pd+g nominal", "pd+g", cfg.params),
                ("pd+g plant", "pd+g", plant),
            ):
                pol = make_controller(kind, env, kp, kv[kind], cfg.q1d, gravity_params=gp)
                run = simulate_step(env, pol)
                runs[(label, float(m))] = run
                row = {"tip_mass_kg": float(m), "controller": label, "kp": kp, "kv": kv[kind]}
                row.update(run_metrics(run, cfg))
                e = analytic_error(plant, kp, cfg.q1d, float(HANGING[0]), comp=gp)
                row["sse_analytic_deg"] = math.degrees(e)
                rows.append(row)
                if progress is not None:
                    progress(1)
        finally:
            env.close()
    return rows, runs


# --------------------------------------------------------------------------
# Output
# --------------------------------------------------------------------------

PATH_COLUMNS = (
    "controller",
    "kp",
    "kv",
    "overshoot",
    "overshoot_target",
    "sse_deg",
    "settling_time",
    "rise_time",
    "p2p_final_deg",
    "osc_amp_deg",
    "max_abs_u",
    "oscillating",
    "kv_stable_min",
    "kv_stable_max",
    "all_oscillate",
)
GRID_COLUMNS = (
    "controller",
    "kp",
    "kv",
    "stage",
    "overshoot",
    "overshoot_target",
    "sse_deg",
    "final_deg",
    "settling_time",
    "rise_time",
    "p2p_final_deg",
    "osc_amp_deg",
    "max_abs_u",
    "du_final",
    "oscillating",
    "diverged",
)
MASS_COLUMNS = (
    "tip_mass_kg",
    "controller",
    "kp",
    "kv",
    "sse_deg",
    "sse_analytic_deg",
    "overshoot",
    "settling_time",
    "p2p_final_deg",
    "max_abs_u",
    "oscillating",
)
HEADERS = {
    "controller": "controller",
    "kp": "Kp [{u}/rad]",
    "kv": "Kv [{u} s/rad]",
    "overshoot": "overshoot [%]",
    "overshoot_target": "past q1d [%]",
    "sse_deg": "ss error [deg]",
    "sse_analytic_deg": "analytic [deg]",
    "settling_time": "t_s 2% [s]",
    "rise_time": "t_r [s]",
    "p2p_final_deg": "p-p last 1 s [deg]",
    "osc_amp_deg": "p-p detrended [deg]",
    "max_abs_u": "max abs u [{u}]",
    "du_final": "mean abs du last 1 s [{u}]",
    "oscillating": "oscillates",
    "kv_stable_min": "Kv stable min",
    "kv_stable_max": "Kv stable max",
    "all_oscillate": "all Kv oscillate",
    "tip_mass_kg": "tip mass [kg]",
}


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if math.isnan(v):
            return "-"
        return f"{v:.4g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.2e}"
    return str(v)


def _csv_value(v: Any) -> Any:
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(float(v))
    return v


def write_csv(path: Path, rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> Path:
    with atomic_path(path) as tmp:
        with open(tmp, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(columns)
            for r in rows:
                w.writerow([_csv_value(r.get(c, math.nan)) for c in columns])
    return path


def torque_unit(params: pb.PendubotParams) -> str:
    """``"V"`` for the volt-unit presets, ``"N m"`` otherwise."""
    return "V" if params.units.startswith("V") else "N m"


def markdown_table(rows: Sequence[dict[str, Any]], columns: Sequence[str], unit: str = "V") -> str:
    """A Markdown table of ``rows`` (gains labelled in torque unit ``unit``)."""
    lines = [
        "| " + " | ".join(HEADERS.get(c, c).format(u=unit) for c in columns) + " |",
        "|" + "|".join(" --- " for _ in columns) + "|",
    ]
    lines += ["| " + " | ".join(_fmt(r.get(c, math.nan)) for c in columns) + " |" for r in rows]
    return "\n".join(lines)


def _json_clean(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _json_clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_clean(x) for x in v]
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def _save(fig, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    return path


def make_plots(out: Path, cfg, path, grid, mass_rows, examples, mass_kp) -> list[Path]:
    """The four PNG figures; returns their paths."""
    u = torque_unit(cfg.params)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    colours = {"pd": "C0", "pd+g": "C1"}
    labels = {"pd": "PD", "pd+g": "PD + gravity compensation"}

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for kind in CONTROLLERS:
        rows = [r for r in path if r["controller"] == kind]
        if not rows:
            continue
        kp = np.array([r["kp"] for r in rows])
        ax.plot(kp, [r["kv"] for r in rows], "o-", color=colours[kind], label=labels[kind])
        ax.fill_between(
            kp,
            [r["kv_stable_min"] for r in rows],
            [r["kv_stable_max"] for r in rows],
            color=colours[kind],
            alpha=0.12,
            label=f"{labels[kind]}: Kv without sustained oscillation",
        )
        for r in rows:
            if r["all_oscillate"]:
                ax.plot(r["kp"], max(r["kv"], 1e-2), "x", color="red", ms=10)
    ax.plot([], [], "x", color="red", label="every Kv oscillates")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(f"Kp [{u}/rad]")
    ax.set_ylabel(f"optimal Kv [{u} s/rad]")
    ax.set_title(f"Optimal (Kp, Kv) path, step +{math.degrees(cfg.step):.0f} deg from hanging")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    written.append(_save(fig, out / "optimal_path.png"))
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for kind in CONTROLLERS:
        rows = [r for r in path if r["controller"] == kind]
        if not rows:
            continue
        kp = [r["kp"] for r in rows]
        axes[0].plot(kp, [r["overshoot"] for r in rows], "o-", color=colours[kind])
        axes[1].plot(
            kp, [r["sse_deg"] for r in rows], "o-", color=colours[kind], label=labels[kind]
        )
        for r in rows:
            if r["all_oscillate"]:
                axes[0].plot(r["kp"], r["overshoot"], "x", color="red", ms=10)
                axes[1].plot(r["kp"], r["sse_deg"], "x", color="red", ms=10)
    axes[0].set_ylabel("overshoot at the optimal Kv [%]")
    axes[1].set_ylabel("steady-state error [deg]")
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xlabel(f"Kp [{u}/rad]")
        ax.grid(True, which="both", alpha=0.3)
    axes[1].plot([], [], "x", color="red", label="every Kv oscillates")
    axes[1].legend(fontsize=8)
    fig.suptitle("Along the optimal path")
    fig.tight_layout()
    written.append(_save(fig, out / "vs_kp.png"))
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    styles = {"pd": ("C0", "o-"), "pd+g nominal": ("C1", "s-"), "pd+g plant": ("C2", "^-")}
    for label, (c, st) in styles.items():
        rows = [r for r in mass_rows if r["controller"] == label]
        m = [r["tip_mass_kg"] for r in rows]
        axes[0].plot(m, [r["sse_deg"] for r in rows], st, color=c, label=label)
        axes[1].plot(m, [r["overshoot"] for r in rows], st, color=c, label=label)
    for label in ("pd", "pd+g nominal"):
        rows = [r for r in mass_rows if r["controller"] == label]
        axes[0].plot(
            [r["tip_mass_kg"] for r in rows],
            [r["sse_analytic_deg"] for r in rows],
            ":",
            color="k",
            lw=1,
            label="analytic (at rest)" if label == "pd" else None,
        )
    axes[0].set_ylabel("steady-state error [deg]")
    axes[1].set_ylabel("overshoot [%]")
    for ax in axes:
        ax.set_xlabel("point mass at the tip of link 2 [kg]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    kvs = {r["controller"]: r["kv"] for r in mass_rows}
    kv_text = ", ".join(
        f"{name} {kvs[k]:.3g}" for k, name in (("pd", "PD"), ("pd+g nominal", "PD+G")) if k in kvs
    )
    fig.suptitle(f"Load at the tip of link 2, Kp = {mass_kp:g} {u}/rad; Kv [{u} s/rad] {kv_text}")
    fig.tight_layout()
    written.append(_save(fig, out / "tip_mass.png"))
    plt.close(fig)

    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for col, kind in enumerate(CONTROLLERS):
        for j, (kp, kv, run) in enumerate(examples.get(kind, [])):
            c = f"C{j}"
            lab = f"Kp = {kp:g}, Kv = {kv:.3g}"
            axes[0, col].plot(run["t"], np.degrees(run["x"][:, 0]), color=c, label=lab)
            q12 = np.degrees(pb.wrap_angle(run["x"][:, 0] + run["x"][:, 1] + math.pi / 2))
            axes[1, col].plot(run["t"], q12, color=c, lw=0.8)
        axes[0, col].axhline(math.degrees(cfg.q1d), color="k", ls="--", lw=0.8, label="q1d")
        axes[0, col].set_title(labels[kind])
        axes[0, col].set_ylabel("q1 [deg]")
        axes[1, col].set_ylabel("link 2 from hanging, q1 + q2 + 90 [deg]")
        axes[1, col].set_xlabel("t [s]")
        axes[0, col].legend(fontsize=7)
        for ax in axes[:, col]:
            ax.grid(True, alpha=0.3)
    fig.suptitle("Step responses at the optimal Kv (link 2 free)")
    fig.tight_layout()
    written.append(_save(fig, out / "step_responses.png"))
    plt.close(fig)
    return written


def _floats(text: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers, got {text!r}"
        ) from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"expected finite numbers, got {text!r}")
    return vals


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m pendubot_gym.lab pd-study",
        description=(
            "Joint-1 PD study of the NTUA Pendubot lab (3.1-3.2): a +30 deg step from hanging, "
            "the optimal (Kp, Kv) path, gravity compensation against a tip mass."
        ),
    )
    ap.add_argument("--out", default="runs/pd_study", help="output folder (default runs/pd_study)")
    ap.add_argument("--preset", default="block_spong", choices=sorted(pb.PRESETS))
    ap.add_argument("--sensor", default="ideal", choices=["ideal", "encoder"])
    ap.add_argument("--step-deg", type=float, default=30.0, help="step of q1 from hanging (deg)")
    ap.add_argument("--duration", type=float, default=5.0, help="length of each run (s)")
    ap.add_argument(
        "--kp",
        type=_floats,
        default=[float(k) for k in DEFAULT_KP],
        help="proportional gains, comma-separated (default %(default)s)",
    )
    ap.add_argument("--kv-min", type=float, default=0.05, help="smallest non-zero Kv candidate")
    ap.add_argument("--kv-max", type=float, default=40.0, help="largest Kv candidate")
    ap.add_argument("--kv-points", type=int, default=30, help="log-spaced Kv candidates")
    ap.add_argument("--refine", type=int, default=6, help="extra Kv around the first choice")
    ap.add_argument("--tol", type=float, default=2.0, help="overshoot tie tolerance (points)")
    ap.add_argument(
        "--tip-masses",
        type=_floats,
        default=[float(m) for m in DEFAULT_TIP_MASSES],
        help="tip masses in kg (default %(default)s)",
    )
    ap.add_argument("--mass-kp", type=float, default=20.0, help="Kp of the tip-mass study")
    ap.add_argument(
        "--mass-duration",
        type=float,
        default=15.0,
        help="length of each tip-mass run (s), long enough for link 2 to stop swinging",
    )
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)

    if not (0 < abs(args.step_deg) < 180):
        ap.error("--step-deg must be non-zero and within (-180, 180)")
    if not (1.5 <= args.duration <= MAX_DURATION):
        ap.error(
            f"--duration must be at least 1.5 s (the final value is the last second) and at "
            f"most {MAX_DURATION:g} s"
        )
    if any(k <= 0 for k in args.kp):
        ap.error("--kp values must be > 0")
    if not (0 < args.kv_min < args.kv_max < math.inf) or args.kv_points < 1 or args.refine < 0:
        ap.error("need 0 < --kv-min < --kv-max (finite), --kv-points >= 1 and --refine >= 0")
    if not (0 <= args.tol < math.inf):
        ap.error("--tol must be a finite number of percentage points >= 0")
    if not (0 < args.mass_kp < math.inf):
        ap.error("--mass-kp must be a finite number > 0")
    if not (1.5 <= args.mass_duration <= MAX_DURATION):
        ap.error(f"--mass-duration must be at least 1.5 s and at most {MAX_DURATION:g} s")
    if any(m < 0 for m in args.tip_masses):
        ap.error("--tip-masses must be >= 0")
    try:
        check_output_folder(args.out, OUTPUTS)
    except ValueError as e:
        ap.error(str(e))
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        print("pd-study needs matplotlib: pip install 'pendubot_gym[dev]'", file=sys.stderr)
        return 2
    params = pb.PendubotParams.preset(args.preset)
    cfg = StudyConfig(
        params=params,
        step=math.radians(args.step_deg),
        duration=args.duration,
        sensor=args.sensor,
        tol=args.tol,
    )
    kps = sorted(set(args.kp) | {args.mass_kp})
    kvs = kv_candidates(args.kv_min, args.kv_max, args.kv_points)
    out = Path(args.out)
    t0 = time.perf_counter()
    n_runs = len(CONTROLLERS) * len(kps) * (kvs.size + args.refine) + 3 * len(args.tip_masses)
    bar = tqdm(total=n_runs, desc="pd-study", unit="run", file=sys.stderr, disable=args.no_progress)
    with bar:
        path, grid = optimal_path(cfg, kps, kvs, args.refine, progress=bar.update)
        mass_kv = {
            kind: next(r["kv"] for r in path if r["controller"] == kind and r["kp"] == args.mass_kp)
            for kind in CONTROLLERS
        }
        mass_cfg = dataclasses.replace(cfg, duration=args.mass_duration)
        mass_rows, _ = tip_mass_study(
            mass_cfg, args.tip_masses, args.mass_kp, mass_kv, progress=bar.update
        )

    examples: dict[str, list] = {}
    pick = sorted({kps[int(i)] for i in np.linspace(0, len(kps) - 1, min(4, len(kps)))})
    env = cfg.make_env()
    try:
        for kind in CONTROLLERS:
            for r in path:
                if r["controller"] == kind and r["kp"] in pick:
                    pol = make_controller(kind, env, r["kp"], r["kv"], cfg.q1d)
                    examples.setdefault(kind, []).append(
                        (r["kp"], r["kv"], simulate_step(env, pol))
                    )
    finally:
        env.close()

    onset = {
        kind: next((r["kp"] for r in path if r["controller"] == kind and r["all_oscillate"]), None)
        for kind in CONTROLLERS
    }
    settings = {
        "preset": args.preset,
        "sensor": args.sensor,
        "start_deg": math.degrees(HANGING[0]),
        "q1d_deg": math.degrees(cfg.q1d),
        "step_deg": args.step_deg,
        "duration_s": args.duration,
        "dt_s": DT,
        "torque_limit": params.torque_limit,
        "kp": kps,
        "kv_candidates": kvs.tolist(),
        "refine": args.refine,
        "tol_percent_points": args.tol,
        "tip_masses_kg": args.tip_masses,
        "mass_kp": args.mass_kp,
        "mass_kv": mass_kv,
        "mass_duration_s": args.mass_duration,
    }
    written = [
        write_csv(out / "optimal_path.csv", path, PATH_COLUMNS),
        write_csv(out / "grid.csv", grid, GRID_COLUMNS),
        write_csv(out / "tip_mass.csv", mass_rows, MASS_COLUMNS),
    ]
    unit = torque_unit(params)
    onset_text = ", ".join(
        f"{kind}: "
        + (f"Kp = {kp:g} {unit}/rad" if kp is not None else f"none up to Kp = {kps[-1]:g}")
        for kind, kp in onset.items()
    )
    md = "\n".join(
        [
            "# Joint-1 PD study (NTUA Pendubot lab, 3.1-3.2)",
            "",
            f"Preset `{args.preset}` (torque in {unit}, limit {params.torque_limit:g} {unit}), "
            "sensor "
            f"`{args.sensor}`, step q1: {math.degrees(HANGING[0]):g} -> "
            f"{math.degrees(cfg.q1d):g} deg from hanging at rest, link 2 free, "
            f"{args.duration:g} s per run at 5 ms. Overshoot past the final value, steady-state "
            "error q1d minus the mean of the last second, 2 % settling band around the final "
            "value; optimal Kv: least overshoot without sustained oscillation, ties within "
            f"{args.tol:g} points broken by the shortest settling time.",
            "",
            f"Sustained oscillation for every Kv from: {onset_text}.",
            "",
            "## Optimal (Kp, Kv) path",
            "",
            markdown_table(path, PATH_COLUMNS, unit),
            "",
            f"## Tip mass at Kp = {args.mass_kp:g}",
            "",
            "Each controller at its optimal Kv of the unloaded arm at this Kp; "
            f"{args.mass_duration:g} s per run. `pd+g nominal`: compensation from the unloaded "
            "arm's model (the load unknown); `pd+g plant`: from the loaded arm's. Analytic: "
            "the root of Kp e = G1_plant(q) - G1_comp(q) at rest with link 2 hanging, "
            "q1 = q1d - e (G1_comp = 0 for PD).",
            "",
            markdown_table(mass_rows, MASS_COLUMNS, unit),
            "",
        ]
    )
    md_path = out / "pd_study.md"
    with atomic_path(md_path) as tmp:
        tmp.write_text(md, encoding="utf-8")
    written.append(md_path)
    written.append(
        write_json_atomic(
            out / "summary.json",
            _json_clean(
                {
                    "pendubot_gym": pendubot_gym.__version__,
                    "settings": settings,
                    "oscillation_onset_kp": onset,
                    "optimal_path": path,
                    "tip_mass": mass_rows,
                }
            ),
        )
    )
    written += make_plots(out, cfg, path, grid, mass_rows, examples, args.mass_kp)

    short = ("controller", "kp", "kv", "overshoot", "sse_deg", "oscillating")
    print(markdown_table(path, short, unit))
    print(f"sustained oscillation for every Kv from: {onset_text}")
    print(
        markdown_table(
            mass_rows, ("tip_mass_kg", "controller", "sse_deg", "sse_analytic_deg", "overshoot")
        )
    )
    print(f"({time.perf_counter() - t0:.1f} s)")
    for p in written:
        print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
