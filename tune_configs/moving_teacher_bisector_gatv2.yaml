# Paper Table II, improved: moving_teacher_bisector.yaml with GACM's dynamic attention (GATv2's logits
# aᵀ LeakyReLU(U E^i + V E^j) instead of the paper's static LeakyReLU(aᵀ[E^i ‖ E^j]), which ranks every robot's
# neighbours alike). On Table III that change took the unseen n = 7 from 54 to 96.6 %
# (generalization_bisector_gatv2.yaml). Here the question is n = 7, 8 at v_T = 0.6, where the paper-attention
# student stayed at 85.8 / 71.6 % against its teacher's 96.3 / 95.0 %. Run from a clone made with the same
# attention:
#   encircle imitate --out runs/imitation/moving_bisector_gatv2_v6 --robots 2-8 --target-speed 0.6 \
#       --actions fine --episodes 150 --rounds 3 --epochs 4 --label-temperature 0.3 \
#       --scripted-param slot_rule=bisector --model gacm_attention=gatv2
#   encircle train --config tune_configs/moving_teacher_bisector_gatv2.yaml \
#       --restore runs/imitation/moving_bisector_gatv2_v6 --start-stage 0
# Result (docs/RESULTS.md, "Table II in one run"): from stage 0, all 21 stages passed at 10 updates each (210
# updates, 863k env steps, 49 minutes); final test 90.6 % (paper 99.4). Without --start-stage the run begins
# at stage 14, as the first run with this file did (from stage 18: n = 6, 7, 8 at v_T = 0.6 passed at 10, 10, 30).
env:
  n_obstacles: 2
  frame: target
  noop_action: true    # action 4: no push
  fine_actions: true   # actions 5-8: +x, -x, +y, -y at a quarter of the force (0.05 m from rest)
model:
  gacm_attention: gatv2  # dynamic attention: a robot can weigh its own bearing-neighbours above the rest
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
