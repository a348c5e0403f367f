"""Stage 2 of the paper's robot experiment (appendix C.2): a beta-VAE predicts where the controlled
point (the arm's end effector, the point mass's position) is ``horizon`` steps ahead of where it
is now, trained on pairs (s_t, s_{t+horizon}) of the demonstrations whose starts are drawn from
p_w, so the weights enter as they do in GAIfO. The imitator then heads for the predicted position
at the demonstrators' speed (one ``waypoint_step`` per step), its action from the environment's
own inverse kinematics (``waypoint_action``): no reinforcement learning, no environment steps in
training.

The network follows the authors' code (its SAIL folder's VAE): an encoder of three ReLU layers
from s_t to the latent mean and log-std (clamped to [-20, 0.5]), a decoder of two ReLU layers
from a latent sample to s_{t+horizon}; the loss is the L1 reconstruction plus beta times the KL
to a unit Gaussian (averaged over the latent dimensions); the prediction decodes the mean.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, cast

import numpy as np
import torch
from torch import nn

from algos.config import GoalVaeConfig
from algos.demonstrations import DemonstrationSet
from algos.experts import step_toward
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
from algos.nets import EnvFactory
from algos.seeds import EVAL_SEED_OFFSET

LOG_STD_RANGE = (-20.0, 0.5)
"""The encoder's log-std clamp (the authors')."""


def _init(m: nn.Module) -> None:
    if isinstance(m, nn.Linear):
        nn.init.xavier_uniform_(m.weight)
        nn.init.zeros_(m.bias)


class GoalVaeNet(nn.Module):
    """s_t -> (s_{t+horizon} decoded from a latent sample, latent mean, latent std)."""

    def __init__(self, dim: int, latent: int, hidden: int) -> None:
        super().__init__()
        self.encoder = nn.Sequential(
            nn.Linear(dim, hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
        )
        self.mu = nn.Linear(hidden, latent)
        self.log_std = nn.Linear(hidden, latent)
        self.decoder = nn.Sequential(
            nn.Linear(latent, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, dim)
        )
        self.apply(_init)

    def encode(self, s: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.encoder(s)
        return self.mu(h), torch.clamp(self.log_std(h), *LOG_STD_RANGE).exp()

    def forward(self, s: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        mu, std = self.encode(s)
        return self.decoder(mu + torch.randn_like(mu) * std), mu, std

    def predict(self, s: torch.Tensor) -> torch.Tensor:
        """The predicted position: the decoded latent mean."""
        return self.decoder(self.encode(s)[0])


def kl_to_unit(mu: torch.Tensor, std: torch.Tensor) -> torch.Tensor:
    """KL(N(mu, std^2) || N(0, 1)), averaged over batch and latent dimensions."""
    var = std * std
    return 0.5 * torch.mean(mu * mu + var - torch.log(var) - 1.0)


def goal_pairs(
    positions: list[np.ndarray], weights: np.ndarray, horizon: int, count: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """``count`` pairs (s_t, s_{t+horizon}): trajectory i's positions ``positions[i]`` (T_i + 1,
    dim); the start drawn from p_w over every position of every trajectory (weight of a
    trajectory spread over its positions), the end ``horizon`` later or the trajectory's last.
    (count, dim) each."""
    lengths = np.array([len(p) for p in positions])
    p = pair_probabilities(np.asarray(weights, dtype=np.float64), lengths)
    flat = rng.choice(len(p), size=count, p=p)
    traj = np.searchsorted(np.cumsum(lengths), flat, side="right")
    t = flat - np.concatenate([[0], np.cumsum(lengths)[:-1]])[traj]
    end = np.minimum(t + horizon, lengths[traj] - 1)
    s = np.stack([positions[i][j] for i, j in zip(traj, t)])
    target = np.stack([positions[i][j] for i, j in zip(traj, end)])
    return s, target


class WeightedGoalVae:
    """The goal VAE on the imitator from weighted demonstrations (the module's docstring).

    ``make_imitator``'s environment must give the scripted experts' handles
    (``waypoint_position``, ``waypoint_step``, ``waypoint_action``: the point mass, the robot arm).
    ``checkpoint_dir``: after every evaluation the network, its optimiser, the random state, the
    curve and the losses are saved there (torch tensors and plain values only), and an existing
    checkpoint there is resumed from.
    """

    def __init__(
        self,
        make_imitator: EnvFactory,
        demos: list[DemonstrationSet],
        weights: list[np.ndarray],
        config: GoalVaeConfig,
        seed: int,
        checkpoint_dir: Path | None = None,
    ) -> None:
        self.make_imitator = make_imitator
        self.config = config
        self.seed = seed
        self.checkpoint_dir = Path(checkpoint_dir) if checkpoint_dir else None
        probe = make_imitator()
        self.handles: Any = cast(Any, probe.unwrapped)
        missing = [h for h in ("waypoint_position", "waypoint_step", "waypoint_action") if not hasattr(self.handles, h)]
        if missing:
            probe.close()
            raise ValueError(f"the goal VAE needs an imitator with {missing[0]} (the scripted settings' handles)")
        position = self.handles.waypoint_position
        positions = [np.array([position(o) for o in tr.observations]) for ds in demos for tr in ds.trajectories]
        w = np.concatenate([np.asarray(x, dtype=np.float64) for x in weights])
        if len(w) != len(positions):
            raise ValueError(f"{len(w)} weights for {len(positions)} trajectories")
        rng = np.random.default_rng(seed)
        s, target = goal_pairs(positions, w, config.horizon, config.pairs_per_demonstration * len(positions), rng)
        self.s = torch.as_tensor(s, dtype=torch.float32)
        self.target = torch.as_tensor(target, dtype=torch.float32)
        torch.manual_seed(seed)
        self.net = GoalVaeNet(s.shape[1], config.latent, config.hidden)
        self.opt = torch.optim.Adam(self.net.parameters(), lr=config.learning_rate)
        self.shuffle = torch.Generator().manual_seed(seed)
        self.iteration = 0
        self.result = ImitationResult()
        self._probe = probe
        if self.checkpoint_dir and has_checkpoint(self.checkpoint_dir):
            recover_checkpoint(self.checkpoint_dir)
            self.restore(self.checkpoint_dir)

    # the policy ------------------------------------------------------------------------------
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Head for the predicted position, one step at most."""
        pos = np.asarray(self.handles.waypoint_position(obs), dtype=np.float64)
        with torch.no_grad():
            goal = self.net.predict(torch.as_tensor(pos, dtype=torch.float32)[None])[0].double().numpy()
        return np.clip(step_toward(self.handles, pos, goal), -1.0, 1.0)

    # training --------------------------------------------------------------------------------
    def train_iteration(self) -> float:
        """One epoch over the pairs in minibatches; the mean loss."""
        c = self.config
        self.net.train()
        order = torch.randperm(len(self.s), generator=self.shuffle)
        losses = []
        for start in range(0, len(order), c.batch_size):
            idx = order[start : start + c.batch_size]
            decoded, mu, std = self.net(self.s[idx])
            loss = nn.functional.l1_loss(decoded, self.target[idx]) + c.beta * kl_to_unit(mu, std)
            self.opt.zero_grad()
            loss.backward()
            self.opt.step()
            losses.append(float(loss.item()))
        self.net.eval()
        self.iteration += 1
        if self.iteration % c.lr_halving_every == 0:
            for group in self.opt.param_groups:
                group["lr"] /= 2.0
        return float(np.mean(losses))

    def prediction_error(self, s: np.ndarray, target: np.ndarray) -> float:
        """Mean L1 error of the predicted positions for ``s`` against ``target`` (n, dim)."""
        with torch.no_grad():
            pred = self.net.predict(torch.as_tensor(s, dtype=torch.float32))
        return float(torch.mean(torch.abs(pred - torch.as_tensor(target, dtype=torch.float32))))

    def record_eval(self, on_eval: OnEval | None = None) -> float:
        ck = self.checkpoint_dir
        save = (lambda: save_checkpoint(ck, self._write_checkpoint)) if ck else None
        c = self.config
        return evaluate_into(
            self.result,
            self.iteration,
            self.act,
            self.make_imitator,
            c.eval_episodes,
            EVAL_SEED_OFFSET + self.seed,
            save,
            on_eval,
        )

    def learn(self, on_eval: OnEval | None = None) -> ImitationResult:
        """Train to ``config.iterations`` (resumed ones included), evaluating at iteration 0, every
        ``eval_every`` and at the end; the curve's steps are iterations."""
        if not self.result.curve:
            self.record_eval(on_eval)
        while self.iteration < self.config.iterations:
            self.result.disc_loss.append(self.train_iteration())
            if self.iteration % self.config.eval_every == 0 or self.iteration == self.config.iterations:
                self.record_eval(on_eval)
        self._probe.close()
        return self.result

    # checkpoints -----------------------------------------------------------------------------
    def _write_checkpoint(self, folder: Path) -> None:
        torch.save(
            {
                "net": self.net.state_dict(),
                "opt": self.opt.state_dict(),
                "shuffle": self.shuffle.get_state(),
                "torch_rng": torch.get_rng_state(),
                "iteration": self.iteration,
                "curve": self.result.curve,
                "success": self.result.success,
                "loss": self.result.disc_loss,
            },
            folder / CHECKPOINT_STATE,
        )

    def restore(self, path: Path) -> None:
        """Continue from a checkpoint folder (tensors and plain values: loaded with weights_only)."""
        state: Mapping[str, Any] = read_state(Path(path))
        self.net.load_state_dict(state["net"])
        self.opt.load_state_dict(state["opt"])
        self.shuffle.set_state(state["shuffle"])
        torch.set_rng_state(state["torch_rng"])
        self.iteration = int(state["iteration"])
        self.result = ImitationResult(
            [(int(a), float(b)) for a, b in state["curve"]],
            [float(x) for x in state["loss"]],
            [(int(a), float(b)) for a, b in state["success"]],
        )
