# Stage 2 on HalfCheetah first (the imitator's front-leg gears x0.01; the paper's Table 2, 100 %
# column: GAIL 2443.6 against ours 2830.6): ours-tuned against gail, 5 seeds, 1e6 GAIfO steps per
# trial (what 2 cores afford), f-MDPs at 1e5 steps with this setting's label-chosen options (f_dis
# over positions only, the adaptive sigma). Results: BENCHMARKS.md.
# 10 trials; the oracle and id_feas profiles 5 more each on the same seeds. Profile `long`: ours and
# gail at 5e6 steps, seed by seed (each seed's pair runs together), for `harness report`'s budget
# section, which reads every budget up to 5e6 off the curves; about 4.6 h on 2 cores, resumable.
# Profile `sac-heldout`: the power check's passing cell (the `sac` backbone at 4e5 steps, where the
# oracle ends at 101% of the ceiling and above gail on seeds 0-4), ours against gail, the oracle
# and id_feas on the held-out seeds 100-109 and the second demonstration draw (`harness demos
# build halfcheetah-first --draw 1` first); 40 trials, about an hour each on one core.
experiment: halfcheetah-first-methods
description: ours-tuned (positions only, adaptive sigma) vs gail on HalfCheetah first, 5 seeds, 1e6 GAIfO steps
base:
  setting: halfcheetah-first
  gaifo: {steps: 1000000}
  id_feas: {network: residual}  # the 6-layer network of results/halfcheetah-first-methods-sac-heldout
grid:
  method: [ours-tuned, gail]
  seed: [0, 1, 2, 3, 4]
profiles:
  ours:
    description: ours, the stage-1 options the label-free rule chose (on this setting positions only with the adaptive sigma, the options ours-tuned has), same seeds (5 trials)
    grid:
      method: [ours]
      seed: [0, 1, 2, 3, 4]
  oracle:
    description: the oracle (only the two feasible demonstrators) on the same seeds (5 trials)
    grid:
      method: [oracle]
      seed: [0, 1, 2, 3, 4]
  id_feas:
    description: the inverse-dynamics baseline on the same seeds (5 trials)
    grid:
      method: [id_feas]
      seed: [0, 1, 2, 3, 4]
  long:
    description: ours-tuned vs gail at 5e6 GAIfO steps, evaluated every 50k steps, pairs seed by seed (10 trials)
    base:
      gaifo: {steps: 5000000, eval_every: 10}
    grid:
      seed: [0, 1, 2, 3, 4]
      method: [ours-tuned, gail]
  sac-heldout:
    description: ours (label-free options) vs gail, oracle and id_feas with the sac backbone at 4e5 steps, held-out seeds 100-109, demonstration draw 1 (40 trials)
    base:
      demo_draw: 1
      gaifo: {backbone: sac, steps: 400000}
    grid:
      seed: [100, 101, 102, 103, 104, 105, 106, 107, 108, 109]
      method: [ours, gail, oracle, id_feas]
