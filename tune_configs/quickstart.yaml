# Quick start, the README's main job: Table I's curriculum cut to n = 2 then n = 3 robots, with a fifth,
# no-op action (greedy robots can hold their slot) and the plateau rule: a stage whose evaluations find no
# new best in 4 rounds (20 updates), counted once its best is 50 %, trains on at a fifth of the rate.
#   encircle train --config tune_configs/quickstart.yaml --out runs/quickstart
extends: table1_paper.yaml
title: Quick start (n = 2, 3; stationary target)
env:
  noop_action: true
curriculum:
  plateau_patience: 4
  plateau_floor: 0.5
  stages: {n_robots: [2, 3]}
stop:
  env_steps: 3000000
  minutes: 90
