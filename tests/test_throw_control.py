"""The zero-dynamics analysis against simulations of the whole closed loop and of the env."""

import math

import gymnasium as gym
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import pendubot_gym  # noqa: F401
from pendubot_gym import reference_policy
from pendubot_gym.analysis import throw as zdm
from pendubot_gym.control.throw import output_zeroing_torque
from pendubot_gym.models import pendubot as pb

TD = -math.pi / 2
P = pb.PendubotParams.preset("shoji")


@pytest.mark.parametrize("z0,dz0,t_end", [(-0.40, 0.0, 3.0), (-0.59, 0.0, 0.35), (1.0, -2.0, 2.0)])
def test_first_integral_is_conserved_along_the_full_closed_loop(z0, dz0, t_end):
    # The 4-state arm under (19) + (28), started on the manifold (y = 0, dy = 0),
    # integrated finely: the first integral (43) of theta1 stays constant.
    sol = solve_ivp(
        lambda t, x: pb.dynamics(P, x, output_zeroing_torque(P, x, TD)),
        (0, t_end),
        [z0, TD, dz0, 0.0],
        rtol=1e-12,
        atol=1e-12,
        max_step=1e-3,
    )
    I = zdm.first_integral(P, TD, sol.y[0], sol.y[2])
    scale = np.abs(I).max()
    assert np.abs(I - I[0]).max() < 1e-7 * scale
    assert np.abs(sol.y[1] - TD).max() < 1e-8  # it did stay on the manifold


def test_classify_agrees_with_the_env_for_random_starts_on_the_manifold():
    zd = zdm.zero_dynamics(P, TD)
    z_r = zd.representative_point(0)
    rng = np.random.default_rng(0)
    checked = {"explosive": 0, "periodic": 0}
    n = 0
    while n < 60:
        z0, dz0 = rng.uniform(-3.0, 3.0), rng.uniform(-8.0, 8.0)
        if not -math.pi < z0 < math.pi:
            continue
        c = zd.classify(z0, dz0)
        margin = abs(c.first_integral - c.separatrix_level) / max(abs(c.separatrix_level), 1e-9)
        near = (
            c.kind == "periodic"
            and min(abs(c.turning_points[0] - z_r), abs(c.turning_points[1] - math.pi)) < 0.05
        )
        if margin < 0.02 or near or (c.explosive and not c.escape_time < 2.0):
            continue  # too close to the separatrix for a 1 ms zero-order hold to tell
        n += 1
        # No torque limit in the way, and the agent never lets go: explosive starts must
        # escape (diverged), periodic ones stay bounded for the whole 3 s episode.
        env = gym.make("PendubotThrow-v0", release="agent", torque_limit=1e5)
        obs, info = env.reset(options={"state": [z0, TD, dz0, 0.0]})
        pol, state, done, vmax = reference_policy(env), None, False, 0.0
        while not done:
            action, state = pol.predict(obs, state=state, episode_start=np.array([state is None]))
            action = action.copy()
            action[1] = -1.0
            obs, _, term, trunc, info = env.step(action)
            vmax = max(vmax, abs(info["state"][2]))
            done = term or trunc
        if c.explosive:
            assert info["diverged"], (z0, dz0)
            # The env stops at 100 rad/s, about 0.01 s before the speed becomes infinite;
            # the hold and the slow passage by the saddle shift the rest a little.
            if c.escape_time < 1.0:  # slow passages by a saddle amplify the hold's error
                assert info["time"] == pytest.approx(c.escape_time, rel=0.1, abs=0.02)
        else:
            assert not info["diverged"] and trunc, (z0, dz0)
            assert vmax < c.escape_speed_bound + 1.0
        checked[c.kind] += 1
    assert checked["explosive"] >= 10 and checked["periodic"] >= 10
