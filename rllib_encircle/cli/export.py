"""``encircle export``: a trained module as the pieces one robot runs, as ONNX graphs and/or one safetensors file."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rllib_encircle.argtypes import bounded
from rllib_encircle.cli.common import check_output_file, check_output_folder, make_parent

EXPORT_EXTRA = "pip install 'rllib-encircle[export]'"
DEFAULT_OBSTACLE_SLOTS = 8


def register(sub: argparse._SubParsersAction[Any]) -> argparse.ArgumentParser:
    """Add ``encircle export`` to the subcommands ``sub``."""
    ex = sub.add_parser(
        "export",
        help="a trained module as one robot's policy: ONNX graphs (encode, rounds, decide) and/or safetensors",
        description=(
            "Cut a trained module into the pieces one robot runs each step (its own sensing in, K rounds of "
            "messages with its neighbours, its action out; see rllib_encircle.onboard) and write them: --onnx DIR "
            "writes encode.onnx, the round graph(s), decide.onnx and robot.json (the manifest: call order, sizes, "
            "message layout), checked in ONNX Runtime against torch before it returns; --safetensors FILE writes "
            "the weights and config for the torch runtime (onboard.weights.load_robot_policy: torch only, no Ray)."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    ex.add_argument("module", metavar="MODULE", help="a module folder or algorithm checkpoint (as eval --checkpoint)")
    ex.add_argument("--onnx", metavar="DIR", default=None, help="write the ONNX graphs and robot.json into this folder")
    ex.add_argument("--safetensors", metavar="FILE", default=None, help="write the weights and config to this file")
    ex.add_argument(
        "--obstacle-slots",
        type=bounded(int, 1, 64),
        default=DEFAULT_OBSTACLE_SLOTS,
        help="obstacles one robot feeds the ONNX encoder (its nearest ones), in [1, 64]",
    )
    ex.set_defaults(run=run_export, subparser=ex)
    return ex


def run_export(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``encircle export``: check every output before loading anything, then write and verify."""
    if args.onnx is None and args.safetensors is None:
        parser.error("give --onnx DIR, --safetensors FILE or both: nothing to write")
    if args.onnx is not None:
        check_output_folder(parser, "--onnx", args.onnx)
        try:
            # Lazy: the optional export extra, and the exporter takes seconds to import.
            import onnxruntime  # noqa: F401  (checked now, before any work)
            import onnxscript  # noqa: F401

            from rllib_encircle.onboard.onnx_export import OnnxPieces, export_onnx
        except ImportError as err:
            parser.error(f"argument --onnx: needs the export extra ({EXPORT_EXTRA}): {err}")
    check_output_file(parser, "--safetensors", args.safetensors)
    # Lazy: torch and Ray (the module class) take seconds; `encircle --help` loads this module.
    from rllib_encircle.onboard.robot import TorchPieces
    from rllib_encircle.onboard.robot_policy import RobotPolicy
    from rllib_encircle.onboard.team import largest_difference
    from rllib_encircle.onboard.weights import load_robot_policy, save_robot_policy
    from rllib_encircle.policies.learned import load_policy

    try:
        learned = load_policy(args.module)
    except (FileNotFoundError, ValueError, ImportError) as err:
        parser.error(f"argument MODULE: {err}")
    policy = RobotPolicy.from_module(learned.module)
    if args.safetensors is not None:
        make_parent(args.safetensors)
        save_robot_policy(policy, args.safetensors)
        worst = largest_difference(TorchPieces(policy), TorchPieces(load_robot_policy(args.safetensors)))
        print(
            f"wrote {args.safetensors} ({Path(args.safetensors).stat().st_size:,} bytes; "
            f"reloaded: logits within {worst:.1e})"
        )
    if args.onnx is not None:
        export_onnx(policy, args.onnx, obstacle_slots=args.obstacle_slots, source=str(learned.source))
        worst = largest_difference(TorchPieces(policy), OnnxPieces(args.onnx))
        files = sorted(p.name for p in Path(args.onnx).iterdir())
        print(f"wrote {args.onnx}: {', '.join(files)} (ONNX Runtime vs torch: logits within {worst:.1e})")
    return 0
