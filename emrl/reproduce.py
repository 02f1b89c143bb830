"""Many runs (tasks x presets x config grid x seeds) on a backend, then their report.

Each run is `run.train` into `OUT/runs/NAME`, as `emrl train` writes it without media: a
finished run is read back, an interrupted one resumed, and everything reported is computed
from the run folders. Backends: "local", spawned processes (each sets MUJOCO_GL before MuJoCo
is imported); "ray", the same function as Ray tasks on a local Ray or the cluster at
`address`, each training in a temporary folder and returning the run's files, so no shared
filesystem is needed. Every worker holds NumPy's BLAS to one thread, one core's share.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import hashlib
import itertools
import json
import logging
import math
import multiprocessing
import os
import pathlib
import platform
import tempfile
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Callable, Iterable

from threadpoolctl import threadpool_limits

from emrl import config as config_lib
from emrl import presets as presets_lib
from emrl import run
from suite import evaluation
from suite import progress as progress_file

BACKENDS = ("local", "ray")
_WATCH_SECONDS = 1.0  # how often the local backend checks that its workers are alive
MAX_NAME = 200  # characters of a run folder name: file systems allow 255 bytes
PAPER_EPISODES = {("pendulum", "swingup", "softmax"): 17, ("acrobot", "balance", "softmax"): 18,
                  ("pendulum", "swingup", "gradient"): 40, ("acrobot", "balance", "gradient"): 37}


@dataclasses.dataclass(frozen=True)
class Job:
    """One training run: a task, a preset, config overrides and a seed."""

    domain: str
    task: str
    preset: str
    seed: int
    episodes: int
    overrides: tuple[tuple[str, str], ...] = ()

    @property
    def group(self) -> tuple:
        """What the seeds of a group share: everything but the seed."""
        return (self.domain, self.task, self.preset, self.overrides)

    @property
    def name(self) -> str:
        """The run folder's name: the settings spelled out, or if that would be longer than
        `MAX_NAME`, a digest of them (the folder's config.json has them all)."""
        settings = "".join(f"-{key}={value}" for key, value in self.overrides)
        name = f"{self.domain}-{self.task}-{self.preset}{settings}-seed{self.seed}"
        if len(name) <= MAX_NAME:
            return name
        digest = hashlib.sha256(settings.encode()).hexdigest()[:12]
        return (f"{self.domain}-{self.task}-{self.preset}-{len(self.overrides)}"
                f"-settings-{digest}-seed{self.seed}")

    def config(self) -> config_lib.AgentConfig:
        """The resolved config of this run."""
        base = presets_lib.preset(self.domain, self.task, self.preset)
        return presets_lib.with_overrides(base, dict(self.overrides))


def make_jobs(tasks: Iterable[tuple[str, str]], presets: Iterable[str], seeds: Iterable[int],
              episodes: int, fixed: dict[str, str] | None = None,
              grid: dict[str, list[str]] | None = None) -> list[Job]:
    """Every combination, each config checked now, so that bad input stops before any run;
    a combination named twice runs once."""
    fixed, grid = dict(fixed or {}), dict(grid or {})
    overlap = set(fixed) & set(grid)
    if overlap:
        raise ValueError(f"{', '.join(sorted(overlap))} given both in --set and in --grid")
    points = [tuple(zip(grid, values)) for values in itertools.product(*grid.values())]
    jobs = [Job(domain, task, name, seed, episodes, tuple(sorted(fixed.items())) + point)
            for (domain, task), name, point, seed in itertools.product(
                tasks, presets, points, seeds)]
    jobs = list(dict.fromkeys(jobs))
    if not jobs:
        raise ValueError("nothing to run: no tasks, presets or seeds")
    for job in jobs:
        job.config()  # raises ValueError naming a bad preset, key or value
    return jobs


# --------------------------------------------------------------------- one run
def run_job(job: Job, folder: pathlib.Path) -> pathlib.Path:
    """Makes `folder` hold the finished run of `job`: reads, resumes or trains it."""
    folder = pathlib.Path(folder)
    with run.folder_lock(folder):  # checked and written by this job alone
        if (folder / "config.json").exists():
            _check_folder(job, folder)
            if (folder / "agent.npz").exists():
                done = len(progress_file.read_progress(folder / "progress.csv"))
                if done < job.episodes:
                    run.resume(folder, job.episodes, media=False)
                return folder
        run.prepare_run_folder(folder, overwrite=True)
        run.train(job.config(), job.seed, job.episodes, folder, media=False,
                  preset=job.preset, overrides=dict(job.overrides))
    return folder


def _check_folder(job: Job, folder: pathlib.Path) -> None:
    """Raises if `folder` holds a run (its config.json) of another config or seed than `job`:
    one written before a default changed, say, is not taken for a run of the new one."""
    saved = json.loads((folder / "config.json").read_text())
    if _saved_config(saved) != job.config().to_dict() or saved.get("seed") != job.seed:
        raise ValueError(f"{folder} holds a run of another config or seed; remove it or "
                         f"use another --out")


def _saved_config(saved: dict) -> dict | None:
    """A run folder's config, as `AgentConfig.to_dict` writes it; None if it cannot be read
    (another version's, say)."""
    try:
        return config_lib.AgentConfig.from_dict(saved["config"]).to_dict()
    except (KeyError, TypeError, ValueError):
        return None


def _run_job_files(job: Job, files: dict[str, bytes]) -> dict[str, bytes]:
    """A Ray task: the run in a temporary folder (started from `files`), returned as files."""
    with tempfile.TemporaryDirectory(prefix="emrl-") as temporary, threadpool_limits(1):
        folder = pathlib.Path(temporary) / job.name
        folder.mkdir()
        for name, content in files.items():
            (folder / name).write_bytes(content)
        run_job(job, folder)
        return {name: (folder / name).read_bytes() for name in run.CHECKPOINT_FILES}


def _is_finished(job: Job, folder: pathlib.Path) -> bool:
    progress = folder / "progress.csv"
    return ((folder / "agent.npz").exists() and progress.exists()
            and len(progress_file.read_progress(progress)) >= job.episodes)


def _write_files(folder: pathlib.Path, files: dict[str, bytes]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name in run.CHECKPOINT_FILES:  # agent.npz last: with it, the run counts as done
        temporary = folder / f".{name}.tmp"
        temporary.write_bytes(files[name])
        os.replace(temporary, folder / name)


def _run_job_in(item: tuple[Job, pathlib.Path]) -> Job:
    job, root = item
    with threadpool_limits(1):  # one core per worker (see the module doc)
        run_job(job, root / job.name)
    return job


def _local(jobs: list[Job], root: pathlib.Path, workers: int, done: Callable) -> None:
    """The jobs on a pool of spawned processes (a fresh import: MUJOCO_GL set first).

    On an error or an interrupt the workers are stopped at once; each run keeps its last
    finished episode (its checkpoint), and the next reproduce resumes from there. A worker
    killed from outside (the out-of-memory killer, say) is an error, not a wait for ever.
    """
    others = set(multiprocessing.active_children())
    pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
    try:
        pending = {pool.submit(_run_job_in, (job, root)) for job in jobs}
        started = set()  # the pool's workers seen so far
        while pending:
            finished, pending = wait(pending, timeout=_WATCH_SECONDS,
                                     return_when=FIRST_COMPLETED)
            for future in finished:
                done(future.result())
            # The pool itself can miss the death of a worker it started while it was waiting
            # (CPython 3.11: it then waits for another worker's result first), so look too.
            started |= set(multiprocessing.active_children()) - others
            if pending and any(worker.exitcode is not None for worker in started):
                raise BrokenProcessPool("a worker exited")
    except BrokenProcessPool:
        _stop(pool, others)
        raise RuntimeError("a worker process died (killed from outside, out of memory?); "
                           "finished episodes are kept: run the same command to resume") \
            from None
    except BaseException:
        _stop(pool, others)
        raise
    else:
        pool.shutdown()


def _stop(pool: ProcessPoolExecutor, others: set) -> None:
    """Kills the pool's workers now (the children started since `others`), then lets go."""
    for child in set(multiprocessing.active_children()) - others:
        child.terminate()
    pool.shutdown(wait=True, cancel_futures=True)


@contextlib.contextmanager
def ray_session(workers: int, address: str | None):
    """Ray for the block: joined at `address`, or started here with `workers` CPUs; a Ray
    this process has already started is used as it is."""
    try:
        import ray
    except ImportError:
        raise ValueError("the ray backend needs the ray extra: pip install -e \".[ray]\"") \
            from None
    if ray.is_initialized():
        yield ray
        return
    options = {"log_to_driver": False, "logging_level": logging.WARNING}
    if address:
        ray.init(address=address, **options)
    else:  # a new local Ray of `workers` CPUs, not one `ray start` left running; small store
        ray.init(address="local", num_cpus=workers, include_dashboard=False,
                 object_store_memory=100 * 1024**2, **options)
    try:
        yield ray
    finally:
        ray.shutdown()


def _ray(jobs: list[Job], root: pathlib.Path, workers: int, address: str | None,
         done: Callable) -> None:
    # each job's folder is locked here until its files are written
    with ray_session(workers, address) as ray, contextlib.ExitStack() as locks:
        _ray_tasks(ray, jobs, root, done, locks)


def _ray_tasks(ray, jobs: list[Job], root: pathlib.Path, done: Callable,
               locks: contextlib.ExitStack) -> None:
    # A task whose worker or node dies runs again (its run restarts from the files it was
    # given); its result is written once, by this process, when it first returns.
    task = ray.remote(num_cpus=1, max_retries=3)(_run_job_files)
    pending = {}
    for job in jobs:
        folder = root / job.name
        locks.enter_context(run.folder_lock(folder))
        files = {p.name: p.read_bytes() for p in folder.glob("*")
                 if p.name in run.CHECKPOINT_FILES}
        pending[task.remote(job, files)] = job
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        job = pending.pop(ready[0])
        try:
            files = ray.get(ready[0])
        except ray.exceptions.RayError as error:
            cause = (str(error).strip().splitlines() or [""])[-1]
            raise RuntimeError(f"{job.name} failed on Ray ({type(error).__name__}: "
                               f"{cause}); the finished runs are kept: run the same "
                               "command to go on") from None
        _write_files(root / job.name, files)
        done(job)


def run_all(jobs: list[Job], root: pathlib.Path, backend: str = "local", workers: int = 1,
            address: str | None = None, progress: Callable | None = None) -> int:
    """Runs every unfinished job into `root/NAME`; `progress(job)` after each one finishes.
    Returns how many ran here (the others were finished already)."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}; got {backend!r}")
    if workers < 1:
        raise ValueError(f"workers must be at least 1; got {workers}")
    run.make_writable_folder(root)  # an unwritable one fails here, before any run
    done = progress or (lambda job: None)
    todo = []
    for job in jobs:
        if (root / job.name / "config.json").exists():
            _check_folder(job, root / job.name)  # before any run starts
        if _is_finished(job, root / job.name):
            done(job)
        else:
            todo.append(job)
    if not todo:
        return 0
    if backend == "ray":
        _ray(todo, root, workers, address, done)
    else:
        _local(todo, root, workers, done)
    return len(todo)


# --------------------------------------------------------------------- aggregation
def summarize_group(jobs: list[Job], runs: dict[str, list[dict]]) -> dict:
    """Episodes-to-success statistics of one group's seeds (`suite.progress.summarize`)."""
    first = jobs[0]
    actor = first.config().actor
    return {"domain": first.domain, "task": first.task, "preset": first.preset,
            "actor": actor, "overrides": dict(first.overrides),
            "seeds": [job.seed for job in jobs], "episodes": first.episodes,
            **progress_file.summarize([runs[job.name] for job in jobs]),
            "paper": PAPER_EPISODES.get((first.domain, first.task, actor))}


def representative(jobs: list[Job], runs: dict[str, list[dict]]) -> Job:
    """The median seed: ranked by episodes-to-success, then final success fraction."""
    def rank(job):
        solved = progress_file.episodes_to_success(runs[job.name])
        return (math.inf if solved is None else solved,
                -runs[job.name][-1]["success_fraction"], job.seed)
    return sorted(jobs, key=rank)[(len(jobs) - 1) // 2]


def groups_of(jobs: list[Job]) -> list[list[Job]]:
    """Jobs grouped by everything but the seed, in the order first seen."""
    grouped: dict[tuple, list[Job]] = {}
    for job in jobs:
        grouped.setdefault(job.group, []).append(job)
    return list(grouped.values())


def read_runs(jobs: list[Job], root: pathlib.Path) -> dict[str, list[dict]]:
    """Each job's progress rows, read from its run folder's progress.csv, by run name."""
    return {job.name: progress_file.read_progress(root / job.name / "progress.csv")
            for job in jobs}


def aggregate(jobs: list[Job], runs: dict[str, list[dict]]) -> dict:
    """Per-group statistics and per-run results from the runs' progress rows (`read_runs`)."""
    groups = [summarize_group(group, runs) for group in groups_of(jobs)]
    per_run = [{"name": job.name, "domain": job.domain, "seed": job.seed, "group": index,
                "episodes_to_success": progress_file.episodes_to_success(runs[job.name]),
                "final_success": runs[job.name][-1]["success_fraction"],
                "last_success": progress_file.last_success(runs[job.name]),
                "final_return": runs[job.name][-1]["eval_mean_return"],
                "final_hanging_return": runs[job.name][-1]["hanging_return"],
                "final_swingup_time": runs[job.name][-1]["swingup_time"]}
               for index, group in enumerate(groups_of(jobs)) for job in group]
    return {"groups": groups, "runs": per_run}


def results_table(groups: list[dict]) -> str:
    """The Markdown table of episodes-to-success per group, the paper's numbers beside."""
    lines = ["| task | preset | settings | episodes to success: median (IQR), sum | "
             "solved within budget | median final success | mean success, last "
             f"{progress_file.LAST_EPISODES} episodes | paper |",
             "|---|---|---|---|---|---|---|---|"]
    for g in groups:
        settings = ", ".join(f"{k}={v}" for k, v in g["overrides"].items()) or "-"
        lines.append(
            f"| {g['domain']} {g['task']} | {g['preset']} | {settings} | "
            f"{progress_file.format_quartiles(g)}, {g['episodes_sum']} | "
            f"{g['solved']} / {len(g['seeds'])} (budget {g['episodes']}) | "
            f"{g['median_final_success']:.2f} | {g['mean_last_success']:.2f} | "
            f"{g['paper'] if g['paper'] else '-'} |")
    return "\n".join(lines)


def write_curves(jobs: list[Job], runs: dict[str, list[dict]], out: pathlib.Path
                 ) -> list[pathlib.Path]:
    """Per task: median and IQR band over seeds of return and success, every group on one plot."""
    from suite import plots

    written = []
    for domain, task in dict.fromkeys((job.domain, job.task) for job in jobs):
        curves, marks = {}, {}
        for group in groups_of([job for job in jobs if (job.domain, job.task) == (domain, task)]):
            first = group[0]
            label = ", ".join([first.preset] + [f"{k}={v}" for k, v in first.overrides])
            curves[label] = [runs[job.name] for job in group]
            actor = first.config().actor
            paper = PAPER_EPISODES.get((domain, task, actor))
            if paper:
                marks[f"paper, {actor} actor: {paper} episodes"] = paper
        written.append(plots.seed_curves(curves, out / f"curves-{domain}-{task}.png",
                                         title=f"{domain}.{task}: median and IQR over seeds",
                                         marks=marks))
    return written


def write_figures(jobs: list[Job], root: pathlib.Path, runs: dict, videos: pathlib.Path
                  ) -> dict[str, list[pathlib.Path]]:
    """The paper's figures and MP4s from the median seed of each task's first group."""
    from suite import rendering

    figures = {}
    for domain, task in dict.fromkeys((job.domain, job.task) for job in jobs):
        group = next(g for g in groups_of(jobs) if (g[0].domain, g[0].task) == (domain, task))
        job = representative(group, runs)
        loaded = run.load_agent(root / job.name)
        env, trajectory = evaluation.shown_episode(domain, task,
                                                   loaded.agent.deterministic_policy)
        figure = {"pendulum": "fig1", "acrobot": "fig3"}.get(domain, domain)
        plot = {"pendulum": "timeseries", "acrobot": "fig4"}.get(domain, "timeseries")
        title = (f"{domain}.{task}, preset {job.preset}, seed {job.seed} (median), after "
                 f"{len(runs[job.name])} episodes, return {trajectory.episode_return:.1f}")
        figures[job.name] = rendering.write_media(
            env, trajectory, domain, title, video=videos / f"{domain}-{task}.mp4",
            strobe=videos / f"{figure}-{domain}-strip.png",
            plot=videos / f"{plot}-{domain}-{task}.png")
    return figures


def write_report(jobs: list[Job], root: pathlib.Path, out: pathlib.Path, videos: pathlib.Path,
                 command: str, start: float, figures: bool = True, ran: int | None = None
                 ) -> dict:
    """`summary.json`, `report.md`, and in `videos` the learning curves and (with `figures`)
    the paper's figures; the wall time is from `start` (a `time.perf_counter()`) to the end."""
    runs = read_runs(jobs, root)
    summary = aggregate(jobs, runs)
    curves = write_curves(jobs, runs, videos)
    pictures = write_figures(jobs, root, runs, videos) if figures else {}
    wall_time = time.perf_counter() - start
    ran = len(jobs) if ran is None else ran
    summary.update({
        "command": command, "date": datetime.date.today().isoformat(),
        "wall_time": wall_time, "runs_trained_here": ran, "versions": run.package_versions(),
        "run_time_total": float(sum(rows[-1]["wall_time"] for rows in runs.values())),
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
        "curves": [str(p) for p in curves],
        "figures": {name: [str(p) for p in paths] for name, paths in pictures.items()},
    })
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    lines = ["# emrl reproduce report", "", f"Command: `{command}`", "",
             f"Date {summary['date']}; wall time {wall_time:.0f} s for the whole command, "
             f"{ran} of {len(jobs)} runs trained by it (the others read back from their "
             f"folders); the runs' own training time summed: {summary['run_time_total']:.0f} "
             f"s; machine {summary['machine']['platform']}, {summary['machine']['cpus']} "
             "CPUs; versions "
             + ", ".join(f"{k} {v}" for k, v in summary["versions"].items()) + ".", "",
             "Episodes to success (first episode after which the deterministic actor is "
             "solved, as defined in `suite/evaluation.py`); \"never\" = not within the budget, "
             "and a median or quartile that falls on an unsolved seed is \"never\" too; the "
             "sum counts an unsolved seed as the budget + 1. Paper: Yoshimoto, Ishii & Sato "
             "(2000).", "",
             results_table(summary["groups"]), "", "## Learning curves", ""]
    lines += [f"![{p.stem}]({os.path.relpath(p, out)})" for p in curves]
    if pictures:
        lines += ["", "## The paper's figures, from the median seed", ""]
        for name, paths in pictures.items():
            lines.append(f"Run `{name}`:")
            lines += [f"- [{p.name}]({os.path.relpath(p, out)})" for p in paths]
    lines += ["", "## Runs", "", "Final = after the last episode; hanging = the deterministic "
              "actor from hanging still (pendulum only).", "",
              "| run | episodes to success | final success | mean success, last "
              f"{progress_file.LAST_EPISODES} episodes | final return | final hanging return "
              "| final swing-up time (s) |", "|---|---|---|---|---|---|---|"]
    lines += [f"| {r['name']} | {progress_file.format_episodes(r['episodes_to_success'])} | "
              f"{r['final_success']:.2f} | {r['last_success']:.2f} | {r['final_return']:.1f} | "
              + (f"{r['final_hanging_return']:.1f} | {r['final_swingup_time']:.2f} |"
                 if evaluation.starts_hanging(r["domain"]) else "- | - |")
              for r in summary["runs"]]
    (out / "report.md").write_text("\n".join(lines) + "\n")
    return summary
