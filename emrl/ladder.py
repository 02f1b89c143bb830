"""The ladder from the `paper` preset to `emrl`: one change a rung, each measured both ways.

Climbing, rung k is `paper` with the changes of rungs 1..k; its top is `emrl` itself.
Descending, each rung's change is undone alone in `emrl` (its keys back at the `paper`
values). Every group runs on the same seeds; each is compared with its neighbour below
(climbing) or with `emrl` (descending) by a percentile bootstrap of the difference in median
episodes to success (an unsolved run counts as the budget + 1) and in the fraction solved.
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib

import numpy as np
import scipy.stats

from emrl import presets, reproduce
from suite import progress as progress_file

# Per task, the rungs in order: a name and the keys it changes (to their `emrl` values).
# The order: the nets' numerics first, then what the task shows the learner (starts, falls),
# the time scale of an action, the critic's learning and form, the actor's fit, the
# deterministic actor that is scored, last the critic's reflected data, which needs that actor.
RUNGS = {
    ("pendulum", "swingup"): (
        ("forgetting", ("critic_net.max_discount", "model_net.max_discount",
                        "actor_net.max_discount", "delete_count")),
        ("periodic inputs", ("periodic_inputs",)),
        ("mixed starts", ("train_init",)),
        ("action hold", ("hold",)),
        ("critic replay", ("trace_lambda", "replay_sweeps", "replay_batch", "online_critic")),
        ("critic v_model", ("critic", "value_replay", "model_batch", "late_ridge")),
        ("actor fit", ("actor_fit", "actor_replay", "actor_states", "actor_update",
                       "max_log_weight", "actor_net.min_variance")),
        ("actor grid", ("actor_grid",)),
        ("omega by the critic", ("deterministic",)),
        ("late candidates", ("late_candidates",)),
        ("mirror", ("mirror",)),
    ),
    ("acrobot", "balance"): (
        ("forgetting", ("critic_net.max_discount", "model_net.max_discount",
                        "actor_net.max_discount", "delete_count")),
        ("falls restart", ("fall_angle", "restarts")),
        ("action hold", ("hold",)),
        ("actor fit", ("actor_fit", "quadrature_points", "actor_replay", "actor_update",
                       "actor_iterations", "actor_anchor", "actor_memory", "max_log_weight",
                       "actor_net.ridge", "actor_net.min_variance")),
        ("critic value_gradient", ("critic", "online_critic", "trace_lambda", "replay_batch")),
        ("DHP region", ("value_gradient_near",)),
    ),
}
BOOTSTRAP_RESAMPLES = 10_000
CONFIDENCE = 0.95


def value_text(value) -> str:
    """A config value as `--set` takes it."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, tuple):
        return ",".join(repr(float(v)) for v in value)
    return repr(value) if isinstance(value, float) else str(value)


def values(domain: str, task: str, name: str, keys) -> dict[str, str]:
    """The `--set` texts of preset `name`'s values of `keys` (net values as net.field)."""
    config = presets.preset(domain, task, name)
    return {key: value_text(getattr(getattr(config, key.split(".")[0]), key.split(".")[1])
                            if "." in key else getattr(config, key)) for key in keys}


@dataclasses.dataclass(frozen=True)
class Group:
    """One group of the ladder: its label, which way it goes, and the job of each seed."""

    label: str
    direction: str  # "climb" or "descend"
    jobs: tuple[reproduce.Job, ...]


def groups(domain: str, task: str, seeds, episodes: int) -> tuple[list[Group], list[str]]:
    """The climbing groups (paper, then each rung added; the last is emrl), then the
    descending ones (emrl with each rung undone), every config checked now; and a line for
    each group that is not a valid config (a rung another needs, e.g. value_gradient's
    actor_replay), which is not run."""
    rungs = RUNGS[(domain, task)]

    def jobs(preset, overrides):
        return tuple(reproduce.Job(domain, task, preset, seed, episodes,
                                   tuple(sorted(overrides.items()))) for seed in seeds)

    climb, added = [Group("paper", "climb", jobs("paper", {}))], {}
    for number, (name, keys) in enumerate(rungs, 1):
        added.update(values(domain, task, "emrl", keys))
        top = number == len(rungs)
        climb.append(Group(f"+ {name}" + (" (= emrl)" if top else ""), "climb",
                           jobs("emrl", {}) if top else jobs("paper", added)))
    descend = [Group(f"emrl - {name}", "descend", jobs("emrl", values(domain, task, "paper",
                                                                        keys)))
               for name, keys in rungs]
    runnable, invalid = [], []
    for group in climb + descend:
        try:
            group.jobs[0].config()
        except ValueError as error:
            invalid.append(f"{group.label}: not a valid config ({error}), not run")
            continue
        runnable.append(group)
    return runnable, invalid


def _scores(stats: dict, episodes: int) -> tuple[np.ndarray, np.ndarray]:
    """Each seed's episodes to success (unsolved: the budget + 1) and whether it solved, from
    the group's `suite.progress.summarize`."""
    solved = stats["episodes_to_success"]
    return (np.array([episodes + 1 if e is None else e for e in solved], float),
            np.array([e is not None for e in solved], float))


def bootstrap_difference(a: np.ndarray, b: np.ndarray, statistic, seed: int = 0
                         ) -> tuple[float, float, float]:
    """statistic(a) - statistic(b) and its percentile bootstrap interval (CONFIDENCE); the
    interval is nan with fewer than two seeds."""
    def difference(x, y, axis):
        return statistic(x, axis=axis) - statistic(y, axis=axis)

    if min(a.size, b.size) < 2:
        return float(difference(a, b, None)), math.nan, math.nan

    result = scipy.stats.bootstrap((a, b), difference, n_resamples=BOOTSTRAP_RESAMPLES,
                                   confidence_level=CONFIDENCE, method="percentile",
                                   vectorized=True, rng=np.random.default_rng(seed))
    low, high = result.confidence_interval
    return float(difference(a, b, None)), float(low), float(high)


def compare(groups_: list[Group], runs: dict[str, list[dict]]) -> list[dict]:
    """Each group's statistics, and its differences from its reference: the group below it
    climbing, emrl descending."""
    top = next(g for g in groups_ if g.direction == "climb" and g.jobs[0].preset == "emrl")
    stats = {g.label: progress_file.summarize([runs[job.name] for job in g.jobs])
             for g in groups_}
    rows, below = [], None
    for group in groups_:
        episodes = group.jobs[0].episodes
        row = {"label": group.label, "direction": group.direction,
               **{key: stats[group.label][key] for key in (
                   "median", "q1", "q3", "solved", "median_final_success",
                   "mean_last_success")},
               "seeds": len(group.jobs), "episodes": episodes}
        reference = below if group.direction == "climb" else top
        if reference is not None:
            (mine, solved), (theirs, ref_solved) = (_scores(stats[group.label], episodes),
                                                    _scores(stats[reference.label], episodes))
            row["reference"] = reference.label
            row["median_difference"] = bootstrap_difference(mine, theirs, np.median)
            row["solved_difference"] = bootstrap_difference(solved, ref_solved, np.mean)
        rows.append(row)
        if group.direction == "climb":
            below = group
    return rows


def _interval(values) -> str:
    if values is None:
        return "-"
    middle, low, high = values
    return f"{middle:+.3g} [{low:+.3g}, {high:+.3g}]"


def table(rows: list[dict]) -> str:
    """The Markdown table of a task's ladder (both directions)."""
    lines = ["| group | episodes to success: median (IQR) | solved | median final success | "
             "mean success, last 10 | vs | median difference [95% CI] | solved difference "
             "[95% CI] |", "|---|---|---|---|---|---|---|---|"]
    for row in rows:
        lines.append(
            f"| {row['label']} | {progress_file.format_quartiles(row)} | "
            f"{row['solved']} / {row['seeds']} | "
            f"{row['median_final_success']:.2f} | {row['mean_last_success']:.2f} | "
            f"{row.get('reference', '-')} | {_interval(row.get('median_difference'))} | "
            f"{_interval(row.get('solved_difference'))} |")
    return "\n".join(lines)


def figure(rows: list[dict], path: pathlib.Path, title: str) -> pathlib.Path:
    """Solved seeds and median episodes to success against the rung, both directions."""
    import matplotlib.pyplot as plt

    from suite.rendering import save_figure

    figure_, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey="row")
    for ax, direction, heading in ((axes[0], "climb", "climbing from paper (rungs added)"),
                                   (axes[1], "descend", "emrl with one rung undone")):
        part = [row for row in rows if row["direction"] == direction]
        places = np.arange(len(part))
        ax.bar(places, [row["solved"] for row in part], color="C2", alpha=0.6,
               label="seeds solved within the budget")
        twin = ax.twinx()
        budget = part[0]["episodes"] + 1 if part else 41
        medians = [budget if math.isinf(row["median"] or math.inf) else row["median"]
                   for row in part]
        twin.plot(places, medians, "o-", color="C0", label="median episodes to success")
        twin.set_ylim(0, budget + 2)
        twin.axhline(budget, color="C0", ls=":", lw=0.8)
        twin.set_ylabel(f"median episodes to success ({budget}: never)")
        ax.set_xticks(places, [row["label"] for row in part], rotation=35, ha="right",
                       fontsize=8)
        ax.set_ylim(0, max(row["seeds"] for row in rows) + 0.5)
        ax.set_ylabel("seeds solved")
        ax.set_title(heading, fontsize=10)
        if direction == "climb":
            handles = ax.get_legend_handles_labels()[0] + twin.get_legend_handles_labels()[0]
            ax.legend(handles, [h.get_label() for h in handles], loc="center left",
                      fontsize=8)
    figure_.suptitle(title)
    return save_figure(figure_, path)


def write_report(tasks, seeds, episodes: int, root: pathlib.Path, out: pathlib.Path,
                 command: str) -> str:
    """ladder.md, ladder.json and a figure per task in `out`, from the runs in `root`."""
    text = [f"# The ladder from paper to emrl\n\nCommand: `{command}`\n"]
    summary = {}
    for domain, task in tasks:
        task_groups, invalid = groups(domain, task, seeds, episodes)
        runs = reproduce.read_runs([job for g in task_groups for job in g.jobs], root)
        rows = compare(task_groups, runs)
        summary[f"{domain}/{task}"] = rows
        picture = figure(rows, out / f"ladder-{domain}-{task}.png",
                         f"{domain}.{task}: the ladder, seeds {seeds[0]}-{seeds[-1]}")
        text += [f"## {domain}.{task}\n", table(rows), "", *invalid, "",
                 f"![ladder]({picture.name})", ""]
    (out / "ladder.json").write_text(json.dumps(summary, indent=2))
    (out / "ladder.md").write_text("\n".join(text))
    return "\n".join(text)
