"""Top-down pictures of the encirclement task, like the paper's Fig. 6 (matplotlib Agg, no pyplot).

Green discs are the robots, the red disc is the target, black discs are obstacles, blue lines are
communication edges (robots closer than ``comm_range``) and the dashed grey circle is the rho circle
of Definition 1 around the target. Every call builds its own ``Figure``, so nothing is shared between
calls or threads and no figure leaks into pyplot's global registry.

Example:
    >>> from rllib_encircle.sim import EnvConfig, WorldState
    >>> state = WorldState.from_layout([[0.3, 0.0], [-0.3, 0.0]], [0.0, 0.0], [[0.0, 0.6]])
    >>> frame = render_frame(state, EnvConfig(n_robots=2, n_obstacles=1), size_px=128)
    >>> frame.shape, frame.dtype.name
    ((128, 128, 3), 'uint8')
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from rllib_encircle.colours import (
    ARENA_COLOUR,
    BACKGROUND,
    EDGE_COLOUR,
    OBSTACLE_COLOUR,
    RHO_COLOUR,
    ROBOT_COLOUR,
    TARGET_COLOUR,
)
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.geometry import team_geometry
from rllib_encircle.sim.reward import encircled
from rllib_encircle.sim.state import WorldState

VIEW_PAD = 0.05
"""Space shown outside the arena on each side, as a fraction of ``arena_half_size``."""
FIGURE_INCHES = 8.0
"""Figures are this many inches wide with dpi = size_px / 8, so the pixel size is exact (no rounding)
and line widths in points scale with the picture (1 pt = size_px / 576 px)."""
MIN_SIZE_PX = 16
TRAJECTORY_TITLE_FRACTION = 0.07
"""Share of the trajectory picture's height kept free above the arena for the title."""


def _check_size(size_px: int) -> None:
    if isinstance(size_px, bool) or not isinstance(size_px, (int, np.integer)) or size_px < MIN_SIZE_PX:
        raise ValueError(f"size_px={size_px!r} is out of range [{MIN_SIZE_PX}, inf) (an integer)")


def _one_world(state: WorldState, world_index: int) -> WorldState:
    """World ``world_index`` of ``state`` as a B = 1 state; a bad index raises ``ValueError``."""
    if not isinstance(world_index, (int, np.integer)) or not 0 <= world_index < state.num_worlds:
        raise ValueError(f"world_index={world_index!r} is out of range [0, {state.num_worlds - 1}]")
    return state.select(int(world_index))


def _view_half_size(config: EnvConfig) -> float:
    """Half the side of the square of world shown (the arena plus a margin)."""
    return config.arena_half_size * (1.0 + VIEW_PAD)


def world_to_pixel(points: np.ndarray, config: EnvConfig, size_px: int = 512) -> np.ndarray:
    """Where world points land in a :func:`render_frame` picture.

    Args:
        points: (..., 2) world coordinates (m).
        config: the config the frame is drawn with.
        size_px: the frame's side in pixels.

    Returns:
        (..., 2) float [row, column] pixel coordinates (row 0 at the top; ``int(...)`` gives the pixel).
    """
    points = np.asarray(points, dtype=float)
    half = _view_half_size(config)
    scale = size_px / (2.0 * half)
    col = (points[..., 0] + half) * scale
    row = (half - points[..., 1]) * scale
    return np.stack([row, col], axis=-1)


def _new_figure(width_px: int, height_px: int) -> tuple[Figure, FigureCanvasAgg]:
    """A private figure exactly ``width_px`` x ``height_px`` pixels with an Agg canvas."""
    dpi = width_px / FIGURE_INCHES  # exact: FIGURE_INCHES is a power of two
    fig = Figure(figsize=(FIGURE_INCHES, height_px / dpi), dpi=dpi, facecolor=BACKGROUND)
    return fig, FigureCanvasAgg(fig)


def _prepare_axes(ax: Axes, config: EnvConfig) -> None:
    """Square, axis-free view of the arena with a frame drawn on the arena's boundary."""
    half = _view_half_size(config)
    ax.set_xlim(-half, half)
    ax.set_ylim(-half, half)
    ax.set_aspect("equal", adjustable="box")
    ax.set_axis_off()
    a = config.arena_half_size
    ax.add_patch(Rectangle((-a, -a), 2 * a, 2 * a, fill=False, edgecolor=ARENA_COLOUR, linewidth=1.5, zorder=0))


def _draw_world(ax: Axes, world: WorldState, config: EnvConfig) -> None:
    """Robots, target, obstacles, communication edges and the dashed rho circle of one world (B = 1)."""
    robots = world.robot_pos[0][world.robot_active[0]]  # (n, 2)
    obstacles = world.obstacle_pos[0][world.obstacle_active[0]]  # (m, 2)
    target = world.target_pos[0]  # (2,)

    ax.add_patch(
        Circle(
            tuple(target),
            config.encircle_radius,
            fill=False,
            edgecolor=RHO_COLOUR,
            linestyle=(0, (4, 3)),
            linewidth=1.2,
            zorder=1,
        )
    )
    comm = team_geometry(world, config).comm[0]  # (N, N), False for inactive slots
    i, j = np.nonzero(np.triu(comm, k=1))
    if len(i):
        segments = np.stack([world.robot_pos[0, i], world.robot_pos[0, j]], axis=1)  # (E, 2, 2)
        ax.add_collection(LineCollection(list(segments), colors=EDGE_COLOUR, linewidths=1.2, zorder=2))
    discs = [
        (obstacles, config.obstacle_radius, OBSTACLE_COLOUR, 3),
        (target[None], config.target_radius, TARGET_COLOUR, 4),
        (robots, config.robot_radius, ROBOT_COLOUR, 5),
    ]
    for centres, radius, colour, z in discs:
        if len(centres):
            patches = [Circle(tuple(c), radius) for c in centres]
            ax.add_collection(PatchCollection(patches, facecolor=colour, edgecolor="none", zorder=z))


def render_frame(state: WorldState, config: EnvConfig, world_index: int = 0, size_px: int = 512) -> np.ndarray:
    """A top-down picture of one world, like the paper's Fig. 6.

    Args:
        state: B worlds.
        config: the task's constants (radii, arena, rho, communication range).
        world_index: which of the B worlds to draw.
        size_px: side of the square picture in pixels; map world points with :func:`world_to_pixel`.

    Returns:
        (size_px, size_px, 3) uint8 RGB picture.
    """
    _check_size(size_px)
    world = _one_world(state, world_index)
    fig, canvas = _new_figure(size_px, size_px)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    _prepare_axes(ax, config)
    _draw_world(ax, world, config)
    canvas.draw()
    frame = np.asarray(canvas.buffer_rgba())[..., :3].copy()  # (H, W, 4) -> (H, W, 3)
    if frame.shape != (size_px, size_px, 3):
        raise AssertionError(f"expected a ({size_px}, {size_px}, 3) frame, got {frame.shape}")
    return frame


def _fading_colours(colour: str, count: int, low: float = 0.15) -> np.ndarray:
    """(count, 4) RGBA of ``colour`` with alpha rising from ``low`` to 1 (old to recent)."""
    rgba = np.tile(to_rgba(colour), (count, 1))
    rgba[:, 3] = np.linspace(low, 1.0, count) if count > 1 else 1.0
    return rgba


def _draw_trails(ax: Axes, states: Sequence[WorldState], world_index: int) -> None:
    """Fading green trails of the final state's active robots and the target's red path."""
    active = states[-1].robot_active[world_index]  # (N,)
    robot_path = np.stack([s.robot_pos[world_index] for s in states])[:, active]  # (T, n, 2)
    target_path = np.stack([s.target_pos[world_index] for s in states])  # (T, 2)
    steps, n = robot_path.shape[:2]
    if steps < 2:
        return
    # (T, n, 2) -> (T-1, n, 2, 2) segments between consecutive steps -> ((T-1) * n, 2, 2)
    segments = np.stack([robot_path[:-1], robot_path[1:]], axis=2).reshape(-1, 2, 2)
    colours = np.repeat(_fading_colours(ROBOT_COLOUR, steps - 1), n, axis=0)  # time-major, like segments
    ax.add_collection(LineCollection(list(segments), colors=colours, linewidths=1.0, zorder=1.5))
    start = robot_path[0]  # (n, 2)
    ax.plot(start[:, 0], start[:, 1], "o", markersize=3, markerfacecolor="none", color=ROBOT_COLOUR, zorder=1.5)
    ax.plot(target_path[:, 0], target_path[:, 1], "-", color=TARGET_COLOUR, linewidth=1.2, alpha=0.8, zorder=1.6)
    ax.plot(target_path[0, 0], target_path[0, 1], "x", color=TARGET_COLOUR, markersize=5, zorder=1.6)


def _write_atomically(fig: Figure, path: str) -> None:
    """Save ``fig`` as a PNG at ``path`` via a temporary file in the same folder and ``os.replace``."""
    folder = os.path.dirname(os.path.abspath(path))
    tmp = os.path.join(folder, f".{os.path.basename(path)}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    # os.open with 0o666 honours the umask, as a plain open() would; O_EXCL refuses an existing file.
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb") as handle:
            fig.savefig(handle, format="png", facecolor=BACKGROUND)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def trajectory_title(state: WorldState, config: EnvConfig, world_index: int = 0) -> str:
    """The trajectory picture's title: step count, team size and whether the state is encircled.

    Example:
        >>> state = WorldState.from_layout([[0.24, 0.0], [-0.24, 0.0]], [0.0, 0.0])
        >>> trajectory_title(state, EnvConfig(n_robots=2, n_obstacles=0))
        'step 0  |  n = 2 robots  |  encircled'
    """
    world = _one_world(state, world_index)
    done = bool(encircled(world, team_geometry(world, config), config)[0])
    steps, n = int(world.steps[0]), int(world.n_active[0])
    return f"step {steps}  |  n = {n} robots  |  {'encircled' if done else 'not encircled'}"


def render_trajectory(
    states: Sequence[WorldState],
    config: EnvConfig,
    path: str,
    world_index: int = 0,
    *,
    size_px: int = 768,
) -> None:
    """Save a PNG of a whole episode of one world: trails, the target's path and the final layout.

    The final state is drawn as in :func:`render_frame` (discs, communication edges, dashed rho
    circle at the final target position); the title gives the step count, the team size and whether
    the final state is encircled (Definition 1). The file is written atomically.

    Args:
        states: the episode's states in order, each of B worlds (e.g. the state after reset and
            after every step).
        config: the task's constants.
        path: where to write the PNG (its folder must exist).
        world_index: which of the B worlds to draw.
        size_px: side of the square picture in pixels.
    """
    _check_size(size_px)
    if len(states) == 0:
        raise ValueError("states is empty; expected at least one WorldState")
    final = _one_world(states[-1], world_index)
    for t, s in enumerate(states):
        if s.num_worlds != states[-1].num_worlds:
            raise ValueError(f"states[{t}] has {s.num_worlds} worlds, the final state {states[-1].num_worlds}")
    fig, _ = _new_figure(size_px, size_px)
    top = 1.0 - TRAJECTORY_TITLE_FRACTION
    ax = fig.add_axes((0.0, 0.0, 1.0, top))
    _prepare_axes(ax, config)
    _draw_trails(ax, states, int(world_index))
    _draw_world(ax, final, config)
    title = trajectory_title(final, config)
    fig.text(0.5, 1.0 - TRAJECTORY_TITLE_FRACTION / 2, title, ha="center", va="center", fontsize=12)
    _write_atomically(fig, path)
