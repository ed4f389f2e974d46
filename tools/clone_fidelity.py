"""How closely can a module of a given shape copy the scripted controller? Held-out agreement per shape.

The learned policies track their teacher from a few points below and agree with it on about 76 % of the
robot observations, with PPO's teacher term or without. This tool asks whether that is the network: it
records the controller's own episodes on one task, fits a fresh module of each shape on the same rows
(``training.imitation.fit``: cross-entropy on the controller's actions, minibatch Adam), and measures the
greedy agreement on other episodes of the same task, overall and on the avoidance steps (where hiding the
obstacles would change the controller's action), and the regret: the plan cost the module's action gives
up against the controller's best, which forgives the near-ties that agreement counts as misses; last, the
success of each fitted module itself on new episodes.

A shape is ``NAME`` or ``NAME:key=value,key=value`` with ``EncircleModelConfig`` keys; ``paper`` alone is
the paper's network. The same seed gives every shape the same rows and the same minibatch order.

Usage:
    python tools/clone_fidelity.py --robots 5 --target-speed 0.6 \\
        --shape paper --shape wide:process_hidden=128,obstacle_hidden=32 [--obstacle-weight 5]
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from rllib_encircle import cpu_waiting
from rllib_encircle.argtypes import bounded, setting
from rllib_encircle.evaluation import evaluate
from rllib_encircle.policies.learned import LearnedPolicy
from rllib_encircle.sim.config import ACTION_SETS, EnvConfig
from rllib_encircle.training.imitation import Demonstrations, ImitationParams, build_module, collect, fit


@dataclass(frozen=True)
class Fidelity:
    """One shape's fit and how well it copies the controller."""

    name: str
    """The shape's name."""
    parameters: int
    """Trainable parameters of the module."""
    train_agreement: float
    """Greedy agreement on the fitted rows, in the last epoch."""
    test_agreement: float
    """Greedy agreement on the held-out episodes' rows."""
    test_avoidance_agreement: float
    """The same on the held-out avoidance rows only."""
    test_regret: float
    """Mean plan cost the module's greedy action gives up on the held-out rows: the controller's best plan
    cost starting with that action minus its best over all actions (0 where they agree)."""
    test_success: float
    """Success rate of the module itself (greedy) on ``test_episodes`` new episodes of the task."""
    seconds: float
    """Time the fit took."""


TEMPERATURE_KEY = "label_temperature"
"""A shape key that is not a model option: this fit's ``ImitationParams.label_temperature``."""


def parse_shape(text: str) -> tuple[str, dict[str, Any]]:
    """``NAME`` or ``NAME:key=value,...`` -> (NAME, options): ``EncircleModelConfig`` keys, and optionally
    ``label_temperature`` (this fit's soft-label temperature). Raises ``argparse.ArgumentTypeError``.

    Example:
        >>> parse_shape("wide:process_hidden=128,obstacles_relative=true")
        ('wide', {'process_hidden': 128, 'obstacles_relative': True})
        >>> parse_shape("soft:label_temperature=0.2")
        ('soft', {'label_temperature': 0.2})
    """
    name, _, rest = text.partition(":")
    if not name.strip():
        raise argparse.ArgumentTypeError(f"expected NAME or NAME:key=value,..., got {text!r}")
    options = dict(setting(part) for part in rest.split(",") if part.strip())
    from rllib_encircle.models.encircle_module import EncircleModelConfig

    model = {k: v for k, v in options.items() if k != TEMPERATURE_KEY}
    try:
        EncircleModelConfig.from_dict(model)
        if TEMPERATURE_KEY in options:
            ImitationParams(label_temperature=options[TEMPERATURE_KEY])
    except (ValueError, TypeError) as err:
        raise argparse.ArgumentTypeError(f"shape {name.strip()!r}: {err}") from None
    return name.strip(), options


def agreement(module: Any, data: Demonstrations, chunk: int = 4096) -> tuple[float, float, float]:
    """Greedy agreement of ``module`` with ``data``'s labels, on all rows and on the avoidance rows; and
    the mean regret of its actions in the controller's plan costs (0 = always a best action)."""

    policy = LearnedPolicy(module)
    greedy = np.zeros(len(data), np.int64)
    for start in range(0, len(data), chunk):
        obs = {k: v[start : start + chunk] for k, v in data.obs.items()}
        greedy[start : start + chunk] = policy.compute_actions(obs)
    hits = greedy == data.actions
    regret = data.costs[np.arange(len(data)), greedy] - data.costs.min(axis=1)  # (R,)
    avoid = data.avoid
    return float(hits.mean()), float(hits[avoid].mean()) if avoid.any() else float("nan"), float(regret.mean())


def measure(
    shapes: list[tuple[str, dict[str, Any]]],
    task: EnvConfig,
    episodes: int,
    test_episodes: int,
    epochs: int,
    seed: int,
    minibatch_size: int = 1024,
    obstacle_weight: float = 1.0,
    log: Any = None,
    label_temperature: float = 0.0,
) -> list[Fidelity]:
    """Fit every shape on the controller's ``episodes`` episodes of ``task`` and test on ``test_episodes``
    others (seeds ``seed`` and ``seed + 1``), in minibatches of ``minibatch_size`` rows, the avoidance rows
    weighing ``obstacle_weight`` in the cross-entropy (``ImitationParams.obstacle_weight``), toward the
    controller's actions or, with ``label_temperature`` > 0, its soft plan-cost targets."""
    import torch

    train, _ = collect(None, task, episodes, seed, gamma=0.99, reward_scale=0.1, find_avoidance=True)
    test, _ = collect(None, task, test_episodes, seed + 1, gamma=0.99, reward_scale=0.1, find_avoidance=True)
    out = []
    for name, options in shapes:
        t0 = time.perf_counter()
        options = dict(options)
        temperature = options.pop(TEMPERATURE_KEY, label_temperature)
        module = build_module(task, options, seed=seed)
        params = ImitationParams(
            team_sizes=(task.n_robots,),
            epochs=epochs,
            minibatch_size=minibatch_size,
            env=task,
            seed=seed,
            obstacle_weight=obstacle_weight,
            label_temperature=temperature,
        )
        optimizer = torch.optim.Adam(module.parameters(), lr=params.lr)
        fitted = fit(module, train, params, optimizer, np.random.default_rng(seed))
        held_out, held_out_avoid, regret = agreement(module, test)
        success = evaluate(LearnedPolicy(module), task, episodes=test_episodes, seed=seed + 2).success_rate
        result = Fidelity(
            name=name,
            parameters=sum(p.numel() for p in module.parameters() if p.requires_grad),
            train_agreement=fitted["agreement"],
            test_agreement=held_out,
            test_avoidance_agreement=held_out_avoid,
            test_regret=regret,
            test_success=float(success),
            seconds=time.perf_counter() - t0,
        )
        out.append(result)
        if log is not None:
            log(result)
    return out


def main(argv: list[str] | None = None) -> int:
    """Parse the options, fit every shape, print one table row per shape as it finishes."""
    cpu_waiting.spin_in_this_process()  # the fits run in this process; before torch is imported
    parser = argparse.ArgumentParser(
        description="Fit fresh modules of several shapes on the same scripted-controller episodes and "
        "print how closely each copies the controller on held-out episodes.",
    )
    parser.add_argument("--robots", type=bounded(int, 2, 64), default=5, help="team size n (default 5)")
    parser.add_argument("--obstacles", type=bounded(int, 0, 64), default=2, help="obstacles m (default 2)")
    parser.add_argument("--target-speed", type=bounded(float, 0.0, 10.0), default=0.6, help="v_T (default 0.6)")
    parser.add_argument("--episodes", type=bounded(int, 1, 10**5), default=300, help="fitted episodes (300)")
    parser.add_argument("--test-episodes", type=bounded(int, 1, 10**5), default=100, help="held out (100)")
    parser.add_argument("--epochs", type=bounded(int, 1, 1000), default=10, help="passes over the rows (10)")
    parser.add_argument("--seed", type=bounded(int, 0, 2**31 - 2), default=0, help="seed (default 0)")
    parser.add_argument(
        "--minibatch", type=bounded(int, 1, 10**6), default=1024, help="rows per gradient step (default 1024)"
    )
    parser.add_argument(
        "--obstacle-weight",
        type=bounded(float, 1e-3, 1000.0),
        default=1.0,
        metavar="W",
        help="weight of the avoidance rows in the fit, as encircle imitate --obstacle-weight (default 1)",
    )
    parser.add_argument(
        "--label-temperature",
        type=bounded(float, 0.0, 100.0),
        default=0.0,
        metavar="T",
        help="fit soft plan-cost targets, as encircle imitate --label-temperature (default 0: the actions)",
    )
    parser.add_argument(
        "--actions",
        choices=tuple(ACTION_SETS),
        default="four",
        help="the task's action set, as encircle imitate --actions: 'fine' adds a no-op and four short pushes "
        "(default %(default)s, the paper's)",
    )
    parser.add_argument(
        "--shape",
        type=parse_shape,
        action="append",
        metavar="NAME[:key=value,...]",
        help="a module shape: EncircleModelConfig keys over the paper's sizes, and optionally "
        "label_temperature=T for this fit (repeatable; default: paper)",
    )
    args = parser.parse_args(argv)
    task = EnvConfig(
        n_robots=args.robots,
        n_obstacles=args.obstacles,
        target_speed=args.target_speed,
        frame="target",
        **ACTION_SETS[args.actions],
        max_robots=max(8, args.robots),
        max_obstacles=max(4, args.obstacles),
    )
    shapes = args.shape or [("paper", {})]
    print(
        f"n={task.n_robots} m={task.n_obstacles} v_T={task.target_speed}, {task.n_actions} actions "
        f"({args.actions}): {args.episodes} controller episodes "
        f"fitted for {args.epochs} epochs of {args.minibatch}-row minibatches (avoidance rows weighing "
        f"{args.obstacle_weight:g}, label temperature {args.label_temperature:g}), "
        f"{args.test_episodes} held out"
    )
    print(
        f"{'shape':<24} {'parameters':>10} {'train agr.':>10} {'test agr.':>10} {'avoid agr.':>10} "
        f"{'regret':>7} {'S%':>6} {'s':>6}"
    )

    def show(r: Fidelity) -> None:
        print(
            f"{r.name:<24} {r.parameters:>10,} {100 * r.train_agreement:>9.1f}% {100 * r.test_agreement:>9.1f}% "
            f"{100 * r.test_avoidance_agreement:>9.1f}% {r.test_regret:>7.3f} {100 * r.test_success:>5.1f}% "
            f"{r.seconds:>6.0f}",
            flush=True,
        )

    measure(
        shapes,
        task,
        args.episodes,
        args.test_episodes,
        args.epochs,
        args.seed,
        minibatch_size=args.minibatch,
        obstacle_weight=args.obstacle_weight,
        log=show,
        label_temperature=args.label_temperature,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
