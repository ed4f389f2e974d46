"""The encirclement simulator core: numpy only, batched over B worlds and N robots."""

from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.state import WorldState
from rllib_encircle.sim.world import EncircleWorld, StepResult, Task

__all__ = ["EncircleWorld", "EnvConfig", "StepResult", "Task", "WorldState"]
