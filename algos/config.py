"""Typed options of the method's stages, validated once (pydantic); the rest receives these objects.

Defaults are the paper's where it states them (PAPER.md); budgets are the caller's to set.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator, model_validator

AUTO_HORIZON_TAIL = 1e-3
"""horizon 'auto' stops where gamma_f^t falls to this (the share of the discount mass left out)."""


MAX_COUNT = 10**10
"""The largest count any field takes (steps, sizes, episodes): more than any machine runs."""

MAX_SEED = 2**32 - 1
"""The largest seed (numpy's generators take 0..2**32 - 1)."""

MAX_TRIAL_SEED = MAX_SEED // 1000 - 1
"""The largest trial seed: each seed derived from it stays a seed numpy takes (the f-MDPs' are
``seed * 1000 + k``, algos/seeds.py)."""


class _Strict(BaseModel):
    """Every section of a trial: no unknown field, immutable, finite numbers only, counts within
    ``MAX_COUNT``, and layer sizes a non-empty list of positive widths."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @model_validator(mode="after")
    def _sane_counts(self) -> Any:
        for name, value in self:
            if isinstance(value, int) and not isinstance(value, bool) and value > MAX_COUNT:
                raise ValueError(f"{name} must be <= {MAX_COUNT:.0e}, got {value}")
            if name.endswith("hidden") and isinstance(value, tuple) and (not value or min(value) < 1):
                raise ValueError(f"{name} must be one or more layer sizes >= 1, got {list(value)}")
        return self


def name_in(kind: str, table: Mapping[str, Any], sort: bool = False) -> AfterValidator:
    """A field validator: the value must be a key of ``table`` (the error lists the known ones)."""

    def check(v: str) -> str:
        if v not in table:
            known = sorted(table) if sort else list(table)
            raise ValueError(f"unknown {kind} {v!r} (known: {', '.join(known)})")
        return v

    return AfterValidator(check)


def _steps_or_named(v: int | str, named: str) -> int | str:
    """A horizon: a positive number of steps, or one of the named ones (the Literal checks which)."""
    if isinstance(v, int) and v < 1:
        raise ValueError(f"must be >= 1 or {named}")
    return v


def deep_merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``over`` merged into a copy of ``base``, section by section (nested dicts merge, the rest
    replaces)."""
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


class RLConfig(_Strict):
    """Options of the on-policy RL (TRPO or PPO) that both stages train with."""

    steps: int = Field(1_000_000, ge=1)
    """Environment steps of training."""
    batch_steps: int = Field(5_000, ge=8)
    """Environment steps per policy update, over all parallel envs."""
    n_envs: int = Field(1, ge=1, le=256)
    """Parallel copies of the environment (vectorised, same process)."""
    rl_gamma: float = Field(0.995, gt=0, le=1)
    """Discount of the RL algorithm (paper's code: 0.995)."""
    gae_lambda: float = Field(0.97, ge=0, le=1)
    """GAE lambda (paper's code: 0.97)."""
    learning_rate: float = Field(1e-3, gt=0)
    """Value-function learning rate for TRPO, policy+value for PPO."""
    hidden: tuple[int, ...] = (64, 64)
    """Hidden layer sizes of the policy and value MLPs (tanh)."""
    log_std_init: float = Field(0.0, ge=-20, le=5)
    """Initial log standard deviation of the Gaussian policy (SB3's default 0: std 1)."""


class FmdpConfig(RLConfig):
    """Stage 1: the feasibility MDP of one demonstrator and the RL that solves it."""

    gamma_f: float = Field(0.9, ge=0.01, le=1)
    """Discount of the f-MDP and of the distance sum D (appendix C.3: 0.9)."""
    metric: Literal["l2", "l1", "cosine"] = "l2"
    """Distance f_dis between the imitator's state and the demonstration's (appendix D.5)."""
    conditioning: Literal["initial", "next", "time"] = "initial"
    """Extra policy input: the demonstration's initial state (paper's code), its next state, or t/T."""
    time_along: Literal["demonstration", "episode"] = "demonstration"
    """What ``conditioning: time``'s t/T measures: 'demonstration', the position along the whole
    demonstration (index over its length), so an f-MDP episode shorter than the demonstration (the
    auto horizon, 66 steps of 1000) sees only a small part of [0, 1]; 'episode', the steps taken
    over the episode's horizon, 0 at its start and 1 at its end. No effect on other conditioning."""
    root_position: Literal["count", "ignore"] = "count"
    """'ignore': leave the root's horizontal position (rootx; Swimmer's x and y) out of f_dis (the
    policy still sees it). Nothing of these bodies' dynamics depends on it, while a tracker that
    falls behind a fast demonstration otherwise adds its growing lag to every later step's
    distance. 'count': the full state, as the paper's code. No effect on the point mass."""
    velocities: Literal["count", "ignore"] = "count"
    """'ignore': f_dis compares positions (qpos) only, not the velocities (the policy still sees
    them). 'count': the full state, as the paper's code. No effect on the point mass."""
    normalize: bool = False
    """Standardise the policy's input with the demonstrations' per-dimension mean and std (fixed,
    so scoring sees what training saw); the reward uses raw states. Not in the paper's code."""
    prediscount: bool = True
    """Multiply the f-MDP reward by gamma_f^t, as the paper's code does."""
    rl: Literal["trpo", "ppo", "sac"] = "trpo"
    """RL algorithm for the f-MDP policy (appendix C.1: TRPO); SAC, one gradient step per
    ``n_envs`` environment steps (``SacOptions``)."""
    episode_end: Literal["truncated", "terminated"] = "truncated"
    """How an f-MDP episode ends (the demonstration's or the horizon's end): 'truncated', a time
    limit, so the RL bootstraps the last step's value from its critic or value function; 'terminated',
    as the paper's code (the mask 0 there: nothing bootstrapped, so the RL's return is the sum that
    D scores). Scoring is the same either way."""
    horizon: int | Literal["auto", "full"] = "auto"
    """f-MDP episodes and the sum D end after this many steps (or the demonstration's end). 'auto':
    the first t with gamma_f^t <= 1e-3, so the dropped tail weighs under 0.1% of the discount mass
    (66 steps for gamma_f 0.9, 688 for 0.99); 'full': the whole demonstration, as the paper's code."""
    unequal_lengths: Literal["sum", "mass", "last"] = "sum"
    """D of a demonstration that ended before the others (a fall; the auto horizon's or the
    episode's length): 'sum' the steps it has, so ending early lowers D (the paper's code); 'mass'
    D times the discount mass of the full horizon over that of its steps, both from step 1 on;
    'last' its missing steps count its last step's distance (``algos.feasibility.
    discounted_distance``). E (``weights.distance: relative``) fills them by the same rule."""
    rollouts: int = Field(1, ge=1)
    """K scoring rollouts per demonstration, D averaged over them (appendix A, stochastic dynamics)."""
    windows: int = Field(1, ge=1)
    """Start points per demonstration. 1: every f-MDP episode starts on s^d_0 (the paper's code), so
    with gamma_f 0.9 and the auto horizon D sees only a demonstration's first 66 steps, its start
    from rest. W > 1: W starts s^d_t evenly spaced over [0, T - H] (H the horizon, T the length);
    a training episode starts on one of them at random, is conditioned on that window (its first
    state for 'initial'), and D(xi) is the mean of the W windows' discounted sums. Not the paper's."""
    train_on: Literal["subset", "all"] = "subset"
    """With a demonstration percentage below 100, the demonstrations each f-MDP trains on:
    'subset', those of the trial's subset alone, as stage 2 and the baselines see them (one f-MDP
    per subset); 'all', every demonstration of its demonstrator, the subset's scores then picked
    (one f-MDP per demonstrator for a whole percentage sweep, cheaper, but stage 1 then learns from
    demonstrations the trial is not given, so a percentage table made this way overstates what
    ours does with the subset). At 100% both train on the same set and share a cache entry."""
    score_batch: int = Field(64, ge=1)
    """Demonstrations scored in lockstep, one batched policy forward per step."""
    steps: int = Field(500_000, ge=1)
    """Environment steps of f-MDP training (appendix C.1: about 5e5)."""
    batch_steps: int = Field(15_000, ge=8)
    """Environment steps per policy update, over all parallel envs (paper's code: 15000)."""

    _horizon_positive = field_validator("horizon")(lambda cls, v: _steps_or_named(v, "'auto' or 'full'"))

    def window_starts(self, length: int) -> np.ndarray:
        """The ``windows`` start indices of a demonstration of ``length`` transitions: (W,)."""
        if self.windows == 1:
            return np.zeros(1, dtype=np.int64)
        last = length - self.horizon_steps(length)
        return np.round(np.linspace(0, last, self.windows)).astype(np.int64)

    def horizon_steps(self, length: int) -> int:
        """Steps of the f-MDP episode (and of D) for a demonstration of ``length`` transitions."""
        if self.horizon == "full":
            return length
        if self.horizon == "auto":
            h = length if self.gamma_f >= 1 else math.ceil(math.log(AUTO_HORIZON_TAIL) / math.log(self.gamma_f))
            return max(1, min(length, h))
        return min(length, self.horizon)


class WeightConfig(_Strict):
    """Weights w(xi) = exp((-D - C) / sigma) from the feasibility scores D."""

    sigma: float | Literal["adaptive", "adaptive-index"] = 5.0
    """Temperature. 'adaptive': |mean(-D) - max(-D)| / 10 with the mean trimmed to the middle 80%
    of the sorted -D (every demonstrator's together); 'adaptive-index': the same with the robot
    code's slice, the middle 80% by position rather than by value (``algos.feasibility.adaptive_sigma``),
    the demonstrators taken in the order of their names: in the order a setting lists them, its
    feasible ones first, which demonstrations the slice drops would depend on the labels."""
    distance: Literal["raw", "relative"] = "raw"
    """'raw': D as in the paper. 'relative': D / E with E the same discounted f_dis of a rollout
    that stays on s^d_0 (how far the demonstration moves from its start over D's horizon), so a
    demonstration is not judged less feasible only for moving faster. Not the paper's; sigma and
    C then apply to D / E (whose scale is about 1: pair it with the adaptive sigma)."""

    @field_validator("sigma")
    @classmethod
    def _positive(cls, v: float | str) -> float | str:
        if not isinstance(v, str) and not v > 0:
            raise ValueError("must be > 0, 'adaptive' or 'adaptive-index'")
        return v


class PpoOptions(_Strict):
    """PPO's own options (SB3 names in brackets)."""

    minibatch: int = Field(256, ge=1)
    """Minibatch size of each gradient step [batch_size], at most the update's batch."""
    epochs: int = Field(10, ge=1)
    """Passes over each update's batch [n_epochs]."""
    clip_range: float = Field(0.2, gt=0)
    """Clipping of the probability ratio [clip_range]."""
    ent_coef: float = Field(0.0, ge=0)
    """Entropy bonus [ent_coef]."""


class SacOptions(_Strict):
    """SAC's own options (SB3 names in brackets); the learning rate, discount and network are the
    config's ``learning_rate``, ``rl_gamma`` and ``hidden``."""

    buffer_size: int = Field(1_000_000, ge=1_000)
    """Replay buffer capacity in transitions [buffer_size], at most the training budget."""
    batch_size: int = Field(256, ge=1)
    """Minibatch of each gradient step [batch_size]."""
    learning_starts: int = Field(1_000, ge=0)
    """Random-action steps before learning [learning_starts], at most a tenth of the budget."""
    tau: float = Field(0.005, gt=0, le=1)
    """Polyak coefficient of the target critics [tau]."""
    train_freq: int = Field(1, ge=1)
    """Steps of the vectorised environment between training phases [train_freq]; each such step
    is ``n_envs`` environment steps."""
    gradient_steps: int = Field(1, ge=-1)
    """Gradient steps per training phase [gradient_steps]: with the defaults, one per ``n_envs``
    environment steps (a quarter of one per step on the MuJoCo settings, whose ``n_envs`` is 4);
    -1: one per environment step of the phase, the ratio of DAC and rl-zoo."""

    @field_validator("gradient_steps")
    @classmethod
    def _some_gradient_steps(cls, v: int) -> int:
        if v == 0:
            raise ValueError("gradient_steps must be at least 1, or -1 for one per environment step")
        return v


BACKBONES: dict[str, dict[str, Any]] = {
    "paper": {},
    "paper-decay": {"step_decay": 0.5},
    "ppo": {
        "generator": "ppo",
        "normalize": True,
        "disc_gradient_penalty": 10.0,
        "disc_lr": 3e-4,
        "disc_updates": 5,
        "learning_rate": 3e-4,
        "rl_gamma": 0.99,
        "gae_lambda": 0.95,
        "batch_steps": 4_096,
        "ppo": {"minibatch": 64, "epochs": 10, "clip_range": 0.2},
    },
    "sac": {
        "generator": "sac",
        "normalize": True,
        "reward": "airl",
        "absorbing": True,
        "disc_gradient_penalty": 10.0,
        "disc_lr": 3e-4,
        "disc_updates": 10,
        "disc_batch": 256,
        "learning_rate": 3e-4,
        "rl_gamma": 0.99,
        "batch_steps": 1_000,
        "hidden": (256, 256),
        "activation": "relu",
        "sac": {"batch_size": 256, "learning_starts": 10_000, "tau": 0.005, "train_freq": 1, "gradient_steps": 1},
    },
}
"""Stage 2's named presets ('backbones'): each sets the GaifoConfig fields it names, and a field
given explicitly (by a setting's defaults, a sweep or the command line) overrides it.

- ``paper``: the paper's code, unchanged: TRPO, the -log(1 - D) reward, one Adam step of the
  discriminator per iteration, no normalisation, no regulariser, no absorbing state.
- ``paper-decay``: the paper's code with TRPO's KL bound falling linearly to zero over the second
  half of the budget (``step_decay`` 0.5), so that the last evaluation scores a settled policy
  (BENCHMARKS.md, "Hopper, the paper's backbone with its step size decaying over the second half").
- ``ppo``: the on-policy alternative with choices the adversarial-imitation literature found to
  matter (Orsini et al. 2021): running observation normalisation shared by policy and
  discriminator, a gradient penalty (coefficient 10, target norm 1, as in DAC and OPOLO), and PPO
  with MuJoCo-style settings (lr 3e-4, gamma 0.99, GAE 0.95, clip 0.2, 10 epochs of minibatch
  64); the paper's -log(1 - D) reward, no absorbing states (on Hopper both the AIRL reward and
  absorbing states led this on-policy learner to end its episodes at once: BENCHMARKS.md).
- ``sac``: the off-policy generator (DAC / OPOLO style): SAC with 256-256 ReLU networks and one
  gradient step per step of its ``n_envs`` environments (one per 4 environment steps on the MuJoCo
  settings; ``sac: {gradient_steps: -1}`` gives DAC's one per environment step), the
  discriminator trained every ``batch_steps`` environment steps on pairs drawn from the replay
  buffer against expert pairs from p_w, rewards recomputed by the current discriminator whenever
  SAC samples a batch; the AIRL reward log D - log(1 - D) with absorbing states at terminations
  (Kostrikov et al. 2019), normalisation and gradient penalty as ``ppo``.
"""


class GaifoConfig(RLConfig):
    """Stage 2: weighted state-only GAIL (GAIfO). Its ``backbone`` preset (BACKBONES) fills the
    fields it names unless they are given."""

    backbone: Annotated[str, name_in("backbone", BACKBONES)] = "paper"
    """The preset this config starts from: a name in BACKBONES."""
    generator: Literal["trpo", "ppo", "sac"] = "trpo"
    """RL algorithm of the generator (paper's code: TRPO); SAC is off-policy."""
    steps: int = Field(1_000_000, ge=1)
    """Environment steps of generator training (paper scale: about 7e7)."""
    batch_steps: int = Field(5_000, ge=8)
    """Environment steps per iteration, over all parallel envs (paper's code: 5000): one policy
    update of TRPO or PPO; for SAC, the steps between two discriminator trainings."""
    activation: Literal["tanh", "relu"] = "tanh"
    """Activation of the policy and value networks."""
    reward: Literal["gail", "log_d", "airl"] = "gail"
    """The generator's reward from D = P(expert | s, s'): 'gail' -log(1 - D) (positive; the paper's
    code), 'log_d' log D (negative), 'airl' log D - log(1 - D) (the logit; neither sign)."""
    normalize: bool = False
    """Standardise observations with running statistics of the generator's own observations; the
    policy and the discriminator (policy and expert pairs alike) see the same statistics, which
    are frozen for evaluation and saved in every checkpoint."""
    absorbing: bool = False
    """Handle terminations with an absorbing state (Kostrikov et al. 2019): observations get an
    indicator dimension; a terminated episode's last transition leads to the absorbing state and
    one absorbing-to-absorbing step follows, so the discriminator gives the end a reward of its
    own instead of the RL treating it as zero from then on (the RL bootstraps the absorbing
    state's value from its critic or value function). Expert demonstrations that ended before the
    setting's horizon get the same two transitions."""
    disc_hidden: tuple[int, ...] = (64, 64)
    """Hidden layer sizes of the discriminator D(s, s') (tanh)."""
    disc_lr: float = Field(1e-3, gt=0)
    """Adam learning rate of the discriminator (paper's code: 1e-3)."""
    disc_updates: int = Field(1, ge=1)
    """Adam steps of the discriminator per iteration (paper's code: 1)."""
    disc_batch: int = Field(256, ge=1)
    """Off-policy only: generator pairs drawn from the replay buffer per discriminator step (and
    as many expert pairs). On-policy, each step uses the iteration's whole rollout."""
    disc_gradient_penalty: float = Field(0.0, ge=0)
    """Coefficient of the gradient penalty (||grad D(x)|| - 1)^2 at random interpolates of
    generator and expert pairs (WGAN-GP form, as DAC); 0 turns it off."""
    disc_spectral_norm: bool = False
    """Spectral normalisation of every discriminator layer."""
    disc_dropout: float = Field(0.0, ge=0, lt=1)
    """Dropout after each hidden layer of the discriminator while it trains."""
    expert_sampling: Literal["resample", "weighted_loss"] = "resample"
    """Expert pairs drawn from p_w (paper's code), or drawn uniformly with w in the loss."""
    step_decay: float = Field(0.0, ge=0, le=1)
    """The last fraction of the budget over which the generator's step size decays linearly to
    zero: TRPO's KL bound (the paper's code: 0.01, constant), PPO's and SAC's learning rate. 0
    keeps it constant (the paper's); 0.5 keeps it for the first half of ``steps``, then shrinks
    it update by update to zero at the end, so that the policy evaluated last is one the
    adversarial game has stopped moving. Read from the environment steps taken, so a resumed
    run decays as an unbroken one. Not in the paper's code."""
    step_decay_of: Literal["bound", "length"] = "bound"
    """What falls linearly under ``step_decay`` where the generator is TRPO: its KL bound
    (``bound``), or the length of its step (``length``: the bound falls with the square of the
    factor, since TRPO's natural-gradient step goes with the bound's square root, so at 10% of the
    decay left the step is a tenth of the full one rather than a third). PPO's and SAC's learning
    rate is a step length, so both read the same there."""
    eval_every: int = Field(5, ge=1)
    """Evaluate every this many iterations (paper's code: 5)."""
    eval_episodes: int = Field(10, ge=1)
    """Deterministic episodes per evaluation on the imitator, true reward (paper's code: 10)."""
    ppo: PpoOptions = PpoOptions()
    """Options of the PPO generator (``generator: ppo``)."""
    sac: SacOptions = SacOptions()
    """Options of the SAC generator (``generator: sac``)."""

    @model_validator(mode="before")
    @classmethod
    def _apply_backbone(cls, data: Any) -> Any:
        if isinstance(data, dict):
            name = data.get("backbone", "paper")
            if name in BACKBONES:
                return deep_merge(BACKBONES[name], data)
        return data

    @model_validator(mode="after")
    def _iterations_span_a_step_of_every_env(self) -> GaifoConfig:
        if self.generator == "sac" and self.batch_steps < self.n_envs:
            raise ValueError(
                f"batch_steps ({self.batch_steps}) is below n_envs ({self.n_envs}): with the sac generator "
                "an iteration (a discriminator training) must span at least one step of every environment"
            )
        return self


class IdFeasConfig(_Strict):
    """The ID-Feas and RAL baselines (Cao & Sadigh, RA-L 2021; PAPER.md, baselines).

    The defaults follow that paper's method: a 6-layer residual ReLU inverse-dynamics network of
    width 100, as the authors' code builds it (``network: authors``: 8 linear layers; the 6-layer
    reading ``network: residual`` is an option), fitted with the SmoothL1 loss at learning rate
    0.01; the tracking error min-max normalised between the replay errors of the imitator's own random-exploration trajectories
    and clipped to [0, 1]; RAL's optimality a Gaussian (sigma 50) on the return gap to the best
    feasible (ID-Feas above 0.1) demonstration whose initial state lies within a radius. Where the
    method leaves a value open the choice is ours and an option: exploration starts from
    demonstration states (random actions from the imitator's reset rarely reach the states a
    locomotion demonstration visits), 50 held-out reference trajectories, radius 0.5. The
    original's references are as long as its demonstrations; here they are random walks of
    ``segment_steps`` (random actions keep Hopper and Walker2d up for a few dozen steps, not a
    demonstration's 1000), so each demonstration is replayed in pieces as long as the references
    (``horizon: reference``) and both errors come from replays of the same length. Other
    variants stay as options: ``horizon: full``, ``network: residual`` or ``mlp``, ``loss: mse``,
    ``normalise: max``, ``optimality: nearest``.
    """

    explore_steps: int = Field(20_000, ge=100)
    """Random-action steps of the imitator that the inverse-dynamics model is fitted on."""
    explore_from: Literal["demonstrations", "reset"] = "demonstrations"
    """Start each exploration segment on a random demonstration state, or on the env's reset."""
    segment_steps: int = Field(10, ge=1)
    """Random-action steps per exploration segment before the next start (also the length of
    each reference trajectory)."""
    network: Literal["residual", "authors", "mlp"] = "authors"
    """g(s, s' - s) -> a: 'authors', the network of the authors' code: a first layer, 6 hidden
    layers each h <- relu(h + relu(W h)), a last layer (8 linear layers); 'residual', another
    reading of the paper's "6-layer residual network": 6 linear layers of ``width`` with ReLU and
    two skip connections, each around two hidden layers; 'mlp', a tanh MLP of ``hidden``."""
    width: int = Field(100, ge=1)
    """Width of the residual networks ('residual', 'authors')."""
    hidden: tuple[int, ...] = (256, 256)
    """Hidden layer sizes of the 'mlp' network."""
    loss: Literal["smooth_l1", "mse"] = "smooth_l1"
    """Regression loss of g on the exploration's actions."""
    epochs: int = Field(30, ge=1)
    """Epochs of the inverse model g on the exploration data."""
    learning_rate: float = Field(0.01, gt=0)
    """Adam learning rate of g (the original: 0.01)."""
    batch_size: int = Field(256, ge=1)
    """Minibatch of g's training."""
    horizon: int | Literal["full", "reference"] = "reference"
    """How each demonstration is replayed through the inverse model: 'reference' all of it in
    pieces as long as the reference trajectories (``segment_steps``), each from the
    demonstration's own state at its start, so that a demonstration's mean error and the
    references' it is normalised against come from replays equally long, as in the original
    (whose references are as long as its demonstrations); 'full' in one piece from its first
    state, whose error grows over a long demonstration as a 10-step reference's cannot (on Hopper
    and HalfCheetah first it weighed every demonstration 0 or nearly: BENCHMARKS.md, id_feas: each
    demonstration replayed in one piece or in pieces); a number: its first that many steps in one
    piece."""
    normalise: Literal["exploration", "max"] = "exploration"
    """Feasibility from the tracking error e: 'exploration', 1 - (e - e_lo) / (e_hi - e_lo) clipped
    to [0, 1], with e_lo the least replay error of the reference trajectories (random exploration
    held out from the fit: feasible by construction) and e_hi twice their largest, or the largest
    demonstration error where that is smaller, as the authors' code; 'max', 1 - e / max e over the
    demonstrations (the worst demonstration gets 0)."""
    reference_trajectories: int = Field(50, ge=2)
    """Random-exploration trajectories replayed for 'exploration' (not fitted on)."""
    optimality: Literal["feasible_neighbours", "nearest"] = "feasible_neighbours"
    """RAL's optimality exp(-gap^2 / (2 sigma^2)), gap = max(0, best return of the compared
    demonstrations - own): 'feasible_neighbours' compares with the demonstrations whose ID-Feas
    feasibility exceeds ``feasible_threshold`` and whose initial state lies within ``radius``
    (the original; none: gap 0); 'nearest' with the ``neighbours`` nearest by initial state,
    feasible or not."""
    feasible_threshold: float = Field(0.1, ge=0, le=1)
    """ral: a neighbour counts as feasible where its id_feas feasibility exceeds this (the original: 0.1)."""
    radius: float = Field(0.5, gt=0)
    """Distance between initial observations within which a demonstration is a neighbour."""
    optimality_sigma: float | Literal["std"] = 50.0
    """The Gaussian's sigma (the original: 50), or 'std': the std of all returns."""
    neighbours: int = Field(5, ge=1)
    """'nearest': demonstrations (by initial state) a return is compared with."""

    @field_validator("optimality_sigma")
    @classmethod
    def _sigma_positive(cls, v: float | str) -> float | str:
        if not isinstance(v, str) and not v > 0:
            raise ValueError("must be > 0 or 'std'")
        return v

    _horizon_positive = field_validator("horizon")(lambda cls, v: _steps_or_named(v, "'full' or 'reference'"))

    def replay_steps(self, length: int) -> int:
        """How many of a demonstration's ``length`` transitions are replayed (``horizon``)."""
        if isinstance(self.horizon, str):  # 'full' and 'reference' replay every step
            return length
        return min(length, self.horizon)


class GoalVaeConfig(_Strict):
    """Stage 2 of the paper's robot experiment (appendix C.2, algos.goal_vae): a beta-VAE that
    predicts the controlled point's position ``horizon`` steps ahead from its position now,
    trained on pairs (s_t, s_{t+horizon}) whose starts are drawn from p_w; the imitator heads for
    the predicted position, its action from the environment's own inverse kinematics. Defaults
    are the authors' code's (its SAIL folder's train_VAE: beta 0.005, latent 128, hidden 128,
    Adam 3e-4, batch 128, 4000 pairs per demonstration, 200 iterations of one epoch, the
    learning rate halved every 50, L1 reconstruction)."""

    horizon: int = Field(50, ge=1)
    """Steps ahead of the predicted position (the authors': 50); a pair whose start lies closer
    to the end takes the demonstration's last position."""
    beta: float = Field(0.005, ge=0, allow_inf_nan=False)
    """Weight of the KL term against the L1 reconstruction."""
    latent: int = Field(128, ge=1)
    """Latent size of the VAE."""
    hidden: int = Field(128, ge=1)
    """Width of the encoder's three and the decoder's two hidden ReLU layers."""
    learning_rate: float = Field(3e-4, gt=0, allow_inf_nan=False)
    """Adam learning rate, halved every ``lr_halving_every`` iterations."""
    batch_size: int = Field(128, ge=1)
    """Minibatch of the VAE's training."""
    pairs_per_demonstration: int = Field(4000, ge=1)
    """Pairs drawn per demonstration of the trial (the authors' size_per_traj)."""
    iterations: int = Field(200, ge=1)
    """Epochs over the pairs (the authors' iter times epoch 1)."""
    lr_halving_every: int = Field(50, ge=1)
    """Iterations between two halvings of the learning rate."""
    eval_every: int = Field(10, ge=1)
    """Evaluate (and checkpoint) every this many iterations."""
    eval_episodes: int = Field(10, ge=1)
    """Deterministic episodes per evaluation on the imitator, true reward."""


class SailConfig(_Strict):
    """The SAIL baseline (Liu, Ling, Mu, Su, "State Alignment-based Imitation Learning", ICLR 2020;
    algos.sail). Defaults are the authors' code's (its argparse and the values it hard-codes), in
    its transfer mode (the inverse dynamics model learns from the imitator's own rollouts, as
    demonstrators with other dynamics require); ``pretrain_epochs`` and ``critic_batch`` are the
    only ones budgets usually change."""

    steps: int = Field(1_000_000, ge=1)
    """Environment steps of the imitator in all: the warm-up rollouts and the RL (the code: 500
    iterations of 2048)."""
    batch_steps: int = Field(2048, ge=1)
    """Environment steps per RL iteration (whole episodes until at least this many)."""
    observation_clip: float = Field(5.0, gt=0, allow_inf_nan=False)
    """Observations standardised by the demonstrations' mean and std (fitted once, frozen), then
    clipped to +- this."""
    vae_beta: float = Field(0.005, ge=0, allow_inf_nan=False)
    """beta of the beta-VAE that predicts s_{t+1} from s_t (MSE reconstruction)."""
    vae_latent: int = Field(128, ge=1)
    """Latent size of the state-predicting beta-VAE."""
    vae_hidden: int = Field(128, ge=1)
    """Hidden width of the beta-VAE."""
    inverse_width: int = Field(128, ge=1)
    """Width of the inverse dynamics model g(s, s') -> a (6 residual blocks)."""
    inverse_blocks: int = Field(6, ge=1)
    """Residual blocks of the inverse dynamics model."""
    model_lr: float = Field(3e-4, gt=0, allow_inf_nan=False)
    """Adam learning rate of the VAE and the inverse model, halved every ``lr_halving_every``
    pretraining iterations."""
    pretrain_epochs: int = Field(400, ge=1)
    """Epochs of the VAE's and the inverse model's pretraining (the code: 200 iterations of 2)."""
    lr_halving_every: int = Field(100, ge=1)
    """Pretraining epochs between two halvings of ``model_lr`` (the code: every 50 iterations of 2)."""
    model_batch: int = Field(128, ge=1)
    """Minibatch of the VAE's and the inverse model's training."""
    bc_warmup_epochs: int = Field(50, ge=0)
    """Epochs of plain behaviour cloning on the demonstrations' actions before the warm-up rollouts."""
    warmup_steps: int = Field(50_000, ge=0)
    """Steps of the warm-up policy in the imitator that the inverse model is first fitted on."""
    prior_epochs: int = Field(150, ge=0)
    """Epochs of behaviour cloning onto the prior's actions g(s, f(s)) before the RL."""
    policy_hidden: tuple[int, ...] = (256, 256, 256)
    """Hidden layer sizes of the policy (tanh, as the code's)."""
    value_hidden: tuple[int, ...] = (256, 256)
    """Hidden layer sizes of the value function."""
    log_std_init: float = Field(-5.0, allow_inf_nan=False)
    """Initial log standard deviation of the Gaussian policy."""
    policy_lr: float = Field(3e-4, gt=0, allow_inf_nan=False)
    """Adam learning rate of the policy."""
    value_lr: float = Field(3e-4, gt=0, allow_inf_nan=False)
    """Adam learning rate of the value function."""
    value_l2: float = Field(1e-3, ge=0, allow_inf_nan=False)
    """L2 weight decay of the value function."""
    gamma: float = Field(0.99, gt=0, le=1)
    """Discount of the RL."""
    gae_lambda: float = Field(0.95, ge=0, le=1)
    """GAE lambda."""
    clip: float = Field(0.2, gt=0, allow_inf_nan=False)
    """PPO's clipping range."""
    epochs: int = Field(10, ge=1)
    """PPO epochs over each iteration's batch."""
    minibatch: int = Field(128, ge=1)
    """PPO minibatch."""
    value_steps: int = Field(2, ge=1)
    """Adam steps of the value function per minibatch."""
    freeze_policy_iterations: int = Field(20, ge=0)
    """RL iterations at the start in which only the value function learns: the policy learns from
    the 21st on. The code's test ``i_iter > 20``, on a counter from 0, freezes one more."""
    ppo_weight: float = Field(0.001, ge=0, allow_inf_nan=False)
    """lambda_1: the clipped PPO surrogate's weight in the policy loss."""
    log_std_weight: float = Field(0.01, ge=0, allow_inf_nan=False)
    """lambda_2: the weight of -sum log sigma (with sum sigma^2 and the squared gap to the prior's
    action, the KL to the prior up to scale: local alignment)."""
    grad_clip: float = Field(5.0, gt=0, allow_inf_nan=False)
    """Gradient norm clip of the policy and the value function."""
    rollout_action: Literal["mean", "sample"] = "mean"
    """Act with the policy's mean while collecting (the code's ``mean_action=True``) or sample
    from it. With the mean, every collected action is the mean itself, so the clipped PPO
    surrogate gives the mean no first-order gradient toward a higher critic reward: the global
    alignment's reward then moves the log-std and the value function, and the mean learns mainly
    from the local alignment's prior."""
    reward_scale: float = Field(0.1, gt=0, allow_inf_nan=False)
    """r = scale (phi(s') - E_demonstrations phi(s)): global alignment by the Wasserstein critic."""
    critic_hidden: tuple[int, ...] = (256, 256, 256)
    """Hidden layer sizes of the Wasserstein critic."""
    critic_lr: float = Field(3e-4, gt=0, allow_inf_nan=False)
    """Adam learning rate of the critic."""
    critic_betas: tuple[float, float] = (0.5, 0.99)
    """Adam betas of the critic."""
    critic_steps: int = Field(30, ge=1)
    """Critic steps per RL iteration."""
    critic_gradient_penalty: float = Field(1.0, ge=0, allow_inf_nan=False)
    """Weight of the critic's gradient penalty (WGAN-GP)."""
    critic_batch: int | None = Field(None, ge=1)
    """Demonstration states per critic step (drawn from p_w); None: all of them, the code's full batch."""
    inverse_epochs: int = Field(30, ge=0)
    """Epochs of the inverse model on each RL iteration's own batch."""
    eval_every: int = Field(5, ge=1)
    """Evaluate (and checkpoint) every this many RL iterations."""
    eval_episodes: int = Field(10, ge=1)
    """Deterministic episodes per evaluation on the imitator, true reward."""

    @field_validator("policy_hidden", "value_hidden", "critic_hidden")
    @classmethod
    def _positive_layers(cls, v: tuple[int, ...]) -> tuple[int, ...]:
        if not v or any(h < 1 for h in v):
            raise ValueError("hidden layer sizes must be >= 1, at least one layer")
        return v


class DccConfig(_Strict):
    """The DCC baseline (Zhang, Xiao, Efros, Pinto, Wang, "Learning Cross-Domain Correspondence for
    Control with Dynamics Cycle-Consistency", ICLR 2021; algos.dcc), in its cross-physics form
    (the same state space on both sides: the state map is the identity, the action maps are
    learned). Defaults are the authors' code's (its cross-physics experiment: 100 episodes a
    side, Adam, batches of 32, 30 epochs of 3000 steps, L1 losses, the cycle loss weighted 20,
    an LSGAN on actions with pools of 256); the demonstrators' policy, which the code has and
    this setting has not, is cloned from the demonstrations."""

    random_episodes: int = Field(100, ge=1)
    """Episodes of the imitator under uniform random actions: the imitator's side of the
    correspondence (the code: 100 episodes a side)."""
    branch_width: int = Field(128, ge=1)
    """Forward model and action maps: the state and the action each through a ReLU layer of this
    width, concatenated."""
    joint_width: int = Field(256, ge=1)
    """Forward model and action maps: the concatenation through a ReLU layer of this width, then
    out (the action maps through tanh, scaled to the action bounds)."""
    policy_hidden: tuple[int, ...] = (256, 256)
    """Hidden ReLU layers of the demonstrators' cloned policy (the code's TD3 actor: 256, 256,
    tanh out)."""
    discriminator_hidden: tuple[int, ...] = (256, 64)
    """Hidden ReLU layers of the discriminator between the demonstrations' actions and the
    translated ones."""
    init: Literal["default", "kaiming"] = "default"
    """Initialisation of the action maps and the discriminator: torch's default, or Kaiming
    normal with zero biases (the code's choice on Walker2d only)."""
    batch_size: int = Field(32, ge=1)
    """Minibatch of every network (pairs drawn from p_w on the demonstrations' side, uniformly on
    the imitator's)."""
    steps_per_epoch: int = Field(3000, ge=1)
    """Gradient steps per epoch (the code's pair_n)."""
    pretrain_epochs: int = Field(30, ge=1)
    """Epochs of the demonstrations' forward model and of the cloned policy, each."""
    pretrain_lr: tuple[tuple[int, float], ...] = ((0, 1e-3), (10, 3e-4), (20, 1e-4))
    """(first epoch, Adam learning rate) of the forward model and the cloned policy; a fresh Adam
    at each change (the code's forward model)."""
    epochs: int = Field(30, ge=1)
    """Epochs of the action maps: the curve's steps are their gradient steps (``epochs`` times
    ``steps_per_epoch`` in all)."""
    map_lr: tuple[tuple[int, float], ...] = ((0, 1e-3),)
    """(first epoch, Adam learning rate) of the action maps and the discriminator; a fresh Adam at
    each change (the code: 1e-3 throughout, except on HalfCheetah, where it is ``pretrain_lr``'s
    schedule)."""
    cycle_weight: float = Field(20.0, ge=0, allow_inf_nan=False)
    """Weight of the dynamics cycle loss |F(s, H(s, a)) - s'|_1 on the imitator's transitions."""
    back_weight: float = Field(1.0, ge=0, allow_inf_nan=False)
    """Weight of the action cycle loss |P(s, H(s, a)) - a|_1."""
    gan_weight: float = Field(1.0, ge=0, allow_inf_nan=False)
    """Weight of the adversarial loss that makes H's actions look like the demonstrations'."""
    pool_size: int = Field(256, ge=0)
    """Past actions the discriminator also sees, per side (CycleGAN's image pool; 0: none)."""
    eval_episodes: int = Field(10, ge=1)
    """Deterministic episodes per evaluation (after pretraining and after every epoch) on the
    imitator, true reward."""

    @field_validator("pretrain_lr", "map_lr")
    @classmethod
    def _schedule(cls, v: tuple[tuple[int, float], ...]) -> tuple[tuple[int, float], ...]:
        epochs = [e for e, _ in v]
        if not v or epochs[0] != 0 or epochs != sorted(set(epochs)):
            raise ValueError("a schedule is (epoch, rate) pairs starting at epoch 0, epochs increasing")
        if any(not (math.isfinite(lr) and lr > 0) for _, lr in v):
            raise ValueError("learning rates must be > 0")
        return v


class AcquisitionConfig(_Strict):
    """Acquiring demonstrations under a budget (appendix D.2; harness.acquisition)."""

    initial: int = Field(1, ge=1)
    """Demonstrations of each demonstrator to start with."""
    budget: int = Field(0, ge=0)
    """Further demonstrations to acquire, over all demonstrators."""
    mode: Literal["feasibility", "uniform"] = "feasibility"
    """Spend the budget in proportion to each demonstrator's estimated feasibility, or evenly."""
