# A gamma_f x sigma grid (the paper fixes gamma_f 0.9 and sigma 5): how the f-MDP discount and the
# weight temperature move the return, on Hopper (where the ranking holds at 1e5 f-MDP steps).
# sigma only acts after stage 1, so the f-MDP cache trains 3 gamma_f x 4 demonstrators x 3 seeds
# f-MDPs for the 36 trials. Profile `optuna` searches the same two knobs continuously instead.
experiment: gamma-sigma
description: gamma_f x sigma grid on Hopper, ours
base:
  setting: hopper
  method: ours
  gaifo: {steps: 1000000}
grid:
  fmdp.gamma_f: [0.9, 0.95, 0.99]
  # Hopper's D is over positions (its default), 0.1-0.3 at gamma_f 0.9: sigma 5 (the paper's, set
  # for full-state D) leaves the weights nearly uniform, so the grid reaches down to the adaptive
  # rule's scale (about 0.02 there)
  weights.sigma: [0.02, 0.1, 5.0, adaptive]
  seed: [0, 1, 2]
scheduler: {type: asha, grace_steps: 250000, reduction_factor: 2}
profiles:
  local:
    description: 2 x 2 on the point-mass world, 1 seed, on 2 cores
    base:
      setting: pointmass
      gaifo: {steps: 60000}
    grid:
      fmdp.gamma_f: [0.9, 0.99]
      weights.sigma: [1.0, 5.0]
      seed: [0]
    scheduler: {type: asha, grace_steps: 15000, reduction_factor: 2}
  optuna:
    description: Optuna (TPE) over gamma_f in [0.8, 0.995] and sigma in [0.01, 50] (log), 16 trials
    search:
      space:
        fmdp.gamma_f: {type: uniform, low: 0.8, high: 0.995}
        weights.sigma: {type: loguniform, low: 0.01, high: 50.0}
      num_samples: 16
      max_concurrent: 2
