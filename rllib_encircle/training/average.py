"""``encircle average``: one module whose weights are the mean of several modules' weights.

A PPO run at n = 8, v_T = 0.6 wanders on a plateau: its modules 10 updates apart differ by a point or two of
success, and which one a run ends with is a draw. Averaging the weights of modules from the same run (or of runs
continued one from another), as stochastic weight averaging does along a trajectory, gives one module that
sits between them. The result is an ordinary module dir: ``encircle eval --checkpoint`` and ``encircle train
--restore`` read it. All modules must have the same network (the same weight names and shapes) and the same
observation frame and action set; the first one's ``config.json`` (its task) goes with the result.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

AVERAGE_FILE = "average.json"
"""What the written module dir records of its making: the source dirs."""


def average_state(states: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The mean of ``states`` (state dicts of one network), tensor by tensor.

    Floating tensors (any shape, e.g. a layer's weight (out, in)) are averaged in float64 and cast back to their
    dtype; any other tensor (a counter) must be equal in all states and is kept.

    Raises:
        ValueError: fewer than 2 states, weight names that differ (the names given), a shape that differs
            (the name and both shapes), or a non-floating tensor that differs.
    """
    import torch

    if len(states) < 2:
        raise ValueError(f"averaging needs at least 2 modules, got {len(states)}")
    first = states[0]
    for i, state in enumerate(states[1:], start=1):
        if set(state) != set(first):
            missing, extra = sorted(set(first) - set(state)), sorted(set(state) - set(first))
            raise ValueError(f"module {i} has other weights than module 0: missing {missing}, extra {extra}")
        for key, value in state.items():
            if tuple(value.shape) != tuple(first[key].shape):
                raise ValueError(
                    f"module {i}'s weight {key!r} has shape {tuple(value.shape)}, module 0's {tuple(first[key].shape)}"
                )
    out: dict[str, Any] = {}
    for key, value in first.items():
        if value.is_floating_point():
            total = torch.stack([state[key].to(torch.float64) for state in states]).sum(dim=0)
            out[key] = (total / len(states)).to(value.dtype)
        else:
            if any(not torch.equal(state[key], value) for state in states[1:]):
                raise ValueError(f"weight {key!r} is not a floating tensor and differs between the modules")
            out[key] = value.clone()
    return out


def write_averaged(sources: Sequence[str | Path], out: str | Path) -> Path:
    """Read the modules at ``sources`` (module dirs or algorithm checkpoints), average their weights and write the
    result as a module dir at ``out``, with ``average.json`` and the first source's ``config.json`` (less a kept
    module's ``best`` record).

    Written beside ``out`` and renamed into place, so an interrupted call leaves no half dir.

    Raises:
        ValueError: fewer than 2 sources, ``out`` equal to a source, sources whose frame or action set differ
            (the field named), or networks that differ (see :func:`average_state`).
        FileNotFoundError: a source does not exist.
    """
    from rllib_encircle.cli import ACTION_FIELDS, trained_env
    from rllib_encircle.policies.learned import find_module_dir
    from rllib_encircle.policies.safe_load import load_module
    from rllib_encircle.training.module_dir import write_module_dir

    if len(sources) < 2:
        raise ValueError(f"averaging needs at least 2 modules, got {len(sources)}")
    dirs = [find_module_dir(source).resolve() for source in sources]
    target = Path(out).resolve()  # RLlib's save_to_path reads a relative path as a URI
    if target in dirs:
        raise ValueError(f"--out {str(out)!r} is one of the source module dirs; write the average elsewhere")
    # What the observations and actions mean must agree (the config.json beside each source, when it has one).
    known = [(d, env) for d, env in zip(dirs, (trained_env(str(d)) for d in dirs), strict=True) if env]
    for d, env in known[1:]:
        for key in ("frame", *ACTION_FIELDS):
            if env.get(key) != known[0][1].get(key):
                raise ValueError(
                    f"env.{key} differs between the modules: {known[0][1].get(key)!r} in {known[0][0]}, "
                    f"{env.get(key)!r} in {d}"
                )
    modules = [load_module(d) for d in dirs]
    averaged = average_state([m.state_dict() for m in modules])
    module = modules[0]
    module.load_state_dict(averaged)
    files = {AVERAGE_FILE: json.dumps({"sources": [str(d) for d in dirs]}, indent=2) + "\n"}
    config = dirs[0] / "config.json"
    if config.is_file():
        stage_config = json.loads(config.read_text(encoding="utf-8"))
        stage_config.pop("best", None)  # a kept module's evaluation (curriculum.keep_best) is not the average's
        files["config.json"] = json.dumps(stage_config, indent=2) + "\n"
    return write_module_dir(module, target, files)


def add_average_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``encircle average`` options."""
    parser.add_argument(
        "checkpoints", nargs="+", metavar="CHECKPOINT", help="two or more module dirs or algorithm checkpoints"
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="module dir to write (replaced if it exists)")


def run_average(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """Write the averaged module; print where it went."""
    try:
        out = write_averaged(args.checkpoints, args.out)
    except (ValueError, FileNotFoundError) as err:
        parser.error(str(err))
    print(f"average of {len(args.checkpoints)} modules: {out}")
    return 0
