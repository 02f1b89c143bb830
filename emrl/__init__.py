"""On-line EM reinforcement learning (Yoshimoto, Ishii & Sato 2000) in NumPy."""

from emrl.ngnet import NGnet, NGnetConfig

__all__ = ["NGnet", "NGnetConfig", "load_agent"]


def load_agent(path):
    """A trained agent from a run folder or its `agent.npz`; `.act(observation)` gives the
    deterministic action for a dm_control observation dict (see `emrl.run.load_agent`)."""
    from emrl.run import load_agent as load  # imports MuJoCo; kept out of `import emrl`

    return load(path)
