# Paper Table II, improved: short pushes (env.fine_actions) from the first stage. With four quarter-force
# pushes beside its actions the scripted controller, defaults unchanged, scores 97.3 / 94.0 / 96.3 / 92.0 %
# at v_T = 0.6 for n = 5 ... 8 and 95.3 % at v_T = 0.4, n = 8, the cells where its four-action self stays
# under 90 % (docs/RESULTS.md, "Short pushes"). So the student gets a teacher over 90 % on every stage: the
# teacher term toward the controller's plan costs (soft, T = 0.3: nine actions hold many near-ties between a
# full push and short ones, and soft labels kept a 9-action clone's success where hard labels halved it).
# The controller plans over every 3-step sequence of actions (729 with nine, 64 with four), so it labels only
# 4096 random robot steps per update (ppo.teacher_rows). Otherwise moving_teacher_budget.yaml: 20 updates at
# most per stage, so the run reaches the final test.
# Run from stage 0 with --restore of a module cloned with the same actions and labels:
#   encircle imitate --out runs/imitation/moving_fine_n2-8 --robots 2-8 --target-speed 0.2,0.4,0.6 \
#       --actions fine --episodes 150 --rounds 2 --epochs 4 --label-temperature 0.3
#   encircle train --config tune_configs/moving_teacher_fine.yaml --restore runs/imitation/moving_fine_n2-8
# The shipped stages 14-17 come from a second run, from stage 13 (docs/RESULTS.md, "The second run"):
#   encircle imitate --out runs/imitation/moving_fine_v46 --robots 2-8 --target-speed 0.4,0.6 --actions fine \
#       --episodes 150 --rounds 2 --epochs 4 --label-temperature 0.3
#   encircle imitate --init runs/imitation/moving_fine_v46 --out runs/imitation/moving_fine_v46_d68 \
#       --robots 6-8 --target-speed 0.4,0.6 --actions fine --episodes 150 --rounds 2 --epochs 4 --label-temperature 0.3
#   encircle train --config tune_configs/moving_teacher_fine.yaml --restore runs/imitation/moving_fine_v46_d68 \
#       --start-stage 13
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
  max_updates: 20      # an unpassed stage ends after 20 updates and the run goes on (not a pass)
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
