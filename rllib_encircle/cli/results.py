"""``encircle results [run] RUN_DIR``, ``encircle results grid``, ``encircle results robustness`` and ``encircle
results ceiling``: a run's tables, one policy on a grid of tasks beside the paper's figures, one policy under
faults, or how often a contact-free encirclement exists at all."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, cast

from rllib_encircle.argtypes import bounded
from rllib_encircle.cli.common import (
    MAX_EPISODES,
    MAX_TEAM,
    Parser,
    actions_note,
    add_policy_arguments,
    add_setting_arguments,
    add_shield_arguments,
    check_output_file,
    config_for,
    make_parent,
    policy_maker,
    shield_params,
    with_shield,
)
from rllib_encircle.reports.ceiling import layout_ceiling
from rllib_encircle.reports.grid import GRIDS, grid_heading, grid_json, grid_tables, run_grid
from rllib_encircle.reports.paper import PAPERS
from rllib_encircle.reports.robustness import CONDITIONS, robustness_json, robustness_table, run_robustness
from rllib_encircle.reports.run_log import ResultsError, recipe_paper
from rllib_encircle.reports.run_tables import NO_PAPER, run_report
from rllib_encircle.sim.config import EnvConfig


def register(sub: argparse._SubParsersAction[Any]) -> argparse.ArgumentParser:
    """Add ``encircle results`` and its subcommands to the subcommands ``sub``."""
    results = cast(
        Parser,
        sub.add_parser(
            "results",
            help="a training run's per-stage tables beside the paper's, or one policy on the paper's grid",
            description=(
                "'encircle results RUN_DIR' (short for 'encircle results run RUN_DIR') prints a training run's "
                "tables; 'encircle results grid' tests one policy on the tasks of the paper's Table II or III. "
                "Both put the paper's published figures beside ours."
            ),
        ),
    )
    results.default_subcommand = "run"
    inner = results.add_subparsers(dest="results_command", required=True, metavar="COMMAND")
    run = inner.add_parser(
        "run",
        help="a training run's tables: per stage, and its final test (the default: encircle results RUN_DIR)",
        description=(
            "Print a curriculum run's results as Markdown tables in the paper's format. Per stage: n, m, v_T, "
            "the evaluation S% at which the stage passed (or its last evaluation when it did not pass; the "
            "'S% from' column says which), UN (updates in the stage), env steps, wall minutes and cumulative "
            "UN. Then the final test: S%, collision-free S%, MPR, MEL and collision %. --paper table1 or table2 "
            "puts the paper's stages (S%, UN) and final test beside ours, and the ratio of env steps, ours over "
            "the paper's; table3 its cell for our final test's task. Reads the run's files only (no Ray). Exit "
            "status 2, with one line, when there is nothing to read."
        ),
    )
    run.add_argument(
        "run_dir",
        metavar="RUN_DIR",
        type=Path,
        help="a run folder of encircle train (its phases' trials), a Tune trial directory or experiment directory",
    )
    run.add_argument(
        "--paper",
        choices=(*PAPERS, NO_PAPER),
        default=None,
        help="put the paper's Table I (stationary), II (moving) or III (generalization) figures beside ours "
        "(default: the table of the run's recipe, else none)",
    )
    run.set_defaults(run=run_results, subparser=run)

    grid = inner.add_parser(
        "grid",
        help="test one policy, without fine-tuning, on the tasks of the paper's Table II or III",
        description=(
            "Evaluate one policy on every task of a grid and print S% per cell (ours / paper's) and then "
            "collision-free S%, rows by v_T and m, columns by n. --paper table2: n = 2 ... 8 at v_T = 0.2, "
            "0.4, 0.6, m = 2 (the paper's moving curriculum, each stage's S%); table3: n = 3 ... 7, m = 2, 3, "
            "4 at v_T = 0.4 (the paper's generalization test of a policy trained at n = 5, m = 2). --robots, "
            "--obstacles and --target-speed replace the paper's axes. Each cell is what 'encircle eval "
            "--robots N --obstacles M --target-speed V --episodes E --seed S' prints for it."
        ),
    )
    add_policy_arguments(grid)
    add_shield_arguments(grid)
    grid.add_argument(
        "--paper", choices=tuple(GRIDS), required=True, help="whose grid and figures: the paper's table2 or table3"
    )
    grid.add_argument(
        "--robots",
        type=bounded(int, 2, MAX_TEAM),
        nargs="+",
        default=None,
        metavar="N",
        help=f"team sizes n, each in [2, {MAX_TEAM}] (default: the paper's)",
    )
    grid.add_argument(
        "--obstacles",
        type=bounded(int, 0, MAX_TEAM),
        nargs="+",
        default=None,
        metavar="M",
        help=f"obstacle counts m, each in [0, {MAX_TEAM}] (default: the paper's)",
    )
    grid.add_argument(
        "--target-speed",
        type=bounded(float, 0.0, 10.0),
        nargs="+",
        default=None,
        metavar="V",
        help="escape speeds v_T of the target in m/s, each in [0, 10] (default: the paper's)",
    )
    grid.add_argument(
        "--episodes", type=bounded(int, 1, MAX_EPISODES), default=500, help="episodes per cell (default %(default)s)"
    )
    add_setting_arguments(grid)
    grid.add_argument("--json", metavar="OUT", default=None, help="write every cell's figures to this file")
    grid.set_defaults(run=run_results_grid, subparser=grid)

    robust = inner.add_parser(
        "robustness",
        help="test one policy under lost messages, sensing noise, a robot dropping out, shorter radio range",
        description=(
            "Evaluate one policy on one task under each fault of a fixed grid and print collision-free S%, S% and "
            "the change in S% from the clean run: "
            + "; ".join(c.label() for c in CONDITIONS)
            + ". Every row runs the same episodes (the same --seed, so the same layouts); each is what 'encircle "
            "eval' prints with the matching --message-loss, --position-noise, --velocity-noise, --dropout-step or "
            "--comm-range (rllib_encircle/sim/disturbance.py says what each does)."
        ),
    )
    add_policy_arguments(robust)
    robust.add_argument("--robots", type=bounded(int, 3, MAX_TEAM), default=8, help="team size n (default 8)")
    robust.add_argument("--obstacles", type=bounded(int, 0, MAX_TEAM), default=2, help="obstacles m (default 2)")
    robust.add_argument(
        "--target-speed", type=bounded(float, 0.0, 10.0), default=0.0, help="escape speed v_T in m/s (default 0)"
    )
    robust.add_argument(
        "--episodes", type=bounded(int, 1, MAX_EPISODES), default=500, help="episodes per row (default %(default)s)"
    )
    add_setting_arguments(robust)
    robust.add_argument("--json", metavar="OUT", default=None, help="write every row's figures to this file")
    robust.set_defaults(run=run_results_robustness, subparser=robust)

    ceiling = inner.add_parser(
        "ceiling",
        help="how many fresh layouts admit an encirclement that touches no obstacle: collision-free S%%'s ceiling",
        description=(
            "Draw --layouts start layouts of the task (seeded by --seed, as encircle eval draws them) and search "
            "each for n positions that pass the success test (Definition 1) while no robot touches an obstacle "
            "or another robot, on a grid of 1 degree and 9 radii across the tolerance band. The share that "
            "admits one bounds collision-free S%% from above for a target that stands still: the search ignores "
            "how the robots get there. No policy runs."
        ),
    )
    ceiling.add_argument("--robots", type=bounded(int, 2, 16), default=8, help="team size n, in [2, 16] (default 8)")
    ceiling.add_argument(
        "--obstacles", type=bounded(int, 0, MAX_TEAM), default=2, help="obstacles m (default %(default)s)"
    )
    ceiling.add_argument(
        "--layouts", type=bounded(int, 1, 100_000), default=1000, help="layouts drawn (default %(default)s)"
    )
    ceiling.add_argument("--seed", type=bounded(int, 0, 2**32 - 1), default=0, help="layout seed (default 0)")
    ceiling.add_argument("--json", metavar="OUT", default=None, help="write the counts to this file")
    ceiling.set_defaults(run=run_results_ceiling, subparser=ceiling)
    return results


def run_results(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """Print the run's report; nothing to read is one line on stderr and exit status 2."""
    try:
        report = run_report(args.run_dir, args.paper if args.paper is not None else recipe_paper(args.run_dir))
    except ResultsError as err:
        print(f"encircle results: error: {err}", file=sys.stderr)
        return 2
    print(report)
    return 0


def run_results_grid(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """Evaluate the policy on every cell, print the heading and the two tables, write the JSON if asked."""
    shield = shield_params(args, parser)
    check_output_file(parser, "--json", args.json)
    axes = GRIDS[args.paper]
    robots = sorted(set(args.robots or axes.robots))
    obstacles = sorted(set(args.obstacles or axes.obstacles))
    speeds = sorted(set(args.target_speed if args.target_speed is not None else axes.target_speeds))
    try:
        configs = [config_for(args, n, m, v) for v in speeds for m in obstacles for n in robots]
    except ValueError as err:
        parser.error(str(err))
    make, label = with_shield(*policy_maker(args, configs[0], parser), shield)
    try:
        results = run_grid(make, configs, args.episodes, args.seed, progress=True)
    except RuntimeError as err:  # spawn gives up on a layout that does not fit the arena
        parser.error(f"arguments --robots/--obstacles: {err}")
    actions = "sampled" if args.sample else "greedy"
    print(grid_heading(label + actions_note(args), args.checkpoint, results, actions, args.seed) + "\n")
    print(grid_tables(results, args.paper))
    if args.json is not None:
        out = Path(args.json)
        make_parent(out)
        tmp = out.with_name(f".{out.name}.tmp")
        data = grid_json(label, args.checkpoint, args.paper, actions, args.seed, results)
        tmp.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", encoding="utf-8")
        tmp.replace(out)
        print(f"\nwrote {out}")
    return 0


def run_results_robustness(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """Evaluate the policy under every condition, print the table, write the JSON if asked."""
    check_output_file(parser, "--json", args.json)
    try:
        task = config_for(args, args.robots, args.obstacles, args.target_speed)
    except ValueError as err:
        parser.error(str(err))
    make, label = policy_maker(args, task, parser)
    try:
        rows = run_robustness(make, task, args.episodes, args.seed, progress=True)
    except RuntimeError as err:  # spawn gives up on a layout that does not fit the arena
        parser.error(f"arguments --robots/--obstacles: {err}")
    actions = "sampled" if args.sample else "greedy"
    print(
        f"policy={label}{actions_note(args)} n={task.n_robots} m={task.n_obstacles} v_T={task.target_speed} "
        f"{actions}, {args.episodes} episodes per row, seed {args.seed}\n"
    )
    print(robustness_table(rows))
    if args.json is not None:
        out = Path(args.json)
        make_parent(out)
        tmp = out.with_name(f".{out.name}.tmp")
        tmp.write_text(json.dumps(robustness_json(label, task, args.seed, rows), indent=2, allow_nan=False) + "\n",
                       encoding="utf-8")  # fmt: skip
        tmp.replace(out)
        print(f"\nwrote {out}")
    return 0


def run_results_ceiling(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """Search every layout, print the shares, write the JSON if asked."""
    check_output_file(parser, "--json", args.json)
    try:
        defaults = EnvConfig()
        task = EnvConfig(
            n_robots=args.robots,
            n_obstacles=args.obstacles,
            max_robots=max(defaults.max_robots, args.robots),
            max_obstacles=max(defaults.max_obstacles, args.obstacles),
        )
        found = layout_ceiling(task, args.layouts, args.seed)
    except (ValueError, RuntimeError) as err:  # spawn gives up on a layout that does not fit the arena
        parser.error(f"arguments --robots/--obstacles: {err}")
    shares = found.as_dict()
    print(
        f"n={args.robots} m={args.obstacles}, {args.layouts} layouts of seed {args.seed}: a contact-free "
        f"encirclement exists in {100 * shares['contact_free_possible_rate']:.1f} % "
        f"(obstacle on the circle in {100 * shares['obstacle_on_circle_rate']:.1f} %, of those "
        f"{100 * shares['contact_free_possible_on_circle_rate']:.1f} % possible)"
    )
    if args.json is not None:
        out = Path(args.json)
        make_parent(out)
        tmp = out.with_name(f".{out.name}.tmp")
        data = {"n_robots": args.robots, "n_obstacles": args.obstacles, "seed": args.seed, **shares}
        tmp.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", encoding="utf-8")
        tmp.replace(out)
        print(f"wrote {out}")
    return 0
