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

import functools
import importlib
import re
from collections.abc import Sequence
from pathlib import Path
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


_TOTAL_MASS = re.compile(r'\s+settotalmass="([^"]+)"')


def compile_model(path: str) -> mujoco.MjModel:
    """The model of the XML file at ``path``. A deprecated ``settotalmass`` compiler attribute
    (gymnasium's HalfCheetah has one: MuJoCo then writes a warning into MUJOCO_LOG.TXT in the
    working directory on every compile) is taken out and applied to the compiled model instead,
    with ``mj_setTotalmass``, which scales the masses and inertias as the compiler does."""
    xml = Path(path).read_text()
    found = _TOTAL_MASS.search(xml)
    if found is None:
        return mujoco.MjModel.from_xml_path(path)
    model = mujoco.MjModel.from_xml_string(_TOTAL_MASS.sub("", xml, count=1))
    mujoco.mj_setTotalmass(model, float(found.group(1)))
    return model


@functools.cache
def _compiled_without_deprecations(env_cls: type) -> type:
    """``env_cls`` with its model compiled by ``compile_model``."""

    def _initialize_simulation(self: Any) -> tuple[mujoco.MjModel, mujoco.MjData]:
        model = compile_model(self.fullpath)
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)
        return model, mujoco.MjData(model)

    return type(env_cls.__name__, (env_cls,), {"_initialize_simulation": _initialize_simulation})


def make_variant(base: str, changes: Sequence[Change] = (), **kwargs: Any) -> Any:
    """Entry point: ``base`` is 'module:Class' of a gymnasium MuJoCo env; returns it, changed."""
    module, cls = base.split(":")
    env_cls = _compiled_without_deprecations(getattr(importlib.import_module(module), cls))
    kwargs.setdefault("exclude_current_positions_from_observation", False)
    env = env_cls(**kwargs)
    apply_changes(env.model, env.data, changes)
    return env
