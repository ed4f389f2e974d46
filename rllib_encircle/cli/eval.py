"""``encircle eval``: run a policy on the simulator and print collision-free S%, S%, MPR, MEL and collisions."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from typing import Any

from rllib_encircle.argtypes import bounded
from rllib_encircle.cli.common import (
    MAX_EPISODES,
    actions_note,
    add_policy_arguments,
    add_shield_arguments,
    add_task_arguments,
    check_output_file,
    eval_config,
    make_parent,
    policy_maker,
    shield_params,
    with_shield,
)
from rllib_encircle.evaluation import evaluate
from rllib_encircle.policies.base import BlindPolicy
from rllib_encircle.policies.shield import ShieldedPolicy
from rllib_encircle.reports.failures import MAX_EPISODES as MAX_REPORT_EPISODES
from rllib_encircle.reports.failures import failure_modes, format_modes
from rllib_encircle.reports.obstacles import obstacle_report
from rllib_encircle.sim.disturbance import MAX_NOISE, Disturbance

REPORTS = ("failures", "obstacles")
"""``--report`` choices: what blocks Definition 1 in the failed episodes; collisions with obstacles seen and hidden."""


def register(sub: argparse._SubParsersAction[Any]) -> argparse.ArgumentParser:
    """Add ``encircle eval`` to the subcommands ``sub``."""
    ev = sub.add_parser(
        "eval",
        help="evaluate a policy on the simulator: collision-free S%%, S%%, MPR, MEL and collision rate",
        description=(
            "Run a policy for --episodes episodes on the batched simulator and print the collision-free success "
            "rate (encircled with no collision at any step: the headline figure), the paper's success rate (S%), "
            "mean per-step reward (MPR) and mean length of successful episodes (MEL), and the collision rate. "
            "Episodes are counted when they start, so the estimate is unbiased. --report adds diagnostics of "
            "the same policy on the same task."
        ),
    )
    add_policy_arguments(ev)
    add_task_arguments(ev)
    ev.add_argument(
        "--episodes",
        type=bounded(int, 1, MAX_EPISODES),
        default=500,
        help="episodes to run, at least 1 (default %(default)s)",
    )
    ev.add_argument(
        "--num-worlds",
        type=bounded(int, 1, 100_000),
        default=None,
        help="worlds stepped together (default min(episodes, 100)); results depend on it",
    )
    ev.add_argument(
        "--hide-obstacles",
        action="store_true",
        help="every robot observation with its obstacles masked out: a policy that steers around what it "
        "sees collides more blind (the obstacles are still there)",
    )
    add_shield_arguments(ev)
    faults = ev.add_argument_group(
        "faults (rllib_encircle/sim/disturbance.py; encircle results robustness runs a grid of them)"
    )
    faults.add_argument(
        "--message-loss",
        type=bounded(float, 0.0, 1.0),
        default=0.0,
        metavar="P",
        help="each step each directed link is down with probability P, in [0, 1], for all K rounds (default 0)",
    )
    faults.add_argument(
        "--position-noise",
        type=bounded(float, 0.0, MAX_NOISE),
        default=0.0,
        metavar="SIGMA",
        help=f"each robot senses its own position off by N(0, SIGMA^2) m per axis, SIGMA in [0, {MAX_NOISE:g}] "
        "(default 0)",
    )
    faults.add_argument(
        "--velocity-noise",
        type=bounded(float, 0.0, MAX_NOISE),
        default=0.0,
        metavar="SIGMA",
        help=f"each robot senses its own velocity off by N(0, SIGMA^2) m/s per axis, SIGMA in [0, {MAX_NOISE:g}] "
        "(default 0)",
    )
    faults.add_argument(
        "--dropout-step",
        type=bounded(int, 1, 100_000),
        default=None,
        metavar="STEP",
        help="at this step the team's first robot stops and leaves; the others must encircle without it (needs n >= 3)",
    )
    faults.add_argument(
        "--comm-range",
        type=bounded(float, 0.01, 100.0),
        default=None,
        metavar="M",
        help="communication range in m, in [0.01, 100], replacing the task's (1 m): robots farther apart do not "
        "hear each other",
    )
    ev.add_argument(
        "--report",
        choices=REPORTS,
        action="append",
        default=[],
        help="after the table (repeatable): 'failures', what blocks Definition 1 at the end of the failed "
        "episodes (on or off the circle, uneven gaps); 'obstacles', collisions by kind with the obstacles seen "
        f"and hidden, and agreement with the scripted controller where obstacles change its action. Each runs "
        f"its own --episodes episodes side by side (at most {MAX_REPORT_EPISODES:,})",
    )
    ev.add_argument("--json", metavar="OUT", default=None, help="write the metrics as JSON to this file")
    ev.add_argument("--render", metavar="OUT.png", default=None, help="save a picture of the first episode")
    ev.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="show a progress bar on stderr (default: when stderr is a terminal)",
    )
    ev.set_defaults(run=run_eval, subparser=ev)
    return ev


def run_eval(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``encircle eval``: evaluate, print the table, write JSON and the picture if asked, print the reports."""
    try:
        config = eval_config(args)
        if args.comm_range is not None:
            config = config.replace(comm_range=args.comm_range)
        if args.message_loss:
            config = config.replace(message_loss=args.message_loss)
    except ValueError as err:
        parser.error(str(err))
    disturbance = Disturbance(
        position_noise=args.position_noise,
        velocity_noise=args.velocity_noise,
        dropout_step=args.dropout_step,
    )
    if args.dropout_step is not None and config.n_robots < 3:
        parser.error(
            f"argument --dropout-step: a robot can drop out only of teams of 3 or more, not --robots {config.n_robots}"
        )
    if args.report and (disturbance.label() != "clean" or args.comm_range is not None or args.message_loss):
        parser.error("argument --report: the reports run the clean task; leave out the fault options")
    shield = shield_params(args, parser)
    check_output_file(parser, "--json", args.json)
    check_output_file(parser, "--render", args.render)
    if args.report and args.episodes > MAX_REPORT_EPISODES:
        parser.error(f"argument --report: its episodes run side by side, at most {MAX_REPORT_EPISODES:,}")
    if args.render is not None:
        try:
            # Lazy: the renderer imports matplotlib, which takes a second that evaluations without --render skip.
            from rllib_encircle.render import render_trajectory
        except ImportError as err:
            parser.error(f"argument --render: rendering is unavailable ({err})")
    make, label = with_shield(*policy_maker(args, config, parser), shield)
    policy = BlindPolicy(make(config)) if args.hide_obstacles else make(config)
    progress = sys.stderr.isatty() if args.progress is None else args.progress
    try:
        result = evaluate(
            policy,
            config,
            episodes=args.episodes,
            seed=args.seed,
            num_worlds=args.num_worlds,
            progress=progress,
            record_first=args.render is not None,
            disturbance=disturbance,
        )
    except RuntimeError as err:  # spawn gives up on a layout that does not fit the arena
        parser.error(f"arguments --robots/--obstacles: {err}")
    blind = " (obstacles hidden)" if args.hide_obstacles else ""
    fault = "" if disturbance.label() == "clean" else f" faults: {disturbance.label()}"
    radio = "" if args.comm_range is None else f" comm_range={config.comm_range:g}"
    radio += f" message_loss={config.message_loss:g}" if config.message_loss else ""
    print(
        f"policy={label}{actions_note(args)}{blind} n={config.n_robots} m={config.n_obstacles} "
        f"v_T={config.target_speed} frame={config.frame} seed={args.seed}{radio}{fault}"
    )
    print(result.format_table())
    acting = policy.policy if isinstance(policy, BlindPolicy) else policy
    if isinstance(acting, ShieldedPolicy):
        print(f"the shield changed {100 * acting.override_rate:.1f}% of {acting.decisions:,} robot decisions")
    if args.json is not None:
        make_parent(args.json)
        with open(args.json, "w", encoding="utf-8") as f:
            data = result.to_json_dict()
            if isinstance(acting, ShieldedPolicy):
                data["shield"] = {**dataclasses.asdict(acting.shield.params), "override_rate": acting.override_rate}
            json.dump(data, f, indent=2, allow_nan=False)
            f.write("\n")
        print(f"wrote {args.json}")
    if args.render is not None:
        make_parent(args.render)
        if result.trajectory is None:
            raise RuntimeError("evaluate() recorded no trajectory although --render asked for one")
        render_trajectory(result.trajectory, config, args.render)
        print(f"wrote {args.render}")
    for report in dict.fromkeys(args.report):
        print(f"\n{report}: {args.episodes} episodes side by side, seed {args.seed}")
        if report == "failures":
            acting = BlindPolicy(make(config)) if args.hide_obstacles else make(config)
            print(format_modes(failure_modes(acting, config, args.episodes, args.seed), config))
        else:  # the policy as it is and blind, whatever --hide-obstacles says
            controller = label == "scripted"  # the default controller agrees with itself: no agreement line
            print(obstacle_report(make(config), config, args.episodes, args.seed, None if controller else 100))
    return 0
