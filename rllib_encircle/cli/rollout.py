"""``encircle rollout``: record a policy's episodes as MCAP files for Foxglove."""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

from rllib_encircle.argtypes import bounded
from rllib_encircle.cli.common import (
    actions_note,
    add_policy_arguments,
    add_shield_arguments,
    add_task_arguments,
    check_output_folder,
    eval_config,
    policy_of,
    shield_params,
)
from rllib_encircle.episode_log.live import DEFAULT_HOST, DEFAULT_PORT, LiveView
from rllib_encircle.episode_log.metadata import MAX_EPISODE, MAX_STAGE, EpisodeMeta, run_name
from rllib_encircle.episode_log.writer import COMPRESSIONS, PART_SUFFIX, part_path
from rllib_encircle.policies.shield import ShieldedPolicy
from rllib_encircle.rollout import Interrupted, RolloutResult, catch_stop_signals, rollout_episodes


def register(sub: argparse._SubParsersAction[Any]) -> argparse.ArgumentParser:
    """Add ``encircle rollout`` to the subcommands ``sub``."""
    ro = sub.add_parser(
        "rollout",
        help="record episodes as MCAP files for Foxglove",
        description=(
            "Run a policy for --episodes episodes and write each one to --out as an MCAP file "
            "(RUN_sSTAGE_eEPISODE.mcap, so a listing sorts by run, stage, episode): a top-down scene, "
            "per-step metrics and the config, seeds and outcome as metadata. Open them in Foxglove with "
            "foxglove/encircle_layout.json; check them with 'encircle mcap info', draw them with 'encircle "
            "mcap render'. A file is renamed from .mcap.part to .mcap only once its episode is complete."
        ),
    )
    add_policy_arguments(ro)
    add_shield_arguments(ro)
    ro.add_argument("--out", metavar="DIR", required=True, help="folder for the episode files (created if missing)")
    ro.add_argument(
        "--episodes",
        type=bounded(int, 1, MAX_EPISODE + 1),
        default=5,
        help="episodes to record, one file each (default %(default)s)",
    )
    add_task_arguments(ro)
    ro.add_argument(
        "--run",
        dest="run_name",  # "run" holds the subcommand's function
        metavar="NAME",
        default=None,
        help="run name at the start of every file name (default: the policy name or the checkpoint's folder name; "
        "characters other than letters, digits and '-' become '-')",
    )
    ro.add_argument(
        "--stage",
        type=bounded(int, 0, MAX_STAGE),
        default=0,
        help=f"curriculum stage in the file names, in [0, {MAX_STAGE}] (default %(default)s)",
    )
    ro.add_argument(
        "--compression", choices=tuple(COMPRESSIONS), default="zstd", help="chunk compression (default %(default)s)"
    )
    live = ro.add_argument_group("live view (Foxglove: Open connection -> Foxglove WebSocket -> the printed URL)")
    live.add_argument(
        "--live",
        action="store_true",
        help="also serve the episodes as they are recorded over Foxglove's WebSocket protocol (the same topics "
        "and messages as the files)",
    )
    live.add_argument("--live-host", default=DEFAULT_HOST, help="address to listen on (default %(default)s: this "
                      "machine only; the server has no authentication)")  # fmt: skip
    live.add_argument(
        "--live-port", type=bounded(int, 0, 65535), default=DEFAULT_PORT, help="TCP port, 0 for any free one "
        "(default %(default)s)"
    )  # fmt: skip
    live.add_argument(
        "--live-speed",
        type=bounded(float, 0.0, 1000.0),
        default=1.0,
        help="pace of the live messages, x real time (default %(default)s; 0: as fast as they come)",
    )
    live.add_argument(
        "--live-wait",
        type=bounded(float, 0.0, 86_400.0),
        default=60.0,
        metavar="SECONDS",
        help="wait this long for a viewer to subscribe before the first episode (default %(default)s; 0: start "
        "at once)",
    )
    ro.set_defaults(run=run_rollout, subparser=ro)
    return ro


def run_rollout(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``encircle rollout``: record episodes as MCAP files, one line per file."""
    try:
        config = eval_config(args)
    except ValueError as err:
        parser.error(str(err))
    shield = shield_params(args, parser)
    check_output_folder(parser, "--out", args.out)
    if not args.live and any(
        getattr(args, name) != default
        for name, default in (
            ("live_host", DEFAULT_HOST),
            ("live_port", DEFAULT_PORT),
            ("live_speed", 1.0),
            ("live_wait", 60.0),
        )
    ):
        parser.error("the --live-* options need --live")
    policy, label = policy_of(args, config, parser)
    shown = actions_note(args)
    if shield is not None:
        policy = ShieldedPolicy(policy, config, shield)
        shown += f" shield ({shield.label()})"
    view = None
    if args.live:
        try:
            view = LiveView(host=args.live_host, port=args.live_port, speed=args.live_speed)
        except OSError as err:
            parser.error(f"argument --live-port: {err}")
        print(f"live view at {view.url} (Foxglove: Open connection -> Foxglove WebSocket)", flush=True)
        if args.live_wait > 0 and not view.wait_for_viewer(args.live_wait):
            print(f"no viewer subscribed within {args.live_wait:g} s; recording anyway", flush=True)
    if args.checkpoint is not None:
        kind = "checkpoint"
        folder, base = os.path.split(os.path.normpath(label))
        # Tune and the trainer name checkpoints checkpoint_00000N inside the run folder: keep the run's name.
        default_run = f"{os.path.basename(folder)}-{base}" if base.startswith("checkpoint") else base
    else:
        default_run = args.policy or "scripted"
        kind = "random" if default_run == "random" else "scripted"  # scripted_clear is the scripted controller
    run = run_name(args.run_name if args.run_name is not None else default_run)
    finished: list[RolloutResult] = []

    def report(result: RolloutResult) -> None:
        finished.append(result)
        o = result.outcome
        verdict = f"encircled in {o.length} steps" if o.success else f"not encircled in {o.length} steps"
        collisions = f", collisions at {o.collision_steps} steps" if o.collided else ""
        print(f"wrote {result.path} ({verdict}{collisions})", flush=True)

    print(
        f"policy={label}{shown} n={config.n_robots} m={config.n_obstacles} "
        f"v_T={config.target_speed} frame={config.frame} seed={args.seed} -> {args.out}"
    )
    try:
        with catch_stop_signals() as stop:
            results = rollout_episodes(
                policy,
                config,
                args.out,
                args.episodes,
                seed=args.seed,
                run=run,
                stage=args.stage,
                policy_label=label + shown,
                policy_kind=kind,
                compression=args.compression,
                on_episode=report,
                check=stop.check,
                mirror=None if view is None else view.mirror,
            )
            if view is not None:
                view.drain()
    except RuntimeError as err:  # spawn gives up on a layout that does not fit the arena
        parser.error(f"arguments --robots/--obstacles: {err}")
    except BrokenPipeError:  # stdout's reader went away: main() stops quietly
        raise
    except OSError as err:  # the disk refused a write (full, quota, file-size limit): one line, no traceback
        # A failed write has no file name: it is the episode in progress, left as its .part (or not yet there).
        in_progress = EpisodeMeta(run=run, stage=args.stage, episode=len(finished)).file_name
        name = err.filename if err.filename is not None else part_path(os.path.join(args.out, in_progress))
        print(f"encircle rollout: error: cannot write {name}: {err.strerror or err}", file=sys.stderr)
        return 1
    except Interrupted as interrupted:
        print(
            f"encircle rollout: {interrupted}; finished files are complete, the episode in progress is left as "
            f"*{PART_SUFFIX}",
            file=sys.stderr,
        )
        return 128 + interrupted.signum
    finally:
        if view is not None:
            view.close()
    successes = sum(r.outcome.success for r in results)
    print(f"{len(results)} files in {args.out}, {successes} encircled")
    return 0
