"""The lab's joint-1 PD study: step metrics on signals with known answers, the PD
policies against the statics of the arm, and the pd-study command.

The reference values come from closed forms (second- and first-order step
responses) or from the model's potential energy by finite differences, not from
the code under test.
"""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from pendubot_gym.control.joint_pd import JointPD, JointPDGravity
from pendubot_gym.lab import pd_study
from pendubot_gym.metrics import STEP_METRICS, step_response_metrics
from pendubot_gym.models import pendubot as pb
from pendubot_gym.sim import Simulator

BASE = pb.PendubotParams.preset("block_spong")
Q0, Q1D = -90.0, -60.0  # degrees: the lab's +30 deg step from hanging


# --------------------------------------------------------------------------
# step_response_metrics on signals with known metrics
# --------------------------------------------------------------------------


def second_order(t, zeta, wn):
    """Unit step response of wn^2 / (s^2 + 2 zeta wn s + wn^2), 0 < zeta < 1."""
    wd = wn * math.sqrt(1 - zeta**2)
    return 1 - np.exp(-zeta * wn * t) * (
        np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t)
    )


def second_order_times(zeta, wn, band=0.02):
    """Exact rise (10-90 %) and settling times of :func:`second_order`, by root finding."""
    wd = wn * math.sqrt(1 - zeta**2)
    tp = math.pi / wd

    def y(t):
        return float(second_order(np.array(t), zeta, wn))

    t10 = brentq(lambda t: y(t) - 0.1, 0.0, tp)
    t90 = brentq(lambda t: y(t) - 0.9, 0.0, tp)
    # Extrema of y - 1 at k pi / wd with |y - 1| = exp(-zeta wn k pi / wd); the last
    # one outside the band is followed by the last exit crossing |y - 1| = band.
    k = math.floor(math.log(1 / band) * wd / (zeta * wn * math.pi))
    tk = k * tp
    t_zero = brentq(lambda t: y(t) - 1.0, tk, tk + tp)
    ts = brentq(lambda t: abs(y(t) - 1.0) - band, tk, t_zero)
    return t90 - t10, ts


@pytest.mark.parametrize("zeta", [0.2, 0.45, 0.7])
@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_second_order_overshoot_rise_and_settling(zeta, direction):
    wn, dt = 12.0, 1e-4
    t = np.arange(0.0, 30.0 / (zeta * wn) + 1.0, dt)
    y0, y1 = (Q0, Q1D) if direction > 0 else (Q1D, Q0)
    q = y0 + (y1 - y0) * second_order(t, zeta, wn)
    m = step_response_metrics(t, q, y1)
    assert set(m) == set(STEP_METRICS)
    expected_os = 100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert m["overshoot"] == pytest.approx(expected_os, rel=1e-4)
    assert m["overshoot_target"] == pytest.approx(expected_os, rel=1e-4)
    assert m["peak_time"] == pytest.approx(math.pi / (wn * math.sqrt(1 - zeta**2)), abs=dt)
    tr, ts = second_order_times(zeta, wn)
    assert m["rise_time"] == pytest.approx(tr, abs=2e-6)
    assert ts <= m["settling_time"] <= ts + dt + 1e-9  # first sample after the last exit
    assert abs(m["steady_state_error"]) < 1e-9


def test_first_order_has_no_overshoot_and_known_times():
    tau, dt = 0.4, 1e-4
    t = np.arange(0.0, 12.0, dt)
    q = Q0 + (Q1D - Q0) * (1 - np.exp(-t / tau))
    m = step_response_metrics(t, q, Q1D)
    # The final value is the mean of the last second, a hair below the record's end.
    assert m["overshoot"] < 1e-6 and m["overshoot_target"] == 0.0
    assert m["rise_time"] == pytest.approx(tau * math.log(9), abs=1e-6)
    assert tau * math.log(50) <= m["settling_time"] <= tau * math.log(50) + dt + 1e-9
    assert m["steady_state_error"] == pytest.approx(0.0, abs=1e-9)


def test_band_and_rise_are_relative_to_the_final_value():
    """A first-order response that stops at 70 % of the commanded step: the 2 % band is
    centred on where it stops and scaled to the step it made."""
    tau, dt = 0.3, 1e-4
    t = np.arange(0.0, 8.0, dt)
    q = Q0 + 0.7 * (Q1D - Q0) * (1 - np.exp(-t / tau))
    m = step_response_metrics(t, q, Q1D)
    assert m["steady_state_error"] == pytest.approx(0.3 * 30.0, abs=1e-6)
    assert m["rise_time"] == pytest.approx(tau * math.log(9), abs=1e-6)
    assert tau * math.log(50) <= m["settling_time"] <= tau * math.log(50) + dt + 1e-9


def test_steady_state_error_and_the_two_overshoots():
    """A response that stops at 80 % of the step and overshoots its own final value by 20 %."""
    zeta, wn = 0.456, 10.0  # overshoot exp(-pi zeta / sqrt(1 - zeta^2)) = 20 %
    t = np.arange(0.0, 8.0, 1e-3)
    q = Q0 + 0.8 * (Q1D - Q0) * second_order(t, zeta, wn)
    m = step_response_metrics(t, q, Q1D)
    os_ = math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert m["steady_state_error"] == pytest.approx(0.2 * 30.0, abs=1e-6)  # degrees
    assert m["final_value"] == pytest.approx(Q0 + 0.8 * 30.0, abs=1e-6)
    assert m["overshoot"] == pytest.approx(100 * os_, rel=1e-3)
    # Past the target: the peak 0.8 (1 + os) of the step is short of it -> 0.
    assert m["overshoot_target"] == 0.0
    q = Q0 + 0.9 * (Q1D - Q0) * second_order(t, zeta, wn)
    m = step_response_metrics(t, q, Q1D)
    assert m["overshoot_target"] == pytest.approx(100 * (0.9 * (1 + os_) - 1), rel=1e-3)


def test_sustained_oscillation_never_settles():
    t = np.arange(0.0, 5.0, 1e-3)
    q = Q1D + 3.0 * np.sin(2 * math.pi * 2.0 * t) - 30.0 * np.exp(-5 * t)
    m = step_response_metrics(t, q, Q1D)
    assert math.isnan(m["settling_time"])
    assert m["peak_to_peak_final"] == pytest.approx(6.0, rel=1e-3)


def test_final_window_is_the_last_second():
    t = np.arange(0.0, 3.0, 0.01)
    q = np.where(t < 2.0 - 1e-9, Q0 + 20.0, Q0 + 25.0)
    q[0] = Q0
    m = step_response_metrics(t, q, Q1D)
    assert m["final_value"] == pytest.approx(Q0 + 25.0)
    assert m["steady_state_error"] == pytest.approx(5.0)


@pytest.mark.parametrize(
    "t, q, q1d, kw, match",
    [
        (np.arange(10.0), np.zeros(9), 1.0, {}, "same length"),
        (np.arange(10.0)[::-1], np.zeros(10), 1.0, {}, "strictly increasing"),
        (np.arange(10.0), np.r_[np.zeros(9), np.nan], 1.0, {}, "finite"),
        (np.arange(10.0), np.zeros(10), 0.0, {}, "no step"),
        (np.arange(10.0), np.zeros(10), math.inf, {}, "finite"),
        (np.linspace(0, 0.5, 10), np.zeros(10), 1.0, {}, "shorter than final_window"),
        (np.arange(10.0), np.zeros(10), 1.0, {"band": 0.0}, "band"),
        (np.arange(10.0), np.zeros(10), 1.0, {"final_window": -1.0}, "final_window"),
        (np.arange(2.0), np.zeros(2), 1.0, {}, "at least 3"),
        (np.zeros((3, 3)), np.zeros((3, 3)), 1.0, {}, "one-dimensional"),
    ],
)
def test_bad_input_is_a_clear_error(t, q, q1d, kw, match):
    with pytest.raises(ValueError, match=match):
        step_response_metrics(t, q, q1d, **kw)


# --------------------------------------------------------------------------
# The PD policies against the statics of the arm
# --------------------------------------------------------------------------


def g1_from_potential(params, q1, q2, h=1e-6):
    """Gravity torque on joint 1, dP/dq1 by central differences of the potential energy."""
    p = pb.potential_energy
    return float((p(params, [q1 + h, q2]) - p(params, [q1 - h, q2])) / (2 * h))


def static_error(plant, kp, q1d, comp=None):
    """e = q1d - q1 at rest, link 2 hanging: Kp e = G1_plant - G1_comp (by finite differences)."""

    def f(e):
        q1 = q1d - e
        q2 = -math.pi / 2 - q1
        g = g1_from_potential(plant, q1, q2)
        if comp is not None:
            g -= g1_from_potential(comp, q1, q2)
        return kp * e - g

    return brentq(f, 0.0, q1d + math.pi / 2)


def obs_of(x):
    q1, q2, dq1, dq2 = x
    return np.array([math.cos(q1), math.sin(q1), math.cos(q2), math.sin(q2), dq1, dq2])


def run_policy(policy, plant, seconds, dt=0.005):
    """Closed loop on the shared RK4 simulator from hanging at rest; returns q1 (rad) per step."""
    sim = Simulator(pb.state_derivative, plant.vector, dt, 5, [-math.pi / 2, 0.0, 0.0, 0.0])
    n = int(round(seconds / dt))
    q1 = np.empty(n + 1)
    q1[0] = sim.x[0]
    state = None
    for k in range(n):
        a, state = policy.predict(obs_of(sim.x), state, episode_start=[k == 0])
        sim.step(float(a[0]) * plant.torque_limit)
        q1[k + 1] = sim.x[0]
    return dt * np.arange(n + 1), q1


@pytest.mark.parametrize("kp, kv, m", [(20.0, 3.0, 0.0), (10.0, 3.0, 0.3), (5.0, 2.5, 0.2)])
def test_pd_steady_state_error_matches_the_statics(kp, kv, m):
    plant = pb.with_tip_mass(BASE, m)
    q1d = math.radians(Q1D)
    pol = JointPD(kp, kv, q1d, dt=0.005, torque_limit=plant.torque_limit)
    t, q1 = run_policy(pol, plant, 25.0)
    sse = step_response_metrics(t, np.degrees(q1), Q1D)["steady_state_error"]
    expected = math.degrees(static_error(plant, kp, q1d))
    assert expected > 1.0  # gravity holds the arm visibly short of the target
    assert sse == pytest.approx(expected, abs=0.02)


@pytest.mark.parametrize("m", [0.0, 0.3])
def test_gravity_compensation_removes_the_error(m):
    kp, kv = 20.0, 4.0
    plant = pb.with_tip_mass(BASE, m)
    q1d = math.radians(Q1D)
    sse = {}
    for label, comp in (("plant", plant), ("nominal", BASE)):
        pol = JointPDGravity(kp, kv, q1d, 0.005, plant.torque_limit, gravity_params=comp)
        t, q1 = run_policy(pol, plant, 25.0)
        sse[label] = step_response_metrics(t, np.degrees(q1), Q1D)["steady_state_error"]
    pd_error = math.degrees(static_error(plant, kp, q1d))
    assert abs(sse["plant"]) < 0.02 < pd_error / 100
    # The nominal model misses the load's m l1 g cos q1: what is left of the error.
    expected = math.degrees(static_error(plant, kp, q1d, comp=BASE))
    assert sse["nominal"] == pytest.approx(expected, abs=0.02)
    if m > 0:
        assert 0.5 < expected < pd_error


def test_compensation_torque_is_the_joint1_gravity_torque():
    rng = np.random.default_rng(0)
    plant = pb.with_tip_mass(BASE, 0.2)
    pol = JointPDGravity(0.0, 0.0, 0.0, 0.005, 1e9, gravity_params=plant)
    for q1, q2 in rng.uniform(-math.pi, math.pi, size=(20, 2)):
        x = np.array([q1, q2, 0.3, -0.2])
        assert pol.torque(x) == pytest.approx(g1_from_potential(plant, q1, q2), abs=1e-6)


def test_pd_law_saturation_and_batch_contract():
    pol = JointPD(10.0, 2.0, math.radians(Q1D), dt=0.005, torque_limit=10.0)
    x = np.array([-math.pi / 2, 0.4, 0.5, -1.0])  # 30 deg short, moving up at 0.5 rad/s
    u = 10.0 * math.radians(30.0) - 2.0 * 0.5
    a, mem = pol.predict(obs_of(x))
    assert a.shape == (1,) and a.dtype == np.float32
    assert float(a[0]) == pytest.approx(u / 10.0, rel=1e-6)
    strong = JointPD(100.0, 0.0, math.radians(Q1D), dt=0.005, torque_limit=10.0)
    assert float(strong.predict(obs_of(x))[0][0]) == 1.0  # 52 V asked, 10 V given
    batch = np.stack([obs_of(x), obs_of([-1.0, 0.0, 0.0, 0.0]), obs_of([0.5, 0.0, 0.0, 0.0])])
    a, mem = pol.predict(batch, episode_start=[True, True, True])
    assert a.shape == (3, 1) and mem.shape == (3, pol.memory_size)
    # Past the target the error changes sign; wrapping keeps the law continuous at +-pi.
    far = JointPD(1.0, 0.0, math.radians(170.0), dt=0.005, torque_limit=100.0)
    assert far.torque(np.array([math.radians(-170.0), 0, 0, 0])) == pytest.approx(
        math.radians(-20.0)
    )


def test_bad_gains_and_missing_model_are_errors():
    with pytest.raises(ValueError, match="kp"):
        JointPD(-1.0, 1.0, 0.0, 0.005, 10.0)
    with pytest.raises(ValueError, match="kv"):
        JointPD(1.0, math.nan, 0.0, 0.005, 10.0)
    with pytest.raises(ValueError, match="q1d"):
        JointPD(1.0, 1.0, math.inf, 0.005, 10.0)
    with pytest.raises(ValueError, match="gravity_params"):
        JointPDGravity(1.0, 1.0, 0.0, 0.005, 10.0, gravity_params=None)


def test_from_env_takes_period_limit_and_nominal_model():
    import gymnasium as gym

    plant = pb.with_tip_mass(BASE, 0.1)
    env = gym.make("PendubotSwingUp-v0", params=plant, dt=0.01)
    try:
        pol = JointPDGravity.from_env(env, 5.0, 1.0, 0.0)
        assert pol.dt == 0.01 and pol.torque_limit == 10.0
        assert pol.gravity_params == env.unwrapped.nominal_params
        assert JointPD.from_env(env, 5.0, 1.0, 0.0).dt == 0.01
    finally:
        env.close()


# --------------------------------------------------------------------------
# The study
# --------------------------------------------------------------------------


def test_choose_kv_rules():
    def row(kv, os_, ts, osc=False):
        return {"kv": kv, "overshoot": os_, "settling_time": ts, "oscillating": osc}

    rows = [
        row(0.0, 0.0, math.nan, osc=True),  # oscillates: never chosen while others exist
        row(1.0, 30.0, 0.5),
        row(2.0, 1.5, 0.30),  # within tol of the minimum, fastest -> chosen
        row(3.0, 0.2, 0.40),
        row(4.0, 0.1, 0.60),
        row(5.0, 0.1, math.nan),
    ]
    assert pd_study.choose_kv(rows, tol=2.0)["kv"] == 2.0
    assert pd_study.choose_kv(rows, tol=0.05)["kv"] == 4.0  # strict: least overshoot
    rows.append(row(6.0, 0.15, 0.30))
    assert pd_study.choose_kv(rows, tol=2.0)["kv"] == 2.0  # settling tie -> smaller Kv
    every = [row(1.0, 50.0, math.nan, True), row(2.0, 10.0, math.nan, True)]
    assert pd_study.choose_kv(every, tol=2.0)["kv"] == 2.0


def test_analytic_error_agrees_with_finite_differences():
    plant = pb.with_tip_mass(BASE, 0.25)
    q1d = math.radians(Q1D)
    for kp in (3.0, 20.0, 300.0):
        got = pd_study.analytic_error(plant, kp, q1d, -math.pi / 2)
        assert got == pytest.approx(static_error(plant, kp, q1d), abs=1e-8)
        got = pd_study.analytic_error(plant, kp, q1d, -math.pi / 2, comp=BASE)
        assert got == pytest.approx(static_error(plant, kp, q1d, comp=BASE), abs=1e-8)


def test_pd_study_command_writes_its_files(tmp_path, capsys):
    out = tmp_path / "study"
    argv = [
        "--out",
        str(out),
        "--kp",
        "5,50",
        "--kv-points",
        "5",
        "--kv-min",
        "0.5",
        "--kv-max",
        "20",
        "--refine",
        "2",
        "--duration",
        "3",
        "--tip-masses",
        "0,0.3",
        "--mass-kp",
        "50",
        "--mass-duration",
        "8",
        "--no-progress",
    ]
    assert pd_study.main(argv) == 0
    text = capsys.readouterr().out
    names = [
        "optimal_path.csv",
        "grid.csv",
        "tip_mass.csv",
        "pd_study.md",
        "summary.json",
        "optimal_path.png",
        "vs_kp.png",
        "tip_mass.png",
        "step_responses.png",
    ]
    for name in names:
        path = out / name
        assert path.is_file() and path.stat().st_size > 0, name
        assert f"wrote {path}" in text
        if name.endswith(".png"):
            assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".*.tmp"))  # atomic writes leave no temporaries

    path = list(csv.DictReader((out / "optimal_path.csv").open()))
    assert [(r["controller"], float(r["kp"])) for r in path] == [
        ("pd", 5.0),
        ("pd", 50.0),
        ("pd+g", 5.0),
        ("pd+g", 50.0),
    ]
    grid = list(csv.DictReader((out / "grid.csv").open()))
    assert len(grid) == 2 * 2 * (1 + 5 + 2)
    for r in path:  # the chosen Kv was simulated and is the grid's best by the rule
        rows = [g for g in grid if g["controller"] == r["controller"] and g["kp"] == r["kp"]]
        assert r["kv"] in {g["kv"] for g in rows}
        assert r["oscillating"] == "0"
    sse = {(r["controller"], float(r["kp"])): float(r["sse_deg"]) for r in path}
    q1d = math.radians(Q1D)
    for kp in (5.0, 50.0):
        # 3 s runs: link 2 still swings, so a loose check against the statics.
        assert sse["pd", kp] == pytest.approx(math.degrees(static_error(BASE, kp, q1d)), abs=0.3)
        assert abs(sse["pd+g", kp]) < 0.3

    mass = {
        (float(r["tip_mass_kg"]), r["controller"]): r
        for r in csv.DictReader((out / "tip_mass.csv").open())
    }
    assert len(mass) == 6
    plant = pb.with_tip_mass(BASE, 0.3)
    assert float(mass[0.3, "pd"]["sse_deg"]) == pytest.approx(
        math.degrees(static_error(plant, 50.0, q1d)), abs=0.05
    )
    assert float(mass[0.3, "pd+g nominal"]["sse_deg"]) == pytest.approx(
        math.degrees(static_error(plant, 50.0, q1d, comp=BASE)), abs=0.05
    )
    assert abs(float(mass[0.3, "pd+g plant"]["sse_deg"])) < 0.05

    summary = json.loads((out / "summary.json").read_text())
    assert summary["settings"]["start_deg"] == pytest.approx(-90.0)
    assert summary["settings"]["q1d_deg"] == pytest.approx(-60.0)
    assert set(summary["oscillation_onset_kp"]) == {"pd", "pd+g"}
    md = (out / "pd_study.md").read_text()
    assert "## Optimal (Kp, Kv) path" in md and "## Tip mass" in md


@pytest.mark.parametrize(
    "args",
    [["--kp", "-1"], ["--kp", "a,b"], ["--duration", "0.5"], ["--kv-min", "5", "--kv-max", "1"]],
)
def test_pd_study_rejects_bad_arguments(args, tmp_path):
    with pytest.raises(SystemExit) as e:
        pd_study.main(["--out", str(tmp_path), *args])
    assert e.value.code == 2


def test_dispatcher_knows_pd_study(capsys):
    from pendubot_gym.lab.__main__ import main

    with pytest.raises(SystemExit) as e:
        main(["pd-study", "--help"])
    assert e.value.code == 0
    assert "--tip-masses" in capsys.readouterr().out
