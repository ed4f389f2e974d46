"""``encircle sharpen``: a trained module whose sampled actions are closer to its greedy ones.

PPO learns from sampled actions, while the paper evaluates greedily. At n = 8, v_T = 0.6 the two part ways:
the one-run Table II module encircles in 88.6 % of greedy episodes but in 5.6 % of sampled ones, since eight
robots each drawing 50 actions from a soft policy rarely all get it right. PPO then learns from episodes that
are almost all failures. Multiplying the actor's output layer (weights and bias) by a factor f multiplies every
logit by f: the argmax, so the greedy policy, is unchanged, and the sampling distribution becomes the softmax at
temperature 1 / f (at f = 4 the same module's sampled success is 73.8 %). The result is an ordinary module dir;
``encircle train --restore`` fine-tunes it as it is, so PPO's ratio and entropy terms see the sharper policy.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

MAX_FACTOR = 100.0
"""Largest factor accepted: beyond it a float32 softmax is a one-hot anyway."""
SHARPEN_FILE = "sharpen.json"
"""What the written module dir records of its making: the source dir and the factor."""


def check_factor(factor: float) -> float:
    """``factor`` if it is a finite number in (0, MAX_FACTOR]; else ``ValueError`` naming ``factor``."""
    if isinstance(factor, bool) or not isinstance(factor, (int, float)) or not math.isfinite(factor):
        raise ValueError(f"factor must be a finite number in (0, {MAX_FACTOR:g}], got {factor!r}")
    if not 0.0 < factor <= MAX_FACTOR:
        raise ValueError(f"factor={factor!r} is out of range (0, {MAX_FACTOR:g}]")
    return float(factor)


def factor_option(text: str) -> float:
    """argparse ``type`` of ``--factor``: a float in (0, MAX_FACTOR]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--factor must be a number in (0, {MAX_FACTOR:g}], got {text!r}") from None
    try:
        return check_factor(value)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err).replace("factor", "--factor", 1)) from None


def sharpen_actor(module: Any, factor: float) -> None:
    """Multiply the logits (B, n_actions) of ``module``'s actor by ``factor``, in place: its last layer's
    weight (n_actions, hidden) and bias (n_actions,) are scaled. Greedy actions are unchanged; sampled
    actions follow softmax(factor * logits)."""
    import torch

    factor = check_factor(factor)
    last = module.actor.net[-1]
    with torch.no_grad():
        last.weight.mul_(factor)
        last.bias.mul_(factor)


def write_sharpened(source: str | Path, out: str | Path, factor: float) -> Path:
    """Read the module at ``source`` (a module dir or an algorithm checkpoint), sharpen it by ``factor`` and
    write it as a module dir at ``out`` with the source's ``config.json`` (its task) and ``sharpen.json``.

    Written beside ``out`` and renamed into place, so an interrupted call leaves no half dir.

    Raises:
        ValueError: a bad factor, ``out`` equal to the source, or a source without a module.
        FileNotFoundError: ``source`` does not exist.
    """
    from rllib_encircle.policies.learned import find_module_dir
    from rllib_encircle.policies.safe_load import load_module
    from rllib_encircle.training.module_dir import write_module_dir

    factor = check_factor(factor)
    module_dir = find_module_dir(source)
    target = Path(out).resolve()  # RLlib's save_to_path reads a relative path as a URI
    if target == module_dir.resolve():
        raise ValueError(f"--out {str(out)!r} is the source module dir; write the sharpened module elsewhere")
    module = load_module(module_dir)
    sharpen_actor(module, factor)
    record = {"source": str(module_dir.resolve()), "factor": factor}
    files = {SHARPEN_FILE: json.dumps(record, indent=2) + "\n"}
    config = module_dir / "config.json"
    if config.is_file():
        files["config.json"] = config.read_text()
    return write_module_dir(module, target, files)


def add_sharpen_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``encircle sharpen`` options."""
    parser.add_argument("checkpoint", metavar="CHECKPOINT", help="module dir or algorithm checkpoint to read")
    parser.add_argument("--out", required=True, metavar="DIR", help="module dir to write (replaced if it exists)")
    parser.add_argument(
        "--factor",
        type=factor_option,
        required=True,
        help=f"multiply every logit by this, in (0, {MAX_FACTOR:g}]: sampling at temperature 1 / factor "
        "(4: temperature 0.25); greedy actions do not change",
    )


def run_sharpen(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """Write the sharpened module; print where it went."""
    try:
        out = write_sharpened(args.checkpoint, args.out, args.factor)
    except (ValueError, FileNotFoundError) as err:
        parser.error(str(err))
    print(f"sharpened x{args.factor:g}: {out}")
    return 0
