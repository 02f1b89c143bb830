"""A learner's progress file, one row per episode, shared by every learner on the suite.

`progress.csv` has the columns `episode`, `train_return`, the evaluation after the episode
(EVALUATION_FIELDS, from `suite.evaluation.evaluate`), the learner's own columns, then
`wall_time` (seconds since the run started). The summaries below (episodes to success, its
quantiles over seeds, steadiness) are those every table of the project prints.
"""

from __future__ import annotations

import csv
import math
import os
import pathlib
from typing import Iterable

import numpy as np

from suite.evaluation import Evaluation

LAST_EPISODES = 10  # steadiness: mean success over each run's last 10 episodes
EVALUATION_FIELDS = ("solved", "success_fraction", "hanging_success", "hanging_return",
                     "swingup_time", "eval_mean_return")


def fields(learner_fields: tuple[str, ...] = ()) -> tuple[str, ...]:
    """The columns of a progress file with the learner's own columns."""
    return ("episode", "train_return", *EVALUATION_FIELDS, *learner_fields, "wall_time")


def evaluation_row(result: Evaluation) -> dict:
    """The EVALUATION_FIELDS of one evaluation, as a progress row writes them."""
    return {"solved": int(result.solved), "success_fraction": result.success_fraction,
            "hanging_success": int(result.hanging_success),
            "hanging_return": result.hanging_return, "swingup_time": result.swingup_time,
            "eval_mean_return": result.mean_return}


def write_progress(path: pathlib.Path, rows: list[dict], columns: tuple[str, ...]) -> None:
    """Writes all rows (header `columns`) through a temporary file and a rename."""
    temporary = pathlib.Path(path).with_suffix(".csv.tmp")
    with open(temporary, "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({key: row[key] for key in columns})
    os.replace(temporary, path)


def read_progress(path) -> list[dict]:
    """Reads a progress.csv as a list of dicts of numbers (ints where written as ints)."""
    with open(path, newline="") as file:
        return [{key: _number(value) for key, value in row.items()}
                for row in csv.DictReader(file)]


def _number(text: str):
    try:
        return int(text)
    except ValueError:
        return float(text)


def episodes_to_success(rows: list[dict]) -> int | None:
    """The first episode after which the policy is solved (see suite.evaluation), or None."""
    for row in rows:
        if row["solved"]:
            return int(row["episode"])
    return None


def order_statistic(values: Iterable[float], quantile: float) -> float:
    """Linear-interpolated quantile where values may be inf (a run never solved)."""
    ordered = np.sort(np.asarray(list(values), dtype=float))
    position = quantile * (ordered.size - 1)
    low, high = math.floor(position), math.ceil(position)
    if low == high or ordered[high] == ordered[low]:
        return float(ordered[low])
    return float(ordered[low] + (position - low) * (ordered[high] - ordered[low]))


def last_success(rows: list[dict], episodes: int = LAST_EPISODES) -> float:
    """Mean success fraction over a run's last `episodes` episodes: how steady it ends."""
    return float(np.mean([row["success_fraction"] for row in rows[-episodes:]]))


def format_episodes(value: float | None) -> str:
    """An episodes-to-success figure as the tables print it: "never" for None or inf."""
    return "never" if value is None or math.isinf(value) else f"{value:g}"


def format_quartiles(stats: dict) -> str:
    """A `summarize` result's episodes to success as the tables print it: "median (q1-q3)"."""
    median, q1, q3 = (format_episodes(stats[key]) for key in ("median", "q1", "q3"))
    return f"{median} ({q1}-{q3})"


def summarize(runs: list[list[dict]]) -> dict:
    """What every table prints of a group of runs (each a list of progress rows, one per
    seed): episodes to success of each (None: never) with its median and quartiles (an
    unsolved run counts as never), how many solved, their sum (an unsolved run as its budget
    + 1), and the final and last-episodes success, return, swing-up time and wall time."""
    solved = [episodes_to_success(rows) for rows in runs]
    filled = [math.inf if e is None else e for e in solved]
    finals = [rows[-1] for rows in runs]

    def episodes(quantile):
        value = order_statistic(filled, quantile)
        return None if math.isinf(value) else value

    return {
        "episodes_to_success": solved, "median": episodes(0.5), "q1": episodes(0.25),
        "q3": episodes(0.75), "solved": sum(e is not None for e in solved),
        "episodes_sum": sum(len(rows) + 1 if e is None else e for e, rows in zip(solved, runs)),
        "median_final_success": float(np.median([r["success_fraction"] for r in finals])),
        "mean_last_success": float(np.mean([last_success(rows) for rows in runs])),
        "median_final_return": float(np.median([r["eval_mean_return"] for r in finals])),
        "median_swingup_time": float(np.median([r["swingup_time"] for r in finals])),
        "mean_wall_time": float(np.mean([r["wall_time"] for r in finals])),
        "wall_time_per_episode": float(np.mean([r["wall_time"] / len(rows)
                                                for r, rows in zip(finals, runs)])),
    }
