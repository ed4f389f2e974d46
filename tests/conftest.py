"""Shared fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest

from rllib_encircle.offline.module_dir import build_module, write_module_dir
from rllib_encircle.policies.checkpoint_info import trained_env
from rllib_encircle.policies.learned import load_policy
from rllib_encircle.sim import EnvConfig

PRETRAINED = Path(__file__).resolve().parents[1] / "rllib_encircle" / "pretrained"


@pytest.fixture
def config() -> EnvConfig:
    return EnvConfig()


@pytest.fixture(autouse=True, scope="session")
def _algorithm_logdirs_in_tmp(tmp_path_factory: pytest.TempPathFactory):
    """Algorithms built outside Tune (``build_algo``, ``from_checkpoint``) make a log dir under
    ``~/ray_results``, and the curriculum saves stage modules there: keep the tests' under pytest's tmp."""
    from ray.tune.trainable import trainable

    home = trainable.DEFAULT_STORAGE_PATH
    trainable.DEFAULT_STORAGE_PATH = str(tmp_path_factory.mktemp("ray_results"))
    yield
    trainable.DEFAULT_STORAGE_PATH = home


@pytest.fixture(scope="session")
def nearby_module_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A module dir of ``table1_best``'s task and network with a nearby-robot LSTM of ``nearby_hidden`` 16 (the
    shipped one's is 32) and random weights: the runtimes must equal the batched module whatever the weights."""
    source = PRETRAINED / "table1_best"
    env = EnvConfig.from_kwargs(**trained_env(str(source)))
    model_config = {**load_policy(source).module.encircle_config.to_dict(), "nearby_hidden": 16}
    module = build_module(env, model_config, seed=7)
    return write_module_dir(
        module, tmp_path_factory.mktemp("nearby") / "module", {"config.json": (source / "config.json").read_text()}
    )
