"""Plots of a learner's progress rows (suite.progress) and of maps over the state space."""

from __future__ import annotations

import pathlib

import matplotlib.pyplot as plt
import numpy as np

from suite.rendering import save_figure  # sets matplotlib's Agg backend


_OUTSIDE = {"loc": "center left", "bbox_to_anchor": (1.01, 0.5), "fontsize": 8}


def learning_curve(rows: list[dict], path, title: str = "") -> pathlib.Path:
    """Training return (by start kind, where rows hold `start_angle`), evaluation return and
    success fraction against episodes."""
    episodes = np.array([row["episode"] for row in rows])
    train = np.array([row["train_return"] for row in rows])
    figure, (ax_return, ax_success) = plt.subplots(2, 1, sharex=True, figsize=(9, 5))
    hanging = np.array([abs(row.get("start_angle", 0.0)) > np.pi / 2 for row in rows])
    if hanging.any():
        for mask, marker, start in ((~hanging, "o", "near upright"),
                                    (hanging, "v", "near hanging")):
            ax_return.plot(episodes[mask], train[mask], marker, ms=4, color="C0",
                           mfc="none" if marker == "v" else "C0",
                           label=f"training episode from {start} (stochastic actor)")
    else:
        ax_return.plot(episodes, train, "o-", ms=3, label="training episode (stochastic actor)")
    ax_return.plot(episodes, [row["eval_mean_return"] for row in rows], "s-", ms=3, color="C1",
                   label="deterministic actor,\nmean over the fixed evaluation starts")
    if not np.isnan(rows[-1]["swingup_time"]):  # the pendulum's
        ax_return.plot(episodes, [row["hanging_return"] for row in rows], "^-", ms=3,
                       color="C4", label="deterministic actor from hanging still")
    ax_return.set_ylabel("return")
    ax_return.legend(**_OUTSIDE)
    ax_success.plot(episodes, [row["success_fraction"] for row in rows], "o-", ms=3,
                    color="C2", label="success fraction\n(fixed evaluation starts)")
    solved = [row["episode"] for row in rows if row["solved"]]
    if solved:
        ax_success.axvline(solved[0], color="k", ls="--", lw=0.8,
                           label=f"solved at episode {solved[0]}")
    ax_success.set_ylim(-0.05, 1.05)
    ax_success.set_xlabel("episode")
    ax_success.set_ylabel("success")
    ax_success.legend(**_OUTSIDE)
    if title:
        ax_return.set_title(title)
    return save_figure(figure, path)


def seed_curves(curves: dict[str, list[list[dict]]], path, title: str = "",
                marks: dict[str, float] | None = None) -> pathlib.Path:
    """Median and interquartile band over seeds of evaluation return and success, per label;
    `marks` (label -> episode) are dotted lines, e.g. the paper's episodes to success."""
    figure, (ax_return, ax_success) = plt.subplots(2, 1, sharex=True, figsize=(9, 5))
    for index, (label, runs) in enumerate(curves.items()):
        length = min(len(rows) for rows in runs)
        episodes = np.arange(1, length + 1)
        for axis, key in ((ax_return, "eval_mean_return"), (ax_success, "success_fraction")):
            values = np.array([[row[key] for row in rows[:length]] for rows in runs])
            low, median, high = np.percentile(values, [25, 50, 75], axis=0)
            axis.fill_between(episodes, low, high, color=f"C{index}", alpha=0.25, lw=0)
            axis.plot(episodes, median, color=f"C{index}", label=f"{label} ({len(runs)} seeds)")
    for index, (label, episode) in enumerate((marks or {}).items()):
        for axis in (ax_return, ax_success):
            axis.axvline(episode, color=f"C{index}", ls=":", lw=1.2,
                         label=label if axis is ax_success else None)
    ax_return.set_ylabel("evaluation return\n(mean over starts)")
    ax_return.legend(**_OUTSIDE)
    ax_success.set_ylabel("success fraction")
    ax_success.set_ylim(-0.05, 1.05)
    ax_success.set_xlabel("episode")
    if marks:
        ax_success.legend(**_OUTSIDE)
    if title:
        ax_return.set_title(title)
    return save_figure(figure, path)


def state_maps(xs: np.ndarray, ys: np.ndarray, value: np.ndarray, torque: np.ndarray, path,
               labels: tuple[str, str], torque_limit: float, trajectory: np.ndarray | None = None,
               title: str = "") -> pathlib.Path:
    """The critic's value and the actor's torque over a state-space slice, side by side.

    `value` and `torque` are (len(ys), len(xs)); `trajectory` (N, 2), drawn on both, is a
    path in the same two coordinates.
    """
    figure, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    extent = (xs[0], xs[-1], ys[0], ys[-1])
    panels = ((axes[0], value, "viridis", None, "critic's value V(x)"),
              (axes[1], torque, "coolwarm", (-torque_limit, torque_limit),
               "deterministic actor's torque (N m)"))
    for axis, field, colours, limits, name in panels:
        vmin, vmax = limits if limits else (None, None)
        image = axis.imshow(field, origin="lower", extent=extent, aspect="auto", cmap=colours,
                            vmin=vmin, vmax=vmax, interpolation="nearest")
        figure.colorbar(image, ax=axis, label=name)
        if trajectory is not None:
            axis.plot(trajectory[:, 0], trajectory[:, 1], "k.", ms=1.5,
                      label="the policy's episode of timeseries.png")
        axis.set_xlim(xs[0], xs[-1])
        axis.set_ylim(ys[0], ys[-1])
        axis.set_xlabel(labels[0])
    axes[0].set_ylabel(labels[1])
    if trajectory is not None:
        axes[0].legend(loc="upper left", fontsize=8, markerscale=6)
    if title:
        figure.suptitle(title)
    return save_figure(figure, path)
