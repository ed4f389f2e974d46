"""Writing a module dir whole: the weights in RLlib's format plus the JSON files that describe them.

A module dir is what ``encircle eval --checkpoint``, ``encircle train --restore`` and the shipped
``pretrained/`` folders hold. The curriculum's stage modules and ``encircle imitate`` write one; each goes
through :func:`write_module_dir`, so that an interrupted write never leaves a half dir under the final name.
:func:`build_module` makes a fresh module for a task's spaces.
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from rllib_encircle.envs.common import action_space, observation_space
from rllib_encircle.models.encircle_module import EncircleRLModule, model_config_of
from rllib_encircle.sim.config import EnvConfig


def build_module(env: EnvConfig, model_config: dict[str, Any] | None = None, seed: int = 0) -> EncircleRLModule:
    """A fresh ``EncircleRLModule`` for ``env``'s spaces (the paper's sizes unless ``model_config``; RLlib's own
    keys in it, as a trained module's ``model_config`` holds them, are ignored)."""
    torch.manual_seed(seed)
    return EncircleRLModule(
        observation_space=observation_space(env),
        action_space=action_space(env),
        model_config=model_config_of(model_config).to_dict(),
    )


def write_module_dir(module: Any, target: str | Path, files: Mapping[str, str]) -> Path:
    """Save ``module`` (an RLModule) to ``target`` with ``files`` (name -> text) beside its weights.

    The dir is written under a temporary name next to ``target`` and then renamed into place. An existing
    ``target`` is first renamed aside (``.NAME.old``) and removed only once the new dir stands: the name never
    holds a half-written dir, and it is empty only between the two renames, while the old dir is still whole
    beside it. Returns the absolute path written.

    Raises:
        ValueError: a file name that is not a plain name in the dir (a path, or empty).
    """
    for name in files:
        if name in ("", ".", "..") or Path(name).name != name:
            raise ValueError(f"module dir file name must be a plain file name, got {name!r}")
    final = Path(target).resolve()  # RLlib's save_to_path reads a relative path as a URI and fails
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.with_name(f".{final.name}.tmp")
    old = final.with_name(f".{final.name}.old")
    _remove(tmp)
    try:
        module.save_to_path(str(tmp))
        for name, text in files.items():
            (tmp / name).write_text(text)
    except BaseException:
        _remove(tmp)  # a failed write leaves neither a half dir nor a stale temporary one
        raise
    _remove(old)
    if final.exists() or final.is_symlink():
        final.rename(old)
    tmp.rename(final)
    _remove(old)
    return final


def _remove(path: Path) -> None:
    """Delete ``path`` if it is there: a dir with its contents, or a file or link."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.exists() or path.is_symlink():
        path.unlink()
