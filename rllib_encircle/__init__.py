"""rllib-encircle: multi-robot cooperative target encirclement with RLlib."""

from rllib_encircle import cpu_waiting

# Passive OpenMP waiting for every process unless the user chose; it must be set before torch loads
# OpenMP, and Ray's local workers inherit it. Training processes spin instead (see cpu_waiting).
cpu_waiting.wait_passively()

__version__ = "0.1.0"
