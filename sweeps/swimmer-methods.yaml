# Stage 2 on Swimmer: ours-tuned against gail, id_feas and oracle (the paper's Table 3: GAIL
# 31.2 +- 22.3, ID-Feas 49.0 +- 38.5, ours 74.9 +- 19.7), 5 seeds, 1e6 GAIfO steps per trial.
# ours-tuned: stage-1 options chosen with the labels, pinned here to conditioning on s^d_{t+1}
# (with the paper's s^d_0 and 1e5 f-MDP steps the Swimmer ranking fails: BENCHMARKS.md), velocities
# counted in f_dis, sigma 5 and the single start s^d_0 (Swimmer's defaults are positions only, the
# adaptive sigma and 8 windows). 20 trials; about 2 hours on 2 cores.
experiment: swimmer-methods
description: ours-tuned vs gail, id_feas and oracle on Swimmer, 5 seeds, 1e6 GAIfO steps
base:
  setting: swimmer
  fmdp: {conditioning: next, velocities: count, windows: 1}
  weights: {sigma: 5}
  gaifo: {steps: 1000000}
grid:
  method: [ours-tuned, gail, id_feas, oracle]
  seed: [0, 1, 2, 3, 4]
profiles:
  ours:
    description: ours, the stage-1 options chosen without labels (on this setting the paper's), same seeds (5 trials)
    base:
      fmdp: {conditioning: initial}
    grid:
      method: [ours]
      seed: [0, 1, 2, 3, 4]
