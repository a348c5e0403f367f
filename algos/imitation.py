"""What every stage-2 learner shares: its result (the learning curve, and the success rate where
the imitator defines success), the evaluation callback, the deterministic evaluation on the
imitator, and the checkpoint folder written atomically and resumed from.

The learners: weighted GAIfO (algos.gaifo) and the goal VAE (algos.goal_vae).
"""

from __future__ import annotations

import pickle
import shutil
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from algos.demonstrations import episode_outcomes
from algos.nets import EnvFactory

CHECKPOINT_STATE = "discriminator.pt"
"""The checkpoint folder's torch file of the learner's state, its curve included (the name is
GAIfO's, whose state is its discriminator's; the goal VAE keeps its model there)."""

OnEval = Callable[[int, float, float | None, Mapping[str, float]], None]
"""Called after each evaluation with (steps, expected return, success rate or None, training
diagnostics): the diagnostics are the learner's means over its iterations since the previous
evaluation, by name (GAIfO's discriminator: ``WeightedGaifo.training_diagnostics``), empty where
the learner keeps none."""


@dataclass
class ImitationResult:
    curve: list[tuple[int, float]] = field(default_factory=list)
    """(steps, expected return) at each evaluation: environment steps for GAIfO, training pairs
    seen for the goal VAE."""
    disc_loss: list[float] = field(default_factory=list)
    """GAIfO's discriminator loss per iteration; the goal VAE's training loss per iteration."""
    success: list[tuple[int, float]] = field(default_factory=list)
    """(steps, success rate) at each evaluation, where the imitator reports success (the robot
    arm); empty elsewhere."""
    training: list[tuple[int, dict[str, float]]] = field(default_factory=list)
    """(steps, the learner's training diagnostics since the previous evaluation) at each
    evaluation that had any (GAIfO's discriminator statistics); empty for other learners."""

    @property
    def final_return(self) -> float:
        return self.curve[-1][1]

    @property
    def best_return(self) -> float:
        return max(r for _, r in self.curve)

    @property
    def final_success(self) -> float | None:
        return self.success[-1][1] if self.success else None


def evaluate_act(
    act: Callable[[np.ndarray], np.ndarray], make_env: EnvFactory, episodes: int, seed: int
) -> tuple[float, float | None]:
    """Mean true return of ``episodes`` episodes of ``act`` on a fresh imitator env (episode k
    reset with ``seed + k``), and the share that succeeded (None where the env reports no
    success)."""
    env = make_env()
    outcomes = episode_outcomes(env, act, episodes, seed)
    env.close()
    ret = float(np.mean([r for r, _ in outcomes]))
    flags = [s for _, s in outcomes]
    return ret, None if any(s is None for s in flags) else float(np.mean([bool(s) for s in flags]))


def evaluate_into(
    result: ImitationResult,
    steps: int,
    act: Callable[[np.ndarray], np.ndarray],
    make_env: EnvFactory,
    episodes: int,
    seed: int,
    save: Callable[[], None] | None,
    on_eval: OnEval | None,
    training: Mapping[str, float] | None = None,
) -> float:
    """One evaluation of a learner (``evaluate_act``) at ``steps``: recorded in ``result``, then the
    learner's checkpoint written (``save``), then ``on_eval`` told (with ``training``, the
    learner's diagnostics since its previous evaluation); returns the expected return."""
    ret, success = evaluate_act(act, make_env, episodes, seed)
    result.curve.append((int(steps), float(ret)))
    if success is not None:
        result.success.append((int(steps), float(success)))
    if training:
        result.training.append((int(steps), {k: float(v) for k, v in training.items()}))
    if save is not None:
        save()
    if on_eval:
        on_eval(int(steps), ret, success, dict(training or {}))
    return ret


def _previous(path: Path) -> Path:
    """Where ``save_checkpoint`` keeps the last checkpoint while it renames the new one in."""
    return path.with_name(path.name + ".old")


def save_checkpoint(path: Path, write: Callable[[Path], None]) -> None:
    """A checkpoint folder written atomically: ``write`` fills a fresh temporary folder, which
    then replaces ``path`` (a crash leaves the previous checkpoint whole)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    write(tmp)
    old = _previous(path)
    shutil.rmtree(old, ignore_errors=True)
    if path.exists():
        path.rename(old)
    tmp.rename(path)
    shutil.rmtree(old, ignore_errors=True)


def has_checkpoint(path: Path) -> bool:
    """Whether ``path`` holds a whole checkpoint written by ``save_checkpoint``, or the previous
    one that a kill between its two renames left beside it."""
    return (Path(path) / CHECKPOINT_STATE).exists() or (
        not Path(path).exists() and (_previous(Path(path)) / CHECKPOINT_STATE).exists()
    )


def recover_checkpoint(path: Path) -> None:
    """Put back the previous checkpoint that a kill between ``save_checkpoint``'s two renames
    left beside ``path``."""
    if not Path(path).exists() and _previous(Path(path)).exists():
        _previous(Path(path)).rename(path)


class UnreadableCheckpoint(Exception):
    """A checkpoint's state file that torch's weights_only loader refuses: damaged, or written by
    an older version of the harness (whose files held numpy objects), or crafted."""


def read_state(folder: Path) -> dict[str, Any]:
    """A checkpoint folder's state (tensors and plain values only: read with weights_only, so a
    crafted file runs no code); ``UnreadableCheckpoint`` names the file where that fails."""
    path = Path(folder) / CHECKPOINT_STATE
    try:
        state = torch.load(path, weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError, KeyError) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise UnreadableCheckpoint(f"{path}: {first}") from None
    if not isinstance(state, dict) or "curve" not in state:
        raise UnreadableCheckpoint(f"{path}: not a harness checkpoint (no curve)")
    return state


def set_aside_unreadable(path: Path) -> str | None:
    """Move a checkpoint folder that ``read_state`` refuses to ``<path>.unreadable`` (replacing an
    older one there), so that the learner starts afresh; returns why, or None where ``path``
    holds a readable checkpoint or none."""
    path = Path(path)
    if not has_checkpoint(path):
        return None
    recover_checkpoint(path)
    try:
        read_state(path)
    except UnreadableCheckpoint as e:
        aside = path.with_name(path.name + ".unreadable")
        shutil.rmtree(aside, ignore_errors=True)
        path.rename(aside)
        return str(e)
    return None


def checkpoint_curve(path: Path) -> list[tuple[int, float]]:
    """The evaluations (steps, return) a checkpoint holds; [] where ``path`` has none."""
    path = Path(path)
    if not has_checkpoint(path):
        return []
    state = read_state(path if path.exists() else _previous(path))
    return [(int(t), float(r)) for t, r in state["curve"]]
