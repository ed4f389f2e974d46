"""Milliseconds per PPO minibatch of EncircleRLModule at n = 8, with and without its exact speed-ups.

One minibatch is what the learner does 192 times per n = 8 update: ``forward_train`` and the value head on
1,024 robot observations, a policy-gradient-like loss, backward and an Adam step. The first three variants
differ only in the model options that change how the same outputs are computed (``EncircleModelConfig``'s
``pack_robot_rows`` and ``share_team_views``) and start from the same weights; ``gatv2`` is the default with
GACM's dynamic attention, another network (its own initial weights), timed for its cost. All run side by side
in one process, alternating in rounds so that a noisy machine slows them alike. The learner's threads spin
(``rllib_encircle.cpu_waiting``), as in a training.

Two batches, 128 worlds of 8 robots each (all robots of a world step together, as our learner's
minibatches keep whole team views):

    spread    after 20 random steps: teams fall apart into small groups, as under a fresh policy
    gathered  after 20 greedy steps of ``--checkpoint``: a trained team around the target

Usage:
    .venv/bin/python tools/bench_model.py                       # both batches, all variants (~2 min)
    .venv/bin/python tools/bench_model.py --batches spread --rounds 2 --json out/bench_model.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import rllib_encircle
from rllib_encircle import cpu_waiting
from rllib_encircle.argtypes import bounded

WORLDS, ROBOTS, OBSTACLES, STEPS = 128, 8, 2, 20
"""128 worlds of 8 robots (1,024 observations, the default PPO minibatch), 20 steps in."""
VARIANTS = {
    "packed": ({}, "default: shared views, real rows only"),
    "dense": ({"pack_robot_rows": False}, "shared views, every padding row too"),
    "unshared": ({"share_team_views": False, "pack_robot_rows": False}, "one dense pass per observation"),
    "gatv2": ({"gacm_attention": "gatv2"}, "default, with GACM's dynamic attention (gacm_attention=gatv2)"),
}
"""Model options of each variant (on top of the defaults) and what it computes."""
DEFAULT_CHECKPOINT = str(Path(rllib_encircle.__file__).parent / "pretrained" / "imitation" / "stage06_n8_m2_v0.0")
"""The shipped n = 8 stationary module (Table I's last stage)."""


def make_batch(kind: str, checkpoint: str) -> dict[str, Any]:
    """(1,024, ...) float32 observation tensors of ``WORLDS`` worlds after ``STEPS`` steps."""
    import numpy as np
    import torch

    from rllib_encircle.policies.learned import load_policy
    from rllib_encircle.sim.config import EnvConfig
    from rllib_encircle.sim.world import EncircleWorld

    config = EnvConfig(n_robots=ROBOTS, n_obstacles=OBSTACLES)
    world = EncircleWorld(config, num_worlds=WORLDS, seed=0)
    rng = np.random.default_rng(0)
    policy = load_policy(checkpoint) if kind == "gathered" else None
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
    import torch

    from rllib_encircle.models.encircle_module import team_view_groups

    b = batch["robots"].shape[0]
    keys = ("target", "robots", "obstacles", "obstacle_mask", "robot_mask", "adjacency")
    first, _ = team_view_groups(torch.cat([batch[k].reshape(b, -1) for k in keys], dim=1))
    real = batch["robot_mask"][first] > 0.5  # (G, N)
    return {"views_per_observation": first.numel() / b, "real_row_share": real.float().mean().item()}


def time_variants(batch: dict[str, Any], variants: list[str], minibatches: int, rounds: int) -> dict[str, float]:
    """Milliseconds per minibatch of each variant: the mean over ``rounds`` alternating rounds."""
    import numpy as np
    import torch

    from rllib_encircle.envs.common import action_space, observation_space
    from rllib_encircle.models.encircle_module import EncircleRLModule
    from rllib_encircle.models.minibatch import timing_step
    from rllib_encircle.sim.config import EnvConfig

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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description="Milliseconds per n = 8 PPO minibatch (1,024 observations: forward, value head, backward, "
        "Adam) of EncircleRLModule with its exact speed-ups on and off, side by side in one process.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--batches", nargs="+", choices=["spread", "gathered"], default=["spread", "gathered"])
    parser.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS))
    parser.add_argument("--minibatches", type=bounded(int, 1, 100_000), default=10, help="per variant per round")
    parser.add_argument("--rounds", type=bounded(int, 1, 1000), default=4, help="alternating rounds")
    parser.add_argument("--checkpoint", default=DEFAULT_CHECKPOINT, help="module driving the gathered batch")
    parser.add_argument("--json", metavar="OUT", help="also write the figures to this JSON file")
    args = parser.parse_args(argv)
    if "gathered" in args.batches and not os.path.exists(args.checkpoint):
        parser.error(f"--checkpoint {args.checkpoint} does not exist")
    cpu_waiting.spin_in_this_process()  # before torch is imported: the learner's threads spin in a training
    import torch

    torch.set_num_threads(2)
    rows = []
    for kind in args.batches:
        batch = make_batch(kind, args.checkpoint)
        shape = batch_shape(batch)
        ms = time_variants(batch, args.variants, args.minibatches, args.rounds)
        rows.append({"batch": kind, **shape, "ms_per_minibatch": ms})
    header = f"{'batch':<9} {'G / B':>6} {'real rows':>9}  " + "  ".join(f"{v:>9}" for v in args.variants)
    print(f"ms per minibatch, mean of {args.rounds} rounds x {args.minibatches} minibatches, 2 threads spinning")
    print(header)
    print("-" * len(header))
    for row in rows:
        cells = "  ".join(f"{row['ms_per_minibatch'][v]:>9.1f}" for v in args.variants)
        print(f"{row['batch']:<9} {row['views_per_observation']:>6.2f} {row['real_row_share']:>9.2f}  {cells}")
    if "packed" in args.variants and "dense" in args.variants:
        for row in rows:
            ms = row["ms_per_minibatch"]
            print(f"{row['batch']}: dense / packed = {ms['dense'] / ms['packed']:.2f}x")
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        payload = {"minibatches": args.minibatches, "rounds": args.rounds, "threads": 2, "rows": rows}
        payload["variants"] = {v: VARIANTS[v][1] for v in args.variants}
        with open(args.json, "w") as handle:
            json.dump(payload, handle, indent=2)
            handle.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
