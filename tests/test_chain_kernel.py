"""The compiled chain kernel (pendubot_gym.models.chain_kernel) against the numpy model.

The kernel and :mod:`pendubot_gym.models.chains` are two implementations of the same
mechanics (the paper's (2)) for different callers; these tests keep them equal to
round-off at random states, parameters and torques (pivot and free bases, 2 to 5
degrees of freedom and more, spring, g = 0), and check the compiled integration
against the energy balance, as tests/test_chain_models.py checks the numpy model.
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

from pendubot_gym.models import chain_kernel as ck
from pendubot_gym.models import chains as ch
from pendubot_gym.sim import rk4, rk4_integrator

derivative = numba.njit(ck.state_derivative)
integrate = rk4_integrator(ck.state_derivative)


def random_chain(rng, n_links: int, base: str) -> ch.ChainParams:
    """Random lengths (0.2-1.5 m) and masses (0.5-10 kg); g and a spring (pivots) drawn
    as 0 or not."""
    kwargs = {
        "lengths": tuple(rng.uniform(0.2, 1.5, n_links)),
        "masses": tuple(rng.uniform(0.5, 10.0, n_links)),
        "base": base,
        "g": float(rng.choice([0.0, 9.81, rng.uniform(1.0, 20.0)])),
    }
    if base == "free":
        kwargs["base_mass"] = float(rng.uniform(0.5, 10.0))
    else:
        kwargs["spring"] = float(rng.choice([0.0, rng.uniform(0.5, 50.0)]))
    return ch.ChainParams(**kwargs)


def random_state(rng, p: ch.ChainParams) -> np.ndarray:
    q = rng.uniform(-np.pi, np.pi, p.n_dof)
    if p.base == "free":
        q[-2:] = rng.uniform(-3.0, 3.0, 2)
    return np.concatenate([q, rng.normal(0.0, 3.0, p.n_dof)])


CHAINS = [(2, "pivot"), (3, "pivot"), (4, "pivot"), (5, "pivot"), (2, "free"), (3, "free")]


@pytest.mark.parametrize("n_links, base", CHAINS)
def test_state_derivative_equals_the_numpy_model(n_links, base):
    rng = np.random.default_rng(100 * n_links + len(base))
    worst = 0.0
    for _ in range(40):
        p = random_chain(rng, n_links, base)
        for _ in range(10):
            x = random_state(rng, p)
            u = rng.normal(0.0, 20.0, p.n_inputs)
            ref = ch.dynamics(p, x, u)
            out = np.full(2 * p.n_dof, np.nan)
            derivative(x, u, p.vector, out)
            worst = max(worst, np.abs(out - ref).max() / np.abs(ref).max())
    assert worst < 2e-12, worst


@pytest.mark.parametrize("name", list(ch.PRESETS))
def test_presets_scalar_torque_and_the_largest_chain(name):
    p = ch.PRESETS[name]
    rng = np.random.default_rng(1)
    out = np.empty(2 * p.n_dof)
    for _ in range(50):
        x = random_state(rng, p)
        u = rng.normal(0.0, 50.0, p.n_inputs)
        derivative(x, u, p.vector, out)
        np.testing.assert_allclose(out, ch.dynamics(p, x, u), rtol=1e-12, atol=1e-12)
        if p.n_inputs == 1:  # a two-link chain takes its one torque as a float too
            derivative(x, float(u[0]), p.vector, out)
            np.testing.assert_allclose(out, ch.dynamics(p, x, u[0]), rtol=1e-12, atol=1e-12)
        derivative(x, np.zeros(p.n_inputs), p.vector, out)
        np.testing.assert_allclose(out, ch.dynamics(p, x), rtol=1e-12, atol=1e-12)
    big = random_chain(rng, ck.MAX_DOF, "pivot")
    x = random_state(rng, big)
    u = rng.normal(0.0, 20.0, big.n_inputs)
    out = np.empty(2 * big.n_dof)
    derivative(x, u, big.vector, out)
    ref = ch.dynamics(big, x, u)
    assert np.abs(out - ref).max() < 1e-11 * np.abs(ref).max()


def test_parameter_vector_layout_and_limits():
    p = ch.PRESETS["flip_two_link"]
    v = p.vector
    assert v.dtype == np.float64 and not v.flags.writeable
    np.testing.assert_array_equal(v, [2, 1, 9.81, 0.0, 1.0, 1.0, 1.0, 2.0, 1.0])
    s = ch.PRESETS["spring_two_link"].vector
    np.testing.assert_array_equal(s, [2, 0, 0.0, 5.0, 0.5, 0.75, 0.0, 7.0, 7.0])
    assert p.replace(masses=(3.0, 1.0)).vector[7] == 3.0  # a replaced chain packs anew
    too_big = ch.ChainParams(lengths=(1.0,) * (ck.MAX_DOF + 1), masses=(1.0,) * (ck.MAX_DOF + 1))
    with pytest.raises(ValueError, match="at most"):
        too_big.vector  # noqa: B018
    three = ch.PRESETS["three_link"]
    with pytest.raises(ValueError, match="scalar torque"):
        derivative(np.zeros(6), 1.0, three.vector, np.empty(6))


@pytest.mark.parametrize("n_links, base", CHAINS)
def test_kinematics_momentum_and_centre_of_mass_equal_the_numpy_model(n_links, base):
    rng = np.random.default_rng(7 * n_links + len(base))
    for _ in range(20):
        p = random_chain(rng, n_links, base)
        x = random_state(rng, p)
        pos = np.full((len(p.point_masses), 2), np.nan)
        ck.positions(x, p.vector, pos)
        np.testing.assert_allclose(pos, ch.positions(p, x), rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(
            ck.center_of_mass(x, p.vector), ch.center_of_mass(p, x), rtol=1e-13, atol=1e-13
        )
        sigma = ch.momentum(p, x)
        assert abs(ck.momentum(x, p.vector) - sigma) <= 1e-12 * max(1.0, abs(sigma))


@pytest.mark.parametrize("name", list(ch.PRESETS))
def test_compiled_rk4_equals_numpy_rk4(name):
    p = ch.PRESETS[name]
    rng = np.random.default_rng(3)
    work = np.zeros((5, 2 * p.n_dof))
    for _ in range(10):
        x0 = random_state(rng, p)
        u = rng.normal(0.0, 10.0, p.n_inputs)
        ref = rk4(lambda z, u=u: ch.dynamics(p, z, u), x0, 0.005, 4)
        x = x0.copy()
        integrate(x, u, p.vector, 0.005, 4, work)
        np.testing.assert_allclose(x, ref, rtol=1e-12, atol=1e-12)


INITIAL = {
    "spring_two_link": [np.pi / 4, np.pi / 4, 0.5, -1.0],
    "three_link": [1.1, 1.42, -1.80, 0.3, -0.5, 1.0],
    "flip_two_link": [3 * np.pi / 4, -np.pi / 4, 0.0, 1.0, -5.0, 0.0, 2.0, 4.0],
}


@pytest.mark.parametrize("name", list(ch.PRESETS))
def test_compiled_integration_conserves_energy_and_balances_the_work(name):
    # The independent check of tests/test_chain_models.py on the compiled path: without
    # torque E is conserved (to RK4's error at 0.1 ms); with constant torques
    # E(T) - E(0) = u . (q_act(T) - q_act(0)).
    p = ch.PRESETS[name]
    x0 = np.array(INITIAL[name])
    work = np.zeros((5, 2 * p.n_dof))
    x = x0.copy()
    integrate(x, np.zeros(p.n_inputs), p.vector, 1e-4, 20_000, work)  # 2 s
    scale = max(float(ch.kinetic_energy(p, x0)), float(ch.kinetic_energy(p, x)))
    assert scale > 1.0
    assert abs(ch.total_energy(p, x) - ch.total_energy(p, x0)) < 1e-9 * scale
    u = np.linspace(1.0, 2.0, p.n_inputs)
    x = x0.copy()
    integrate(x, u, p.vector, 1e-4, 10_000, work)
    done = u @ (x[1 : p.n_links] - x0[1 : p.n_links])
    assert abs(done) > 0.1
    gain = ch.total_energy(p, x) - ch.total_energy(p, x0)
    assert abs(gain - done) < 1e-8 * max(1.0, abs(done))
