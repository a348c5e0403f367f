"""Environments with dynamics variants and the paper's settings (imports neither algos nor harness)."""

from envs.settings import SETTINGS, Demonstrator, Setting, Variant, get_setting, register_all

register_all()

__all__ = ["SETTINGS", "Demonstrator", "Setting", "Variant", "get_setting", "register_all"]
