"""Plots made from what a run folder holds."""

from __future__ import annotations

import pathlib

import matplotlib.pyplot as plt
import numpy as np

from suite.rendering import save_figure  # sets matplotlib's Agg backend


def learning_curve(rows: list[dict], path, title: str = "") -> pathlib.Path:
    """Training return, evaluation return and success fraction against episodes."""
    episodes = np.array([row["episode"] for row in rows])
    figure, (ax_return, ax_success) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    ax_return.plot(episodes, [row["train_return"] for row in rows], "o-", ms=3,
                   label="training episode (stochastic actor)")
    ax_return.plot(episodes, [row["eval_mean_return"] for row in rows], "s-", ms=3,
                   label="deterministic actor, mean over the 30 evaluation starts")
    ax_return.plot(episodes, [row["hanging_return"] for row in rows], "^-", ms=3,
                   label="deterministic actor from hanging still (acrobot: first start)")
    ax_return.set_ylabel("return")
    ax_return.legend(loc="upper left", fontsize=8)
    ax_success.plot(episodes, [row["success_fraction"] for row in rows], "o-", ms=3,
                    color="C2", label="success fraction (30 starts)")
    solved = [row["episode"] for row in rows if row["solved"]]
    if solved:
        ax_success.axvline(solved[0], color="k", ls="--", lw=0.8,
                           label=f"solved at episode {solved[0]}")
    ax_success.set_ylim(-0.05, 1.05)
    ax_success.set_xlabel("episode")
    ax_success.set_ylabel("success")
    ax_success.legend(loc="upper left", fontsize=8)
    if title:
        ax_return.set_title(title)
    return save_figure(figure, path)


def seed_curves(curves: dict[str, list[list[dict]]], path, title: str = "") -> pathlib.Path:
    """Median and interquartile band over seeds of evaluation return and success, per label."""
    figure, (ax_return, ax_success) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    for index, (label, runs) in enumerate(curves.items()):
        length = min(len(rows) for rows in runs)
        episodes = np.arange(1, length + 1)
        for axis, key in ((ax_return, "eval_mean_return"), (ax_success, "success_fraction")):
            values = np.array([[row[key] for row in rows[:length]] for rows in runs])
            low, median, high = np.percentile(values, [25, 50, 75], axis=0)
            axis.fill_between(episodes, low, high, color=f"C{index}", alpha=0.25, lw=0)
            axis.plot(episodes, median, color=f"C{index}", label=f"{label} ({len(runs)} seeds)")
    ax_return.set_ylabel("evaluation return\n(mean over starts)")
    ax_return.legend(loc="upper left", fontsize=8)
    ax_success.set_ylabel("success fraction")
    ax_success.set_ylim(-0.05, 1.05)
    ax_success.set_xlabel("episode")
    if title:
        ax_return.set_title(title)
    return save_figure(figure, path)
