"""Episode rollouts as MCAP files for Foxglove: write, read back, validate, render.

Layers, each one module:

- ``schema``: topics, schemas, the simulation clock, our protobuf messages;
- ``metadata``: who wrote an episode, its config and its outcome, as MCAP metadata; file names;
- ``scene``: one world's state as a ``foxglove.SceneUpdate``;
- ``metrics``: one step's numbers as an ``encircle.EpisodeMetrics`` message;
- ``writer``: :class:`EpisodeRecorder`, step by step, with ``.part`` files renamed on completion;
- ``reader``: :func:`read_episode` decodes a file and rebuilds its world states;
- ``check``: :func:`check_file` validates a file (what ``encircle mcap info`` prints);
- ``replay``: PNG strips and GIFs of a file without Foxglove (``encircle mcap render``).
"""

from __future__ import annotations

from rllib_encircle.episode_log.metadata import EpisodeMeta, Outcome
from rllib_encircle.episode_log.reader import Episode, read_episode
from rllib_encircle.episode_log.writer import PART_SUFFIX, EpisodeRecorder

__all__ = ["PART_SUFFIX", "Episode", "EpisodeMeta", "EpisodeRecorder", "Outcome", "read_episode"]
