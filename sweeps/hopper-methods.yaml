# Stage 2 on Hopper at 1e6 steps with the paper's backbone (the setting and budget of the power
# check, sweeps/power-check.yaml): ours (its stage-1 options chosen without
# labels: positions only, adaptive sigma) against gail, the oracle and id_feas. Held out: seeds
# 100-109 and the second draw of the demonstrations (built on first use), which no choice saw; the
# power check and the positive-control rule used seeds 0-4 on the first draw. Seed by seed, so that
# a stopped run holds whole seeds and `--resume` continues it. 40 trials; about 6 min a trial, two
# at a time on 2 cores, plus stage 1 for ours and id_feas.
experiment: hopper-methods
description: ours vs gail, oracle and id_feas on Hopper, held-out seeds 100-109 on the second draw, 1e6 GAIfO steps
base:
  setting: hopper
  demo_draw: 1
  gaifo: {steps: 1000000, backbone: paper}
  id_feas: {network: residual}  # the 6-layer network of results/hopper-methods*
grid:
  seed: [100, 101, 102, 103, 104, 105, 106, 107, 108, 109]
  method: [ours, gail, oracle, id_feas]
profiles:
  decay:
    description: the same 40 trials with GAIfO's step size decaying to zero over the second half (step_decay 0.5, as the power check's hopper-decay profile) and id_feas replaying each demonstration in pieces as long as its reference trajectories (Hopper's setting default)
    base: {gaifo: {backbone: paper, step_decay: 0.5}}
