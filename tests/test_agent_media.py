"""A trained agent outside `emrl train`: the Python API, rendering it from any start,
evaluate --video, the episode a run shows, and the version."""

import mediapy
import numpy as np
import pytest

import emrl
import suite
from emrl import cli, run
from suite import evaluation, rollout

pytestmark = pytest.mark.xdist_group("test_agent_media")  # one process trains `acrobot_run`


@pytest.fixture(scope="module")
def acrobot_run(tmp_path_factory):
    """The acrobot after 3 episodes of the emrl preset, through the Python API."""
    out = tmp_path_factory.mktemp("runs") / "acrobot"
    trained = emrl.train("acrobot", "balance", episodes=3, out=out, seed=1, media=False)
    assert isinstance(trained, run.Run) and trained.folder == out
    return trained


def test_train_api_returns_the_run_it_wrote(acrobot_run):
    """emrl.train's rows are the folder's progress rows and its agent the saved one."""
    assert [row["episode"] for row in acrobot_run.rows] == [1, 2, 3]
    saved = emrl.load_agent(acrobot_run.folder)
    states = np.random.default_rng(0).uniform(-0.1, 0.1, (5, 4))
    np.testing.assert_array_equal(saved.agent.deterministic_policy(states),
                                  acrobot_run.agent.agent.deterministic_policy(states))


def test_train_api_takes_overrides_and_refuses_bad_ones():
    """overrides change a preset's value as --set does; a bad key is a ValueError."""
    trained = emrl.train("pendulum", "swingup", episodes=1, overrides={"temperature": 0.25},
                         media=False)
    assert trained.agent.config.temperature == 0.25 and trained.folder is None
    with pytest.raises(ValueError, match="unknown config key"):
        emrl.train("pendulum", "swingup", episodes=1, overrides={"no_such": 1})


def test_render_agent_from_a_given_state_writes_a_video(acrobot_run, tmp_path, capsys):
    """render --agent --state starts the agent's episode at that state and writes the MP4."""
    video, plot = tmp_path / "agent.mp4", tmp_path / "agent.png"
    assert cli.main(["render", "acrobot", "balance", "--agent", str(acrobot_run.folder),
                     "--state", "0.05,-0.05,0,0", "--video", str(video),
                     "--plot", str(plot)]) == 0
    assert capsys.readouterr().out.split() == [str(video), str(plot)]
    frames = mediapy.read_video(video)
    assert len(frames) == 251 and frames[0].std() > 0  # 0 to 10 s, 25 frames a second


def test_render_agent_refuses_another_task_and_a_bad_state(acrobot_run, tmp_path, capsys):
    """An agent of the acrobot is not rendered on the pendulum; a state has 2 nq values."""
    assert cli.main(["render", "pendulum", "swingup", "--agent", str(acrobot_run.folder),
                     "--video", str(tmp_path / "x.mp4")]) == 2
    assert "not of pendulum swingup" in capsys.readouterr().err
    assert cli.main(["render", "acrobot", "balance", "--policy", "zero", "--state", "0,0",
                     "--video", str(tmp_path / "x.mp4")]) == 2
    assert "a acrobot state has 4 values" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_rollout_from_a_state_starts_there():
    """rollout's start replaces the task's initial state, the observation with it."""
    env = suite.load("pendulum", "swingup")
    trajectory = rollout.rollout(env, lambda observation: np.zeros(1),
                                 start=(np.array([2.0]), np.array([-1.0])))
    assert trajectory.qpos[0, 0] == 2.0 and trajectory.qvel[0, 0] == -1.0
    assert len(trajectory.times) == 701


def test_evaluate_video_and_acrobot_fields(acrobot_run, capsys):
    """evaluate --video writes RUN/policy.mp4; the pendulum-only figures are left out."""
    assert cli.main(["evaluate", str(acrobot_run.folder), "--video"]) == 0
    lines = capsys.readouterr().out.splitlines()
    printed = dict(line.split(": ", 1) for line in lines[:-1])
    assert set(printed) == {"episode", "solved", "success_fraction", "mean_return"}
    assert lines[-1] == str(acrobot_run.folder / "policy.mp4")
    assert len(mediapy.read_video(acrobot_run.folder / "policy.mp4")) == 251


def test_the_acrobots_shown_episode_is_the_first_it_balances(monkeypatch):
    """The shown episode starts at the first fixed start whose rollout succeeds, or at the
    first start if none does."""
    env = suite.load("acrobot", "balance")
    qpos, _ = evaluation.initial_states(env, "acrobot")
    zero = lambda states: np.zeros((len(states), 1))  # noqa: E731  (falls from every start)
    _, trajectory = evaluation.shown_episode("acrobot", "balance", zero)
    np.testing.assert_array_equal(trajectory.qpos[0], qpos[0])
    balanced = np.zeros(len(qpos), bool)
    balanced[[2, 5]] = True
    monkeypatch.setattr(evaluation, "rollout_success", lambda *args: balanced)
    _, trajectory = evaluation.shown_episode("acrobot", "balance", zero)
    np.testing.assert_array_equal(trajectory.qpos[0], qpos[2])


def test_version_is_printed(capsys):
    """emrl --version prints the installed version."""
    with pytest.raises(SystemExit) as exit_:
        cli.main(["--version"])
    assert exit_.value.code == 0 and capsys.readouterr().out.startswith("emrl 0.")
