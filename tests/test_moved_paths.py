"""A shipped agent whose metadata names a wrapper by an import path of an earlier
release keeps loading: the path resolves to the class where it lives now."""

import json
from pathlib import Path

from pendubot_gym.realaigym.torque_rate import TorqueRate
from pendubot_gym.wrappers.agent_env import MOVED, resolve_wrapper

MODELS = Path(__file__).resolve().parents[1] / "baselines" / "models"


def test_every_moved_path_resolves_to_the_class_it_names():
    for old, new in MOVED.items():
        cls, _ = resolve_wrapper(old)
        assert f"{cls.__module__}:{cls.__name__}" == new


def test_the_shipped_realaigym_metadata_names_the_old_path_and_loads():
    meta = json.loads((MODELS / "realaigym" / "scratch.json").read_text())
    ((path, kwargs),) = meta["env_wrapper"].items()
    assert path == "pendubot_gym.wrappers.torque_rate:TorqueRate"  # as shipped
    cls, got = resolve_wrapper(meta["env_wrapper"])
    assert cls is TorqueRate and got == kwargs
