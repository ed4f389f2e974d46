# Paper Table I, improved: stationary_greedy_lowlr.yaml (greedy rule, rehearsal, lr 1e-4) with 40 % of the
# training episodes in the task's hard layout: an obstacle on the rho circle, blocking a slot. Trained
# policies lose most of their failures there (docs/RESULTS.md); by chance it is one episode in five.
# Evaluations and the final test keep the paper's uniform layouts. Made to continue the greedy n = 4 run:
#   encircle train --config tune_configs/stationary_hard_layouts.yaml --start-stage 2 \
#     --restore runs/greedy_n4_lowlr/trial_fcc6b_00000/checkpoint_000020
env:
  n_obstacles: 2
  target_speed: 0.0
  frame: target
ppo:
  lr: 0.0001           # as stationary_rehearsal_lowlr.yaml
curriculum:
  threshold: 0.9
  consecutive: 2       # two evaluations in a row at >= 90 %: no lucky pass
  rehearsal: 0.4       # probability that a training episode takes an earlier stage's task
  train_obstacle_on_circle: 0.4  # training only: share of episodes with an obstacle blocking a slot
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
  explore: false       # the paper's rule: greedy actions in the curriculum's evaluation
  final_episodes: 500
stop:
  env_steps: 48700000  # the paper's whole budget; our goal is a tenth of it
  minutes: null
