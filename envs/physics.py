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


def horizontal_root_dims(env: Any) -> tuple[int, ...]:
    """Observation indices of the root's horizontal position (Hopper, Walker2d and HalfCheetah's
    rootx; Swimmer's x and y): the root body's slide joints whose axis has no vertical component.

    On flat ground nothing of these bodies' dynamics depends on them. The observation of this
    project's MuJoCo envs starts with qpos, so a joint's qpos address is its observation index.
    The point mass (not MuJoCo: its position is what it is judged on) has none.
    """
    import mujoco

    u = env.unwrapped
    model = getattr(u, "model", None)
    if not isinstance(model, mujoco.MjModel):
        return ()
    dims = []
    for j in range(model.njnt):
        body = model.jnt_bodyid[j]
        if (
            model.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE
            and model.body_parentid[body] == 0
            and abs(model.jnt_axis[j][2]) < 1e-9
        ):
            dims.append(int(model.jnt_qposadr[j]))
    return tuple(sorted(dims))


def velocity_dims(env: Any) -> tuple[int, ...]:
    """Observation indices of qvel (they follow qpos in this project's MuJoCo observations)."""
    import mujoco

    model = getattr(env.unwrapped, "model", None)
    if not isinstance(model, mujoco.MjModel):
        return ()
    return tuple(range(model.nq, model.nq + model.nv))
