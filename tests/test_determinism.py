"""Determinism of training: the same seed and config give bit-identical first iterations on one machine.

Each test builds the algorithm with ``build_ppo_config`` from a tiny ``TrainConfig`` three times (seed 0,
seed 0 again, seed 5), trains 3 iterations each and compares every learner figure of the module
(``result["learners"]["shared"]``: total, policy and value losses, entropy, KL, gradient norm, ...), every
env-runner figure (env and agent steps, episodes, episode return, our ``encircle_*`` metrics) and a digest
of the learner's module weights after training. Wall-clock figures (throughputs, timers, durations) are
left out.

A time limit of 3 steps makes episodes end (truncated) inside and at the edges of every rollout, so the
episode figures and the bootstrapping at cuts are part of what is compared.

Why the team runner is bit-identical, with or without remote runners: RLlib seeds ``random``, numpy and
torch in the algorithm, the learner and every runner (``config.debugging(seed)``; runner i with seed + i),
the runner's worlds and rehearsal draws take their own seeded generators, the learner's shuffle uses the
seeded global numpy generator, ``foreach_env_runner`` returns results in runner order (``ray.wait`` keeps
the order of its input), and nothing in the team path iterates over a set, so the Python hash seed of a
process does not matter.
"""

from __future__ import annotations

import math
import shutil
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from rllib_encircle.training.config import MODULE_ID, TrainConfig
from rllib_encircle.training.ppo_config import build_ppo_config
from rllib_encircle.training.state_digest import state_digest

ITERATIONS = 3
SEED, OTHER_SEED = 0, 5
"""Seeds far enough apart that no runner of one run shares a stream with a runner of the other
(runner i of seed s draws from seed s + i)."""
TINY: dict[str, Any] = {
    "env": {"max_steps": 3},
    "ppo": {"train_batch_size_per_learner": 200, "minibatch_size": 128, "num_epochs": 1},
    "evaluation": {"interval": 0},
    "record": {"enabled": False},
}


WALL_CLOCK = ("throughput", "timer", "time", "duration", "_sec")
"""Parts of result keys that name wall-clock figures, which differ from run to run by nature."""
WALL_CLOCK_KEYS = ("sample",)
"""Whole result keys of wall-clock figures (RLlib's runner logs its ``sample()`` time as ``sample``)."""


@dataclass
class Run:
    """What one training run gave: per-iteration figures and the final module weights' digest."""

    figures: list[dict[str, float]]
    weights: str


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    """One fresh local Ray (2 CPUs) for the module, in a private temp dir (see ``test_cluster``)."""
    ray = pytest.importorskip("ray")
    path = Path(tempfile.mkdtemp(prefix="rt-", dir="/tmp"))
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("RAY_TMPDIR", str(path))
        ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
        try:
            yield
        finally:
            ray.shutdown()
            shutil.rmtree(path, ignore_errors=True)


def _flatten(prefix: str, value: Any, out: dict[str, float]) -> None:
    """Numbers of a nested result dict under '/'-joined keys, without the wall-clock figures."""
    if isinstance(value, dict):
        for key, item in value.items():
            if key not in WALL_CLOCK_KEYS and not any(part in str(key) for part in WALL_CLOCK):
                _flatten(f"{prefix}/{key}", item, out)
    else:
        out[prefix] = float(value)


def _train(seed: int, env_runners: dict[str, Any]) -> Run:
    cfg = TrainConfig.from_dict({**TINY, "seed": seed, "env_runners": env_runners})
    algo = build_ppo_config(cfg).build_algo()
    try:
        figures = []
        for _ in range(ITERATIONS):
            result = algo.train()
            flat: dict[str, float] = {}
            _flatten("learners", result["learners"][MODULE_ID], flat)
            _flatten("env_runners", result["env_runners"], flat)
            figures.append(flat)
        state = algo.learner_group.get_state(components=["learner/rl_module"])["learner"]["rl_module"]
        return Run(figures=figures, weights=state_digest(state[MODULE_ID]))
    finally:
        algo.stop()


def _differences(a: Run, b: Run) -> list[str]:
    """Every figure (by iteration) that differs between two runs, bit for bit (NaN equals NaN)."""
    diffs = []
    for i, (x, y) in enumerate(zip(a.figures, b.figures, strict=True)):
        for key in sorted(set(x) | set(y)):
            u, v = x.get(key), y.get(key)
            if u is None or v is None or not (u == v or (math.isnan(u) and math.isnan(v))):
                diffs.append(f"iteration {i + 1} {key}: {u!r} != {v!r}")
    return diffs


def _check_same_seed_same_run(env_runners: dict[str, Any]) -> None:
    first, again, other = _train(SEED, env_runners), _train(SEED, env_runners), _train(OTHER_SEED, env_runners)
    assert _differences(first, again) == [], "the same seed and config should give bit-identical figures"
    assert first.weights == again.weights, "the same seed and config should give bit-identical module weights"
    # The comparison covers the losses and ended episodes (it is not vacuous).
    for key in ("learners/total_loss", "learners/policy_loss", "learners/vf_loss", "learners/entropy"):
        assert all(key in it for it in first.figures), f"expected {key} in every iteration's result"
    episodes = sum(it.get("env_runners/num_episodes", 0.0) for it in first.figures)
    assert episodes > 0 and "env_runners/episode_return_mean" in first.figures[-1], "expected ended episodes"
    # A different seed changes the losses of every iteration and the weights: the seed reaches the run.
    for i, (x, y) in enumerate(zip(first.figures, other.figures, strict=True)):
        assert x["learners/total_loss"] != y["learners/total_loss"], f"iteration {i + 1}: seeds {SEED} and {OTHER_SEED}"
    assert first.weights != other.weights, f"seeds {SEED} and {OTHER_SEED} gave the same weights"


@pytest.mark.parametrize("num_env_runners", [0, 2], ids=["local_runner", "two_remote_runners"])
def test_team_runner_same_seed_gives_bit_identical_losses_and_weights(local_ray: None, num_env_runners: int) -> None:
    """The default path (``env_runners.runner: team``): bit-identical with the driver's runner alone and with
    two remote runners (the laptop default), whose actor processes are new, with new hash seeds, per build."""
    _check_same_seed_same_run({"num_env_runners": num_env_runners})


def test_rllib_runner_same_seed_gives_bit_identical_losses_within_one_process(local_ray: None) -> None:
    """The reference path (``env_runners.runner: rllib``) is bit-identical only where every sampling process
    has the same Python hash seed: here the driver's runner alone, built twice in this process.

    Measured: with ``PYTHONHASHSEED`` 1 and 2 (and the default time limit) the first total loss of seed 0
    was -0.0464 and 0.0896. RLlib's ``MultiAgentEpisode`` keeps agent ids in sets (its ``agent_ids``, the
    union of the dict keys in ``add_env_step``), so the order in which robots enter the module's batch, and
    with it which robot gets which torch draw and which rows form each minibatch, follows set iteration,
    i.e. ``hash("robot_0")`` vs ``hash("robot_1")``. Two remote runners are new processes, with random hash
    seeds, at every build: two runs of one seed differed in every loss (by up to 0.16) and in the weights;
    with ``PYTHONHASHSEED`` set where Ray starts (its workers inherit it) they were bit-identical again.
    Our code cannot fix it (Python reads the variable at start-up); set it to reproduce this path's runs.
    """
    _check_same_seed_same_run({"runner": "rllib", "num_env_runners": 0})
