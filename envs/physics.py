"""The full physics state of any environment of this project, read and written one way.

The point mass has ``get_state`` / ``set_state`` of its own; a gymnasium MuJoCo env's state is
qpos ++ qvel (``state_vector``), written back with ``set_state(qpos, qvel)`` (which runs
mj_forward). ``set_state`` returns the observation at the new state, so a caller can check it.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def get_state(env: Any) -> np.ndarray:
    """(state_dim,) float64: everything needed to put a simulator back onto this moment."""
    u = env.unwrapped
    if hasattr(u, "get_state"):
        return np.asarray(u.get_state(), dtype=np.float64)
    return np.asarray(u.state_vector(), dtype=np.float64).copy()


def set_state(env: Any, state: np.ndarray) -> np.ndarray:
    """Put ``env`` onto ``state`` (from ``get_state``) and return the observation there."""
    u = env.unwrapped
    state = np.asarray(state, dtype=np.float64)
    if hasattr(u, "get_state"):
        return np.asarray(u.set_state(state), dtype=np.float64)
    nq, nv = u.model.nq, u.model.nv
    if state.shape != (nq + nv,):
        raise ValueError(f"MuJoCo state must have shape ({nq + nv},) = qpos ({nq}) ++ qvel ({nv}), got {state.shape}")
    u.set_state(state[:nq], state[nq:])
    return np.asarray(u._get_obs(), dtype=np.float64)
