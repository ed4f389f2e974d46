"""Pictures of an episode file without Foxglove: one frame, a PNG strip of frames, a GIF, or the trajectory.

Frames are :func:`rllib_encircle.render.render_frame` of the world states rebuilt from the file
(:meth:`~rllib_encircle.episode_log.reader.Episode.states`), so they look like ``encircle eval
--render`` pictures; the trajectory picture is :func:`~rllib_encircle.render.render_trajectory` itself.
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from rllib_encircle.episode_log.reader import Episode
from rllib_encircle.render import render_frame, render_trajectory

LABEL_BAND = 18
"""Pixels of white band under each strip frame for its label."""
GAP_PX = 4
"""White pixels between strip frames."""


def strip_steps(total_states: int, frames: int) -> list[int]:
    """Which states a strip shows: ``frames`` evenly spaced indices, first and last included.

    Example:
        >>> strip_steps(51, 6)
        [0, 10, 20, 30, 40, 50]
        >>> strip_steps(3, 6)
        [0, 1, 2]
    """
    if frames < 1:
        raise ValueError(f"frames={frames!r} is out of range [1, inf)")
    if frames == 1:
        return [total_states - 1]
    return sorted({int(round(x)) for x in np.linspace(0, total_states - 1, frames)})


def _label(episode: Episode, index: int) -> str:
    metrics = episode.metrics[index]
    return f"step {metrics.step}" + ("  encircled" if metrics.encircled else "")


def _save_atomically(image: Image.Image, path: Path, **options: object) -> None:
    """Save via a temporary file in the same folder and ``os.replace``: no half-written picture."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    try:
        image.save(tmp, format=path.suffix.lstrip(".").upper().replace("JPG", "JPEG"), **options)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def render_strip(episode: Episode, path: str | os.PathLike[str], frames: int = 6, size_px: int = 256) -> list[int]:
    """Save ``frames`` evenly spaced frames side by side, each labelled with its step, as a PNG.

    Returns:
        The state indices shown.
    """
    steps = strip_steps(len(episode.scenes), frames)
    states = episode.states()
    width = len(steps) * size_px + (len(steps) - 1) * GAP_PX
    strip = Image.new("RGB", (width, size_px + LABEL_BAND), "white")
    draw = ImageDraw.Draw(strip)
    for column, index in enumerate(steps):
        left = column * (size_px + GAP_PX)
        strip.paste(Image.fromarray(render_frame(states[index], episode.config, size_px=size_px)), (left, 0))
        draw.text((left + 4, size_px + 3), _label(episode, index), fill="black")
    _save_atomically(strip, Path(path))
    return steps


def render_png(episode: Episode, path: str | os.PathLike[str], index: int = -1, size_px: int = 512) -> int:
    """Save one state (default the last: how the episode ended), labelled with its step, as a PNG.

    Returns:
        The state index shown, in [0, number of states).

    Raises:
        IndexError: ``index`` is outside the episode's states (negative counts from the end).
    """
    total = len(episode.scenes)
    if not -total <= index < total:
        raise IndexError(f"state {index} is out of range [0, {total - 1}]")
    index %= total
    image = Image.fromarray(render_frame(episode.states()[index], episode.config, size_px=size_px))
    ImageDraw.Draw(image).text((6, 6), _label(episode, index), fill="black")
    _save_atomically(image, Path(path))
    return index


def render_gif(episode: Episode, path: str | os.PathLike[str], size_px: int = 384, fps: float | None = None) -> int:
    """Save every step as one GIF frame (labelled), looping; ``fps`` defaults to real time (1 / dt).

    Returns:
        The number of frames.
    """
    fps = 1.0 / episode.config.dt if fps is None else fps
    if not fps > 0:
        raise ValueError(f"fps={fps!r} is out of range (0, inf)")
    frames = []
    for index, state in enumerate(episode.states()):
        image = Image.fromarray(render_frame(state, episode.config, size_px=size_px))
        ImageDraw.Draw(image).text((6, 6), _label(episode, index), fill="black")
        frames.append(image)
    _save_atomically(frames[0], Path(path), save_all=True, append_images=frames[1:], duration=1000.0 / fps, loop=0)
    return len(frames)


def render_episode_trajectory(episode: Episode, path: str | os.PathLike[str], size_px: int = 768) -> None:
    """Save the trails and final layout as ``encircle eval --render`` does."""
    render_trajectory(episode.states(), episode.config, str(path), size_px=size_px)
