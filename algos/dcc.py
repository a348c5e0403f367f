"""The DCC baseline: Dynamics Cycle-Consistency (Zhang, Xiao, Efros, Pinto, Wang, ICLR 2021).

DCC learns correspondences between two domains from unpaired data: a state map, an action map
H from the target's actions to the source's and one P back, such that the source's dynamics F
carry the target's transitions over: F(G(s), H(s, a)) = G(s') (dynamics cycle-consistency),
P(s, H(s, a)) = a (action cycle-consistency), and H's actions look like the source's (an
adversarial loss). A source policy then runs in the target through the maps. Written from the
paper and the authors' code, in the form its cross-physics experiments take, which is this
project's setting: the demonstrators and the imitator share the state space (G is the identity)
and differ in their dynamics.

As the feasibility paper fed it (its appendix D.6): the source side is the demonstrations, the
target side the imitator's random trajectories, since the demonstrators' environments are not
available. Hence two departures from the code, each forced by that: the source's forward model F
is fitted on the demonstrations' own transitions (the code fits it on the source environment's
episodes), and the source policy, which the code has, is cloned from the demonstrations (pi_d).
The imitator acts a = P(s, pi_d(s)): the demonstrations' action in s, translated.

1. Pretraining: F(s, a) -> s' on the demonstrations' transitions and pi_d(s) -> a on their
   actions, L1 losses, ``pretrain_epochs`` of ``steps_per_epoch`` batches each; F is then frozen.
2. The maps, ``epochs`` of ``steps_per_epoch`` batches, each with an imitator batch (s, a, s')
   of the random trajectories and a batch of demonstration actions: the discriminator D takes
   an LSGAN step between the demonstrations' actions and H(s, a) (both through pools of past
   ones), then H and P a step on cycle_weight |F(s, H(s, a)) - s'|_1 + back_weight
   |P(s, H(s, a)) - a|_1 + gan_weight (D(H(s, a)) - 1)^2.

Weights: every demonstration transition is drawn from p_w (F's fit, pi_d's cloning, the
discriminator's real actions), so uniform weights give DCC as the feasibility paper ran it (the
``dcc`` method) and any other method's weights a feasibility-weighted DCC. The curve's steps are
the maps' gradient steps; its first point (step 0) is pi_d untranslated (the code's reference,
the identity map), then one point per epoch.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from algos.config import DccConfig
from algos.demonstrations import DemonstrationSet
from algos.feasibility import demonstration_transitions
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
from algos.seeds import DCC_RANDOM_SEED_OFFSET, EVAL_SEED_OFFSET


class TanhBounds(nn.Module):
    """y -> tanh(y) scaled onto the box ``bounds`` ((2, dim): low, high)."""

    centre: torch.Tensor  # buffers (register_buffer)
    radius: torch.Tensor

    def __init__(self, bounds: np.ndarray) -> None:
        super().__init__()
        self.register_buffer("centre", torch.as_tensor((bounds[0] + bounds[1]) / 2, dtype=torch.float32))
        self.register_buffer("radius", torch.as_tensor((bounds[1] - bounds[0]) / 2, dtype=torch.float32))

    def forward(self, y: torch.Tensor) -> torch.Tensor:
        return self.centre + self.radius * torch.tanh(y)


class PairNet(nn.Module):
    """(s, a) -> out: s and a each through a ReLU layer of ``branch``, concatenated, a ReLU layer of
    ``joint``, then out. The forward model (out: the next state) and the action maps (out: an
    action, through tanh scaled to ``bounds``)."""

    def __init__(
        self, obs_dim: int, act_dim: int, out_dim: int, branch: int, joint: int, bounds: np.ndarray | None = None
    ) -> None:
        super().__init__()
        self.state_fc = nn.Linear(obs_dim, branch)
        self.action_fc = nn.Linear(act_dim, branch)
        self.joint = nn.Linear(2 * branch, joint)
        self.out = nn.Linear(joint, out_dim)
        self.squash: nn.Module = nn.Identity() if bounds is None else TanhBounds(bounds)

    def forward(self, s: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        h = torch.cat([torch.relu(self.action_fc(a)), torch.relu(self.state_fc(s))], dim=-1)
        return cast(torch.Tensor, self.squash(self.out(torch.relu(self.joint(h)))))


def bounded_policy(obs_dim: int, hidden: tuple[int, ...], bounds: np.ndarray) -> nn.Sequential:
    """s -> a: a ReLU MLP, tanh scaled to the action bounds (the code's TD3 actor)."""
    return nn.Sequential(mlp([obs_dim, *hidden, bounds.shape[1]], activation=nn.ReLU), TanhBounds(bounds))


class Pool:
    """CycleGAN's pool of past samples: until full, a batch passes through and is stored; then
    each sample, with probability 1/2, is swapped for a random stored one (which it replaces).
    Vectorised over the batch (the code loops over it)."""

    def __init__(self, size: int, dim: int) -> None:
        self.size = size
        self.items = torch.zeros((size, dim))
        self.count = 0

    def query(self, batch: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
        batch = batch.detach()
        if self.size == 0:
            return batch
        out = batch.clone()
        fill = min(self.size - self.count, len(batch))
        if fill > 0:
            self.items[self.count : self.count + fill] = batch[:fill]
            self.count += fill
        rest = torch.arange(fill, len(batch))
        if len(rest):
            swap = rest[torch.rand(len(rest), generator=gen) < 0.5]
            slots = torch.randint(self.size, (len(swap),), generator=gen)
            out[swap] = self.items[slots]
            self.items[slots] = batch[swap]
        return out

    def state(self) -> dict[str, Any]:
        return {"items": self.items, "count": self.count}

    def load(self, state: dict[str, Any]) -> None:
        self.items, self.count = state["items"], int(state["count"])


def random_transitions(
    make_imitator: EnvFactory, episodes: int, seed: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(s, a, s') of ``episodes`` whole episodes of the imitator under uniform random actions
    (episode k reset with ``seed + k``, actions from a generator seeded ``seed``)."""
    env = make_imitator()
    space = env.action_space
    assert isinstance(space, gym.spaces.Box), "dcc acts in a continuous action space"
    rng = np.random.default_rng(seed)
    s, a, s_next = [], [], []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        done = False
        while not done:
            act = rng.uniform(space.low, space.high).astype(space.dtype)
            nxt, _, terminated, truncated, _ = env.step(act)
            s.append(np.asarray(obs, dtype=np.float64))
            a.append(np.asarray(act, dtype=np.float64))
            s_next.append(np.asarray(nxt, dtype=np.float64))
            obs, done = nxt, terminated or truncated
    env.close()
    return np.array(s), np.array(a), np.array(s_next)


def _rate(schedule: tuple[tuple[int, float], ...], epoch: int) -> float:
    """The learning rate of ``schedule`` at ``epoch``."""
    return [lr for start, lr in schedule if start <= epoch][-1]


def _init_kaiming(net: nn.Module) -> None:
    for m in net.modules():
        if isinstance(m, nn.Linear):
            nn.init.kaiming_normal_(m.weight)
            nn.init.zeros_(m.bias)


class Dcc:
    """DCC on the imitator from weighted demonstrations (the module's docstring).

    ``checkpoint_dir``: after every evaluation all networks, their optimisers, the pools, the
    random states and the curve are saved there (tensors and plain values only), and an existing
    checkpoint there is resumed from.
    """

    def __init__(
        self,
        make_imitator: EnvFactory,
        demos: list[DemonstrationSet],
        weights: list[np.ndarray],
        config: DccConfig,
        seed: int,
        checkpoint_dir: Path | None = None,
    ) -> None:
        self.make_imitator = make_imitator
        self.config = c = config
        self.seed = seed
        self.checkpoint_dir = Path(checkpoint_dir) if checkpoint_dir else None
        trs, p = demonstration_transitions(demos, weights)
        keep = p > 0
        self.cdf = torch.as_tensor(np.cumsum(p[keep] / p[keep].sum()), dtype=torch.float64)

        def rows(get: Any) -> torch.Tensor:
            return torch.as_tensor(np.concatenate([get(tr) for tr in trs])[keep], dtype=torch.float32)

        self.demo_s = rows(lambda tr: tr.observations[:-1])
        self.demo_a = rows(lambda tr: tr.actions)
        self.demo_next = rows(lambda tr: tr.observations[1:])
        env = make_imitator()
        space = env.action_space
        env.close()
        assert isinstance(space, gym.spaces.Box), "dcc acts in a continuous action space"
        self.low, self.high = np.asarray(space.low, dtype=np.float64), np.asarray(space.high, dtype=np.float64)
        bounds = np.stack([self.low, self.high])
        obs_dim, act_dim = self.demo_s.shape[1], self.demo_a.shape[1]
        s, a, s_next = random_transitions(make_imitator, c.random_episodes, DCC_RANDOM_SEED_OFFSET + seed)
        self.own = {k: torch.as_tensor(v, dtype=torch.float32) for k, v in (("s", s), ("a", a), ("s_next", s_next))}
        torch.manual_seed(seed)
        self.gen = torch.Generator().manual_seed(seed)
        self.forward_model = PairNet(obs_dim, act_dim, obs_dim, c.branch_width, c.joint_width)
        self.policy = bounded_policy(obs_dim, c.policy_hidden, bounds)
        self.to_demo = PairNet(obs_dim, act_dim, act_dim, c.branch_width, c.joint_width, bounds)  # H
        self.to_own = PairNet(obs_dim, act_dim, act_dim, c.branch_width, c.joint_width, bounds)  # P
        self.discriminator = mlp([act_dim, *c.discriminator_hidden, 2], activation=nn.ReLU)
        if c.init == "kaiming":
            for net in (self.to_demo, self.to_own, self.discriminator):
                _init_kaiming(net)
        self.fake_pool, self.real_pool = Pool(c.pool_size, act_dim), Pool(c.pool_size, act_dim)
        self.pretrained = False
        self.epoch = 0
        self.maps_opt, self.disc_opt = self._map_optimisers(0)
        self.result = ImitationResult()
        if self.checkpoint_dir and has_checkpoint(self.checkpoint_dir):
            recover_checkpoint(self.checkpoint_dir)
            self.restore(self.checkpoint_dir)

    # the policy ------------------------------------------------------------------------------
    def act(self, obs: np.ndarray) -> np.ndarray:
        """The imitator's action P(s, pi_d(s)): the demonstrations' action in s, translated."""
        with torch.no_grad():
            s = torch.as_tensor(np.asarray(obs, dtype=np.float64)[None], dtype=torch.float32)
            a = self.to_own(s, self.policy(s))[0].double().numpy()
        return np.clip(a, self.low, self.high)

    def act_untranslated(self, obs: np.ndarray) -> np.ndarray:
        """pi_d(s) as is (the identity map)."""
        with torch.no_grad():
            s = torch.as_tensor(np.asarray(obs, dtype=np.float64)[None], dtype=torch.float32)
            return np.clip(self.policy(s)[0].double().numpy(), self.low, self.high)

    # pieces ----------------------------------------------------------------------------------
    def _demo_batch(self) -> torch.Tensor:
        """Demonstration transitions drawn from p_w, by inverting its cumulative sum (a draw costs
        log n, where torch.multinomial's costs n: a million transitions on Swimmer)."""
        u = torch.rand(self.config.batch_size, generator=self.gen, dtype=torch.float64) * self.cdf[-1]
        return torch.searchsorted(self.cdf, u, right=True).clamp_(max=len(self.cdf) - 1)

    def _own_batch(self) -> torch.Tensor:
        return torch.randint(len(self.own["s"]), (self.config.batch_size,), generator=self.gen)

    def _map_optimisers(self, epoch: int) -> tuple[torch.optim.Optimizer, torch.optim.Optimizer]:
        lr = _rate(self.config.map_lr, epoch)
        maps = [*self.to_demo.parameters(), *self.to_own.parameters()]
        return torch.optim.Adam(maps, lr=lr), torch.optim.Adam(self.discriminator.parameters(), lr=lr)

    def _pretrain_one(self, net: nn.Module, loss_of: Any) -> None:
        c = self.config
        opt = None
        for epoch in range(c.pretrain_epochs):
            if opt is None or any(start == epoch for start, _ in c.pretrain_lr):
                opt = torch.optim.Adam(net.parameters(), lr=_rate(c.pretrain_lr, epoch))
            for _ in range(c.steps_per_epoch):
                loss = loss_of(self._demo_batch())
                opt.zero_grad()
                loss.backward()
                opt.step()

    def pretrain(self) -> None:
        """The demonstrations' forward model F, then the cloned policy pi_d; F is frozen after."""
        l1 = nn.functional.l1_loss
        self._pretrain_one(
            self.forward_model, lambda i: l1(self.forward_model(self.demo_s[i], self.demo_a[i]), self.demo_next[i])
        )
        self.forward_model.requires_grad_(False)
        self._pretrain_one(self.policy, lambda i: l1(self.policy(self.demo_s[i]), self.demo_a[i]))
        self.pretrained = True

    def map_step(self) -> float:
        """One step of the discriminator, then of H and P; returns the (unweighted) cycle loss."""
        c = self.config
        l1 = nn.functional.l1_loss
        i = self._own_batch()
        s, a, s_next = self.own["s"][i], self.own["a"][i], self.own["s_next"][i]
        real = self.demo_a[self._demo_batch()]
        translated = self.to_demo(s, a)
        cycle = l1(self.forward_model(s, translated), s_next)
        back = l1(self.to_own(s, translated), a)
        fake_d = self.discriminator(self.fake_pool.query(translated, self.gen))
        real_d = self.discriminator(self.real_pool.query(real, self.gen))
        loss_d = 0.5 * (((fake_d - 0.0) ** 2).mean() + ((real_d - 1.0) ** 2).mean())
        self.disc_opt.zero_grad()
        loss_d.backward()
        self.disc_opt.step()
        gan = ((self.discriminator(translated) - 1.0) ** 2).mean()
        loss = c.cycle_weight * cycle + c.back_weight * back + c.gan_weight * gan
        self.maps_opt.zero_grad()
        loss.backward()
        self.maps_opt.step()
        return float(cycle.detach())

    def train_epoch(self) -> float:
        """One epoch of the maps (a fresh Adam where ``map_lr`` changes); its mean cycle loss."""
        c = self.config
        if self.epoch > 0 and any(start == self.epoch for start, _ in c.map_lr):
            self.maps_opt, self.disc_opt = self._map_optimisers(self.epoch)
        loss = float(np.mean([self.map_step() for _ in range(c.steps_per_epoch)]))
        self.epoch += 1
        return loss

    # the loop ----------------------------------------------------------------------------------
    def record_eval(self, on_eval: OnEval | None = None, untranslated: bool = False) -> float:
        ck = self.checkpoint_dir
        save = (lambda: save_checkpoint(ck, self._write_checkpoint)) if ck else None
        return evaluate_into(
            self.result,
            self.epoch * self.config.steps_per_epoch,
            self.act_untranslated if untranslated else self.act,
            self.make_imitator,
            self.config.eval_episodes,
            EVAL_SEED_OFFSET + self.seed,
            save,
            on_eval,
        )

    def learn(self, on_eval: OnEval | None = None) -> ImitationResult:
        """Pretrain and evaluate pi_d untranslated (step 0), then the maps' epochs, evaluating after each."""
        if not self.pretrained:
            self.pretrain()
            self.record_eval(on_eval, untranslated=True)
        while self.epoch < self.config.epochs:
            self.result.disc_loss.append(self.train_epoch())
            self.record_eval(on_eval)
        return self.result

    # checkpoints -----------------------------------------------------------------------------
    _NETS = ("forward_model", "policy", "to_demo", "to_own", "discriminator", "maps_opt", "disc_opt")

    def _write_checkpoint(self, folder: Path) -> None:
        torch.save(
            {
                **{k: getattr(self, k).state_dict() for k in self._NETS},
                "pools": [self.fake_pool.state(), self.real_pool.state()],
                "gen": self.gen.get_state(),
                "torch_rng": torch.get_rng_state(),
                "counters": [int(self.pretrained), self.epoch],
                "curve": self.result.curve,
                "success": self.result.success,
                "loss": self.result.disc_loss,
            },
            folder / CHECKPOINT_STATE,
        )

    def restore(self, path: Path) -> None:
        """Continue from a checkpoint folder (tensors and plain values: loaded with weights_only)."""
        state = read_state(Path(path))
        pretrained, self.epoch = (int(x) for x in state["counters"])
        self.pretrained = bool(pretrained)
        self.maps_opt, self.disc_opt = self._map_optimisers(self.epoch)
        for k in self._NETS:
            getattr(self, k).load_state_dict(state[k])
        self.forward_model.requires_grad_(not self.pretrained)
        self.fake_pool.load(state["pools"][0])
        self.real_pool.load(state["pools"][1])
        self.gen.set_state(state["gen"])
        torch.set_rng_state(state["torch_rng"])
        self.result = ImitationResult(
            [(int(a), float(b)) for a, b in state["curve"]],
            [float(x) for x in state["loss"]],
            [(int(a), float(b)) for a, b in state["success"]],
        )
