"""Print the scripted and random baselines as a Markdown table (the one in docs/RESULTS.md).

Runs ``encircle eval``'s evaluation for each (n, v_T) setting with m obstacles and prints S%,
collision-free S%, MPR, MEL and collision rate, with the exact ``encircle eval`` command of each row.

Example:
    python tools/baseline_table.py --episodes 500 --seed 0
"""

from __future__ import annotations

import argparse
import time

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
    args = parser.parse_args()
    print("| policy | n | m | v_T | S% | collision-free S% | MPR | MEL | collision % | seconds |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in args.policies:
        for n, speed in SETTINGS:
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
