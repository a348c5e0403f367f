# Figure 2 of the paper in simulation: the robot arm (the 3-DoF Panda imitating the 3-DoF and the
# 7-DoF arm), expected return of ours, gail, id_feas and oracle over 5 seeds that no choice used.
# Stage 2 is the weighted GAIfO (the paper's beta-VAE for the arm is not built). Budgets: the
# setting's (algos/presets.py: 5000 f-MDP steps per demonstrator, 2e5 GAIfO steps).
experiment: figure2-panda
description: the robot arm, ours vs gail, id_feas and oracle, 5 held-out seeds
base:
  setting: panda
grid:
  method: [ours, gail, id_feas, oracle]
  seed: [100, 101, 102, 103, 104]
profiles:
  local:
    description: 2 cores, a tenth of the stage-2 budget and 3 seeds (a smoke run, not a result)
    base: {gaifo: {steps: 20000}}
    grid:
      method: [ours, gail, id_feas, oracle]
      seed: [100, 101, 102]
