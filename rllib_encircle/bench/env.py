"""Agent-steps per second of the core simulator, its PettingZoo face and MPE2's simple_spread.

Every environment is stepped with uniformly random actions (drawn with numpy, so action sampling
costs the same everywhere) and restarted when its episode ends: the core with a masked partial reset
of the finished worlds, the ParallelEnvs with ``reset()`` once ``agents`` is empty. Observations are
included (every env returns them from ``step``). An agent-step is one robot (agent) stepped once.

mpe2 comes with the ``bench`` extra (``pip install 'rllib-encircle[bench]'``); without it its row says
"unavailable".

Usage:
    encircle bench env                    # table, about 3 s per row
    encircle bench env --seconds 1 --json out/bench.json
    encircle bench env --repeats 3        # best of 3 interleaved rounds (noisy machines)
    encircle bench env --profile          # also profile the largest-B core loop
"""

from __future__ import annotations

import cProfile
import io
import json
import os
import platform
import pstats
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.world import EncircleWorld


@dataclass(frozen=True)
class EnvBenchParams:
    """What ``encircle bench env`` measures, and how long."""

    seconds: float = 3.0
    """Wall time of each measurement."""
    repeats: int = 1
    """Interleaved rounds; each row keeps its best."""
    worlds: tuple[int, ...] = (1, 64, 1024)
    """B values for the core."""
    robots: int = 8
    """Robots n (and mpe2 agents N)."""
    obstacles: int = 2
    """Obstacles m of encircle_v0."""
    seed: int = 0
    """Seed of layouts and random actions."""
    profile_top: int = 25
    """Functions listed by the profile."""

    def __post_init__(self) -> None:
        if not self.seconds > 0:
            raise ValueError(f"seconds must be > 0, got {self.seconds}")
        if self.repeats < 1:
            raise ValueError(f"repeats must be >= 1, got {self.repeats}")
        if not self.worlds or any(b < 1 for b in self.worlds):
            raise ValueError(f"worlds must all be >= 1, got {list(self.worlds)}")
        if self.robots < 2:
            raise ValueError(f"robots must be >= 2, got {self.robots}")


StepFn = Callable[[], int]
"""One step of an environment; returns the agent-steps it made."""

GOAL_RATIO = 100.0
"""Core at the largest B must reach this many times mpe2's agent-steps per second."""


@dataclass
class Measurement:
    """Throughput of one environment setting over one timed loop.

    Attributes:
        name: which environment.
        worlds: B, worlds stepped per call (1 for the ParallelEnvs).
        agents: agents per world.
        calls: step calls made while timing.
        agent_steps: agents stepped while timing.
        seconds: wall time of the timed loop.
    """

    name: str
    worlds: int
    agents: int
    calls: int
    agent_steps: int
    seconds: float

    @property
    def calls_per_s(self) -> float:
        return self.calls / self.seconds

    @property
    def agent_steps_per_s(self) -> float:
        return self.agent_steps / self.seconds


def measure(step_fn: StepFn, seconds: float, warmup: int = 3) -> tuple[int, int, float]:
    """Call ``step_fn`` for ``seconds`` of wall time after ``warmup`` untimed calls.

    Returns:
        (calls, agent-steps, elapsed seconds) of the timed loop; it always makes at least one call.
    """
    for _ in range(warmup):
        step_fn()
    calls = agent_steps = 0
    start = time.perf_counter()
    deadline = start + seconds
    while True:
        agent_steps += step_fn()
        calls += 1
        now = time.perf_counter()
        if now >= deadline:
            return calls, agent_steps, now - start


def core_stepper(num_worlds: int, n_robots: int, n_obstacles: int, seed: int) -> StepFn:
    """B worlds of the numpy core: random actions, then a masked reset of the worlds that ended."""
    config = EnvConfig(n_robots=n_robots, n_obstacles=n_obstacles, max_robots=max(n_robots, 8))
    world = EncircleWorld(config, num_worlds=num_worlds, seed=seed)
    world.reset()
    rng = np.random.default_rng(seed + 1)
    shape = (num_worlds, config.max_robots)
    agents = num_worlds * n_robots

    def step() -> int:
        result = world.step(rng.integers(0, config.n_actions, size=shape))
        done = result.terminated | result.truncated  # (B,)
        if done.any():
            world.reset(mask=done)
        return agents

    return step


def parallel_stepper(env: Any, seed: int) -> StepFn:
    """A PettingZoo ``ParallelEnv`` with random actions, reset whenever its ``agents`` list is empty."""
    env.reset(seed=seed)
    rng = np.random.default_rng(seed + 1)
    n_actions = env.action_space(env.possible_agents[0]).n

    def step() -> int:
        if not env.agents:
            env.reset()
        agents = env.agents
        actions = rng.integers(0, n_actions, size=len(agents))
        env.step({agent: int(a) for agent, a in zip(agents, actions, strict=True)})
        return len(agents)

    return step


def encircle_parallel_env(n_robots: int, n_obstacles: int) -> Any:
    """The PettingZoo face of ``encircle_v0``."""
    # Lazy: PettingZoo takes a third of a second to import, which ``encircle --help`` need not pay.
    from rllib_encircle.envs import parallel_env

    return parallel_env(n_robots=n_robots, n_obstacles=n_obstacles, max_robots=max(n_robots, 8))


def mpe2_parallel_env(n_agents: int) -> Any:
    """MPE2's ``simple_spread_v4`` with N agents and 25-step episodes, or None without mpe2."""
    try:
        from mpe2 import simple_spread_v4  # optional: the bench extra (mpe2 1.2.0 has v4 only)
    except ImportError:
        return None
    return simple_spread_v4.parallel_env(N=n_agents, max_cycles=25)


def build_steppers(params: EnvBenchParams) -> tuple[list[tuple[str, int, int, StepFn]], list[str]]:
    """(name, B, agents per world, step function) of every setting, and the names that are unavailable."""
    steppers: list[tuple[str, int, int, StepFn]] = []
    missing: list[str] = []
    n, m, seed = params.robots, params.obstacles, params.seed
    for b in params.worlds:
        steppers.append(("core EncircleWorld", b, n, core_stepper(b, n, m, seed)))
    faces = [
        ("PettingZoo encircle_v0", encircle_parallel_env(n, m)),
        ("mpe2 simple_spread_v4", mpe2_parallel_env(n)),
    ]
    for name, env in faces:
        if env is None:
            missing.append(name)
        else:
            steppers.append((name, 1, n, parallel_stepper(env, seed)))
    return steppers, missing


def run_all(params: EnvBenchParams) -> tuple[list[Measurement], list[str]]:
    """Measure every setting, one at a time, in ``--repeats`` interleaved rounds; keep each one's best round.

    Interleaving spreads slow spells of a shared machine over all settings, and the best round is the
    least disturbed one (as ``timeit`` advises), so ratios between rows are less noisy.
    """
    steppers, missing = build_steppers(params)
    best: dict[int, Measurement] = {}
    for round_index in range(params.repeats):
        for k, (name, worlds, agents, step_fn) in enumerate(steppers):
            calls, agent_steps, seconds = measure(step_fn, params.seconds)
            row = Measurement(name, worlds, agents, calls, agent_steps, seconds)
            if k not in best or row.agent_steps_per_s > best[k].agent_steps_per_s:
                best[k] = row
            print(
                f"  round {round_index + 1}/{params.repeats}: {name} B={worlds}: {row.agent_steps_per_s:,.0f}",
                file=sys.stderr,
                flush=True,
            )
    return [best[k] for k in range(len(steppers))], missing


def core_to_mpe2_ratio(rows: list[Measurement]) -> tuple[int, float] | None:
    """(B, ratio) of the largest-B core row's agent-steps/s over mpe2's, or None without both."""
    core = [r for r in rows if r.name.startswith("core")]
    mpe2 = [r for r in rows if r.name.startswith("mpe2")]
    if not core or not mpe2:
        return None
    best = max(core, key=lambda r: r.worlds)
    return best.worlds, best.agent_steps_per_s / mpe2[0].agent_steps_per_s


def format_table(rows: list[Measurement], missing: list[str]) -> str:
    """The results as an aligned text table."""
    header = f"{'environment':<24} {'B':>5} {'agents':>6} {'calls/s':>10} {'agent-steps/s':>14}"
    lines = [header, "-" * len(header)]
    for r in rows:
        lines.append(f"{r.name:<24} {r.worlds:>5} {r.agents:>6} {r.calls_per_s:>10.1f} {r.agent_steps_per_s:>14,.0f}")
    for name in missing:
        lines.append(f"{name:<24} {'':>5} {'':>6} {'':>10} {'unavailable':>14}")
    ratio = core_to_mpe2_ratio(rows)
    if ratio is not None:
        b, value = ratio
        verdict = "met" if value >= GOAL_RATIO else "NOT met"
        lines.append(f"\ncore@B={b} / mpe2: {value:,.1f}x  (goal >= {GOAL_RATIO:.0f}x: {verdict})")
    return "\n".join(lines)


def profile_core(params: EnvBenchParams) -> str:
    """cProfile of the largest-B core loop for ``seconds``: top functions by own and cumulative time."""
    b = max(params.worlds)
    step_fn = core_stepper(b, params.robots, params.obstacles, params.seed)
    step_fn()  # warm up outside the profile
    profiler = cProfile.Profile()
    profiler.enable()
    calls, _, seconds = measure(step_fn, params.seconds, warmup=0)
    profiler.disable()
    out = io.StringIO()
    out.write(f"cProfile of the core loop at B={b}: {calls} steps in {seconds:.2f} s (with profiling overhead)\n")
    stats = pstats.Stats(profiler, stream=out).strip_dirs()
    out.write(f"\n--- top {params.profile_top} by own time (tottime) ---\n")
    stats.sort_stats("tottime").print_stats(params.profile_top)
    out.write(f"--- top {params.profile_top} rllib_encircle functions by cumulative time ---\n")
    pstats.Stats(profiler, stream=out).sort_stats("cumulative").print_stats("rllib_encircle", params.profile_top)
    return out.getvalue()


def write_json(path: str, rows: list[Measurement], missing: list[str], params: EnvBenchParams) -> None:
    """The figures and the conditions they were measured under, as JSON."""
    ratio = core_to_mpe2_ratio(rows)
    payload = {
        "seconds_per_measurement": params.seconds,
        "repeats": params.repeats,
        "robots": params.robots,
        "obstacles": params.obstacles,
        "seed": params.seed,
        "results": [
            {**asdict(r), "calls_per_s": r.calls_per_s, "agent_steps_per_s": r.agent_steps_per_s} for r in rows
        ],
        "unavailable": missing,
        "core_over_mpe2": None if ratio is None else {"worlds": ratio[0], "ratio": ratio[1], "goal": GOAL_RATIO},
        "python": platform.python_version(),
        "numpy": np.__version__,
        "machine": platform.machine(),
        "cpu_count": os.cpu_count(),
    }
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    with open(path, "w") as handle:
        json.dump(payload, handle, indent=2)
        handle.write("\n")
