# The paper's Figure 1 (a-b): the second settings of Walker2d and HalfCheetah (highest p-value of
# ours against a baseline: 0.297 and 0.0037, both against ID-Feas). Learning curves: `harness
# report figure1-second-settings`. Paper budgets; 2 settings x 4 methods x 5 seeds = 40 trials.
experiment: figure1-second-settings
description: Figure 1 (a-b), the second settings, ours vs gail, id_feas and ral
base:
  fmdp: {steps: 500000, batch_steps: 15000}
  gaifo: {steps: 70000000}
grid:
  setting: [walker2d-second, halfcheetah-second]
  method: [ours, gail, id_feas, ral]
  seed: [0, 1, 2, 3, 4]
profiles:
  local:
    description: Figure 1 in miniature on 2 cores (Walker2d second, ours vs gail, 1 seed)
    base:
      fmdp: {steps: 20000, batch_steps: 2000}
      gaifo: {steps: 50000}
    grid:
      setting: [walker2d-second]
      method: [ours, gail]
      seed: [0]
