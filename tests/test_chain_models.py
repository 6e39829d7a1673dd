"""The point-mass chains of Grizzle, Moog & Chevallereau (IV-B, IV-C, IV-D).

Checked against the paper's printed formulas and numbers (with the corrections
of papers/ERRATA.md), against independent computations (finite differences,
Christoffel symbols, particle mechanics, scipy quadrature, pymunk) and against
conservation laws along simulated trajectories.
"""

import math

import numpy as np
import pymunk
import pytest
from scipy.integrate import quad, solve_ivp

from pendubot_gym.models import chains as ch

NAMES = ["spring_two_link", "three_link", "flip_two_link"]


def random_states(p, rng, k=20, speed=2.0):
    q = rng.uniform(-np.pi, np.pi, (k, p.n_dof))
    dq = rng.normal(0.0, speed, (k, p.n_dof))
    return np.concatenate([q, dq], -1)


def simulate(p, x0, T, u=None, **kw):
    def f(t, x):
        return ch.dynamics(p, x, None if u is None else u(t))

    sol = solve_ivp(f, (0.0, T), x0, method="DOP853", rtol=1e-12, atol=1e-12, **kw)
    assert sol.success
    return sol


# --- parameters ---------------------------------------------------------------


def test_presets_hold_the_papers_values():
    b, c, d = (ch.ChainParams.preset(n) for n in NAMES)
    assert (b.lengths, b.masses, b.spring, b.g, b.base) == (
        (0.5, 0.75),
        (7.0, 7.0),
        5.0,
        0.0,
        "pivot",
    )
    assert (c.lengths, c.masses, c.g, c.n_inputs) == ((0.4, 0.4, 0.3), (6.4, 13.6, 12.0), 9.81, 2)
    assert (d.lengths, d.base_mass, d.masses, d.base) == ((1.0, 1.0), 1.0, (2.0, 1.0), "free")
    assert (b.n_dof, c.n_dof, d.n_dof) == (2, 3, 4)
    np.testing.assert_array_equal(d.point_masses, [1.0, 2.0, 1.0])


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"lengths": (0.5, -0.75), "masses": (7, 7)}, r"lengths\[1\]"),
        ({"lengths": (0.5, math.nan), "masses": (7, 7)}, r"lengths\[1\]"),
        ({"lengths": (0.5, 0.75), "masses": (0.0, 7)}, r"masses\[0\]"),
        ({"lengths": (0.5, 0.75), "masses": (7,)}, "masses"),
        ({"lengths": (0.5,), "masses": (7,)}, "lengths"),
        ({"lengths": "ab", "masses": (7, 7)}, "lengths"),
        ({"lengths": (0.5, 0.75), "masses": (7, 7), "g": -1.0}, "g"),
        ({"lengths": (0.5, 0.75), "masses": (7, 7), "spring": -5.0}, "spring"),
        ({"lengths": (0.5, 0.75), "masses": (7, 7), "base": "wall"}, "base"),
        ({"lengths": (0.5, 0.75), "masses": (7, 7), "base_mass": 1.0}, "base_mass"),
        ({"lengths": (1, 1), "masses": (2, 1), "base": "free"}, "base_mass"),
        (
            {"lengths": (1, 1), "masses": (2, 1), "base": "free", "base_mass": 1, "spring": 5},
            "spring",
        ),
        ({"lengths": (0.5, 0.75), "masses": (7, 7), "torque_limit": 0.0}, "torque_limit"),
    ],
)
def test_bad_parameters_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        ch.ChainParams(**kwargs)


def test_constructors_replace_and_lookup_validate():
    with pytest.raises(ValueError, match="spring"):
        ch.spring_two_link(spring=-1.0)
    with pytest.raises(ValueError, match=r"masses\[2\]"):
        ch.three_link(masses=(6.4, 13.6, -12.0))
    with pytest.raises(ValueError, match="base_mass"):
        ch.flip_two_link(base_mass=0.0)
    with pytest.raises(ValueError, match="unknown"):
        ch.ChainParams.preset("nope")
    with pytest.raises(ValueError, match="unknown"):
        ch.PRESETS["three_link"].replace(m9=1.0)
    assert ch.as_chain_params({"spring": 2.0}, "spring_two_link").spring == 2.0
    assert ch.as_chain_params(None, "three_link") is ch.PRESETS["three_link"]


def test_bad_shapes_are_errors():
    p = ch.PRESETS["three_link"]
    with pytest.raises(ValueError, match="last dimension"):
        ch.mass_matrix(p, np.zeros(4))
    with pytest.raises(ValueError, match="torques"):
        ch.forward_dynamics(p, np.zeros(6), 1.0)


# --- mass matrix ----------------------------------------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_mass_matrix_symmetric_positive_definite_and_cyclic(name):
    p = ch.PRESETS[name]
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, (200, p.n_dof))
    D = ch.mass_matrix(p, q)
    assert D.shape == (200, p.n_dof, p.n_dof)
    np.testing.assert_allclose(D, np.swapaxes(D, -1, -2), atol=1e-14)
    assert np.linalg.eigvalsh(D).min() > 1e-6
    # q0 (and the centre of mass) are cyclic.
    shifted = q.copy()
    shifted[:, 0] += 1.234
    if p.base == "free":
        shifted[:, 2:] += (3.0, -2.0)
    np.testing.assert_allclose(ch.mass_matrix(p, shifted), D, atol=1e-12)


@pytest.mark.parametrize("name", NAMES)
def test_mass_matrix_from_finite_difference_kinematics(name):
    # D = sum m_i J_i^T J_i with J_i differentiated numerically from the positions.
    p = ch.PRESETS[name]
    q = np.random.default_rng(1).uniform(-np.pi, np.pi, p.n_dof)
    h = 1e-6
    J = np.stack(
        [
            (ch.positions(p, q + h * e) - ch.positions(p, q - h * e)) / (2 * h)
            for e in np.eye(p.n_dof)
        ],
        -1,
    )
    D = np.einsum("m,mci,mcj->ij", p.point_masses, J, J)
    np.testing.assert_allclose(ch.mass_matrix(p, q), D, atol=1e-8)


def test_spring_two_link_matches_39():
    p = ch.PRESETS["spring_two_link"]
    (L1, L2), (m1, m2) = p.lengths, p.masses
    a00, a11, a10 = (m1 + m2) * L1**2 + m2 * L2**2, m2 * L1 * L2, m2 * L2**2
    for q1 in np.linspace(-3, 3, 7):
        D = ch.mass_matrix(p, [0.3, q1])
        np.testing.assert_allclose(
            D, [[a00 + 2 * a11 * np.cos(q1), a10 + a11 * np.cos(q1)], [a10 + a11 * np.cos(q1), a10]]
        )


def test_three_link_matches_46_with_the_corrected_d02():
    p = ch.PRESETS["three_link"]
    (L1, L2, L3), (m1, m2, m3) = p.lengths, p.masses
    rng = np.random.default_rng(2)
    for _ in range(10):
        q0, q1, q2 = rng.uniform(-np.pi, np.pi, 3)
        c2, s2 = np.cos(q2), np.sin(q2)
        a00 = (m1 + m2 + m3) * L1**2 + (m2 + m3) * L2**2 + m3 * L3**2 + 2 * m3 * L2 * L3 * c2
        a01 = 2 * (m2 + m3) * L1 * L2 + 2 * m3 * L1 * L3 * c2
        a02 = -2 * m3 * L1 * L3 * s2
        a10 = (m2 + m3) * L2**2 + m3 * L3**2 + 2 * m3 * L2 * L3 * c2
        a11 = (m2 + m3) * L1 * L2 + m3 * L1 * L3 * c2
        a12 = -m3 * L1 * L3 * s2
        # ERRATA item 4: (46) misses the m3 L3^2 term of d02.
        d02 = m3 * L3**2 + m3 * L3 * (L2 * c2 + L1 * np.cos(q1 + q2))
        D = ch.mass_matrix(p, [q0, q1, q2])
        np.testing.assert_allclose(D[0, 0], a00 + a01 * np.cos(q1) + a02 * np.sin(q1))
        np.testing.assert_allclose(D[0, 1], a10 + a11 * np.cos(q1) + a12 * np.sin(q1))
        np.testing.assert_allclose(D[0, 2], d02)
        coeffs = ch.lemma2_coefficients(p, [q0, q1, q2])
        np.testing.assert_allclose(
            [coeffs[k] for k in ("a00", "a01", "a02", "a10", "a11", "a12")],
            [a00, a01, a02, a10, a11, a12],
            atol=1e-12,
        )


def test_flip_two_link_matches_53_and_decouples_the_centre_of_mass():
    p = ch.PRESETS["flip_two_link"]
    (L1, L2), (m1, m2), m0 = p.lengths, p.masses, p.base_mass
    M = m0 + m1 + m2
    a00 = (m0 * (m1 + m2) * L1**2 + m2 * (m0 + m1) * L2**2) / M
    a11 = m0 * m2 * L1 * L2 / M
    a10 = m2 * (m0 + m1) * L2**2 / M
    for q1 in np.linspace(-3, 3, 7):
        D = ch.mass_matrix(p, [0.7, q1, 1.0, 2.0])
        np.testing.assert_allclose(D[0, 0], a00 + 2 * a11 * np.cos(q1))
        np.testing.assert_allclose(D[0, 1], a10 + a11 * np.cos(q1))
        np.testing.assert_allclose(D[2:, 2:], M * np.eye(2))
        np.testing.assert_allclose(D[:2, 2:], 0.0, atol=1e-14)


def test_free_chain_kinematics():
    p = ch.PRESETS["flip_two_link"]
    q = np.array([3 * np.pi / 4, -np.pi / 4, 0.3, -0.2])
    r = ch.positions(p, q)
    np.testing.assert_allclose(ch.center_of_mass(p, q), q[2:], atol=1e-14)
    # q0 is the angle of the bar m0-m1, q1 the relative angle of bar m1-m2.
    np.testing.assert_allclose(r[1] - r[0], [np.cos(q[0]), np.sin(q[0])], atol=1e-14)
    np.testing.assert_allclose(r[2] - r[1], [np.cos(q[0] + q[1]), np.sin(q[0] + q[1])], atol=1e-14)


# --- bias and gravity -------------------------------------------------------------


def christoffel_bias(p, x, h=1e-5):
    """sum_{ij} Gamma_{kij} dq_i dq_j from central differences of D."""
    N = p.n_dof
    q, dq = x[:N], x[N:]
    dD = np.stack(
        [
            (ch.mass_matrix(p, q + h * e) - ch.mass_matrix(p, q - h * e)) / (2 * h)
            for e in np.eye(N)
        ],
        -1,
    )  # dD[k, i, j] = d D_ki / d q_j
    gamma = 0.5 * (dD + np.swapaxes(dD, 1, 2) - np.transpose(dD, (2, 0, 1)))
    return np.einsum("kij,i,j->k", gamma, dq, dq)


@pytest.mark.parametrize("name", NAMES)
def test_bias_equals_christoffel_form(name):
    p = ch.PRESETS[name]
    xs = random_states(p, np.random.default_rng(3), speed=3.0)
    ours = ch.bias_vector(p, xs)
    ref = np.stack([christoffel_bias(p, x) for x in xs])
    assert np.abs(ref).max() > 1.0
    np.testing.assert_allclose(ours, ref, atol=1e-7)


@pytest.mark.parametrize("name", NAMES)
def test_gravity_is_the_gradient_of_the_potential(name):
    p = ch.PRESETS[name]
    h = 1e-6
    for q in np.random.default_rng(4).uniform(-np.pi, np.pi, (10, p.n_dof)):
        grad = [
            (ch.potential_energy(p, q + h * e) - ch.potential_energy(p, q - h * e)) / (2 * h)
            for e in np.eye(p.n_dof)
        ]
        np.testing.assert_allclose(ch.gravity_vector(p, q), grad, atol=1e-6)


def test_spring_potential_and_free_fall():
    b = ch.PRESETS["spring_two_link"]
    np.testing.assert_allclose(ch.gravity_vector(b, [0.4, 1.0]), [5.0 * 0.4, 0.0], atol=1e-15)
    np.testing.assert_allclose(ch.potential_energy(b, [0.4, 1.0]), 0.5 * 5.0 * 0.16)
    d = ch.PRESETS["flip_two_link"]
    acc = ch.forward_dynamics(d, np.array([0.3, 0.5, 1.0, 2.0, 1.0, -2.0, 0.5, 0.7]), 3.0)
    np.testing.assert_allclose(acc[2:], [0.0, -9.81], atol=1e-12)


# --- forward dynamics, energy and momentum -------------------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_forward_dynamics_solves_the_equations_of_motion(name):
    p = ch.PRESETS[name]
    rng = np.random.default_rng(5)
    xs = random_states(p, rng)
    u = rng.normal(0, 10, (len(xs), p.n_inputs))
    acc = ch.forward_dynamics(p, xs, u)
    N = p.n_dof
    lhs = (
        np.einsum("...ij,...j->...i", ch.mass_matrix(p, xs), acc)
        + ch.bias_vector(p, xs)
        + ch.gravity_vector(p, xs)
    )
    np.testing.assert_allclose(lhs, u @ ch.input_matrix(p).T, atol=1e-9)
    assert ch.dynamics(p, xs, u).shape == (len(xs), 2 * N)
    # Batch and single evaluations agree.
    np.testing.assert_allclose(ch.forward_dynamics(p, xs[3], u[3]), acc[3], atol=1e-12)


INITIAL = {
    "spring_two_link": [np.pi / 4, np.pi / 4, 0.5, -1.0],
    "three_link": [1.1, 1.42, -1.80, 0.3, -0.5, 1.0],
    "flip_two_link": [3 * np.pi / 4, -np.pi / 4, 0.0, 1.0, -5.0, 0.0, 2.0, 4.0],
}


@pytest.mark.parametrize("name", NAMES)
def test_energy_is_conserved_without_torque(name):
    p = ch.PRESETS[name]
    x0 = np.array(INITIAL[name])
    sol = simulate(p, x0, 3.0)
    E = ch.total_energy(p, sol.y.T)
    scale = np.abs(ch.kinetic_energy(p, sol.y.T)).max()
    assert scale > 1.0
    assert np.abs(E - E[0]).max() < 1e-9 * scale, np.abs(E - E[0]).max()
    # Kinetic energy as 0.5 dq^T D dq agrees with the particles' 0.5 sum m v^2.
    x = sol.y[:, -1]
    N = p.n_dof
    np.testing.assert_allclose(
        ch.kinetic_energy(p, x), 0.5 * x[N:] @ ch.mass_matrix(p, x) @ x[N:], rtol=1e-12
    )


@pytest.mark.parametrize("name", NAMES)
def test_constant_torque_does_the_work(name):
    # E(T) - E(0) = u . (q_act(T) - q_act(0)) for constant torques.
    p = ch.PRESETS[name]
    u = np.linspace(1.0, 2.0, p.n_inputs)
    x0 = np.array(INITIAL[name])
    sol = simulate(p, x0, 1.0, u=lambda t: u)
    x1 = sol.y[:, -1]
    work = u @ (x1[1 : p.n_links] - x0[1 : p.n_links])
    assert abs(work) > 0.1
    E0, E1 = ch.total_energy(p, x0), ch.total_energy(p, x1)
    assert abs(E1 - E0 - work) < 1e-8 * max(1.0, abs(work))


def angular_momentum(p, x, about):
    r = ch.positions(p, x) - about
    v = ch.velocities(p, x)
    return np.sum(p.point_masses * (r[..., 0] * v[..., 1] - r[..., 1] * v[..., 0]), -1)


def test_flight_conserves_angular_momentum_and_is_ballistic():
    p = ch.PRESETS["flip_two_link"]
    x0 = np.array(INITIAL["flip_two_link"])
    t = np.linspace(0.0, 0.7, 50)
    sol = simulate(p, x0, 0.7, u=lambda t: 3.0 * np.sin(7.0 * t), t_eval=t)
    xs = sol.y.T
    com = ch.center_of_mass(p, xs)
    np.testing.assert_allclose(com, xs[:, 2:4], atol=1e-12)
    sigma = ch.momentum(p, xs)
    L = angular_momentum(p, xs, com[:, None, :])
    np.testing.assert_allclose(sigma, L, atol=1e-12)
    assert np.abs(L - L[0]).max() < 1e-9
    # The shape really moved under the torque.
    assert np.ptp(xs[:, 1]) > 0.1
    xc0, yc0, vx0, vy0 = x0[2], x0[3], x0[6], x0[7]
    np.testing.assert_allclose(xs[:, 2], xc0 + vx0 * t, atol=1e-9)
    np.testing.assert_allclose(xs[:, 3], yc0 + vy0 * t - 0.5 * 9.81 * t**2, atol=1e-9)


@pytest.mark.parametrize("name", ["spring_two_link", "three_link"])
def test_momentum_is_angular_momentum_about_the_pivot_and_obeys_10(name):
    p = ch.PRESETS[name]
    x0 = np.array(INITIAL[name])
    sol = simulate(p, x0, 2.0, u=lambda t: np.full(p.n_inputs, np.cos(3 * t)), dense_output=True)
    h = 1e-4
    for t in (0.5, 1.0, 1.5):
        x = sol.sol(t)
        np.testing.assert_allclose(ch.momentum(p, x), angular_momentum(p, x, 0.0), atol=1e-12)
        dsigma = (ch.momentum(p, sol.sol(t + h)) - ch.momentum(p, sol.sol(t - h))) / (2 * h)
        np.testing.assert_allclose(dsigma, -ch.gravity_vector(p, x)[0], atol=1e-5)


# --- the paper's quantities -----------------------------------------------------


def test_spring_two_link_p1e_and_d00():
    p = ch.PRESETS["spring_two_link"]
    qe = ch.SPRING_TWO_LINK_EQUILIBRIUM
    p1e = ch.p1(p, qe)
    assert round(float(p1e), 4) == -0.4068, p1e
    # (41) as printed, written out independently.
    (L1, L2), (m1, m2) = p.lengths, p.masses
    a00, a11, a10 = (m1 + m2) * L1**2 + m2 * L2**2, m2 * L1 * L2, m2 * L2**2
    a01 = 2 * a11
    r = np.sqrt(a00**2 - a01**2)
    q0, q1 = qe
    p41 = (
        q0
        + a11 / a01 * q1
        + 2 * (a10 / r - a00 * a11 / (a01 * r)) * np.arctan((a00 - a01) / r * np.tan(q1 / 2))
    )
    np.testing.assert_allclose(p1e, p41, atol=1e-13)
    np.testing.assert_allclose(ch.p1_closed_form(p, qe), p41, atol=1e-13)
    # ERRATA item 2: d00(q^e) is 11.15 with this model, not "about 5".
    assert round(float(ch.d00(p, qe)), 2) == 11.15


def test_three_link_equilibrium_and_d00():
    p = ch.PRESETS["three_link"]
    qe, ue = ch.three_link_equilibrium(p)
    np.testing.assert_array_equal(np.round(qe, 4), [1.0472, 1.4522, -1.4522])
    # An equilibrium: no gravity torque on the unactuated joint (centre of mass
    # above the pivot), and the holding torques keep it at rest.
    assert abs(ch.gravity_vector(p, qe)[0]) < 1e-12
    assert abs(ch.center_of_mass(p, qe)[0]) < 1e-14
    assert ch.center_of_mass(p, qe)[1] > 0
    np.testing.assert_allclose(
        ch.forward_dynamics(p, np.concatenate([qe, np.zeros(3)]), ue), 0.0, atol=1e-12
    )
    assert round(float(ch.d00(p, qe)), 2) == 14.49
    with pytest.raises(ValueError, match="three-link"):
        ch.three_link_equilibrium(ch.PRESETS["spring_two_link"])


@pytest.mark.parametrize("name", NAMES)
def test_p1_quadrature_against_scipy_and_closed_form(name):
    p = ch.PRESETS[name]
    rng = np.random.default_rng(6)
    qs = rng.uniform(-3.0, 3.0, (12, p.n_dof))
    stars = rng.uniform(-3.0, 3.0, (12, 2))
    ours = ch.p1(p, qs, stars)
    closed = ch.p1_closed_form(p, qs, stars)
    for q, s, val, cf in zip(qs, stars, ours, closed, strict=True):

        def ratio(tau, q=q):
            qq = q.copy()
            qq[1] = tau
            D = ch.mass_matrix(p, qq)
            return D[0, 1] / D[0, 0]

        ref = q[0] - s[0] + quad(ratio, s[1], q[1], epsabs=1e-13, epsrel=1e-13)[0]
        assert abs(val - ref) < 1e-11
        assert abs(cf - ref) < 1e-11
    # Vanishes at q*, and default q* = 0.
    np.testing.assert_allclose(ch.p1(p, qs, qs[:, :2]), 0.0, atol=1e-15)
    z = qs.copy()
    z[:, :2] = 0.0
    np.testing.assert_allclose(ch.p1(p, z), 0.0, atol=1e-15)


@pytest.mark.parametrize("name", ["spring_two_link", "flip_two_link", "three_link"])
def test_p1_rate_is_13(name):
    # dp1/dt = sigma / d00 + sum_{k>=2} beta_k dq_k (13); for N = 2, sigma / d00.
    p = ch.PRESETS[name]
    x0 = np.array(INITIAL[name])
    sol = simulate(
        p, x0, 1.0, u=lambda t: np.full(p.n_inputs, 2.0 * np.sin(5 * t)), dense_output=True
    )
    h, eps = 1e-5, 1e-6
    for t in (0.3, 0.6, 0.9):
        x = sol.sol(t)
        N = p.n_dof
        rate = (ch.p1(p, sol.sol(t + h)) - ch.p1(p, sol.sol(t - h))) / (2 * h)
        expected = ch.momentum(p, x) / ch.d00(p, x)
        for k in range(2, p.n_links):
            e = np.zeros(N)
            e[k] = eps
            dint = (ch.p1(p, x[:N] + e) - ch.p1(p, x[:N] - e)) / (2 * eps)  # beta_k + d0k/d00
            D = ch.mass_matrix(p, x)
            expected += (dint - D[0, k] / D[0, 0]) * x[N + k]
        assert abs(rate - expected) < 1e-6 * max(1.0, abs(expected)), (rate, expected)


# --- against pymunk ----------------------------------------------------------------

DT = 1e-6


def pymunk_accelerations(p, x, u, rel_inertia=1e-8):
    """(ddq0, ddq1, ddq2) of the pivoted chain from pymunk: one point-mass body per link.

    Body i sits at mass i, oriented along link i, with a tiny inertia, and is
    pinned at its local (-L_i, 0) to body i-1 (or the world). Torque u_j acts
    on body j+1 and its reaction on body j.
    """
    n = p.n_links
    pos, vel = ch.positions(p, x), ch.velocities(p, x)
    phi, w = np.cumsum(x[:n]), np.cumsum(x[n:])
    space = pymunk.Space()
    space.gravity = (0.0, -p.g)
    space.iterations = 500
    bodies, joints, prev = [], [], space.static_body
    for i in range(n):
        b = pymunk.Body(p.masses[i], rel_inertia * p.masses[i] * p.lengths[i] ** 2)
        b.position = tuple(pos[i])
        b.angle = phi[i]
        b.velocity = tuple(vel[i])
        b.angular_velocity = w[i]
        joints.append(pymunk.PivotJoint(prev, b, (0.0, 0.0), (-p.lengths[i], 0.0)))
        bodies.append(b)
        prev = b
    space.add(*bodies, *joints)
    for j in range(1, n):
        bodies[j].torque += u[j - 1]
        bodies[j - 1].torque -= u[j - 1]
    space.step(DT)
    aw = (np.array([b.angular_velocity for b in bodies]) - w) / DT
    return np.diff(np.concatenate([[0.0], aw]))


def test_three_link_accelerations_match_pymunk():
    p = ch.PRESETS["three_link"]
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(30):
        x = np.concatenate([rng.uniform(-np.pi, np.pi, 3), rng.normal(0.0, 2.0, 3)])
        u = rng.uniform(-50.0, 50.0, 2)
        ours = ch.forward_dynamics(p, x, u)
        ref = pymunk_accelerations(p, x, u)
        worst = max(worst, np.linalg.norm(ours - ref) / np.linalg.norm(ref))
    assert worst < 1e-3, worst


# --- Lemma 2 and the inverse (60)-(62) ----------------------------------------------


def test_lemma2_integral_with_the_corrected_37():
    # Arbitrary coefficients (the point-mass chains all have a01 = 2 a11 and
    # a02 = 2 a12, where the misprinted term of (37) vanishes).
    rng = np.random.default_rng(8)
    worst_printed = 0.0
    for _ in range(20):
        a01, a02, a10, a11, a12 = rng.normal(0.0, 1.0, 5)
        a = {"a00": np.hypot(a01, a02) + rng.uniform(0.1, 2.0), "a01": a01, "a02": a02}
        a.update(a10=a10, a11=a11, a12=a12)
        q1, q1s = rng.uniform(-3.0, 3.0, 2)

        def f(t, a=a):
            return (a["a10"] + a["a11"] * np.cos(t) + a["a12"] * np.sin(t)) / (
                a["a00"] + a["a01"] * np.cos(t) + a["a02"] * np.sin(t)
            )

        ref = quad(f, q1s, q1, epsabs=1e-13, epsrel=1e-13)[0]
        assert abs(ch.lemma2_integral(a, q1, q1s) - ref) < 1e-10
        # As printed, the ln(1 + x^2) coefficient is -a02 a11 / c2 instead.
        c2 = a01**2 + a02**2
        fix = -(a02 * a11 - a01 * a12) / c2 + a02 * a11 / c2
        x, xs = np.tan(q1 / 2), np.tan(q1s / 2)
        printed = ch.lemma2_integral(a, q1, q1s) - fix * (np.log(1 + x**2) - np.log(1 + xs**2))
        worst_printed = max(worst_printed, abs(printed - ref))
    assert worst_printed > 1e-2


@pytest.mark.parametrize("name", ["spring_two_link", "three_link", "flip_two_link"])
def test_point_mass_chains_have_a01_twice_a11(name):
    p = ch.PRESETS[name]
    a = ch.lemma2_coefficients(p, np.random.default_rng(9).uniform(-3, 3, (5, p.n_dof)))
    np.testing.assert_allclose(a["a01"], 2 * a["a11"], atol=1e-12)
    np.testing.assert_allclose(a["a02"], 2 * a["a12"], atol=1e-12)


@pytest.mark.parametrize("name", ["spring_two_link", "flip_two_link"])
def test_p1_inverse_round_trip_60_62(name):
    p = ch.PRESETS[name]
    rng = np.random.default_rng(10)
    for _ in range(10):
        q = rng.uniform(-3.0, 3.0, p.n_dof)
        dq = rng.normal(0.0, 2.0, p.n_dof)
        x = np.concatenate([q, dq])
        star = rng.uniform(-1.0, 1.0, 2)
        dp1, ddp1 = ch.p1_derivatives(p, x)
        sigma = ch.momentum(p, x)
        q0, q1, dq1 = ch.p1_inverse(p, ch.p1(p, q, star), dp1, ddp1, sigma, np.sign(q[1]), star)
        np.testing.assert_allclose([q0, q1, dq1], [q[0], q[1], dq[1]], rtol=1e-9, atol=1e-9)
    with pytest.raises(ValueError, match="60"):
        ch.p1_inverse(p, 0.0, 100.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="two-link"):
        ch.p1_inverse(ch.PRESETS["three_link"], 0.0, 1.0, 0.0, 1.0)


def test_p1_derivatives_along_a_flight():
    p = ch.PRESETS["flip_two_link"]
    x0 = np.array(INITIAL["flip_two_link"])
    sol = simulate(p, x0, 0.5, u=lambda t: 2.0 * np.cos(4 * t), dense_output=True)
    h = 1e-5
    for t in (0.1, 0.25, 0.4):
        dp1, ddp1 = ch.p1_derivatives(p, sol.sol(t))
        fd1 = (ch.p1(p, sol.sol(t + h)) - ch.p1(p, sol.sol(t - h))) / (2 * h)
        fd2 = (
            ch.p1_derivatives(p, sol.sol(t + h))[0] - ch.p1_derivatives(p, sol.sol(t - h))[0]
        ) / (2 * h)
        assert abs(dp1 - fd1) < 1e-7 and abs(ddp1 - fd2) < 1e-6
        assert abs(ddp1) > 1e-2


@pytest.mark.parametrize("q1_liftoff, T_paper", [(-np.pi / 4, 0.5173), (np.pi / 4, 0.7062)])
def test_flight_times_of_d5_d6_from_the_kinematics(q1_liftoff, T_paper):
    # ERRATA conventions: m0 on the ground and at rest at lift-off (rigid rotation
    # about m0 with dq0 = -5, dq1 = 0); touchdown is m2 on the ground at
    # q = (-0.5, -pi/4); T is the later root of the ballistic equation.
    p = ch.PRESETS["flip_two_link"]
    q = np.array([3 * np.pi / 4, q1_liftoff, 0.0, 0.0])
    q[2:] = -ch.positions(p, q)[0]  # puts m0 at the origin
    x = np.concatenate([q, [-5.0, 0.0, 0.0, 0.0]])
    J = ch.jacobians(p, q)[0]  # m0 at rest fixes the centre-of-mass velocity
    x[6:] = -J[:, :2] @ x[4:6]
    np.testing.assert_allclose(ch.velocities(p, x)[0], 0.0, atol=1e-14)
    assert abs(ch.positions(p, x)[0, 1]) < 1e-14
    height = -ch.positions(p, [-0.5, -np.pi / 4, 0.0, 0.0])[2, 1]  # y_c - y_2 at touchdown
    a, b, c = -0.5 * p.g, x[7], q[3] - height
    T = (-b - np.sqrt(b * b - 4 * a * c)) / (2 * a)
    assert round(float(T), 4) == T_paper, T
