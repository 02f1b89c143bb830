"""A learner's progress file, one row per episode, shared by every learner on the suite.

`progress.csv` has the columns `episode`, `train_return`, the evaluation after the episode
(EVALUATION_FIELDS, from `suite.evaluation.evaluate`), the learner's own columns, then
`wall_time` (seconds since the run started).
"""

from __future__ import annotations

import csv
import os
import pathlib

from suite.evaluation import Evaluation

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
