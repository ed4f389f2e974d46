"""``encircle imitate``: clone the scripted controller into a module for ``train --restore``. No Ray."""

from __future__ import annotations

import argparse
from typing import Any

from rllib_encircle.argtypes import bounded, setting, target_speeds, team_sizes
from rllib_encircle.cli.common import check_output_folder
from rllib_encircle.models.config import EncircleModelConfig
from rllib_encircle.offline.params import ImitationParams
from rllib_encircle.policies.checkpoint_info import trained_frame
from rllib_encircle.policies.scripted import ScriptedParams
from rllib_encircle.sim.config import ACTION_SETS, FRAMES, EnvConfig


def register(sub: argparse._SubParsersAction[Any]) -> argparse.ArgumentParser:
    """Add ``encircle imitate`` to the subcommands ``sub``."""
    im = sub.add_parser(
        "imitate",
        help="clone the scripted controller into a policy module (a warm start for train --restore)",
        description=(
            "Run the scripted controller on the batched simulator for each team size, record every robot's "
            "observation and action, and fit a fresh GAT+LSTM module to them (cross-entropy; its value head "
            "fits the discounted returns). Each further round (DAgger) lets the module act and the "
            "controller label the states it visits. Writes a module dir that 'encircle eval --checkpoint' "
            "and 'encircle train --restore' read. No Ray."
        ),
    )
    add_imitate_arguments(im)
    im.set_defaults(run=run_imitate, subparser=im)
    return im


def add_imitate_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``encircle imitate`` options (defaults are :class:`ImitationParams`')."""
    parser.add_argument("--out", required=True, metavar="DIR", help="module dir to write (replaced if it exists)")
    parser.add_argument(
        "--robots",
        type=team_sizes,
        default=(2, 3, 4, 5, 6, 7, 8),
        metavar="SIZES",
        help="team sizes to demonstrate, e.g. 2-8 or 2,3,4 (default 2-8; above 8 the padding is raised)",
    )
    parser.add_argument(
        "--obstacles", type=bounded(int, 0, 64), default=2, help="static obstacles m (default %(default)s)"
    )
    parser.add_argument(
        "--target-speed",
        type=target_speeds,
        default=(0.0,),
        metavar="SPEEDS",
        help="escape speed of the target in m/s, in [0, 10], or several (0.2,0.4,0.6: every team size at "
        "each) (default 0: stationary)",
    )
    parser.add_argument(
        "--frame", choices=FRAMES, default="target", help="observation frame (default %(default)s, as training)"
    )
    parser.add_argument(
        "--actions",
        choices=tuple(ACTION_SETS),
        default="four",
        help="action set of the module: 'four' axis accelerations (the paper's), 'noop' adds a no-op, 'fine' "
        "adds a no-op and four short pushes at a quarter of the force; train it on with the same env "
        "noop_action / fine_actions (default %(default)s)",
    )
    parser.add_argument(
        "--episodes",
        type=bounded(int, 1, 10**6),
        default=400,
        help="episodes per task (team size, and speed) and round (default %(default)s)",
    )
    parser.add_argument(
        "--rounds",
        type=bounded(int, 1, 100),
        default=3,
        help="data rounds: 1 = the scripted controller's episodes only, each more a DAgger round in which "
        "the module acts and the controller labels (default %(default)s)",
    )
    parser.add_argument(
        "--epochs",
        type=bounded(int, 1, 1000),
        default=4,
        help="passes over all data after each round (default %(default)s)",
    )
    parser.add_argument(
        "--lr", type=bounded(float, 1e-8, 1.0), default=1e-3, help="Adam learning rate (default %(default)s)"
    )
    parser.add_argument("--seed", type=bounded(int, 0, 2**31 - 1), default=0, help="seed (default %(default)s)")
    parser.add_argument(
        "--obstacles-relative",
        action="store_true",
        help="a fresh module feeds its obstacle LSTM obstacle positions relative to each robot (model "
        "option obstacles_relative; train it on with model: {obstacles_relative: true}) (default: the paper's)",
    )
    parser.add_argument(
        "--obstacle-scale",
        type=bounded(float, 1e-3, 1000.0),
        default=1.0,
        metavar="K",
        help="a fresh module multiplies the obstacle positions its LSTM gets by K (model option "
        "obstacle_position_scale; 10 reads them in decimetres) (default %(default)s: the paper's)",
    )
    parser.add_argument(
        "--model",
        metavar="KEY=VALUE",
        type=setting,
        action="append",
        default=[],
        help="a fresh module's model option (repeatable), e.g. process_hidden=128: the keys of "
        "EncircleModelConfig, as in a config's model section; train it on with the same model section "
        "(default: the paper's network)",
    )
    parser.add_argument(
        "--obstacle-weight",
        type=bounded(float, 1e-3, 1000.0),
        default=1.0,
        metavar="W",
        help="weigh the robot observations where the obstacles change the controller's action (its "
        "avoidance steps, 5-7 %% of them) W times in the fit; labelling then costs twice as much "
        "(default %(default)s: all alike)",
    )
    parser.add_argument(
        "--scripted-param",
        metavar="KEY=VALUE",
        type=setting,
        action="append",
        default=[],
        help="a setting of the labelling controller (repeatable), e.g. approach_rate=8: the fields of "
        "rllib_encircle.policies.ScriptedParams, as in a config's ppo.teacher_params and encircle eval "
        "--scripted-param (default: its defaults)",
    )
    parser.add_argument(
        "--label-temperature",
        type=bounded(float, 0.0, 100.0),
        default=0.0,
        metavar="T",
        help="0: fit the controller's actions; above 0: fit softmax(-cost / T) over its plan costs for each "
        "first action, so near-ties are not fitted as one right and one wrong action (0.3-1 did best in "
        "docs/RESULTS.md's clone-fidelity runs; default %(default)s)",
    )
    parser.add_argument(
        "--init",
        metavar="PATH",
        help="start from this trained policy (checkpoint or module dir, e.g. an earlier clone) instead of "
        "fresh weights; a module with fewer actions than the task (four pushes, with --actions fine) gets the "
        "new ones, each starting 2 logits below the action it is copied from, so it acts greedily as before "
        "(default: fresh weights)",
    )


def run_imitate(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """Validate the options into :class:`ImitationParams`, run :func:`imitate`, print where it went."""
    # Lazy: the fitting imports torch, which must load after main() chose how its threads wait (cpu_waiting),
    # and which --help and option errors need not pay for.
    from rllib_encircle.offline.imitation import imitate, starting_policy

    check_output_folder(parser, "--out", args.out)
    try:
        EncircleModelConfig.from_dict(dict(args.model))
    except ValueError as err:
        parser.error(f"--model: {err}")
    try:
        ScriptedParams.from_dict(dict(args.scripted_param), "--scripted-param")  # errors name the option
        env = EnvConfig(
            n_robots=min(args.robots),
            n_obstacles=args.obstacles,
            target_speed=args.target_speed[0],
            frame=args.frame,
            **ACTION_SETS[args.actions],
            max_robots=max(8, max(args.robots)),
            max_obstacles=max(4, args.obstacles),
        )
        params = ImitationParams(
            team_sizes=args.robots,
            target_speeds=args.target_speed,
            episodes=args.episodes,
            rounds=args.rounds,
            epochs=args.epochs,
            lr=args.lr,
            seed=args.seed,
            env=env,
            obstacle_weight=args.obstacle_weight,
            teacher_params=dict(args.scripted_param),
            label_temperature=args.label_temperature,
            model_config={
                **dict(args.model),
                **({"obstacles_relative": True} if args.obstacles_relative else {}),
                **({"obstacle_position_scale": args.obstacle_scale} if args.obstacle_scale != 1.0 else {}),
            },
        )
    except ValueError as err:
        parser.error(str(err))
    init = None
    if args.init is not None and (args.obstacles_relative or args.obstacle_scale != 1.0 or args.model):
        parser.error(
            "--model, --obstacles-relative, --obstacle-scale: only for a fresh module; --init continues a module "
            "as it was built"
        )
    if args.init is not None:
        try:
            frame = trained_frame(args.init)
            init = starting_policy(env, args.init)
        except (FileNotFoundError, ValueError) as err:
            parser.error(f"--init: {err}")
        if frame is not None and frame != args.frame:
            parser.error(
                f"--init {args.init!r} was trained in the {frame!r} frame; this task uses --frame {args.frame!r}"
            )
    summary = imitate(params, args.out, log=lambda line: print(line, flush=True), init=init)
    last = summary["rounds"][-1]
    print(
        f"wrote {args.out} (agreement with the scripted controller {100 * last['agreement']:.1f}% on "
        f"{last['rows']} rows); continue it with: encircle train --restore {args.out} ..."
    )
    return 0
