# Paper Table II, improved: moving_teacher_relative.yaml with a wider module (process 128, obstacle LSTM
# 32, target encoder 64) and the avoidance rows weighted 5x instead of 10x. At the paper's sizes, weighting
# the avoidance rows taught avoidance but cost the rest of the behaviour; the wider module pays less
# (docs/RESULTS.md, tools/clone_fidelity.py). Run from a fresh clone with the same options, at v_T = 0.4:
#   encircle imitate --out runs/imitation/ab_wide_relative_x10_w5 --robots 2-4 --target-speed 0.4 \
#       --episodes 200 --rounds 5 --epochs 4 --obstacles-relative --obstacle-scale 10 --obstacle-weight 5 \
#       --model process_hidden=128 --model obstacle_hidden=32 --model target_hidden=64
#   encircle train --config tune_configs/moving_teacher_wide.yaml \
#       --restore runs/imitation/ab_wide_relative_x10_w5 --start-stage 7
env:
  n_obstacles: 2
  frame: target
model:
  obstacles_relative: true      # the LSTM sees p_k - p_j; the observation stays the paper's
  obstacle_position_scale: 10.0 # ... in decimetres
  process_hidden: 128           # wider than the paper's 32, 10 and 20: the weighted copy costs less elsewhere
  obstacle_hidden: 32
  target_hidden: 64
ppo:
  lr: 0.0001           # fine-tuning a module that already acts: small steps
  teacher_coeff: 0.5   # weight of the cross-entropy toward the scripted controller's action
  teacher_obstacle_weight: 5.0   # rows where the obstacles change the controller's action weigh 5x
curriculum:
  threshold: 0.9
  consecutive: 2       # two evaluations in a row at >= 90 %: no lucky pass
  rehearsal: 0.4       # probability that a training episode takes an earlier stage's task
  stages:
    - {target_speed: 0.2, n_robots: 2}
    - {target_speed: 0.2, n_robots: 3}
    - {target_speed: 0.2, n_robots: 4}
    - {target_speed: 0.2, n_robots: 5}
    - {target_speed: 0.2, n_robots: 6}
    - {target_speed: 0.2, n_robots: 7}
    - {target_speed: 0.2, n_robots: 8}
    - {target_speed: 0.4, n_robots: 2}
    - {target_speed: 0.4, n_robots: 3}
    - {target_speed: 0.4, n_robots: 4}
    - {target_speed: 0.4, n_robots: 5}
    - {target_speed: 0.4, n_robots: 6}
    - {target_speed: 0.4, n_robots: 7}
    - {target_speed: 0.4, n_robots: 8}
    - {target_speed: 0.6, n_robots: 2}
    - {target_speed: 0.6, n_robots: 3}
    - {target_speed: 0.6, n_robots: 4}
    - {target_speed: 0.6, n_robots: 5}
    - {target_speed: 0.6, n_robots: 6}
    - {target_speed: 0.6, n_robots: 7}
    - {target_speed: 0.6, n_robots: 8}
evaluation:
  interval: 5
  episodes: 100
  explore: false       # the paper's rule: greedy actions in the curriculum's evaluation
  final_episodes: 500
stop:
  env_steps: 56900000  # the paper's budget (13,900 x 4,096)
  minutes: null
