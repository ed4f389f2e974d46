"""Loading a module checkpoint without free unpickling: same module as RLlib's loader, hostile files refused."""

from __future__ import annotations

import pickle
from pathlib import Path

import pytest
import torch

from rllib_encircle.envs.common import action_space, observation_space
from rllib_encircle.models.encircle_module import EncircleRLModule
from rllib_encircle.policies.learned import load_policy
from rllib_encircle.policies.safe_load import CTOR_FILE, STATE_FILE, CheckpointRefused, load_module
from rllib_encircle.sim.config import EnvConfig


@pytest.fixture
def saved(tmp_path: Path) -> tuple[EncircleRLModule, Path]:
    torch.manual_seed(3)
    env = EnvConfig(max_robots=6, max_obstacles=3)
    module = EncircleRLModule(
        observation_space=observation_space(env), action_space=action_space(env), model_config={"head_hidden": 64}
    )
    folder = tmp_path / "module"
    module.save_to_path(str(folder))
    return module, folder


def test_loads_the_same_module_as_rllib(saved: tuple[EncircleRLModule, Path]) -> None:
    from ray.rllib.core.rl_module.rl_module import RLModule

    module, folder = saved
    ours, theirs = load_module(folder), RLModule.from_checkpoint(str(folder))
    assert type(ours) is EncircleRLModule and ours.model_config == theirs.model_config == module.model_config
    assert ours.observation_space == module.observation_space
    for key, value in module.state_dict().items():
        assert torch.equal(ours.state_dict()[key], value) and torch.equal(theirs.state_dict()[key], value), key
    obs = {k: torch.rand(5, *s.shape) for k, s in module.observation_space.items()}
    obs["robot_mask"] = torch.ones(5, 6)
    with torch.no_grad():
        a = ours.forward_inference({"obs": obs})["action_dist_inputs"]
        b = module.forward_inference({"obs": obs})["action_dist_inputs"]
    assert torch.equal(a, b)
    assert load_policy(folder).module.encircle_config.head_hidden == 64


class _Payload:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        import os

        return (os.system, (f"touch {self.marker}",))


@pytest.mark.parametrize("target", [CTOR_FILE, STATE_FILE])
def test_a_hostile_pickle_is_refused_before_it_runs(saved, tmp_path: Path, target: str) -> None:
    _, folder = saved
    marker = tmp_path / "pwned"
    (folder / target).write_bytes(pickle.dumps(_Payload(marker)))
    with pytest.raises(CheckpointRefused, match=r"refers to (posix|os)\.system"):
        load_module(folder)
    with pytest.raises(ValueError, match="system"):
        load_policy(folder)
    assert not marker.exists(), "the payload must never run"


def test_weights_of_another_architecture_fail_loudly(saved) -> None:
    _, folder = saved
    state = pickle.loads((folder / STATE_FILE).read_bytes())
    state.pop(next(iter(state)))
    (folder / STATE_FILE).write_bytes(pickle.dumps(state))
    with pytest.raises(ValueError, match="do not fit EncircleRLModule"):
        load_module(folder)
    (folder / STATE_FILE).write_bytes(b"not a pickle at all")
    with pytest.raises(CheckpointRefused, match="not a readable module checkpoint"):
        load_module(folder)
