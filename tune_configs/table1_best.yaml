# Paper Table I, our best route: a clone of the keep-clear controller (scripted_clear: rings that straddle an
# obstacle on the circle, paths kept clear of obstacles, every planned step into an obstacle priced, its team
# expected under the dynamics) on n = 2 ... 8 into a module that sees obstacle positions relative to each robot in
# decimetres (wider encoders, nine actions, GATv2) and folds the 4 nearest robots it hears, relative to it, into an
# LSTM of its own (model.nearby_hidden), its avoidance steps weighted 5x; PPO with the same controller as a soft
# teacher through the curriculum, then 60 updates at n = 8 keeping the module with the best collision-free
# evaluation (300 episodes each).
#   encircle train --config tune_configs/table1_best.yaml --out runs/table1_best
extends: [table1_paper.yaml, parts/teacher_route.yaml, parts/relative_obstacles.yaml]
title: Paper Table I, our best route (obstacle-relative keep-clear clone, nearby-robot LSTM, teacher term, GATv2)
model:
  nearby_hidden: 32    # an LSTM over the 4 nearest robots each robot hears, relative to it in decimetres
  nearby_slots: 4
ppo:
  teacher_params: &keep_clear {slot_rule: even, straddle: true, clear_obstacle_weight: 50.0, clear_slot_slack: 0.0,
                               obstacle_contact_weight: 100.0, team_physics: true}
curriculum:
  max_updates: 30      # an unpassed stage ends after 30 updates and the run goes on (not a pass)
phases:
  - name: clone
    imitate:
      team_sizes: [2, 3, 4, 5, 6, 7, 8]
      episodes: 150
      rounds: 3
      epochs: 4
      label_temperature: 0.3
      obstacle_weight: 5.0   # the controller's avoidance steps weigh 5x in the fit
      teacher_params: *keep_clear
  - name: curriculum
    train: {}
  - name: n8_best
    train:
      curriculum: {start_stage: 6, consecutive: 1000, max_updates: 60, keep_best: true, metric: collision_free_success}
      evaluation: {episodes: 300}
    keep: best
