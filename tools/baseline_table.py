"""Print the scripted and random baselines as a Markdown table (the one in docs/RESULTS.md).

Runs ``encircle eval``'s evaluation for each (n, v_T) setting with m obstacles and prints S%,
collision-free S%, MPR, MEL and collision rate. Each row is ``encircle eval --policy P --robots N
--obstacles M --target-speed V --episodes E --seed S``. By default the settings are the four of
docs/RESULTS.md's table; ``--robots`` and/or ``--target-speed`` run every team size at every speed.

Examples:
    python tools/baseline_table.py --episodes 500 --seed 0
    python tools/baseline_table.py --policies scripted --robots 2-8 --target-speed 0.2,0.4,0.6
"""

from __future__ import annotations

import argparse
import time

from rllib_encircle.argtypes import target_speeds, team_sizes
from rllib_encircle.evaluation import evaluate
from rllib_encircle.policies.base import make_policy
from rllib_encircle.sim.config import EnvConfig

SETTINGS = ((2, 0.0), (4, 0.0), (8, 0.0), (8, 0.6))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=500, help="episodes per setting (default %(default)s)")
    parser.add_argument("--obstacles", type=int, default=2, help="obstacles m (default %(default)s)")
    parser.add_argument("--seed", type=int, default=0, help="evaluation seed (default %(default)s)")
    parser.add_argument(
        "--policies", nargs="+", default=["scripted", "random"], help="policies to run (default %(default)s)"
    )
    parser.add_argument(
        "--robots", type=team_sizes, metavar="SIZES", help="team sizes, e.g. 2-8 (default 2-8 with --target-speed)"
    )
    parser.add_argument(
        "--target-speed", type=target_speeds, metavar="SPEEDS", help="target speeds, e.g. 0.2,0.4,0.6 (default 0)"
    )
    args = parser.parse_args()
    settings = SETTINGS
    if args.robots is not None or args.target_speed is not None:
        sizes, speeds = args.robots or (2, 3, 4, 5, 6, 7, 8), args.target_speed or (0.0,)
        settings = tuple((n, v) for v in speeds for n in sizes)
    print("| policy | n | m | v_T | S% | collision-free S% | MPR | MEL | collision % | seconds |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in args.policies:
        for n, speed in settings:
            config = EnvConfig(n_robots=n, n_obstacles=args.obstacles, target_speed=speed)
            start = time.perf_counter()
            r = evaluate(make_policy(name, config, seed=args.seed), config, episodes=args.episodes, seed=args.seed)
            mel = "–" if r.mean_episode_length != r.mean_episode_length else f"{r.mean_episode_length:.2f}"
            print(
                f"| {name} | {n} | {args.obstacles} | {speed} | {100 * r.success_rate:.1f} "
                f"| {100 * r.collision_free_success_rate:.1f} | {r.mean_per_step_reward:.3f} | {mel} "
                f"| {100 * r.collision_rate:.1f} | {time.perf_counter() - start:.0f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
