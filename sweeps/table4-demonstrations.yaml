# The paper's Table 4: our method's expected return on every MuJoCo setting, to set beside the
# demonstrations' own return (Swimmer 106, Walker2d 3098 / 3720, HalfCheetah 3229 / 3337, Hopper
# 3460; ours there 75, 3147 / 3424, 2832 / 3142, 3330). The demonstrations' returns of this
# project's experts: `harness experts list` and docs/GUIDE.md. Paper budgets; 6 settings x 5 seeds = 30.
experiment: table4-demonstrations
description: Table 4, ours on every MuJoCo setting
base:
  method: ours
  fmdp: {steps: 500000, batch_steps: 15000}
  gaifo: {steps: 70000000}
grid:
  setting: [swimmer, walker2d-first, walker2d-second, halfcheetah-first, halfcheetah-second, hopper]
  seed: [0, 1, 2, 3, 4]
profiles:
  local:
    description: Table 4 in miniature on 2 cores (Swimmer and Hopper, 1 seed)
    base:
      fmdp: {steps: 20000, batch_steps: 2000}
      gaifo: {steps: 50000}
    grid:
      setting: [swimmer, hopper]
      seed: [0]
