"""`emrl train` / `emrl evaluate` and the run folder: files, refusal, determinism, loading."""

import csv

import numpy as np
import pytest

import emrl
import suite
from emrl import cli, npzfile, run
from emrl.agent import Agent
from emrl.presets import preset
from suite import progress as progress_file

pytestmark = pytest.mark.xdist_group("test_run")  # one process trains `pendulum_run` once


@pytest.fixture(scope="module")
def pendulum_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "pendulum"
    assert cli.main(["train", "pendulum", "swingup", "--episodes", "2", "--seed", "3",
                     "--out", str(out)]) == 0
    return out


def test_train_writes_the_run_folder(pendulum_run):
    for name in run.RUN_FILES:
        assert (pendulum_run / name).stat().st_size > 0, name
    with open(pendulum_run / "progress.csv", newline="") as file:
        reader = csv.DictReader(file)
        assert tuple(reader.fieldnames) == run.PROGRESS_FIELDS
        rows = list(reader)
    assert [row["episode"] for row in rows] == ["1", "2"]
    assert all(0.0 <= float(row["success_fraction"]) <= 1.0 for row in rows)


def test_load_agent_acts_like_the_trained_deterministic_actor(pendulum_run):
    loaded = emrl.load_agent(pendulum_run)
    assert loaded.episode == 2 and loaded.config.domain == "pendulum"
    env = suite.load("pendulum", "swingup", task_kwargs={"init": "uniform", "random": 1})
    time_step = env.reset()
    for _ in range(50):
        action = loaded.act(time_step.observation)
        assert action.shape == (1,) and abs(action[0]) <= 5.0
        state = run.observation_vector(time_step.observation)
        assert action[0] == loaded.agent.omega(state[None])[0]
        time_step = env.step(action)


def test_the_value_policy_slice_holds_the_critics_value_and_the_actors_torque(pendulum_run):
    agent = emrl.load_agent(pendulum_run).agent
    xs, ys, value, torque = run.value_policy_slice(agent, "pendulum", points=11)
    assert xs[0] == -np.pi and ys[-1] == 8.0 and value.shape == torque.shape == (11, 11)
    state = np.array([[xs[3], ys[7]]])  # row = velocity, column = angle
    assert value[7, 3] == pytest.approx(agent.critic.value(state)[0], rel=1e-12)
    assert torque[7, 3] == pytest.approx(agent.omega(state)[0], rel=1e-12)
    assert value.std() > 0  # a trained critic is not flat


def test_the_value_of_a_q_critic_is_q_at_the_deterministic_action():
    config = preset("pendulum", "swingup", "paper")
    agent = Agent(config, torque_limit=5.0)
    states = np.array([[0.1, 0.0], [-2.0, 1.0], [3.0, -4.0]])
    agent.critic.q_net.add_unit(np.zeros(3), [2.0], width=1.0)
    omega = agent.actor.deterministic(states)
    np.testing.assert_array_equal(agent.value(states), agent.critic.q(states, omega))


def test_evaluate_prints_the_success_figures(pendulum_run, capsys):
    assert cli.main(["evaluate", str(pendulum_run)]) == 0
    printed = dict(line.split(": ", 1) for line in capsys.readouterr().out.splitlines())
    assert printed["episode"] == "2"
    last = progress_file.read_progress(pendulum_run / "progress.csv")[-1]
    assert float(printed["success_fraction"]) == pytest.approx(last["success_fraction"])
    assert float(printed["mean_return"]) == pytest.approx(last["eval_mean_return"])


def test_existing_run_is_not_overwritten(pendulum_run, capsys):
    before = (pendulum_run / "progress.csv").read_text()
    assert cli.main(["train", "pendulum", "swingup", "--episodes", "1",
                     "--out", str(pendulum_run)]) == 2
    assert "already holds a run" in capsys.readouterr().err
    assert (pendulum_run / "progress.csv").read_text() == before


def test_same_seed_same_results_different_seed_different(tmp_path):
    def progress(seed):
        rows = run.train(run_config(), seed, episodes=2).rows
        return [{k: v for k, v in row.items() if k != "wall_time"} for row in rows]

    assert progress(5) == progress(5)
    assert progress(5) != progress(6)


def test_results_do_not_depend_on_the_blas_thread_count(tmp_path):
    """Rerun in fresh processes with 1 and 2 BLAS threads: the same progress and agent."""
    import os
    import subprocess
    import sys

    results = []
    for threads in ("1", "2"):
        out = tmp_path / f"threads{threads}"
        env = {**os.environ, "OPENBLAS_NUM_THREADS": threads, "OMP_NUM_THREADS": threads,
               "MKL_NUM_THREADS": threads}
        subprocess.run([sys.executable, "-m", "emrl.cli", "train", "pendulum", "swingup",
                        "--episodes", "2", "--seed", "4", "--out", str(out), "--no-media"],
                       check=True, env=env, capture_output=True)
        rows = [{k: v for k, v in row.items() if k != "wall_time"}
                for row in progress_file.read_progress(out / "progress.csv")]
        with np.load(out / "agent.npz", allow_pickle=False) as arrays:
            results.append((rows, {k: arrays[k] for k in arrays.files}))
    (rows_1, agent_1), (rows_2, agent_2) = results
    assert rows_1 == rows_2 and agent_1.keys() == agent_2.keys()
    for key in agent_1:
        np.testing.assert_array_equal(agent_1[key], agent_2[key], err_msg=key)


def run_config():
    return preset("pendulum", "swingup")


@pytest.mark.parametrize("argv,message", [
    (["train", "cartpole", "swingup", "--out", "x"], "no presets for cartpole swingup"),
    (["train", "pendulum", "swingup", "--out", "x", "--preset", "best"], "unknown preset"),
    (["train", "pendulum", "swingup", "--out", "x", "--set", "gama=0.9"], "unknown config key"),
    (["train", "pendulum", "swingup", "--out", "x", "--set", "gamma=2"], "gamma"),
    (["train", "pendulum", "swingup", "--out", "x", "--set", "gamma"], "KEY=VALUE"),
    (["train", "pendulum", "swingup", "--out", "x", "--set", "temperature=0"], "temperature"),
    (["train", "pendulum", "swingup", "--out", "x", "--set", "replay_sweeps=-1"],
     "replay_sweeps"),
    (["train", "pendulum", "swingup", "--out", "x", "--set", "hold=1.5"], "bad value for hold"),
    (["train", "pendulum", "swingup", "--out", "x", "--episodes", "-3"], "at least 1"),
    (["train", "pendulum", "swingup", "--out", "x", "--bogus"], "unrecognized arguments"),
    (["train", "pendulum", "balance", "--out", "x"], "valid: acrobot balance, pendulum swingup"),
    (["train", "pendulum", "swingup", "--out", "x", "--set", "critic=value_gradient"],
     "value_gradient is for the acrobot"),
    (["train", "acrobot", "balance", "--out", "x", "--set", "online_critic=true"],
     "needs online_critic=false"),
    (["train", "pendulum", "swingup", "--out", "/proc/nope/x"], "/proc/nope"),
    (["evaluate", "nowhere"], "no such file"),
])
def test_bad_train_and_evaluate_input_is_one_line(argv, message, capsys, tmp_path,
                                                  monkeypatch):
    monkeypatch.chdir(tmp_path)
    try:
        code = cli.main(argv)
    except SystemExit as exit_:  # argparse's own usage errors
        code = exit_.code
    assert code == 2
    error = capsys.readouterr().err
    assert message in error and error.count("\n") == 1
    assert not (tmp_path / "x").exists()


def test_episodes_to_success_is_the_first_solved_episode():
    rows = [{"episode": 1, "solved": 0}, {"episode": 2, "solved": 1}, {"episode": 3, "solved": 1}]
    assert progress_file.episodes_to_success(rows) == 2
    assert progress_file.episodes_to_success(rows[:1]) is None


def test_corrupt_agent_files_are_refused(tmp_path, pendulum_run):
    truncated = tmp_path / "agent.npz"
    truncated.write_bytes((pendulum_run / "agent.npz").read_bytes()[:200])
    with pytest.raises(ValueError, match="not a readable"):
        run.load_agent(truncated)
    other = tmp_path / "other.npz"
    np.savez(other, kind=np.array("emrl.NGnet"))
    with pytest.raises(ValueError, match="not an emrl agent"):
        run.load_agent(other)


def test_killed_run_resumes_to_the_uninterrupted_result(tmp_path):
    """SIGKILL `emrl train` mid-run, resume it: progress and agent match a run never killed
    (V's ridge changed after episode 2, `late_ridge`, so that the resumed run crosses it or
    reads it back)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    def command(out, *extra):
        return [sys.executable, "-m", "emrl.cli", "train", "pendulum", "swingup", "--episodes",
                "4", "--seed", "2", "--no-media", "--set", "late_ridge_episode=2", "--out",
                str(out), *extra]

    whole, killed = tmp_path / "whole", tmp_path / "killed"
    subprocess.run(command(whole), check=True, capture_output=True)
    process = subprocess.Popen(command(killed), stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    progress = killed / "progress.csv"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and process.poll() is None:
        if progress.exists() and len(progress_file.read_progress(progress)) >= 2:
            break
        time.sleep(0.05)
    assert process.poll() is None, "the run ended before it could be killed"
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert len(progress_file.read_progress(progress)) < 4
    subprocess.run(command(killed, "--resume"), check=True, capture_output=True)

    def without_time(path):
        return [{k: v for k, v in row.items() if k != "wall_time"}
                for row in progress_file.read_progress(path / "progress.csv")]

    assert without_time(killed) == without_time(whole)
    with np.load(whole / "agent.npz") as a, np.load(killed / "agent.npz") as b:
        assert sorted(a.files) == sorted(b.files)
        for key in a.files:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_resume_needs_a_run(tmp_path, capsys):
    assert cli.main(["train", "pendulum", "swingup", "--episodes", "2", "--resume",
                     "--out", str(tmp_path / "none")]) == 2
    assert "no run to resume" in capsys.readouterr().err


def test_non_finite_statistics_stop_training_and_keep_the_last_checkpoint(tmp_path,
                                                                          monkeypatch):
    from emrl.agent import Agent

    learn = Agent.learn_episode
    calls = {"n": 0}

    def poisoned(self, episode, rng):
        diagnostics = learn(self, episode, rng)
        calls["n"] += 1
        if calls["n"] == 2:
            self.critic.v.net._stats[0, 0] = np.nan
        return diagnostics

    monkeypatch.setattr(Agent, "learn_episode", poisoned)
    out = tmp_path / "run"
    with pytest.raises(run.NumericalError, match=r"critic_v/stats.*episode 2"):
        run.train(run_config(), 0, 3, out, media=False)
    assert run.load_agent(out).episode == 1
    assert len(progress_file.read_progress(out / "progress.csv")) == 1


def test_npz_files_refuse_truncated_foreign_and_newer_files(tmp_path):
    """emrl/npzfile.py, which writes agent.npz: each bad file is one ValueError naming it."""
    good = tmp_path / "good.npz"
    npzfile.save(good, {"a": np.arange(3.0)}, "emrl.test", 1)
    np.testing.assert_array_equal(npzfile.load(good, "emrl.test", 1, "a test file")["a"],
                                  np.arange(3.0))
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[:100])
    with pytest.raises(ValueError, match="truncated.npz: not a readable"):
        npzfile.load(truncated, "emrl.test", 1, "a test file")
    other = tmp_path / "other.npz"
    np.savez(other, kind=np.array("something"))
    with pytest.raises(ValueError, match="holds something, not a test file"):
        npzfile.load(other, "emrl.test", 1, "a test file")
    newer = tmp_path / "newer.npz"
    arrays = dict(np.load(good))
    arrays["format_version"] = np.array(99)
    np.savez(newer, **arrays)
    with pytest.raises(ValueError, match="format version 99"):
        npzfile.load(newer, "emrl.test", 1, "a test file")


def test_saved_files_get_the_usual_permissions(tmp_path):
    import os

    npzfile.save(tmp_path / "file.npz", {"a": np.zeros(2)}, "emrl.test", 1)
    umask = os.umask(0)
    os.umask(umask)
    assert (tmp_path / "file.npz").stat().st_mode & 0o777 == 0o666 & ~umask
    assert not list(tmp_path.glob("*.tmp.npz"))
