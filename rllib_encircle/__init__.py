"""rllib-encircle: multi-robot cooperative target encirclement with RLlib."""

__version__ = "0.1.0"
