"""Random garbage on the command line: always a clean exit code, never a traceback."""

import numpy as np
import pytest

from emrl import cli, reproduce, run
from suite import rendering
from suite import pendulum

TOKENS = ["tasks", "render", "train", "evaluate", "reproduce", "--tasks", "--presets", "--grid",
          "--backend", "ray", "--workers", "pendulum/swingup", "acrobot/x", "hold=1,2",
          "pendulum", "swingup", "acrobot", "balance",
          "cartpole", "--episodes", "--seed", "--out", "--preset", "presets", "--set",
          "--policy", "--agent", "--state", "1,0", "--version", "--init", "--video", "--plot", "--strobe", "--resume", "--overwrite",
          "--bogus", "-x", "0", "-1", "3", "1e9", "nan", "inf", "abc", "softmax", "gradient",
          "paper", "emrl", "previous", "zero", "reference", "bottom", "gamma=2", "gamma", "=", "a=b",
          "temperature=-1", "hold=0", "critic_net.ridge=x", "out/dir", "/proc/nope/x", ""]


@pytest.mark.parametrize("seed", range(4))
def test_random_argv_never_raises(seed, monkeypatch, tmp_path, capsys):
    monkeypatch.chdir(tmp_path)
    # What a valid command would do is tested elsewhere; here it must only be reached cleanly.
    monkeypatch.setattr(run, "train", lambda *args, **kwargs: run.Run([], None, None))
    monkeypatch.setattr(run, "resume", lambda *args, **kwargs: run.Run([], None, None))
    monkeypatch.setattr(run, "write_run_media", lambda *args, **kwargs: [])
    monkeypatch.setattr(run, "evaluate_run", lambda *args, **kwargs: {})
    monkeypatch.setattr(rendering, "render_policy", lambda *args, **kwargs: [])
    monkeypatch.setattr(reproduce, "run_all", lambda *args, **kwargs: 0)
    monkeypatch.setattr(reproduce, "write_report", lambda *args, **kwargs: {"groups": []})
    rng = np.random.default_rng(seed)
    for _ in range(80):
        argv = list(rng.choice(TOKENS, size=rng.integers(0, 7)))
        try:
            code = cli.main(argv)
        except SystemExit as exit_:  # argparse: --help (0) or a usage error (2)
            code = exit_.code
        assert code in (0, 1, 2), argv
        assert "Traceback" not in capsys.readouterr().err, argv


def test_help_names_the_pendulums_initial_states_and_the_defaults(capsys):
    with pytest.raises(SystemExit):
        cli.main(["render", "--help"])
    render_help = " ".join(capsys.readouterr().out.split())
    assert all(init in render_help for init in pendulum.INITS)
    with pytest.raises(SystemExit):
        cli.main(["train", "--help"])
    train_help = " ".join(capsys.readouterr().out.split())
    assert "episodes to train (default: 40)" in train_help and "(default: 0)" in train_help
    assert "emrl, previous or paper (default: emrl" in train_help
