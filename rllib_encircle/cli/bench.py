"""``encircle bench env | model | train | robot | controller | waiting``: throughput of the simulator, the model
and PPO, one robot's decision latency and the scripted controller's decisions per second."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

from rllib_encircle.argtypes import bounded
from rllib_encircle.bench import controller as controller_bench
from rllib_encircle.bench import env as env_bench
from rllib_encircle.bench import model as model_bench
from rllib_encircle.bench import train as train_bench
from rllib_encircle.bench import waiting as waiting_bench
from rllib_encircle.cli.common import check_output_file, make_parent
from rllib_encircle.training.config import TrainConfig

BENCH_EXTRA = "pip install 'rllib-encircle[bench]'"


def register(sub: argparse._SubParsersAction[Any]) -> argparse.ArgumentParser:
    """Add ``encircle bench`` and its subcommands to the subcommands ``sub``."""
    bench = sub.add_parser(
        "bench",
        help="benchmarks: simulator, model minibatch, PPO iterations, robot decisions, controller, thread waiting",
        description="Throughput benchmarks; each prints a table and can write its figures as JSON (--json).",
    )
    inner = bench.add_subparsers(dest="bench_command", required=True, metavar="COMMAND")
    defaults = env_bench.EnvBenchParams()
    env = inner.add_parser(
        "env",
        help="agent-steps per second of the core simulator, its PettingZoo face and mpe2's simple_spread",
        description=(
            "Agent-steps per second of the encirclement core (several B), its PettingZoo face and mpe2 "
            "simple_spread_v4 (unavailable without the bench extra), with random actions; prints a table and "
            "the core / mpe2 ratio."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    env.add_argument(
        "--seconds", type=bounded(float, 1e-3, 3600.0), default=defaults.seconds, help="wall time of each measurement"
    )
    env.add_argument(
        "--repeats",
        type=bounded(int, 1, 1000),
        default=defaults.repeats,
        help="interleaved rounds; each row keeps its best",
    )
    env.add_argument(
        "--worlds",
        type=bounded(int, 1, 1_000_000),
        nargs="+",
        default=list(defaults.worlds),
        help="B values for the core",
    )
    env.add_argument("--robots", type=bounded(int, 2, 64), default=defaults.robots, help="robots n (and mpe2 agents N)")
    env.add_argument(
        "--obstacles", type=bounded(int, 0, 64), default=defaults.obstacles, help="obstacles m of encircle_v0"
    )
    env.add_argument(
        "--seed", type=bounded(int, 0, 2**31 - 1), default=defaults.seed, help="seed of layouts and random actions"
    )
    env.add_argument("--json", metavar="OUT", help="also write the figures to this JSON file")
    env.add_argument("--profile", action="store_true", help="print a cProfile of the largest-B core loop")
    env.add_argument(
        "--profile-top", type=bounded(int, 1, 1000), default=defaults.profile_top, help="functions listed by --profile"
    )
    env.set_defaults(run=run_env, subparser=env)

    model = inner.add_parser(
        "model",
        help="milliseconds per n = 8 PPO minibatch of the module, with its exact speed-ups on and off",
        description=(
            "Milliseconds per n = 8 PPO minibatch (1,024 observations: forward, value head, backward, Adam) of "
            "EncircleRLModule with its exact speed-ups on and off, side by side in one process, 2 threads "
            "spinning as in a training. 'spread' is a batch after random steps, 'gathered' one after --checkpoint's "
            "greedy steps."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    model.add_argument("--batches", nargs="+", choices=model_bench.BATCHES, default=list(model_bench.BATCHES))
    model.add_argument("--variants", nargs="+", choices=list(model_bench.VARIANTS), default=list(model_bench.VARIANTS))
    model.add_argument("--minibatches", type=bounded(int, 1, 100_000), default=10, help="per variant per round")
    model.add_argument("--rounds", type=bounded(int, 1, 1000), default=4, help="alternating rounds")
    model.add_argument("--checkpoint", default=model_bench.DEFAULT_CHECKPOINT, help="module driving the gathered batch")
    model.add_argument("--json", metavar="OUT", help="also write the figures to this JSON file")
    model.set_defaults(run=run_model, subparser=model)

    train_defaults = train_bench.TrainBenchParams()
    defaults_cfg = TrainConfig()  # the settings a training run starts from
    train = inner.add_parser(
        "train",
        help="agent-steps per second of sampling and of PPO iterations: team runner, RLlib's runner, mpe2",
        description=(
            "Agent-steps per second of sampling alone and of whole PPO iterations at n = 8, m = 2 with 2 env "
            "runners, all at TrainConfig's PPO settings: a) our team runner + our module, b) RLlib's "
            "MultiAgentEnvRunner on our env + the same module, c) mpe2 simple_spread_v4 (N = 8) + RLlib's MLP "
            f"(needs the bench extra: {BENCH_EXTRA}). Prints the ratios a/b and a/c beside their goals."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    train.add_argument(
        "--iterations",
        type=bounded(int, 1, 10_000),
        default=train_defaults.iterations,
        help="timed PPO iterations per setup",
    )
    train.add_argument(
        "--warmup",
        type=bounded(int, 0, 10_000),
        default=train_defaults.warmup,
        help="untimed PPO iterations per setup first",
    )
    train.add_argument(
        "--sample-rounds",
        type=bounded(int, 1, 10_000),
        default=train_defaults.sample_rounds,
        help="timed sampling rounds per setup (one train batch over all runners each)",
    )
    train.add_argument(
        "--setups",
        nargs="+",
        choices=sorted(train_bench.SETUPS),
        default=list(train_defaults.setups),
        help="which setups",
    )
    train.add_argument(
        "--train-batch",
        type=bounded(int, 16, 10**7),
        default=defaults_cfg.ppo.train_batch_size_per_learner,
        help="env steps per iteration, every setup",
    )
    train.add_argument(
        "--minibatch-size",
        type=bounded(int, 1, 10**7),
        default=defaults_cfg.ppo.minibatch_size,
        help="rows per minibatch",
    )
    train.add_argument(
        "--num-epochs", type=bounded(int, 1, 1000), default=defaults_cfg.ppo.num_epochs, help="epochs per update"
    )
    train.add_argument(
        "--num-envs-per-env-runner",
        type=bounded(int, 1, 4096),
        default=defaults_cfg.env_runners.num_envs_per_env_runner,
        help="sub-envs (worlds) per runner, every setup",
    )
    train.add_argument("--json", metavar="OUT", help="also write the figures to this JSON file")
    train.set_defaults(run=run_train, subparser=train)

    robot = inner.add_parser(
        "robot",
        help="microseconds per robot decision through ONNX Runtime and torch, one thread (needs the export extra)",
        description=(
            "Latency of one robot's decision (sense, K rounds of messages, act: rllib_encircle.onboard.robot.Robot) "
            "with the broadcasts its neighbours sent in a real team step of --checkpoint, through the exported "
            "ONNX graphs in ONNX Runtime and through torch, one thread each; median, p99 and mean in microseconds. "
            "Needs the export extra (pip install 'rllib-encircle[export]')."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    robot.add_argument("--checkpoint", default="rllib_encircle/pretrained/table1_best", help="the module to time")
    robot.add_argument("--robots", type=bounded(int, 2, 64), default=8, help="team size n of the recorded step")
    robot.add_argument("--obstacles", type=bounded(int, 0, 64), default=2, help="obstacles m of the recorded step")
    robot.add_argument("--decisions", type=bounded(int, 1, 10**7), default=2000, help="timed decisions per runtime")
    robot.add_argument("--warmup", type=bounded(int, 0, 10**6), default=200, help="untimed decisions first")
    robot.add_argument("--seed", type=bounded(int, 0, 2**31 - 1), default=0, help="seed of the recorded layout")
    robot.add_argument("--json", metavar="OUT", help="also write the figures to this JSON file")
    robot.set_defaults(run=run_robot, subparser=robot)

    controller = inner.add_parser(
        "controller",
        help="robot decisions per second of the scripted controller (the labeller of imitation and the teacher term)",
        description=(
            "Robot decisions per second of the scripted controller in its three shipped settings (scripted, "
            "scripted_clear: Table I's teacher, bisector_clear: that of Tables II and III, less their 1 cm "
            "margin), each deciding for every robot of B worlds at once in one process, on batches recorded from "
            "its own episodes; best of --repeats rounds."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    controller_defaults = controller_bench.ControllerBenchParams()
    controller.add_argument(
        "--robots", type=bounded(int, 2, 64), default=controller_defaults.robots, help="team size n"
    )
    controller.add_argument(
        "--obstacles", type=bounded(int, 0, 64), default=controller_defaults.obstacles, help="obstacles m"
    )
    controller.add_argument(
        "--target-speed", type=bounded(float, 0.0, 10.0), default=controller_defaults.target_speed, help="v_T (m/s)"
    )
    controller.add_argument(
        "--worlds", type=bounded(int, 1, 100_000), default=controller_defaults.worlds, help="B: worlds per batch"
    )
    controller.add_argument(
        "--record", type=bounded(int, 1, 10_000), default=controller_defaults.record, help="recorded steps (batches)"
    )
    controller.add_argument(
        "--repeats", type=bounded(int, 1, 1000), default=controller_defaults.repeats, help="rounds; the best counts"
    )
    controller.add_argument("--seed", type=bounded(int, 0, 2**31 - 1), default=0, help="seed of the layouts")
    controller.add_argument("--json", metavar="OUT", help="also write the figures to this JSON file")
    controller.set_defaults(run=run_controller, subparser=controller)

    waiting = inner.add_parser(
        "waiting",
        help="milliseconds per minibatch with torch's threads waiting passively or spinning, alone and in pairs",
        description=(
            "Milliseconds per n = 8 PPO minibatch of EncircleRLModule with torch's threads waiting passively or "
            "spinning, alone and two processes at once (see rllib_encircle/cpu_waiting.py); each row runs in "
            "fresh processes."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    waiting.add_argument("--minibatches", type=bounded(int, 1, 100_000), default=40, help="timed per process")
    waiting.add_argument("--warmup", type=bounded(int, 0, 1000), default=3, help="untimed minibatches first")
    waiting.add_argument("--json", metavar="OUT", help="also write the figures to this JSON file")
    waiting.set_defaults(run=run_waiting, subparser=waiting)
    return bench


def run_env(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``encircle bench env``: measure, print the table (and the profile), write the JSON."""
    check_output_file(parser, "--json", args.json)
    params = env_bench.EnvBenchParams(
        seconds=args.seconds,
        repeats=args.repeats,
        worlds=tuple(args.worlds),
        robots=args.robots,
        obstacles=args.obstacles,
        seed=args.seed,
        profile_top=args.profile_top,
    )
    rows, missing = env_bench.run_all(params)
    print(env_bench.format_table(rows, missing))
    if args.json:
        env_bench.write_json(args.json, rows, missing, params)
    if args.profile:
        print()
        print(env_bench.profile_core(params))
    return 0


def run_model(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``encircle bench model``: time the variants on the batches, print the table, write the JSON."""
    check_output_file(parser, "--json", args.json)
    if "gathered" in args.batches and not os.path.isdir(args.checkpoint):
        parser.error(f"argument --checkpoint: {args.checkpoint} is not a folder (a module dir)")
    rows = model_bench.run_bench(args.batches, args.variants, args.minibatches, args.rounds, args.checkpoint)
    print(model_bench.format_table(rows, args.variants, args.minibatches, args.rounds))
    if args.json:
        model_bench.write_json(args.json, rows, args.variants, args.minibatches, args.rounds)
    return 0


def run_train(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``encircle bench train``: measure the setups on a local Ray, print the table, write the JSON."""
    check_output_file(parser, "--json", args.json)
    if train_bench.needs_mpe2(args.setups) and train_bench.mpe2_missing():
        parser.error(f"argument --setups: setup c needs mpe2, from the bench extra ({BENCH_EXTRA}); or leave c out")
    try:
        params = train_bench.TrainBenchParams(
            iterations=args.iterations,
            warmup=args.warmup,
            sample_rounds=args.sample_rounds,
            setups=tuple(args.setups),
            train_batch=args.train_batch,
            minibatch_size=args.minibatch_size,
            num_epochs=args.num_epochs,
            num_envs_per_env_runner=args.num_envs_per_env_runner,
        )
    except ValueError as err:
        parser.error(f"argument --setups: {err}" if "setup" in str(err) else str(err))
    rows, cfg = train_bench.run_bench(params)
    print(train_bench.format_table(rows, cfg))
    waiting = train_bench.waiting_label()
    print(f"learner threads' waiting: {waiting}")
    if args.json:
        train_bench.write_json(args.json, rows, cfg, params, waiting)
    return 0


def run_robot(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``encircle bench robot``: time one robot's decision in ONNX Runtime and torch, print, write the JSON."""
    check_output_file(parser, "--json", args.json)
    if not os.path.isdir(args.checkpoint):
        parser.error(f"argument --checkpoint: {args.checkpoint} is not a folder (a module dir)")
    try:
        # Lazy: torch and the ONNX exporter take seconds to import, and the export extra is optional.
        import onnxruntime  # noqa: F401
        import onnxscript  # noqa: F401

        from rllib_encircle.bench import robot as robot_bench
    except ImportError as err:
        parser.error(f"encircle bench robot needs the export extra (pip install 'rllib-encircle[export]'): {err}")
    params = robot_bench.RobotBenchParams(
        checkpoint=args.checkpoint,
        robots=args.robots,
        obstacles=args.obstacles,
        decisions=args.decisions,
        warmup=args.warmup,
        seed=args.seed,
    )
    result = robot_bench.run_robot_bench(params)
    print(robot_bench.format_robot_bench(result))
    _write_result(args.json, result)
    return 0


def run_controller(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``encircle bench controller``: time the controller's decisions, print, write the JSON."""
    check_output_file(parser, "--json", args.json)
    params = controller_bench.ControllerBenchParams(
        robots=args.robots,
        obstacles=args.obstacles,
        target_speed=args.target_speed,
        worlds=args.worlds,
        record=args.record,
        repeats=args.repeats,
        seed=args.seed,
    )
    result = controller_bench.run_controller_bench(params)
    print(controller_bench.format_controller_bench(result))
    _write_result(args.json, result)
    return 0


def _write_result(path: str | None, result: dict[str, Any]) -> None:
    """Write a benchmark's figures as JSON to ``path`` (already checked; None: not asked for) and say so."""
    if path:
        make_parent(path)
        Path(path).write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
        print(f"wrote {path}")


def run_waiting(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``encircle bench waiting``: run every row in fresh processes, print the table, write the JSON."""
    check_output_file(parser, "--json", args.json)
    results = waiting_bench.run_bench(args.minibatches, args.warmup, log=lambda line: print(line, flush=True))
    if args.json:
        waiting_bench.write_json(args.json, results, args.minibatches)
    return 0
