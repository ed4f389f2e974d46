"""Success of one trained policy with greedy (argmax) and with sampled actions, on the same episodes.

The paper evaluates greedily. A policy with only four accelerations cannot stay put, so under argmax a
robot at its slot overshoots; sampling gives it the dithering it learned with. This measures the gap.

Beside each success rate it splits the episodes by outcome: the share of failed and of successful
episodes with a collision at any step (every failure runs to the time limit, so this says whether
collisions or slowness lose them), the median and 90th percentile length of the successes, and the
share of episodes that started with an obstacle blocking a slot of the rho circle with their success
rate (the hard layouts, where trained policies lose most of their failures).

``encircle eval --checkpoint PATH --sample`` gives the sampled figure alone.

Usage:
    python tools/greedy_vs_sampled.py runs/stationary_a/trial_0d1d3_00000/checkpoint_000032 --robots 3
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from rllib_encircle.cli import trained_actions, trained_frame
from rllib_encircle.evaluation import EvalResult, evaluate
from rllib_encircle.policies.learned import SampledPolicy, load_policy
from rllib_encircle.sim.config import EnvConfig


def outcome_split(res: EvalResult) -> dict[str, float]:
    """Collisions by outcome and success lengths of one evaluation (NaN where a group is empty).

    Returns:
        failed_collided / success_collided: fraction of the failed / successful episodes with a collision;
        success_median_steps / success_p90_steps: quantiles of the successful episodes' lengths;
        obstacle_on_circle / obstacle_on_circle_success: share of episodes that started with an obstacle
        blocking a slot of the rho circle, and their success rate.
    """
    failed, won = ~res.success, res.success
    lengths = res.length[won]
    return {
        "failed_collided": float(res.collided[failed].mean()) if failed.any() else float("nan"),
        "success_collided": float(res.collided[won].mean()) if won.any() else float("nan"),
        "success_median_steps": float(np.median(lengths)) if won.any() else float("nan"),
        "success_p90_steps": float(np.percentile(lengths, 90)) if won.any() else float("nan"),
        "obstacle_on_circle": res.obstacle_on_circle_rate,
        "obstacle_on_circle_success": res.obstacle_on_circle_success_rate,
    }


def _shown(value: float, scale: float = 100.0, fmt: str = "5.1f") -> str:
    """``value * scale`` formatted, or ``n/a`` for an empty group (NaN)."""
    return "  n/a" if math.isnan(value) else format(scale * value, fmt)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoint", help="an algorithm checkpoint or a module dir")
    parser.add_argument("--robots", type=int, default=3, help="team size n (default %(default)s)")
    parser.add_argument("--obstacles", type=int, default=2, help="obstacles m (default %(default)s)")
    parser.add_argument("--episodes", type=int, default=300, help="episodes per mode (default %(default)s)")
    parser.add_argument("--seed", type=int, default=777, help="episode seed, the same for both (default %(default)s)")
    args = parser.parse_args(argv)
    env = EnvConfig(
        n_robots=args.robots,
        n_obstacles=args.obstacles,
        frame=trained_frame(args.checkpoint) or "world",
        **trained_actions(args.checkpoint),
    )
    greedy = load_policy(args.checkpoint)
    for name, policy in (("greedy", greedy), ("sampled", SampledPolicy(greedy, args.seed))):
        res = evaluate(policy, env, episodes=args.episodes, seed=args.seed)
        free = 100 * res.collision_free_success_rate
        split = outcome_split(res)
        print(
            f"{name:8s} S%={100 * res.success_rate:5.1f}  collision-free S%={free:5.1f}"
            f"  MEL={res.mean_episode_length:5.1f}  ({res.episodes} episodes, seed {args.seed})"
        )
        print(
            f"{'':8s} collided: {_shown(split['failed_collided'])} % of failures,"
            f" {_shown(split['success_collided'])} % of successes;"
            f"  success steps median {_shown(split['success_median_steps'], 1, '.0f')},"
            f" 90 % within {_shown(split['success_p90_steps'], 1, '.0f')};"
            f"  obstacle on circle in {_shown(split['obstacle_on_circle'])} % of episodes,"
            f" S%={_shown(split['obstacle_on_circle_success'])}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
