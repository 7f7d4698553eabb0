"""Hydra config groups, shipped as package data and used as ``pkg://fcvp_rl.configs``."""
