# The sweep `harness demo` runs (embedded there as DEMO_SPEC; a test keeps the two equal).
# Budgets come from the pointmass setting's defaults (`harness settings --json` does not show
# them; see envs/settings.py): 30k f-MDP steps per demonstrator, 150k GAIfO steps per trial.
experiment: demo
description: ours vs gail on the point-mass world, 3 seeds, local 2-CPU Ray
base:
  setting: pointmass
grid:
  method: [ours, gail]
  seed: [0, 1, 2]
