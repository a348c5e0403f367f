"""ID-Feas and RAL (Cao & Sadigh, RA-L 2021): feasibility from an inverse-dynamics model.

ID-Feas fits a = g(s, s' - s) on the imitator's random exploration, replays every demonstration
through it in the imitator (closed loop: a_t = g(s_t, s^d_{t+1} - s_t) from the imitator's own
state s_t) and scores feasibility 1 - e(xi) / max e, clipped to [0, 1], where e(xi) is the mean
tracking error ||s_{t+1} - s^d_{t+1}||. RAL multiplies that by an optimality score, a Gaussian on
how far a demonstration's return falls below the best of its neighbours (by initial state):
exp(-gap^2 / (2 std(R)^2)). Both are weightings fed into the same GAIfO as the f-MDP's.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from algos.config import IdFeasConfig
from algos.demonstrations import DemonstrationSet
from envs.physics import set_state

EnvFactory = Callable[[], gym.Env]


def explore(
    make_imitator: EnvFactory, demos: Mapping[str, DemonstrationSet], config: IdFeasConfig, seed: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(s, a, s') of the imitator under uniform random actions: (M, obs), (M, act), (M, obs)."""
    rng = np.random.default_rng(seed)
    env = make_imitator()
    env.reset(seed=seed)
    states = np.concatenate([tr.states for ds in demos.values() for tr in ds.trajectories])
    low, high = env.action_space.low, env.action_space.high
    s_list, a_list, n_list = [], [], []
    while len(s_list) < config.explore_steps:
        if config.explore_from == "demonstrations":
            env.reset(seed=int(rng.integers(2**31)))
            obs = set_state(env, states[rng.integers(len(states))])
        else:
            obs, _ = env.reset(seed=int(rng.integers(2**31)))
        for _ in range(config.segment_steps):
            a = rng.uniform(low, high).astype(env.action_space.dtype)
            nxt, _, terminated, truncated, _ = env.step(a)
            s_list.append(np.asarray(obs, dtype=np.float64))
            a_list.append(np.asarray(a, dtype=np.float64))
            n_list.append(np.asarray(nxt, dtype=np.float64))
            obs = nxt
            if terminated or truncated or len(s_list) >= config.explore_steps:
                break
    env.close()
    return np.array(s_list), np.array(a_list), np.array(n_list)


class InverseDynamics(nn.Module):
    """g(s, s' - s) -> a, inputs standardised with the exploration's statistics."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...], stats: dict[str, np.ndarray]) -> None:
        super().__init__()
        sizes = [2 * obs_dim, *hidden, act_dim]
        layers: list[nn.Module] = []
        for i in range(len(sizes) - 1):
            layers.append(nn.Linear(sizes[i], sizes[i + 1]))
            if i < len(sizes) - 2:
                layers.append(nn.Tanh())
        self.net = nn.Sequential(*layers)
        for k, v in stats.items():
            self.register_buffer(k, torch.as_tensor(v, dtype=torch.float32))

    def forward(self, s: torch.Tensor, delta: torch.Tensor) -> torch.Tensor:
        x = torch.cat([(s - self.s_mean) / self.s_std, (delta - self.d_mean) / self.d_std], dim=-1)
        return self.net(x)

    def act(self, s: np.ndarray, delta: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return self(torch.as_tensor(s, dtype=torch.float32), torch.as_tensor(delta, dtype=torch.float32)).numpy()


def fit_inverse_dynamics(
    s: np.ndarray, a: np.ndarray, s_next: np.ndarray, config: IdFeasConfig, seed: int
) -> tuple[InverseDynamics, float]:
    """Fit g on (s, s' - s) -> a by MSE with Adam; returns the model and its final training loss."""
    torch.manual_seed(seed)
    delta = s_next - s
    stats = {
        "s_mean": s.mean(0),
        "s_std": s.std(0) + 1e-6,
        "d_mean": delta.mean(0),
        "d_std": delta.std(0) + 1e-6,
    }
    model = InverseDynamics(s.shape[1], a.shape[1], config.hidden, stats)
    opt = torch.optim.Adam(model.parameters(), lr=config.learning_rate)
    st, dt, at = (torch.as_tensor(x, dtype=torch.float32) for x in (s, delta, a))
    gen = torch.Generator().manual_seed(seed)
    loss_value = float("nan")
    for _ in range(config.epochs):
        perm = torch.randperm(len(st), generator=gen)
        total, count = 0.0, 0
        for i in range(0, len(st), config.batch_size):
            idx = perm[i : i + config.batch_size]
            loss = nn.functional.mse_loss(model(st[idx], dt[idx]), at[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.item()) * len(idx)
            count += len(idx)
        loss_value = total / count
    return model, loss_value


def tracking_errors(
    model: InverseDynamics, make_imitator: EnvFactory, demos: DemonstrationSet, config: IdFeasConfig, batch: int = 64
) -> np.ndarray:
    """e(xi): the mean ||s_{t+1} - s^d_{t+1}|| of replaying each demonstration through g: (N,)."""
    trs = demos.trajectories
    lengths = [len(tr) if config.horizon == "full" else min(len(tr), config.horizon) for tr in trs]
    errors = np.zeros(len(trs))
    envs = [make_imitator() for _ in range(min(batch, len(trs)))]
    for start in range(0, len(trs), len(envs)):
        idx = list(range(start, min(start + len(envs), len(trs))))
        obs = []
        for env, i in zip(envs, idx):
            env.reset(seed=i)
            obs.append(set_state(env, trs[i].states[0]))
        obs_arr = np.array(obs)
        low, high = envs[0].action_space.low, envs[0].action_space.high
        for t in range(max(lengths[i] for i in idx)):
            live = [b for b, i in enumerate(idx) if t < lengths[i]]
            targets = np.array([trs[idx[b]].observations[t + 1] for b in live])
            actions = np.clip(model.act(obs_arr[live], targets - obs_arr[live]), low, high)
            for b, a, target in zip(live, actions, targets):
                nxt, *_ = envs[b].step(a.astype(envs[b].action_space.dtype))
                obs_arr[b] = nxt
                errors[idx[b]] += float(np.linalg.norm(obs_arr[b] - target))
    for env in envs:
        env.close()
    return errors / np.array(lengths)


def id_feasibility(errors: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """1 - e / max e over every demonstration of every demonstrator, in [0, 1] (1 when all e = 0)."""
    top = max(float(np.max(e)) for e in errors.values())
    if top <= 0:
        return {n: np.ones(len(e)) for n, e in errors.items()}
    return {n: np.clip(1.0 - np.asarray(e) / top, 0.0, 1.0) for n, e in errors.items()}


def optimality(demos: Mapping[str, DemonstrationSet], neighbours: int) -> dict[str, np.ndarray]:
    """RAL's optimality: exp(-gap^2 / (2 std(R)^2)), gap = max(0, best neighbour return - own)."""
    names = list(demos)
    starts = np.array([tr.observations[0] for n in names for tr in demos[n].trajectories])
    returns = np.array([tr.ret for n in names for tr in demos[n].trajectories])
    std = returns.std()
    if std <= 0:
        out = np.ones(len(returns))
    else:
        d = np.linalg.norm(starts[:, None, :] - starts[None, :, :], axis=-1)
        k = min(neighbours + 1, len(returns))  # itself included
        near = np.argsort(d, axis=1, kind="stable")[:, :k]
        gap = np.maximum(0.0, returns[near].max(axis=1) - returns)
        out = np.exp(-(gap**2) / (2 * std**2))
    res, i = {}, 0
    for n in names:
        res[n] = out[i : i + len(demos[n])]
        i += len(demos[n])
    return res


def id_feas_weights(
    make_imitator: EnvFactory,
    demos: Mapping[str, DemonstrationSet],
    config: IdFeasConfig,
    seed: int,
    with_optimality: bool = False,
) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """ID-Feas weights (RAL's with ``with_optimality``) per demonstrator, and fit diagnostics."""
    s, a, s_next = explore(make_imitator, demos, config, seed)
    model, loss = fit_inverse_dynamics(s, a, s_next, config, seed)
    errors = {n: tracking_errors(model, make_imitator, ds, config) for n, ds in demos.items()}
    w = id_feasibility(errors)
    if with_optimality:
        opt = optimality(demos, config.neighbours)
        w = {n: w[n] * opt[n] for n in w}
    return w, {
        "inverse_dynamics_loss": loss,
        "mean_tracking_error": float(np.mean(np.concatenate(list(errors.values())))),
    }
