# Paper Table I with the paper's own rule, greedy evaluation, on top of rehearsal and lr 1e-4:
# stationary_rehearsal_lowlr.yaml with evaluation.explore false and two passing evaluations in a row.
# Made to continue the shipped n = 5 module under the greedy rule from n = 4 (stage 2), where its greedy
# success was 67.7 % on 300 episodes:
#   encircle train --config tune_configs/stationary_greedy_lowlr.yaml --start-stage 2 \
#     --restore rllib_encircle/pretrained/stationary_rehearsal/stage03_n5_m2_v0.0
env:
  n_obstacles: 2
  target_speed: 0.0
  frame: target
ppo:
  lr: 0.0001           # as stationary_rehearsal_lowlr.yaml
curriculum:
  threshold: 0.9
  consecutive: 2       # two evaluations in a row at >= 90 %: no lucky pass (84 % true success: 0.45 %)
  rehearsal: 0.4       # probability that a training episode takes an earlier stage's task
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
