"""Experts that produce demonstrations: a scripted waypoint follower for the point-mass world, and
PPO or SAC experts trained by the project's own command for each MuJoCo dynamics variant.

The scripted expert knows its own dynamics (rotation and gain of the actions), so every
demonstrator is an expert for its own body, as in the paper: their demonstrations differ only
because their dynamics differ.
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from algos.demonstrations import DemonstrationSet, Trajectory, episode_returns, rollout
from algos.rl import ACTIVATIONS, deterministic_act
from algos.seeds import EVAL_SEED_OFFSET, EXPERT_EVAL_SEED
from envs.physics import get_state


class WaypointExpert:
    """Heads to each waypoint in turn at full speed; adds Gaussian action noise for diversity.

    The environment gives the handles: ``waypoint_position(obs)`` (where its controlled point is),
    ``waypoint_step`` (how far one step moves it at most), ``waypoint_action(delta)`` (the action
    for a displacement) and ``waypoint_radius`` (when a waypoint counts as reached)."""

    def __init__(self, env: Any, route: Sequence[Sequence[float]], noise: float, seed: int) -> None:
        self.base = env.unwrapped
        self.route = [np.asarray(p, dtype=np.float64) for p in route]
        self.noise = noise
        self.rng = np.random.default_rng(seed)
        self.action_dim = int(self.base.action_space.shape[0])
        self.target = 0

    def reset(self) -> None:
        self.target = 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        pos = self.base.waypoint_position(obs)
        radius = self.base.waypoint_radius
        while self.target < len(self.route) - 1 and np.linalg.norm(self.route[self.target] - pos) < radius:
            self.target += 1
        action = step_toward(self.base, pos, self.route[self.target]) + self.noise * self.rng.standard_normal(
            self.action_dim
        )
        return np.clip(action, -1.0, 1.0)


def step_toward(base: Any, pos: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The action that moves the controlled point from ``pos`` toward ``target``, by one
    ``waypoint_step`` at most (the environment's handles, as WaypointExpert describes)."""
    delta = np.asarray(target, dtype=np.float64) - pos
    dist = float(np.linalg.norm(delta))
    if dist > base.waypoint_step:
        delta *= base.waypoint_step / dist
    return np.asarray(base.waypoint_action(delta))


def scripted_demonstrations(
    env: Any,
    setting: str,
    demonstrator: str,
    route: Sequence[Sequence[float]],
    count: int,
    seed: int,
    noise: float = 0.1,
    progress: Callable[[int], None] | None = None,
) -> DemonstrationSet:
    """``count`` demonstrations of the waypoint expert in ``env``, episode i seeded ``seed + i``."""
    expert = WaypointExpert(env, route, noise, seed)
    trajectories = []
    for i in range(count):
        expert.reset()
        trajectories.append(rollout(env, expert, seed=seed + i))
        if progress:
            progress(1)
    return DemonstrationSet(setting, demonstrator, env.spec.id, tuple(trajectories), seed)


CEILING_EPISODES = 100
"""Episodes the point mass's planner is averaged over for the ceiling (its starts are random)."""


def imitator_ceiling(setting: Any, experts_root: Path | None = None) -> float | None:
    """The best return the imitator is known to reach: the ceiling of every stage-2 result.

    A scripted setting (the point mass): its planner, the imitator's waypoint expert along the
    shortest route (``setting.imitator_expert``) with no noise, over ``CEILING_EPISODES`` episodes
    seeded as GAIfO's evaluations are. Otherwise the imitator's committed expert's recorded
    expected return (``experts_root/<imitator>/meta.json``), None if it has none.
    """
    if "route" in setting.imitator_expert:
        env = setting.imitator.make()
        expert = WaypointExpert(env, setting.imitator_expert["route"], 0.0, seed=0)
        returns = []
        for k in range(CEILING_EPISODES):
            expert.reset()
            returns += episode_returns(env, expert, 1, seed=EVAL_SEED_OFFSET + k)
        env.close()
        return float(np.mean(returns))
    meta = Path(experts_root) / setting.imitator.name / "meta.json" if experts_root is not None else None
    if meta is None or not meta.is_file():
        return None
    return float(json.loads(meta.read_text())["return_mean"])


# --- trained experts for MuJoCo dynamics ----------------------------------------------------------

EXPERT_ALGORITHMS = ("ppo", "sac")


@dataclass(frozen=True)
class ExpertConfig:
    """An expert's recipe: PPO with observation and reward normalisation (the default), or SAC.

    Fields marked PPO or SAC are read by that algorithm only; the others by both."""

    steps: int = 1_000_000
    """Environment steps of this training call (added to any earlier budget when resuming)."""
    algorithm: str = "ppo"
    """'ppo' (on-policy; a committed expert can be trained further) or 'sac' (off-policy; trained
    from scratch only, since its replay buffer and critics are not kept)."""
    n_envs: int = 8
    n_steps: int = 256
    """PPO: steps per env per update (2048 per update with 8 envs)."""
    batch_size: int = 256
    """PPO: minibatch of each epoch; SAC: batch of each gradient step."""
    n_epochs: int = 10
    """PPO: epochs per update."""
    learning_rate: float = 3e-4
    gamma: float = 0.99
    """Discount (0.9999 for Swimmer, whose reward is slow to come)."""
    gae_lambda: float = 0.95
    """PPO: GAE's lambda."""
    learning_starts: int = 10_000
    """SAC: uniformly random steps that fill the replay buffer before the first gradient step."""
    buffer_size: int = 1_000_000
    """SAC: replay buffer capacity in transitions."""
    tau: float = 0.005
    """SAC: Polyak step of the target critics."""
    norm_obs: bool = True
    """Standardise observations with running statistics (VecNormalize), frozen in the expert."""
    norm_reward: bool = True
    """Scale rewards by a running estimate of the discounted return's std (VecNormalize)."""
    hidden: tuple[int, ...] = (64, 64)
    activation: str = "tanh"
    """Hidden activation: 'tanh' or 'relu' (SAC's usual)."""
    eval_episodes: int = 10

    def __post_init__(self) -> None:
        if self.algorithm not in EXPERT_ALGORITHMS:
            raise ValueError(f"unknown expert algorithm {self.algorithm!r} (known: {', '.join(EXPERT_ALGORITHMS)})")
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"unknown activation {self.activation!r} (known: {', '.join(ACTIVATIONS)})")


POLICY_FILE = "policy.pt"
"""An expert's policy: its parameters and its spaces' shapes, tensors and plain values only (read
with torch's weights_only, so a crafted file in the experts folder runs no code)."""


class ExpertPolicy:
    """A committed expert: an SB3 policy (PPO's actor-critic or SAC's actor) plus the observation
    normalisation it was trained with.

    Files in its folder: ``policy.pt`` (the policy's state dict, SAC's actor's alone, the
    observation size and the action bounds), ``obs_stats.npz`` (mean, var, clip, epsilon of
    VecNormalize; the identity where observations were not normalised) and ``meta.json``
    (algorithm, budget, returns, recipe: the layers the policy is rebuilt with).
    """

    def __init__(self, folder: Path) -> None:
        folder = Path(folder)
        if not (folder / POLICY_FILE).is_file():
            raise FileNotFoundError(f"no expert policy in {folder} (train it with `harness experts train`)")
        self.meta = json.loads((folder / "meta.json").read_text())
        recipe = self.meta["recipe"]
        self.policy = load_policy(
            folder / POLICY_FILE,
            tuple(recipe["hidden"]),
            self.meta.get("algorithm", "ppo"),
            recipe.get("activation", "tanh"),
        )
        self._act = deterministic_act(self.policy)  # = the policy's deterministic predict
        with np.load(folder / "obs_stats.npz", allow_pickle=False) as f:
            self.mean, self.var = f["mean"], f["var"]
            self.clip, self.eps = float(f["clip"]), float(f["epsilon"])

    def normalise(self, obs: np.ndarray) -> np.ndarray:
        return np.clip((obs - self.mean) / np.sqrt(self.var + self.eps), -self.clip, self.clip)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic action(s) for raw observation(s): (obs_dim,) or (n, obs_dim)."""
        return self._act(self.normalise(np.asarray(obs)))


def save_policy(policy: Any, path: Path) -> None:
    """An SB3 policy as POLICY_FILE: an actor-critic policy's state dict, or SAC's actor's alone
    (its critics are not needed to act), and the spaces' shapes."""
    import torch
    from stable_baselines3.sac.policies import SACPolicy

    space = policy.action_space
    weights = policy.actor.state_dict() if isinstance(policy, SACPolicy) else policy.state_dict()
    torch.save(
        {
            "state_dict": weights,
            "obs_dim": int(policy.observation_space.shape[0]),
            "action_low": torch.as_tensor(space.low),
            "action_high": torch.as_tensor(space.high),
        },
        path,
    )


def load_policy(path: Path, hidden: tuple[int, ...], algorithm: str = "ppo", activation: str = "tanh") -> Any:
    """The policy of ``hidden`` layers that ``save_policy`` wrote (no unpickling): PPO's
    actor-critic policy, or for 'sac' SAC's policy with the saved actor (its critics untrained:
    it only acts)."""
    import torch
    from gymnasium import spaces
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.sac.policies import SACPolicy

    blob = torch.load(path, map_location="cpu", weights_only=True)
    low, high = blob["action_low"].numpy(), blob["action_high"].numpy()
    obs_space = spaces.Box(-np.inf, np.inf, shape=(int(blob["obs_dim"]),), dtype=np.float32)
    action_space = spaces.Box(low, high, dtype=low.dtype)
    act_fn = ACTIVATIONS[activation]
    if algorithm == "sac":
        sac = SACPolicy(obs_space, action_space, lambda _: 0.0, net_arch=list(hidden), activation_fn=act_fn)
        sac.actor.load_state_dict(blob["state_dict"])
        sac.set_training_mode(False)
        return sac
    if algorithm != "ppo":
        raise ValueError(f"unknown expert algorithm {algorithm!r} in {path}")
    policy = ActorCriticPolicy(obs_space, action_space, lambda _: 0.0, net_arch=list(hidden), activation_fn=act_fn)
    policy.load_state_dict(blob["state_dict"])
    policy.set_training_mode(False)
    return policy


def continuation_problem(folder: Path, algorithm: str) -> str | None:
    """Why the expert in ``folder`` cannot be trained further with ``algorithm`` (None if it can,
    or if there is none): a SAC expert keeps no replay buffer or critics, and one algorithm does
    not continue another's policy."""
    meta = Path(folder) / "meta.json"
    if not (Path(folder) / POLICY_FILE).is_file() or not meta.is_file():
        return None
    committed = json.loads(meta.read_text()).get("algorithm", "ppo")
    if committed != algorithm:
        return f"the expert in {folder} was trained with {committed}, so {algorithm} cannot continue it: train afresh"
    if algorithm == "sac":
        return f"the expert in {folder} is a SAC expert, which is trained from scratch only (its replay buffer and critics are not kept): train afresh"
    return None


def train_expert(
    make_env: Callable[[], Any],
    folder: Path,
    config: ExpertConfig,
    seed: int,
    resume: bool = True,
) -> dict[str, Any]:
    """Train (or continue training, PPO only) the expert in ``folder``; writes its three files
    atomically. Raises ValueError before training where ``continuation_problem`` finds one."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.running_mean_std import RunningMeanStd
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from algos.rl import quiet

    folder = Path(folder)
    resume = resume and (folder / POLICY_FILE).is_file()
    if resume and (problem := continuation_problem(folder, config.algorithm)):
        raise ValueError(problem)
    venv = VecNormalize(
        DummyVecEnv([make_env for _ in range(config.n_envs)]),
        gamma=config.gamma,
        norm_obs=config.norm_obs,
        norm_reward=config.norm_reward,
    )
    venv.seed(seed)
    common: dict[str, Any] = {
        "policy": "MlpPolicy",
        "env": venv,
        "learning_rate": config.learning_rate,
        "batch_size": config.batch_size,
        "gamma": config.gamma,
        "policy_kwargs": {"net_arch": list(config.hidden), "activation_fn": ACTIVATIONS[config.activation]},
        "seed": seed,
        "device": "cpu",
        "verbose": 0,
    }
    if config.algorithm == "sac":
        model = quiet(
            SAC(**common, buffer_size=config.buffer_size, learning_starts=config.learning_starts, tau=config.tau)
        )
    else:
        model = quiet(PPO(**common, n_steps=config.n_steps, n_epochs=config.n_epochs, gae_lambda=config.gae_lambda))
    previous = 0
    if resume:
        old = ExpertPolicy(folder)
        model.policy.load_state_dict(old.policy.state_dict())
        if config.norm_obs:
            live = cast(RunningMeanStd, venv.obs_rms)
            live.mean, live.var = old.mean.copy(), old.var.copy()
            live.count = float(old.meta.get("obs_count", 1e4))
        previous = int(old.meta.get("steps", 0))
    started = time.perf_counter()
    model.learn(total_timesteps=config.steps)
    seconds = time.perf_counter() - started
    tmp = folder.with_name(folder.name + ".tmp")
    tmp.mkdir(parents=True, exist_ok=True)
    save_policy(model.policy, tmp / POLICY_FILE)
    if config.norm_obs:
        rms = cast(RunningMeanStd, venv.obs_rms)
        mean, var, clip, epsilon, count = rms.mean, rms.var, venv.clip_obs, venv.epsilon, float(rms.count)
    else:  # the identity: (obs - 0) / sqrt(1 + 0), unclipped
        dim = int(np.prod(cast(tuple[int, ...], venv.observation_space.shape)))
        mean, var, clip, epsilon, count = np.zeros(dim), np.ones(dim), np.inf, 0.0, 0.0
    np.savez(tmp / "obs_stats.npz", mean=mean, var=var, clip=clip, epsilon=epsilon)
    meta = {
        "algorithm": config.algorithm,
        "steps": previous + config.steps,
        "seed": seed,
        "obs_count": count,
        "recipe": asdict(config),
        "train_seconds_last_call": seconds,
    }
    (tmp / "meta.json").write_text(json.dumps(meta, indent=2))
    expert = ExpertPolicy(tmp)
    returns = episode_returns(make_env(), expert, config.eval_episodes, seed=EXPERT_EVAL_SEED)
    meta.update({"return_mean": float(np.mean(returns)), "return_std": float(np.std(returns)), "returns": returns})
    (tmp / "meta.json").write_text(json.dumps(meta, indent=2))
    if folder.exists():
        shutil.rmtree(folder)
    tmp.rename(folder)
    return meta


def expert_demonstrations(
    make_env: Callable[[], Any],
    expert: ExpertPolicy,
    setting: str,
    demonstrator: str,
    count: int,
    seed: int,
    batch: int = 32,
    progress: Callable[[int], None] | None = None,
) -> DemonstrationSet:
    """``count`` deterministic episodes of ``expert``, episode i reset with seed ``seed + i``.

    ``batch`` envs step in lockstep with one policy forward for all of them, so rolling out
    hundreds of 1000-step episodes costs little more than the simulation itself.
    """
    envs = [make_env() for _ in range(min(batch, count))]
    buffers: list[dict[str, list] | None] = [None] * len(envs)
    episode_of = [-1] * len(envs)
    done_trajs: dict[int, Trajectory] = {}
    next_episode = 0
    obs = np.zeros((len(envs), envs[0].observation_space.shape[0]))

    def start(slot: int) -> bool:
        nonlocal next_episode
        if next_episode >= count:
            buffers[slot] = None
            return False
        o, _ = envs[slot].reset(seed=seed + next_episode)
        episode_of[slot] = next_episode
        next_episode += 1
        buffers[slot] = {"obs": [o], "states": [get_state(envs[slot])], "actions": [], "rewards": []}
        obs[slot] = o
        return True

    for slot in range(len(envs)):
        start(slot)
    while any(b is not None for b in buffers):
        actions = expert(obs)
        for slot, env in enumerate(envs):
            buf = buffers[slot]
            if buf is None:
                continue
            o, r, terminated, truncated, _ = env.step(actions[slot])
            buf["obs"].append(o)
            buf["states"].append(get_state(env))
            buf["actions"].append(np.asarray(actions[slot], dtype=np.float64))
            buf["rewards"].append(float(r))
            obs[slot] = o
            if terminated or truncated:
                done_trajs[episode_of[slot]] = Trajectory(
                    np.asarray(buf["obs"], dtype=np.float64),
                    np.asarray(buf["states"], dtype=np.float64),
                    np.asarray(buf["actions"], dtype=np.float64),
                    np.asarray(buf["rewards"], dtype=np.float64),
                )
                if progress:
                    progress(1)
                start(slot)
    env_id = envs[0].spec.id
    for env in envs:
        env.close()
    return DemonstrationSet(setting, demonstrator, env_id, tuple(done_trajs[i] for i in range(count)), seed)
