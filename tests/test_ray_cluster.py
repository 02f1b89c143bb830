"""`emrl reproduce --backend ray --address` against a real Ray cluster: a head and a separate
worker node started as processes with `ray start`, as on a machine room's nodes.

One test checks that the cluster's runs equal the local backend's; another kills a process
running a task mid-run and checks that the reproduction still completes, every run once; a
third checks that a client without the cluster's token gets one line; a fourth that without
`--address` a local Ray runs, not the cluster. The cluster uses Ray's token authentication
(the default from Ray 2.61), its token in a file of the test's own.
"""

import os
import pathlib
import secrets
import signal
import socket
import subprocess
import sys
import time

import pytest

from suite import progress as progress_file

pytest.importorskip("ray", reason="the ray extra is not installed (pip install -e '.[ray]')")
pytestmark = pytest.mark.xdist_group("ray")  # the cluster's `ray stop` ends every Ray here

RAY = pathlib.Path(sys.executable).with_name("ray")
EMRL = pathlib.Path(sys.executable).with_name("emrl")
TASK_TITLE = b"ray::_run_job_files"  # the process title Ray gives a worker running a task


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A Ray head (1 CPU) and a worker node (1 CPU) on this machine, with token
    authentication; yields the address and the environment that holds the token."""
    token = tmp_path_factory.mktemp("ray") / "auth_token"
    token.write_text(secrets.token_hex(32))
    port = _free_port()
    address = f"127.0.0.1:{port}"
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_MODE": "token",
           "RAY_AUTH_TOKEN_PATH": str(token)}
    env.pop("RAY_ADDRESS", None)
    env.pop("RAY_AUTH_TOKEN", None)
    common = ["--num-cpus", "1", "--disable-usage-stats"]
    subprocess.run([RAY, "start", "--head", "--node-ip-address", "127.0.0.1", "--port",
                    str(port), "--include-dashboard", "false", *common], env=env, check=True,
                   capture_output=True, timeout=120)
    try:
        subprocess.run([RAY, "start", "--address", address, "--node-ip-address", "127.0.0.1",
                        *common], env=env, check=True, capture_output=True, timeout=120)
        yield address, env
    finally:
        subprocess.run([RAY, "stop", "--force"], env=env, capture_output=True, timeout=120)


def _reproduce(out: pathlib.Path, *options: str, seeds: int = 2, episodes: int = 2,
               env: dict | None = None) -> subprocess.Popen:
    return subprocess.Popen(
        [EMRL, "reproduce", "--tasks", "pendulum/swingup", "--presets", "emrl", "--seeds",
         str(seeds), "--episodes", str(episodes), "--no-figures", "--out", str(out), *options],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)


def _rows(out: pathlib.Path) -> dict[str, list[dict]]:
    return {folder.name: [{k: v for k, v in row.items() if k != "wall_time"}
                          for row in progress_file.read_progress(folder / "progress.csv")]
            for folder in sorted((out / "runs").iterdir())}


def _task_processes() -> list[int]:
    """The PIDs of processes running a reproduce task (by their title)."""
    pids = []
    for entry in pathlib.Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and (entry / "cmdline").read_bytes().startswith(TASK_TITLE):
                pids.append(int(entry.name))
        except OSError:
            continue
    return pids


def test_cluster_runs_equal_the_local_backends(cluster, tmp_path):
    """The same runs on the two-node cluster and on the local process pool, row for row."""
    address, env = cluster
    remote = _reproduce(tmp_path / "ray", "--backend", "ray", "--address", address, env=env)
    local = _reproduce(tmp_path / "local", "--workers", "1")
    for process in (remote, local):
        _, err = process.communicate(timeout=600)
        assert process.returncode == 0, err.decode()[-2000:]
    assert len(_rows(tmp_path / "ray")) == 2
    assert _rows(tmp_path / "ray") == _rows(tmp_path / "local")


def test_a_killed_worker_loses_no_run(cluster, tmp_path):
    """A worker process killed while it trains: Ray runs its task again, every run ends
    with all its episodes, once, equal to the same runs on the local backend."""
    address, env = cluster
    remote = _reproduce(tmp_path / "ray", "--backend", "ray", "--address", address, seeds=3,
                        episodes=8, env=env)
    deadline, killed = time.monotonic() + 300, None
    while killed is None and time.monotonic() < deadline and remote.poll() is None:
        for pid in _task_processes():
            time.sleep(1.0)  # let it train a while
            if pid in _task_processes():  # still running its task: kill it mid-run
                try:
                    os.kill(pid, signal.SIGKILL)
                    killed = pid
                    break
                except ProcessLookupError:  # it ended between the look and the kill
                    continue
        time.sleep(0.1)
    _, err = remote.communicate(timeout=600)
    assert killed is not None, "no task process was seen to kill"
    assert remote.returncode == 0, err.decode()[-2000:]
    local = _reproduce(tmp_path / "local", "--workers", "2", seeds=3, episodes=8)
    local.communicate(timeout=600)
    rows = _rows(tmp_path / "ray")
    assert sorted(rows) == [f"pendulum-swingup-emrl-seed{seed}" for seed in range(3)]
    assert all(len(runs) == 8 for runs in rows.values())
    assert rows == _rows(tmp_path / "local")


def test_a_client_without_the_token_gets_one_line(cluster, tmp_path):
    """`--address` to a cluster whose token this machine lacks: exit code 2, one line on
    stderr that names the token, and no run started."""
    address, env = cluster
    env = {key: value for key, value in env.items() if key != "RAY_AUTH_TOKEN_PATH"}
    env["HOME"] = str(tmp_path)  # no ~/.ray/auth_token either
    process = _reproduce(tmp_path / "ray", "--backend", "ray", "--address", address, env=env)
    _, err = process.communicate(timeout=300)
    lines = err.decode().strip().splitlines()
    assert process.returncode == 2, err.decode()[-2000:]
    assert len(lines) == 1 and "token" in lines[0], err.decode()
    assert not any((tmp_path / "ray" / "runs").iterdir())


def test_without_an_address_a_new_local_ray_runs_beside_the_cluster(cluster, tmp_path):
    """`--backend ray` without `--address` on a machine where `ray start` left a cluster
    running: a local Ray of `--workers` CPUs is started for the runs (joining the cluster
    with a CPU count would be refused), and every run is written."""
    _, env = cluster
    process = _reproduce(tmp_path / "ray", "--backend", "ray", "--workers", "1", episodes=1,
                         env=env)
    _, err = process.communicate(timeout=600)
    assert process.returncode == 0, err.decode()[-2000:]
    rows = _rows(tmp_path / "ray")
    assert sorted(rows) == [f"pendulum-swingup-emrl-seed{seed}" for seed in range(2)]
    assert all(len(runs) == 1 for runs in rows.values())
