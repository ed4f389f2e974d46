"""How torch's CPU threads wait for each other: chosen per process, before torch loads OpenMP.

torch's Linux wheels run their intra-op threads on GNU OpenMP (libgomp). Between two parallel regions a
thread waits for the next one either by spinning (it keeps its core busy but starts the next op at once)
or by sleeping in the kernel (its core is free, but every wake-up is a system call). libgomp reads its
choice once, when torch is imported, from ``OMP_WAIT_POLICY`` and ``GOMP_SPINCOUNT``; nothing changes
it later in the process. Each process therefore gets the waiting that suits its job:

- **Every process** waits passively: ``import rllib_encircle`` sets ``OMP_WAIT_POLICY=PASSIVE``
  (:func:`wait_passively`). A side job beside a training (an ``encircle eval``, a test run, a grid of
  evaluations) then never burns a core that another process needs.
- **A process that trains** spins, with libgomp's own default count (:data:`TRAINING_SPIN_COUNT`), which
  overrides ``PASSIVE``. The learner's 2 threads meet at every op of every minibatch, tens of
  microseconds apart, and waking a sleeping thread each time cost more than the second thread gave.
  ``encircle train`` gives its Ray workers (the Tune trial that learns, and the env runners, which run
  one torch thread and so never wait) :func:`training_worker_env`; ``encircle imitate`` and the
  benchmark tools call :func:`spin_in_this_process` before they import torch.

Measured on the 2-core machine (``encircle bench waiting``, docs/results.md "Training throughput"):
one n = 8 PPO minibatch (1,024 agent steps, forward, backward and Adam) took 69 ms with 2 passive
threads, 57 ms with 1 thread and 39 ms with 2 spinning threads. Two such jobs at once took 76 ms each
when both waited passively and 755 ms each when both spun, while a passive job beside a spinning one
took 75 ms: spinning is only for the process that owns the machine. A value the user set for either
variable always wins, and nothing here changes it.
"""

from __future__ import annotations

import os
import sys

WAIT_VARIABLES = ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")
"""The environment variables that set how libgomp's threads wait."""
TRAINING_SPIN_COUNT = "300000"
"""``GOMP_SPINCOUNT`` of a training process: libgomp's count when no policy is set (a few milliseconds of
spinning before a thread sleeps), long enough to span the gaps between a minibatch's ops."""

USER_CHOSE_WAITING = any(name in os.environ for name in WAIT_VARIABLES)
"""Whether the user set one of :data:`WAIT_VARIABLES`: read when this module is first imported, which
``import rllib_encircle`` does before it sets anything."""


def wait_passively() -> None:
    """Make this process and its children wait passively, unless the user chose (run at package import).

    Ray's local workers inherit the setting.
    """
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


def training_worker_env() -> dict[str, str]:
    """Environment variables for the Ray workers of a training: spinning, unless the user chose.

    Returns:
        ``{"GOMP_SPINCOUNT": TRAINING_SPIN_COUNT}``, or ``{}`` when the user set either variable.

    Example:
        >>> sorted(training_worker_env()) in ([], ["GOMP_SPINCOUNT"])
        True
    """
    return {} if USER_CHOSE_WAITING else {"GOMP_SPINCOUNT": TRAINING_SPIN_COUNT}


def spin_in_this_process() -> bool:
    """Let this process's torch threads spin while they wait, if torch is not loaded yet.

    For a process whose own threads do the heavy work (an imitation fit, a benchmark's learner). Child
    processes started afterwards inherit the setting.

    Returns:
        True if ``GOMP_SPINCOUNT`` was set here. False if the user chose a waiting policy, or if torch is
        already imported (libgomp has read its settings; a later change would only mislead).
    """
    if USER_CHOSE_WAITING or "torch" in sys.modules:
        return False
    os.environ.update(training_worker_env())
    return True
