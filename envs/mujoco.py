"""Gymnasium v5 MuJoCo environments with one dynamics parameter changed in the compiled model.

A variant is a base environment class plus a tuple of changes ``(kind, targets, value)``:

- ``friction``: sliding friction of the named geoms set to ``value``;
- ``gear_scale``: gear of the named actuators multiplied by ``value`` (a weaker motor);
- ``joint_range``: range of the named hinge joints set to +-``value`` degrees;
- ``gravity``: gravity along -z set to ``value`` (m/s^2).

Changes are written into ``model`` after compilation, then ``mj_setConst`` recomputes the derived
constants (actuator_acc0 and the like) so nothing stale remains. The observation keeps the root x
position (``exclude_current_positions_from_observation=False``), as the paper's code does.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np

Change = tuple[str, tuple[str, ...], float]
KINDS = ("friction", "gear_scale", "joint_range", "gravity")


def _id(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(model, obj, name)
    if i < 0:
        raise ValueError(f"the model has no {obj.name.removeprefix('mjOBJ_').lower()} named {name!r}")
    return i


def apply_changes(model: mujoco.MjModel, data: mujoco.MjData, changes: Sequence[Change]) -> None:
    """Write ``changes`` into the compiled ``model`` and refresh its derived constants."""
    for kind, targets, value in changes:
        if kind == "friction":
            for g in targets:
                model.geom_friction[_id(model, mujoco.mjtObj.mjOBJ_GEOM, g), 0] = value
        elif kind == "gear_scale":
            for a in targets:
                model.actuator_gear[_id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a), 0] *= value
        elif kind == "joint_range":
            for j in targets:
                jid = _id(model, mujoco.mjtObj.mjOBJ_JOINT, j)
                model.jnt_range[jid] = np.deg2rad([-value, value])
                model.jnt_limited[jid] = 1
        elif kind == "gravity":
            model.opt.gravity[:] = [0.0, 0.0, -value]
        else:
            raise ValueError(f"unknown dynamics change {kind!r} (known: {', '.join(KINDS)})")
    mujoco.mj_setConst(model, data)


def make_variant(base: str, changes: Sequence[Change] = (), **kwargs: Any) -> Any:
    """Entry point: ``base`` is 'module:Class' of a gymnasium MuJoCo env; returns it, changed."""
    module, cls = base.split(":")
    env_cls = getattr(importlib.import_module(module), cls)
    kwargs.setdefault("exclude_current_positions_from_observation", False)
    env = env_cls(**kwargs)
    apply_changes(env.model, env.data, changes)
    return env
