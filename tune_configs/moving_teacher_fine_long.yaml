# Paper Table II, improved: moving_teacher_fine.yaml's last three stages (n = 6, 7, 8 at v_T = 0.6) with a
# far longer teacher term. With 20 updates a stage, the student stayed 3 / 20 / 47 points under its teacher
# there (greedy, 500 episodes: 90.6 / 75.8 / 45.2 % against the controller's 94.0 / 96.3 / 92.0 %), while at
# n = 5 it matched it; on Table I the n = 8 student reached its teacher only after 74 updates
# (stationary_teacher.yaml). So: 80 updates at most per stage, and the quick start's plateau rule (a fifth
# of the learning rate after 20 updates without a new best) to settle a stage that hovers near 90 %.
# Everything else is moving_teacher_fine.yaml. It starts at stage 18, from the shipped stage-17 module:
#   encircle train --config tune_configs/moving_teacher_fine_long.yaml \
#       --restore rllib_encircle/pretrained/moving_teacher_fine/stage17_n5_m2_v0.6
# Result (docs/RESULTS.md, "A far longer teacher term"): n = 6 passed after 35 updates (the shipped stage 18,
# 91.2 % on 500 episodes); n = 7 and 8 spent their 80 updates at 77.0 and 54.6 %; final test 57.6 %.
env:
  n_obstacles: 2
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
  max_updates: 80      # four times moving_teacher_fine's budget: Table I's n = 8 reached its teacher after 74
  plateau_patience: 4  # 4 evaluations (20 updates) without a new best: a fifth of the learning rate ...
  plateau_floor: 0.5   # ... counted once the stage's best is 50 %
  rehearsal: 0.4       # probability that a training episode takes an earlier stage's task
  start_stage: 18      # n = 6 at v_T = 0.6: the stages before it are passed by the shipped modules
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
