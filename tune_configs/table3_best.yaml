# Paper Table III, our best route: a clone of the count-free (bisector) controller that prices every planned step
# into an obstacle, expects its team under the dynamics (obstacle_contact_weight 100, team_physics) and plans its
# paths 1 cm wide of robots and obstacles (passing_margin) on n = 2 ... 5 at v_T = 0.4, into a module that sees
# obstacle positions relative to each robot in decimetres (wider encoders) and folds the 4 nearest robots it hears,
# relative to it, into an LSTM of its own (model.nearby_hidden), with the controller's avoidance steps weighted 5x,
# then PPO with it as a soft teacher; tested without fine-tuning on n = 3 ... 7, m = 2, 3, 4 (encircle results grid
# --checkpoint MODULE --paper table3). The protocol is the paper's: the clone, PPO and the teacher see n = 2 ... 5
# only. 22 minutes on 2 cores.
#   encircle train --config tune_configs/table3_best.yaml --out runs/table3_best
extends: [table3_paper.yaml, parts/teacher_route.yaml, parts/relative_obstacles.yaml]
title: Paper Table III, our best route (obstacle-relative contact-pricing bisector clone, teacher term, GATv2)
model:
  nearby_hidden: 32    # an LSTM over the 4 nearest robots each robot hears, relative to it in decimetres
  nearby_slots: 4
ppo:
  teacher_params: &no_touch {slot_rule: bisector, obstacle_contact_weight: 100.0, team_physics: true,
                             passing_margin: 0.01}   # its paths pass robots and obstacles 1 cm wide
curriculum:
  max_updates: 40      # an unpassed stage ends after 40 updates and the run goes on (not a pass)
phases:
  - name: clone
    imitate:
      team_sizes: [2, 3, 4, 5]
      episodes: 300
      rounds: 3
      epochs: 4
      label_temperature: 0.3
      obstacle_weight: 5.0   # the controller's avoidance steps weigh 5x in the fit
      teacher_params: *no_touch
  - name: train
    train: {}
