"""Robot decisions per second of the scripted controller: the labeller of imitation and of PPO's teacher term.

Each setting decides for every robot of B worlds at once (``ScriptedPolicy.compute_actions`` over R = B n robot
observations, one process), on observations recorded from the controller's own episodes: ``record`` steps of B
worlds, every step one batch, so that the batches hold teams on their way in and teams on the circle. A robot
decision is one row of a batch; the figure is rows per second over all batches, best of ``repeats`` rounds.

The settings are the shipped controllers: ``scripted`` (the default settings, four actions), ``scripted_clear``
(``KEEP_CLEAR``, nine actions: Table I's teacher) and ``bisector_clear`` (the count-free bisector rule with the
contact price and the team under the dynamics, nine actions: the teacher of Tables II and III, which also plan
1 cm wide, ``passing_margin``).

Usage:
    encircle bench controller                       # n = 8, m = 2, B = 64, 20 recorded steps
    encircle bench controller --robots 5 --target-speed 0.4 --json out/controller.json
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from rllib_encircle.evaluation import flatten_robots
from rllib_encircle.policies.scripted import KEEP_CLEAR, ScriptedParams, ScriptedPolicy
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.world import EncircleWorld

SETTINGS: dict[str, tuple[dict[str, Any], bool]] = {
    "scripted": ({}, False),
    "scripted_clear": ({**KEEP_CLEAR, "slot_rule": "even"}, True),
    "bisector_clear": ({"slot_rule": "bisector", "obstacle_contact_weight": 100.0, "team_physics": True}, True),
}
"""Name -> (controller settings, nine actions)."""


@dataclass(frozen=True)
class ControllerBenchParams:
    """What ``encircle bench controller`` measures."""

    robots: int = 8
    obstacles: int = 2
    target_speed: float = 0.0
    worlds: int = 64
    """B: worlds decided for at once (R = B n rows per batch)."""
    record: int = 20
    """Steps of the controller's own episodes recorded, one batch each."""
    repeats: int = 2
    """Rounds over the recorded batches; the figure is the best round's."""
    seed: int = 0


def _record(policy: ScriptedPolicy, params: ControllerBenchParams) -> list[dict[str, np.ndarray]]:
    """``params.record`` batches of (R, ...) robot observations from the controller's own episodes."""
    world = EncircleWorld(policy.config, num_worlds=params.worlds, seed=params.seed)
    obs = world.reset()
    batches = []
    for _ in range(params.record):
        rows = world.state.robot_active
        batch = flatten_robots(obs, rows)
        batches.append(batch)
        actions = np.zeros(rows.shape, np.int64)
        actions[rows] = policy.compute_actions(batch)
        result = world.step(actions)
        done = result.terminated | result.truncated
        obs = world.reset(mask=done) if done.any() else result.obs  # finished worlds start a new episode
    return batches


def run_controller_bench(params: ControllerBenchParams) -> dict[str, Any]:
    """Rows per second of each of :data:`SETTINGS` on its own recorded batches; returns the figures."""
    figures = {}
    for name, (settings, nine) in SETTINGS.items():
        config = EnvConfig(
            n_robots=params.robots,
            n_obstacles=params.obstacles,
            target_speed=params.target_speed,
            noop_action=nine,  # the best routes' nine actions: four pushes, no push, four short pushes
            fine_actions=nine,
        )
        policy = ScriptedPolicy(config, ScriptedParams(**settings))
        batches = _record(policy, params)
        rows = sum(len(batch["self_index"]) for batch in batches)
        best = np.inf
        for _ in range(params.repeats):
            start = time.perf_counter()
            for batch in batches:
                policy.compute_actions(batch)
            best = min(best, time.perf_counter() - start)
        figures[name] = {
            "actions": config.n_actions,
            "rows": rows,
            "seconds": best,
            "rows_per_s": rows / best,
            "ms_per_batch": 1e3 * best / len(batches),
        }
    return {
        "robots": params.robots,
        "obstacles": params.obstacles,
        "target_speed": params.target_speed,
        "worlds": params.worlds,
        "batches": params.record,
        "figures": figures,
    }


def format_controller_bench(result: dict[str, Any]) -> str:
    """The figures as a small table."""
    lines = [
        f"the scripted controller's decisions: n = {result['robots']}, m = {result['obstacles']}, "
        f"v_T = {result['target_speed']}, {result['batches']} batches of B = {result['worlds']} worlds, one process",
        f"{'setting':<15} | {'actions':>7} | {'rows':>7} | {'rows/s':>8} | {'ms/batch':>8}",
    ]
    for name, f in result["figures"].items():
        lines.append(
            f"{name:<15} | {f['actions']:>7} | {f['rows']:>7} | {f['rows_per_s']:>8.0f} | {f['ms_per_batch']:>8.1f}"
        )
    return "\n".join(lines)
