"""The ceiling of collision-free success: in how many layouts can n robots encircle without any contact at all?

Definition 1 asks every robot within ``radius_tolerance`` of the rho circle and every bearing-adjacent pair
within ``spacing_tolerance`` of d = 2 rho sin(pi/n). An obstacle whose centre lies near the circle can make
every such configuration touch it: at n = 8, a 0.1 m obstacle centred 0.2 m from the target leaves no room.
:func:`contact_free_ring` searches the configurations exactly, on a grid of bearings and radii, by dynamic
programming over the robots in bearing order; :func:`layout_ceiling` counts over fresh layouts. The search
ignores how the robots get there (time, other robots on the way), so it bounds collision-free S% from above.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.geometry import obstacle_on_circle
from rllib_encircle.sim.world import EncircleWorld

ANGLE_STEP_DEG = 1.0
"""Bearing grid of the search (degrees)."""
RADIUS_STEPS = 9
"""Radii of the search, evenly over the rho circle's tolerance band."""


@dataclass(frozen=True)
class RingGrid:
    """The search grid for n robots: radii (R,) and, per pair of radii (a, b), the range of bearing steps
    [lo, hi] (grid units, hi < lo: none) whose chord lies within the spacing tolerance of d."""

    n: int
    radii: np.ndarray
    steps: np.ndarray  # (R, R, 2) int

    @classmethod
    def build(cls, n: int, config: EnvConfig) -> RingGrid:
        """The grid for team size ``n`` under ``config``'s radius, tolerances and robot size."""
        rho = config.encircle_radius
        radii = np.linspace(rho - config.radius_tolerance, rho + config.radius_tolerance, RADIUS_STEPS)
        d = 2.0 * rho * np.sin(np.pi / n)
        low, high = max(d - config.spacing_tolerance, 2.0 * config.robot_radius), d + config.spacing_tolerance
        turn = np.deg2rad(np.arange(1, int(180 / ANGLE_STEP_DEG)) * ANGLE_STEP_DEG)  # (T,) below a half turn
        steps = np.zeros((RADIUS_STEPS, RADIUS_STEPS, 2), int)
        for a in range(RADIUS_STEPS):
            for b in range(RADIUS_STEPS):
                chord = np.sqrt(radii[a] ** 2 + radii[b] ** 2 - 2.0 * radii[a] * radii[b] * np.cos(turn))
                ok = np.nonzero((chord >= low) & (chord <= high))[0]
                steps[a, b] = (ok.min() + 1, ok.max() + 1) if len(ok) else (1, 0)
        return cls(n=n, radii=radii, steps=steps)


def _free_cells(target: np.ndarray, obstacles: np.ndarray, grid: RingGrid, config: EnvConfig) -> np.ndarray:
    """(T, R) bool: a robot at bearing t, radius r around ``target`` (2,) touches none of ``obstacles`` (M, 2)."""
    bearing = np.deg2rad(np.arange(int(round(360 / ANGLE_STEP_DEG))) * ANGLE_STEP_DEG)  # (T,)
    x = target[0] + grid.radii[None, :] * np.cos(bearing)[:, None]  # (T, R)
    y = target[1] + grid.radii[None, :] * np.sin(bearing)[:, None]
    free = np.ones(x.shape, bool)
    for ox, oy in obstacles:
        free &= np.hypot(x - ox, y - oy) >= config.robot_radius + config.obstacle_radius
    return free


def _advance(reach: np.ndarray, grid: RingGrid) -> np.ndarray:
    """(S, 2T, R) cells one more robot can stand on, counter-clockwise after any cell of ``reach`` (S, 2T, R)."""
    s, cells, _ = reach.shape
    total = np.concatenate([np.zeros((s, 1, RADIUS_STEPS), np.int32), np.cumsum(reach, axis=1, dtype=np.int32)], 1)
    index = np.arange(cells)
    out = np.zeros_like(reach)
    for a in range(RADIUS_STEPS):
        for b in range(RADIUS_STEPS):
            lo, hi = grid.steps[a, b]
            if hi < lo:
                continue
            top, bottom = np.clip(index - lo + 1, 0, cells), np.clip(index - hi, 0, cells)
            out[:, :, b] |= (total[:, top, a] - total[:, bottom, a]) > 0  # any reach[t - hi .. t - lo, a]
    return out


def _clear_even_ring(free: np.ndarray, grid: RingGrid) -> tuple[np.ndarray, int] | None:
    """(n,) bearings (rad) and the radius index of an even ring (bearings rounded to the grid) whose n cells are
    all ``free`` (T, R), at some turn and one radius; else None."""
    turn = free.shape[0]
    spread = np.round(np.arange(grid.n) * turn / grid.n).astype(int)  # (n,) cells of an even ring at turn 0
    ring = (spread[None, :] + np.arange(int(np.ceil(turn / grid.n)))[:, None]) % turn  # (P, n) every turn
    r_mid = RADIUS_STEPS // 2
    for r in (r_mid, *range(RADIUS_STEPS)):
        clear = free[ring, r].all(axis=1)  # (P,)
        if clear.any():
            return np.deg2rad(ring[int(np.argmax(clear))] * ANGLE_STEP_DEG), r
    return None


def contact_free_ring(
    target: np.ndarray, obstacles: np.ndarray, grid: RingGrid, config: EnvConfig
) -> np.ndarray | None:
    """(n, 2) positions of n robots that encircle ``target`` (2,) by Definition 1 while touching none of the
    ``obstacles`` (M, 2) (nor each other), or None when the grid holds no such ring.

    Robots are placed counter-clockwise, each a chord within tolerance after the last, over exactly one turn.
    The first robot can be sought among bearings below the widest allowed step only: some robot of every ring
    stands there.
    """
    free = _free_cells(target, obstacles, grid, config)  # (T, R)
    turn = free.shape[0]
    even = _clear_even_ring(free, grid)
    if even is not None:  # most layouts: some turn of an even ring at one radius touches nothing
        bearing, r = even
        return target[None, :] + grid.radii[r] * np.stack([np.cos(bearing), np.sin(bearing)], axis=1)
    widest = int(grid.steps[..., 1].max())
    starts = [(t, r) for t in range(widest + 1) for r in range(RADIUS_STEPS) if free[t, r]]
    if not starts:
        return None
    both = np.concatenate([free, free], axis=0)[None]  # (1, 2T, R): bearings over two turns
    reach = np.zeros((len(starts), 2 * turn, RADIUS_STEPS), bool)
    for i, (t, r) in enumerate(starts):
        reach[i, t, r] = True
    layers = [reach]
    for _ in range(grid.n):
        reach = _advance(reach, grid) & both
        layers.append(reach)
    first_t, first_r = np.array(starts).T
    closed = np.nonzero(reach[np.arange(len(starts)), first_t + turn, first_r])[0]
    if not len(closed):
        return None
    start = int(closed[0])
    cells = [(int(first_t[start]) + turn, int(first_r[start]))]
    for k in range(grid.n - 1, 0, -1):  # walk back: a cell of layer k from which the next one is one step
        t_next, r_next = cells[-1]
        for t, r in zip(*np.nonzero(layers[k][start]), strict=True):
            lo, hi = grid.steps[r, r_next]
            if lo <= t_next - t <= hi:
                cells.append((int(t), int(r)))
                break
    bearing = np.deg2rad(np.array([t for t, _ in cells[1:]] + [cells[0][0] - turn]) * ANGLE_STEP_DEG)
    radius = grid.radii[[r for _, r in cells[1:]] + [cells[0][1]]]
    return target[None, :] + radius[:, None] * np.stack([np.cos(bearing), np.sin(bearing)], axis=1)


@dataclass(frozen=True)
class Ceiling:
    """How many of ``layouts`` fresh layouts admit a contact-free encirclement, overall and among those with
    an obstacle on the circle (``sim.geometry.obstacle_on_circle``)."""

    layouts: int
    possible: int
    on_circle: int
    possible_on_circle: int

    def as_dict(self) -> dict[str, float | int]:
        """Counts and shares, for JSON."""
        return {
            "layouts": self.layouts,
            "contact_free_possible_rate": self.possible / self.layouts,
            "obstacle_on_circle_rate": self.on_circle / self.layouts,
            "contact_free_possible_on_circle_rate": self.possible_on_circle / max(self.on_circle, 1),
        }


def layout_ceiling(config: EnvConfig, layouts: int, seed: int) -> Ceiling:
    """Draw ``layouts`` start layouts of ``config``'s task from the simulator seeded ``seed`` and count those
    in which a contact-free encirclement exists (where the target stands at the start)."""
    world = EncircleWorld(config, num_worlds=layouts, seed=seed)
    world.reset()
    state = world.state
    grid = RingGrid.build(config.n_robots, config)
    on_circle = obstacle_on_circle(state, config)  # (B,)
    possible = np.array(
        [
            contact_free_ring(state.target_pos[b], state.obstacle_pos[b][state.obstacle_active[b]], grid, config)
            is not None
            for b in range(layouts)
        ]
    )
    return Ceiling(layouts, int(possible.sum()), int(on_circle.sum()), int((possible & on_circle).sum()))
