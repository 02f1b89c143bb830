"""On-line EM reinforcement learning (Yoshimoto, Ishii & Sato 2000) in NumPy."""
