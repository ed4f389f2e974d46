# Quick start: a two-stage curriculum, n = 2 then n = 3 robots, m = 2 obstacles, stationary target.
# The README's main job; on a 2-core laptop it finishes in well under an hour.
#   encircle train --config tune_configs/quickstart.yaml
# Every key is a TrainConfig field (rllib_encircle/training/config.py); unknown keys are errors.
env:
  n_obstacles: 2
  target_speed: 0.0
  frame: target        # positions relative to the target (the paper's "world" frame is an option)
curriculum:
  threshold: 0.9       # greedy success over 100 episodes that passes a stage (the paper's 90%)
  stages:
    - {n_robots: 2}
    - {n_robots: 3}
evaluation:
  interval: 5          # evaluate every 5 updates
  episodes: 100
  final_episodes: 500  # the final test: 500 greedy episodes, a seed no evaluation used
stop:
  env_steps: 3000000
  minutes: 90
