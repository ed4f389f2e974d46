"""The policy network of the paper (Sec. III-D, Fig. 4) as one RLlib ``TorchRLModule`` shared by all robots.

Robot i's observation carries its whole team view (``rllib_encircle.sim.observe``): every robot row j it
hears within K hops, their obstacles, the graph among them, a robot mask and i's one-hot index. The
module encodes every row, runs K rounds of masked graph attention over the adjacency and reads out
row i. Shapes: B observations, N = N_max robot rows, M = M_max obstacle slots; no weight depends on N
or M, so a policy trained with one padding size drives teams padded to another.
"""

from __future__ import annotations

import dataclasses
import functools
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
from rllib_encircle.models.encoders import TeamEncoder
from rllib_encircle.models.gacm import GACM
from rllib_encircle.models.heads import ActorHead, CriticHead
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


def model_config_of(model_config: Mapping[str, Any] | DefaultModelConfig | None) -> EncircleModelConfig:
    """Our :class:`EncircleModelConfig` from an RLlib ``model_config`` (RLlib's own keys are ignored).

    Raises:
        ValueError: an unknown key or a bad value.
    """
    if isinstance(model_config, DefaultModelConfig):
        model_config = dataclasses.asdict(model_config)
    return EncircleModelConfig.from_dict(model_config, ignore=RLLIB_MODEL_KEYS)


def padding_extent(real: torch.Tensor, seen: torch.Tensor, me: torch.Tensor) -> tuple[int, int]:
    """How many leading robot rows and obstacle slots hold anything real in a batch.

    Args:
        real: (B, N) bool, real robot rows.
        seen: (B, N, M) bool, real obstacle slots of real rows.
        me: (B,) long, each observation's own row (kept even if not marked real).

    Returns:
        (n, m): rows past n and slots past m are padding in every observation; n >= 1.

    Example:
        >>> real = torch.tensor([[True, True, False, False], [True, False, True, False]])
        >>> seen = torch.zeros(2, 4, 3, dtype=torch.bool)
        >>> seen[0, 1, 1] = True
        >>> padding_extent(real, seen, torch.tensor([0, 1]))
        (3, 2)
    """
    rows_used = real.any(dim=0).index_fill(0, me, True)  # (N,)
    slots_used = seen.flatten(0, 1).any(dim=0)  # (M,)
    n, m = torch.stack([_count_to_last(rows_used), _count_to_last(slots_used)]).tolist()  # one host sync
    return max(int(n), 1), int(m)


def _count_to_last(used: torch.Tensor) -> torch.Tensor:
    """1 + index of the last True of a (K,) bool tensor, 0 if none (a 0-dim long tensor)."""
    ranks = torch.arange(1, used.numel() + 1, device=used.device) * used  # (K,), 0 where unused
    return torch.cat([ranks.new_zeros(1), ranks]).amax()


NO_GRAD_CHUNK = 4096
"""Without autograd, batches of more observations are computed this many at a time (outputs are per
observation, so this is exact). RLlib's GAE value pass runs once over the whole train batch (33k
observations at n = 8), and in one piece its temporaries (about 0.5 GB) made it 4-10x slower here."""
PACK_MAX_SHARE = 0.9
"""Pack the computed rows only when they are at most this share of all rows: above it, the gathers and
scatters of packing cost more than the padding rows they skip."""


def team_view_groups(view: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Group identical team views: which observations can share one encoding and one GACM pass.

    Rows are hashed by a fixed random float64 projection, grouped by the hash, and the grouping is then
    checked exactly against the rows themselves; a hash collision (never seen) falls back to an exact
    ``torch.unique`` over the rows, so the result is always exact.

    Args:
        view: (B, D) each observation's team view, flattened, without ``self_index``.

    Returns:
        first: (G,) long, one representative observation per distinct view (its first occurrence).
        inverse: (B,) long, the group of each observation: ``view[first][inverse]`` equals ``view``.

    Example:
        >>> v = torch.tensor([[1.0, 2.0], [3.0, 4.0], [1.0, 2.0]])
        >>> first, inverse = team_view_groups(v)
        >>> first.tolist(), inverse.tolist()
        ([0, 1], [0, 1, 0])
    """
    keys = view.to(torch.float64) @ _hash_weights(view.shape[1], str(view.device))  # (B,)
    _, inverse = torch.unique(keys, return_inverse=True)
    first = _first_members(inverse)
    if not torch.equal(view[first][inverse], view):  # a collision: group exactly
        _, inverse = torch.unique(view, dim=0, return_inverse=True)
        first = _first_members(inverse)
    # Number groups by first occurrence, so the representatives keep batch order.
    order = torch.argsort(first)
    rank = torch.empty_like(order).scatter_(0, order, torch.arange(order.numel(), device=order.device))
    return first[order], rank[inverse]


@functools.lru_cache(maxsize=16)
def _hash_weights(d: int, device: str) -> torch.Tensor:
    """(D,) float64 projection of :func:`team_view_groups`, fixed per width, built once (a hot path)."""
    gen = torch.Generator(device="cpu").manual_seed(d)
    return (0.5 + torch.rand(d, generator=gen, dtype=torch.float64)).to(device)


def _first_members(inverse: torch.Tensor) -> torch.Tensor:
    """(G,) the smallest index of each group id 0..G-1 of ``inverse`` (B,)."""
    groups = int(inverse.max()) + 1 if inverse.numel() else 0
    index = torch.arange(inverse.numel(), device=inverse.device)
    return torch.full((groups,), inverse.numel(), device=inverse.device).scatter_reduce_(
        0, inverse, index, reduce="amin"
    )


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
    never read out, so they cannot influence any output. With ``trim_padding`` the trailing rows and
    slots that are padding in the whole batch are sliced off first, which that invariance makes exact.
    Positions may be in either env ``frame``: the module only sees features and assumes no origin.

    Outputs: ``_forward`` (inference and exploration) gives ``Columns.ACTION_DIST_INPUTS`` (B, n_actions)
    logits; ``_forward_train`` adds ``Columns.EMBEDDINGS``, s^l = [s̃_i^jn ‖ h̃^i] (B, 160), which PPO passes
    back to :meth:`compute_values` so the value head reuses the features. Embeddings are left out on
    env runners: RLlib stores every forward output in the episodes as extra model outputs.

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
        feature_sizes = {key: _features(obs_space, key) for key in ("robots", "target", "obstacles")}
        self.encoder = TeamEncoder(
            robot_features=feature_sizes["robots"],
            target_features=feature_sizes["target"],
            obstacle_features=feature_sizes["obstacles"],
            target_hidden=cfg.target_hidden,
            obstacle_hidden=cfg.obstacle_hidden,
            process_hidden=cfg.process_hidden,
            broadcast_hidden=cfg.broadcast_hidden,
            activation=cfg.activation,
            obstacles_relative=cfg.obstacles_relative,
            obstacle_position_scale=float(cfg.obstacle_position_scale),
        )
        self.gacm = GACM(
            hidden_size=cfg.broadcast_hidden,
            rounds=cfg.gacm_rounds,
            shared=cfg.gacm_shared_weights,
            negative_slope=cfg.attention_slope,
            activation=cfg.activation,
            sigma=cfg.gacm_sigma,
            attention=cfg.gacm_attention,
            attention_hidden=cfg.attention_hidden,
        )
        embedding = cfg.process_hidden + cfg.broadcast_hidden  # s^l = [s̃^jn ‖ h̃]
        self.actor = ActorHead(embedding, cfg.head_hidden, int(self.action_space.n), cfg.activation)
        self.critic = CriticHead(embedding, cfg.head_hidden, cfg.activation)

    def _embeddings(self, batch: dict[str, Any]) -> torch.Tensor:
        """s^l of each observation's own robot: (B, process_hidden + broadcast_hidden)."""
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
        robots, obstacles, adjacency = robots, obs["obstacles"], obs["adjacency"]
        if self.encircle_config.trim_padding:
            n_used, m_used = padding_extent(real, seen, me)
            real, seen, robots = real[:, :n_used], seen[:, :n_used, :m_used], robots[:, :n_used]
            obstacles, adjacency = obstacles[:, :n_used, :m_used], adjacency[:, :n_used, :n_used]
        # torch.where, not a multiply: whatever a padding row holds (even inf or NaN) becomes zero.
        robots = torch.where(real[..., None], robots, 0.0)  # (B, N, 5)
        obstacles = torch.where(seen[..., None], obstacles, 0.0)  # (B, N, M, 4)
        target = obs["target"]  # (B, 4)
        n = robots.shape[1]
        if self.encircle_config.share_team_views and b > 1:
            view = torch.cat(
                [t.reshape(b, -1).float() for t in (target, robots, obstacles, seen, real, adjacency > 0.5)], dim=1
            )  # (B, D)
            first, inverse = team_view_groups(view)  # (G,), (B,)
        else:
            first = inverse = torch.arange(b, device=me.device)  # every observation its own view
        # The one row each observation reads out: (its view, its own robot). Observations that share a
        # view and a robot (identical observations) read the same row once.
        read, read_of = torch.unique(inverse * n + me, return_inverse=True)  # (U,), (B,) flat into (G, N)
        adjacency, real = adjacency[first], real[first]  # (G, N, N), (G, N): the distinct views
        computed = real.flatten().index_fill(0, read, True)  # (G*N,) real rows and read-out rows
        rows = computed.nonzero().squeeze(1)  # (R,) only these rows are encoded and updated
        if not self.encircle_config.pack_robot_rows or rows.numel() > PACK_MAX_SHARE * computed.numel():
            rows = torch.arange(computed.numel(), device=me.device)  # (G*N,) every row of every view
        source = first[rows // n] * n + rows % n  # (R,) the same rows, flat into the batch's (B, N)
        # Each computed row is encoded as a team of one: the encoder works row by row, and the target's
        # encoding (4 -> 20) is cheap enough to repeat per row.
        s_jn, h = self.encoder(
            target[source // n],
            robots.reshape(b * n, -1)[source, None],
            obstacles.flatten(0, 1)[source, None],
            seen.flatten(0, 1)[source, None],
        )  # (R, 1, 32), (R, 1, 128)
        position = torch.searchsorted(rows, read)  # (U,) where the read rows are among the computed
        if read.numel() < rows.numel():  # the last round updates only the rows read out
            h_read = self.gacm.forward_rows(h[:, 0], rows, adjacency, real, position)  # (U, 128) h̃(K)
            s_read = s_jn[:, 0].index_select(0, position)  # (U, 32) s̃^jn
            return torch.cat([s_read, h_read], dim=-1).index_select(0, read_of)  # (B, 32 + 128)
        # As many rows read as computed (a gathered team: every robot reads its own row of a shared
        # view): the last round updates every row, and each observation picks its own.
        h_all = self.gacm.forward_rows(h[:, 0], rows, adjacency, real)  # (R, 128) h̃(K)
        return torch.cat([s_jn[:, 0], h_all], dim=-1).index_select(0, position[read_of])  # (B, 32 + 128)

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
