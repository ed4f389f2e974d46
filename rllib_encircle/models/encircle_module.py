"""The policy network of the paper (Sec. III-D, Fig. 4) as one RLlib ``TorchRLModule`` shared by all robots.

Robot i's observation carries its whole team view (``rllib_encircle.sim.observe``): every robot row j it
hears within K hops, their obstacles, the graph among them, a robot mask and i's one-hot index. The
module encodes every row, runs K rounds of masked graph attention over the adjacency and reads out
row i. Shapes: B observations, N = N_max robot rows, M = M_max obstacle slots; no weight depends on N
or M, so a policy trained with one padding size drives teams padded to another.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Mapping
from typing import Any

import torch
from gymnasium import spaces
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.apis import ValueFunctionAPI
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from ray.rllib.core.rl_module.torch import TorchRLModule
from ray.rllib.utils.annotations import override

from rllib_encircle.models.config import EncircleModelConfig
from rllib_encircle.models.fast_forward import fast_embeddings
from rllib_encircle.models.nearby import STATE, nearby_robots
from rllib_encircle.models.parts import build_actor, build_critic, build_encoder, build_gacm, build_nearby
from rllib_encircle.sim.observe import OBS_KEYS


class _RLlibOwnConfigWarning(logging.Filter):
    """Drop RLlib 2.60's ``RLModule(config=...)`` deprecation warning: ``RLModule.__init__`` builds that
    ``RLModuleConfig`` itself for every module (this one passes the new arguments), so every checkpoint load
    printed a warning no user can act on."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "RLModule(config=" not in record.getMessage()


logging.getLogger("ray._common.deprecation").addFilter(_RLlibOwnConfigWarning())

# Keys RLlib itself may merge into a module's model_config (PPO always adds ``vf_share_layers``;
# ``AlgorithmConfig.rl_module(model_config=DefaultModelConfig())`` adds all of these). They configure
# RLlib's default catalog models, not this one, so they are ignored rather than rejected.
RLLIB_MODEL_KEYS = frozenset(f.name for f in dataclasses.fields(DefaultModelConfig))


RETIRED_MODEL_KEYS = frozenset({"trim_padding", "share_team_views", "pack_robot_rows", "sample_temperature"})
"""Keys that modules saved by earlier versions carry, none of them with weights of its own: the three speed-ups
that ``fast_forward`` now switches together, and a sampling temperature that was removed."""


def model_config_of(model_config: Mapping[str, Any] | DefaultModelConfig | None) -> EncircleModelConfig:
    """Our :class:`EncircleModelConfig` from an RLlib ``model_config`` (RLlib's own keys, and the retired
    keys of modules saved by earlier versions, are ignored).

    Raises:
        ValueError: an unknown key or a bad value.
    """
    if isinstance(model_config, DefaultModelConfig):
        model_config = dataclasses.asdict(model_config)
    return EncircleModelConfig.from_dict(model_config, ignore=RLLIB_MODEL_KEYS | RETIRED_MODEL_KEYS)


NO_GRAD_CHUNK = 4096
"""Without autograd, batches of more observations are computed this many at a time (outputs are per
observation, so this is exact). RLlib's GAE value pass runs once over the whole train batch (33k
observations at n = 8), and in one piece its temporaries (about 0.5 GB) made it 4-10x slower here."""


def _features(obs_space: spaces.Dict, key: str) -> int:
    """Size of the trailing (feature) axis of one observation key."""
    shape = obs_space[key].shape
    if not shape:
        raise ValueError(f"observation_space[{key!r}] must have a feature axis, got shape {shape}")
    return int(shape[-1])


class EncircleRLModule(TorchRLModule, ValueFunctionAPI):
    """Obstacle LSTM + encoders + K-round GACM + actor/critic heads, parameters shared by all robots.

    ``batch[Columns.OBS]`` is a dict of float32 tensors with a leading batch axis B (RLlib does not
    flatten dict observations): target (B, 4), robots (B, N, 5), obstacles (B, N, M, 4),
    obstacle_mask (B, N, M), robot_mask (B, N), adjacency (B, N, N), self_index (B, N).

    Masking: rows with ``robot_mask`` 0 and obstacle slots with ``obstacle_mask`` 0 are replaced by
    zeros before encoding, take no part in attention (edges are kept only between real rows) and are
    never read out, so they cannot influence any output. The paper's pass is :meth:`_paper_embeddings`;
    with ``fast_forward`` (the default) :func:`~rllib_encircle.models.fast_forward.fast_embeddings` gives the
    same outputs with less work, which that invariance makes exact.
    Positions may be in either env ``frame``: the module only sees features and assumes no origin.

    Outputs: ``_forward`` (inference and exploration) gives ``Columns.ACTION_DIST_INPUTS`` (B, n_actions)
    logits; ``_forward_train`` adds ``Columns.EMBEDDINGS``, s^l = [s̃_i^jn ‖ h̃^i] (B, 160; ‖ s̃^nb with
    ``nearby_hidden``), which PPO passes back to :meth:`compute_values` so the value head reuses the features.
    Embeddings are left out on env runners: RLlib stores every forward output in the episodes as extra model outputs.

    Example:
        >>> from rllib_encircle.envs.common import action_space, observation_space
        >>> from rllib_encircle.sim.config import EnvConfig
        >>> env_config = EnvConfig(max_robots=4, max_obstacles=2)
        >>> module = EncircleRLModule(
        ...     observation_space=observation_space(env_config), action_space=action_space(env_config)
        ... )
        >>> obs = {k: torch.zeros(3, *s.shape) for k, s in observation_space(env_config).items()}
        >>> module.forward_inference({"obs": obs})["action_dist_inputs"].shape
        torch.Size([3, 4])
    """

    @override(TorchRLModule)
    def setup(self) -> None:
        """Build the layers from ``self.model_config`` (see :class:`EncircleModelConfig`) and the spaces."""
        cfg = model_config_of(self.model_config)
        self.encircle_config = cfg
        obs_space = self.observation_space
        if not isinstance(obs_space, spaces.Dict) or set(obs_space.spaces) != set(OBS_KEYS):
            got = sorted(obs_space.spaces) if isinstance(obs_space, spaces.Dict) else obs_space
            raise ValueError(f"observation_space must be a Dict with keys {sorted(OBS_KEYS)}, got {got}")
        if not isinstance(self.action_space, spaces.Discrete):
            raise ValueError(f"action_space must be Discrete, got {self.action_space}")
        sizes = (_features(obs_space, key) for key in ("robots", "target", "obstacles"))
        self.encoder = build_encoder(cfg, *sizes)
        self.gacm = build_gacm(cfg)
        self.nearby = build_nearby(cfg)
        self.actor = build_actor(cfg, int(self.action_space.n))
        self.critic = build_critic(cfg)

    def _embeddings(self, batch: dict[str, Any]) -> torch.Tensor:
        """s^l of each observation's own robot: (B, process_hidden + broadcast_hidden [+ nearby_hidden])."""
        obs = batch[Columns.OBS]
        missing = [k for k in OBS_KEYS if k not in obs]
        if missing:
            raise ValueError(f"observation dict lacks keys {missing}; expected {list(OBS_KEYS)}")
        robots = obs["robots"]  # (B, N, 5)
        b, n, _ = robots.shape
        if b > NO_GRAD_CHUNK and not torch.is_grad_enabled():  # e.g. GAE's value pass over a whole train batch
            chunks = [{k: v[i : i + NO_GRAD_CHUNK] for k, v in obs.items()} for i in range(0, b, NO_GRAD_CHUNK)]
            return torch.cat([self._embeddings({Columns.OBS: chunk}) for chunk in chunks])
        if obs["obstacles"].shape[:2] != (b, n) or obs["adjacency"].shape != (b, n, n):
            raise ValueError(
                f"expected obstacles (B, N, M, F) and adjacency (B, N, N) with (B, N) = {(b, n)}, got "
                f"{tuple(obs['obstacles'].shape)} and {tuple(obs['adjacency'].shape)}"
            )
        real = obs["robot_mask"] > 0.5  # (B, N)
        seen = (obs["obstacle_mask"] > 0.5) & real[..., None]  # (B, N, M)
        me = obs["self_index"].argmax(dim=-1)  # (B,) row of the observing robot
        # torch.where, not a multiply: whatever a padding row holds (even inf or NaN) becomes zero.
        robots = torch.where(real[..., None], robots, 0.0)  # (B, N, 5)
        obstacles = torch.where(seen[..., None], obs["obstacles"], 0.0)  # (B, N, M, 4)
        parts = (obs["target"], robots, obstacles, real, seen, obs["adjacency"], me)
        if self.encircle_config.fast_forward:
            embeddings = fast_embeddings(self.encoder, self.gacm, *parts)
        else:
            embeddings = self._paper_embeddings(*parts)
        if self.nearby is None:
            return embeddings
        return torch.cat([embeddings, self._nearby_state(robots, real, obs["adjacency"], me)], dim=-1)

    def _nearby_state(
        self, robots: torch.Tensor, real: torch.Tensor, adjacency: torch.Tensor, me: torch.Tensor
    ) -> torch.Tensor:
        """s̃^nb: (B, nearby_hidden), the nearby-robot LSTM over the robots each own row hears directly.

        Args:
            robots: (B, N, 5) rows, zero where padding; real: (B, N) bool; adjacency: (B, N, N); me: (B,) own row.
        """
        assert self.nearby is not None
        cfg = self.encircle_config
        rows = torch.arange(len(me), device=me.device)
        heard = real & (adjacency[rows, me] > 0.5)  # (B, N): the graph has no self edges
        near, mask = nearby_robots(
            robots[rows, me, STATE], robots[..., STATE], heard, cfg.nearby_slots, float(cfg.obstacle_position_scale)
        )  # (B, S, 4), (B, S)
        return self.nearby(near, mask)  # (B, nearby_hidden)

    def _paper_embeddings(
        self,
        target: torch.Tensor,
        robots: torch.Tensor,
        obstacles: torch.Tensor,
        real: torch.Tensor,
        seen: torch.Tensor,
        adjacency: torch.Tensor,
        me: torch.Tensor,
    ) -> torch.Tensor:
        """The paper's pass (Fig. 4): encode every row, K rounds of GACM over the team view, read out row i.

        Args:
            target: (B, 4); robots: (B, N, 5) and obstacles: (B, N, M, 4), zero where padding; real: (B, N)
                bool robot rows; seen: (B, N, M) bool real obstacle slots of real rows; adjacency: (B, N, N);
                me: (B,) own row.

        Returns:
            (B, process_hidden + broadcast_hidden) s^l = [s̃_i^jn ‖ h̃^i(K)].
        """
        s_jn, h = self.encoder(target, robots, obstacles, seen)  # (B, N, 32), (B, N, 128)
        h_me = self.gacm(h, adjacency, real, query=me)  # (B, 128) h̃(K) of each observation's own row
        s_me = s_jn[torch.arange(len(me), device=me.device), me]  # (B, N, 32) -> (B, 32)
        return torch.cat([s_me, h_me], dim=-1)  # (B, 32 + 128)

    @override(TorchRLModule)
    def _forward(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        """Inference and exploration: action logits (B, n_actions)."""
        return {Columns.ACTION_DIST_INPUTS: self.actor(self._embeddings(batch))}

    @override(TorchRLModule)
    def _forward_train(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        """Training: action logits (B, n_actions) and the embeddings s^l (B, 160) for the value head."""
        embeddings = self._embeddings(batch)
        return {Columns.ACTION_DIST_INPUTS: self.actor(embeddings), Columns.EMBEDDINGS: embeddings}

    @override(ValueFunctionAPI)
    def compute_values(self, batch: dict[str, Any], embeddings: torch.Tensor | None = None) -> torch.Tensor:
        """State values (B,), from ``embeddings`` (B, 160) when given, else from ``batch``."""
        if embeddings is None:
            embeddings = self._embeddings(batch)
        return self.critic(embeddings)


def module_spec(model_config: Mapping[str, Any] | None = None) -> RLModuleSpec:
    """The ``RLModuleSpec`` of :class:`EncircleRLModule` for ``PPOConfig.rl_module(rl_module_spec=...)``.

    Args:
        model_config: keys of :class:`EncircleModelConfig` (validated here); missing keys take the paper's
            values, and the spec carries the full resolved dict.

    Returns:
        A spec whose spaces RLlib fills in from the env.

    Raises:
        ValueError: an unknown key or a bad value.

    Example:
        >>> module_spec({"gacm_rounds": 2}).model_config["gacm_rounds"]
        2
    """
    config = model_config_of(model_config)
    return RLModuleSpec(module_class=EncircleRLModule, model_config=config.to_dict())
