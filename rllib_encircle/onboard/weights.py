"""``RobotPolicy`` to and from one safetensors file: the weights a robot needs, and the config that shapes them.

The file holds the actor's tensors (no critic) under the module's own names and, in its string metadata,
``model_config`` (JSON of :class:`~rllib_encircle.models.config.EncircleModelConfig`), ``n_actions`` and the three
observation feature sizes. Loading it needs torch and safetensors only: no Ray, no pickle, nothing executed.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import load_file, save_file

from rllib_encircle.models.config import EncircleModelConfig
from rllib_encircle.onboard.robot_policy import RobotPolicy

FORMAT = "rllib-encircle-robot-policy/1"
"""The ``format`` metadata value of a robot policy file."""


def save_robot_policy(policy: RobotPolicy, path: str | Path) -> None:
    """Write ``policy``'s weights and config to ``path`` (a ``.safetensors`` file)."""
    encoder = policy.encoder
    metadata = {
        "format": FORMAT,
        "model_config": json.dumps(policy.config.to_dict(), sort_keys=True),
        "n_actions": str(policy.n_actions),
        "robot_features": str(encoder.robot_features),
        "target_features": str(encoder.target_features),
        "obstacle_features": str(encoder.obstacles.input_size),
    }
    tensors = {k: v.detach().to(torch.float32).contiguous() for k, v in policy.state_dict().items()}
    save_file(tensors, str(path), metadata=metadata)


def load_robot_policy(path: str | Path) -> RobotPolicy:
    """The ``RobotPolicy`` of a file written by :func:`save_robot_policy`, in eval mode.

    Raises:
        ValueError: not a safetensors file, not a robot policy file, or weights that do not fit its config
            (the message names the file).
    """
    path = Path(path)
    try:
        with safe_open(str(path), framework="pt") as f:
            metadata = f.metadata() or {}
        tensors = load_file(str(path))
    except (SafetensorError, OSError) as err:
        raise ValueError(f"{path}: not a readable safetensors file ({err})") from None
    if metadata.get("format") != FORMAT:
        raise ValueError(f"{path}: metadata format is {metadata.get('format')!r}, not {FORMAT!r}")
    try:
        config = EncircleModelConfig.from_dict(json.loads(metadata["model_config"]))
        sizes = {k: int(metadata[k]) for k in ("n_actions", "robot_features", "target_features", "obstacle_features")}
    except (KeyError, ValueError, TypeError) as err:
        raise ValueError(f"{path}: bad robot policy metadata ({err})") from None
    policy = RobotPolicy(config, **sizes)
    try:
        policy.load_module_state(tensors)
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from None
    return policy.eval()
