"""A run folder belongs to one run: train, resume and a reproduce job lock it for their life.

Two runs started into one folder at once: one trains, the other exits 2 with one line, and
the folder holds the winner's run whole. A folder locked by another process refuses `train`
and `reproduce`, naming the holder. A run killed mid-way leaves no lock that blocks its
`--resume`.
"""

import json
import os
import signal
import subprocess
import sys
import time

from emrl import run
from suite import progress as progress_file

EMRL = [sys.executable, "-m", "emrl.cli"]
ENV = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def _train(out, *extra, seed=0):
    return subprocess.Popen(EMRL + ["train", "pendulum", "swingup", "--out", str(out),
                                    "--seed", str(seed), "--no-media", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)


def test_two_runs_started_into_one_folder_at_once_leave_one_whole_run(tmp_path):
    out = tmp_path / "R"
    first, second = _train(out, "--episodes", "3", seed=0), _train(out, "--episodes", "3",
                                                                   seed=5)
    results = {seed: (p.wait(timeout=300), p.stderr.read()) for seed, p in ((0, first),
                                                                            (5, second))}
    codes = sorted(code for code, _ in results.values())
    assert codes == [0, 2], results
    (winner,) = [seed for seed, (code, _) in results.items() if code == 0]
    (message,) = [err for code, err in results.values() if code == 2]
    assert len(message.strip().splitlines()) == 1 and message.startswith("emrl: error: ")
    assert "in use by another run (pid" in message or "already holds a run" in message
    assert json.loads((out / "config.json").read_text())["seed"] == winner
    assert len(progress_file.read_progress(out / "progress.csv")) == 3


def test_a_locked_folder_refuses_train_and_reproduce_naming_the_holder(tmp_path):
    out = tmp_path / "R"
    job_folder = tmp_path / "rep" / "runs" / "pendulum-swingup-emrl-seed0"
    with run.folder_lock(out), run.folder_lock(job_folder), run.folder_lock(out):  # nests
        train = _train(out, "--episodes", "1")
        reproduce = subprocess.run(
            EMRL + ["reproduce", "--tasks", "pendulum/swingup", "--presets", "emrl",
                    "--seeds", "1", "--episodes", "1", "--workers", "1", "--no-figures",
                    "--out", str(tmp_path / "rep")],
            capture_output=True, text=True, env=ENV, timeout=300)
        assert train.wait(timeout=300) == 2
        for error in (train.stderr.read(), reproduce.stderr.splitlines()[-1]):
            assert f"is in use by another run (pid {os.getpid()}" in error, error
        assert reproduce.returncode == 2
    assert not (out / "config.json").exists()
    assert _train(out, "--episodes", "1").wait(timeout=300) == 0  # released on leaving


def test_a_killed_runs_lock_does_not_block_its_resume(tmp_path):
    out = tmp_path / "R"
    process = _train(out, "--episodes", "200")
    progress = out / "progress.csv"
    deadline = time.monotonic() + 240
    while not (progress.exists() and len(progress_file.read_progress(progress)) >= 2):
        assert time.monotonic() < deadline and process.poll() is None
        time.sleep(0.2)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=60)
    assert (out / run.LOCK_FILE).exists()  # the file stays; its lock went with the process
    done = len(progress_file.read_progress(progress))
    resumed = _train(out, "--resume", "--episodes", str(done + 1))
    assert resumed.wait(timeout=300) == 0, resumed.stderr.read()
    assert len(progress_file.read_progress(progress)) == done + 1
