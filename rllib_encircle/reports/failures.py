"""How does a policy fail to encircle? Stalled on the circle with uneven gaps, still on the way, or slowly.

Runs one batch of episodes of one policy (a trained one, or ``scripted``) to the time limit and, over the
episodes that were never encircled, reports what blocked Definition 1 at the end:

- the share whose robots were all within ``radius_tolerance`` of the rho circle at the last step, and the
  share whose bearing-adjacent pairs were all within ``spacing_tolerance`` of d = 2 rho sin(pi / n);
- the median of the *worst error* (the larger of the worst radius error and the worst spacing error, m)
  at a few steps, and the median of its smallest value over the episode: a failure whose worst error stops
  falling well above the tolerance is a stall, not a team that needed a few more steps;
- the median smallest and largest angular gap between bearing-adjacent robots at the end, beside the even
  gap 360 / n degrees.

``encircle eval ... --report failures`` prints it, for the policy and task of the evaluation.

Usage:
    encircle eval --checkpoint rllib_encircle/pretrained/table3_best --robots 7 --target-speed 0.4 --report failures
    encircle eval --robots 7 --target-speed 0.4 --actions fine --scripted-param slot_rule=bisector --report failures
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rllib_encircle.evaluation import flatten_robots
from rllib_encircle.policies.base import Policy
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.reward import EDGE_SLACK, encircle_spacing
from rllib_encircle.sim.world import EncircleWorld

MAX_EPISODES = 10_000
"""Most episodes of one report: they run side by side, one world each."""
CHECKED_STEPS = (10, 20, 30, 40)
"""Steps (1-based) at which the failures' worst error is reported, beside the last one."""


@dataclass(frozen=True)
class FailureModes:
    """What the E episodes of one batch ended with; the medians are over the F failed episodes (NaN if none).

    Attributes:
        episodes: E.
        success: share of episodes encircled before the time limit.
        radius_ok: share of failures with every robot within the radius tolerance at the last step.
        spacing_ok: share of failures with every bearing-adjacent pair within the spacing tolerance then.
        worst_error: {step: median worst error (m) of the failures after that step}, CHECKED_STEPS and the last.
        best_worst_error: median over failures of the smallest worst error an episode reached.
        min_gap_deg, max_gap_deg: medians of a failure's smallest and largest angular gap at the end.
        even_gap_deg: 360 / n.
    """

    episodes: int
    success: float
    radius_ok: float
    spacing_ok: float
    worst_error: dict[int, float]
    best_worst_error: float
    min_gap_deg: float
    max_gap_deg: float
    even_gap_deg: float


def _median(values: np.ndarray) -> float:
    return float(np.median(values)) if values.size else float("nan")


def _share(mask: np.ndarray) -> float:
    return float(mask.mean()) if mask.size else float("nan")


def _errors(world: EncircleWorld, config: EnvConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(B,) worst radius error, (B,) worst spacing error (m) and (B, N) bearing gaps (rad, NaN past the team)."""
    state, geom = world.state, world.geometry  # the geometry the step computed for its reward
    spacing = encircle_spacing(state.n_active, config)  # (B,)
    radius_error = np.where(state.robot_active, np.abs(geom.target_dist - config.encircle_radius), 0.0).max(1)
    pair_error = np.where(geom.pair_valid, np.abs(np.nan_to_num(geom.pair_dist) - spacing[:, None]), 0.0)
    return radius_error, pair_error.max(1), np.where(geom.pair_valid, geom.gap, np.nan)


def failure_modes(policy: Policy, config: EnvConfig, episodes: int = 200, seed: int = 0) -> FailureModes:
    """Run ``episodes`` worlds of ``config`` for ``config.max_steps`` steps (no resets) and describe the failures.

    A world stops acting once encircled; the others act until the time limit.
    """
    world = EncircleWorld(config, num_worlds=episodes, seed=seed)
    obs = world.reset()
    done = np.zeros(episodes, bool)
    best = np.full(episodes, np.inf)
    worst_at: dict[int, np.ndarray] = {}
    for step in range(1, config.max_steps + 1):
        rows = world.state.robot_active & ~done[:, None]  # (B, N) robots that still act
        actions = np.zeros(rows.shape, np.int64)
        if rows.any():
            actions[rows] = policy.compute_actions(flatten_robots(obs, rows))
        result = world.step(actions)
        obs = result.obs
        radius_error, spacing_error, gaps = _errors(world, config)
        worst = np.maximum(radius_error, spacing_error)
        best = np.where(done, best, np.minimum(best, worst))
        if step in CHECKED_STEPS or step == config.max_steps:
            worst_at[step] = worst.copy()
        done |= result.terminated
    failed = ~done
    gaps_deg = np.degrees(gaps[failed])  # (F, N)
    return FailureModes(
        episodes=episodes,
        success=float(done.mean()),
        radius_ok=_share(radius_error[failed] <= config.radius_tolerance + EDGE_SLACK),
        spacing_ok=_share(spacing_error[failed] <= config.spacing_tolerance + EDGE_SLACK),
        worst_error={step: _median(values[failed]) for step, values in worst_at.items()},
        best_worst_error=_median(best[failed]),
        min_gap_deg=_median(np.nanmin(gaps_deg, axis=1)) if failed.any() else float("nan"),
        max_gap_deg=_median(np.nanmax(gaps_deg, axis=1)) if failed.any() else float("nan"),
        even_gap_deg=360.0 / config.n_robots,
    )


def format_modes(modes: FailureModes, config: EnvConfig) -> str:
    """The report's lines."""
    failures = round((1.0 - modes.success) * modes.episodes)
    lines = [f"S% {100 * modes.success:.1f} of {modes.episodes} episodes; {failures} failed"]
    if failures:
        lines += [
            f"failures at the last step: radius within {config.radius_tolerance} m {100 * modes.radius_ok:.1f} %,"
            f" spacing within {config.spacing_tolerance} m {100 * modes.spacing_ok:.1f} %",
            "median worst error (m) of the failures after step "
            + ", ".join(f"{step}: {err:.3f}" for step, err in modes.worst_error.items()),
            f"median smallest worst error over an episode: {modes.best_worst_error:.3f} m",
            f"median angular gaps at the end: smallest {modes.min_gap_deg:.0f}, largest {modes.max_gap_deg:.0f}"
            f" degrees (even: {modes.even_gap_deg:.1f})",
        ]
    return "\n".join(lines)
