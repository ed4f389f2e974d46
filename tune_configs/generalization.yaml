# Paper Table III: train n = 2 ... 5 robots, m = 2 obstacles, target escaping at v_T = 0.4; the n = 5
# policy is then tested without fine-tuning on n = 3 ... 7 and m = 2, 3, 4:
#   encircle train --config tune_configs/generalization.yaml
#   encircle eval --checkpoint RUN_DIR/trial_*/checkpoint_* --robots 7 --obstacles 4 --target-speed 0.4
env:
  n_obstacles: 2
  target_speed: 0.4
  frame: target
curriculum:
  threshold: 0.9
  stages:
    - {n_robots: 2}
    - {n_robots: 3}
    - {n_robots: 4}
    - {n_robots: 5}
evaluation:
  interval: 5
  episodes: 100
  final_episodes: 500
stop:
  env_steps: 20000000
  minutes: null
