"""Milliseconds per PPO-sized minibatch of our module under each way torch's CPU threads can wait.

One minibatch is what the learner does 192 times per n = 8 update: ``forward_train`` and the value head
on 1,024 robot observations (a batch of simulator worlds after some random steps), a policy-gradient
plus value loss, backward, and an Adam step. Each row runs in fresh Python processes, because libgomp
reads its waiting settings once, when torch is imported (``rllib_encircle.cpu_waiting``):

    passive, 2 threads   the package default for every process (OMP_WAIT_POLICY=PASSIVE)
    passive, 1 thread    one thread never waits for another
    spinning, 2 threads  what a training process gets (GOMP_SPINCOUNT=300000)

"alone" runs one process; "beside" runs two processes of the same kind at once (a side job beside a
training), and "spinning beside passive" pairs one of each. Both of a pair start together and time the
same number of minibatches, so their timed stretches overlap nearly whole.

Each worker is ``python -m rllib_encircle.bench.waiting THREADS MINIBATCHES WARMUP``: it prints one JSON line.

Usage:
    encircle bench waiting                 # all rows, 40 minibatches each (~2 min)
    encircle bench waiting --minibatches 20 --json out/waiting.json
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from typing import Any

import numpy as np

from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.world import EncircleWorld

MODES = {
    "passive2": ("passive, 2 threads", {"OMP_WAIT_POLICY": "PASSIVE"}, 2),
    "passive1": ("passive, 1 thread", {"OMP_WAIT_POLICY": "PASSIVE"}, 1),
    "spin2": ("spinning, 2 threads", {"OMP_WAIT_POLICY": "PASSIVE", "GOMP_SPINCOUNT": "300000"}, 2),
}
"""Label, environment and torch threads of each way of waiting."""
ROWS = [
    ("alone", ["passive2"]),
    ("alone", ["passive1"]),
    ("alone", ["spin2"]),
    ("beside", ["passive2", "passive2"]),
    ("beside", ["spin2", "spin2"]),
    ("beside", ["spin2", "passive2"]),
]
"""Each row: how it runs and the mode of each process in it."""
WORLDS, ROBOTS = 128, 8
"""128 worlds of 8 robots: 1,024 robot observations, the default PPO minibatch."""


def worker(threads: int, minibatches: int, warmup: int) -> dict[str, Any]:
    """Time ``minibatches`` minibatches in this process after ``warmup``: milliseconds per minibatch
    (``ms_per_minibatch``), the waiting settings it ran under (``waiting``) and its torch ``threads``."""
    # Lazy: libgomp reads the waiting settings this process was started with when torch is imported; the
    # module and its spaces import torch, Ray and PettingZoo, which the parent process never needs.
    import torch

    from rllib_encircle.envs.common import action_space, observation_space
    from rllib_encircle.models.encircle_module import EncircleRLModule
    from rllib_encircle.models.minibatch import timing_step

    torch.set_num_threads(threads)
    config = EnvConfig(n_robots=ROBOTS, n_obstacles=2)
    world = EncircleWorld(config, num_worlds=WORLDS, seed=0)
    rng = np.random.default_rng(0)
    obs = world.reset(seed=0)
    for _ in range(20):  # spread the robots so the team views differ, as early in training
        obs = world.step(rng.integers(0, config.n_actions, size=(WORLDS, config.max_robots))).obs
    rows = WORLDS * config.max_robots
    batch = {
        k: torch.as_tensor(np.asarray(v).reshape(rows, *np.shape(v)[2:]), dtype=torch.float32) for k, v in obs.items()
    }
    module = EncircleRLModule(
        observation_space=observation_space(config), action_space=action_space(config), model_config={}
    )
    optimizer = torch.optim.Adam(module.parameters(), lr=1e-4)
    actions = torch.as_tensor(rng.integers(0, config.n_actions, size=rows))

    def minibatch() -> None:
        timing_step(module, optimizer, batch, actions)

    for _ in range(warmup):
        minibatch()
    start = time.perf_counter()
    for _ in range(minibatches):
        minibatch()
    ms = 1e3 * (time.perf_counter() - start) / minibatches
    waiting = {name: os.environ.get(name) for name in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")}
    return {"ms_per_minibatch": ms, "waiting": waiting, "threads": torch.get_num_threads()}


def run_row(modes: list[str], minibatches: int, warmup: int) -> list[dict[str, Any]]:
    """Start one worker process per mode at once; what each :func:`worker` reports, in order."""
    procs = []
    for mode in modes:
        _, env_vars, threads = MODES[mode]
        env = {k: v for k, v in os.environ.items() if k not in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")}
        env.update(env_vars)
        cmd = [sys.executable, "-m", __name__, str(threads), str(minibatches), str(warmup)]
        procs.append(subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, text=True))
    out = []
    for proc in procs:
        stdout, _ = proc.communicate()
        if proc.returncode != 0:
            raise RuntimeError(f"worker failed with exit status {proc.returncode}")
        out.append(json.loads(stdout.strip().splitlines()[-1]))
    return out


def run_bench(minibatches: int, warmup: int, log: Any = print) -> list[dict[str, Any]]:
    """Every row of :data:`ROWS`, printing the table line by line with ``log``.

    Returns:
        Per row: ``run`` (alone or beside), ``modes`` and each process's ``ms_per_minibatch``.
    """
    header = f"{'run':<7} {'processes':<42} {'ms per minibatch':>20}"
    log(header + "\n" + "-" * len(header))
    results = []
    for how, modes in ROWS:
        ms = [out["ms_per_minibatch"] for out in run_row(modes, minibatches, warmup)]
        label = " beside ".join(MODES[m][0] for m in modes)
        log(f"{how:<7} {label:<42} {' / '.join(f'{x:.1f}' for x in ms):>20}")
        results.append({"run": how, "modes": modes, "ms_per_minibatch": ms})
    return results


def write_json(path: str, results: list[dict[str, Any]], minibatches: int) -> None:
    """The rows and the machine's core count, as JSON."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as handle:
        json.dump({"minibatches": minibatches, "cpu_count": os.cpu_count(), "rows": results}, handle, indent=2)
        handle.write("\n")


if __name__ == "__main__":  # a worker process of run_row: THREADS MINIBATCHES WARMUP
    threads, minibatches, warmup = (int(word) for word in sys.argv[1:4])
    print(json.dumps(worker(threads, minibatches, warmup)))
