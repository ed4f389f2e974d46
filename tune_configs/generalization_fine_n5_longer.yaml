# Table III, a question: does more PPO at n = 5 carry further to the team sizes it never sees? The same as
# generalization_fine.yaml, started at stage 3 (n = 5) from that run's n = 5 module, with a pass made
# unreachable (1000 evaluations in a row) so that the stage trains its whole budget of 40 updates; the
# test grid then asks n = 6 and 7 again. Rehearsal still replays n = 2 ... 4.
#   encircle train --config tune_configs/generalization_fine_n5_longer.yaml \
#       --restore rllib_encircle/pretrained/generalization_fine/stage03_n5_m2_v0.4
#   python tools/generalization_table.py RUN_DIR/trial_*/checkpoint_000003 --robots 3 4 5 6 7 --obstacles 2
# Result: evaluations at 96-99 % throughout, final test 96.8 %; at m = 2, n = 5 / 6 / 7: 98.2 / 70.0 / 35.6 %
# (the starting module: 96.8 / 58.2 / 32.4 %).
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
