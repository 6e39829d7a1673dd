"""Agents for the RealAIGym protocol: the action is the torque's rate of change.

The protocol (:mod:`pendubot_gym.realaigym.protocol`) steps the arm at 2 ms and
scores, among others, the *smoothness* of the torque: the standard deviation of
its 2 ms differences, normalised by only 0.1 N m. A learned policy that sets the
torque directly jumps at every decision and loses that criterion whatever else it
does. :class:`TorqueRate` lets the agent command the torque's rate instead:

* one agent decision every ``repeat`` protocol steps (default 5: 10 ms);
* within it, at every 2 ms step, the agent's torque ``r`` moves by
  ``a * max_rate * 2 ms`` (``a`` in [-1, 1], ``max_rate`` in N m/s), clipped to
  the torque limit (``command="torque"``: ``r`` moves towards ``a * limit`` by
  at most ``max_rate * 2 ms``, a slew-rate-limited torque; ``command="ramp"``:
  ``r`` moves in equal 2 ms steps from its value at the decision to ``a * limit``
  at the decision's end, each step at most ``max_rate * 2 ms``, so the torque is
  piecewise linear with a knot per decision); the applied torque
  is ``u = r`` (from scratch) or
  ``u = clip(u_ref + r)`` (``residual=True``: ``u_ref`` the reference
  controller's torque at that 2 ms step, ``reference_policy(env,
  swingup="energy_fast")``, so ``a = 0`` is the reference exactly);
* so the 2 ms torque differences are bounded by ``max_rate * 2 ms`` (plus the
  reference's own for the residual), by construction.

The observation is the env's ``(cos q1, sin q1, cos q2, sin q2, dq1, dq2)`` with
``r / limit`` appended (and ``u_ref / limit`` for the residual). The reward is the
protocol's score, linearised and in seconds (one second earlier swing-up is worth
one unit), plus a dense height term for exploration; per 2 ms step of length dt::

    dt * (h + 1[h > 0.9])
      - K * (pi / 5) * (u^2 dt / 20 + |dq . (0, u)| dt / 60 + |dq|^2 dt / 400)
      - dt * W_RATE * a^2

with ``h`` the tip height over l1 + l2 (in [-1, 1]), ``K`` = 20 / (pi / 5) the
exchange rate of criteria for seconds of swing-up time in the score
``1 - 1/5 sum tanh(pi c_i / n_i)`` near zero (the normalisations 20 s, 60 J,
20 N^2 m^2 s, 400 rad^2/s of the protocol), and ``W_RATE`` a small price on rate.

``catch=True`` hands the arm to the balancing LQR of the
reference (``reference_policy(env, swingup="energy_fast")``: the LQR on the
nominal model at the top, caught and released by Block & Spong's switching
rule, :meth:`~pendubot_gym.control.supervisor.SwitchingController.balance_output`),
so the agent learns the swing-up and the LQR holds the top, the division of the
leaderboard's SAC + LQR entries. At the catch the torque does not jump: the
applied torque is the LQR's plus the difference at the catch, decaying with
``CATCH_TAU`` (50 ms); if the LQR loses the arm, the agent's torque goes on from
the applied one. A residual with ``catch`` follows its reference's own switch:
from the reference's catch on, the applied torque is the reference's LQR plus the
residual at the catch, decaying with ``CATCH_TAU``, so the residual shapes the
swing-up only. With ``catch`` the reward per 2 ms step is::

    -dt (1 + height_price (1 - h) + energy_price |E - E*| / (E* - E_0)
         + basin_price min(1, V(x) / V(hanging))) [not caught]
      - K (pi / 5) (criteria costs as above)
      - step_price * du^2

(``du`` the applied torque's 2 ms step in N m, the reference's own for a
residual and the catch's blend included; ``step_price`` 1 per N^2 m^2 is about
the smoothness criterion's price in these units where the std of the steps is
0.01-0.02 N m): every
second before the catch costs 1 to 1 + 2 height_price + energy_price units (2
with the defaults), and the caught top costs only its
criteria. ``catch_horizon`` (s, for training) goes on with the LQR inside the
step for that long after a catch and ends the episode there with ``catch_bonus``
(the worth of a success, at pi / 100 of score per unit) if the
LQR still holds; if it loses the arm, the agent's episode goes on. Without
``catch_horizon`` (the protocol's scoring) the episode runs its full length.

``info`` carries the protocol's trajectory: ``protocol_states`` (repeat, 4), the
true state after each 2 ms step, and ``protocol_torques`` (repeat,), the torques
applied from the state before it (N m), for scoring with the protocol's criteria
(:func:`pendubot_gym.realaigym.scoring.score_agent`).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pendubot_gym.control.balance import BALANCE_Q, BALANCE_R
from pendubot_gym.control.lqr import lqr_cost_to_go
from pendubot_gym.control.reference import reference_policy
from pendubot_gym.control.supervisor import BasinSwitch
from pendubot_gym.envs.swingup import HANGING_STATE, EnergyGap, require_swingup
from pendubot_gym.metrics import REALAIGYM_HEIGHT_FRACTION, realaigym_step_cost
from pendubot_gym.models import pendubot as pb
from pendubot_gym.realaigym.profile import CATCH_TAU, catch_blend, profile_tvlqr
from pendubot_gym.realaigym.protocol import NORMALIZATION

__all__ = ["CATCH_TAU", "TorqueRate"]

#: Exchange rate (s per unit of summed normalised criterion) of the score near zero.
K_SECONDS = NORMALIZATION["swingup_time"] / (math.pi / 5.0)
#: Price (per second at full rate) of commanding torque rate: about what the
#: smoothness criterion charges at max_rate = 20 N m/s and an rms rate of half of it.
W_RATE = 1.0
#: Residual bases: ``reference_policy(env, swingup="energy_fast")`` or
#: :func:`~pendubot_gym.realaigym.profile.profile_tvlqr`.
BASES = ("energy_fast", "tvlqr")
#: What the action asks: the torque's rate, a torque slewed to, a torque ramped to.
COMMANDS = ("rate", "torque", "ramp")


class TorqueRate(gym.Wrapper):
    """A ``PendubotSwingUp-v0`` env driven by torque rates, rewarded by the protocol's score.

    Args:
        env: a ``PendubotSwingUp-v0`` env (the protocol's: ``realaigym.make_protocol_env``).
        max_rate: the largest torque rate (N m/s, > 0).
        command: ``"rate"`` (the action is the torque's rate, ``a * max_rate``),
            ``"torque"`` (the action is the torque asked, ``a * limit``, which the
            agent's torque follows at up to ``max_rate``: a slew-rate limiter) or
            ``"ramp"`` (the torque asked at the decision's end, reached in
            ``repeat`` equal steps of at most ``max_rate * 2 ms``: a piecewise
            linear torque, knots ``repeat * 2 ms`` apart).
        repeat: protocol steps per agent decision (>= 1).
        residual: add the agent's torque to the reference controller's.
        catch: leave the top to the reference's LQR once its switch catches.
        catch_horizon: with ``catch``, s of LQR after a catch that end a training
            episode (None: never; the protocol's scoring).
        catch_bonus: reward for a catch held for ``catch_horizon`` (>= 0).
        rate_price: price of ``a^2`` per second without ``catch`` (>= 0).
        step_price: price per N^2 m^2 of the applied torque's steps with ``catch``.
        catch_rule: with ``catch``, ``"switch"`` (Block & Spong's windows, the
            reference's own rule) or ``"basin"``
            (:class:`~pendubot_gym.control.supervisor.BasinSwitch`: wherever the LQR
            is predicted to hold on the nominal model; the prediction rolls out
            the LQR alone, without the 50 ms blend from the agent's torque, so a
            catch with a large offset can still lose the arm); a residual's
            reference switches by the same rule.
        height_price: with ``catch``, price per second of the tip's height below the
            top (``1 - h``, h in [-1, 1]) before the catch (>= 0): exploration.
        energy_price: with ``catch``, price per second of the total energy's gap to the
            top's, ``|E - E*| / (E* - E_0)`` (nominal model, ``E_0`` hanging at rest),
            before the catch (>= 0): a cost the frictionless arm, once pumped to
            ``E*``, stops paying without any torque, where a height price also pays
            for a tilted arm held still.
        basin_price: with ``catch``, price per second of the top LQR's cost-to-go
            ``V(x) = e' P e`` (``e`` the wrapped error to the top, ``P`` the continuous
            Riccati solution of the balance's weights on the nominal model), as a
            fraction of the hanging rest's and at most 1, before the catch (>= 0): a
            price that falls only as the arm nears the top slowly, where the LQR's
            basin lies.
        speed_limit: training only, rad/s: a joint faster than this before a catch
            ends the episode with ``speed_penalty`` (None: never). Without it a
            random walk of the torque spins the frictionless arm up without bound,
            and those costs teach the critic to keep still.
        residual_scale: with ``residual``, the bound on the agent's torque as a
            fraction of the limit, in (0, 1] (``command="torque"`` or ``"ramp"``:
            the torque asked is ``a * residual_scale * limit``).
        residual_base: with ``residual``, the reference added to: ``"energy_fast"``
            (``reference_policy(env, swingup="energy_fast")``, its catch by
            ``catch_rule``) or ``"tvlqr"``
            (:func:`~pendubot_gym.realaigym.profile.profile_tvlqr`, the
            optimised profile tracked by TVLQR on the protocol's arm, which
            "catches" where its trajectory hands over to the LQR;
            ``catch_rule="switch"``).

    Class attribute ``residual_capable``: ``python -m train --residual`` builds this
    wrapper with ``residual=True`` instead of wrapping it in ResidualAction.
    """

    residual_capable = True

    def __init__(
        self,
        env: gym.Env,
        max_rate: float = 30.0,
        repeat: int = 5,
        residual: bool = False,
        catch: bool = False,
        catch_horizon: float | None = None,
        catch_bonus: float = 20.0,
        rate_price: float = W_RATE,
        step_price: float = 1.0,
        catch_rule: str = "switch",
        height_price: float = 0.5,
        energy_price: float = 0.0,
        basin_price: float = 0.0,
        speed_limit: float | None = None,
        speed_penalty: float = 0.0,
        command: str = "rate",
        residual_scale: float = 1.0,
        residual_base: str = "energy_fast",
    ) -> None:
        super().__init__(env)
        base = require_swingup(env, "TorqueRate")
        if not (isinstance(max_rate, (int, float)) and math.isfinite(max_rate) and max_rate > 0):
            raise ValueError(f"max_rate must be a positive number of N m/s, got {max_rate!r}")
        if isinstance(repeat, bool) or not isinstance(repeat, int) or repeat < 1:
            raise ValueError(f"repeat must be an integer >= 1, got {repeat!r}")
        if catch_horizon is not None and not (catch and catch_horizon > 0):
            raise ValueError(
                "catch_horizon must be a positive number of s with catch=True, "
                f"got {catch_horizon!r}"
            )
        prices = (
            ("catch_bonus", catch_bonus),
            ("rate_price", rate_price),
            ("step_price", step_price),
            ("height_price", height_price),
            ("energy_price", energy_price),
            ("basin_price", basin_price),
            ("speed_penalty", speed_penalty),
        )
        for name, v in prices:
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a number >= 0, got {v!r}")
        if speed_limit is not None and not (
            isinstance(speed_limit, (int, float)) and math.isfinite(speed_limit) and speed_limit > 0
        ):
            raise ValueError(f"speed_limit must be a positive number of rad/s, got {speed_limit!r}")
        self.speed_limit, self.speed_penalty = speed_limit, float(speed_penalty)
        if command not in COMMANDS:
            raise ValueError(f"command must be one of {COMMANDS}, got {command!r}")
        self.command = command
        if not (isinstance(residual_scale, (int, float)) and 0 < residual_scale <= 1):
            raise ValueError(f"residual_scale must be in (0, 1], got {residual_scale!r}")
        if residual_scale != 1.0 and not residual:
            raise ValueError("residual_scale is for residual=True")
        self._bound = float(residual_scale)  # |r| <= bound (normalised)
        if residual_base not in BASES:
            raise ValueError(f"residual_base must be one of {BASES}, got {residual_base!r}")
        if residual_base != "energy_fast" and not residual:
            raise ValueError(f"residual_base={residual_base!r} needs residual=True")
        if residual_base == "tvlqr" and catch_rule != "switch":
            raise ValueError(
                "residual_base='tvlqr' catches on its own trajectory: use catch_rule='switch'"
            )
        self.residual_base = residual_base
        if catch_rule not in ("switch", "basin"):
            raise ValueError(f"catch_rule must be 'switch' or 'basin', got {catch_rule!r}")
        if catch_rule == "basin" and not catch:
            raise ValueError("catch_rule='basin' needs catch=True")
        for name, v in (("energy_price", energy_price), ("basin_price", basin_price)):
            if v and not catch:  # they price the time before a catch, which there is not
                raise ValueError(f"{name} prices the time before a catch: it needs catch=True")
        self.max_rate, self.repeat, self.residual = float(max_rate), repeat, bool(residual)
        self.catch, self.catch_horizon = bool(catch), catch_horizon
        self.catch_bonus, self.rate_price = float(catch_bonus), float(rate_price)
        self.step_price, self.height_price = float(step_price), float(height_price)
        self.energy_price = float(energy_price)
        self._energy_gap = EnergyGap(base.nominal_params, base.target_state)
        self.basin_price = float(basin_price)
        if self.basin_price:
            x_top = np.asarray(base.target_state, np.float64)
            A, B = pb.linearize(base.nominal_params, *pb.equilibrium(base.nominal_params, x_top[0]))
            self._top, self._P = x_top, lqr_cost_to_go(A, B, BALANCE_Q, BALANCE_R)
            self._V_hanging = self._cost_to_go(np.array(HANGING_STATE, np.float64))
        self.limit = base.torque_limit
        self._step_rate = self.max_rate * base.dt / self.limit  # normalised, per 2 ms step
        # The reference: the residual's base, and with catch its switch and LQR.
        ref = None
        if self.residual or self.catch:
            if residual_base == "tvlqr":
                ref = profile_tvlqr(env)
            else:
                ref = reference_policy(env, swingup="energy_fast")
            if catch_rule == "basin":
                ref = BasinSwitch(ref.swingup, ref.balance, substeps=base.substeps)
        self.catch_rule = catch_rule
        self.reference = ref if self.residual else None
        self._switch = ref if self.catch else None
        self._memory = np.zeros(3)  # the switch's: time, mode, catch time
        self._offset = 0.0  # agent's torque minus the LQR's at the catch (normalised)
        self._u_prev = 0.0  # the last applied torque (normalised)
        n = 8 if self.residual else 7
        low = np.concatenate([env.observation_space.low, -np.ones(n - 6)]).astype(np.float32)
        high = np.concatenate([env.observation_space.high, np.ones(n - 6)]).astype(np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self._r = 0.0
        self._obs = None
        self._ref_state = None
        self._u_ref = 0.0

    def _cost_to_go(self, x: np.ndarray) -> float:
        """The top LQR's ``e' P e``, ``e`` the state's wrapped error to the top."""
        e = pb.state_error(x, self._top)
        return float(e @ self._P @ e)

    def _reference(self, obs, start: bool) -> float:
        a, self._ref_state = self.reference.predict(
            obs, state=None if start else self._ref_state, episode_start=np.array([start])
        )
        return float(np.asarray(a, dtype=np.float64).reshape(-1)[0])

    def _observe(self) -> np.ndarray:
        extra = [self._r, self._u_ref] if self.residual else [self._r]
        return np.concatenate([self._obs, np.asarray(extra, dtype=np.float32)])

    def reset(self, *, seed=None, options=None):
        self._obs, info = self.env.reset(seed=seed, options=options)
        self._r = self._u_prev = 0.0
        self._memory[:] = 0.0
        if self.residual:
            self._u_ref = self._reference(self._obs, start=True)
        return self._observe(), info

    def _caught(self) -> tuple[float, float] | None:
        """``(u, r)`` after a catch, normalised: the applied torque and the agent's
        part of it, with the difference at the catch decaying; None before a catch.

        From scratch the switch of the LQR decides, and ``u`` is the LQR's torque
        plus the agent's torque minus it at the catch (``r = u``). A residual
        follows its reference's own switch: ``u`` is the reference's LQR plus the
        residual at the catch, decaying (``r`` that decaying residual).
        """
        m = self._memory
        was = m[1] == 1.0
        if self.residual:
            on = self._switch.balancing(self._ref_state[0])
            m[1] = float(on)
            base = self._u_ref if on else None
        else:
            base = self._switch.balance_output(self._switch.state_from_obs(self._obs), m)
            base = None if base is None else base / self.limit
        if base is None:
            return None
        if not was:
            self._offset, m[2] = self._r - (0.0 if self.residual else base), m[0]
        decay = catch_blend(self._offset, m[0] - m[2])
        u = min(max(base + decay, -1.0), 1.0)
        return u, (decay if self.residual else u)

    def step(self, action):
        a = np.asarray(action, dtype=np.float64)
        if a.size != 1:
            raise ValueError(f"action must be one number (shape (1,)), got {action!r}")
        if not np.isfinite(a).all():
            raise ValueError(f"action must be finite, got {action!r}")
        a = min(max(float(a.reshape(-1)[0]), -1.0), 1.0)
        base = self.env.unwrapped
        p, dt = base.params, base.dt
        length = p.l1 + p.l2
        states, torques, reward = [], [], 0.0
        x_prev = base.state
        terminated = truncated = False
        # With catch_horizon, a catch at the last 2 ms step rolls on with the LQR.
        n_steps, k, rolling, caught = self.repeat, 0, False, False
        b = self._bound
        # "torque" slews towards the asked torque at max_rate; "ramp" is the same slew
        # at the rate that reaches it in `repeat` equal steps (at most max_rate).
        slew = self._step_rate
        if self.command == "ramp":
            slew = min(abs(a * b - self._r) / self.repeat, slew)
        while True:
            if k > 0 and self.residual:
                self._u_ref = self._reference(self._obs, start=False)
            u_caught = self._caught() if self.catch else None
            caught = u_caught is not None
            if caught:
                u, self._r = u_caught
            else:
                if self.command != "rate":  # slew towards the asked torque
                    step = min(max(a * b - self._r, -slew), slew)
                    self._r = min(max(self._r + step, -b), b)
                else:
                    self._r = min(max(self._r + a * self._step_rate, -b), b)
                u = min(max(self._u_ref + self._r, -1.0), 1.0) if self.residual else self._r
            self._obs, _, terminated, truncated, info = self.env.step(np.array([u], np.float32))
            self._memory[0] += dt
            x = info["state"]
            tau = info["torque"]
            h = pb.tip_position(p, x[:2])[1] / length
            reward -= K_SECONDS * (math.pi / 5) * realaigym_step_cost(x_prev, x, tau, dt)
            if self.catch:
                if not caught:
                    gap = self.energy_price * self._energy_gap(x) if self.energy_price else 0.0
                    if self.basin_price:
                        gap += self.basin_price * min(1.0, self._cost_to_go(x) / self._V_hanging)
                    reward -= dt * (1.0 + self.height_price * (1.0 - h) + gap)
                du = (u - self._u_prev) * self.limit
                reward -= self.step_price * du * du
            else:
                reward += dt * (h + (1.0 if h > REALAIGYM_HEIGHT_FRACTION else 0.0))
                reward -= dt * self.rate_price * a * a
            states.append(x)
            torques.append(tau)
            x_prev, self._u_prev = x, u
            k += 1
            fast = self.speed_limit is not None and max(abs(x[2]), abs(x[3])) > self.speed_limit
            if fast and not caught:
                reward -= self.speed_penalty  # training only: a whirl the swing-up never needs
                terminated = True
            if terminated or truncated or (rolling and not caught):
                break  # the episode's end, or the LQR lost the arm: the agent takes over
            if k == self.repeat and caught and self.catch_horizon is not None:
                rolling, n_steps = True, self.repeat + round(self.catch_horizon / dt)
            if k >= n_steps:
                break
        if rolling and caught:  # the LQR held the arm for catch_horizon (or to the end)
            reward += self.catch_bonus
            terminated = True
        if self.residual and not (terminated or truncated):
            self._u_ref = self._reference(self._obs, start=False)
        info = dict(info, protocol_states=np.array(states), protocol_torques=np.array(torques))
        info["caught"] = bool(self.catch and self._switch.balancing(self._memory))
        return self._observe(), reward, terminated, truncated, info
