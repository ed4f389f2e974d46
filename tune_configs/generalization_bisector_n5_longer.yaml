# generalization_bisector.yaml's n = 5 stage trained on for its whole budget, as generalization_fine_n5_longer.yaml
# does for generalization_fine.yaml (there: n = 6 rose from 58.2 to 70.0 %): started at stage 3 from the shipped
# n = 5 module, with a pass made unreachable (1000 evaluations in a row), 40 updates; then the grid again.
#   encircle train --config tune_configs/generalization_bisector_n5_longer.yaml \
#       --restore rllib_encircle/pretrained/generalization_bisector/stage03_n5_m2_v0.4
#   python tools/generalization_table.py RUN_DIR/trial_*/stages/stage03_n5_m2_v0.4 --paper
# Result: 8 evaluations at 100 %, final test 99.6 %; at m = 2, n = 3 ... 7: 100 / 100 / 100 / 96.6 / 54.4 %
# (paper 89.0 / 99.8 / 99.8 / 96.0 / 83.8); shipped as pretrained/generalization_bisector_n5_longer/.
env:
  n_obstacles: 2
  target_speed: 0.4
  frame: target
  noop_action: true    # action 4: no push
  fine_actions: true   # actions 5-8: +x, -x, +y, -y at a quarter of the force (0.05 m from rest)
ppo:
  lr: 0.0001           # fine-tuning a module that already acts: small steps
  teacher_coeff: 0.5   # weight of the cross-entropy toward the scripted controller
  teacher_temperature: 0.3  # soft target: softmax(-(c - min c) / 0.3) over its plan costs of the 9 actions
  teacher_rows: 4096   # label 4096 random robot steps per update: planning over 9 actions is ~14x slower
  teacher_params:
    slot_rule: bisector  # the count-free slot rule (its herding and obstacle-clear phases do not apply)
curriculum:
  threshold: 0.9
  consecutive: 1000    # never passes: the stage trains all of max_updates
  max_updates: 40      # an unpassed stage ends after 40 updates and the run goes on (not a pass)
  plateau_patience: 4  # 4 evaluations (20 updates) without a new best: a fifth of the learning rate ...
  plateau_floor: 0.5   # ... counted once the stage's best is 50 %
  start_stage: 3
  rehearsal: 0.4       # probability that a training episode takes an earlier stage's task
  stages:
    - {n_robots: 2}
    - {n_robots: 3}
    - {n_robots: 4}
    - {n_robots: 5}
evaluation:
  interval: 5
  episodes: 100
  explore: false       # the paper's rule: greedy actions in the curriculum's evaluation
  final_episodes: 500
stop:
  env_steps: 20000000
  minutes: null
