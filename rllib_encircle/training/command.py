"""The ``encircle train`` subcommand: options, the TrainConfig they describe, and the run.

Ray is imported only when training starts, so ``encircle --help`` stays fast.
"""

from __future__ import annotations

import argparse
import dataclasses
import signal
import sys
from typing import Any

from rllib_encircle.argtypes import bounded
from rllib_encircle.sim.config import FRAMES
from rllib_encircle.training.config import (
    MAX_RECORD_EPISODES,
    EvalParams,
    RecordParams,
    RunnerParams,
    StopParams,
    TrainConfig,
)


def add_train_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``encircle train`` options to ``parser`` (defaults are :class:`TrainConfig`'s)."""
    d, s = TrainConfig(), StopParams()
    parser.add_argument(
        "--robots",
        type=bounded(int, 2, 64),
        default=d.env.n_robots,
        help="team size n (default %(default)s; above 8 the padding max_robots is raised)",
    )
    parser.add_argument(
        "--obstacles",
        type=bounded(int, 0, 64),
        default=d.env.n_obstacles,
        help="obstacles m (default %(default)s; above 4 the padding max_obstacles is raised)",
    )
    parser.add_argument(
        "--target-speed",
        type=bounded(float, 0.0, 10.0),
        default=d.env.target_speed,
        help="target escape speed v_T in m/s, 0 = stationary (default %(default)s)",
    )
    parser.add_argument(
        "--frame",
        choices=FRAMES,
        default=d.env.frame,
        help="positions in observations: world (paper) or target-relative (default %(default)s)",
    )
    parser.add_argument(
        "--num-env-runners",
        type=bounded(int, 0, 256),
        default=RunnerParams().num_env_runners,
        help="remote env runners at 0.5 CPU each; 0 samples on the driver (default %(default)s)",
    )
    parser.add_argument(
        "--stop-success",
        type=bounded(float, 0.0, 1.0),
        default=s.success,
        help="stop when greedy-evaluation success reaches this fraction (default %(default)s)",
    )
    parser.add_argument(
        "--stop-env-steps",
        type=bounded(int, 1, 10**12),
        default=s.env_steps,
        help="stop after this many env steps (default %(default)s)",
    )
    parser.add_argument(
        "--stop-minutes",
        type=bounded(float, 1e-3, 1e6),
        default=s.minutes,
        help="stop after this many wall-clock minutes (default %(default)s)",
    )
    parser.add_argument(
        "--out", metavar="DIR", required=True, help="run directory: config.json, results.jsonl, checkpoints"
    )
    parser.add_argument(
        "--restore",
        metavar="CKPT",
        default=None,
        help="start from the module weights of this algorithm checkpoint (or module dir); "
        "the task comes from the options above",
    )
    parser.add_argument(
        "--seed", type=bounded(int, 0, 2**31 - 1), default=d.seed, help="random seed (default %(default)s)"
    )
    parser.add_argument(
        "--eval-interval",
        type=bounded(int, 0, 10**6),
        default=EvalParams().interval,
        help="greedy evaluation on 100 episodes every this many iterations, 0 = never (default %(default)s)",
    )
    record = parser.add_mutually_exclusive_group()
    record.add_argument(
        "--record-episodes",
        metavar="K",
        type=bounded(int, 1, MAX_RECORD_EPISODES),
        default=RecordParams().episodes,
        help="record the first K greedy episodes of every evaluation round as MCAP files in OUT/episodes/ "
        "(default %(default)s)",
    )
    record.add_argument(
        "--no-record-episodes",
        dest="record_enabled",
        action="store_false",
        help="record no episodes during training",
    )
    return parser


def config_from_args(args: argparse.Namespace) -> TrainConfig:
    """The TrainConfig the options describe.

    Raises:
        ValueError: a combination the configs reject (the message names the option), or a missing
            ``--restore`` path.
    """
    base = TrainConfig()
    env = {
        "n_robots": args.robots,
        "n_obstacles": args.obstacles,
        "target_speed": args.target_speed,
        "frame": args.frame,
        "max_robots": max(base.env.max_robots, args.robots),
        "max_obstacles": max(base.env.max_obstacles, args.obstacles),
    }
    if args.restore is not None:
        from rllib_encircle.policies.learned import find_module_dir

        try:
            find_module_dir(args.restore)  # fail before Ray starts
        except (FileNotFoundError, ValueError) as err:
            raise ValueError(f"argument --restore: {err}") from None
    try:
        return TrainConfig.from_dict(
            {
                "env": env,
                "env_runners": {**_asdict(base.env_runners), "num_env_runners": args.num_env_runners},
                "evaluation": {**_asdict(base.evaluation), "interval": args.eval_interval},
                "stop": {"success": args.stop_success, "env_steps": args.stop_env_steps, "minutes": args.stop_minutes},
                "record": {
                    **_asdict(base.record),
                    "enabled": getattr(args, "record_enabled", True),
                    "episodes": args.record_episodes,
                },
                "seed": args.seed,
            }
        )
    except ValueError as err:
        raise ValueError(f"invalid training options: {err}") from None


def _asdict(obj: Any) -> dict[str, Any]:
    return dataclasses.asdict(obj)


def run_from_args(args: argparse.Namespace, parser: argparse.ArgumentParser | None = None) -> int:
    """``encircle train``: build the config from ``args``, train, print the final checkpoint.

    Returns:
        0 on success; bad options exit through ``parser.error`` (status 2) with one line, or print one
        line to stderr and return 2 without a parser.
    """
    try:
        cfg = config_from_args(args)
    except ValueError as err:
        if parser is not None:
            parser.error(str(err))
        print(f"encircle train: error: {err}", file=sys.stderr)
        return 2
    from rllib_encircle.training.trainer import train

    previous = signal.signal(signal.SIGTERM, _raise_interrupt)  # so that `finally` stops Ray on kill
    try:
        outcome = train(cfg, args.out, restore=args.restore)
    finally:
        signal.signal(signal.SIGTERM, previous)
    print(f"checkpoint: {outcome.checkpoint}")
    return 0


def _raise_interrupt(signum: int, frame: Any) -> None:
    """SIGTERM handler: unwind like Ctrl-C, so the algorithm and Ray are shut down."""
    raise KeyboardInterrupt(f"signal {signum}")
