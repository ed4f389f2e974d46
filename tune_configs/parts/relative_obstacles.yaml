# Shared by the best routes of Tables I and III (tune_configs/table1_best.yaml, table3_best.yaml): a module that
# feeds its obstacle LSTM obstacle positions relative to each robot in decimetres, with wider encoders, and a
# teacher term whose avoidance rows weigh 5x (docs/results.md, "Learned policies are obstacle-blind").
model:
  obstacles_relative: true      # the obstacle LSTM sees p_k - p_j; the observation stays the paper's
  obstacle_position_scale: 10.0 # ... in decimetres
  process_hidden: 128           # wider than the paper's 32, 10 and 20
  obstacle_hidden: 32
  target_hidden: 64
ppo:
  teacher_obstacle_weight: 5.0  # the teacher term's avoidance rows weigh 5x
