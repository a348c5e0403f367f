# The paper's Table 3: methods on Swimmer (GAIL 31.2 +- 22.3, SAIL 0.56 +- 4.27, DCC 5.32 +- 3.43,
# ID-Feas 49.0 +- 38.5, ours 74.9 +- 19.7). Oracle (the setting's labels) and RAL added. Paper
# budgets (SAIL: its code's 1e6 environment steps; DCC: its code's 30 epochs); 7 methods x 5 seeds
# = 35 trials.
# swimmer-methods.yaml is the 1e6-step version.
experiment: table3-swimmer
description: Table 3, ours vs gail, sail, dcc, id_feas, ral and oracle on Swimmer
base:
  setting: swimmer
  fmdp: {steps: 500000, batch_steps: 15000, gamma_f: 0.99}
  gaifo: {steps: 70000000}
grid:
  method: [ours, gail, sail, dcc, id_feas, ral, oracle]
  seed: [0, 1, 2, 3, 4]
profiles:
  local:
    description: Table 3 in miniature on 2 cores (ours, gail, sail, dcc, id_feas; 2 seeds)
    base:
      fmdp: {steps: 20000, batch_steps: 2000}
      gaifo: {steps: 50000}
      sail: {steps: 50000, warmup_steps: 5000, pretrain_epochs: 2, prior_epochs: 5}
      dcc: {random_episodes: 10, steps_per_epoch: 1000, pretrain_epochs: 5, epochs: 5}
      id_feas: {explore_steps: 5000, epochs: 5}
    grid:
      method: [ours, gail, sail, dcc, id_feas]
      seed: [0, 1]
  dcc:
    description: DCC alone at its code's budget (100 random episodes, 30 + 30 epochs of 3000 batches), 5 seeds
    grid:
      method: [dcc]
      seed: [0, 1, 2, 3, 4]
  dcc-seed4:
    description: seed 4 of the dcc profile (the same trial), for when seeds 0-3 have run; report the two results folders together
    grid:
      method: [dcc]
      seed: [4]
  dcc-rebuilt:
    description: the dcc profile's trials on the current demonstrations, the build that power-check-swimmer-paper-rebuilt's gail and oracle ran on (the dcc profile ran on an earlier one); report the two results folders together
    grid:
      method: [dcc]
      seed: [0, 1, 2, 3, 4]
