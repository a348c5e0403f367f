"""Demonstrations: validated trajectory types, the project's file format, building from experts.

File format (``.npz``, one file per demonstrator, format version 1):

- ``observations``: (sum_i (T_i + 1), obs_dim) float64, trajectories concatenated;
- ``states``: (sum_i (T_i + 1), state_dim) float64, the full physics state per step (what
  ``set_state`` takes: the position for the point mass, qpos ++ qvel for MuJoCo);
- ``actions``: (sum_i T_i, act_dim) float64; ``rewards``: (sum_i T_i,) float64 true rewards;
- ``lengths``: (N,) int64, T_i per trajectory;
- ``meta``: a JSON string: format version, setting, demonstrator, gym_id, seed.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from envs.physics import get_state

FORMAT_VERSION = 1


class DemonstrationError(ValueError):
    """A demonstration file is missing, corrupt or does not match what it is used for."""


@dataclass(frozen=True)
class Trajectory:
    """One demonstration xi. obs: (T+1, obs_dim), states: (T+1, state_dim), actions: (T, act_dim)."""

    observations: np.ndarray
    states: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray

    def __post_init__(self) -> None:
        t = len(self.actions)
        if t < 1:
            raise DemonstrationError("a trajectory needs at least one transition")
        for name, arr, rows, ndim in (
            ("observations", self.observations, t + 1, 2),
            ("states", self.states, t + 1, 2),
            ("actions", self.actions, t, 2),
            ("rewards", self.rewards, t, 1),
        ):
            if arr.ndim != ndim or len(arr) != rows:
                raise DemonstrationError(
                    f"trajectory {name} has shape {arr.shape}, expected {rows} rows and {ndim} dims"
                )
            if not np.all(np.isfinite(arr)):
                raise DemonstrationError(f"trajectory {name} contains NaN or inf")

    def __len__(self) -> int:
        return len(self.actions)

    @property
    def ret(self) -> float:
        return float(self.rewards.sum())


@dataclass(frozen=True)
class DemonstrationSet:
    """All demonstrations of one demonstrator, with where they came from."""

    setting: str
    demonstrator: str
    gym_id: str
    trajectories: tuple[Trajectory, ...]
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.trajectories:
            raise DemonstrationError(f"demonstrator {self.demonstrator!r} has no trajectories")
        first = self.trajectories[0]
        for i, tr in enumerate(self.trajectories):
            for name in ("observations", "states", "actions"):
                if getattr(tr, name).shape[1] != getattr(first, name).shape[1]:
                    raise DemonstrationError(
                        f"trajectory {i} of {self.demonstrator!r}: {name} width differs from trajectory 0"
                    )

    def __len__(self) -> int:
        return len(self.trajectories)

    @property
    def obs_dim(self) -> int:
        return self.trajectories[0].observations.shape[1]

    def content_hash(self) -> str:
        """sha256 of every trajectory's observations, states and actions, in order (hex)."""
        h = hashlib.sha256()
        for tr in self.trajectories:
            for arr in (tr.observations, tr.states, tr.actions):
                a = np.ascontiguousarray(arr, dtype=np.float64)
                h.update(str(a.shape).encode())
                h.update(a.tobytes())
        return h.hexdigest()

    def subset_indices(self, fraction: float, seed: int) -> np.ndarray:
        """Sorted indices of the deterministic-by-seed subset of round(fraction * N) trajectories
        (at least one); every trajectory for fraction 1."""
        if not 0 < fraction <= 1:
            raise ValueError(f"fraction must be in (0, 1], got {fraction}")
        if fraction == 1:
            return np.arange(len(self))
        n = max(1, round(fraction * len(self)))
        return np.sort(np.random.default_rng(seed).permutation(len(self))[:n])

    def subset(self, fraction: float, seed: int) -> DemonstrationSet:
        """A deterministic-by-seed subset of round(fraction * N) trajectories (at least one)."""
        return self.select(self.subset_indices(fraction, seed))

    def select(self, idx: np.ndarray) -> DemonstrationSet:
        """The trajectories at ``idx``, in that order."""
        return DemonstrationSet(
            self.setting,
            self.demonstrator,
            self.gym_id,
            tuple(self.trajectories[i] for i in idx),
            self.seed,
        )

    # files -------------------------------------------------------------------------------
    def save(self, path: Path) -> None:
        """Write atomically: a crash leaves either the old file or the new one, never half."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        trs = self.trajectories
        meta = {
            "format_version": FORMAT_VERSION,
            "setting": self.setting,
            "demonstrator": self.demonstrator,
            "gym_id": self.gym_id,
            "seed": self.seed,
        }
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp.npz")
        os.close(fd)
        try:
            np.savez_compressed(
                tmp,
                observations=np.concatenate([t.observations for t in trs]),
                states=np.concatenate([t.states for t in trs]),
                actions=np.concatenate([t.actions for t in trs]),
                rewards=np.concatenate([t.rewards for t in trs]),
                lengths=np.array([len(t) for t in trs], dtype=np.int64),
                meta=np.array(json.dumps(meta)),
            )
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)

    @classmethod
    def load(
        cls, path: Path, *, expect_setting: str | None = None, expect_demonstrator: str | None = None
    ) -> DemonstrationSet:
        path = Path(path)
        if not path.is_file():
            raise DemonstrationError(f"demonstration file {path} does not exist")
        if not zipfile.is_zipfile(path):
            raise DemonstrationError(f"demonstration file {path} is corrupt: not a whole .npz archive")
        try:
            with np.load(path, allow_pickle=False) as f:
                data = {k: f[k] for k in ("observations", "states", "actions", "rewards", "lengths", "meta")}
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as exc:
            raise DemonstrationError(f"demonstration file {path} is corrupt or incomplete ({exc})") from None
        try:
            meta = json.loads(str(data["meta"]))
        except json.JSONDecodeError:
            raise DemonstrationError(f"demonstration file {path} has unreadable metadata") from None
        if meta.get("format_version") != FORMAT_VERSION:
            raise DemonstrationError(
                f"demonstration file {path} has format version {meta.get('format_version')}, "
                f"this harness reads {FORMAT_VERSION}"
            )
        for key, want in (("setting", expect_setting), ("demonstrator", expect_demonstrator)):
            if want is not None and meta.get(key) != want:
                raise DemonstrationError(f"demonstration file {path} is for {key} {meta.get(key)!r}, expected {want!r}")
        lengths = data["lengths"]
        if lengths.ndim != 1 or np.any(lengths < 1):
            raise DemonstrationError(f"demonstration file {path} has invalid trajectory lengths")
        n_pairs, n_states = int(lengths.sum()), int((lengths + 1).sum())
        for key, rows in (("observations", n_states), ("states", n_states), ("actions", n_pairs), ("rewards", n_pairs)):
            if len(data[key]) != rows:
                raise DemonstrationError(
                    f"demonstration file {path}: {key} has {len(data[key])} rows, lengths imply {rows}"
                )
        s_ends = np.cumsum(lengths + 1)[:-1]
        a_ends = np.cumsum(lengths)[:-1]
        try:
            trs = tuple(
                Trajectory(o, s, a, r)
                for o, s, a, r in zip(
                    np.split(data["observations"], s_ends),
                    np.split(data["states"], s_ends),
                    np.split(data["actions"], a_ends),
                    np.split(data["rewards"], a_ends),
                )
            )
            return cls(meta["setting"], meta["demonstrator"], meta["gym_id"], trs, int(meta.get("seed", 0)))
        except DemonstrationError as exc:
            raise DemonstrationError(f"demonstration file {path}: {exc}") from None


def rollout(env: Any, act: Callable[[np.ndarray], np.ndarray], seed: int) -> Trajectory:
    """One episode of ``act`` in ``env``, with the full physics state at every step."""
    obs, _ = env.reset(seed=seed)
    observations, states, actions, rewards = [obs], [get_state(env)], [], []
    done = False
    while not done:
        action = np.asarray(act(obs), dtype=np.float64)
        obs, reward, terminated, truncated, _ = env.step(action)
        observations.append(obs)
        states.append(get_state(env))
        actions.append(action)
        rewards.append(reward)
        done = terminated or truncated
    return Trajectory(
        np.asarray(observations, dtype=np.float64),
        np.asarray(states, dtype=np.float64),
        np.asarray(actions, dtype=np.float64),
        np.asarray(rewards, dtype=np.float64),
    )


def episode_returns(env: Any, act: Callable[[np.ndarray], np.ndarray], episodes: int, seed: int) -> list[float]:
    """True returns of ``episodes`` episodes of ``act``, episode k reset with ``seed + k``."""
    return [ret for ret, _ in episode_outcomes(env, act, episodes, seed)]


SUCCESS_KEY = "is_success"
"""The step info's key of an environment that defines success (the robot arm: the goal reached),
as stable-baselines3 reads it; set on an episode's last step."""


def episode_outcomes(
    env: Any, act: Callable[[np.ndarray], np.ndarray], episodes: int, seed: int
) -> list[tuple[float, bool | None]]:
    """(true return, success) of ``episodes`` episodes of ``act``, episode k reset with ``seed +
    k``; success is the last step's ``info[SUCCESS_KEY]``, None where the environment reports
    none."""
    out: list[tuple[float, bool | None]] = []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        rewards: list[float] = []
        done, info = False, {}
        while not done:
            obs, reward, terminated, truncated, info = env.step(np.asarray(act(obs), dtype=np.float64))
            rewards.append(reward)
            done = terminated or truncated
        success = info.get(SUCCESS_KEY)  # summed as Trajectory.ret sums
        out.append((float(np.asarray(rewards, dtype=np.float64).sum()), None if success is None else bool(success)))
    return out
