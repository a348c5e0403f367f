# Stage 2's power on MuJoCo: can the setting tell the oracle weighting (only the demonstrators it
# labels feasible) from uniform weights (gail) at 1e6 environment steps per trial? Seeds 0-4 (the
# choosing set: the backbone that passes here becomes the default). Pass: the imitator ends at 70%
# or more of its ceiling (the analysis table gives it) on at least 3 of the 4 settings and the
# oracle above gail with Welch p < 0.05 on at least 2. One profile per backbone; the base is the
# paper's. 40 trials each; on 2 cores the paper's TRPO takes about 10 min a trial, SAC about 2.5 h.
experiment: power-check
description: oracle vs gail at 1e6 steps on Swimmer, Walker2d first, HalfCheetah first and Hopper, 5 seeds
base:
  setting: hopper
  gaifo: {steps: 1000000, backbone: paper}
grid:
  setting: [swimmer, walker2d-first, halfcheetah-first, hopper]
  method: [oracle, gail]
  seed: [0, 1, 2, 3, 4]
profiles:
  ppo:
    description: the same with the ppo backbone
    base: {gaifo: {backbone: ppo}}
  sac:
    description: the same with the sac backbone
    base: {gaifo: {backbone: sac}}
  sac-probe-4e5:
    description: sac-probe at 4e5 steps, what 2 cores hold in about an hour (sac runs about 110 steps/s a trial in a sweep, about 30% of it in the evaluation episodes, so 1e6 steps take about 2.5 h); an oracle at 70% of the ceiling here meets the bar within the budget, one below it leaves the 1e6 question open
    base: {gaifo: {backbone: sac, steps: 400000}}
    grid:
      setting: [walker2d-first, halfcheetah-first]
      seed: [0]
      method: [oracle]
  halfcheetah-first-sac:
    description: HalfCheetah first alone with the sac backbone at 4e5 steps, where the sac probe's oracle reached 99% of the ceiling; whether the oracle beats gail there (10 trials, about 6.5 h on 2 cores; the oracle of seed 0 is the sac-probe-4e5 trial, report the results folders together)
    base: {gaifo: {backbone: sac, steps: 400000}}
    grid:
      setting: [halfcheetah-first]
      seed: [0, 1, 2, 3, 4]
      method: [oracle, gail]
  halfcheetah-first-sac-gail01:
    description: gail of seeds 0 and 1 of halfcheetah-first-sac (the same trials), what 2 cores hold in about 1.5 h; with the sac-probe-4e5 folder it completes the pair of seed 0
    base: {gaifo: {backbone: sac, steps: 400000}}
    grid:
      setting: [halfcheetah-first]
      seed: [0, 1]
      method: [gail]
  halfcheetah-first-sac-oracle12:
    description: the oracle of seeds 1 and 2 of halfcheetah-first-sac (the same trials), about 1.5 h on 2 cores; report it with the sac-probe-4e5 and halfcheetah-first-sac-gail01 folders
    base: {gaifo: {backbone: sac, steps: 400000}}
    grid:
      setting: [halfcheetah-first]
      seed: [1, 2]
      method: [oracle]
  halfcheetah-first-sac-gail23:
    description: gail of seeds 2 and 3 of halfcheetah-first-sac (the same trials), about 1.5 h on 2 cores; report it with the sac-probe-4e5, halfcheetah-first-sac-gail01 and halfcheetah-first-sac-oracle12 folders
    base: {gaifo: {backbone: sac, steps: 400000}}
    grid:
      setting: [halfcheetah-first]
      seed: [2, 3]
      method: [gail]
  halfcheetah-first-sac-oracle34:
    description: the oracle of seeds 3 and 4 of halfcheetah-first-sac (the same trials), about 1.5 h on 2 cores; with the gail of seed 4 (halfcheetah-first-sac-gail4) it completes the 10
    base: {gaifo: {backbone: sac, steps: 400000}}
    grid:
      setting: [halfcheetah-first]
      seed: [3, 4]
      method: [oracle]
  halfcheetah-first-sac-gail4:
    description: gail of seed 4 of halfcheetah-first-sac (the same trial), about 1 h on one core
    base: {gaifo: {backbone: sac, steps: 400000}}
    grid:
      setting: [halfcheetah-first]
      seed: [4]
      method: [gail]
  halfcheetah-first-sac-gail-lead:
    description: gail of seeds 5-9 on HalfCheetah first with the sac backbone at 4e5 steps (outside the choosing seeds 0-4), the fresh trials on which benchmarks/collapse_lead.py tests its rule; about 2.5 h on 2 cores
    base: {gaifo: {backbone: sac, steps: 400000}}
    grid:
      setting: [halfcheetah-first]
      seed: [5, 6, 7, 8, 9]
      method: [gail]
  halfcheetah-first-sac-gail-lead-serial:
    description: the trials of halfcheetah-first-sac-gail-lead one at a time (a trial reserves the 2 local CPUs), so that one core stays free for other work; about 1 h a trial, 5 h in all, resumable, and --results commits each trial as it finishes
    base: {gaifo: {backbone: sac, steps: 400000}}
    resources: {trial_cpus: 1.5, actor_cpus: 0.125, max_actors: 4}
    grid:
      setting: [halfcheetah-first]
      seed: [5, 6, 7, 8, 9]
      method: [gail]
  halfcheetah-first-sac-gail-lead-9:
    description: gail of seed 9, the trial of halfcheetah-first-sac-gail-lead-serial that its folder lacks, for a machine without that sweep's Tune state; about 1 h
    base: {gaifo: {backbone: sac, steps: 400000}}
    resources: {trial_cpus: 1.5, actor_cpus: 0.125, max_actors: 4}
    grid:
      setting: [halfcheetah-first]
      seed: [9]
      method: [gail]
  halfcheetah-first-sac-infeasible01:
    description: beside halfcheetah-first-sac, where gail ends level with the oracle in seed 0 and collapses late in seed 1; the diagnostic method infeasible (only the back-weak demonstrators) on the same backbone, budget and seeds 0 and 1, to measure whether those demonstrators alone also take the imitator to the ceiling (2 trials, about 1.5 h on 2 cores)
    base: {gaifo: {backbone: sac, steps: 400000}}
    grid:
      setting: [halfcheetah-first]
      seed: [0, 1]
      method: [infeasible]
  hopper:
    description: Hopper alone with the paper's backbone (10 trials, about 45 min on 2 cores)
    grid:
      setting: [hopper]
      method: [oracle, gail]
      seed: [0, 1, 2, 3, 4]
  swimmer:
    description: Swimmer alone with the paper's backbone (10 trials, about 50 min on 2 cores; seed by seed, so that a stopped run holds pairs)
    grid:
      setting: [swimmer]
      seed: [0, 1, 2, 3, 4]
      method: [oracle, gail]
  swimmer-paper-rebuilt:
    description: the swimmer profile's trials on the demonstrations rebuilt after the rot3_12 expert was retrained (the swimmer profile ran on an earlier build; each results file names its digests); seed by seed (10 trials, about 50 min on 2 cores)
    grid:
      setting: [swimmer]
      seed: [0, 1, 2, 3, 4]
      method: [oracle, gail]
  walker2d-first-paper:
    description: Walker2d first alone with the paper's backbone, so that the check's paper cell of this setting has a results file (the figure in BENCHMARKS.md's Stage 2 section ran before results files were kept); seed by seed (10 trials, about 45 min on 2 cores)
    grid:
      setting: [walker2d-first]
      seed: [0, 1, 2, 3, 4]
      method: [oracle, gail]
  halfcheetah-first-paper:
    description: HalfCheetah first alone with the paper's backbone, as walker2d-first-paper (10 trials, about 55 min on 2 cores)
    grid:
      setting: [halfcheetah-first]
      seed: [0, 1, 2, 3, 4]
      method: [oracle, gail]
  hopper-ppo:
    description: Hopper alone with the ppo backbone (10 trials, about an hour on 2 cores)
    base: {gaifo: {backbone: ppo}}
    grid:
      setting: [hopper]
      method: [oracle, gail]
      seed: [0, 1, 2, 3, 4]
  hopper-sac:
    description: Hopper alone with the sac backbone at 4e5 steps, the budget of halfcheetah-first-sac, so that one sac budget is measured on every setting (10 trials, about 5 h on 2 cores)
    base: {gaifo: {backbone: sac, steps: 400000}}
    grid:
      setting: [hopper]
      method: [oracle, gail]
      seed: [0, 1, 2, 3, 4]
  hopper-sac-seed0:
    description: seed 0 of hopper-sac (the same trials, oracle and gail), about 1 h on 2 cores
    base: {gaifo: {backbone: sac, steps: 400000}}
    grid:
      setting: [hopper]
      method: [oracle, gail]
      seed: [0]
  hopper-sac-seed1:
    description: seed 1 of hopper-sac (the same trials, oracle and gail), about 1 h on 2 cores; report it with the hopper-sac-seed0 folder
    base: {gaifo: {backbone: sac, steps: 400000}}
    grid:
      setting: [hopper]
      method: [oracle, gail]
      seed: [1]
  hopper-sac-seed2:
    description: seed 2 of hopper-sac (the same trials, oracle and gail), about 1 h on 2 cores; report it with the other hopper-sac-seed folders
    base: {gaifo: {backbone: sac, steps: 400000}}
    grid:
      setting: [hopper]
      method: [oracle, gail]
      seed: [2]
  hopper-sac-seed3:
    description: seed 3 of hopper-sac (the same trials, oracle and gail), about 1 h on 2 cores; report it with the other hopper-sac-seed folders
    base: {gaifo: {backbone: sac, steps: 400000}}
    grid:
      setting: [hopper]
      method: [oracle, gail]
      seed: [3]
  hopper-sac-seed4:
    description: seed 4 of hopper-sac (the same trials, oracle and gail), about 1 h on 2 cores; report it with the other hopper-sac-seed folders
    base: {gaifo: {backbone: sac, steps: 400000}}
    grid:
      setting: [hopper]
      method: [oracle, gail]
      seed: [4]
  hopper-sac-1e6:
    description: hopper-sac raised to 1e6 steps, the check's budget (at 4e5 the oracle's seeds 0-3 end at 58% of the ceiling, under the 70% bar whatever seed 4 gives); each trial goes on from its 4e5 trial of the hopper-sac-seedK sweeps (extends), so 6e5 steps a trial, about 1.4 h a seed on 2 cores, 7 h in all; seed by seed, resumable, and --results commits the pairs as they finish
    base: {gaifo: {backbone: sac, steps: 1000000}}
    extends: [power-check-hopper-sac-seed0, power-check-hopper-sac-seed1, power-check-hopper-sac-seed2, power-check-hopper-sac-seed3, power-check-hopper-sac-seed4]
    grid:
      setting: [hopper]
      seed: [0, 1, 2, 3, 4]
      method: [oracle, gail]
  sac-probe-1e6:
    description: sac-probe-4e5 raised to 1e6 steps (extends), the oracle alone, seed 0; whether Walker2d first's oracle (27% of the ceiling at 4e5) nears the 70% bar within the check's budget, and whether HalfCheetah first's (99%) stays there (2 trials of 6e5 steps, about 1.5 h on 2 cores)
    base: {gaifo: {backbone: sac, steps: 1000000}}
    extends: [power-check-sac-probe-4e5]
    grid:
      setting: [walker2d-first, halfcheetah-first]
      seed: [0]
      method: [oracle]
  walker2d-first-sac-1e6:
    description: Walker2d first alone with the sac backbone at 1e6 steps, the check's budget (the sac probe's oracle, seed 0, was at 27% of the ceiling at 4e5); seeds 1-4, oracle and gail, seed by seed (8 trials, about 2.5 h a seed on 2 cores, 10 h in all); seed 0's gail is walker2d-first-sac-1e6-gail0 and its oracle walker2d-first-sac-1e6-oracle0, so report the three results folders together
    base: {gaifo: {backbone: sac, steps: 1000000}}
    grid:
      setting: [walker2d-first]
      seed: [1, 2, 3, 4]
      method: [oracle, gail]
  walker2d-first-sac-1e6-gail0:
    description: gail of seed 0 of walker2d-first-sac-1e6 (the same trial), beside the sac-probe-1e6 oracle of that seed; about 2.5 h on one core
    base: {gaifo: {backbone: sac, steps: 1000000}}
    grid:
      setting: [walker2d-first]
      seed: [0]
      method: [gail]
  halfcheetah-first-sac-1e6:
    description: HalfCheetah first alone with the sac backbone at 1e6 steps, the check's budget (at 4e5 the oracle of seeds 0-4 at 101% of the ceiling, gail collapsing late in 4 of 5 seeds); seeds 1-4, oracle and gail, seed by seed (8 trials, about 2.5 h a seed on 2 cores); seed 0's gail is halfcheetah-first-sac-1e6-gail0 and its oracle halfcheetah-first-sac-1e6-oracle0, so report the three results folders together
    base: {gaifo: {backbone: sac, steps: 1000000}}
    grid:
      setting: [halfcheetah-first]
      seed: [1, 2, 3, 4]
      method: [oracle, gail]
  walker2d-first-sac-1e6-oracle0:
    description: the oracle of seed 0 of walker2d-first-sac-1e6 (the same trial), trained from step 0, beside walker2d-first-sac-1e6-gail0; about 2.5 h on one core
    base: {gaifo: {backbone: sac, steps: 1000000}}
    grid:
      setting: [walker2d-first]
      seed: [0]
      method: [oracle]
  halfcheetah-first-sac-1e6-gail0:
    description: gail of seed 0 of halfcheetah-first-sac-1e6 (the same trial), beside the sac-probe-1e6 oracle of that seed; about 2.5 h on one core
    base: {gaifo: {backbone: sac, steps: 1000000}}
    grid:
      setting: [halfcheetah-first]
      seed: [0]
      method: [gail]
  halfcheetah-first-sac-1e6-oracle0:
    description: the oracle of seed 0 of halfcheetah-first-sac-1e6 (the same trial), trained from step 0, beside halfcheetah-first-sac-1e6-gail0; about 2.5 h on one core
    base: {gaifo: {backbone: sac, steps: 1000000}}
    grid:
      setting: [halfcheetah-first]
      seed: [0]
      method: [oracle]
  hopper-sac-1e6-from-scratch:
    description: the trials of hopper-sac-1e6 trained from step 0, for a machine without the hopper-sac-seedK sweeps' Tune state (the same learners as those that go on from them); oracle and gail seed by seed (10 trials, about 2.5 h a seed on 2 cores)
    base: {gaifo: {backbone: sac, steps: 1000000}}
    grid:
      setting: [hopper]
      seed: [0, 1, 2, 3, 4]
      method: [oracle, gail]
  swimmer-sac:
    description: Swimmer alone with the sac backbone at 4e5 steps, the budget of the other sac cells (10 trials, about 4 h on 2 cores; seed by seed, so that a stopped run holds pairs, and --results commits them as they finish)
    base: {gaifo: {backbone: sac, steps: 400000}}
    grid:
      setting: [swimmer]
      seed: [0, 1, 2, 3, 4]
      method: [oracle, gail]
  swimmer-sac-serial:
    description: the trials of swimmer-sac one at a time (a trial reserves the 2 local CPUs), so that one core stays free for other work; about 50 min a trial, 8 h in all, resumable, and --results commits each trial as it finishes
    base: {gaifo: {backbone: sac, steps: 400000}}
    resources: {trial_cpus: 1.5, actor_cpus: 0.125, max_actors: 4}
    grid:
      setting: [swimmer]
      seed: [0, 1, 2, 3, 4]
      method: [oracle, gail]
  swimmer-sac-serial-3:
    description: the two trials of swimmer-sac-serial's seed 3 (oracle, then gail), which that sweep's folder lacks, for a machine without its Tune state; results/power-check-swimmer-sac-serial-3 joins the sac row beside it, and the profiles of seeds 3 and 4 can run side by side on one core each
    base: {gaifo: {backbone: sac, steps: 400000}}
    resources: {trial_cpus: 1.5, actor_cpus: 0.125, max_actors: 4}
    grid:
      setting: [swimmer]
      seed: [3]
      method: [oracle, gail]
  swimmer-sac-serial-4:
    description: the two trials of swimmer-sac-serial's seed 4 (oracle, then gail), which that sweep's folder lacks, for a machine without its Tune state; results/power-check-swimmer-sac-serial-4 joins the sac row beside it, and the profiles of seeds 3 and 4 can run side by side on one core each
    base: {gaifo: {backbone: sac, steps: 400000}}
    resources: {trial_cpus: 1.5, actor_cpus: 0.125, max_actors: 4}
    grid:
      setting: [swimmer]
      seed: [4]
      method: [oracle, gail]
  hopper-decay:
    description: Hopper alone with the paper's backbone and step_decay 0.5 (its step size falls to zero over the second half; 0.5 set before any run, not tuned); seed by seed (10 trials, about 40 min on 2 cores)
    base: {gaifo: {backbone: paper, step_decay: 0.5}}
    grid:
      setting: [hopper]
      seed: [0, 1, 2, 3, 4]
      method: [oracle, gail]
  swimmer-decay:
    description: Swimmer alone with the paper's backbone and step_decay 0.5 (as hopper-decay); seed by seed (10 trials, about 45 min on 2 cores)
    base: {gaifo: {backbone: paper, step_decay: 0.5}}
    grid:
      setting: [swimmer]
      seed: [0, 1, 2, 3, 4]
      method: [oracle, gail]
  swimmer-decay-length:
    description: Swimmer alone with the paper's backbone, step_decay 0.5 and TRPO's step length (not its KL bound) falling linearly; seed by seed (10 trials, about 45 min on 2 cores)
    base: {gaifo: {backbone: paper, step_decay: 0.5, step_decay_of: length}}
    grid:
      setting: [swimmer]
      seed: [0, 1, 2, 3, 4]
      method: [oracle, gail]
  swimmer-decay-length-rebuilt:
    description: the swimmer-decay-length profile's trials on the demonstrations rebuilt after the rot3_12 expert was retrained (swimmer-decay-length ran on an earlier build); seed by seed (10 trials, about 50 min on 2 cores)
    base: {gaifo: {backbone: paper, step_decay: 0.5, step_decay_of: length}}
    grid:
      setting: [swimmer]
      seed: [0, 1, 2, 3, 4]
      method: [oracle, gail]
  walker2d-first-decay:
    description: Walker2d first alone with the paper-decay backbone (the KL bound falling linearly over the second half, as hopper-decay; set before the run, not tuned), so that paper-decay is measured on all four settings; seed by seed (10 trials, about 2.5 h on 2 cores)
    base: {gaifo: {backbone: paper-decay}}
    grid:
      setting: [walker2d-first]
      seed: [0, 1, 2, 3, 4]
      method: [oracle, gail]
  walker2d-first-decay-rest:
    description: seeds 2-4 of walker2d-first-decay (the same trials), for when seeds 0 and 1 have run; report the two results folders together (6 trials, about 1.5 h on 2 cores)
    base: {gaifo: {backbone: paper-decay}}
    grid:
      setting: [walker2d-first]
      seed: [2, 3, 4]
      method: [oracle, gail]
  halfcheetah-first-decay:
    description: HalfCheetah first alone with the paper-decay backbone (as walker2d-first-decay); seed by seed (10 trials, about 2.5 h on 2 cores)
    base: {gaifo: {backbone: paper-decay}}
    grid:
      setting: [halfcheetah-first]
      seed: [0, 1, 2, 3, 4]
      method: [oracle, gail]
  swimmer-decay-length-infeasible:
    description: beside swimmer-decay-length, whose oracle ends at 73% of the ceiling without beating gail; the diagnostic method infeasible (only the demonstrators labelled infeasible) on the same backbone and seeds, to measure whether those demonstrators mislead this imitator at all (5 trials, about 20 min on 2 cores)
    base: {gaifo: {backbone: paper, step_decay: 0.5, step_decay_of: length}}
    grid:
      setting: [swimmer]
      seed: [0, 1, 2, 3, 4]
      method: [infeasible]
  swimmer-decay-length-infeasible-rest:
    description: seeds 2-4 of swimmer-decay-length-infeasible (the same trials), for when seeds 0 and 1 have run; report the results folders together (3 trials, about 45 min on 2 cores)
    base: {gaifo: {backbone: paper, step_decay: 0.5, step_decay_of: length}}
    grid:
      setting: [swimmer]
      seed: [2, 3, 4]
      method: [infeasible]
  swimmer-decay-length-infeasible-seed4:
    description: seed 4 of swimmer-decay-length-infeasible, for when seeds 0-3 have run (the same trial)
    base: {gaifo: {backbone: paper, step_decay: 0.5, step_decay_of: length}}
    grid:
      setting: [swimmer]
      seed: [4]
      method: [infeasible]
  swimmer-decay-length-rebuilt-infeasible:
    description: the diagnostic method infeasible beside swimmer-decay-length-rebuilt, on the same backbone, seeds and demonstrations (swimmer-decay-length-infeasible ran on another build than the oracle it was set against); seed by seed (5 trials, about 25 min on 2 cores)
    base: {gaifo: {backbone: paper, step_decay: 0.5, step_decay_of: length}}
    grid:
      setting: [swimmer]
      seed: [0, 1, 2, 3, 4]
      method: [infeasible]
  sac-probe:
    description: the oracle alone with the sac backbone on the two settings where no variant of the paper's backbone passes 40% of the ceiling (Walker2d first, HalfCheetah first), seed 0; whether the off-policy generator can reach the 70% bar at 1e6 steps at all, before the full sac profile (40 trials, about 40 core-hours) is worth its cost (2 trials, about an hour on 2 cores)
    base: {gaifo: {backbone: sac}}
    grid:
      setting: [walker2d-first, halfcheetah-first]
      seed: [0]
      method: [oracle]
