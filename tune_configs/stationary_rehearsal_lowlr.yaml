# Experiment: stationary_rehearsal.yaml with a fifth of the learning rate, for a stage that plateaus.
# The shipped n = 5 module (pretrained/stationary_rehearsal/stage03_n5_m2_v0.0) passed with it, continued from
# 300 updates of stationary_rehearsal.yaml at n = 5 (docs/RESULTS.md, "Rehearsal against forgetting"):
#   encircle train --config tune_configs/stationary_rehearsal_lowlr.yaml --start-stage 3 --restore CHECKPOINT
env:
  n_obstacles: 2
  target_speed: 0.0
  frame: target
ppo:
  lr: 0.0001         # a fifth of the default 5e-4, for the n = 5 plateau (experiment)
curriculum:
  threshold: 0.9
  rehearsal: 0.4       # the change: probability that a training episode takes an earlier stage's task
  stages:
    - {n_robots: 2}
    - {n_robots: 3}
    - {n_robots: 4}
    - {n_robots: 5}
    - {n_robots: 6}
    - {n_robots: 7}
    - {n_robots: 8}
evaluation:
  interval: 5
  episodes: 100
  explore: true        # as stationary_sampled.yaml: sampled actions in the curriculum's evaluation
  final_episodes: 500
stop:
  env_steps: 48700000  # the paper's whole budget; our goal is a tenth of it
  minutes: null
