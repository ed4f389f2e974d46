# Quick start, the README's main job: Table I's curriculum cut to n = 2 then n = 3 robots, with a fifth,
# no-op action (greedy robots can hold their slot) and the plateau rule: a stage whose evaluations find no
# new best in 4 rounds (20 updates), counted once its best is 50 %, trains on at a fifth of the rate.
# The lean learner: 3 epochs of 512-row minibatches (as many gradient steps per update as 6 x 1,024, at half
# the cost), chosen by the wall-clock time to pass this recipe (docs/results.md, "The RL loop"). A stage
# passes on two evaluations of 200 episodes in a row at 92 %: at one of 100 episodes at 90 %, or two in a
# row, a module of 88-89 % still passed by luck.
#   encircle train --config tune_configs/quickstart.yaml --out runs/quickstart
extends: table1_paper.yaml
title: Quick start (n = 2, 3; stationary target)
env:
  noop_action: true
ppo:
  num_epochs: 3
  minibatch_size: 512
evaluation:
  episodes: 200
curriculum:
  threshold: 0.92
  consecutive: 2
  plateau_patience: 4
  plateau_floor: 0.5
  stages: {n_robots: [2, 3]}
stop:
  env_steps: 3000000
  minutes: 90
