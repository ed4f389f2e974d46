"""Hand-built layouts for tests."""

from __future__ import annotations

import math

import numpy as np

from rllib_encircle.sim import WorldState


def on_circle(n: int, radius: float = 0.24, centre=(0.0, 0.0), phase: float = 0.0) -> np.ndarray:
    """(n, 2) points equally spaced on a circle."""
    angles = phase + 2 * math.pi * np.arange(n) / n
    return np.stack([centre[0] + radius * np.cos(angles), centre[1] + radius * np.sin(angles)], axis=1)


def layout(robots, target=(0.0, 0.0), obstacles=None, **kw) -> WorldState:
    """One world from hand-placed robots (n, 2), target (2,) and obstacles (m, 2)."""
    return WorldState.from_layout(np.asarray(robots, float), np.asarray(target, float), obstacles, **kw)
