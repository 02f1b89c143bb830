"""On-line EM reinforcement learning (Yoshimoto, Ishii & Sato 2000) in NumPy."""

from emrl.ngnet import NGnet, NGnetConfig

__all__ = ["NGnet", "NGnetConfig"]
