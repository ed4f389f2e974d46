# Paper Table I, our best route: clone the scripted controller into the paper's network (DAgger), PPO
# through the curriculum from that clone, three more DAgger rounds on the largest teams, PPO on n = 7, 8,
# then 25 minutes at n = 8 with the teacher term (cross-entropy toward the controller's action).
#   encircle train --config tune_configs/table1_best.yaml --out runs/table1_best
extends: table1_paper.yaml
title: Paper Table I, our best route (clone, PPO, teacher term)
paper: table1
ppo:
  lr: 0.0001           # fine-tuning a module that already acts: small steps
curriculum:
  consecutive: 2       # two evaluations in a row at >= 90 %: no lucky pass
  rehearsal: 0.4       # probability that a training episode takes an earlier stage's task
phases:
  - name: clone
    imitate: {team_sizes: [2, 3, 4, 5, 6, 7, 8], episodes: 300, rounds: 3, epochs: 3}
  - name: ppo
    train: {}
    until_stage: 4     # n = 2 ... 6 (at n = 7 PPO from the first clone stalls near 87 %)
  - name: dagger
    imitate: {team_sizes: [6, 7, 8], episodes: 300, rounds: 3, epochs: 3}
  - name: ppo_large
    train: {curriculum: {start_stage: 5}}
  - name: teacher
    train:
      ppo: {teacher_coeff: 0.5}
      curriculum: {start_stage: 6, threshold: 0.99}  # out of reach on purpose: train at n = 8 for 25 minutes
      stop: {minutes: 25}
