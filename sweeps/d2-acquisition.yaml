# The paper's appendix D.2 / Figure 1(c): start with one demonstration per demonstrator on
# Swimmer and acquire more under a budget, in proportion to the feasibility estimated from what is
# at hand (ours, id_feas) or evenly (ours-uniform, id_feas-uniform, gail). gail has no estimate,
# so its `feasibility` and `uniform` trials are the same acquisition (kept: a grid is a product).
# Paper budgets; 3 methods x 2 modes x 4 budgets x 5 seeds = 120 trials.
experiment: d2-acquisition
description: D.2, acquiring demonstrations by feasibility vs uniformly, Swimmer
base:
  setting: swimmer
  fmdp: {steps: 500000, batch_steps: 15000, gamma_f: 0.99}
  gaifo: {steps: 70000000}
  acquisition: {initial: 1}
grid:
  method: [ours, id_feas, gail]
  acquisition.mode: [feasibility, uniform]
  acquisition.budget: [10, 20, 50, 100]
  seed: [0, 1, 2, 3, 4]
profiles:
  local:
    description: D.2 in miniature on the point-mass world (ours, both modes, budget 8), 2 cores
    base:
      setting: pointmass
      fmdp: {steps: 30000, gamma_f: 0.9}
      gaifo: {steps: 60000}
      acquisition: {initial: 2}
    grid:
      method: [ours]
      acquisition.mode: [feasibility, uniform]
      acquisition.budget: [8]
      seed: [0]
