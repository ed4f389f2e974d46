# Quick start: a two-stage curriculum, n = 2 then n = 3 robots, m = 2 obstacles, stationary target, with the
# no-op action (as stationary_noop.yaml). The README's main job: 150-250 updates, 0.62-1.03 M env steps and
# 12-25 minutes on a 2-core machine when it passes (the latest two, in fresh clones: 255 and 175 updates,
# tests 90.0 and 87.0 %). Three of the last ten runs stalled at n = 3 (stopped after 293, 260 and 201 updates), all before
# the plateau rule's current form, which lowers the learning rate of such a stage (docs/RESULTS.md, "The
# quick start's n = 3 plateau"). quickstart_fine.yaml adds short pushes.
#   encircle train --config tune_configs/quickstart.yaml
# Every key is a TrainConfig field (rllib_encircle/training/config.py); unknown keys are errors.
env:
  n_obstacles: 2
  target_speed: 0.0
  frame: target        # positions relative to the target (the paper's "world" frame is an option)
  noop_action: true    # a fifth, no-op action: greedy robots can hold their slot (docs/RESULTS.md)
curriculum:
  threshold: 0.9       # greedy success over 100 episodes that passes a stage (the paper's 90%)
  plateau_patience: 4  # 4 evaluations (20 updates) without a new best: a fifth of the learning rate ...
  plateau_floor: 0.5   # ... counted once the stage's best is 50 % (n = 3 starts at 0-4 % for 20-80 updates)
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
