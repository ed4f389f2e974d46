# moving_teacher_bisector_gatv2_n8_touch.yaml with 40 % of the training episodes in the hard layout: an obstacle
# on the rho circle, where a slot would touch it (curriculum.train_obstacle_on_circle; evaluations and the final
# test stay on the paper's uniform layouts). In the uniform layouts 23 % of the episodes are hard; the 120-update
# touch module succeeds 87.1 % on them at n = 8, v_T = 0.6 and 97.1 % on the rest (85.4 % with every layout hard;
# its teacher 93.0 %).
# From that module:
#   encircle train --config tune_configs/moving_teacher_bisector_gatv2_n8_hard.yaml \
#       --restore rllib_encircle/pretrained/moving_teacher_bisector_gatv2_n8_touch2/stage20_n8_m2_v0.6
# Result (docs/RESULTS.md, "Where the 120-update module fails"): final test 90.8 %, 87.3 % over seeds 0-3 (from
# 93.45), 78.8 % with every layout hard (from 85.4): worse on both kinds of layout. Not shipped.
env:
  n_obstacles: 2
  frame: target
  noop_action: true    # action 4: no push
  fine_actions: true   # actions 5-8: +x, -x, +y, -y at a quarter of the force (0.05 m from rest)
model:
  gacm_attention: gatv2  # dynamic attention: a robot can weigh its own bearing-neighbours above the rest
ppo:
  lr: 0.0001           # fine-tuning a module that already acts: small steps
  teacher_coeff: 0.5   # as moving_teacher_bisector_gatv2.yaml
  teacher_temperature: 0.3  # soft target: softmax(-(c - min c) / 0.3) over its plan costs of the 9 actions
  teacher_rows: 4096   # label 4096 random robot steps per update: planning over 9 actions is ~14x slower
  teacher_params:
    slot_rule: bisector  # the count-free slot rule (its herding and obstacle-clear phases do not apply)
    obstacle_weight: 0.2  # a 25th of the default 5: at n = 8, v_T = 0.6 it encircles 98.25 % instead of 94.25
curriculum:
  threshold: 0.9
  consecutive: 1000    # no pass: the stage trains its whole budget
  max_updates: 60      # then the stage ends (not a pass) and the final test runs
  plateau_patience: 4  # 4 evaluations (20 updates) without a new best: a fifth of the learning rate ...
  plateau_floor: 0.5   # ... counted once the stage's best is 50 %
  rehearsal: 0.4       # probability that a training episode takes an earlier stage's task
  train_obstacle_on_circle: 0.4  # training only: share of episodes with an obstacle blocking a slot
  start_stage: 20      # n = 8, v_T = 0.6 only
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
