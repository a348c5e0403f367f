# The rows of the power check's table (benchmarks/power_check.py): a backbone at a budget and the
# results folders of `harness sweep --results` holding its oracle and gail trials on the choosing
# seeds (label: its column in --plot's figure), and `trials`: the config values every oracle and
# gail trial of the row must have (checked; a field a results file does not record is not).
seeds: [0, 1, 2, 3, 4]
rows:
  - backbone: "`paper` (TRPO GAIfO, constant step), 1e6 steps"
    label: paper, 1e6
    trials: {gaifo.generator: trpo, gaifo.steps: 1000000, gaifo.step_decay: 0}
    folders: [results/power-check-hopper, results/power-check-swimmer-paper-rebuilt]
    no_results_file:
      walker2d-first: 22%, p = 0.036 at 1e6, in BENCHMARKS.md "Stage 2 on Walker2d first"
      halfcheetah-first: -3%, p = 0.46 at 1e6, in BENCHMARKS.md "Stage 2 on HalfCheetah first"
  - backbone: "`paper-decay` (KL bound decaying over the second half), 1e6 steps"
    label: paper-decay, 1e6
    trials: {gaifo.generator: trpo, gaifo.steps: 1000000, gaifo.step_decay: 0.5, gaifo.step_decay_of: bound}
    folders: [results/power-check-hopper-decay, results/power-check-swimmer-decay, results/power-check-walker2d-first-decay]
  - backbone: "`paper` with the step's length decaying (`step_decay_of: length`), 1e6 steps"
    label: paper, length decay, 1e6
    trials: {gaifo.generator: trpo, gaifo.steps: 1000000, gaifo.step_decay: 0.5, gaifo.step_decay_of: length}
    folders: [results/power-check-swimmer-decay-length-rebuilt]
  - backbone: "`ppo`, 1e6 steps"
    label: ppo, 1e6
    trials: {gaifo.generator: ppo, gaifo.steps: 1000000}
    folders: [results/power-check-hopper-ppo]
  - backbone: "`sac`, 4e5 steps"
    label: sac, 4e5
    trials: {gaifo.generator: sac, gaifo.steps: 400000}
    folders:
      - results/power-check-hopper-sac-seed0
      - results/power-check-hopper-sac-seed1
      - results/power-check-hopper-sac-seed2
      - results/power-check-hopper-sac-seed3
      - results/power-check-hopper-sac-seed4
      - results/power-check-sac-probe-4e5
      - results/power-check-halfcheetah-first-sac-oracle12
      - results/power-check-halfcheetah-first-sac-oracle34
      - results/power-check-halfcheetah-first-sac-gail01
      - results/power-check-halfcheetah-first-sac-gail23
      - results/power-check-halfcheetah-first-sac-gail4
      - results/power-check-swimmer-sac-serial
      - results/power-check-swimmer-sac-serial-3
      - results/power-check-swimmer-sac-serial-4
  - backbone: "`sac`, 1e6 steps"
    label: sac, 1e6
    trials: {gaifo.generator: sac, gaifo.steps: 1000000}
    folders: [results/power-check-walker2d-first-sac-1e6-gail0, results/power-check-walker2d-first-sac-1e6]
