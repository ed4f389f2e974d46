# Paper Table I, the paper's own method: pure PPO on the curriculum n = 2 ... 8 robots, m = 2 obstacles,
# stationary target, the paper's network, reward and four actions; a stage passes at 90 % greedy success
# over 100 evaluation episodes. The paper spent 11,900 updates (48.7 M env steps).
#   encircle train --config tune_configs/table1_paper.yaml --out runs/table1_paper
# Every key is a TrainConfig field (rllib_encircle/training/config.py); unknown keys are errors.
title: Paper Table I, the paper's method (pure PPO)
paper: table1
env:
  n_obstacles: 2
  target_speed: 0.0
  frame: target        # positions relative to the target (translation invariant); "world" is the paper's
curriculum:
  threshold: 0.9
  stages: {n_robots: [2, 3, 4, 5, 6, 7, 8]}
evaluation:
  interval: 5          # evaluate every 5 updates (greedy, 100 episodes)
  episodes: 100
  final_episodes: 500  # the final test: 500 greedy episodes, a seed no evaluation used
stop:
  env_steps: 48700000  # the paper's whole budget
  minutes: null
