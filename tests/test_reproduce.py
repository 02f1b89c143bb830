"""emrl reproduce: jobs, aggregation over seeds, resuming, backends, the command line."""

import json
import math
import os
import pathlib
import signal
import subprocess
import sys
import time

import pytest

from emrl import cli, reproduce, run
from suite import progress as progress_file


def _rows(solved_at, episodes=6, final_success=0.5):
    """Progress rows of a synthetic run solved from episode `solved_at` (None: never)."""
    rows = []
    for episode in range(1, episodes + 1):
        solved = solved_at is not None and episode >= solved_at
        row = {key: 0.0 for key in run.PROGRESS_FIELDS}
        row.update(episode=episode, solved=int(solved), wall_time=float(episode),
                   success_fraction=1.0 if solved else final_success,
                   eval_mean_return=10.0 * episode)
        rows.append(row)
    return rows


def _synthetic(tmp_path, solved, preset="emrl"):
    jobs = []
    for seed, solved_at in enumerate(solved):
        job = reproduce.Job("pendulum", "swingup", preset, seed, 6)
        (tmp_path / job.name).mkdir()
        progress_file.write_progress(tmp_path / job.name / "progress.csv", _rows(solved_at),
                                     run.PROGRESS_FIELDS)
        jobs.append(job)
    return jobs


def test_order_statistic_interpolates_and_keeps_never():
    assert progress_file.order_statistic([4, 8, 12], 0.5) == 8
    assert progress_file.order_statistic([4, 8, 12], 0.25) == 6
    assert progress_file.order_statistic([5, 10, 20, math.inf], 0.5) == 15
    assert progress_file.order_statistic([5, 10, 20, math.inf], 0.75) == math.inf
    assert progress_file.order_statistic([math.inf, math.inf], 0.5) == math.inf


def test_aggregate_gives_medians_iqr_and_solved_counts(tmp_path):
    jobs = (_synthetic(tmp_path, [5, 3, None, 4], preset="emrl")
            + _synthetic(tmp_path, [2, 6, 4], preset="previous"))
    summary = reproduce.aggregate(jobs, reproduce.read_runs(jobs, tmp_path))
    softmax, gradient = summary["groups"]
    assert softmax["episodes_to_success"] == [5, 3, None, 4]
    assert (softmax["median"], softmax["q1"], softmax["q3"]) == (4.5, 3.75, None)
    assert softmax["solved"] == 3 and softmax["paper"] == 17
    assert (gradient["median"], gradient["q1"], gradient["q3"]) == (4, 3, 5)
    assert gradient["paper"] == 40
    assert softmax["episodes_sum"] == 5 + 3 + 7 + 4 and gradient["episodes_sum"] == 12
    # success 1 from the solved episode on, 0.5 before; all 6 episodes are the last 10 here
    last = [(4 * 0.5 + 2) / 6, (2 * 0.5 + 4) / 6, 0.5, (3 * 0.5 + 3) / 6]
    assert softmax["mean_last_success"] == pytest.approx(sum(last) / 4)
    assert len(summary["runs"]) == 7
    assert [r["last_success"] for r in summary["runs"]][:4] == pytest.approx(last)
    table = reproduce.results_table(summary["groups"])
    assert "| pendulum swingup | emrl | - | 4.5 (3.75-never), 19 | 3 / 4" in table


def test_the_last_success_is_the_mean_over_the_last_ten_episodes():
    rows = _rows(solved_at=13, episodes=20)  # 0.5 through episode 12, then 1.0
    assert progress_file.last_success(rows) == pytest.approx((2 * 0.5 + 8 * 1.0) / 10)


def test_representative_is_the_median_seed(tmp_path):
    jobs = _synthetic(tmp_path, [9, 2, None, 5, 3])
    runs = reproduce.read_runs(jobs, tmp_path)
    assert reproduce.representative(jobs, runs).seed == 3  # ranks 2, 3, [5], 9, never


def test_a_preset_is_each_tasks_own_and_a_combination_named_twice_runs_once():
    tasks = [("pendulum", "swingup"), ("acrobot", "balance")]
    jobs = reproduce.make_jobs(tasks, ["emrl"], [0], 3)
    assert [job.config().critic for job in jobs] == ["v_model", "value_gradient"]
    again = reproduce.make_jobs(tasks[1:], ["emrl", "emrl"], range(2), 3)
    assert [job.seed for job in again] == [0, 1]


def test_make_jobs_grid_and_validation():
    jobs = reproduce.make_jobs([("pendulum", "swingup")], ["emrl"], range(2), 3,
                               fixed={"hold": "5"}, grid={"temperature": ["0.3", "0.6"]})
    assert len(jobs) == 4 and len({job.group for job in jobs}) == 2
    assert jobs[0].config().hold == 5 and jobs[0].config().temperature == 0.3
    assert "temperature=0.6" in jobs[-1].name
    with pytest.raises(ValueError, match="unknown config key"):
        reproduce.make_jobs([("pendulum", "swingup")], ["emrl"], [0], 3,
                            grid={"no_such_key": ["1"]})
    with pytest.raises(ValueError, match="out of range"):
        reproduce.make_jobs([("pendulum", "swingup")], ["emrl"], [0], 3,
                            grid={"gamma": ["0.5", "1.5"]})


def test_interrupted_reproduce_resumes_without_redoing(tmp_path):
    root = tmp_path / "runs"
    jobs = reproduce.make_jobs([("pendulum", "swingup")], ["emrl"], [0, 1], 2)
    finished, interrupted = jobs
    reproduce.run_job(finished, root / finished.name)
    first_write = (root / finished.name / "agent.npz").stat().st_mtime_ns
    run.prepare_run_folder(root / interrupted.name)  # killed after its first episode
    run.train(interrupted.config(), interrupted.seed, 1, root / interrupted.name, media=False)
    done = []
    reproduce.run_all(jobs, root, workers=1, progress=done.append)
    assert (root / finished.name / "agent.npz").stat().st_mtime_ns == first_write
    assert sorted(job.seed for job in done) == [0, 1]
    straight = tmp_path / "straight"
    run.train(interrupted.config(), interrupted.seed, 2, straight, media=False)
    assert (_progress_without_time(root, interrupted)
            == _progress_without_time(None, None, folder=straight))


def test_run_job_refuses_a_folder_of_another_config(tmp_path):
    job = reproduce.Job("pendulum", "swingup", "emrl", 0, 1)
    other = reproduce.Job("pendulum", "swingup", "emrl", 0, 1, (("hold", "5"),))
    folder = tmp_path / job.name
    folder.mkdir()
    (folder / "config.json").write_text(json.dumps({"config": other.config().to_dict(),
                                                    "seed": 0}))
    with pytest.raises(ValueError, match="another config"):
        reproduce.run_job(job, folder)


def test_run_all_refuses_a_finished_run_of_another_config_instead_of_reading_it_back(tmp_path):
    job = reproduce.Job("pendulum", "swingup", "emrl", 0, 1)
    old_default = reproduce.Job("pendulum", "swingup", "emrl", 0, 1,
                                (("model_action_width", "0"),))
    run.prepare_run_folder(tmp_path / job.name)  # the name the new default's run would have
    run.train(old_default.config(), 0, 1, tmp_path / job.name, media=False)
    with pytest.raises(ValueError, match="another config"):
        reproduce.run_all([job], tmp_path, workers=1)


def test_each_worker_runs_with_one_blas_thread(tmp_path, monkeypatch):
    threadpoolctl = pytest.importorskip("threadpoolctl")
    seen = []

    def record(job, folder):
        seen.append([pool["num_threads"] for pool in threadpoolctl.threadpool_info()
                     if pool["user_api"] == "blas"])
        pathlib.Path(folder).mkdir(parents=True, exist_ok=True)
        for name in run.CHECKPOINT_FILES:
            (pathlib.Path(folder) / name).write_bytes(b"")

    monkeypatch.setattr(reproduce, "run_job", record)
    job = reproduce.Job("pendulum", "swingup", "emrl", 0, 1)
    with threadpoolctl.threadpool_limits(2):  # as if the machine had more cores
        reproduce._run_job_in((job, tmp_path))  # a local worker
        reproduce._run_job_files(job, {})  # a Ray task
    assert len(seen) == 2 and all(threads and set(threads) == {1} for threads in seen)


def _progress_without_time(root, job, folder=None):
    folder = folder or root / job.name
    return [{k: v for k, v in row.items() if k != "wall_time"}
            for row in progress_file.read_progress(folder / "progress.csv")]


@pytest.mark.xdist_group("ray")  # beside the cluster tests, whose `ray stop` would end it
def test_local_and_ray_backends_give_identical_runs(tmp_path):
    pytest.importorskip("ray", reason="the ray extra is not installed (pip install -e '.[ray]')")
    jobs = reproduce.make_jobs([("pendulum", "swingup")], ["emrl"], [0, 1], 2)
    reproduce.run_all(jobs, tmp_path / "local", backend="local", workers=2)
    reproduce.run_all(jobs, tmp_path / "ray", backend="ray", workers=2)
    for job in jobs:
        local = _progress_without_time(tmp_path / "local", job)
        assert len(local) == 2
        assert local == _progress_without_time(tmp_path / "ray", job)


def test_report_files_from_run_folders(tmp_path):
    (tmp_path / "runs").mkdir()
    jobs = _synthetic(tmp_path / "runs", [3, None])
    summary = reproduce.write_report(jobs, tmp_path / "runs", tmp_path, tmp_path / "videos",
                                     "emrl reproduce --test", 0.0, figures=False, ran=1)
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["groups"] == summary["groups"] and saved["groups"][0]["solved"] == 1
    report = (tmp_path / "report.md").read_text()
    assert "`emrl reproduce --test`" in report and "| pendulum swingup | emrl" in report
    assert "1 of 2 runs trained by it" in report
    assert (tmp_path / "videos" / "curves-pendulum-swingup.png").stat().st_size > 1000


@pytest.mark.parametrize("argv, message", [
    (["--tasks", "pendulum/balance"], "unknown task 'pendulum/balance'"),
    (["--presets", "emrl,greedy"], "unknown preset 'greedy' for pendulum swingup"),
    (["--grid", "no_such=1,2"], "unknown config key"),
    (["--grid", "temperature"], "--grid takes KEY=V1,V2"),
    (["--set", "gamma=2"], "gamma is out of range"),
    (["--backend", "spark"], "invalid choice"),
    (["--workers", "two"], "--workers: must be an integer, got 'two'"),
    (["--seeds", "0"], "--seeds: must be at least 1, got 0"),
    (["--address", "10.0.0.1:6379"], "--address needs --backend ray"),
    (["--out", "/proc/nope/x"], "/proc/nope"),
])
def test_reproduce_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    try:
        code = cli.main(["reproduce", "--out", str(out), "--seeds", "1", "--episodes", "1",
                         *argv])  # a later --out wins
    except SystemExit as exit:  # argparse's own errors
        code = exit.code
    assert code == 2
    error = capsys.readouterr().err
    assert message in error and "Traceback" not in error and len(error.strip().splitlines()) == 1
    assert not out.exists()


def test_a_worker_killed_from_outside_is_an_error_not_a_hang(tmp_path):
    out = tmp_path / "out"
    process = _reproduce_past_its_first_checkpoint(out)
    workers = [pid for pid in _descendants(process.pid) if _is_live_worker(pid, b"spawn_main")]
    assert workers, "reproduce started no worker processes"
    # As the out-of-memory killer would; the later-started worker, which CPython 3.11's pool
    # could leave unwatched until another worker's run ended.
    os.kill(max(workers), signal.SIGKILL)
    try:
        code = process.wait(timeout=60)
    finally:
        process.kill()
    error = process.stderr.read().decode()
    assert code == 1 and "worker process died" in error and "Traceback" not in error
    assert not _still_alive(workers)
    assert not (out / "report.md").exists()


def _reproduce_past_its_first_checkpoint(out: pathlib.Path) -> subprocess.Popen:
    """A 2-worker pendulum `emrl reproduce` into `out`, once a run has saved an episode."""
    command = [sys.executable, "-m", "emrl.cli", "reproduce", "--seeds", "2",
               "--tasks", "pendulum/swingup", "--presets", "emrl", "--episodes", "60",
               "--workers", "2", "--no-figures", "--out", str(out)]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while not list(out.glob("runs/*/agent.npz")) and time.monotonic() < deadline:
        time.sleep(0.2)
    return process


def _still_alive(workers) -> list[int]:
    """The `workers` still running a second after their parent ended; SIGKILLed, so that a
    failing test does not leave them behind."""
    time.sleep(1.0)
    alive = [pid for pid in workers if _is_live_worker(pid)]
    for pid in alive:
        os.kill(pid, signal.SIGKILL)
    return alive


def _descendants(pid: int) -> set[int]:
    """Process ids below `pid`, from /proc (Linux)."""
    found, todo = set(), [pid]
    while todo:
        parent = todo.pop()
        for children in pathlib.Path(f"/proc/{parent}/task").glob("*/children"):
            for child in children.read_text().split():
                found.add(int(child))
                todo.append(int(child))
    return found


def _is_live_worker(pid: int, kind: bytes = b"multiprocessing") -> bool:
    """Whether `pid` is still a running (not zombie) multiprocessing process whose command
    line holds `kind` (b"spawn_main": a pool worker): a pid reused since is not one."""
    try:
        state = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        command = pathlib.Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False
    return state != "Z" and kind in command


def test_a_killed_reproduce_stops_its_workers(tmp_path):
    out = tmp_path / "out"
    process = _reproduce_past_its_first_checkpoint(out)
    workers = _descendants(process.pid)
    assert workers, "reproduce started no worker processes"
    process.send_signal(signal.SIGTERM)
    assert process.wait(timeout=60) == 130
    assert "interrupted" in process.stderr.read().decode()
    assert not _still_alive(workers)
    assert not (out / "report.md").exists()
    episodes = [len(progress_file.read_progress(p)) for p in out.glob("runs/*/progress.csv")]
    assert episodes and max(episodes) < 60


def test_a_run_with_many_settings_gets_a_short_distinct_folder_name(tmp_path):
    many = {key: "1e-6" for key in ("actor_net.ridge", "critic_net.ridge", "model_net.ridge")}
    many.update(actor_memory="0", actor_anchor="0", actor_iterations="10", fall_angle="0.5",
                restarts="true", quadrature_points="41", replay_sweeps="0",
                online_critic="false", value_replay="10", critic="q")
    jobs = reproduce.make_jobs([("pendulum", "swingup")], ["emrl"], range(2), 1,
                               fixed=many, grid={"temperature": ["0.3", "0.6"]})
    names = [job.name for job in jobs]
    assert all(len(name) <= reproduce.MAX_NAME for name in names)
    assert len(set(names)) == len(jobs) and names == [job.name for job in jobs]
    assert all(name.startswith("pendulum-swingup-emrl-14-settings-") for name in names)
    (tmp_path / names[0]).mkdir()  # a name the file system takes
    short = reproduce.make_jobs([("pendulum", "swingup")], ["emrl"], [0], 1,
                                fixed={"hold": "5"})[0]
    assert short.name == "pendulum-swingup-emrl-hold=5-seed0"
