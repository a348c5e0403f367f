"""Environments with dynamics variants and the paper's settings (imports neither algos nor harness)."""

from envs.settings import MUJOCO_SETTINGS, SETTINGS, Demonstrator, Setting, Variant, get_setting, register_all

register_all()

__all__ = ["MUJOCO_SETTINGS", "SETTINGS", "Demonstrator", "Setting", "Variant", "get_setting", "register_all"]
