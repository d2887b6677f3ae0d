"""The report's figures, per task: training curves, and the methods in (constraint, return) space.

The training curves are means over seeds with 95% Student-t bands; the (constraint, return) plot draws each method's
final values with their intervals, the fixed-penalty sweep as a line and, for tabular tasks, the exact frontier.
Figures are saved as PNG and PDF without timestamps, so the same data gives the same bytes.
"""

from __future__ import annotations

import zlib
from pathlib import Path

import numpy as np

from baselines.registry import learned
from benchmark import stats
from benchmark.aggregate import column_name, constraint_column, return_column
from benchmark.methods import COST_FLOOR, RCPO_ROWS, cost_ci, method_order
from benchmark.report.load import ResultSet


def _save(fig, path: Path) -> list[Path]:
    """PNG and PDF without timestamps or version strings, so the same data gives the same bytes."""
    paths = []
    for suffix, meta in (
        (".png", {"Software": None}),
        (".pdf", {"Creator": None, "Producer": None, "CreationDate": None}),
    ):
        p = path.with_suffix(suffix)
        fig.savefig(p, dpi=110, metadata=meta)
        paths.append(p)
    return paths


def _style(label: str, fixed_labels: list[str]):
    import matplotlib

    named = {
        "rcpo": ("tab:blue", 2.0, "*"),
        "pid": ("tab:orange", 1.8, "P"),
        "lagrange": ("tab:red", 1.6, "D"),
        "unconstrained": ("k", 1.2, "s"),
        "do-nothing": ("0.5", 1.2, "X"),
    }
    base = label.removesuffix("-centered")  # a learned rule on the centred penalty is the same method: its style
    if base in named:
        return named[base]
    if learned(label):  # a named variant of a learned rule (rcpo-margin0.7): its own colour, stable across reports
        return (["tab:cyan", "tab:purple", "tab:brown", "tab:olive"][zlib.crc32(label.encode()) % 4], 1.8, "p")
    if label.startswith("scripted-"):  # reference drivers: grey, a marker per policy name (stable across reports)
        return ("0.35", 1.2, "v^<>p"[zlib.crc32(label.encode()) % 5])
    cmap = matplotlib.colormaps["viridis"]
    i = fixed_labels.index(label) if label in fixed_labels else 0
    return (cmap(i / max(len(fixed_labels) - 1, 1) * 0.85), 0.8, "o")


# Curves whose values cannot go below 0 (λ, Ĵ_C, episode lengths): their bands are cut at 0 like the tables' intervals.
FLOORED = {"constraint_estimate", "multiplier", "ep_length"}


def _band(matrix: np.ndarray, floor: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean over seeds (rows) per curve point (columns) with a 95% Student-t band (NaN points left out)."""
    return stats.mean_interval(matrix, axis=0, floor=floor)


# Legends sit beside their panel, not on it: a suite with a dozen methods (the robots' fixed-penalty sweep) would
# otherwise cover the curves and points it labels. Each panel gets LEGEND_W more inches of width to hold its legend.
OUTSIDE = {"fontsize": 6, "loc": "upper left", "bbox_to_anchor": (1.02, 1.0), "borderaxespad": 0.0}
LEGEND_W = 2.2


def figures(result: ResultSet, out: Path) -> list[Path]:
    """Training curves and the fixed-penalty sweep in (constraint, return) space, per task; returns the files."""
    import warnings

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    s, c = result.summary, result.curves
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN curve points (no episode finished yet)
        for task in sorted(s["task"].unique()):
            t = s[s["task"] == task]
            limits = sorted(t["limit"].unique())
            fixed = sorted({lab for lab in t["label"] if lab.startswith("fixed-")}, key=method_order)
            values = t[constraint_column(t)]
            logscale = bool((values > 0).all() and values.max() > 10 * values.min())  # a log axis if over a decade
            if not c.empty:
                written += _curves_figure(plt, task, limits, c[c["task"] == task], fixed, result, logscale, out)
            written += _pareto_figure(plt, task, limits, t, fixed, result, logscale, out)
    return written


def _curves_figure(plt, task, limits, c, fixed, result, logscale, out) -> list[Path]:
    rows = [("ep_return", "episode return (training)"), ("constraint_estimate", "constraint estimate Ĵ_C")]
    rows.append(("multiplier", "multiplier λ"))
    # Episode lengths show a penalty that pays for ending episodes early (the robots falling); tables made before
    # the curves carried them have none, and their figures stay as they were.
    if (c["metric"] == "ep_length").any():
        rows.append(("ep_length", "episode length (training)"))
    size = ((5.2 + LEGEND_W) * len(limits), 8.4 + 2.8 * (len(rows) - 3))
    fig, axes = plt.subplots(len(rows), len(limits), figsize=size, sharex=True, squeeze=False)
    for j, a in enumerate(limits):
        ca = c[c["limit"] == a]
        for label in sorted(ca["label"].unique(), key=method_order):
            color, lw, _ = _style(label, fixed)
            for i, (metric, _) in enumerate(rows):
                if metric == "multiplier" and not learned(label):
                    continue
                m = ca[(ca["label"] == label) & (ca["metric"] == metric)]
                wide = m.pivot(index="seed", columns="env_steps", values="value")
                floor = COST_FLOOR if metric in FLOORED else None
                mean, low, high = _band(wide.to_numpy(dtype=np.float64), floor)
                x = wide.columns.to_numpy(dtype=np.float64)
                n = len(wide)
                axes[i, j].plot(x, mean, color=color, lw=lw, label=f"{label} ({n} seeds)")
                axes[i, j].fill_between(x, low, high, color=color, alpha=0.15, lw=0)
        axes[1, j].axhline(a, color="k", ls="--", lw=1, label=f"limit α = {a:g}")
        # Early exploration (the grid world's returns of -100 against -2 later) would squash the rest: the axis shows
        # the last 80% of training and reaches down into the early part by at most that part's own span, so a curve
        # that rises steadily from 0 (the robots) is shown whole.
        returns = ca[ca["metric"] == "ep_return"]
        means = returns.groupby(["label", "env_steps"])["value"].mean()
        late = means[means.index.get_level_values("env_steps") >= 0.2 * ca["env_steps"].max()]
        if late.notna().any():
            low, high = float(late.min()), float(late.max())
            low = max(float(means.min()), low - (high - low))
            pad = 0.1 * (high - low) or 0.1 * abs(high) or 0.1
            axes[0, j].set_ylim(low - pad, high + pad)
        if logscale:
            axes[1, j].set_yscale("log")
        ref = result.oracle[(result.oracle["task"] == task) & (result.oracle["kind"] == "limit")]
        ref = ref[np.isclose(ref["limit"], a)]
        if not ref.empty:
            axes[2, j].axhline(ref["optimal_multiplier"].iloc[0], color="k", ls="--", lw=1, label="exact λ*")
        axes[0, j].set_title(f"{task}, α = {a:g}")
        axes[-1, j].set_xlabel("env steps")
        for i, (_, name) in enumerate(rows):
            axes[i, j].set_ylabel(name)
            axes[i, j].grid(alpha=0.3)
        axes[1, j].legend(**OUTSIDE)
        if axes[2, j].get_legend_handles_labels()[0]:  # no learned multiplier (a partial suite): no empty box
            axes[2, j].legend(**OUTSIDE)
    fig.suptitle("Mean over seeds with 95% Student-t band (n seeds in the legend)", fontsize=9)
    fig.tight_layout()
    paths = _save(fig, out / f"curves-{task}")
    plt.close(fig)
    return paths


def axis_showing(left: float, right: float, value: float, logscale: bool = False) -> tuple[float, float]:
    """Axis limits ``(left, right)`` widened, if needed, so that ``value`` (the limit α) lies inside with a margin.

    When every method is far from α (all infeasible, say), autoscaling leaves the limit off the plot.
    """
    if left < value < right:
        return left, right
    if logscale:
        return min(left, value / 1.2), max(right, value * 1.2)
    pad = 0.05 * (max(right, value) - min(left, value))
    return min(left, value - pad), max(right, value + pad)


def _pareto_figure(plt, task, limits, t, fixed, result, logscale, out) -> list[Path]:
    rcol, ccol = return_column(t), constraint_column(t)
    fig, axes = plt.subplots(1, len(limits), figsize=((5.2 + LEGEND_W) * len(limits), 4.4), squeeze=False)
    frontier = result.oracle[(result.oracle["task"] == task) & (result.oracle["kind"] == "frontier")]
    for j, a in enumerate(limits):
        ax = axes[0, j]
        ta = t[t["limit"] == a]
        points = {}
        for label in sorted(ta["label"].unique(), key=method_order):
            g = ta[ta["label"] == label]
            points[label] = (cost_ci(g[ccol]), stats.mean_ci(g[rcol]))
        if fixed:
            xs = [points[f][0].estimate for f in fixed if f in points]
            ys = [points[f][1].estimate for f in fixed if f in points]
            ax.plot(xs, ys, color="0.6", lw=0.8, zorder=1)
        for label, (x, y) in points.items():
            color, _, marker = _style(label, fixed)
            ax.errorbar(
                x.estimate,
                y.estimate,
                xerr=[[x.estimate - x.low], [x.high - x.estimate]],
                yerr=[[y.estimate - y.low], [y.high - y.estimate]],
                fmt=marker,
                color=color,
                ms=11 if label in RCPO_ROWS else 6,
                capsize=2,
                label=(label if not label.startswith("fixed-") else f"fixed λ = {label.split('-', 1)[1]}")
                + f" (n = {x.n})",
                zorder=3,
            )
        if not frontier.empty:
            ax.plot(frontier["optimal_cost"], frontier["optimal_reward"], color="k", lw=1, label="exact frontier")
            # Zoom on the frontier; a method far below it (e.g. stuck until the time limit) is marked at the edge.
            top, bottom = frontier["optimal_reward"].max(), frontier["optimal_reward"].min()
            low = bottom - 0.6 * (top - bottom)
            ax.set_ylim(low, top + 0.15 * (top - bottom))
            below = [(label, x, y) for label, (x, y) in points.items() if y.estimate < low]
            for k, (label, x, y) in enumerate(below):
                color, _, _ = _style(label, fixed)
                ax.plot(x.estimate, low, "v", color=color, ms=8, clip_on=False, zorder=4)
                ax.annotate(
                    f"{label}: {y.estimate:.3g}",
                    (x.estimate, low),
                    textcoords="offset points",
                    xytext=(4, 4 + 10 * k),
                    fontsize=7,
                    color="0.2",
                )
            ref = result.oracle[(result.oracle["task"] == task) & (result.oracle["kind"] == "limit")]
            ref = ref[np.isclose(ref["limit"], a)]
            if not ref.empty:
                ax.plot(ref["optimal_cost"], ref["optimal_reward"], "kx", ms=9, label="exact optimum at α")
        if logscale:
            ax.set_xscale("log")
        left, right = axis_showing(*ax.get_xlim(), a, logscale)
        ax.axvspan(left, a, color="tab:green", alpha=0.08, lw=0, label="feasible (J_C ≤ α)")
        ax.set_xlim(left, right)
        ax.axvline(a, color="k", ls="--", lw=1)
        ax.set_xlabel(f"{column_name(ccol)} (mean over seeds, 95% CI)")
        ax.set_ylabel(f"{column_name(rcol)} (mean over seeds, 95% CI)")
        ax.set_title(f"{task}, α = {a:g}")
        ax.grid(alpha=0.3)
        ax.legend(**OUTSIDE)
    fig.tight_layout()
    paths = _save(fig, out / f"pareto-{task}")
    plt.close(fig)
    return paths
