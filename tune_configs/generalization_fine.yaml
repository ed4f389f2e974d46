# Paper Table III, improved: generalization_imitation.yaml with Table II's short pushes and soft teacher
# term (moving_teacher_fine.yaml). On Table II those took n = 5 at v_T = 0.6 to 97.8 % in 10 updates, where
# the four-action modules stayed at 87 %. The protocol stays the paper's: the clone, PPO and the teacher term
# see n = 2 ... 5 only (m = 2, v_T = 0.4), and the test grid adds n = 6, 7 and m = 3, 4. The quick start's
# plateau rule and a budget of 40 updates per stage keep a stage that hovers near 90 % from running on.
#   encircle imitate --out runs/imitation/escape04_fine_n2-5 --robots 2-5 --target-speed 0.4 --actions fine \
#       --episodes 300 --rounds 3 --epochs 4 --label-temperature 0.3
#   encircle train --config tune_configs/generalization_fine.yaml --restore runs/imitation/escape04_fine_n2-5
#   python tools/generalization_table.py RUN_DIR/trial_*/stages/stage03_n5_m2_v0.4 --paper
# Result: every stage passed at 10 updates (40 updates, 164k env steps, 10.8 min); the n = 5 module 96.8 % on
# 500 episodes (pretrained/generalization_fine/), final test 96.4 %; n = 6 / 7 at m = 2: 58.2 / 32.4 %.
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
  consecutive: 2       # two evaluations in a row at >= 90 %: no lucky pass
  max_updates: 40      # an unpassed stage ends after 40 updates and the run goes on (not a pass)
  plateau_patience: 4  # 4 evaluations (20 updates) without a new best: a fifth of the learning rate ...
  plateau_floor: 0.5   # ... counted once the stage's best is 50 %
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
