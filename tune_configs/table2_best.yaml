# Paper Table II, our best route: a clone of the count-free (bisector) controller at v_T = 0.6, PPO with it
# as a soft teacher through all 21 stages, then 240 updates at n = 8, v_T = 0.6 in four phases of 60, the
# last keeping its best-evaluated module (1,000-episode evaluations).
#   encircle train --config tune_configs/table2_best.yaml --out runs/table2_best
extends: [table2_paper.yaml, parts/teacher_route.yaml]
title: Paper Table II, our best route (bisector clone, teacher term, GATv2)
curriculum:
  max_updates: 30      # an unpassed stage ends after 30 updates and the run goes on (not a pass)
phases:
  - name: clone
    imitate:
      team_sizes: [2, 3, 4, 5, 6, 7, 8]
      target_speeds: [0.6]
      episodes: 150
      rounds: 3
      epochs: 4
      label_temperature: 0.3
      teacher_params: {slot_rule: bisector}
  - name: curriculum
    train: {}
  - name: n8_touch
    train: &n8
      ppo: {teacher_params: {slot_rule: bisector, obstacle_weight: 0.2}}  # a teacher that touches obstacles more
      curriculum: {start_stage: 20, consecutive: 1000, max_updates: 60}  # no pass: 60 updates, then the test
  - name: n8_touch_again
    train: *n8
  - name: n8_strong
    train:
      <<: *n8
      ppo: {teacher_coeff: 2.0, teacher_params: {slot_rule: bisector, obstacle_weight: 0.2}}
  - name: n8_best
    train:
      <<: *n8
      ppo: {teacher_coeff: 2.0, teacher_params: {slot_rule: bisector, obstacle_weight: 0.2}}
      curriculum: {start_stage: 20, consecutive: 1000, max_updates: 60, keep_best: true}
      evaluation: {episodes: 1000}  # the best of 12 evaluations is less of a lucky draw
    keep: best
