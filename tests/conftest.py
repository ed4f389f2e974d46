"""Shared fixtures."""

from __future__ import annotations

import pytest

from rllib_encircle.sim import EnvConfig


@pytest.fixture
def config() -> EnvConfig:
    return EnvConfig()
