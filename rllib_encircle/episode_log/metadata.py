"""What makes an episode file explain itself: who wrote it, with which config, and how it ended.

Three MCAP metadata records, each a ``str -> str`` map (mirrored on the ``/episode`` topic for
Foxglove's Raw Messages panel):

- ``episode``: :class:`EpisodeMeta` (run, stage, episode, seeds, policy) plus the format's name and
  version;
- ``config``: every :class:`~rllib_encircle.sim.config.EnvConfig` field, exactly (floats as their
  shortest round-tripping decimal);
- ``outcome``: :class:`Outcome` (success, length, collisions, how the episode ended), written on close.

File names sort by run, stage, episode: ``{run}_s{stage:03d}_e{episode:08d}.mcap``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from dataclasses import dataclass
from typing import Any

from rllib_encircle import __version__
from rllib_encircle.sim.config import EnvConfig

FORMAT_NAME = "encircle_episode"
FORMAT_VERSION = 1
ENV_ID = "encircle_v0"
"""The env id these files record (``rllib_encircle.envs.ENV_ID``; not imported, that would load PettingZoo)."""
METADATA_EPISODE, METADATA_CONFIG, METADATA_OUTCOME = "episode", "config", "outcome"
METADATA_NAMES: tuple[str, ...] = (METADATA_EPISODE, METADATA_CONFIG, METADATA_OUTCOME)

POLICY_KINDS: tuple[str, ...] = ("scripted", "random", "checkpoint", "training")
"""Where the actions came from; "training" is the policy being trained (a callback's recording)."""
ENDED_BY: tuple[str, ...] = ("encircled", "time_limit", "interrupted", "closed_early")
"""How an episode file ended: the first two are complete episodes, the last two are not."""
MAX_STAGE = 999
MAX_EPISODE = 99_999_999
RUN_PATTERN = re.compile(r"[A-Za-z0-9-]+")
"""Run names: letters, digits and '-' ('_' separates the fields of a file name)."""
SUFFIX = ".mcap"


def _check_int(name: str, value: Any, low: int, high: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if not low <= value <= high:
        raise ValueError(f"{name}={value!r} is out of range [{low}, {high}]")


def run_name(text: str) -> str:
    """``text`` made fit for a file name: every run of characters other than letters, digits and '-'
    becomes one '-'.

    Example:
        >>> run_name("ppo_n8 v0.4")
        'ppo-n8-v0-4'
    """
    cleaned = re.sub(r"[^A-Za-z0-9-]+", "-", text).strip("-")
    return cleaned or "run"


@dataclass(frozen=True)
class EpisodeMeta:
    """Who wrote an episode: identifies the file among others and lets a reader rerun it."""

    run: str = "rollout"
    """Run name (letters, digits, '-'); the first field of the file name."""
    stage: int = 0
    """Curriculum stage, in [0, 999] (0 for a plain rollout)."""
    episode: int = 0
    """Episode number within the run and stage, in [0, 99999999]."""
    seed: int = 0
    """Seed of the run (``encircle rollout --seed``)."""
    episode_seed: int | None = None
    """Seed the simulator was reset with for this episode (rerun: ``EncircleWorld(config, 1, seed=...)``)."""
    policy: str = "scripted"
    """"scripted", "random", the checkpoint path, or a description of the training policy."""
    policy_kind: str = "scripted"
    """One of :data:`POLICY_KINDS`."""
    world_index: int = 0
    """Which of the simulator's B worlds was recorded."""

    def __post_init__(self) -> None:
        if not isinstance(self.run, str) or not RUN_PATTERN.fullmatch(self.run):
            raise ValueError(f"run={self.run!r} must be letters, digits and '-' only (see run_name())")
        _check_int("stage", self.stage, 0, MAX_STAGE)
        _check_int("episode", self.episode, 0, MAX_EPISODE)
        _check_int("seed", self.seed, 0, 2**63 - 1)
        if self.episode_seed is not None:
            _check_int("episode_seed", self.episode_seed, 0, 2**64 - 1)
        if not isinstance(self.policy, str) or not self.policy:
            raise ValueError(f"policy={self.policy!r} must be a non-empty string")
        if self.policy_kind not in POLICY_KINDS:
            raise ValueError(f"policy_kind={self.policy_kind!r} is not one of {POLICY_KINDS}")
        _check_int("world_index", self.world_index, 0, 10**9)

    @property
    def file_name(self) -> str:
        """``{run}_s{stage:03d}_e{episode:08d}.mcap``: a listing sorts by run, stage, episode.

        Example:
            >>> EpisodeMeta(run="ppo-n8", stage=3, episode=12).file_name
            'ppo-n8_s003_e00000012.mcap'
        """
        return f"{self.run}_s{self.stage:03d}_e{self.episode:08d}{SUFFIX}"

    def to_metadata(self) -> dict[str, str]:
        """The ``episode`` metadata record (with the format's name and version)."""
        return {
            "format": FORMAT_NAME,
            "format_version": str(FORMAT_VERSION),
            "env_id": ENV_ID,
            "writer": f"rllib_encircle {__version__}",
            "run": self.run,
            "stage": str(self.stage),
            "episode": str(self.episode),
            "seed": str(self.seed),
            "episode_seed": "" if self.episode_seed is None else str(self.episode_seed),
            "policy": self.policy,
            "policy_kind": self.policy_kind,
            "world_index": str(self.world_index),
        }

    @staticmethod
    def from_metadata(record: dict[str, str]) -> EpisodeMeta:
        """Parse an ``episode`` record written by :meth:`to_metadata`.

        Raises:
            ValueError: a key is missing, or the format is not ours or newer than this reader.
        """
        _check_format(record)
        try:
            return EpisodeMeta(
                run=record["run"],
                stage=int(record["stage"]),
                episode=int(record["episode"]),
                seed=int(record["seed"]),
                episode_seed=int(record["episode_seed"]) if record["episode_seed"] else None,
                policy=record["policy"],
                policy_kind=record["policy_kind"],
                world_index=int(record["world_index"]),
            )
        except KeyError as err:
            raise ValueError(f"episode metadata lacks key {err.args[0]!r}; it has {sorted(record)}") from None


def _check_format(record: dict[str, str]) -> None:
    if record.get("format") != FORMAT_NAME:
        raise ValueError(f"episode metadata format={record.get('format')!r}, expected {FORMAT_NAME!r}")
    version = record.get("format_version", "")
    if not version.isdigit() or int(version) > FORMAT_VERSION:
        raise ValueError(f"episode format_version={version!r}; this reader knows versions up to {FORMAT_VERSION}")


def _encode(value: Any) -> str:
    """A config value as text: strings as they are, everything else as JSON (floats round-trip exactly)."""
    return value if isinstance(value, str) else json.dumps(value, allow_nan=False)


def config_to_metadata(config: EnvConfig) -> dict[str, str]:
    """The ``config`` metadata record: every field of ``config`` as text.

    Example:
        >>> record = config_to_metadata(EnvConfig(n_robots=3))
        >>> record["n_robots"], record["dt"], record["frame"], record["noop_action"]
        ('3', '0.1', 'world', 'false')
    """
    return {name: _encode(value) for name, value in config.to_dict().items()}


def config_from_metadata(record: dict[str, str]) -> EnvConfig:
    """Rebuild the exact :class:`EnvConfig` from its ``config`` record.

    Each value is parsed as the type of that field's default; unknown keys raise ``ValueError``.

    Example:
        >>> config = EnvConfig(n_robots=5, target_speed=0.4, frame="target")
        >>> config_from_metadata(config_to_metadata(config)) == config
        True
    """
    defaults = EnvConfig()
    values: dict[str, Any] = {}
    for name, text in record.items():
        default = getattr(defaults, name, None)
        if default is None:
            values[name] = text  # unknown: from_kwargs names it
        elif isinstance(default, str):
            values[name] = text
        elif isinstance(default, bool):
            values[name] = {"true": True, "false": False}.get(text, text)
        elif isinstance(default, int):
            values[name] = int(text)
        else:
            values[name] = float(text)
    return EnvConfig.from_kwargs(**values)


@dataclass(frozen=True)
class Outcome:
    """How an episode ended, as written in the ``outcome`` record on close."""

    ended_by: str
    """One of :data:`ENDED_BY`."""
    success: bool
    """The target was encircled at the last step (Definition 1)."""
    length: int
    """Steps recorded after the reset."""
    collided: bool
    """Some robot collided at some step."""
    collision_steps: int
    """Steps at which at least one robot collided."""
    robot_collisions: int
    """Sum over steps of the robots colliding at that step."""
    mean_per_step_reward: float
    """Mean over steps of the team-mean R_i (the episode's MPR, as in ``evaluate``); NaN with no step."""

    def __post_init__(self) -> None:
        if self.ended_by not in ENDED_BY:
            raise ValueError(f"ended_by={self.ended_by!r} is not one of {ENDED_BY}")
        _check_int("length", self.length, 0, 10**9)

    @property
    def complete(self) -> bool:
        """The episode ran to its end (encircled or time limit) and the file was closed normally."""
        return self.ended_by in ("encircled", "time_limit")

    def to_metadata(self) -> dict[str, str]:
        """The ``outcome`` metadata record."""
        record = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        record["complete"] = self.complete
        return {key: _encode_outcome(value) for key, value in record.items()}

    @staticmethod
    def from_metadata(record: dict[str, str]) -> Outcome:
        """Parse an ``outcome`` record written by :meth:`to_metadata`.

        Raises:
            ValueError: a key is missing or a value does not parse.
        """
        try:
            return Outcome(
                ended_by=record["ended_by"],
                success=_parse_bool(record["success"]),
                length=int(record["length"]),
                collided=_parse_bool(record["collided"]),
                collision_steps=int(record["collision_steps"]),
                robot_collisions=int(record["robot_collisions"]),
                mean_per_step_reward=float(record["mean_per_step_reward"]),
            )
        except KeyError as err:
            raise ValueError(f"outcome metadata lacks key {err.args[0]!r}; it has {sorted(record)}") from None


def _encode_outcome(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)
    return str(value)


def _parse_bool(text: str) -> bool:
    if text not in ("true", "false"):
        raise ValueError(f"expected 'true' or 'false', got {text!r}")
    return text == "true"
