# Paper Table III, the paper's own method: pure PPO on n = 2 ... 5 robots, m = 2, target escaping at
# v_T = 0.4, then the n = 5 policy tested without fine-tuning on n = 3 ... 7 and m = 2, 3, 4
# (encircle results grid --checkpoint MODULE --paper table3). From random weights the escaping target is
# not learned, so the run continues the shipped Table I n = 2 module.
#   encircle train --config tune_configs/table3_paper.yaml --out runs/table3_paper
extends: table1_paper.yaml
title: Paper Table III, the paper's method (pure PPO)
paper: table3
env:
  target_speed: 0.4
curriculum:
  stages: {n_robots: [2, 3, 4, 5]}
stop:
  env_steps: 20000000
phases:
  - name: train
    train: {}
    restore: pretrained:table1_paper
