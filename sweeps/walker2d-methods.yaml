# Stage 2 on Walker2d first (the paper's largest gap: Table 2, 100 % column, GAIL 261.1 against
# ours 3144.3): ours-tuned against gail, 5 seeds, 1e6 GAIfO steps per trial (the budget 2 cores
# afford), 1e5 f-MDP steps with the setting's label-chosen options (t/T conditioning, D / E and the
# adaptive sigma). Profiles: ours (the label-free options), the oracle and id_feas on the same
# seeds. Results: BENCHMARKS.md. 10 trials, about 45 min on 2 cores; each profile 5 more.
experiment: walker2d-methods
description: ours-tuned vs gail on Walker2d first, 5 seeds, 1e6 GAIfO steps
base:
  setting: walker2d-first
  gaifo: {steps: 1000000}
grid:
  method: [ours-tuned, gail]
  seed: [0, 1, 2, 3, 4]
profiles:
  ours:
    description: ours, the stage-1 options chosen without labels (here the same as ours-tuned's), same seeds (5 trials)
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
