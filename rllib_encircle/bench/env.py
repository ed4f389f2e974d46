"""Agent-steps per second of the core simulator, its PettingZoo face and MPE2's simple_spread.

Every environment is stepped with uniformly random actions (drawn with numpy, so action sampling
costs the same everywhere) and restarted when its episode ends: the core with a masked partial reset
of the finished worlds, the ParallelEnvs with ``reset()`` once ``agents`` is empty. Observations are
included (every env returns them from ``step``). An agent-step is one robot (agent) stepped once.

Usage:
    .venv/bin/python tools/bench_env.py                    # table, about 3 s per row
    .venv/bin/python tools/bench_env.py --seconds 1 --json out/bench.json
    .venv/bin/python tools/bench_env.py --repeats 3       # best of 3 interleaved rounds (noisy machines)
    .venv/bin/python tools/bench_env.py --profile          # also profile the largest-B core loop
"""

from __future__ import annotations

import argparse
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

import numpy as np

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
    from rllib_encircle.sim import EncircleWorld, EnvConfig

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


def parallel_stepper(env: object, seed: int) -> StepFn:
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


def encircle_parallel_env(n_robots: int, n_obstacles: int) -> object | None:
    """The PettingZoo face of ``encircle_v0``, or None when it cannot be imported yet."""
    try:
        from rllib_encircle.envs import parallel_env
    except ImportError:
        return None
    return parallel_env(n_robots=n_robots, n_obstacles=n_obstacles, max_robots=max(n_robots, 8))


def mpe2_parallel_env(n_agents: int) -> object | None:
    """MPE2's ``simple_spread_v3`` with N agents and 25-step episodes, or None without mpe2."""
    try:
        from mpe2 import simple_spread_v3
    except ImportError:
        return None
    return simple_spread_v3.parallel_env(N=n_agents, max_cycles=25)


def build_steppers(args: argparse.Namespace) -> tuple[list[tuple[str, int, int, StepFn]], list[str]]:
    """(name, B, agents per world, step function) of every setting, and the names that are unavailable."""
    steppers: list[tuple[str, int, int, StepFn]] = []
    missing: list[str] = []
    for b in args.worlds:
        steppers.append(("core EncircleWorld", b, args.robots, core_stepper(b, args.robots, args.obstacles, args.seed)))
    faces = [
        ("PettingZoo encircle_v0", encircle_parallel_env(args.robots, args.obstacles)),
        ("mpe2 simple_spread_v3", mpe2_parallel_env(args.robots)),
    ]
    for name, env in faces:
        if env is None:
            missing.append(name)
        else:
            steppers.append((name, 1, args.robots, parallel_stepper(env, args.seed)))
    return steppers, missing


def run_all(args: argparse.Namespace) -> tuple[list[Measurement], list[str]]:
    """Measure every setting, one at a time, in ``--repeats`` interleaved rounds; keep each one's best round.

    Interleaving spreads slow spells of a shared machine over all settings, and the best round is the
    least disturbed one (as ``timeit`` advises), so ratios between rows are less noisy.
    """
    steppers, missing = build_steppers(args)
    best: dict[int, Measurement] = {}
    for round_index in range(args.repeats):
        for k, (name, worlds, agents, step_fn) in enumerate(steppers):
            calls, agent_steps, seconds = measure(step_fn, args.seconds)
            row = Measurement(name, worlds, agents, calls, agent_steps, seconds)
            if k not in best or row.agent_steps_per_s > best[k].agent_steps_per_s:
                best[k] = row
            print(
                f"  round {round_index + 1}/{args.repeats}: {name} B={worlds}: {row.agent_steps_per_s:,.0f}",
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


def profile_core(args: argparse.Namespace) -> str:
    """cProfile of the largest-B core loop for ``--seconds``: top functions by own and cumulative time."""
    b = max(args.worlds)
    step_fn = core_stepper(b, args.robots, args.obstacles, args.seed)
    step_fn()  # warm up outside the profile
    profiler = cProfile.Profile()
    profiler.enable()
    calls, _, seconds = measure(step_fn, args.seconds, warmup=0)
    profiler.disable()
    out = io.StringIO()
    out.write(f"cProfile of the core loop at B={b}: {calls} steps in {seconds:.2f} s (with profiling overhead)\n")
    stats = pstats.Stats(profiler, stream=out).strip_dirs()
    out.write(f"\n--- top {args.profile_top} by own time (tottime) ---\n")
    stats.sort_stats("tottime").print_stats(args.profile_top)
    out.write(f"--- top {args.profile_top} rllib_encircle functions by cumulative time ---\n")
    pstats.Stats(profiler, stream=out).sort_stats("cumulative").print_stats("rllib_encircle", args.profile_top)
    return out.getvalue()


def write_json(path: str, rows: list[Measurement], missing: list[str], args: argparse.Namespace) -> None:
    """The figures and the conditions they were measured under, as JSON."""
    ratio = core_to_mpe2_ratio(rows)
    payload = {
        "seconds_per_measurement": args.seconds,
        "repeats": args.repeats,
        "robots": args.robots,
        "obstacles": args.obstacles,
        "seed": args.seed,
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


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description="Agent-steps per second of the encirclement core (several B), its PettingZoo face "
        "and mpe2 simple_spread_v3, with random actions; prints a table and the core/mpe2 ratio.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--seconds", type=float, default=3.0, help="wall time of each measurement")
    parser.add_argument("--repeats", type=int, default=1, help="interleaved rounds; each row keeps its best")
    parser.add_argument("--worlds", type=int, nargs="+", default=[1, 64, 1024], help="B values for the core")
    parser.add_argument("--robots", type=int, default=8, help="robots n (and mpe2 agents N)")
    parser.add_argument("--obstacles", type=int, default=2, help="obstacles m of encircle_v0")
    parser.add_argument("--seed", type=int, default=0, help="seed of layouts and random actions")
    parser.add_argument("--json", metavar="OUT", help="also write the figures to this JSON file")
    parser.add_argument("--profile", action="store_true", help="print a cProfile of the largest-B core loop")
    parser.add_argument("--profile-top", type=int, default=25, help="functions listed by --profile")
    args = parser.parse_args(argv)
    if args.seconds <= 0:
        parser.error(f"--seconds must be > 0, got {args.seconds}")
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")
    if any(b < 1 for b in args.worlds):
        parser.error(f"--worlds must all be >= 1, got {args.worlds}")
    if args.robots < 2:
        parser.error(f"--robots must be >= 2, got {args.robots}")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    rows, missing = run_all(args)
    print(format_table(rows, missing))
    if args.json:
        write_json(args.json, rows, missing, args)
    if args.profile:
        print()
        print(profile_core(args))
    return 0


if __name__ == "__main__":
    sys.exit(main())
