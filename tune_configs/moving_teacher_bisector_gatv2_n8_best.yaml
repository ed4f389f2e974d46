# moving_teacher_bisector_gatv2_n8_strong.yaml keeping the stage's best-evaluated module (curriculum.keep_best)
# on evaluations of 1,000 episodes instead of 100. At n = 8, v_T = 0.6 the 60-update runs from one module end
# 1-2 points apart (93.0-94.75 % over seeds 0-7), and one run's module at update 50 scored 92.2 % where its
# last scored 87.0: the module a run ends with is one draw of a plateau. With 1,000 episodes an evaluation's
# standard error is ~0.75 points, so the best of the 12 is less of a lucky draw than the best of 12 at 100
# episodes (~2.4). Judge the kept module on seeds no evaluation used (the rounds are seeded 5, 10, ..., 60).
# From the shipped strong module:
#   encircle train --config tune_configs/moving_teacher_bisector_gatv2_n8_best.yaml \
#       --restore rllib_encircle/pretrained/moving_teacher_bisector_gatv2_n8_strong/stage20_n8_m2_v0.6
# Result (docs/RESULTS.md, "Keeping the best-evaluated module"): update 50's module kept (evaluation 94.8 %);
# 95.0 % over 12,000 episodes of seeds 100-107 and 200-215 (the strong module 93.87, the run's last 93.99), 94.81
# over 12,000 more (seeds 300-323);
# shipped: rllib_encircle/pretrained/moving_teacher_bisector_gatv2_n8_best/stage20_n8_m2_v0.6. The same config
# again from that module kept its last (update 60, evaluation 94.7 %): 93.67 % on those seeds.
env:
  n_obstacles: 2
  frame: target
  noop_action: true    # action 4: no push
  fine_actions: true   # actions 5-8: +x, -x, +y, -y at a quarter of the force (0.05 m from rest)
model:
  gacm_attention: gatv2  # dynamic attention: a robot can weigh its own bearing-neighbours above the rest
ppo:
  lr: 0.0001           # fine-tuning a module that already acts: small steps
  teacher_coeff: 2.0   # four times moving_teacher_bisector_gatv2.yaml's 0.5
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
  start_stage: 20      # n = 8, v_T = 0.6 only
  keep_best: true      # also keep the best-evaluated module in stages/best/, and test it beside the last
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
  episodes: 1000       # standard error ~0.75 points at 94 %: evaluations that can tell modules apart
  explore: false       # the paper's rule: greedy actions in the curriculum's evaluation
  final_episodes: 500
stop:
  env_steps: 56900000  # the paper's budget (13,900 x 4,096)
  minutes: null
