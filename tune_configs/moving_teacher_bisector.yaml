# Paper Table II, improved: moving_teacher_fine.yaml with the count-free teacher of generalization_bisector.yaml
# (scripted slot_rule: bisector: each robot heads for the bisector of its two bearing-neighbours, where the
# default rule gives rank k of n the slot 2 pi k / n and so needs the count n, which the network's attention
# does not carry). On Table III that teacher took the student from 58 to 94 % at an unseen n = 6. Here the
# question is the stages at v_T = 0.6 where the even rule's students stayed far under their teacher (n = 7, 8:
# 77 / 55 % against 96 / 92 %). With short pushes the bisector controller scores 97.0 / 96.3 / 95.0 % at n = 6 /
# 7 / 8, v_T = 0.6 (300 episodes, seed 0), without herding. The run covers v_T = 0.6 (stages 14 ... 20), from a
# clone of that controller at v_T = 0.6 only; 30 updates at most per stage, with the plateau rule.
#   encircle imitate --out runs/imitation/moving_bisector_v6 --robots 2-8 --target-speed 0.6 --actions fine \
#       --episodes 150 --rounds 3 --epochs 4 --label-temperature 0.3 --scripted-param slot_rule=bisector
#   encircle train --config tune_configs/moving_teacher_bisector.yaml --restore runs/imitation/moving_bisector_v6
#   python tools/results_table.py RUN_DIR --paper moving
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
  teacher_params:
    slot_rule: bisector  # the count-free slot rule (its herding and obstacle-clear phases do not apply)
curriculum:
  threshold: 0.9
  consecutive: 2       # two evaluations in a row at >= 90 %: no lucky pass
  max_updates: 30      # an unpassed stage ends after 30 updates and the run goes on (not a pass)
  plateau_patience: 4  # 4 evaluations (20 updates) without a new best: a fifth of the learning rate ...
  plateau_floor: 0.5   # ... counted once the stage's best is 50 %
  rehearsal: 0.4       # probability that a training episode takes an earlier stage's task
  start_stage: 14      # v_T = 0.6 from n = 2: the stages the students of the even rule fall short at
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
