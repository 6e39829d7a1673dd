"""Every agent shipped in baselines/models/ loads (under 5 MB, with its metadata) and
runs an episode of its env, in the env configuration it was trained for."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from pendubot_gym.compare import agent_env, load_agent  # noqa: E402
from pendubot_gym.evaluation import run_episode  # noqa: E402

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
    env = agent_env(meta.get("env_id", path.parent.name), meta)
    ep = run_episode(model, env, seed=0)
    assert ep["length"] > 0 and ep["states"].shape[0] == ep["length"]
