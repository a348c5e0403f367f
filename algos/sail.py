"""The SAIL baseline: State Alignment-based Imitation Learning (Liu, Ling, Mu, Su, ICLR 2020).

Written from the paper and the authors' code (its transfer mode, for demonstrators whose dynamics
differ from the imitator's); every number is a field of ``SailConfig`` with the code's default.

1. Observations are standardised by the demonstrations' mean and std (fitted once, frozen) and
   clipped; every network sees them so.
2. Pretraining: a beta-VAE f predicts s_{t+1} from s_t on the demonstrations (MSE plus beta KL);
   a policy is behaviour-cloned on the demonstrations' own actions, run in the imitator for
   ``warmup_steps``, and an inverse dynamics model g(s, s') -> a (residual blocks) is fitted on
   those imitator transitions; the policy's mean is then cloned onto the prior's action
   g(s, f(s)) at the demonstrations' states (local alignment: go where the demonstrations would
   go next, in the imitator's own dynamics).
3. RL, iterations of ``batch_steps``: the reward is global alignment, r = scale (phi(s') -
   E_demonstrations phi(s)) with phi a Wasserstein critic (gradient penalty) between the
   demonstrations' states and the imitator's; the policy loss is lambda_2 (-sum log sigma) + sum
   sigma^2 + mean (g(s, f(s)) - mu(s))^2 + lambda_1 L_PPO (the KL to the prior up to scale, and
   the clipped surrogate; the policy learns only after ``freeze_policy_iterations``); GAE
   advantages, a value function with L2; the inverse model keeps learning on each iteration's
   transitions, the VAE is frozen.

Weights: every demonstration state enters the losses (VAE, cloning, prior, critic) with its p_w,
so uniform weights give the method as published (the ``sail`` method) and any other method's
weights give a feasibility-weighted SAIL. Departures from the code, each a correction: a time
limit bootstraps from V(s') (the code reads the next episode's first state there), and
evaluation is separate from training (deterministic episodes on the true reward, as every
method here).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, cast

import numpy as np
import torch
from torch import nn

from algos.config import SailConfig
from algos.demonstrations import DemonstrationSet
from algos.feasibility import demonstration_transitions
from algos.goal_vae import GoalVaeNet, kl_to_unit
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
from algos.seeds import EVAL_SEED_OFFSET, SAIL_ROLLOUT_SEED_OFFSET


class InverseModel(nn.Module):
    """g(s, s') -> a: (s, s') -> width, ReLU, then blocks h <- relu(h + relu(W h)), -> a."""

    def __init__(self, obs_dim: int, act_dim: int, width: int, blocks: int) -> None:
        super().__init__()
        self.first = nn.Linear(2 * obs_dim, width)
        self.blocks = nn.ModuleList(nn.Linear(width, width) for _ in range(blocks))
        self.last = nn.Linear(width, act_dim)

    def forward(self, s: torch.Tensor, s_next: torch.Tensor) -> torch.Tensor:
        h = torch.relu(self.first(torch.cat([s, s_next], dim=-1)))
        for block in self.blocks:
            h = torch.relu(h + torch.relu(block(h)))
        return cast(torch.Tensor, self.last(h))


class GaussianPolicy(nn.Module):
    """A tanh MLP mean (its last layer scaled by 0.1 at init) and a state-independent log std."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...], log_std: float) -> None:
        super().__init__()
        self.mean = mlp([obs_dim, *hidden, act_dim])
        last = cast(nn.Linear, self.mean[-1])
        with torch.no_grad():
            last.weight.mul_(0.1)
            last.bias.zero_()
        self.log_std = nn.Parameter(torch.full((act_dim,), float(log_std)))

    def log_prob(self, s: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        return cast(torch.Tensor, torch.distributions.Normal(self.mean(s), self.log_std.exp()).log_prob(a).sum(-1))


def _critic(obs_dim: int, hidden: tuple[int, ...]) -> nn.Sequential:
    net = mlp([obs_dim, *hidden, 1], activation=nn.ReLU)
    last = cast(nn.Linear, net[-1])
    with torch.no_grad():
        last.weight.mul_(0.1)
        last.bias.zero_()
    return net


def _weighted_mean(x: torch.Tensor, w: torch.Tensor | None) -> torch.Tensor:
    """Mean over the batch of per-sample losses x (n,), each with weight w (mean 1 under p_w)."""
    return x.mean() if w is None else (x * w).mean()


class Sail:
    """SAIL on the imitator from weighted demonstrations (the module's docstring).

    ``checkpoint_dir``: after every evaluation all networks, their optimisers, the random states
    and the curve are saved there (tensors and plain values only), and an existing checkpoint
    there is resumed from. The observation normalisation is not saved: it is computed again from
    the demonstrations and their weights, so a resume with other weights meets another one.
    """

    def __init__(
        self,
        make_imitator: EnvFactory,
        demos: list[DemonstrationSet],
        weights: list[np.ndarray],
        config: SailConfig,
        seed: int,
        checkpoint_dir: Path | None = None,
    ) -> None:
        self.make_imitator = make_imitator
        self.config = c = config
        self.seed = seed
        self.checkpoint_dir = Path(checkpoint_dir) if checkpoint_dir else None
        trs, p = demonstration_transitions(demos, weights)
        s = np.concatenate([tr.observations[:-1] for tr in trs])
        self.mean = (p[:, None] * s).sum(0)
        self.std = np.sqrt((p[:, None] * (s - self.mean) ** 2).sum(0))
        self.std[self.std < 1e-8] = 1.0
        keep = p > 0  # states of weight 0 would only cost compute
        self.p = torch.as_tensor(p[keep] / p[keep].sum(), dtype=torch.float32)
        self.loss_w = self.p * len(self.p)
        self.exp_s = self._tensor(s[keep])
        self.exp_next = self._tensor(np.concatenate([tr.observations[1:] for tr in trs])[keep])
        self.exp_a = torch.as_tensor(np.concatenate([tr.actions for tr in trs])[keep], dtype=torch.float32)
        self.env = make_imitator()
        space = self.env.action_space
        self.low, self.high = np.asarray(space.low), np.asarray(space.high)  # type: ignore[attr-defined]
        obs_dim, act_dim = s.shape[1], self.exp_a.shape[1]
        torch.manual_seed(seed)
        self.gen = torch.Generator().manual_seed(seed)
        self.vae = GoalVaeNet(obs_dim, c.vae_latent, c.vae_hidden)
        self.inverse = InverseModel(obs_dim, act_dim, c.inverse_width, c.inverse_blocks)
        self.policy = GaussianPolicy(obs_dim, act_dim, c.policy_hidden, c.log_std_init)
        self.value = mlp([obs_dim, *c.value_hidden, 1])
        self.critic = _critic(obs_dim, c.critic_hidden)
        self.model_opt = torch.optim.Adam([*self.vae.parameters(), *self.inverse.parameters()], lr=c.model_lr)
        self.policy_opt = torch.optim.Adam(self.policy.parameters(), lr=c.policy_lr)
        self.value_opt = torch.optim.Adam(self.value.parameters(), lr=c.value_lr)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=c.critic_lr, betas=c.critic_betas)
        self.pretrained = False
        self.iteration = 0
        self.steps = 0
        self.episodes = 0
        self.result = ImitationResult()
        if self.checkpoint_dir and has_checkpoint(self.checkpoint_dir):
            recover_checkpoint(self.checkpoint_dir)
            self.restore(self.checkpoint_dir)

    def _tensor(self, obs: np.ndarray) -> torch.Tensor:
        """Observations standardised and clipped, as every network sees them."""
        z = (np.asarray(obs, dtype=np.float64) - self.mean) / self.std
        return torch.as_tensor(
            np.clip(z, -self.config.observation_clip, self.config.observation_clip), dtype=torch.float32
        )

    # the policy ------------------------------------------------------------------------------
    def act(self, obs: np.ndarray) -> np.ndarray:
        """The deterministic action (the policy's mean), for evaluation."""
        with torch.no_grad():
            mean = self.policy.mean(self._tensor(obs)[None])[0].double().numpy()
        return np.clip(mean, self.low, self.high)

    def prior(self, s: torch.Tensor) -> torch.Tensor:
        """The prior's action g(s, f(s)): where the demonstrations would go next, in the imitator's dynamics."""
        with torch.no_grad():
            return self.inverse(s, self.vae.predict(s))

    # pieces ----------------------------------------------------------------------------------
    def _batches(self, n: int, size: int) -> list[torch.Tensor]:
        order = torch.randperm(n, generator=self.gen)
        return [order[i : i + size] for i in range(0, n, size)]

    def _fit(
        self, loss_of: Any, n: int, epochs: int, size: int, opt: torch.optim.Optimizer, halve: bool = False
    ) -> None:
        for epoch in range(epochs):
            for idx in self._batches(n, size):
                loss = loss_of(idx)
                opt.zero_grad()
                loss.backward()
                opt.step()
            if halve and (epoch + 1) % self.config.lr_halving_every == 0:
                for group in opt.param_groups:
                    group["lr"] /= 2.0

    def _collect(self, steps: int, sample: bool) -> dict[str, torch.Tensor]:
        """Whole episodes of the policy in the imitator until ``steps`` or more: normalised s, s',
        raw actions, log-probs, and whether each step terminated or was cut (a time limit)."""
        rows: dict[str, list[Any]] = {k: [] for k in ("s", "s_next", "a", "terminated", "end")}
        n = 0
        while n < steps:
            obs, _ = self.env.reset(seed=SAIL_ROLLOUT_SEED_OFFSET + self.seed + self.episodes)
            self.episodes += 1
            done = False
            while not done:
                s = self._tensor(obs)
                with torch.no_grad():
                    mean = self.policy.mean(s[None])[0]
                    a = (
                        mean + torch.randn(mean.shape, generator=self.gen) * self.policy.log_std.exp()
                        if sample
                        else mean
                    )
                obs, _, terminated, truncated, _ = self.env.step(np.clip(a.double().numpy(), self.low, self.high))
                done = terminated or truncated
                for k, v in (
                    ("s", s),
                    ("s_next", self._tensor(obs)),
                    ("a", a),
                    ("terminated", terminated),
                    ("end", done),
                ):
                    rows[k].append(v)
                n += 1
        return {
            "s": torch.stack(rows["s"]),
            "s_next": torch.stack(rows["s_next"]),
            "a": torch.stack(rows["a"]).float(),
            "terminated": torch.tensor(rows["terminated"], dtype=torch.float32),
            "end": torch.tensor(rows["end"], dtype=torch.float32),
        }

    def _fit_inverse(self, batch: dict[str, torch.Tensor], epochs: int, halve: bool) -> None:
        def loss(idx: torch.Tensor) -> torch.Tensor:
            return nn.functional.mse_loss(self.inverse(batch["s"][idx], batch["s_next"][idx]), batch["a"][idx])

        self._fit(loss, len(batch["s"]), epochs, self.config.model_batch, self.model_opt, halve)

    def pretrain(self) -> None:
        """The VAE, the warm-up policy and its rollouts, the inverse model, the prior's cloning."""
        c = self.config

        def vae_loss(idx: torch.Tensor) -> torch.Tensor:
            decoded, mu, std = self.vae(self.exp_s[idx])
            err = ((decoded - self.exp_next[idx]) ** 2).mean(-1)
            return _weighted_mean(err, self.loss_w[idx]) + c.vae_beta * kl_to_unit(mu, std)

        self._fit(vae_loss, len(self.exp_s), c.pretrain_epochs, c.model_batch, self.model_opt, halve=True)
        for group in self.model_opt.param_groups:  # the inverse model starts from the same rate
            group["lr"] = c.model_lr

        def clone_onto(target: torch.Tensor) -> Any:
            return lambda idx: _weighted_mean(
                ((self.policy.mean(self.exp_s[idx]) - target[idx]) ** 2).mean(-1), self.loss_w[idx]
            )

        self._fit(clone_onto(self.exp_a), len(self.exp_s), c.bc_warmup_epochs, 256, self.policy_opt)
        if c.warmup_steps > 0:
            warmup = self._collect(c.warmup_steps, sample=True)
            self.steps += len(warmup["s"])
            self._fit_inverse(warmup, c.pretrain_epochs, halve=True)
        self._fit(clone_onto(self.prior(self.exp_s)), len(self.exp_s), c.prior_epochs, c.model_batch, self.policy_opt)
        self.pretrained = True

    def critic_reward(self, s_next: torch.Tensor) -> torch.Tensor:
        """scale (phi(s') - E_p phi(demonstration state))."""
        with torch.no_grad():
            expert = (self.critic(self.exp_s)[:, 0] * self.p).sum()
            return self.config.reward_scale * (self.critic(s_next)[:, 0] - expert)

    def _advantages(self, batch: dict[str, torch.Tensor], rewards: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        c = self.config
        with torch.no_grad():
            v, v_next = self.value(batch["s"])[:, 0], self.value(batch["s_next"])[:, 0]
        adv = torch.zeros_like(rewards)
        last = torch.tensor(0.0)
        for t in reversed(range(len(rewards))):
            bootstrap = (1.0 - batch["terminated"][t]) * v_next[t]
            delta = rewards[t] + c.gamma * bootstrap - v[t]
            last = delta + c.gamma * c.gae_lambda * (1.0 - batch["end"][t]) * last
            adv[t] = last
        returns = adv + v
        return (adv - adv.mean()) / (adv.std() + 1e-8), returns

    def rl_iteration(self) -> None:
        c = self.config
        batch = self._collect(c.batch_steps, sample=c.rollout_action == "sample")
        self.steps += len(batch["s"])
        rewards = self.critic_reward(batch["s_next"])
        adv, returns = self._advantages(batch, rewards)
        with torch.no_grad():
            old_logp = self.policy.log_prob(batch["s"], batch["a"])
            prior = self.prior(batch["s"])
        learn_policy = self.iteration >= c.freeze_policy_iterations
        for _ in range(c.epochs):
            for idx in self._batches(len(adv), c.minibatch):
                s = batch["s"][idx]
                for _ in range(c.value_steps):
                    value_loss = ((self.value(s)[:, 0] - returns[idx]) ** 2).mean()
                    value_loss = value_loss + c.value_l2 * sum((q**2).sum() for q in self.value.parameters())
                    self.value_opt.zero_grad()
                    value_loss.backward()
                    nn.utils.clip_grad_norm_(self.value.parameters(), c.grad_clip)
                    self.value_opt.step()
                if not learn_policy:
                    continue
                ratio = torch.exp(self.policy.log_prob(s, batch["a"][idx]) - old_logp[idx])
                surrogate = -torch.min(ratio * adv[idx], torch.clamp(ratio, 1 - c.clip, 1 + c.clip) * adv[idx]).mean()
                sigma = self.policy.log_std.exp().expand(len(idx), -1)
                alignment = -c.log_std_weight * torch.log(sigma).sum() + (sigma**2).sum()
                alignment = alignment + ((prior[idx] - self.policy.mean(s)) ** 2).mean()
                loss = alignment + c.ppo_weight * surrogate
                self.policy_opt.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(self.policy.parameters(), c.grad_clip)
                self.policy_opt.step()
        self._fit_inverse(batch, c.inverse_epochs, halve=False)
        self._train_critic(batch["s"])
        self.iteration += 1

    def _train_critic(self, fake: torch.Tensor) -> None:
        c = self.config
        for _ in range(c.critic_steps):
            if c.critic_batch is None:
                real, real_w = self.exp_s, self.loss_w
            else:
                idx = torch.multinomial(self.p, c.critic_batch, replacement=True, generator=self.gen)
                real, real_w = self.exp_s[idx], None
            loss = -_weighted_mean(self.critic(real)[:, 0], real_w) + self.critic(fake)[:, 0].mean()
            if c.critic_gradient_penalty > 0:
                pick = torch.multinomial(self.p, len(fake), replacement=True, generator=self.gen)
                eps = torch.rand(len(fake), 1, generator=self.gen)
                x = (eps * fake + (1 - eps) * self.exp_s[pick]).requires_grad_(True)
                (grad,) = torch.autograd.grad(self.critic(x).sum(), x, create_graph=True)
                loss = loss + c.critic_gradient_penalty * ((grad.norm(dim=1) - 1.0) ** 2).mean()
            self.critic_opt.zero_grad()
            loss.backward()
            self.critic_opt.step()

    # the loop ----------------------------------------------------------------------------------
    def record_eval(self, on_eval: OnEval | None = None) -> float:
        ck = self.checkpoint_dir
        save = (lambda: save_checkpoint(ck, self._write_checkpoint)) if ck else None
        c = self.config
        return evaluate_into(
            self.result,
            self.steps,
            self.act,
            self.make_imitator,
            c.eval_episodes,
            EVAL_SEED_OFFSET + self.seed,
            save,
            on_eval,
        )

    def learn(self, on_eval: OnEval | None = None) -> ImitationResult:
        """Pretrain, then RL until ``config.steps`` environment steps (warm-up included), evaluating
        at step 0, after pretraining, every ``eval_every`` iterations and at the end."""
        c = self.config
        if not self.result.curve:
            self.record_eval(on_eval)
        if not self.pretrained:
            self.pretrain()
            self.record_eval(on_eval)
        while self.steps < c.steps:
            self.rl_iteration()
            if self.iteration % c.eval_every == 0 or self.steps >= c.steps:
                self.record_eval(on_eval)
        self.env.close()
        return self.result

    # checkpoints -----------------------------------------------------------------------------
    _NETS = ("vae", "inverse", "policy", "value", "critic", "model_opt", "policy_opt", "value_opt", "critic_opt")

    def _write_checkpoint(self, folder: Path) -> None:
        torch.save(
            {
                **{k: getattr(self, k).state_dict() for k in self._NETS},
                "gen": self.gen.get_state(),
                "torch_rng": torch.get_rng_state(),
                "counters": [int(self.pretrained), self.iteration, self.steps, self.episodes],
                "curve": self.result.curve,
                "success": self.result.success,
            },
            folder / CHECKPOINT_STATE,
        )

    def restore(self, path: Path) -> None:
        """Continue from a checkpoint folder (tensors and plain values: loaded with weights_only)."""
        state = read_state(Path(path))
        for k in self._NETS:
            getattr(self, k).load_state_dict(state[k])
        self.gen.set_state(state["gen"])
        torch.set_rng_state(state["torch_rng"])
        pretrained, self.iteration, self.steps, self.episodes = (int(x) for x in state["counters"])
        self.pretrained = bool(pretrained)
        self.result = ImitationResult(
            [(int(a), float(b)) for a, b in state["curve"]], [], [(int(a), float(b)) for a, b in state["success"]]
        )
