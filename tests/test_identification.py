"""Energy-based identification (Block & Spong): the method recovers the true parameters.

The true parameters are the presets' (the identification never sees them); the
recorded data come from the simulator or, in one test, from an independent
adaptive DOP853 integration of the model with a continuous torque.
"""

import json
import math

import gymnasium as gym
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import pendubot_gym  # noqa: F401
from pendubot_gym.analysis.identification import (
    THETA_NAMES,
    energy_identification,
    energy_regressors,
    identify_energy,
    make_excitation,
    paired_torque,
    record_trajectory,
    work_integral,
)
from pendubot_gym.lab import identify as identify_cli
from pendubot_gym.models import pendubot as pb

P = pb.PendubotParams.preset("block_spong")
TRUE = np.array([getattr(P, name) for name in THETA_NAMES])


def rel_errors(theta, true=TRUE):
    return (np.asarray(theta) - true) / true


def record(sensor="ideal", seed=0, excitation="pulse", **kwargs):
    env = gym.make("PendubotSwingUp-v0", sensor=sensor)
    try:
        return record_trajectory(env, excitation, seed=seed, **kwargs)
    finally:
        env.close()


@pytest.fixture(scope="module")
def ideal_run():
    return record("ideal", seed=0)


@pytest.fixture(scope="module")
def encoder_runs():
    return [record("encoder", seed=s) for s in (0, 1, 2)]


# --------------------------------------------------------------------------
# The regressors and the work integral against the model.
# --------------------------------------------------------------------------


@pytest.mark.parametrize("preset", ["block_spong", "block_spong_inch", "shoji", "realaigym"])
def test_regressors_give_the_models_energy(preset):
    """DL @ theta is the model's own K + V (eqs. 5, 6), and its first three columns give K."""
    p = pb.PendubotParams.preset(preset)
    theta = np.array([getattr(p, name) for name in THETA_NAMES])
    rng = np.random.default_rng(1)
    x = np.concatenate(
        [rng.uniform(-np.pi, np.pi, (200, 2)), rng.uniform(-20, 20, (200, 2))], axis=1
    )
    dl = energy_regressors(x[:, :2], x[:, 2:], g=p.g)
    assert dl.shape == (200, 5)
    scale = np.abs(pb.total_energy(p, x)).max()
    np.testing.assert_allclose(dl @ theta, pb.total_energy(p, x), rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(
        dl[:, :3] @ theta[:3], pb.kinetic_energy(p, x), rtol=0, atol=1e-12 * scale
    )


def test_work_integral_is_the_cumulative_trapezoid():
    t = np.linspace(0.0, 2.0, 2001)
    w = work_integral(t, np.cos(t), np.full_like(t, 3.0))  # integral of 3 cos t = 3 sin t
    assert w[0] == 0.0
    np.testing.assert_allclose(w, 3.0 * np.sin(t), atol=1e-6)


def test_exact_trajectory_of_an_independent_integrator():
    """Identification recovers theta to 1e-4 from an adaptive DOP853 solution.

    Excitation: the continuous torque 2 sin(2 pi 0.7 t) + 1 sin(2 pi 1.3 t) V for 5 s from a
    moving start (so that DL(t_0) matters), sampled every 1 ms (no zero-order hold, no env).
    """

    def tau(t):
        return 2.0 * np.sin(2 * np.pi * 0.7 * t) + 1.0 * np.sin(2 * np.pi * 1.3 * t)

    t = np.arange(0.0, 5.0 + 1e-12, 1e-3)
    sol = solve_ivp(
        lambda s, x: pb.dynamics(P, x, tau(s)),
        (0.0, t[-1]),
        [-np.pi / 2 + 0.3, 0.5, 1.0, -2.0],
        method="DOP853",
        t_eval=t,
        rtol=1e-11,
        atol=1e-11,
    )
    x = sol.y.T
    theta = identify_energy(t, x[:, :2], x[:, 2:], tau(t), g=P.g)
    assert np.abs(rel_errors(theta)).max() < 1e-4


# --------------------------------------------------------------------------
# Accuracy on the env (issue 3, item 1).
# --------------------------------------------------------------------------


def test_ideal_sensor_within_1_percent(ideal_run):
    """Ideal sensing: every theta within 1 % of the preset's (measured: about 0.01 %).

    Excitation: the default "pulse", 2.5 V (0.25 of the limit) for 0.6 s then 0, 10 s from
    the env's random start near hanging (seed 0), block_spong, 5 ms sampling.
    """
    assert "pulse of 2.5 V for 0.6 s" in ideal_run.excitation
    err = rel_errors(identify_energy(ideal_run.t, ideal_run.q, ideal_run.dq, ideal_run.tau))
    assert np.abs(err).max() < 0.01, dict(zip(THETA_NAMES, err, strict=True))


def test_encoder_sensor_within_5_percent(encoder_runs):
    """Encoders (1024 counts/rev, three-sample finite-difference velocities): within 5 %.

    Excitation: the default "pulse", 2.5 V for 0.6 s then 0, 10 s from near hanging, seeds
    0, 1, 2 (measured worst 2.0 %, 2.1 %, 1.8 %; over 100 other seeds the worst is 3.1 %).
    """
    for traj in encoder_runs:
        assert traj.sensor == "encoder"
        err = rel_errors(identify_energy(traj.t, traj.q, traj.dq, traj.tau, g=P.g))
        assert np.abs(err).max() < 0.05, dict(zip(THETA_NAMES, err, strict=True))


def test_wrong_g_or_torque_gives_clearly_wrong_parameters(ideal_run):
    """The test above is sensitive: corrupted inputs move the parameters as physics says.

    Excitation: the default pulse (2.5 V for 0.6 s), ideal sensing, seed 0. A g 10 % too large
    divides theta4 and theta5 by 1.1 (V = theta4 g sin q1 + ...) and leaves theta1..3; a torque
    10 % too large scales every theta by 1.1 (the work is linear in it); a torque 20 ms late
    breaks the energy balance.
    """
    t, q, dq, tau = ideal_run.t, ideal_run.q, ideal_run.dq, ideal_run.tau
    err = rel_errors(identify_energy(t, q, dq, tau, g=1.1 * P.g))
    np.testing.assert_allclose(err[3:], 1 / 1.1 - 1, atol=2e-3)  # -9.1 %
    np.testing.assert_allclose(err[:3], 0.0, atol=2e-3)
    err = rel_errors(identify_energy(t, q, dq, 1.1 * tau, g=P.g))
    np.testing.assert_allclose(err, 0.1, atol=2e-3)
    late = np.concatenate([np.zeros(4), tau[:-4]])
    err = rel_errors(identify_energy(t, q, dq, late, g=P.g))
    assert np.abs(err).min() > 0.03
    wrong_sign = rel_errors(identify_energy(t, q, dq, -tau, g=P.g))
    assert np.abs(wrong_sign).max() > 0.5


def test_paired_torque_is_the_zero_order_hold_work():
    """The pairing of the held torque with the samples matters, and ours is right.

    Excitation: "chirp", 1 V from 0.2 to 3 Hz, 10 s, ideal sensing, seed 0. Pairing each
    dq1[k] with the mean of the torques before and after t_k errs by < 0.1 %; pairing it with
    the torque of step k (held after t_k) errs by more than 1 % in theta3.
    """
    traj = record("ideal", excitation="chirp", amplitude=1.0)
    u = traj.torque
    np.testing.assert_array_equal(traj.tau, paired_torque(u))
    np.testing.assert_allclose(traj.tau[1:-1], 0.5 * (u[:-1] + u[1:]))
    assert traj.tau[0] == u[0] and traj.tau[-1] == u[-1]
    # The trapezoid with the paired torque is the held torque times the trapezoid of dq1.
    held = np.concatenate([[0.0], np.cumsum(u * 0.5 * (traj.dq[:-1, 0] + traj.dq[1:, 0]))])
    w = work_integral(traj.t, traj.dq[:, 0], traj.tau)
    dt = traj.t[1]
    bound = np.abs(np.diff(u, prepend=u[0])).max() * np.abs(traj.dq[:, 0]).max() * dt / 4
    assert np.abs(w[1:-1] - dt * held[1:-1]).max() <= bound + 1e-12
    ours = rel_errors(identify_energy(traj.t, traj.q, traj.dq, traj.tau, g=P.g))
    forward = rel_errors(identify_energy(traj.t, traj.q, traj.dq, np.append(u, u[-1]), g=P.g))
    assert np.abs(ours).max() < 1e-3
    assert np.abs(forward).max() > 1e-2


# --------------------------------------------------------------------------
# The recorder.
# --------------------------------------------------------------------------


def test_record_trajectory_reads_the_observation(ideal_run, encoder_runs):
    traj = ideal_run
    n = 2000
    assert traj.t.shape == (n + 1,) and traj.q.shape == (n + 1, 2) and traj.dq.shape == (n + 1, 2)
    assert traj.torque.shape == (n,) and traj.tau.shape == (n + 1,)
    assert traj.state.shape == (n + 1, 4)
    np.testing.assert_allclose(traj.t[-1], 10.0)
    np.testing.assert_allclose(traj.q, pb.wrap_angle(traj.state[:, :2]), atol=1e-6)
    np.testing.assert_allclose(traj.dq, traj.state[:, 2:], rtol=1e-6, atol=1e-6)
    # The pulse: 2.5 V over the first 0.6 s (120 steps), then nothing.
    np.testing.assert_allclose(traj.torque[:120], 2.5, rtol=1e-6)
    assert np.all(traj.torque[120:] == 0.0)
    # Encoder angles are whole counts; velocities are not the true ones.
    enc = encoder_runs[0]
    counts = enc.q / (2 * np.pi / 1024)
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-3)
    assert np.abs(enc.dq - enc.state[:, 2:]).max() > 0.1


def test_make_excitation_shapes():
    t = np.arange(0.0, 10.0, 0.005)
    for name in ("pulse", "step", "chirp", "multisine"):
        u_of_t = make_excitation(name, 3.0, 10.0)
        u = np.array([u_of_t(s) for s in t])
        assert np.abs(u).max() <= 3.0 and np.abs(u).max() > 2.9
    pulse = make_excitation("pulse", 2.0, 10.0, width=0.5)
    assert pulse(0.0) == 2.0 and pulse(0.499) == 2.0 and pulse(0.5) == 0.0
    with pytest.raises(ValueError, match="unknown excitation"):
        make_excitation("square", 1.0, 10.0)
    with pytest.raises(ValueError, match="amplitude"):
        make_excitation("step", math.nan, 10.0)


def test_record_trajectory_callable_and_errors():
    env = gym.make("PendubotSwingUp-v0")
    traj = record_trajectory(env, lambda t: 1.0 if t < 0.1 else -1.0, duration=1.0, seed=0)
    assert traj.excitation == "callable <lambda>" and traj.torque[0] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="unknown excitation"):
        record_trajectory(env, "square")
    with pytest.raises(ValueError, match="beyond the torque limit"):
        record_trajectory(env, "step", amplitude=12.0, duration=1.0)
    with pytest.raises(ValueError, match="non-finite"):
        record_trajectory(env, lambda t: math.nan, duration=1.0)
    with pytest.raises(ValueError, match="observation's bounds"):
        record_trajectory(env, "step", amplitude=8.0, duration=5.0, seed=0)
    with pytest.raises(ValueError, match="episode ended"):
        record_trajectory(env, "pulse", duration=12.0, seed=0)
    with pytest.raises(ValueError, match="duration"):
        record_trajectory(env, "pulse", duration=0.01)
    env.close()


# --------------------------------------------------------------------------
# Bad input.
# --------------------------------------------------------------------------


def test_identify_energy_rejects_bad_input(ideal_run):
    t, q, dq, tau = ideal_run.t, ideal_run.q, ideal_run.dq, ideal_run.tau
    with pytest.raises(ValueError, match=r"q must have shape"):
        identify_energy(t, q[:-1], dq, tau)
    with pytest.raises(ValueError, match=r"dq must have shape"):
        identify_energy(t, q, dq[:, :1], tau)
    with pytest.raises(ValueError, match=r"tau must have shape"):
        identify_energy(t, q, dq, tau[:, None])
    with pytest.raises(ValueError, match=r"t must have shape"):
        identify_energy(t[:, None], q, dq, tau)
    bad = dq.copy()
    bad[7, 1] = np.nan
    with pytest.raises(ValueError, match="dq must be finite; sample 7"):
        identify_energy(t, q, bad, tau)
    with pytest.raises(ValueError, match="tau must be finite"):
        identify_energy(t, q, dq, np.where(t > 1, np.inf, tau))
    with pytest.raises(ValueError, match="strictly increasing"):
        identify_energy(t[::-1], q, dq, tau)
    with pytest.raises(ValueError, match="at least skip"):
        identify_energy(t[:12], q[:12], dq[:12], tau[:12])
    with pytest.raises(ValueError, match="skip"):
        identify_energy(t, q, dq, tau, skip=0)
    with pytest.raises(ValueError, match="g must be"):
        identify_energy(t, q, dq, tau, g=-9.81)
    with pytest.raises(ValueError, match="array of numbers"):
        identify_energy(t, "abc", dq, tau)


def test_energy_identification_diagnostics(ideal_run):
    t, q, dq, tau = ideal_run.t, ideal_run.q, ideal_run.dq, ideal_run.tau
    res = energy_identification(t, q, dq, tau, g=P.g, skip=10)
    np.testing.assert_array_equal(res.theta, identify_energy(t, q, dq, tau, g=P.g))
    assert res.n_equations == t.size - 10 and res.regressor.shape == (t.size - 10, 5)
    assert 1.0 <= res.condition_number < 10.0 and res.relative_residual < 1e-3
    # The energy theorem holds on the data with the true parameters.
    assert np.linalg.norm(res.regressor @ TRUE - res.work) < 1e-3 * np.linalg.norm(res.work)
    params = res.as_params(P)
    assert params.theta3 == pytest.approx(res.theta[2]) and params.l1 == P.l1
    assert set(res.as_dict()) >= set(THETA_NAMES) | {"condition_number", "relative_residual"}


# --------------------------------------------------------------------------
# The command.
# --------------------------------------------------------------------------


def test_identify_command_prints_and_writes_json(tmp_path, capsys):
    out = tmp_path / "id.json"
    assert identify_cli.main(["--sensor", "encoder", "--seed", "1", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "excitation: pulse of 2.5 V for 0.6 s, then 0" in text
    assert all(name in text for name in THETA_NAMES) and f"wrote {out}" in text
    data = json.loads(out.read_text())
    assert data["sensor"] == "encoder" and data["preset"] == "block_spong"
    for name in THETA_NAMES:
        assert data["true"][name] == getattr(P, name)
        assert abs(data["identified"][name] / data["true"][name] - 1) < 0.05
        assert data["relative_error"][name] == pytest.approx(
            data["identified"][name] / data["true"][name] - 1
        )
    assert not list(tmp_path.glob(".*.tmp"))


def test_identify_command_through_the_lab_dispatcher(capsys):
    from pendubot_gym.lab.__main__ import main as lab_main

    assert lab_main(["identify", "--excitation", "step", "--duration", "5"]) == 0
    text = capsys.readouterr().out
    assert "excitation: step of 2.5 V" in text
    assert lab_main(["identify", "--sensor", "encoder", "--duration", "12"]) == 0  # > 10 s episode
    assert "12 s from near hanging" in capsys.readouterr().out
    assert lab_main(["identify", "--excitation", "step", "--amplitude", "8"]) == 2
    assert "observation's bounds" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        lab_main(["identify", "--sensor", "sonar"])
    assert exc.value.code == 2
