"""Milliseconds per PPO minibatch of EncircleRLModule at n = 8, with and without its exact speed-ups.

One minibatch is what the learner does 192 times per n = 8 update: ``forward_train`` and the value head on
1,024 robot observations, a policy-gradient-like loss, backward and an Adam step. The first two variants
differ only in how the same outputs are computed (``EncircleModelConfig.fast_forward``: the exact speed-ups of
``rllib_encircle.models.fast_forward``, or the paper's pass) and start from the same weights; ``gatv2`` is the
default with GACM's dynamic attention, another network (its own initial weights), timed for its cost. All run side
by side in one process, alternating in rounds so that a noisy machine slows them alike. The learner's threads
spin (``rllib_encircle.cpu_waiting``), as in a training.

Two batches, 128 worlds of 8 robots each (all robots of a world step together, as our learner's
minibatches keep whole team views):

    spread    after 20 random steps: teams fall apart into small groups, as under a fresh policy
    gathered  after 20 greedy steps of ``--checkpoint``: a trained team around the target

Usage:
    encircle bench model                       # both batches, all variants (~2 min)
    encircle bench model --batches spread --rounds 2 --json out/bench_model.json
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

import rllib_encircle
from rllib_encircle import cpu_waiting
from rllib_encircle.policies.checkpoint_info import task_config
from rllib_encircle.policies.learned import load_policy
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.world import EncircleWorld

WORLDS, ROBOTS, OBSTACLES, STEPS = 128, 8, 2, 20
"""128 worlds of 8 robots (1,024 observations, the default PPO minibatch), 20 steps in."""
VARIANTS = {
    "fast": ({}, "default: the exact speed-ups (trimmed padding, shared team views, real rows only)"),
    "paper": ({"fast_forward": False}, "the paper's pass: every row of every observation"),
    "gatv2": ({"gacm_attention": "gatv2"}, "default, with GACM's dynamic attention (gacm_attention=gatv2)"),
}
"""Model options of each variant (on top of the defaults) and what it computes."""
BATCHES = ("spread", "gathered")
"""The two batches: after random steps, after a trained team's steps."""
DEFAULT_CHECKPOINT = str(Path(rllib_encircle.__file__).parent / "pretrained" / "table1_best")
"""The shipped n = 8 stationary module (Table I, our best route)."""


def make_batch(kind: str, checkpoint: str) -> dict[str, Any]:
    """(1,024, ...) float32 observation tensors of ``WORLDS`` worlds after ``STEPS`` steps (``kind``: spread,
    random actions; gathered, the greedy actions of ``checkpoint``, in its frame and action set)."""
    import torch  # lazy: after cpu_waiting.spin_in_this_process (libgomp reads its settings at torch's import)

    policy = load_policy(checkpoint) if kind == "gathered" else None
    checkpoint_task = checkpoint if policy is not None else None
    config = task_config(ROBOTS, OBSTACLES, 0.0, checkpoint=checkpoint_task)
    world = EncircleWorld(config, num_worlds=WORLDS, seed=0)
    rng = np.random.default_rng(0)
    obs = world.reset(seed=0)
    rows = WORLDS * config.max_robots
    for _ in range(STEPS):
        if policy is None:
            actions = rng.integers(0, config.n_actions, size=(WORLDS, config.max_robots))
        else:
            flat = {k: np.asarray(v).reshape(rows, *np.shape(v)[2:]) for k, v in obs.items()}
            actions = policy.compute_actions(flat).reshape(WORLDS, config.max_robots)
        obs = world.step(actions).obs
    flat = {k: np.asarray(v).reshape(rows, *np.shape(v)[2:]) for k, v in obs.items()}
    return {k: torch.as_tensor(v, dtype=torch.float32) for k, v in flat.items()}


def batch_shape(batch: dict[str, Any]) -> dict[str, float]:
    """How much sharing and packing can save on ``batch``: distinct views per observation (G / B) and
    the share of the distinct views' rows that are real robots."""
    import torch  # lazy, as in make_batch; the module imports torch and Ray

    from rllib_encircle.models.fast_forward import team_view_groups

    b = batch["robots"].shape[0]
    keys = ("target", "robots", "obstacles", "obstacle_mask", "robot_mask", "adjacency")
    first, _ = team_view_groups(torch.cat([batch[k].reshape(b, -1) for k in keys], dim=1))
    real = batch["robot_mask"][first] > 0.5  # (G, N)
    return {"views_per_observation": first.numel() / b, "real_row_share": real.float().mean().item()}


def time_variants(batch: dict[str, Any], variants: list[str], minibatches: int, rounds: int) -> dict[str, float]:
    """Milliseconds per minibatch of each variant: the mean over ``rounds`` alternating rounds."""
    # Lazy: torch after cpu_waiting.spin_in_this_process; the module and its spaces import torch, Ray, PettingZoo.
    import torch

    from rllib_encircle.envs.common import action_space, observation_space
    from rllib_encircle.models.encircle_module import EncircleRLModule
    from rllib_encircle.models.minibatch import timing_step

    config = EnvConfig(n_robots=ROBOTS, n_obstacles=OBSTACLES)
    spaces = {"observation_space": observation_space(config), "action_space": action_space(config)}
    torch.manual_seed(0)
    modules = {v: EncircleRLModule(**spaces, model_config=VARIANTS[v][0]) for v in variants}
    weights = modules[variants[0]].state_dict()
    for module in modules.values():
        if module.state_dict().keys() == weights.keys():  # gatv2's attention has other weights: its own init
            module.load_state_dict(weights)
    optimizers = {v: torch.optim.Adam(m.parameters(), lr=1e-4) for v, m in modules.items()}
    actions = torch.as_tensor(np.random.default_rng(0).integers(0, config.n_actions, size=len(batch["robots"])))

    def minibatch(variant: str) -> None:
        timing_step(modules[variant], optimizers[variant], batch, actions)

    for variant in variants:  # warm-up: first calls allocate
        for _ in range(3):
            minibatch(variant)
    seconds = dict.fromkeys(variants, 0.0)
    for _ in range(rounds):
        for variant in variants:
            start = time.perf_counter()
            for _ in range(minibatches):
                minibatch(variant)
            seconds[variant] += time.perf_counter() - start
    return {v: 1e3 * s / (rounds * minibatches) for v, s in seconds.items()}


def run_bench(
    batches: Sequence[str], variants: Sequence[str], minibatches: int, rounds: int, checkpoint: str = DEFAULT_CHECKPOINT
) -> list[dict[str, Any]]:
    """Time every variant on every batch, 2 torch threads spinning as in a training.

    Returns:
        One row per batch: ``batch``, :func:`batch_shape`'s figures and ``ms_per_minibatch`` by variant.
    """
    cpu_waiting.spin_in_this_process()  # before torch is imported: the learner's threads spin in a training
    import torch  # lazy: after the line above

    torch.set_num_threads(2)
    rows = []
    for kind in batches:
        batch = make_batch(kind, checkpoint)
        shape = batch_shape(batch)
        ms = time_variants(batch, list(variants), minibatches, rounds)
        rows.append({"batch": kind, **shape, "ms_per_minibatch": ms})
    return rows


def format_table(rows: list[dict[str, Any]], variants: Sequence[str], minibatches: int, rounds: int) -> str:
    """The figures as an aligned text table, with the paper / fast ratio when both ran."""
    header = f"{'batch':<9} {'G / B':>6} {'real rows':>9}  " + "  ".join(f"{v:>9}" for v in variants)
    lines = [f"ms per minibatch, mean of {rounds} rounds x {minibatches} minibatches, 2 threads spinning", header]
    lines.append("-" * len(header))
    for row in rows:
        cells = "  ".join(f"{row['ms_per_minibatch'][v]:>9.1f}" for v in variants)
        lines.append(f"{row['batch']:<9} {row['views_per_observation']:>6.2f} {row['real_row_share']:>9.2f}  {cells}")
    if "fast" in variants and "paper" in variants:
        for row in rows:
            ms = row["ms_per_minibatch"]
            lines.append(f"{row['batch']}: paper / fast = {ms['paper'] / ms['fast']:.2f}x")
    return "\n".join(lines)


def write_json(path: str, rows: list[dict[str, Any]], variants: Sequence[str], minibatches: int, rounds: int) -> None:
    """The figures and what each variant computes, as JSON."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    payload = {"minibatches": minibatches, "rounds": rounds, "threads": 2, "rows": rows}
    payload["variants"] = {v: VARIANTS[v][1] for v in variants}
    with open(path, "w") as handle:
        json.dump(payload, handle, indent=2)
        handle.write("\n")
