"""One policy under the faults a deployed team meets (``encircle results robustness``): a table of conditions.

Each condition is one :func:`~rllib_encircle.evaluation.evaluate` run on the same task, episodes and seed (so
the same layouts), with a :class:`~rllib_encircle.sim.disturbance.Disturbance` or a shorter communication range;
the table gives collision-free S% and S% and their change from the clean run, in points.

Example:
    >>> from rllib_encircle.policies import ScriptedPolicy
    >>> from rllib_encircle.sim.config import EnvConfig
    >>> rows = run_robustness(ScriptedPolicy, EnvConfig(n_robots=3), episodes=4, seed=0, conditions=CONDITIONS[:2])
    >>> print(robustness_table(rows).splitlines()[0])
    | condition | collision-free S% | S% | change in S% (points) |
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from rllib_encircle.evaluation import EvalResult, evaluate
from rllib_encircle.policies.base import Policy
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.disturbance import Disturbance


@dataclass(frozen=True)
class Condition:
    """A disturbance, a message loss (``EnvConfig.message_loss``) and optionally a communication range replacing the
    task's (m)."""

    disturbance: Disturbance = Disturbance()
    message_loss: float = 0.0
    comm_range: float | None = None

    def label(self) -> str:
        """What is disturbed, for the table ("clean" for nothing)."""
        parts = [f"message loss {self.message_loss:g}"] if self.message_loss else []
        parts += [] if self.disturbance.label() == "clean" else [self.disturbance.label()]
        if self.comm_range is not None:
            parts.append(f"communication range {self.comm_range:g} m")
        return ", ".join(parts) or "clean"

    def config(self, task: EnvConfig) -> EnvConfig:
        """The task under this condition."""
        changes: dict[str, float] = {"message_loss": self.message_loss} if self.message_loss else {}
        if self.comm_range is not None:
            changes["comm_range"] = self.comm_range
        return task.replace(**changes) if changes else task


CONDITIONS: tuple[Condition, ...] = (
    Condition(),
    Condition(message_loss=0.1),
    Condition(message_loss=0.2),
    Condition(message_loss=0.4),
    Condition(Disturbance(position_noise=0.01)),
    Condition(Disturbance(position_noise=0.02)),
    Condition(Disturbance(velocity_noise=0.05)),
    Condition(Disturbance(velocity_noise=0.1)),
    Condition(Disturbance(dropout_step=10)),
    Condition(comm_range=0.6),
    Condition(comm_range=0.4),
)
"""The default grid: clean; 10, 20 and 40 % message loss; position noise σ = 1 and 2 cm (a robot's radius is
5 cm, the radius tolerance 5 cm); velocity noise σ = 0.05 and 0.1 m/s; the first robot dropping out at step 10;
communication ranges of 0.6 and 0.4 m (the task's is 1 m in a 2 m arena)."""


def run_robustness(
    make_policy: Callable[[EnvConfig], Policy],
    task: EnvConfig,
    episodes: int,
    seed: int,
    conditions: Sequence[Condition] = CONDITIONS,
    progress: bool = False,
) -> list[tuple[Condition, EvalResult]]:
    """Evaluate a fresh policy under each condition (the first should be the clean one: changes are from it).

    Raises:
        ValueError: a drop-out on a team of 2.
        RuntimeError: spawn gave up on a layout that does not fit the arena.
    """
    rows = []
    for condition in conditions:
        start = time.perf_counter()
        config = condition.config(task)
        result = evaluate(make_policy(config), config, episodes=episodes, seed=seed, disturbance=condition.disturbance)
        rows.append((condition, result))
        if progress:
            print(
                f"{condition.label()}: collision-free S% {100 * result.collision_free_success_rate:.1f}, "
                f"S% {100 * result.success_rate:.1f} ({time.perf_counter() - start:.1f} s)",
                file=sys.stderr,
                flush=True,
            )
    return rows


def robustness_table(rows: Sequence[tuple[Condition, EvalResult]]) -> str:
    """A Markdown table: each condition's collision-free S%, S% and the change in S% from the first row."""
    base = rows[0][1].success_rate
    lines = ["| condition | collision-free S% | S% | change in S% (points) |", "| --- | --- | --- | --- |"]
    for condition, r in rows:
        change = 100 * (r.success_rate - base)
        lines.append(
            f"| {condition.label()} | {100 * r.collision_free_success_rate:.1f} | {100 * r.success_rate:.1f} | "
            f"{change:+.1f} |"
        )
    return "\n".join(lines)


def robustness_json(
    label: str, task: EnvConfig, seed: int, rows: Sequence[tuple[Condition, EvalResult]]
) -> dict[str, Any]:
    """Every condition's figures (``EvalResult.to_json_dict`` with its faults, without the config), the task and
    the seed, JSON-safe."""
    out = []
    for condition, r in rows:
        figures = r.to_json_dict()
        figures.pop("config")
        config = condition.config(task)
        out.append({
            "condition": condition.label(),
            "message_loss": config.message_loss,
            "comm_range": config.comm_range,
            **figures,
        })  # fmt: skip
    return {"policy": label, "task": task.to_dict(), "seed": seed, "conditions": out}
