# A one-minute smoke sweep: every method on the point-mass world with tiny budgets.
experiment: quick
description: smoke test of every method, tiny budgets
base:
  setting: pointmass
  fmdp: {steps: 4000}
  gaifo: {steps: 10000, eval_every: 2}
grid:
  method: [ours, gail, oracle]
  seed: [0]
