"""A trained ``EncircleRLModule`` behind the :class:`~rllib_encircle.policies.base.Policy` protocol.

:func:`load_policy` reads the module from an algorithm checkpoint (``algo.save_to_path`` or Tune's
``checkpoint_00000N``) or from the module dir itself; it needs neither a running Ray nor the training
config. Actions are greedy (argmax of the logits), the paper's evaluation rule; :class:`SampledPolicy`
draws them from the softmax instead, as the policy acted while it trained.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from rllib_encircle.policies.safe_load import load_module
from rllib_encircle.sim.observe import OBS_KEYS

MODULE_SUBDIR = ("learner_group", "learner", "rl_module")
"""Where an algorithm checkpoint keeps its modules: ``<ckpt>/learner_group/learner/rl_module/<module_id>``."""
DEFAULT_MODULE_ID = "shared"


def _is_module_dir(path: Path) -> bool:
    """A single-module checkpoint dir: RLlib writes ``class_and_ctor_args.pkl`` and ``module_state*``."""
    return (path / "class_and_ctor_args.pkl").is_file() and any(path.glob("module_state*"))


def find_module_dir(path: str | Path, module_id: str | None = None) -> Path:
    """The module checkpoint dir inside ``path`` (an algorithm checkpoint, a ``rl_module`` dir or a module dir).

    Args:
        path: the checkpoint path.
        module_id: which module to take; default: the only one, or ``"shared"`` if there are several.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        ValueError: ``path`` holds no module checkpoint, or the module id is ambiguous or absent.
    """
    root = Path(path).expanduser()
    if not root.exists():
        raise FileNotFoundError(f"checkpoint path {str(root)!r} does not exist")
    if not root.is_dir():
        raise ValueError(f"checkpoint path {str(root)!r} is a file; expected an algorithm checkpoint or module dir")
    if _is_module_dir(root):
        return root
    modules_root = next(
        (p for p in (root.joinpath(*MODULE_SUBDIR), root / "rl_module", root) if p.is_dir() and _modules(p)), None
    )
    if modules_root is None:
        raise ValueError(
            f"no RLModule checkpoint under {str(root)!r}: expected {'/'.join(MODULE_SUBDIR)}/<module_id>/ "
            "(an algorithm checkpoint) or a module dir with class_and_ctor_args.pkl"
        )
    found = _modules(modules_root)
    if module_id is None:
        module_id = found[0] if len(found) == 1 else DEFAULT_MODULE_ID
    if module_id not in found:
        raise ValueError(f"module {module_id!r} not in checkpoint {str(root)!r}; it has {found}")
    return modules_root / module_id


def _modules(folder: Path) -> list[str]:
    """Names of the module checkpoint dirs directly under ``folder``, sorted."""
    return sorted(p.name for p in folder.iterdir() if p.is_dir() and _is_module_dir(p))


class LearnedPolicy:
    """Greedy actions of an ``EncircleRLModule``: numpy observations in, (R,) int64 actions out.

    The module has no weight that depends on the padding sizes, so observations padded to any N_max and
    M_max work; ``trained_max_robots`` / ``trained_max_obstacles`` report the padding it was trained with.
    """

    def __init__(self, module: Any, source: Path | None = None) -> None:
        """Wrap a built module.

        Args:
            module: an ``EncircleRLModule``.
            source: where it was loaded from (for messages).
        """
        import torch  # lazy: torch takes seconds to import, and ``encircle --help`` loads this module

        self.module = module
        self.source = source
        self.module.eval()
        self._torch = torch
        space = getattr(module, "observation_space", None)
        robots = space["robots"].shape if space is not None else None
        obstacles = space["obstacles"].shape if space is not None else None
        self.trained_max_robots: int | None = int(robots[0]) if robots else None
        self.trained_max_obstacles: int | None = int(obstacles[1]) if obstacles else None
        self.n_actions = int(module.action_space.n)

    def logits(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """(R, n_actions) float32 action logits for R robot observations (leading axis R)."""
        torch = self._torch
        missing = [k for k in OBS_KEYS if k not in obs]
        if missing:
            raise ValueError(f"observation is missing keys {missing}; expected {list(OBS_KEYS)}")
        batch = {k: torch.as_tensor(np.asarray(obs[k], dtype=np.float32)) for k in OBS_KEYS}
        with torch.no_grad():
            out = self.module.forward_inference({"obs": batch})
        return out["action_dist_inputs"].numpy()

    def compute_actions(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """(R,) int64 greedy actions (argmax of the logits) for R robot observations."""
        if obs["robots"].shape[0] == 0:
            return np.zeros(0, np.int64)
        return self.logits(obs).argmax(axis=-1).astype(np.int64)

    def __repr__(self) -> str:
        return (
            f"LearnedPolicy(source={str(self.source)!r}, trained_max_robots={self.trained_max_robots}, "
            f"trained_max_obstacles={self.trained_max_obstacles}, n_actions={self.n_actions})"
        )


def load_policy(path: str | Path, module_id: str | None = None) -> LearnedPolicy:
    """Load a trained policy from a checkpoint, without Ray running and without the training config.

    Args:
        path: an algorithm checkpoint (``<ckpt>/learner_group/learner/rl_module/<module_id>/`` inside) or
            the module dir itself.
        module_id: the module to load (default: the only one, or ``"shared"``).

    Returns:
        The greedy policy.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        ValueError: no module checkpoint there, the module is not an ``EncircleRLModule``, or a file
            refers to code a module checkpoint never needs (``safe_load.CheckpointRefused``).
    """
    module_dir = find_module_dir(path, module_id)
    # Not RLModule.from_checkpoint: that unpickles freely; load_module resolves only a module's names.
    module = load_module(module_dir)
    return LearnedPolicy(module, source=module_dir)


def sample_actions(logits: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(R,) int64 actions drawn from the softmax of (R, A) ``logits``, one uniform draw per row."""
    probs = np.exp(logits - logits.max(axis=-1, keepdims=True))  # (R, A)
    cdf = np.cumsum(probs, axis=-1)
    cdf /= cdf[:, -1:]
    u = rng.random((len(logits), 1))  # (R, 1)
    # The first action whose cumulative probability exceeds u; min() guards u against rounding at 1.
    return np.minimum((cdf <= u).sum(axis=-1), logits.shape[-1] - 1).astype(np.int64)


class SampledPolicy:
    """A :class:`LearnedPolicy` whose actions are drawn from its softmax, not its argmax.

    A policy with only the four accelerations cannot stay put: under argmax a robot at its slot
    overshoots, while sampling gives it the dithering it trained with (``encircle eval --sample``).
    """

    def __init__(self, policy: LearnedPolicy, seed: int | None = 0) -> None:
        """Wrap ``policy``; ``seed`` seeds the generator of the draws."""
        self.policy = policy
        self.rng = np.random.default_rng(seed)

    def compute_actions(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """(R,) int64 actions sampled for R robot observations."""
        if obs["robots"].shape[0] == 0:
            return np.zeros(0, np.int64)
        return sample_actions(self.policy.logits(obs), self.rng)

    def __repr__(self) -> str:
        return f"SampledPolicy({self.policy!r})"
