"""Every agent shipped in baselines/models/ loads (under 5 MB, with its metadata) and
runs an episode of its env, in the env configuration it was trained for."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from pendubot_gym.agents import load_agent, shipped_agent_env  # noqa: E402
from pendubot_gym.episodes import run_episode  # noqa: E402

MODELS = Path(__file__).resolve().parents[1] / "baselines" / "models"
SHIPPED = sorted(MODELS.glob("*/*.zip"))


@pytest.mark.skipif(not SHIPPED, reason="no agents shipped yet")
@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_shipped_agent_loads_and_runs(path):
    assert path.stat().st_size < 5 * 1024 * 1024
    meta = json.loads(path.with_suffix(".json").read_text())
    for key in ("algo", "residual", "env_kwargs", "condition", "timesteps", "wall_time_min"):
        assert key in meta, key
    model, _ = load_agent(MODELS, path.parent.name, path.stem)
    env = shipped_agent_env(meta.get("env_id", path.parent.name), meta)
    ep = run_episode(model, env, seed=0)
    assert ep["length"] > 0 and ep["states"].shape[0] == ep["length"]


# The shipped agents that meet a target keep meeting it: success on the first
# nominal seeds of the comparison (baselines/RESULTS.md: 50 of 50 and 4 of 4).
TARGETS = [("PendubotSwingUp-v0", "scratch", 5), ("SpringAcrobotBalance-v0", "residual", 1)]


@pytest.mark.parametrize("env_id, name, episodes", TARGETS, ids=lambda v: str(v))
def test_shipped_agent_succeeds_on_nominal(env_id, name, episodes):
    loaded = load_agent(MODELS, env_id, name)
    if loaded is None:
        pytest.skip(f"no {name} agent shipped for {env_id}")
    model, meta = loaded
    env = shipped_agent_env(env_id, meta)
    for seed in range(episodes):
        assert run_episode(model, env, seed=seed)["is_success"], seed
