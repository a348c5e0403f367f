"""ID-Feas and RAL (Cao & Sadigh, RA-L 2021): feasibility from an inverse-dynamics model.

ID-Feas fits a = g(s, s' - s) on the imitator's random exploration, replays every demonstration
through it in the imitator (closed loop: a_t = g(s_t, s^d_{t+1} - s_t) from the imitator's own
state s_t) and scores the mean tracking error e(xi) = mean ||s_{t+1} - s^d_{t+1}||, min-max
normalised between the replay errors of held-out random-exploration trajectories (feasible by
construction) into a feasibility 1 - (e - e_lo) / (e_hi - e_lo) clipped to [0, 1] (e_hi: twice the
largest reference error, or the largest demonstration error where that is smaller, as the
authors' code has it). RAL multiplies
that by an optimality score, a Gaussian exp(-gap^2 / (2 sigma^2)) on how far a demonstration's
return falls below the best feasible demonstration near its initial state. Both are weightings
fed into the same GAIfO as the f-MDP's. The options (``IdFeasConfig``) keep this project's earlier
variants.
"""

from __future__ import annotations

from collections.abc import Mapping

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from algos.config import IdFeasConfig
from algos.demonstrations import DemonstrationSet, Trajectory
from algos.feasibility import split_pooled
from algos.nets import EnvFactory, Residual, ResidualStack, mlp
from algos.seeds import REFERENCE_SEED_OFFSET
from envs.physics import get_state, set_state


def exploration_segments(
    make_imitator: EnvFactory,
    demos: Mapping[str, DemonstrationSet],
    config: IdFeasConfig,
    seed: int,
    steps: int | None = None,
    segments: int | None = None,
) -> list[Trajectory]:
    """The imitator under uniform random actions, ``config.segment_steps`` at a time from a random
    demonstration state (or the env's reset), until ``steps`` transitions (default
    ``config.explore_steps``) or ``segments`` segments: the segments as trajectories."""
    rng = np.random.default_rng(seed)
    env = make_imitator()
    env.reset(seed=seed)
    states = np.concatenate([tr.states for ds in demos.values() for tr in ds.trajectories])
    space = env.action_space
    assert isinstance(space, gym.spaces.Box), "id_feas explores a continuous action space"
    low, high = space.low, space.high
    budget = config.explore_steps if steps is None and segments is None else steps
    out: list[Trajectory] = []
    total = 0
    while (budget is None or total < budget) and (segments is None or len(out) < segments):
        if config.explore_from == "demonstrations":
            env.reset(seed=int(rng.integers(2**31)))
            obs = set_state(env, states[rng.integers(len(states))])
        else:
            obs, _ = env.reset(seed=int(rng.integers(2**31)))
        obs_l, st_l, a_l, r_l = [np.asarray(obs, dtype=np.float64)], [get_state(env)], [], []
        for _ in range(config.segment_steps):
            a = rng.uniform(low, high).astype(env.action_space.dtype)
            nxt, r, terminated, truncated, _ = env.step(a)
            obs_l.append(np.asarray(nxt, dtype=np.float64))
            st_l.append(get_state(env))
            a_l.append(np.asarray(a, dtype=np.float64))
            r_l.append(float(r))
            total += 1
            if terminated or truncated or (budget is not None and total >= budget):
                break
        out.append(Trajectory(np.array(obs_l), np.array(st_l), np.array(a_l), np.array(r_l)))
    env.close()
    return out


def explore(
    make_imitator: EnvFactory, demos: Mapping[str, DemonstrationSet], config: IdFeasConfig, seed: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(s, a, s') of the imitator under uniform random actions: (M, obs), (M, act), (M, obs)."""
    segs = exploration_segments(make_imitator, demos, config, seed)
    s = np.concatenate([tr.observations[:-1] for tr in segs])
    s_next = np.concatenate([tr.observations[1:] for tr in segs])
    return s, np.concatenate([tr.actions for tr in segs]), s_next


class InverseDynamics(nn.Module):
    """g(s, s' - s) -> a, inputs standardised with the exploration's statistics."""

    s_mean: torch.Tensor  # buffers (register_buffer)
    s_std: torch.Tensor
    d_mean: torch.Tensor
    d_std: torch.Tensor

    def __init__(self, obs_dim: int, act_dim: int, config: IdFeasConfig, stats: dict[str, np.ndarray]) -> None:
        super().__init__()
        if config.network == "residual":
            self.net: nn.Module = Residual(2 * obs_dim, act_dim, config.width)
        elif config.network == "authors":
            self.net = ResidualStack(2 * obs_dim, act_dim, config.width)
        else:
            self.net = mlp([2 * obs_dim, *config.hidden, act_dim])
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
    """Fit g on (s, s' - s) -> a with Adam (``config.loss``); returns the model and its final training loss."""
    torch.manual_seed(seed)
    delta = s_next - s
    stats = {
        "s_mean": s.mean(0),
        "s_std": s.std(0) + 1e-6,
        "d_mean": delta.mean(0),
        "d_std": delta.std(0) + 1e-6,
    }
    model = InverseDynamics(s.shape[1], a.shape[1], config, stats)
    loss_fn = nn.functional.smooth_l1_loss if config.loss == "smooth_l1" else nn.functional.mse_loss
    opt = torch.optim.Adam(model.parameters(), lr=config.learning_rate)
    st, dt, at = (torch.as_tensor(x, dtype=torch.float32) for x in (s, delta, a))
    gen = torch.Generator().manual_seed(seed)
    loss_value = float("nan")
    for _ in range(config.epochs):
        perm = torch.randperm(len(st), generator=gen)
        total, count = 0.0, 0
        for i in range(0, len(st), config.batch_size):
            idx = perm[i : i + config.batch_size]
            loss = loss_fn(model(st[idx], dt[idx]), at[idx])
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
    """e(xi): the mean ||s_{t+1} - s^d_{t+1}|| of replaying each demonstration through g: (N,).
    With ``horizon: reference`` the replay restarts from the demonstration's own state every
    ``segment_steps`` steps, so each error is that of a replay as long as a reference
    trajectory's, averaged along the whole demonstration."""
    trs = demos.trajectories
    lengths = [config.replay_steps(len(tr)) for tr in trs]
    restart = config.segment_steps if config.horizon == "reference" else None
    errors = np.zeros(len(trs))
    envs = [make_imitator() for _ in range(min(batch, len(trs)))]
    for start in range(0, len(trs), len(envs)):
        idx = list(range(start, min(start + len(envs), len(trs))))
        obs = []
        for env, i in zip(envs, idx):
            env.reset(seed=i)
            obs.append(set_state(env, trs[i].states[0]))
        obs_arr = np.array(obs)
        space = envs[0].action_space
        assert isinstance(space, gym.spaces.Box), "id_feas explores a continuous action space"
        low, high = space.low, space.high
        for t in range(max(lengths[i] for i in idx)):
            live = [b for b, i in enumerate(idx) if t < lengths[i]]
            if restart and t > 0 and t % restart == 0:
                for b in live:
                    obs_arr[b] = set_state(envs[b], trs[idx[b]].states[t])
            targets = np.array([trs[idx[b]].observations[t + 1] for b in live])
            actions = np.clip(model.act(obs_arr[live], targets - obs_arr[live]), low, high)
            for b, a, target in zip(live, actions, targets):
                nxt, *_ = envs[b].step(a.astype(envs[b].action_space.dtype))
                obs_arr[b] = nxt
                errors[idx[b]] += float(np.linalg.norm(obs_arr[b] - target))
    for env in envs:
        env.close()
    return errors / np.array(lengths)


def id_feasibility(errors: Mapping[str, np.ndarray], reference: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Feasibility in [0, 1] from the tracking errors of every demonstrator's demonstrations.

    ``reference``: the replay errors of random-exploration trajectories (feasible by
    construction); a demonstration then scores 1 - (e - lo) / (hi - lo), clipped to [0, 1], with lo
    the least reference error and hi the smaller of twice the largest reference error and the
    largest demonstration error, as the authors' code bounds it ('exploration'). None: 1 - e / max e
    over every demonstration ('max'; 1 when all e = 0).
    """
    if reference is not None:
        lo = float(np.min(reference))
        top = max(float(np.max(e)) for e in errors.values())
        hi = min(2.0 * float(np.max(reference)), top)
        span = max(hi - lo, 1e-12)
        return {n: np.clip(1.0 - (np.asarray(e) - lo) / span, 0.0, 1.0) for n, e in errors.items()}
    top = max(float(np.max(e)) for e in errors.values())
    if top <= 0:
        return {n: np.ones(len(e)) for n, e in errors.items()}
    return {n: np.clip(1.0 - np.asarray(e) / top, 0.0, 1.0) for n, e in errors.items()}


def optimality(
    demos: Mapping[str, DemonstrationSet],
    config: IdFeasConfig,
    feasibility: Mapping[str, np.ndarray] | None = None,
) -> dict[str, np.ndarray]:
    """RAL's optimality exp(-gap^2 / (2 sigma^2)), gap = max(0, best compared return - own).

    ``config.optimality`` 'feasible_neighbours': compared are the demonstrations with
    ``feasibility`` above ``config.feasible_threshold`` whose initial observation lies within
    ``config.radius`` (none: gap 0); 'nearest': the ``config.neighbours`` nearest by initial
    observation, itself included. sigma: ``config.optimality_sigma`` (or the std of the returns).
    """
    names = list(demos)
    starts = np.array([tr.observations[0] for n in names for tr in demos[n].trajectories])
    returns = np.array([tr.ret for n in names for tr in demos[n].trajectories])
    sigma = returns.std() if config.optimality_sigma == "std" else float(config.optimality_sigma)
    d = np.linalg.norm(starts[:, None, :] - starts[None, :, :], axis=-1)
    if config.optimality == "nearest":
        k = min(config.neighbours + 1, len(returns))  # itself included
        near = np.argsort(d, axis=1, kind="stable")[:, :k]
        best = returns[near].max(axis=1)
    else:
        if feasibility is None:
            raise ValueError("optimality 'feasible_neighbours' needs each demonstration's ID-Feas feasibility")
        feasible = np.concatenate([np.asarray(feasibility[n]) for n in names]) > config.feasible_threshold
        compared = (d <= config.radius) & feasible[None, :]
        best = np.where(compared, returns[None, :], -np.inf).max(axis=1)
    gap = np.maximum(0.0, np.where(np.isfinite(best), best - returns, 0.0))
    out = np.ones(len(returns)) if sigma <= 0 else np.exp(-(gap**2) / (2 * sigma**2))
    return split_pooled(out, {n: len(demos[n]) for n in names})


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
    diagnostics = {
        "inverse_dynamics_loss": loss,
        "mean_tracking_error": float(np.mean(np.concatenate(list(errors.values())))),
    }
    reference = None
    if config.normalise == "exploration":
        segs = exploration_segments(
            make_imitator, demos, config, seed + REFERENCE_SEED_OFFSET, segments=config.reference_trajectories
        )
        first = next(iter(demos.values()))
        ref_set = DemonstrationSet(first.setting, "random-exploration", first.gym_id, tuple(segs), seed)
        reference = tracking_errors(model, make_imitator, ref_set, config)
        diagnostics["reference_error_min"] = float(reference.min())
        diagnostics["reference_error_max"] = float(reference.max())
    w = id_feasibility(errors, reference)
    if with_optimality:
        opt = optimality(demos, config, w)
        w = {n: w[n] * opt[n] for n in w}
    return w, diagnostics
