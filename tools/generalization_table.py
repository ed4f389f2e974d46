"""Test one trained policy, without fine-tuning, on a grid of team sizes and obstacle counts (paper Table III).

The paper trains at n = 5, m = 2, v_T = 0.4 and tests on n = 3 ... 7 robots and m = 2, 3, 4 obstacles,
500 episodes per cell. This prints the same grid for any checkpoint, as Markdown: success S% per cell
(with the paper's figure beside ours under ``--paper``), then collision-free S%, and writes every cell's
full evaluation (``encircle eval --json``'s fields) to ``--json``. Each cell is what ``encircle eval
--checkpoint PATH --robots N --obstacles M --target-speed V --episodes E --seed S`` prints for it.

Examples:
    python tools/generalization_table.py rllib_encircle/pretrained/stationary_sampled/stage02_n4_m2_v0.0 \\
        --target-speed 0.0 --sample --json docs/generalization_stationary_n4.json
    python tools/generalization_table.py runs/general/trial_X/stages/stage03_n5_m2_v0.4 --paper
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from rllib_encircle.argtypes import bounded
from rllib_encircle.cli import MAX_EPISODES, MAX_SEED, MAX_TEAM, task_config, trained_env
from rllib_encircle.evaluation import EvalResult, evaluate

# THE PAPER'S PUBLISHED NUMBERS, not ours: seed-paper.txt (shared/docs/), Table III "Generalization results.
# The moving target speed is 0.4." A policy trained at n = 5, m = 2, v_T = 0.4; S% by obstacles m and robots n.
PAPER_TABLE_III: dict[tuple[int, int], float] = {
    (m, n): s
    for m, row in (
        (2, (89.0, 99.8, 99.8, 96.0, 83.8)),
        (3, (86.0, 98.8, 99.6, 95.2, 83.0)),
        (4, (84.2, 99.6, 99.8, 94.0, 80.0)),
    )
    for n, s in zip(range(3, 8), row, strict=True)
}
PAPER_TARGET_SPEED = 0.4
"""Table III's target speed."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="generalization_table.py",
        description=__doc__.split("\n\n")[0],
        epilog=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("checkpoint", help="a trained policy: an algorithm checkpoint or a module dir")
    parser.add_argument(
        "--robots",
        type=bounded(int, 2, MAX_TEAM),
        nargs="+",
        default=[3, 4, 5, 6, 7],
        help=f"team sizes n to test, each in [2, {MAX_TEAM}] (default: the paper's 3 4 5 6 7)",
    )
    parser.add_argument(
        "--obstacles",
        type=bounded(int, 0, MAX_TEAM),
        nargs="+",
        default=[2, 3, 4],
        help=f"obstacle counts m to test, each in [0, {MAX_TEAM}] (default: the paper's 2 3 4)",
    )
    parser.add_argument(
        "--target-speed",
        type=bounded(float, 0.0, 10.0),
        default=None,
        help="escape speed v_T of the target in m/s, in [0, 10] (default: the speed the checkpoint's "
        "config.json says it was trained at, else the paper's 0.4)",
    )
    parser.add_argument(
        "--episodes", type=bounded(int, 1, MAX_EPISODES), default=500, help="episodes per cell (default %(default)s)"
    )
    parser.add_argument(
        "--seed",
        type=bounded(int, 0, MAX_SEED),
        default=0,
        help="episode seed of every cell, >= 0 (default %(default)s)",
    )
    parser.add_argument(
        "--sample",
        action="store_true",
        help="draw actions from the policy's softmax (seeded by --seed) instead of the argmax (the paper's rule)",
    )
    parser.add_argument(
        "--paper",
        action="store_true",
        help="put the paper's Table III figure beside ours in each cell it has (needs v_T = 0.4)",
    )
    parser.add_argument("--json", metavar="FILE", default=None, help="write every cell's figures to FILE")
    return parser


def _pct(x: float) -> str:
    return f"{100 * x:.1f}"


def grid_tables(cells: dict[tuple[int, int], EvalResult], robots: list[int], obstacles: list[int], paper: bool) -> str:
    """Two Markdown tables, rows m and columns n: S% (``ours / paper`` where the paper has the cell), then
    collision-free S%."""
    head = "| {} | " + " | ".join(f"n = {n}" for n in robots) + " |"
    rule = "|" + " --- |" * (len(robots) + 1)
    success = [head.format("S%" + (" (ours / paper)" if paper else "")), rule]
    free = [head.format("collision-free S%"), rule]
    for m in obstacles:
        row, row_free = [], []
        for n in robots:
            r = cells[(m, n)]
            theirs = PAPER_TABLE_III.get((m, n)) if paper else None
            row.append(_pct(r.success_rate) + ("" if theirs is None else f" / {theirs:.1f}"))
            row_free.append(_pct(r.collision_free_success_rate))
        success.append(f"| m = {m} | " + " | ".join(row) + " |")
        free.append(f"| m = {m} | " + " | ".join(row_free) + " |")
    return "\n".join(success) + "\n\n" + "\n".join(free)


def main(argv: list[str] | None = None) -> int:
    """Command line entry point; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    trained = trained_env(args.checkpoint)
    speed = args.target_speed
    if speed is None:
        speed = float(trained.get("target_speed", PAPER_TARGET_SPEED))
    if args.paper and not math.isclose(speed, PAPER_TARGET_SPEED):
        parser.error(f"argument --paper: Table III is at v_T = {PAPER_TARGET_SPEED}, not {speed}")
    robots, obstacles = sorted(set(args.robots)), sorted(set(args.obstacles))
    try:
        from rllib_encircle.policies.learned import SampledPolicy, load_policy

        policy: Any = load_policy(args.checkpoint)
        configs = {(m, n): task_config(n, m, speed, checkpoint=args.checkpoint) for m in obstacles for n in robots}
    except (FileNotFoundError, ValueError) as err:
        parser.error(str(err))
    if policy.n_actions != next(iter(configs.values())).n_actions:
        parser.error(
            f"argument checkpoint: the policy has {policy.n_actions} actions; its config.json does not say "
            "it was trained with the no-op action"
        )

    cells: dict[tuple[int, int], EvalResult] = {}
    for (m, n), config in configs.items():
        start = time.perf_counter()
        # A fresh sampler per cell: each cell's draws are those of its own `encircle eval --sample` run.
        acting = SampledPolicy(policy, seed=args.seed) if args.sample else policy
        try:
            cells[(m, n)] = evaluate(acting, config, episodes=args.episodes, seed=args.seed)
        except RuntimeError as err:  # spawn gives up on a layout that does not fit the arena
            parser.error(f"arguments --robots/--obstacles: n = {n}, m = {m}: {err}")
        print(
            f"n = {n}, m = {m}: S% {_pct(cells[(m, n)].success_rate)} ({time.perf_counter() - start:.1f} s)",
            file=sys.stderr,
            flush=True,
        )

    # A stage module's own config.json is its task; a run's (above an algorithm checkpoint) holds only the
    # env section, which a curriculum overrides stage by stage.
    own = (Path(args.checkpoint) / "config.json").is_file()
    trained_task = (
        f"trained n = {trained['n_robots']}, m = {trained['n_obstacles']}, v_T = {trained['target_speed']}"
        if own and {"n_robots", "n_obstacles", "target_speed"} <= trained.keys()
        else "training task: see its run"
    )
    actions = "sampled" if args.sample else "greedy"
    print(
        f"Policy {args.checkpoint} ({trained_task}), tested at v_T = {speed} with {actions} actions, "
        f"{args.episodes} episodes per cell, seed {args.seed}.\n"
    )
    print(grid_tables(cells, robots, obstacles, args.paper))
    if args.json is not None:
        out = Path(args.json)
        out.parent.mkdir(parents=True, exist_ok=True)
        data = {
            "checkpoint": args.checkpoint,
            "trained": trained,
            "target_speed": speed,
            "actions": actions,
            "episodes": args.episodes,
            "seed": args.seed,
            "cells": [{"n_robots": n, "n_obstacles": m, **cells[(m, n)].to_json_dict()} for (m, n) in cells],
        }
        tmp = out.with_name(f".{out.name}.tmp")
        tmp.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", encoding="utf-8")
        tmp.replace(out)
        print(f"\nwrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
