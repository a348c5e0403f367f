# Figure 2 of the paper in simulation: the robot arm (the 3-DoF Panda imitating the 3-DoF and the
# 7-DoF arm), expected return and success rate of ours, gail, id_feas and oracle over 5 seeds that
# no choice used. Stage 2 is the paper's for the arm, the goal VAE (algos/goal_vae.py, the
# authors' defaults: 200 iterations over 4000 pairs per demonstration); f-MDP budget the
# setting's (5000 steps per demonstrator).
experiment: figure2-panda
description: the robot arm, ours vs gail, id_feas and oracle with the goal VAE, 5 held-out seeds
base:
  setting: panda
  imitation: goal_vae
  id_feas: {network: residual}  # the 6-layer network of results/figure2-panda-two-core
grid:
  method: [ours, gail, id_feas, oracle]
  seed: [100, 101, 102, 103, 104]
profiles:
  two-core:
    description: the same at a tenth of the goal VAE's iterations (20), what 2 cores run in about half an hour
    base: {goal_vae: {iterations: 20, eval_every: 5}}
  gaifo:
    description: the same with weighted GAIfO as stage 2 (the setting's 2e5 steps)
    base: {imitation: gaifo}
  local:
    description: 2 cores, 3 seeds, 4 iterations of the goal VAE (a smoke run, not a result)
    base: {goal_vae: {iterations: 4, eval_every: 2, eval_episodes: 3}}
    grid:
      method: [ours, gail, id_feas, oracle]
      seed: [100, 101, 102]
