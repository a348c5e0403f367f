"""Weighted state-only GAIL (GAIfO, Torabi et al. 2018) with feasibility-weighted expert pairs.

The discriminator (MLP, BCE with logits) gives each pair (s, s') a policy logit, labelling the
generator's pairs 1 and expert pairs 0; the generator's reward is a function of it
(``GaifoConfig.reward``; the paper's code: -log sigmoid(policy_logit) = -log(1 - P(expert))), applied in a VecEnv wrapper so the SB3 algorithm and
its rollout buffer stay untouched. Expert pairs for each discriminator update are resampled from
p_w (the paper's code), or drawn uniformly with w in the loss (an option). The loop runs in
iterations of ``batch_steps`` environment steps; after each the discriminator takes
``disc_updates`` Adam steps, and every ``eval_every`` iterations the generator is evaluated on the
imitator with the true reward.

On-policy generators (TRPO, PPO) train the discriminator on the iteration's rollout. The
off-policy one (SAC) trains it on pairs drawn from its replay buffer, and the buffer gives SAC
every sampled batch with rewards from the current discriminator (DAC, OPOLO). Options shared by
both (``GaifoConfig``): running observation normalisation (VecNormalize, its statistics also
standardising the discriminator's input), a gradient penalty, spectral norm or dropout in the
discriminator, and absorbing states at terminations (``AbsorbingState``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.save_util import load_from_zip_file, recursive_setattr
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper, VecNormalize
from torch import nn

from algos.config import GaifoConfig
from algos.demonstrations import SUCCESS_KEY, DemonstrationSet
from algos.feasibility import pair_probabilities
from algos.imitation import (
    CHECKPOINT_STATE,
    ImitationResult,
    OnEval,
    evaluate_into,
    has_checkpoint,
    read_state,
    recover_checkpoint,
    save_checkpoint,
)
from algos.nets import EnvFactory, mlp
from algos.rl import deterministic_act, make_algorithm
from algos.seeds import EVAL_SEED_OFFSET

CHECKPOINT_GENERATOR = "generator.zip"
CHECKPOINT_REPLAY = "replay.npz"
OFF_POLICY = {"sac"}


class AbsorbingState(gym.Wrapper):
    """Absorbing states at terminations (Kostrikov et al. 2019, DAC), for a Box observation.

    Observations get one more dimension, 0 for the env's states. When the env terminates, the
    step leads to the absorbing state (zeros, indicator 1) instead of ending the episode; one
    more step, absorbing to absorbing with reward 0, then ends it as a truncation, so the RL
    bootstraps from the absorbing state's value, which the discriminator's reward there decides.
    A truncation by the time limit passes through unchanged. The absorbing step's info carries
    the terminating step's success flag (``SUCCESS_KEY``), which evaluation reads off the last
    step of an episode.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        box = env.observation_space
        assert isinstance(box, spaces.Box) and len(box.shape) == 1
        self.observation_space = spaces.Box(np.append(box.low, 0.0), np.append(box.high, 1.0), dtype=np.float64)
        self._absorbed = False
        self._success: dict[str, Any] = {}

    @staticmethod
    def absorbing(obs_dim: int) -> np.ndarray:
        """The absorbing state of an env with ``obs_dim`` observation dimensions: (obs_dim + 1,)."""
        out = np.zeros(obs_dim + 1)
        out[-1] = 1.0
        return out

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        self._absorbed = False
        obs, info = self.env.reset(**kwargs)
        return np.append(obs, 0.0), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        dim = int(np.prod(self.observation_space.shape or (1,))) - 1
        if self._absorbed:
            return self.absorbing(dim), 0.0, False, True, {**self._success, "absorbing": True}
        obs, reward, terminated, truncated, info = self.env.step(action)
        if terminated:
            self._absorbed = True
            self._success = {SUCCESS_KEY: info[SUCCESS_KEY]} if SUCCESS_KEY in info else {}
            return self.absorbing(dim), float(reward), False, False, info
        return np.append(obs, 0.0), float(reward), False, truncated, info


@dataclass(frozen=True)
class ExpertPairs:
    """Expert transitions with their sampling probabilities. s, s_next: (M, obs_dim); p: (M,)."""

    s: np.ndarray
    s_next: np.ndarray
    p: np.ndarray

    @classmethod
    def from_demonstrations(
        cls, sets: list[DemonstrationSet], weights: list[np.ndarray], absorbing_horizon: int | None = None
    ) -> ExpertPairs:
        """Pairs of every trajectory of every set; weights[k]: (len(sets[k]),) per trajectory.

        ``absorbing_horizon``: the observations get AbsorbingState's indicator dimension, and a
        trajectory shorter than this (it terminated) leads into the absorbing state, then one
        absorbing-to-absorbing pair, as the imitator's own terminated episodes do."""
        trs = [tr for ds in sets for tr in ds.trajectories]
        w = np.concatenate([np.asarray(x, dtype=np.float64) for x in weights])
        if len(w) != len(trs):
            raise ValueError(f"{len(w)} weights for {len(trs)} trajectories")
        s_list, n_list = [], []
        for tr in trs:
            obs = tr.observations
            if absorbing_horizon is not None:
                obs = np.concatenate([obs, np.zeros((len(obs), 1))], axis=1)
                if len(tr) < absorbing_horizon:
                    absorbing = AbsorbingState.absorbing(tr.observations.shape[1])
                    obs = np.concatenate([obs[:-1], absorbing[None], absorbing[None]])
            s_list.append(obs[:-1])
            n_list.append(obs[1:])
        lengths = np.array([len(x) for x in s_list])
        return cls(np.concatenate(s_list), np.concatenate(n_list), pair_probabilities(w, lengths))


class Discriminator(nn.Module):
    """The discriminator: (s, s') -> ``policy_logit``, the logit of 'generated by the policy'
    (positive: the policy's; P(expert) = sigmoid(-policy_logit)). Not the feasibility score D of
    stage 1.

    ``normalize``: applied to s and s' (numpy, (n, obs_dim)) before the network; the trainer sets
    it to its observation normalisation, so the discriminator sees what the policy sees."""

    def __init__(
        self, obs_dim: int, hidden: tuple[int, ...], dropout: float = 0.0, spectral_norm: bool = False
    ) -> None:
        super().__init__()
        self.net = mlp([2 * obs_dim, *hidden, 1], dropout, spectral_norm)
        self.normalize: Callable[[np.ndarray], np.ndarray] | None = None
        self.mode_dependent = dropout > 0 or spectral_norm
        """Whether train and eval mode compute differently (dropout; spectral norm's power
        iteration runs in train mode only): ``reward`` switches to eval mode only then, since the
        switch walks every submodule and costs as much as the forward pass at a vector step."""

    def inputs(self, s: np.ndarray, s_next: np.ndarray) -> torch.Tensor:
        """The network's input for pairs (s, s'): (n, 2 obs_dim) float32."""
        if self.normalize is not None:
            s, s_next = self.normalize(s), self.normalize(s_next)
        return torch.as_tensor(np.concatenate([s, s_next], axis=-1), dtype=torch.float32)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x).squeeze(-1)

    @torch.no_grad()
    def reward(self, s: np.ndarray, s_next: np.ndarray, form: str = "gail") -> np.ndarray:
        """The generator's reward for pairs (s, s'): (n,) float32, large where a pair looks like an
        expert's. With p = P(expert) = sigmoid(-policy_logit): 'gail' -log(1 - p), 'log_d' log p,
        'airl' log p - log(1 - p)."""
        was_training = self.training
        if self.mode_dependent:
            self.eval()
        policy_logit = self(self.inputs(s, s_next))
        if self.mode_dependent:
            self.train(was_training)
        return reward_from_logit(policy_logit, form).numpy().astype(np.float32)


def reward_from_logit(policy_logit: torch.Tensor, form: str) -> torch.Tensor:
    """The generator's reward for pairs whose discriminator logit is ``policy_logit`` (the forms of
    ``Discriminator.reward``)."""
    if form == "gail":
        return -nn.functional.logsigmoid(policy_logit)
    if form == "log_d":
        return nn.functional.logsigmoid(-policy_logit)
    if form == "airl":
        return -policy_logit
    raise ValueError(f"unknown reward form {form!r} (known: gail, log_d, airl)")


def gradient_penalty(disc: Discriminator, gen: torch.Tensor, exp: torch.Tensor) -> torch.Tensor:
    """mean (||grad_x D(x)|| - 1)^2 at x drawn uniformly on the segments between paired generator
    and expert inputs (n, d) (WGAN-GP, Gulrajani et al. 2017; DAC's choice)."""
    eps = torch.rand(len(gen), 1)
    x = (eps * gen + (1 - eps) * exp).requires_grad_(True)
    (grad,) = torch.autograd.grad(disc(x).sum(), x, create_graph=True)
    return ((grad.norm(2, dim=1) - 1.0) ** 2).mean()


class DiscriminatorReward(VecEnvWrapper):
    """Replaces the reward with the discriminator's and records the generator's (s, s') pairs.

    The true reward is kept in ``info['true_reward']``; at an episode's end the pair uses SB3's
    ``terminal_observation``, not the next episode's first observation. ``record`` False keeps no
    pairs (an off-policy generator's replay buffer has them).
    """

    def __init__(
        self,
        venv: VecEnv,
        discriminator: Discriminator,
        form: str = "gail",
        record: bool = True,
    ) -> None:
        super().__init__(venv)
        self.discriminator = discriminator
        self.form = form
        self.record = record
        self._last: np.ndarray | None = None
        self.pairs_s: list[np.ndarray] = []
        self.pairs_next: list[np.ndarray] = []

    def reset(self) -> np.ndarray:
        obs = cast(np.ndarray, self.venv.reset())
        self._last = np.asarray(obs, dtype=np.float64).copy()
        return obs

    def step_wait(self):
        obs, true_reward, dones, infos = self.venv.step_wait()
        s_next = np.asarray(obs, dtype=np.float64).copy()
        for i, done in enumerate(dones):
            if done:
                s_next[i] = infos[i]["terminal_observation"]
            infos[i]["true_reward"] = float(true_reward[i])
        assert self._last is not None
        if self.record:
            self.pairs_s.append(self._last)
            self.pairs_next.append(s_next)
        reward = self.discriminator.reward(self._last, s_next, self.form)
        self._last = np.asarray(obs, dtype=np.float64).copy()
        return obs, reward, dones, infos

    def take_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        s, s_next = np.concatenate(self.pairs_s), np.concatenate(self.pairs_next)
        self.pairs_s, self.pairs_next = [], []
        return s, s_next


class DiscriminatorReplayBuffer(ReplayBuffer):
    """SB3's replay buffer (raw observations, as SB3 stores them beside a VecNormalize) whose
    every sampled batch carries the current discriminator's reward, not the one of when the
    transition was collected. ``reward_fn`` (raw s, raw s') -> (n,) is set by the trainer."""

    reward_fn: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None

    def add(
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """SB3's ``add``, with an absorbing-to-absorbing step (``AbsorbingState``) stored as exactly
        that: SB3 takes an episode's last next state from VecNormalize's normalised copy, clipped
        and in float32, and unnormalises it, which moves the absorbing state (zeros, indicator 1:
        far outside the running statistics, so clipped) elsewhere; the discriminator would then
        see the generator's ending unlike the expert pairs' and SAC bootstrap from a state it never
        trains on. Other episode ends are stored as SB3 stores them."""
        ends = [i for i, info in enumerate(infos) if done[i] and info.get("absorbing")]
        if ends:
            next_obs = np.array(next_obs, copy=True)
            for i in ends:
                next_obs[i] = AbsorbingState.absorbing(self.obs_shape[0] - 1)
        super().add(obs, next_obs, action, reward, done, infos)

    def _get_samples(self, batch_inds: np.ndarray, env: VecNormalize | None = None) -> ReplayBufferSamples:
        assert self.reward_fn is not None and not self.optimize_memory_usage
        env_indices = np.random.randint(0, high=self.n_envs, size=(len(batch_inds),))
        obs = self.observations[batch_inds, env_indices, :]
        next_obs = self.next_observations[batch_inds, env_indices, :]
        data = (
            self._normalize_obs(obs, env),
            self.actions[batch_inds, env_indices, :],
            self._normalize_obs(next_obs, env),
            (self.dones[batch_inds, env_indices] * (1 - self.timeouts[batch_inds, env_indices])).reshape(-1, 1),
            self.reward_fn(obs, next_obs).reshape(-1, 1),
        )
        return ReplayBufferSamples(*tuple(map(self.to_torch, data)))

    def sample_pairs(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """``n`` raw (s, s') pairs drawn uniformly from what the buffer holds: (n, obs_dim) each."""
        upper = self.buffer_size if self.full else self.pos
        idx, env_idx = rng.integers(upper, size=n), rng.integers(self.n_envs, size=n)
        return (
            self.observations[idx, env_idx].astype(np.float64),
            self.next_observations[idx, env_idx].astype(np.float64),
        )

    def latest_pairs(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The raw (s, s') pairs of the last ``n`` steps of every environment the buffer received,
        oldest first, fewer if it holds fewer: the current policy's own recent pairs, picked
        without random numbers. (m * n_envs, obs_dim) each. Called at an iteration's end (from the
        callback's step, which SB3 runs before it stores that step), they are the iteration's
        ``n`` vector steps shifted back by one: its last one not yet stored, the previous
        iteration's last one in its place."""
        filled = self.buffer_size if self.full else self.pos
        idx = (self.pos - np.arange(min(n, filled), 0, -1)) % self.buffer_size
        return (
            self.observations[idx].reshape(-1, self.obs_shape[0]).astype(np.float64),
            self.next_observations[idx].reshape(-1, self.obs_shape[0]).astype(np.float64),
        )

    _ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")

    def save_arrays(self, path: Path) -> None:
        """The filled part of the buffer, as plain arrays (no pickle)."""
        upper = self.buffer_size if self.full else self.pos
        np.savez(path, pos=self.pos, full=self.full, **{k: getattr(self, k)[:upper] for k in self._ARRAYS})

    def load_arrays(self, path: Path) -> None:
        """Put back what ``save_arrays`` wrote. A buffer of the saved capacity gets the rows where
        they were; one of another capacity (a trial that ``extends`` a shorter one: the budget
        bounds the capacity) gets them in the order they came, the newest that fit first at the
        start, and holds only those: sampling never reaches an unwritten row."""
        with np.load(path) as f:
            saved = {k: f[k] for k in self._ARRAYS}
            pos, full = int(f["pos"]), bool(f["full"])
        n = len(saved["observations"])
        if n == self.buffer_size:
            for k in self._ARRAYS:
                getattr(self, k)[:] = saved[k]
            self.pos, self.full = pos, full
            return
        order = np.roll(np.arange(n), -pos) if full else np.arange(n)  # oldest first
        keep = order[-self.buffer_size :]
        for k in self._ARRAYS:
            getattr(self, k)[: len(keep)] = saved[k][keep]
        self.pos, self.full = len(keep) % self.buffer_size, len(keep) == self.buffer_size


def _replay(model: BaseAlgorithm) -> DiscriminatorReplayBuffer:
    """An off-policy generator's replay buffer (``make_algorithm`` gave it this class)."""
    return cast(DiscriminatorReplayBuffer, cast(OffPolicyAlgorithm, model).replay_buffer)


def step_factor(steps_taken: int, budget: int, decay: float) -> float:
    """The generator's step size under ``GaifoConfig.step_decay``, as a fraction of its setting:
    1 until the last ``decay`` of ``budget``, then linearly down to 0 at ``budget``."""
    if decay <= 0:
        return 1.0
    return float(min(1.0, max(0.0, (budget - steps_taken) / (decay * budget))))


class ScaledRate:
    """A learning rate times a factor that the trainer sets (an SB3 schedule that pickles with the
    model's saved data)."""

    def __init__(self, rate: float) -> None:
        self.rate = rate
        self.factor = 1.0

    def __call__(self, _progress_remaining: float) -> float:
        return self.rate * self.factor


class _GaifoCallback(BaseCallback):
    """Ends an iteration after each on-policy rollout, or every ``batch_steps`` environment steps
    off-policy: the discriminator trains, and every ``eval_every`` iterations the policy is
    evaluated (and checkpointed) once the RL update that iteration's steps feed has run, at the
    start of the next rollout (SB3 updates the policy between two rollouts), or at the end of
    ``learn`` for the last one. So an evaluation at step N is of the policy trained on N steps,
    the last one is of the policy ``learn`` returns, and a checkpoint holds no rollout whose
    update is still to come."""

    def __init__(self, trainer: WeightedGaifo, on_eval: OnEval | None) -> None:
        super().__init__()
        self.trainer = trainer
        self.on_eval = on_eval
        self.eval_due = False

    def _on_step(self) -> bool:
        t = self.trainer
        if t.off_policy:
            t.decay_step()
            if self.num_timesteps // t.config.batch_steps > t.iteration:
                self._end_iteration()
        return True

    def _on_rollout_end(self) -> None:
        if not self.trainer.off_policy:
            self.trainer.decay_step()  # before the update this rollout feeds
            self._end_iteration()

    def _on_rollout_start(self) -> None:
        if self.eval_due:
            self.eval_due = False
            self.trainer.record_eval(self.num_timesteps, self.on_eval)

    def _end_iteration(self) -> None:
        t = self.trainer
        t.result.disc_loss.append(t.update_discriminator())
        t.iteration += 1
        self.eval_due = self.eval_due or t.iteration % t.config.eval_every == 0


def _numpy_state_to_tensors(state: tuple[Any, ...]) -> dict[str, Any]:
    """numpy's legacy global random state as tensors and plain values (torch's weights_only reads it)."""
    name, keys, pos, has_gauss, cached = state
    return {"name": name, "keys": torch.from_numpy(keys.astype(np.int64)), "pos": pos, "gauss": (has_gauss, cached)}


def _numpy_state_from_tensors(saved: dict[str, Any]) -> tuple[Any, ...]:
    has_gauss, cached = saved["gauss"]
    return (saved["name"], saved["keys"].numpy().astype(np.uint32), int(saved["pos"]), int(has_gauss), float(cached))


class WeightedGaifo:
    """GAIfO on the imitator from expert pairs with sampling probabilities p_w.

    The generator's env stack: the imitator (in ``AbsorbingState`` if ``config.absorbing``),
    vectorised, the discriminator's reward, then ``VecNormalize`` (observations only) if
    ``config.normalize``. ``expert`` must then have the indicator dimension too
    (``ExpertPairs.from_demonstrations(..., absorbing_horizon=...)``).
    """

    def __init__(
        self,
        make_imitator: EnvFactory,
        expert: ExpertPairs,
        config: GaifoConfig,
        seed: int,
        checkpoint_dir: Path | None = None,
    ) -> None:
        """``checkpoint_dir``: after every evaluation the generator, the discriminator, their
        optimisers, the normalisation statistics, an off-policy generator's replay buffer, the
        random states and the curve are saved there (replacing the last), and an existing
        checkpoint there is resumed from."""
        self.make_imitator = (lambda: AbsorbingState(make_imitator())) if config.absorbing else make_imitator
        self.checkpoint_dir = Path(checkpoint_dir) if checkpoint_dir else None
        self.iteration = 0
        self.expert = expert
        self.config = config
        self.seed = seed
        self.off_policy = config.generator in OFF_POLICY
        self._diagnostic_sums: dict[str, float] = {}
        self._diagnostic_count = 0
        self.rng = np.random.default_rng(seed)
        torch.manual_seed(seed)
        obs_dim = expert.s.shape[1]
        self.discriminator = Discriminator(obs_dim, config.disc_hidden, config.disc_dropout, config.disc_spectral_norm)
        self.disc_opt = torch.optim.Adam(self.discriminator.parameters(), lr=config.disc_lr)
        venv = DummyVecEnv([self.make_imitator for _ in range(config.n_envs)])
        if venv.observation_space.shape != (obs_dim,):
            raise ValueError(
                f"expert pairs have {obs_dim} observation dimensions, the imitator's env {venv.observation_space.shape}"
            )
        venv.seed(seed)
        self.reward_env = DiscriminatorReward(venv, self.discriminator, config.reward, record=not self.off_policy)
        self.venv: VecEnv = self.reward_env
        self.vecnorm: VecNormalize | None = None
        if config.normalize:
            self.vecnorm = VecNormalize(self.reward_env, norm_obs=True, norm_reward=False, gamma=config.rl_gamma)
            self.venv = self.vecnorm
            self.discriminator.normalize = self._normalize
        self.model = self._make_model()
        self.result = ImitationResult()
        if self.checkpoint_dir and has_checkpoint(self.checkpoint_dir):
            recover_checkpoint(self.checkpoint_dir)  # killed between save's two renames
            self.restore(self.checkpoint_dir)

    def _normalize(self, obs: np.ndarray) -> np.ndarray:
        """Observations standardised by the current running statistics (never updates them)."""
        assert self.vecnorm is not None
        return cast(np.ndarray, self.vecnorm.normalize_obs(obs))

    def _make_model(self) -> BaseAlgorithm:
        c = self.config
        buffer = DiscriminatorReplayBuffer if self.off_policy else None
        model = make_algorithm(c.generator, self.venv, c, self.seed, c.ppo, c.sac, c.activation, buffer)
        self._attach_buffer(model)
        self._max_kl = getattr(model, "target_kl", None) if c.generator == "trpo" else None
        if c.step_decay > 0 and c.generator != "trpo":
            model.lr_schedule = ScaledRate(c.learning_rate)
        return model

    def decay_step(self) -> None:
        """Set the generator's step size for the environment steps taken (``step_decay``)."""
        c = self.config
        if c.step_decay <= 0:
            return
        factor = step_factor(self.model.num_timesteps, c.steps, c.step_decay)
        if self._max_kl is not None:
            cast(Any, self.model).target_kl = self._max_kl * (factor**2 if c.step_decay_of == "length" else factor)
        else:
            cast(ScaledRate, self.model.lr_schedule).factor = factor

    def _attach_buffer(self, model: BaseAlgorithm) -> None:
        if self.off_policy:
            form = self.config.reward
            _replay(model).reward_fn = lambda s, s_next: self.discriminator.reward(s, s_next, form)

    # checkpoints -----------------------------------------------------------------------------
    def save(self, path: Path) -> None:
        """Write a checkpoint folder atomically (a crash leaves the previous one whole)."""
        save_checkpoint(Path(path), self._write_checkpoint)

    def _write_checkpoint(self, folder: Path) -> None:
        self.model.save(folder / CHECKPOINT_GENERATOR)
        if self.off_policy:
            _replay(self.model).save_arrays(folder / CHECKPOINT_REPLAY)
        rms = cast(RunningMeanStd, self.vecnorm.obs_rms) if self.vecnorm is not None else None
        torch.save(
            {
                "discriminator": self.discriminator.state_dict(),
                "disc_opt": self.disc_opt.state_dict(),
                "obs_rms": None
                if rms is None
                else {"mean": torch.from_numpy(rms.mean), "var": torch.from_numpy(rms.var), "count": float(rms.count)},
                "rng": self.rng.bit_generator.state,
                "torch_rng": torch.get_rng_state(),
                "numpy_global_rng": _numpy_state_to_tensors(cast(tuple[Any, ...], np.random.get_state())),
                "iteration": self.iteration,
                "curve": self.result.curve,
                "success": self.result.success,
                "training": self.result.training,
                "disc_loss": self.result.disc_loss,
                "num_timesteps": self.model.num_timesteps,
            },
            folder / CHECKPOINT_STATE,
        )

    def restore(self, path: Path) -> None:
        """Continue from a checkpoint folder written by ``save``. Nothing in it is unpickled: the
        state is read with torch's weights_only, and the generator's parameters go into this
        trainer's own freshly built model (SB3's set_parameters reads only its tensors)."""
        path = Path(path)
        state = read_state(path)
        self.model.set_parameters(str(path / CHECKPOINT_GENERATOR), exact_match=True, device="cpu")
        _, _, variables = load_from_zip_file(str(path / CHECKPOINT_GENERATOR), device="cpu", load_data=False)
        for name, value in (variables or {}).items():  # SAC's log_ent_coef: not part of set_parameters
            recursive_setattr(self.model, f"{name}.data", value.data)
        if self.off_policy:
            _replay(self.model).load_arrays(path / CHECKPOINT_REPLAY)
            self._attach_buffer(self.model)
        if self.vecnorm is not None:
            rms, live = state["obs_rms"], cast(RunningMeanStd, self.vecnorm.obs_rms)
            live.mean, live.var, live.count = rms["mean"].numpy(), rms["var"].numpy(), rms["count"]
        self.discriminator.load_state_dict(state["discriminator"])
        self.disc_opt.load_state_dict(state["disc_opt"])
        self.rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
        np.random.set_state(_numpy_state_from_tensors(state["numpy_global_rng"]))
        self.iteration = int(state["iteration"])
        self.result = ImitationResult(
            [tuple(c) for c in state["curve"]],
            list(state["disc_loss"]),
            [tuple(c) for c in state.get("success", [])],
            [(int(steps), dict(values)) for steps, values in state.get("training", [])],
        )
        self.model.num_timesteps = int(state["num_timesteps"])
        # SAC's warm-up acts with the action space's sampler, which the fresh model seeded as at
        # step 0: reseeded by the step, a resumed warm-up does not repeat the actions it took
        self.model.action_space.seed(self.seed + self.model.num_timesteps)

    def expert_batch(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``n`` expert pairs for one discriminator step and their loss weights: resampled from
        p_w (weights 1), or drawn uniformly with importance weights p_w * M (mean 1 under p_w
        uniform). (n, obs_dim), (n, obs_dim), (n,)."""
        e = self.expert
        if self.config.expert_sampling == "resample":
            idx = self.rng.choice(len(e.p), size=n, p=e.p)
            return e.s[idx], e.s_next[idx], np.ones(n)
        idx = self.rng.integers(len(e.p), size=n)
        w = e.p[idx] * len(e.p)
        return e.s[idx], e.s_next[idx], w

    def generator_batch(self) -> tuple[np.ndarray, np.ndarray]:
        """The generator's pairs one discriminator step sees: on-policy the iteration's rollout
        (all of it, each step), off-policy ``disc_batch`` pairs from the replay buffer."""
        if self.off_policy:
            return _replay(self.model).sample_pairs(self.config.disc_batch, self.rng)
        return self.reward_env.take_pairs()

    def update_discriminator(self) -> float:
        """``disc_updates`` Adam steps on generator pairs (label 1) vs expert pairs (label 0)."""
        c = self.config
        rollout = None if self.off_policy else self.generator_batch()
        bce = nn.functional.binary_cross_entropy_with_logits
        d = self.discriminator
        d.train()
        loss_value = 0.0
        for _ in range(c.disc_updates):
            s, s_next = self.generator_batch() if rollout is None else rollout
            es, es_next, ew = self.expert_batch(len(s))
            x_gen, x_exp = d.inputs(s, s_next), d.inputs(es, es_next)
            gen_logit, exp_logit = d(x_gen), d(x_exp)  # policy logits: label 1 the generator's, 0 the expert's
            exp_loss = bce(exp_logit, torch.zeros_like(exp_logit), reduction="none")
            loss = (
                bce(gen_logit, torch.ones_like(gen_logit))
                + (exp_loss * torch.as_tensor(ew, dtype=torch.float32)).mean()
            )
            if c.disc_gradient_penalty > 0:
                loss = loss + c.disc_gradient_penalty * gradient_penalty(d, x_gen, x_exp)
            self.disc_opt.zero_grad()
            loss.backward()
            self.disc_opt.step()
            loss_value = float(loss.item())
        d.eval()
        recent_logit = None
        if self.off_policy:  # the iteration's own pairs, which the buffer's sample mostly misses
            with torch.no_grad():
                recent_logit = d(d.inputs(*_replay(self.model).latest_pairs(c.batch_steps // c.n_envs)))
        self._add_diagnostics(loss_value, gen_logit.detach(), exp_logit.detach(), recent_logit)
        return loss_value

    def _add_diagnostics(
        self, loss: float, gen_logit: torch.Tensor, exp_logit: torch.Tensor, recent_logit: torch.Tensor | None
    ) -> None:
        """Add one iteration's discriminator statistics, from its last step's batches (before that
        step's update, in training mode: with dropout where it has any), to the means
        ``training_diagnostics`` gives. The generator's batch is the iteration's rollout on-policy
        and pairs from the replay buffer off-policy; off-policy ``recent_logit`` are the updated
        discriminator's logits (evaluation mode) on the iteration's own ``batch_steps`` pairs, the
        newest in the buffer. Computed without random numbers, so training runs as without them."""
        values = {
            "disc_loss": loss,
            # P(generator) the discriminator gives the generator's pairs and the expert pairs
            "disc_p_generator_on_generator": float(torch.sigmoid(gen_logit).mean()),
            "disc_p_generator_on_expert": float(torch.sigmoid(exp_logit).mean()),
            "disc_accuracy": 0.5 * float((gen_logit > 0).float().mean() + (exp_logit < 0).float().mean()),
            "reward_generator": float(reward_from_logit(gen_logit, self.config.reward).mean()),
            "reward_expert": float(reward_from_logit(exp_logit, self.config.reward).mean()),
        }
        if recent_logit is not None:
            values["disc_p_generator_on_recent"] = float(torch.sigmoid(recent_logit).mean())
            values["reward_recent"] = float(reward_from_logit(recent_logit, self.config.reward).mean())
        for name, value in values.items():
            self._diagnostic_sums[name] = self._diagnostic_sums.get(name, 0.0) + value
        self._diagnostic_count += 1

    def training_diagnostics(self) -> dict[str, float]:
        """The discriminator's statistics averaged over the iterations since the last call (and
        reset): its loss, the mean P(generator) it gives the generator's pairs and the expert pairs
        (``disc_p_generator_on_*``: near 1 and 0 when it tells them apart at will, both near 0.5
        when it cannot), its accuracy at threshold 0.5, and the mean reward of each under the
        configured form. Off-policy also ``disc_p_generator_on_recent`` and ``reward_recent``: the
        same on each iteration's own pairs (the current policy's), where the buffer's sample is
        mostly older policies'. A generator that collapses shows its reward falling while the
        discriminator's accuracy climbs. Empty before the first iteration."""
        n = self._diagnostic_count
        out = {name: total / n for name, total in self._diagnostic_sums.items()} if n else {}
        self._diagnostic_sums, self._diagnostic_count = {}, 0
        return out

    def record_eval(self, steps: int, on_eval: OnEval | None = None) -> float:
        """Evaluate the generator (``GaifoConfig.eval_episodes`` deterministic episodes, frozen
        normalisation), record it, checkpoint, then call ``on_eval``; returns the expected return."""
        prep = self._normalize if self.vecnorm is not None else (lambda obs: obs)
        policy_act = deterministic_act(self.model.policy)  # = the model's deterministic predict
        ck = self.checkpoint_dir
        training = self.training_diagnostics()
        return evaluate_into(
            self.result,
            steps,
            lambda obs: policy_act(prep(obs)),
            self.make_imitator,
            self.config.eval_episodes,
            EVAL_SEED_OFFSET + self.seed,
            (lambda: self.save(ck)) if ck else None,
            on_eval,
            training,
        )

    def learn(self, steps: int | None = None, on_eval: OnEval | None = None) -> ImitationResult:
        """Train until ``steps`` (default: the config's) environment steps in all, resumed ones
        included; returns the curve."""
        total = self.config.steps if steps is None else steps
        first = not self.result.curve
        if first:
            self.record_eval(0, on_eval)
        remaining = total - self.model.num_timesteps
        if remaining <= 0:
            return self.result
        self.model.learn(total_timesteps=remaining, callback=_GaifoCallback(self, on_eval), reset_num_timesteps=first)
        if self.result.curve[-1][0] != self.model.num_timesteps:
            self.record_eval(self.model.num_timesteps, on_eval)
        return self.result
