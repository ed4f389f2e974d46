# Paper Table II, the paper's own method: pure PPO, escaping target at v_T = 0.2, 0.4, 0.6 in turn, each
# over n = 2 ... 8 robots (21 stages), m = 2 obstacles. The paper spent 13,900 updates (56.9 M env steps).
#   encircle train --config tune_configs/table2_paper.yaml --out runs/table2_paper
extends: table1_paper.yaml
title: Paper Table II, the paper's method (pure PPO)
paper: table2
curriculum:
  stages: {target_speed: [0.2, 0.4, 0.6], n_robots: [2, 3, 4, 5, 6, 7, 8]}
stop:
  env_steps: 56900000  # the paper's budget (13,900 x 4,096)
