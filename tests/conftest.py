"""Shared fixtures."""

from __future__ import annotations

import pytest

from rllib_encircle.sim import EnvConfig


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
