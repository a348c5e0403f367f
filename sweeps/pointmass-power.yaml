# Does imitating the infeasible demonstrators hurt on the point mass, and does ours avoid it?
# oracle (only the feasible demonstrators), gail (uniform weights) and ours on seeds 100-109, which
# no choice of the world's design, its budgets or its backbone saw (those were made on seeds 0-4:
# profile `choosing`). Final return: the last evaluation, 10 deterministic episodes. The imitator's
# ceiling (its planner) is in the analysis table. 30 trials, about 25 min on 2 cores.
experiment: pointmass-power
description: oracle, gail and ours on the point mass, held-out seeds 100-109
base:
  setting: pointmass
grid:
  method: [oracle, gail, ours]
  seed: [100, 101, 102, 103, 104, 105, 106, 107, 108, 109]
profiles:
  choosing:
    description: the same on seeds 0-4, where the world's design and the backbone were chosen
    grid:
      method: [oracle, gail, ours]
      seed: [0, 1, 2, 3, 4]
  sail:
    description: SAIL (uniform weights, as the paper uses it) on held-out seeds 100-104, the default budget; beside the main grid's gail, oracle and ours on the same seeds
    grid:
      method: [sail]
      seed: [100, 101, 102, 103, 104]
  infeasible:
    description: the diagnostic method infeasible (only the demonstrators labelled infeasible) on the held-out seeds 100-109, beside the main grid's oracle and gail; where imitating them alone ends level with the oracle they do not mislead (10 trials)
    grid:
      method: [infeasible]
      seed: [100, 101, 102, 103, 104, 105, 106, 107, 108, 109]
