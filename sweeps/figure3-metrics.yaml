# The paper's Figure 3 (appendix D.5): the f-MDP distance on Swimmer, L2 (the default) against L1
# and cosine; the paper finds L1 close to L2 and cosine worse. Learning curves: `harness report
# figure3-metrics`. Paper budgets; 3 metrics x 5 seeds = 15 trials.
experiment: figure3-metrics
description: Figure 3, f-MDP distance l2 / l1 / cosine on Swimmer
base:
  setting: swimmer
  method: ours
  fmdp: {steps: 500000, batch_steps: 15000, gamma_f: 0.99}
  gaifo: {steps: 70000000}
grid:
  fmdp.metric: [l2, l1, cosine]
  seed: [0, 1, 2, 3, 4]
profiles:
  local:
    description: Figure 3 in miniature on 2 cores (3 metrics, 1 seed)
    base:
      fmdp: {steps: 20000, batch_steps: 2000}
      gaifo: {steps: 50000}
    grid:
      fmdp.metric: [l2, l1, cosine]
      seed: [0]
