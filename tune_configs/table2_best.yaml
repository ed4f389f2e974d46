# Paper Table II, our best route: a clone of the count-free (bisector) controller that prices every planned step
# into an obstacle, expects its team under the dynamics (obstacle_contact_weight 100, team_physics) and plans its
# paths 1 cm wide of robots and obstacles (passing_margin) at v_T = 0.6 on n = 2 ... 8, into the module that sees
# obstacles relative to each robot and folds the 4 nearest robots it hears, relative to it, into an LSTM of its own
# (model.nearby_hidden), with the controller's avoidance steps weighted 5x; PPO with the same controller as a soft
# teacher over n = 2 ... 8 at v_T = 0.6 (the slower targets are tested, not trained), then 60 updates at n = 8
# keeping the module with the best collision-free evaluation (300 episodes each).
#   encircle train --config tune_configs/table2_best.yaml --out runs/table2_best
extends: [table2_paper.yaml, parts/teacher_route.yaml, parts/relative_obstacles.yaml]
title: Paper Table II, our best route (contact-pricing bisector clone, nearby-robot LSTM, teacher term, GATv2)
model:
  nearby_hidden: 32    # an LSTM over the 4 nearest robots each robot hears, relative to it in decimetres
  nearby_slots: 4
ppo:
  teacher_params: &no_touch {slot_rule: bisector, obstacle_contact_weight: 100.0, team_physics: true,
                             passing_margin: 0.01}   # its paths pass robots and obstacles 1 cm wide
curriculum:
  stages: {target_speed: [0.6], n_robots: [2, 3, 4, 5, 6, 7, 8]}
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
      obstacle_weight: 5.0   # the controller's avoidance steps weigh 5x in the fit
      teacher_params: *no_touch
  - name: curriculum
    train: {}
  - name: n8_best
    train:
      curriculum: {start_stage: 6, consecutive: 1000, max_updates: 60, keep_best: true, metric: collision_free_success}
      evaluation: {episodes: 300}
    keep: best
