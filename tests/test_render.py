"""Tests of the top-down renderer: sizes, colours at known places, edges, the rho circle, PNG output."""

from __future__ import annotations

import dataclasses
import os

import matplotlib.image as mpimg
import numpy as np
import pytest
from matplotlib import _pylab_helpers
from matplotlib.figure import Figure

from rllib_encircle.render import render_frame, render_trajectory, trajectory_title, world_to_pixel
from rllib_encircle.sim import EncircleWorld, EnvConfig, WorldState

SIZE = 512


def config_for(state: WorldState, **changes: object) -> EnvConfig:
    """A config matching a hand-built one-world state."""
    return EnvConfig(
        n_robots=int(state.n_active[0]),
        max_robots=state.robot_pos.shape[1],
        n_obstacles=int(state.obstacle_active[0].sum()),
        max_obstacles=state.obstacle_pos.shape[1],
        **changes,
    )


def pixel(frame: np.ndarray, xy: tuple[float, float], config: EnvConfig) -> np.ndarray:
    """The (3,) int RGB of the pixel under world point ``xy``."""
    row, col = world_to_pixel(np.asarray(xy), config, frame.shape[0]).astype(int)
    return frame[row, col].astype(int)


def is_green(rgb: np.ndarray) -> bool:
    return bool(rgb[1] > 120 and rgb[0] < 100 and rgb[2] < 100)


def is_red(rgb: np.ndarray) -> bool:
    return bool(rgb[0] > 170 and rgb[1] < 90 and rgb[2] < 90)


def is_black(rgb: np.ndarray) -> bool:
    return bool(rgb.max() < 40)


def is_white(rgb: np.ndarray) -> bool:
    return bool(rgb.min() > 245)


def blue_mask(frame: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels tinted by the blue edge colour (antialiased edges included)."""
    rgb = frame.astype(int)
    return (rgb[..., 2] - rgb[..., 0] > 50) & (rgb[..., 2] - rgb[..., 1] > 20)


@pytest.fixture
def layout() -> tuple[WorldState, EnvConfig]:
    """Two robots far apart (no edge), the target at the origin, one obstacle."""
    state = WorldState.from_layout([[0.5, 0.5], [-0.5, -0.5]], [0.0, 0.0], [[-0.5, 0.5]])
    return state, config_for(state)


@pytest.mark.parametrize("size_px", [512, 100, 257])
def test_frame_shape_and_dtype(layout: tuple[WorldState, EnvConfig], size_px: int) -> None:
    state, config = layout
    frame = render_frame(state, config, size_px=size_px)
    assert frame.shape == (size_px, size_px, 3), f"expected ({size_px}, {size_px}, 3), got {frame.shape}"
    assert frame.dtype == np.uint8, f"expected uint8, got {frame.dtype}"


def test_colours_at_known_places(layout: tuple[WorldState, EnvConfig]) -> None:
    state, config = layout
    frame = render_frame(state, config, size_px=SIZE)
    assert is_green(pixel(frame, (0.5, 0.5), config)), f"robot pixel is {pixel(frame, (0.5, 0.5), config)}"
    assert is_green(pixel(frame, (-0.5, -0.5), config))
    assert is_red(pixel(frame, (0.0, 0.0), config)), f"target pixel is {pixel(frame, (0.0, 0.0), config)}"
    assert is_black(pixel(frame, (-0.5, 0.5), config)), f"obstacle pixel is {pixel(frame, (-0.5, 0.5), config)}"
    assert is_white(pixel(frame, (0.5, -0.5), config)), f"empty pixel is {pixel(frame, (0.5, -0.5), config)}"


def test_discs_have_their_true_radius(layout: tuple[WorldState, EnvConfig]) -> None:
    state, config = layout
    frame = render_frame(state, config, size_px=SIZE)
    r, o = config.robot_radius, config.obstacle_radius
    assert is_green(pixel(frame, (0.5 + 0.8 * r, 0.5), config)), "inside the robot's radius should be green"
    assert is_white(pixel(frame, (0.5 + 1.3 * r, 0.5), config)), "outside the robot's radius should be white"
    assert is_black(pixel(frame, (-0.5, 0.5 - 0.8 * o), config)), "inside the obstacle's radius should be black"
    assert is_white(pixel(frame, (-0.5, 0.5 - 1.2 * o), config)), "outside the obstacle's radius should be white"


def test_arena_frame_is_on_the_boundary(layout: tuple[WorldState, EnvConfig]) -> None:
    state, config = layout
    frame = render_frame(state, config, size_px=SIZE)
    a = config.arena_half_size
    for xy in [(-a, 0.3), (a, 0.3), (0.3, -a), (0.3, a)]:
        row, col = world_to_pixel(np.asarray(xy), config, SIZE).astype(int)
        patch = frame[row - 1 : row + 2, col - 1 : col + 2].astype(int)  # 3x3 around the boundary
        assert patch.min() < 80, f"expected the dark arena frame at {xy}, darkest there is {patch.min()}"
    assert is_white(pixel(frame, (a * 0.95, 0.3), config)), "just inside the frame should be white"


def test_inactive_entities_are_not_drawn() -> None:
    state = WorldState.from_layout([[0.5, 0.5], [0.4, 0.5]], [0.0, 0.0], [[-0.5, 0.5]], max_robots=3, max_obstacles=2)
    state.robot_pos[0, 2] = [0.5, -0.3]  # inactive slot, 0.8 m from the active robots: would make edges
    state.obstacle_pos[0, 1] = [-0.5, -0.5]  # inactive slot
    config = config_for(state)
    frame = render_frame(state, config, size_px=SIZE)
    assert is_white(pixel(frame, (0.5, -0.3), config)), "an inactive robot must not be drawn"
    assert is_white(pixel(frame, (-0.5, -0.5), config)), "an inactive obstacle must not be drawn"
    assert not blue_mask(frame)[SIZE // 2 :].any(), "no edge may reach the inactive robot (lower half)"


def test_edges_only_between_robots_in_range() -> None:
    near = WorldState.from_layout([[0.3, 0.5], [-0.3, 0.5]], [0.0, -0.3])  # 0.6 m apart < comm range
    far = WorldState.from_layout([[0.6, 0.5], [-0.6, 0.5]], [0.0, -0.3])  # 1.2 m apart > comm range
    config = config_for(near)
    near_frame = render_frame(near, config, size_px=SIZE)
    far_frame = render_frame(far, config, size_px=SIZE)
    row, col = world_to_pixel(np.array([0.0, 0.5]), config, SIZE).astype(int)  # the edge's midpoint
    assert blue_mask(near_frame)[row - 1 : row + 2, col - 1 : col + 2].any(), "expected an edge at its midpoint"
    assert blue_mask(near_frame).sum() > 50, f"expected a blue line, found {blue_mask(near_frame).sum()} pixels"
    assert not blue_mask(far_frame).any(), f"expected no edge, found {blue_mask(far_frame).sum()} blue pixels"
    short = render_frame(far, config.replace(comm_range=1.5), size_px=SIZE)
    assert blue_mask(short).sum() > 50, "raising comm_range above 1.2 m should draw the edge"


def test_rho_circle_is_dashed() -> None:
    state = WorldState.from_layout([[0.7, 0.7], [-0.7, 0.7]], [0.0, -0.2])
    config = config_for(state)
    frame = render_frame(state, config, size_px=SIZE)
    rho = config.encircle_radius
    angles = np.linspace(0.0, 2.0 * np.pi, 720, endpoint=False)
    on = np.stack([np.cos(angles), np.sin(angles)], axis=1) * rho + state.target_pos[0]  # (720, 2)
    rows, cols = world_to_pixel(on, config, SIZE).astype(int).T
    rgb = frame[rows, cols].astype(int)  # (720, 3)
    grey = (np.ptp(rgb, axis=1) < 20) & (rgb.max(axis=1) < 235)
    white = rgb.min(axis=1) > 245
    assert grey.mean() > 0.25, f"expected the circle drawn along rho, grey on {grey.mean():.0%} of it"
    assert white.mean() > 0.1, f"expected gaps in a dashed circle, white on {white.mean():.0%} of it"
    centre = state.target_pos[0]
    rows, cols = world_to_pixel((on - centre) * 1.2 + centre, config, SIZE).astype(int).T
    assert (frame[rows, cols].min(axis=1) > 245).all(), "nothing should be drawn at 1.2 rho"


def test_world_index_and_determinism() -> None:
    a = WorldState.from_layout([[0.5, 0.5], [-0.5, -0.5]], [0.0, 0.0])
    b = WorldState.from_layout([[0.2, -0.6], [0.6, 0.1]], [-0.4, 0.3])
    both = WorldState(
        **{f.name: np.concatenate([getattr(a, f.name), getattr(b, f.name)]) for f in dataclasses.fields(a)}
    )
    config = config_for(a)
    first = render_frame(both, config, world_index=1, size_px=128)
    np.testing.assert_array_equal(first, render_frame(b, config, size_px=128), "world_index=1 should draw b")
    np.testing.assert_array_equal(first, render_frame(both, config, world_index=1, size_px=128), "not deterministic")
    with pytest.raises(ValueError, match="world_index"):
        render_frame(both, config, world_index=2)
    with pytest.raises(ValueError, match="size_px"):
        render_frame(both, config, size_px=4)


def test_no_figure_leaks_into_pyplot(layout: tuple[WorldState, EnvConfig], tmp_path: os.PathLike) -> None:
    state, config = layout
    before = _pylab_helpers.Gcf.get_num_fig_managers()
    render_frame(state, config, size_px=64)
    render_trajectory([state, state], config, os.path.join(tmp_path, "t.png"), size_px=64)
    assert _pylab_helpers.Gcf.get_num_fig_managers() == before, "render registered a pyplot figure"


def rollout(steps: int = 12) -> tuple[list[WorldState], EnvConfig]:
    config = EnvConfig(n_robots=4, n_obstacles=2, target_speed=0.4)
    world = EncircleWorld(config, num_worlds=2, seed=3)
    world.reset()
    rng = np.random.default_rng(0)
    states = [world.state.copy()]
    for _ in range(steps):
        world.step(rng.integers(0, config.n_actions, size=(2, config.max_robots)))
        states.append(world.state.copy())
    return states, config


@pytest.mark.parametrize("size_px", [768, 300])
def test_trajectory_png_is_written_and_readable(tmp_path: os.PathLike, size_px: int) -> None:
    states, config = rollout()
    path = os.path.join(tmp_path, "episode.png")
    render_trajectory(states, config, path, world_index=1, size_px=size_px)
    image = mpimg.imread(path)
    assert image.shape[:2] == (size_px, size_px), f"expected {size_px}x{size_px}, got {image.shape}"
    assert os.listdir(tmp_path) == ["episode.png"], f"temporary files left behind: {os.listdir(tmp_path)}"
    # trails: many more green-tinted pixels than the final discs alone cover
    rgb = (image[..., :3] * 255).astype(int)
    assert ((rgb[..., 1] - rgb[..., 0] > 30) & (rgb[..., 1] - rgb[..., 2] > 30)).sum() > 200


def test_trajectory_write_is_atomic(tmp_path: os.PathLike, monkeypatch: pytest.MonkeyPatch) -> None:
    states, config = rollout(3)
    path = os.path.join(tmp_path, "episode.png")
    with open(path, "wb") as handle:
        handle.write(b"old")

    def broken_savefig(self: Figure, fname: object, **kwargs: object) -> None:
        fname.write(b"\x89PNG half")  # type: ignore[union-attr]
        raise KeyboardInterrupt

    monkeypatch.setattr(Figure, "savefig", broken_savefig)
    with pytest.raises(KeyboardInterrupt):
        render_trajectory(states, config, path)
    with open(path, "rb") as handle:
        assert handle.read() == b"old", "an interrupted write must leave the old file untouched"
    assert os.listdir(tmp_path) == ["episode.png"], f"temporary files left behind: {os.listdir(tmp_path)}"


def test_trajectory_title() -> None:
    rho = 0.24
    ring = [[rho, 0.0], [0.0, rho], [-rho, 0.0], [0.0, -rho]]  # adjacent chords 2 rho sin(pi/4): encircled
    state = WorldState.from_layout(ring, [0.0, 0.0])
    state.steps[0] = 17
    config = config_for(state)
    assert trajectory_title(state, config) == "step 17  |  n = 4 robots  |  encircled"
    state.robot_pos[0, 0] = [0.5, 0.0]
    assert trajectory_title(state, config) == "step 17  |  n = 4 robots  |  not encircled"
    with pytest.raises(ValueError, match="empty"):
        render_trajectory([], config, "unused.png")
