# The sweep `harness demo` runs (embedded there as DEMO_SPEC; a test keeps the two equal).
# Budgets come from the pointmass setting's budget (algos/presets.py): 30k f-MDP steps per
# demonstrator, 150k GAIfO steps per trial. Seeds 100-102 are held out: no choice of the world's
# design, its budgets or its backbone saw them (sweeps/pointmass-power.yaml).
experiment: demo
description: ours vs gail on the point-mass world, 3 held-out seeds, local 2-CPU Ray
base:
  setting: pointmass
grid:
  method: [ours, gail]
  seed: [100, 101, 102]
