"""Agent-steps per second of sampling alone and of whole PPO iterations, three setups side by side.

Measured one after another in one run, each in a fresh algorithm on the same 2-CPU local Ray instance,
all with the same PPO settings (``TrainConfig``'s train batch, minibatch and epochs) and 2 env runners at
0.5 CPU, at n = 8 robots (m = 2 obstacles) and N = 8 agents:

    a  our team runner (``env_runners.runner: team``) + EncircleRLModule: ``build_ppo_config`` itself
    b  RLlib's ``MultiAgentEnvRunner`` on our ``MultiAgentEnv`` + the same module (``runner: rllib``)
    c  RLlib's ``MultiAgentEnvRunner`` on mpe2 ``simple_spread_v4`` (N = 8, discrete) + RLlib's MLP

*Sampling* is ``--sample-rounds`` rounds in which every runner samples its share of one train batch at
once (``foreach_env_runner``), timed around the round. *Iterations* are ``algo.train()`` calls after
``--warmup`` untimed ones; the learner's update is timed inside them (the rest is sampling, transfer,
weight sync and metrics). c needs mpe2, from the ``bench`` extra (``pip install 'rllib-encircle[bench]'``).

Usage:
    encircle bench train                   # a, b, c at TrainConfig's settings
    encircle bench train --setups a c --train-batch 512 --iterations 1 --warmup 0 --json out.json
    encircle bench train --minibatch-size 512 --num-epochs 3   # the quick start's lean learner
"""

from __future__ import annotations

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
from rllib_encircle.training.config import MODULE_ID, TrainConfig

N_ROBOTS, N_OBSTACLES, NUM_ENV_RUNNERS = 8, 2, 2
GOALS = {("a", "b", "sample"): 10.0, ("a", "b", "iteration"): 3.0, ("a", "c", "iteration"): 2.0}
"""Ratios of agent-steps per second the team runner must reach: over b's sampling, b's iterations (the
path training took before the team runner) and c's iterations."""
MPE2_ENV_ID = "mpe2_simple_spread_v4_n8"
BATCH_KEYS = ("train_batch_size_per_learner", "minibatch_size", "num_epochs")
"""The PPO settings every setup takes from TrainConfig (the rest changes what is learned, not how fast)."""
SETUPS = {
    "a": "team runner + our module",
    "b": "RLlib runner + our module",
    "c": "mpe2 spread + RLlib MLP",
}
NEEDS_MPE2 = ("c",)
"""The setups that step mpe2's simple_spread."""


@dataclass(frozen=True)
class TrainBenchParams:
    """Which setups ``encircle bench train`` measures, and how long."""

    iterations: int = 3
    """Timed PPO iterations per setup."""
    warmup: int = 1
    """Untimed PPO iterations per setup first."""
    sample_rounds: int = 3
    """Timed sampling rounds per setup (each: one train batch over all runners)."""
    setups: tuple[str, ...] = ("a", "b", "c")
    """Keys of :data:`SETUPS`, measured in this order."""
    train_batch: int | None = None
    """Env steps per iteration for every setup (None: TrainConfig's); the minibatch is capped by it."""
    minibatch_size: int | None = None
    """Rows per minibatch for every setup (None: TrainConfig's)."""
    num_epochs: int | None = None
    """Epochs per update for every setup (None: TrainConfig's)."""
    num_envs_per_env_runner: int | None = None
    """Sub-envs (worlds) per runner, every setup (None: TrainConfig's)."""

    def __post_init__(self) -> None:
        unknown = [s for s in self.setups if s not in SETUPS]
        if unknown or not self.setups:
            raise ValueError(f"setups must be some of {sorted(SETUPS)}, got {list(self.setups)}")
        for name in ("iterations", "sample_rounds"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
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
    """One setup's totals over its timed sampling rounds and iterations."""

    setup: str
    name: str
    sample_agent_steps: int
    sample_seconds: float
    iterations: int
    env_steps: int
    agent_steps: int
    seconds: float
    learn_seconds: float
    build_seconds: float

    @property
    def sample_agent_steps_per_s(self) -> float:
        return self.sample_agent_steps / self.sample_seconds

    @property
    def agent_steps_per_s(self) -> float:
        return self.agent_steps / self.seconds


def train_config(params: TrainBenchParams, runner: str = "team") -> TrainConfig:
    """Our TrainConfig at n = 8, m = 2, 2 env runners, recording and evaluation off."""
    runners: dict[str, Any] = {"num_env_runners": NUM_ENV_RUNNERS, "runner": runner}
    if params.num_envs_per_env_runner is not None:
        runners["num_envs_per_env_runner"] = params.num_envs_per_env_runner
    base = TrainConfig().ppo
    batch = params.train_batch if params.train_batch is not None else base.train_batch_size_per_learner
    minibatch = params.minibatch_size if params.minibatch_size is not None else base.minibatch_size
    ppo: dict[str, Any] = {"train_batch_size_per_learner": batch, "minibatch_size": min(minibatch, batch)}
    if params.num_epochs is not None:
        ppo["num_epochs"] = params.num_epochs
    env, off = {"n_robots": N_ROBOTS, "n_obstacles": N_OBSTACLES}, {"interval": 0}
    return TrainConfig.from_dict(
        {"env": env, "env_runners": runners, "ppo": ppo, "evaluation": off, "record": {"enabled": False}}
    )


def _shared(agent_id: Any, episode: Any = None, **kwargs: Any) -> str:
    return MODULE_ID


def _flatten(env: Any = None, spaces: Any = None, device: Any = None) -> Any:
    from ray.rllib.connectors.env_to_module import FlattenObservations  # lazy: Ray, in the runner's process

    return FlattenObservations(multi_agent=True)


def _mpe2_env(env_config: dict[str, Any]) -> Any:
    # Lazy: mpe2 is optional (the bench extra), and Ray loads in the runner's process.
    from mpe2 import simple_spread_v4
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    return ParallelPettingZooEnv(simple_spread_v4.parallel_env(N=N_ROBOTS, continuous_actions=False))


def mpe2_config(cfg: TrainConfig) -> Any:
    """Setup c: a plain PPOConfig with RLlib's default MLP on mpe2, with the PPO and runner settings of ``cfg``."""
    # Lazy: Ray (and torch) load after cpu_waiting.spin_in_this_process.
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.tune.registry import register_env

    from rllib_encircle.training.callbacks import TorchThreadsCallback

    register_env(MPE2_ENV_ID, _mpe2_env)
    runners = cfg.env_runners
    return (
        PPOConfig()
        .environment(MPE2_ENV_ID)
        .framework("torch")
        .multi_agent(policies={MODULE_ID}, policy_mapping_fn=_shared, policies_to_train=[MODULE_ID])
        .env_runners(
            num_env_runners=runners.num_env_runners,
            num_envs_per_env_runner=runners.num_envs_per_env_runner,
            num_cpus_per_env_runner=runners.num_cpus_per_env_runner,  # type: ignore[arg-type]  # hinted int, takes fractions
            episodes_to_numpy=False,  # 1.25x faster for mpe2 here (rllib-notes): be fair to it
            env_to_module_connector=_flatten,
        )
        .learners(num_learners=0, num_gpus_per_learner=0)
        .resources(num_cpus_for_main_process=1)
        .training(**{key: getattr(cfg.ppo, key) for key in BATCH_KEYS})
        .callbacks([functools.partial(TorchThreadsCallback, cfg.torch_threads, cfg.learner_threads)])  # type: ignore[list-item]  # RLlib calls it
        .debugging(seed=cfg.seed)
    )


def _lifetime(result: dict[str, Any], key: str) -> int:
    """A lifetime step count from ``result["env_runners"]`` (per-agent dicts are summed)."""
    value = result.get("env_runners", {}).get(key, 0)
    return int(sum(value.values()) if isinstance(value, dict) else value)


def _sample_agent_steps(runner: Any, env_steps: int) -> int:
    """Sample ``env_steps`` on one runner (either kind); the agent steps it took (the data stays there)."""
    total = 0
    for chunk in runner.sample(num_timesteps=env_steps):  # TeamRollouts or MultiAgentEpisodes
        steps = chunk.agent_steps
        total += steps() if callable(steps) else steps
    return int(total)


def measure(setup: str, params: TrainBenchParams) -> Measurement:
    """Build setup ``setup``, time its sampling rounds and iterations, and stop it."""
    # Lazy: the PPO config and the algorithm import Ray and torch (after cpu_waiting.spin_in_this_process).
    from rllib_encircle.training.ppo_config import build_ppo_config

    start = time.perf_counter()
    cfg = train_config(params, runner="rllib" if setup == "b" else "team")
    algo = (mpe2_config(cfg) if setup == "c" else build_ppo_config(cfg)).build_algo()
    build_seconds = time.perf_counter() - start
    group = algo.env_runner_group
    assert group is not None  # built by Algorithm.setup
    try:
        per_runner = -(-cfg.ppo.train_batch_size_per_learner // NUM_ENV_RUNNERS)
        sample_steps, sample_seconds = 0, 0.0
        group.foreach_env_runner(
            functools.partial(_sample_agent_steps, env_steps=per_runner), local_env_runner=False
        )  # warm-up round
        for i in range(params.sample_rounds):
            t0 = time.perf_counter()
            counts = group.foreach_env_runner(
                functools.partial(_sample_agent_steps, env_steps=per_runner), local_env_runner=False
            )
            sample_seconds += time.perf_counter() - t0
            sample_steps += sum(counts)
            print(f"  {setup}: sampling round {i + 1}/{params.sample_rounds}: {sample_seconds:.1f} s", file=sys.stderr)
        learn = [0.0]
        learners: Any = algo.learner_group  # local (num_learners=0): a LearnerGroup in this process
        update = learners.update

        def timed_update(*a: Any, **kw: Any) -> Any:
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
        setup,
        SETUPS[setup],
        sample_steps,
        sample_seconds,
        params.iterations,
        env_steps,
        agent_steps,
        seconds,
        learn[0],
        build_seconds,
    )


def ratios(rows: list[Measurement]) -> list[tuple[str, str, str, float, float]]:
    """(numerator, denominator, what, ratio, goal) of every goal in :data:`GOALS` both setups measured."""
    by = {r.setup: r for r in rows}
    out = []
    for (top, bottom, what), goal in GOALS.items():
        if top in by and bottom in by:
            pick = (lambda r: r.sample_agent_steps_per_s) if what == "sample" else (lambda r: r.agent_steps_per_s)
            out.append((top, bottom, what, pick(by[top]) / pick(by[bottom]), goal))
    return out


def format_table(rows: list[Measurement], cfg: TrainConfig) -> str:
    """The results as an aligned text table (per-iteration times are means over the timed iterations)."""
    ppo = cfg.ppo
    lines = [
        f"n = {N_ROBOTS}, {NUM_ENV_RUNNERS} env runners x {cfg.env_runners.num_envs_per_env_runner} sub-envs, "
        f"train batch {ppo.train_batch_size_per_learner} env steps, minibatch {ppo.minibatch_size}, "
        f"{ppo.num_epochs} epochs"
    ]
    header = (
        f"{'setup':<29} {'sampling agent-steps/s':>22} {'iteration agent-steps/s':>23} {'s/iter':>7} "
        f"{'learn s':>8} {'learn %':>7}"
    )
    lines += [header, "-" * len(header)]
    for r in rows:
        per, learn = r.seconds / r.iterations, r.learn_seconds / r.iterations
        lines.append(
            f"{r.setup + ' ' + r.name:<29} {r.sample_agent_steps_per_s:>22,.0f} {r.agent_steps_per_s:>23,.0f} "
            f"{per:>7.2f} {learn:>8.2f} {100 * learn / per:>6.0f}%"
        )
    for top, bottom, what, ratio, goal in ratios(rows):
        verdict = "met" if ratio >= goal else "NOT met"
        lines.append(f"{top} / {bottom} {what + ':':<10} {ratio:6.2f}x  (goal >= {goal:g}x: {verdict})")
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
            {
                **asdict(r),
                "sample_agent_steps_per_s": r.sample_agent_steps_per_s,
                "agent_steps_per_s": r.agent_steps_per_s,
            }
            for r in rows
        ],
        "ratios": [{"of": t, "over": b, "what": w, "ratio": x, "goal": g} for t, b, w, x, g in ratios(rows)],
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

    Returns:
        One measurement per setup, and the (team runner's) TrainConfig they share.
    """
    cpu_waiting.spin_in_this_process()  # before torch is imported
    cfg = train_config(params)
    import ray  # lazy: after the line above; Ray imports torch

    # address="local": a new 2-CPU instance of our own, never another job's cluster.
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        rows = [measure(setup, params) for setup in dict.fromkeys(params.setups)]
    finally:
        ray.shutdown()
    return rows, cfg


def needs_mpe2(setups: Sequence[str]) -> bool:
    """Whether any of ``setups`` steps mpe2."""
    return any(s in NEEDS_MPE2 for s in setups)
