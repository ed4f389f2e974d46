"""Env steps/s and agent steps/s of full PPO iterations (sampling + learning) at n = 8 robots, m = 2 obstacles.

Three setups, measured one after another in the same run, each in a fresh algorithm on the same 2-CPU Ray
instance and with the same PPO and env-runner settings (``TrainConfig``'s, recording and evaluation off):

    a  encircle (reward-scaled training env) + EncircleRLModule: ``build_ppo_config`` itself
    b  encircle_v0 + RLlib's default MLP on flattened observations (only the model differs from a)
    c  mpe2 simple_spread_v3 (N = 8, discrete) via ``ParallelPettingZooEnv`` + the default MLP

Each ``algo.train()`` is timed with ``time.perf_counter`` after ``--warmup`` untimed iterations. RLlib's
timers are smoothed (EMA 0.01), so the learning time is measured too, around ``learner_group.update``;
"sample+sync" is the rest of the iteration (sampling, weight sync, metrics).

Setup c needs mpe2, from the ``bench`` extra (``pip install 'rllib-encircle[bench]'``).

Usage:
    encircle bench train                # a, b, c: 1 warm-up + 3 timed iterations each (~6 min)
    encircle bench train --iterations 1 --warmup 0 --setups a c --json out/bench_train.json
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.util
import json
import os
import platform
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

from rllib_encircle import cpu_waiting
from rllib_encircle.policies.learned import find_module_dir
from rllib_encircle.training.config import MODULE_ID, TrainConfig

N_ROBOTS, N_OBSTACLES, NUM_ENV_RUNNERS = 8, 2, 2
GOAL_RATIO = 2.0
"""Setup a must reach this many times setup c's agent-steps per second."""
MPE2_ENV_ID = "mpe2_simple_spread_v3_n8"
BATCH_KEYS = ("train_batch_size_per_learner", "minibatch_size", "num_epochs")
"""The PPO settings b and c take from TrainConfig (the rest only changes what is learned, not how fast)."""
SETUPS = {
    "a": "encircle + EncircleRLModule",
    "b": "encircle_v0 + default MLP",
    "c": "mpe2 simple_spread + MLP",
    "t": "a with --checkpoint's weights",
    "u": "a as before: the paper's pass, ...",
}
"""t: a policy that gathers its robots, so the team views coincide and are shared; u: a as it was before
the exact speed-ups, the learner took the idle runner core and runners shipped numpy episodes
(``fast_forward=False``, ``learner_threads=1``, ``episodes_to_numpy=False``)."""
NEEDS_MPE2 = ("c",)
"""The setups that step mpe2's simple_spread."""


@dataclass(frozen=True)
class TrainBenchParams:
    """Which setups ``encircle bench train`` measures, and how long."""

    iterations: int = 3
    """Timed PPO iterations per setup."""
    warmup: int = 1
    """Untimed PPO iterations per setup first."""
    setups: tuple[str, ...] = ("a", "b", "c")
    """Keys of :data:`SETUPS`, measured in this order."""
    num_envs_per_env_runner: int | None = None
    """Sub-envs per runner (None: TrainConfig's)."""
    checkpoint: str | None = None
    """Trained module weights for setup t."""

    def __post_init__(self) -> None:
        unknown = [s for s in self.setups if s not in SETUPS]
        if unknown or not self.setups:
            raise ValueError(f"setups must be some of {sorted(SETUPS)}, got {list(self.setups)}")
        if "t" in self.setups and self.checkpoint is None:
            raise ValueError("setup t needs a checkpoint")
        if self.iterations < 1:
            raise ValueError(f"iterations must be >= 1, got {self.iterations}")
        if self.warmup < 0:
            raise ValueError(f"warmup must be >= 0, got {self.warmup}")


def mpe2_missing() -> bool:
    """Whether mpe2 (the ``bench`` extra) cannot be imported."""
    try:
        return importlib.util.find_spec("mpe2") is None
    except (ImportError, ValueError):  # a broken or half-removed install
        return True


@dataclass
class Measurement:
    """Throughput of one setup over its timed iterations (totals over those iterations)."""

    setup: str
    name: str
    iterations: int
    env_steps: int
    agent_steps: int
    seconds: float
    learn_seconds: float
    build_seconds: float

    @property
    def env_steps_per_s(self) -> float:
        return self.env_steps / self.seconds

    @property
    def agent_steps_per_s(self) -> float:
        return self.agent_steps / self.seconds


def train_config(params: TrainBenchParams) -> TrainConfig:
    """Our TrainConfig at n = 8, m = 2, 2 env runners, with recording and evaluation off."""
    runners: dict[str, Any] = {"num_env_runners": NUM_ENV_RUNNERS}
    if params.num_envs_per_env_runner is not None:
        runners["num_envs_per_env_runner"] = params.num_envs_per_env_runner
    env, off = {"n_robots": N_ROBOTS, "n_obstacles": N_OBSTACLES}, {"interval": 0}
    return TrainConfig.from_dict({"env": env, "env_runners": runners, "evaluation": off, "record": {"enabled": False}})


def _shared(agent_id: Any, episode: Any = None, **kwargs: Any) -> str:
    return MODULE_ID


def _flatten(env: Any = None, spaces: Any = None, device: Any = None) -> Any:
    from ray.rllib.connectors.env_to_module import FlattenObservations  # lazy: Ray, in the runner's process

    return FlattenObservations(multi_agent=True)


def _mpe2_env(env_config: dict[str, Any]) -> Any:
    # Lazy: mpe2 is optional (the bench extra), and Ray loads in the runner's process.
    from mpe2 import simple_spread_v3
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    return ParallelPettingZooEnv(simple_spread_v3.parallel_env(N=N_ROBOTS, continuous_actions=False))


def _runner_kwargs(cfg: TrainConfig, setup: str) -> dict[str, Any]:
    """PPOConfig.env_runners arguments of ``cfg``; mpe2 (c) keeps numpy conversion off, its faster setting."""
    runners = asdict(cfg.env_runners)
    for ours in ("restart_failed", "restart_delay_s"):  # fault tolerance: not env_runners() arguments
        runners.pop(ours)
    if setup == "c":
        runners["episodes_to_numpy"] = False  # 1.25x faster for mpe2 here (rllib-notes); be fair to it
    return runners


def default_mlp_config(cfg: TrainConfig, setup: str) -> Any:
    """A plain PPOConfig with RLlib's default MLP, with the PPO and runner settings of ``cfg`` (setups b, c)."""
    # Lazy: Ray (and torch) load after cpu_waiting.spin_in_this_process; the callbacks and env import Ray.
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.tune.registry import register_env

    from rllib_encircle.envs import rllib_env
    from rllib_encircle.training.callbacks import EncircleMetricsCallback, TorchThreadsCallback

    callbacks: list[Any] = [functools.partial(TorchThreadsCallback, cfg.torch_threads)]
    if setup == "b":  # our env: keep our metrics callback too, so only the model differs from a
        rllib_env.register()  # again: the registry lives in the Ray session
        env_id, env_config = rllib_env.ENV_ID, cfg.env.to_dict()
        callbacks.insert(0, EncircleMetricsCallback)
    else:
        register_env(MPE2_ENV_ID, _mpe2_env)
        env_id, env_config = MPE2_ENV_ID, {}
    return (
        PPOConfig()
        .environment(env_id, env_config=env_config)
        .framework("torch")
        .multi_agent(policies={MODULE_ID}, policy_mapping_fn=_shared, policies_to_train=[MODULE_ID])
        .env_runners(**_runner_kwargs(cfg, setup), env_to_module_connector=_flatten)
        .learners(num_learners=0, num_gpus_per_learner=0)
        .resources(num_cpus_for_main_process=1)
        .training(**{key: getattr(cfg.ppo, key) for key in BATCH_KEYS})
        .callbacks(callbacks)
        .debugging(seed=cfg.seed)
    )


def _lifetime(result: dict[str, Any], key: str) -> int:
    """A lifetime step count from ``result["env_runners"]`` (per-agent dicts are summed)."""
    value = result.get("env_runners", {}).get(key, 0)
    return int(sum(value.values()) if isinstance(value, dict) else value)


def measure(setup: str, cfg: TrainConfig, params: TrainBenchParams) -> Measurement:
    """Build setup ``setup``, run ``warmup`` then ``iterations`` timed iterations, and stop it."""
    # Lazy: the PPO config and the algorithm import Ray and torch (after cpu_waiting.spin_in_this_process).
    from rllib_encircle.training.algorithm import load_module_weights
    from rllib_encircle.training.ppo_config import build_ppo_config

    start = time.perf_counter()
    if setup == "u":
        runners = dataclasses.replace(cfg.env_runners, episodes_to_numpy=False)
        cfg = cfg.replace(model={**cfg.model, "fast_forward": False}, learner_threads=1, env_runners=runners)
    config = build_ppo_config(cfg) if setup in "atu" else default_mlp_config(cfg, setup)
    algo = config.build_algo()
    if setup == "t" and params.checkpoint is not None:
        load_module_weights(algo, str(find_module_dir(params.checkpoint).resolve()))
    build_seconds = time.perf_counter() - start
    try:
        learn = [0.0]
        learners: Any = algo.learner_group  # local (num_learners=0): a LearnerGroup in this process
        update = learners.update

        def timed_update(*a: Any, **kw: Any) -> Any:  # the learner is local (num_learners=0): same process
            t0 = time.perf_counter()
            out = update(*a, **kw)
            learn[0] += time.perf_counter() - t0
            return out

        learners.update = timed_update
        result: dict[str, Any] = {}
        for _ in range(params.warmup):
            result = algo.train()
        env0 = _lifetime(result, "num_env_steps_sampled_lifetime")
        agent0 = _lifetime(result, "num_agent_steps_sampled_lifetime")
        learn[0], seconds = 0.0, 0.0
        for i in range(params.iterations):
            t0 = time.perf_counter()
            result = algo.train()
            seconds += time.perf_counter() - t0
            print(f"  {setup}: iteration {i + 1}/{params.iterations}: {seconds:.1f} s", file=sys.stderr, flush=True)
        env_steps = _lifetime(result, "num_env_steps_sampled_lifetime") - env0
        agent_steps = _lifetime(result, "num_agent_steps_sampled_lifetime") - agent0
    finally:
        algo.stop()
    return Measurement(
        setup, SETUPS[setup], params.iterations, env_steps, agent_steps, seconds, learn[0], build_seconds
    )


def ratio_a_over_c(rows: list[Measurement]) -> float | None:
    """Setup a's agent-steps per second over setup c's, or None without both."""
    by = {r.setup: r for r in rows}
    return by["a"].agent_steps_per_s / by["c"].agent_steps_per_s if "a" in by and "c" in by else None


def format_table(rows: list[Measurement]) -> str:
    """The results as an aligned text table (per-iteration times are means over the timed iterations)."""
    header = (
        f"{'setup':<33} {'iters':>5} {'env-steps/s':>11} {'agent-steps/s':>13} "
        f"{'s/iter':>7} {'sample+sync s':>13} {'learn s':>8} {'learn %':>7}"
    )
    lines = [header, "-" * len(header)]
    for r in rows:
        per, learn = r.seconds / r.iterations, r.learn_seconds / r.iterations
        lines.append(
            f"{r.setup + ' ' + r.name:<33} {r.iterations:>5} {r.env_steps_per_s:>11,.0f} {r.agent_steps_per_s:>13,.0f} "
            f"{per:>7.2f} {per - learn:>13.2f} {learn:>8.2f} {100 * learn / per:>6.0f}%"
        )
    ratio = ratio_a_over_c(rows)
    if ratio is not None:
        verdict = "met" if ratio >= GOAL_RATIO else "NOT met"
        lines.append(f"\na / c agent-steps/s: {ratio:.2f}x  (goal >= {GOAL_RATIO:.0f}x: {verdict})")
    return "\n".join(lines)


def waiting_label() -> str:
    """This process's OpenMP waiting settings (read by torch at import), for the table and the JSON."""
    chosen = [f"{name}={os.environ[name]}" for name in cpu_waiting.WAIT_VARIABLES if name in os.environ]
    return ", ".join(chosen) or "libgomp default"


def write_json(path: str, rows: list[Measurement], cfg: TrainConfig, params: TrainBenchParams, waiting: str) -> None:
    """The figures and the conditions they were measured under, as JSON."""
    import ray  # lazy, as in measure (loaded by then)
    import torch

    payload = {
        "robots": N_ROBOTS,
        "obstacles": N_OBSTACLES,
        "warmup": params.warmup,
        "env_runners": asdict(cfg.env_runners),
        "ppo": {key: getattr(cfg.ppo, key) for key in BATCH_KEYS},
        "results": [
            {**asdict(r), "env_steps_per_s": r.env_steps_per_s, "agent_steps_per_s": r.agent_steps_per_s} for r in rows
        ],
        "a_over_c": {"ratio": ratio_a_over_c(rows), "goal": GOAL_RATIO},
        **{"python": platform.python_version(), "ray": ray.__version__, "torch": torch.__version__},
        "cpu_count": os.cpu_count(),
        "openmp_waiting": waiting,
    }
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as handle:
        json.dump(payload, handle, indent=2)
        handle.write("\n")


def run_bench(params: TrainBenchParams) -> tuple[list[Measurement], TrainConfig]:
    """Measure every setup, one after another, on one new 2-CPU local Ray instance.

    Every setup's learner runs in this process (num_learners=0): its threads spin, as a training's do
    (:mod:`rllib_encircle.cpu_waiting`); the same for all setups.

    Returns:
        One measurement per setup, and the TrainConfig they share.
    """
    cpu_waiting.spin_in_this_process()  # before torch is imported
    cfg = train_config(params)
    import ray  # lazy: after the line above; Ray imports torch

    # address="local": a new 2-CPU instance of our own, never another job's cluster.
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        rows = [measure(setup, cfg, params) for setup in dict.fromkeys(params.setups)]
    finally:
        ray.shutdown()
    return rows, cfg


def needs_mpe2(setups: Sequence[str]) -> bool:
    """Whether any of ``setups`` steps mpe2."""
    return any(s in NEEDS_MPE2 for s in setups)
