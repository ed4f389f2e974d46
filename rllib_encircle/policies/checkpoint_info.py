"""What a trained checkpoint was trained on, read from the ``config.json`` beside it (no torch, no Ray).

A stage module (``TRIAL_DIR/stages/<stage>/``, a shipped ``rllib_encircle/pretrained/<name>/``) carries its
own ``config.json``; an algorithm checkpoint has the run's one some folders up, which ``encircle train``
writes. Its ``env`` section gives the observation frame and the action set the policy's input and output
layers are fixed to: :func:`task_config` builds a task to test a checkpoint on with those.

Example:
    >>> from pathlib import Path
    >>> import rllib_encircle
    >>> module = Path(rllib_encircle.__file__).parent / "pretrained" / "table2_best"
    >>> trained_frame(str(module)), trained_actions(str(module))["fine_actions"]
    ('target', True)
    >>> task_config(5, 3, 0.4, checkpoint=str(module)).n_actions
    9
"""

from __future__ import annotations

import json
import os
from typing import Any, cast

from rllib_encircle.sim.config import ACTION_SETS, FRAMES, EnvConfig, Frame

CONFIG_FILE = "config.json"
"""The file beside a stage module, or in a run folder above an algorithm checkpoint."""
SEARCH_DEPTH = 8
"""Folders searched upward: run/[trial/]checkpoint_N/learner_group/learner/rl_module/shared and a margin."""
ACTION_FIELDS = ("noop_action", "fine_actions", "fine_action_scale")
"""The EnvConfig fields that set the action space, which a trained policy's output layer is fixed to."""


def trained_env(checkpoint: str | None) -> dict[str, Any]:
    """The ``env`` section of the ``config.json`` beside a checkpoint: a stage module's own, or the run's
    that ``encircle train`` writes (searched upward from the checkpoint); {} if there is none.

    Raises:
        ValueError: a ``config.json`` that is there but unreadable, not JSON, without a mapping ``env``, or whose
            frame or action-set fields are not of their kind (the message names the file and the field): a
            module must not silently run in another frame or with another action set than it was trained in.
    """
    if checkpoint is None:
        return {}
    folder = os.path.abspath(checkpoint)
    for _ in range(SEARCH_DEPTH):
        path = os.path.join(folder, CONFIG_FILE)
        if os.path.isfile(path):
            return _checked_env(path)
        folder = os.path.dirname(folder)
    return {}


def _checked_env(path: str) -> dict[str, Any]:
    """The ``env`` mapping of the config file at ``path``, its frame and action fields checked."""
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except OSError as err:
        raise ValueError(f"{path} cannot be read ({err.strerror})") from None
    except ValueError as err:
        raise ValueError(f"{path} is not valid JSON ({err})") from None
    env = data.get("env", {}) if isinstance(data, dict) else None
    if not isinstance(env, dict):
        raise ValueError(f"{path}: 'env' must be a mapping of EnvConfig fields")
    if "frame" in env and env["frame"] not in FRAMES:
        raise ValueError(f"{path}: env.frame must be one of {list(FRAMES)}, got {env['frame']!r}")
    for name in ("noop_action", "fine_actions"):
        if name in env and not isinstance(env[name], bool):
            raise ValueError(f"{path}: env.{name} must be true or false, got {env[name]!r}")
    return env


def trained_frame(checkpoint: str | None) -> Frame | None:
    """The observation frame a checkpoint was trained in (:func:`trained_env`); None if unknown."""
    frame = trained_env(checkpoint).get("frame")
    return cast(Frame, frame) if frame in FRAMES else None


def trained_actions(checkpoint: str | None) -> dict[str, Any]:
    """The action-set fields (:data:`ACTION_FIELDS`) a checkpoint was trained with (:func:`trained_env`),
    as EnvConfig keyword arguments; a field the ``config.json`` lacks (or no ``config.json``) gets
    EnvConfig's default: four axis accelerations, the paper's action set."""
    env = trained_env(checkpoint)
    return {name: env[name] for name in ACTION_FIELDS if name in env}


def task_config(
    robots: int,
    obstacles: int,
    target_speed: float,
    frame: Frame | None = None,
    checkpoint: str | None = None,
    obstacle_on_circle: float = 0.0,
    actions: str | None = None,
) -> EnvConfig:
    """The task to test a policy on: n, m and v_T, padding raised to fit them, and the observation frame and
    action set a ``checkpoint`` was trained with (``frame`` overrides the frame, default world; ``actions``,
    a name in ``ACTION_SETS``, the action set, default four); the share of hard layouts
    ``obstacle_on_circle`` (default 0, the paper's uniform ones).

    Raises:
        ValueError: a value EnvConfig rejects (the message names the EnvConfig field).
    """
    defaults = EnvConfig()
    return EnvConfig(
        n_robots=robots,
        n_obstacles=obstacles,
        target_speed=target_speed,
        max_robots=max(defaults.max_robots, robots),
        max_obstacles=max(defaults.max_obstacles, obstacles),
        frame=frame or trained_frame(checkpoint) or "world",
        **(ACTION_SETS[actions] if actions is not None else trained_actions(checkpoint)),
        obstacle_on_circle=obstacle_on_circle,
    )
