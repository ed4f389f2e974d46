"""rllib-encircle: multi-robot cooperative target encirclement with RLlib."""

import os

# Torch's CPU threads (OpenMP) spin while they wait for each other by default. On a laptop the learner, the
# env runners and any side job share a few cores, and a thread spinning on a core another process needs
# cost 2-6x in our measurements; waiting passively cost nothing measurable in a training alone (RESULTS.md,
# "Any other torch work ..."). It must be set before torch loads OpenMP, and Ray's local workers inherit
# it from this process. A value the user set wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = "0.1.0"
