"""The cyclic-output balance controller's compiled law against its numpy form.

:meth:`CyclicOutputBalance.torque` computes the law (44) / (51) in one numba kernel
(``_cyclic_output_law``): the outputs' derivatives on the jets' circle of nodes
(:func:`output_derivatives`), the solve with the decoupling matrix and the normal
form (:func:`normal_form_torque`). These tests keep it equal to the numpy form
(:meth:`CyclicOutputBalance.law`) to round-off at random states of the paper's
chains and of random pivot chains, and a closed loop on it equal to one on the numpy
law.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import pendubot_gym  # noqa: F401  (registers the envs)
from pendubot_gym.control import pivot as pv
from pendubot_gym.envs.pivot import knee_bend_reference
from pendubot_gym.episodes import run_episode
from pendubot_gym.models import chains as ch

B = ch.PRESETS["spring_two_link"]
C = ch.PRESETS["three_link"]
QB = np.array(ch.SPRING_TWO_LINK_EQUILIBRIUM)
QC = ch.three_link_equilibrium(C)[0]


def random_pivot_chain(rng, n_links: int) -> ch.ChainParams:
    """Random lengths (0.3-1.2 m) and masses (0.5-8 kg), g 9.81 or 0, a spring or none."""
    return ch.ChainParams(
        lengths=tuple(rng.uniform(0.3, 1.2, n_links)),
        masses=tuple(rng.uniform(0.5, 8.0, n_links)),
        g=float(rng.choice([0.0, 9.81])),
        spring=float(rng.choice([0.0, rng.uniform(1.0, 20.0)])),
    )


def near(rng, q_e, n: int, spread: float) -> np.ndarray:
    """A state near the equilibrium ``q_e``: angles within ``spread`` rad, rates N(0, 1)."""
    return np.concatenate([q_e + rng.uniform(-spread, spread, n), rng.normal(0.0, 1.0, n)])


CASES = [("IV-B", B, QB, 4.0, 1.3), ("IV-C", C, QC, 5.0, 1.0)]


def compiled(params, q_e, K, x, v_ext, pole=1.0, R=None):
    """The compiled law's ``(u, w, Y, M)`` at ``x``, ``v_ext`` and references ``R``."""
    m = params.n_inputs
    out = [np.full(m, np.nan), np.full(m, np.nan), np.full((m, 4), np.nan)]
    out.append(np.full((m, m), np.nan))
    R = np.zeros((m, 4)) if R is None else R
    gains = pv.error_gains(pole)
    pv._cyclic_output_law(params.vector, q_e, K, gains, x, v_ext, R, pv._ROOTS, *out)
    return out


@pytest.mark.parametrize("name, params, q_e, K, pole", CASES, ids=[c[0] for c in CASES])
def test_compiled_output_derivatives_and_law_equal_the_numpy_form(name, params, q_e, K, pole):
    rng = np.random.default_rng(len(name))
    n, m = params.n_links, params.n_inputs
    ctrl = pv.CyclicOutputBalance(params, q_e, K, pole, 0.01, 100.0, reference=None)
    for _ in range(60):
        x = near(rng, q_e, n, 0.5)
        v_ext = rng.normal(0.0, 1.0, m - 1)
        Y0, M0 = pv.output_derivatives(params, q_e, K, x, v_ext)
        _, _, Y, M = compiled(params, q_e, K, x, v_ext, pole)
        # The jets' own round-off, eps |y| / r^3 (r about 0.03 here), bounds the gap.
        np.testing.assert_allclose(Y, Y0, rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(M, M0, rtol=1e-8, atol=1e-8)
        u0, w0 = ctrl.law(x, v_ext, 0.0)
        u, w = ctrl.compiled_law(x, v_ext, 0.0)
        np.testing.assert_allclose(w, w0, rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(u, u0, rtol=1e-8, atol=1e-8)


def test_compiled_law_tracks_the_knee_bend_references_as_the_numpy_law():
    rng = np.random.default_rng(3)
    ctrl = pv.CyclicOutputBalance(C, QC, 5.0, 1.0, 0.01, 150.0, reference=knee_bend_reference)
    for t in rng.uniform(0.0, 45.0, 20):
        x, v_ext = near(rng, QC, 3, 0.3), rng.normal(0.0, 1.0, 1)
        u0, w0 = ctrl.law(x, v_ext, t)
        u, w = ctrl.compiled_law(x, v_ext, t)
        np.testing.assert_allclose(w, w0, rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(u, u0, rtol=1e-8, atol=1e-8)


@pytest.mark.parametrize("n_links", [2, 3, 4])
def test_random_pivot_chains_and_the_normal_form(n_links):
    """The outputs' derivatives, and the torque as the numpy normal form's for the
    accelerations the law asks (``w_1`` and the extension)."""
    rng = np.random.default_rng(10 + n_links)
    for _ in range(8):
        params = random_pivot_chain(rng, n_links)
        m = params.n_inputs
        q_e = rng.uniform(-1.0, 1.0, n_links)
        for _ in range(5):
            x = near(rng, q_e, n_links, 0.4)
            v_ext = rng.normal(0.0, 1.0, m - 1)
            Y0, M0 = pv.output_derivatives(params, q_e, 3.0, x, v_ext)
            u, w, Y, M = compiled(params, q_e, 3.0, x, v_ext)
            assert np.abs(Y - Y0).max() < 1e-8 * (1.0 + np.abs(Y0).max())
            assert np.abs(M - M0).max() < 1e-8 * (1.0 + np.abs(M0).max())
            ref = pv.normal_form_torque(params, x, np.concatenate([w[:1], v_ext]))
            assert np.abs(u - ref).max() < 1e-12 * (1.0 + np.abs(ref).max())


class NumpyLaw(pv.CyclicOutputBalance):
    """The controller with the numpy law in place of the compiled one."""

    def compiled_law(self, x, v_ext, t):
        return self.law(x, v_ext, t)


def test_a_closed_loop_on_the_compiled_law_is_the_numpy_laws():
    env = gym.make("SpringAcrobotBalance-v0", episode_time=5.0)
    ours, theirs = pv.pivot_reference(env), pv.pivot_reference(env)
    theirs.__class__ = NumpyLaw
    a = run_episode(ours, env, seed=4)
    b = run_episode(theirs, env, seed=4)
    assert a["length"] == b["length"] == 500
    np.testing.assert_allclose(a["states"], b["states"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(a["torques"], b["torques"], rtol=0, atol=1e-8)
    assert np.ptp(a["torques"]) > 1.0  # the controller did work


def test_compiled_law_refuses_bad_shapes():
    ctrl = pv.CyclicOutputBalance(C, QC, 5.0, 1.0, 0.01, 150.0, reference=lambda t: np.zeros(4))
    with pytest.raises(ValueError, match="references"):
        ctrl.compiled_law(np.r_[QC, 0.0, 0.0, 0.0], [0.0], 0.0)
    with pytest.raises(ValueError, match="need x"):
        ctrl.compiled_law(np.zeros(4), [0.0], 0.0)


@pytest.mark.parametrize("name", ["flip_two_link", "spring_two_link", "three_link"])
def test_the_normal_form_takes_mass_and_gravity_from_one_pass_bit_for_bit(name):
    """normal_form_torque (the flip's torque too) as (73)-(75) from the three separate
    model functions, to the bit: mass_matrix_and_gravity shares their kinematics."""
    params = ch.PRESETS[name]
    rng = np.random.default_rng(5)
    n = params.n_links
    for _ in range(200):
        x = rng.normal(0.0, 2.0, 2 * params.n_dof)
        v = rng.normal(0.0, 3.0, params.n_inputs)
        D = ch.mass_matrix(params, x)[:n, :n]
        F = (ch.bias_vector(params, x) + ch.gravity_vector(params, x))[:n]
        ddq0 = -(D[0, 1:] @ v + F[0]) / D[0, 0]
        want = D[1:, 0] * ddq0 + D[1:, 1:] @ v + F[1:]
        assert np.array_equal(pv.normal_form_torque(params, x, v), want)
