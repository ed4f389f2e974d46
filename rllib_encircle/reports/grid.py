"""One policy tested, without fine-tuning, on a grid of tasks beside the paper's figures (``encircle results grid``).

The paper's Table II grid is its moving curriculum's tasks: n = 2 ... 8 robots at v_T = 0.2, 0.4, 0.6 with
m = 2 obstacles, each stage's S% beside ours. Its Table III grid tests a policy trained at n = 5, m = 2,
v_T = 0.4 on n = 3 ... 7 and m = 2, 3, 4 at v_T = 0.4. Each cell is one :func:`~rllib_encircle.evaluation.evaluate`
run, what ``encircle eval --robots N --obstacles M --target-speed V --episodes E --seed S`` prints for it; the
tables have a row per (v_T, m) and a column per n: S% (``ours / paper`` where the paper has the cell), then
collision-free S%.

Example:
    >>> from rllib_encircle.policies import ScriptedPolicy
    >>> from rllib_encircle.sim.config import EnvConfig
    >>> configs = [EnvConfig(n_robots=n, n_obstacles=2, target_speed=0.4) for n in (3, 4)]
    >>> results = run_grid(ScriptedPolicy, configs, episodes=4, seed=0)
    >>> print(grid_tables(results, "table3").splitlines()[0])
    | S% (ours / paper) | n = 3 | n = 4 |
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rllib_encircle.evaluation import EvalResult, evaluate
from rllib_encircle.policies.base import Policy
from rllib_encircle.policies.checkpoint_info import CONFIG_FILE, trained_env
from rllib_encircle.reports.paper import paper_cell
from rllib_encircle.sim.config import EnvConfig


@dataclass(frozen=True)
class Grid:
    """The tasks of a grid: every team size at every obstacle count and target speed."""

    robots: tuple[int, ...]
    obstacles: tuple[int, ...]
    target_speeds: tuple[float, ...]

    def tasks(self) -> list[tuple[int, int, float]]:
        """(n, m, v_T) of every cell, by speed, then obstacles, then team size."""
        return [(n, m, v) for v in self.target_speeds for m in self.obstacles for n in self.robots]


GRIDS: dict[str, Grid] = {
    "table2": Grid(robots=(2, 3, 4, 5, 6, 7, 8), obstacles=(2,), target_speeds=(0.2, 0.4, 0.6)),
    "table3": Grid(robots=(3, 4, 5, 6, 7), obstacles=(2, 3, 4), target_speeds=(0.4,)),
}
"""The paper's grids: Table II (its moving curriculum's tasks) and Table III (generalization)."""


def run_grid(
    make_policy: Callable[[EnvConfig], Policy],
    configs: Sequence[EnvConfig],
    episodes: int,
    seed: int,
    progress: bool = False,
) -> list[EvalResult]:
    """Evaluate a fresh policy on each task.

    Args:
        make_policy: the policy for a task (called once per cell, so a sampled policy's draws in a cell are
            those of its own ``encircle eval --sample`` run).
        configs: the tasks.
        episodes: episodes per cell.
        seed: the episode seed of every cell.
        progress: print each cell's S% and seconds on stderr as it finishes.

    Returns:
        One result per task, in order.

    Raises:
        RuntimeError: spawn gave up on a layout that does not fit the arena.
    """
    results = []
    for config in configs:
        start = time.perf_counter()
        results.append(evaluate(make_policy(config), config, episodes=episodes, seed=seed))
        if progress:
            print(
                f"n = {config.n_robots}, m = {config.n_obstacles}, v_T = {config.target_speed}: "
                f"S% {_pct(results[-1].success_rate)} ({time.perf_counter() - start:.1f} s)",
                file=sys.stderr,
                flush=True,
            )
    return results


def _pct(x: float) -> str:
    return f"{100 * x:.1f}"


def grid_tables(results: Sequence[EvalResult], paper: str | None = None) -> str:
    """Two Markdown tables with a row per (v_T, m) and a column per n (both sorted): S% (``ours / paper``
    where table ``paper`` has the cell), then collision-free S%.

    A row is named by what varies across the grid: ``m = 2``, ``v_T = 0.4``, or ``m = 2, v_T = 0.4``.
    """
    cells = {(r.config.target_speed, r.config.n_obstacles, r.config.n_robots): r for r in results}
    robots = sorted({n for _, _, n in cells})
    rows = sorted({(v, m) for v, m, _ in cells})
    speeds, obstacles = {v for v, _ in rows}, {m for _, m in rows}

    def name(v: float, m: int) -> str:
        parts = ([f"m = {m}"] if len(obstacles) > 1 or len(speeds) == 1 else []) + (
            [f"v_T = {v:g}"] if len(speeds) > 1 else []
        )
        return ", ".join(parts)

    head = "| {} | " + " | ".join(f"n = {n}" for n in robots) + " |"
    rule = "|" + " --- |" * (len(robots) + 1)
    success = [head.format("S%" + (" (ours / paper)" if paper else "")), rule]
    free = [head.format("collision-free S%"), rule]
    for v, m in rows:
        row, row_free = [], []
        for n in robots:
            r = cells.get((v, m, n))
            if r is None:
                row.append("–")
                row_free.append("–")
                continue
            theirs = paper_cell(paper, n, m, v) if paper else None
            row.append(_pct(r.success_rate) + ("" if theirs is None else f" / {theirs:.1f}"))
            row_free.append(_pct(r.collision_free_success_rate))
        success.append(f"| {name(v, m)} | " + " | ".join(row) + " |")
        free.append(f"| {name(v, m)} | " + " | ".join(row_free) + " |")
    return "\n".join(success) + "\n\n" + "\n".join(free)


def trained_task(checkpoint: str | None) -> str | None:
    """``"trained n = N, m = M, v_T = V"`` from a stage module's own ``config.json``; ``"training task: see
    its run"`` for a checkpoint without one (a run's holds only the env section, which a curriculum overrides
    stage by stage); None for no checkpoint."""
    if checkpoint is None:
        return None
    trained = trained_env(checkpoint)
    own = (Path(checkpoint) / CONFIG_FILE).is_file()
    if own and {"n_robots", "n_obstacles", "target_speed"} <= trained.keys():
        return f"trained n = {trained['n_robots']}, m = {trained['n_obstacles']}, v_T = {trained['target_speed']}"
    return "training task: see its run"


def grid_heading(label: str, checkpoint: str | None, results: Sequence[EvalResult], actions: str, seed: int) -> str:
    """The line above the tables: the policy, what it was trained on, and how it was tested."""
    task = trained_task(checkpoint)
    speeds = ", ".join(str(float(v)) for v in sorted({r.config.target_speed for r in results}))
    episodes = results[0].episodes if results else 0
    return (
        f"Policy {label}{'' if task is None else f' ({task})'}, tested at v_T = {speeds} with {actions} actions, "
        f"{episodes} episodes per cell, seed {seed}."
    )


def grid_json(
    label: str, checkpoint: str | None, paper: str | None, actions: str, seed: int, results: Sequence[EvalResult]
) -> dict[str, Any]:
    """Every cell's figures (``encircle eval --json``'s, with n, m and v_T) and how they were made, JSON-safe."""
    data = {
        "policy": label,
        "trained": trained_env(checkpoint),
        "paper": paper,
        "actions": actions,
        "episodes": results[0].episodes if results else 0,
        "seed": seed,
        "cells": [
            {
                "n_robots": r.config.n_robots,
                "n_obstacles": r.config.n_obstacles,
                "target_speed": r.config.target_speed,
                "paper_success_pct": None if paper is None else paper_cell(paper, *_task(r)),
                **r.to_json_dict(),
            }
            for r in results
        ],
    }
    return data


def _task(result: EvalResult) -> tuple[int, int, float]:
    return result.config.n_robots, result.config.n_obstacles, result.config.target_speed
