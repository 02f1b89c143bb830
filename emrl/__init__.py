"""On-line EM reinforcement learning (Yoshimoto, Ishii & Sato 2000) in NumPy.

    import emrl
    trained = emrl.train("pendulum", "swingup", preset="emrl", episodes=40, out="runs/p")
    trained.episodes_to_success, trained.rows[-1], trained.agent.act(observation)
    agent = emrl.load_agent("runs/p")
"""

from emrl.ngnet import NGnet, NGnetConfig

__all__ = ["NGnet", "NGnetConfig", "load_agent", "train"]


def train(domain: str, task: str, preset: str = "emrl", episodes: int = 40, out=None,
          seed: int = 0, overrides: dict | None = None, media: bool = True, progress=None):
    """Trains a preset (its values changed by `overrides`, as `--set` does) and returns the
    run (`emrl.run.Run`: progress rows, agent, folder); writes the run folder `out` if given,
    with the video and figures unless `media` is false; `progress(row)` after each episode."""
    import pathlib

    from emrl import presets, run  # import MuJoCo; kept out of `import emrl`

    overrides = {key: ",".join(map(str, value)) if isinstance(value, (tuple, list))
                 else str(value) for key, value in (overrides or {}).items()}
    config = presets.with_overrides(presets.preset(domain, task, preset), overrides)
    if out is None:
        return run.train(config, seed, episodes, None, progress=progress, media=media,
                         preset=preset, overrides=overrides)
    with run.folder_lock(out):  # the folder checked and written by this run alone
        run.prepare_run_folder(pathlib.Path(out))
        return run.train(config, seed, episodes, pathlib.Path(out), progress=progress,
                         media=media, preset=preset, overrides=overrides)


def load_agent(path):
    """A trained agent from a run folder or its `agent.npz`; `.act(observation)` gives the
    deterministic action for a dm_control observation dict (see `emrl.run.load_agent`)."""
    from emrl.run import load_agent as load  # imports MuJoCo; kept out of `import emrl`

    return load(path)
