"""``rcpo-bench report``: tables with confidence intervals, figures and ``REPORT.md`` from a result set.

A result set is either a folder of run directories (aggregated first, `benchmark.aggregate`) or a folder that
already holds ``summary.csv`` and ``curves.csv`` (a committed reproduction), so a committed report can be
regenerated from its committed data alone. Everything written is a deterministic function of those tables: the
statistics are closed-form and figures carry no timestamps, so the same data gives the same bytes.

Per task and limit, one table row per method (`benchmark.methods`): means over seeds with 95% Student-t intervals,
the number of seeds n beside them (with a warning below 5), feasibility marks from those intervals, and the best
feasible method in bold. The paper's claims are checked by `benchmark.claims`.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pandas as pd

from baselines.multipliers import LEARNED
from benchmark import aggregate, claims, integrity, stats
from benchmark.aggregate import column_name, constraint_column, has_deterministic, is_tabular, return_column
from benchmark.methods import (
    BELOW_DO_NOTHING,
    DO_NOTHING,
    FEW_SEEDS,
    MARKS,
    MethodRow,
    groups,
    method_order,
    method_rows,
)

FRONTIER_POINTS = 30
DO_NOTHING_NOTE = (
    f"{BELOW_DO_NOTHING} the mean return is below that of {DO_NOTHING}, the zero action on every step (evaluated the "
    "same way): training did worse than doing nothing."
)
FEW_SEEDS_NOTE = (
    f"† fewer than {FEW_SEEDS} seeds: the t-interval is wide and its coverage rests on near-normal values across "
    "seeds (README, Statistics); read ~ as unknown, not as borderline."
)


# ---------------------------------------------------------------------------------------------------------- loading


@dataclasses.dataclass
class ResultSet:
    """The tables a report is made from."""

    summary: pd.DataFrame
    curves: pd.DataFrame
    oracle: pd.DataFrame  # exact optima of tabular tasks: the scored limits and a frontier grid (may be empty)
    provenance: dict


ORACLE_COLUMNS = [
    "task", "kind", "limit", "optimal_reward", "optimal_cost", "optimal_multiplier", "unconstrained_reward",
    "unconstrained_cost", "uniform_reward",
]  # fmt: skip


def oracle_table(summary: pd.DataFrame, frontier_points: int = FRONTIER_POINTS) -> pd.DataFrame:
    """Exact optima of the tabular tasks in ``summary``: at each scored limit, and over a grid of limits (frontier).

    The grid is geometric from 10⁻⁴ of the unconstrained optimum's J_C (or ten times the least achievable J_C, if
    larger) up to the unconstrained optimum's J_C. A grid point the LP solver fails on is left out of the frontier.
    """
    from benchmark import oracle

    rows = []
    for task in sorted(summary["task"].unique()):
        if not is_tabular(summary[summary["task"] == task]):
            continue
        model = oracle.task_model(task)
        low = oracle.least_cost(model)
        high = oracle.reference(task, float(summary["limit"].max()))["unconstrained_cost"]
        grid = np.geomspace(max(10 * low, 1e-4 * high), high, frontier_points) if frontier_points else []
        scored = sorted(summary.loc[summary["task"] == task, "limit"].unique())
        for kind, limits in (("limit", scored), ("frontier", grid)):
            for limit in limits:
                try:
                    ref = oracle.reference(task, float(limit))
                except (oracle.InfeasibleError, RuntimeError):
                    if kind == "limit":
                        raise
                    continue
                rows.append(
                    {"task": task, "kind": kind, "limit": float(limit), **{k: ref[k] for k in ORACLE_COLUMNS[3:]}}
                )
    return pd.DataFrame(rows, columns=ORACLE_COLUMNS)


def provenance(root: Path, hashes: set[str] | None = None) -> dict:
    """Where the runs came from: commits, machines, package versions, run and sweep wall time."""
    manifests = [m for _, m in aggregate.complete_runs(root, hashes)]
    if not manifests:
        return {}
    starts = sorted(m["start_time"] for m in manifests)
    ends = sorted(m["end_time"] for m in manifests)
    return {
        "runs": len(manifests),
        "commits": sorted({f"{m.get('commit')}{' (dirty)' if m.get('dirty') else ''}" for m in manifests}),
        "platforms": sorted({m.get("platform", "?") for m in manifests}),
        "python": sorted({m.get("python", "?") for m in manifests}),
        "threads_per_run": sorted({m.get("threads") for m in manifests}),
        "packages": manifests[0].get("packages", {}),
        "first_start": starts[0],
        "last_end": ends[-1],
        "run_wall_s": round(sum(float(m["wall_s"]) for m in manifests), 1),
    }


def load(source: Path, frontier_points: int = FRONTIER_POINTS, suite: Path | None = None) -> ResultSet:
    """Read a result set: aggregate the run directories under ``source``, or read its ``summary.csv`` and friends.

    With ``suite`` (a suite file), only the runs of that suite are aggregated, and the protocol says how many of the
    suite's runs were complete.

    Raises:
        FileNotFoundError: if ``source`` does not exist or holds neither tables nor complete runs.
    """
    source = Path(source)
    if aggregate.holds_tables(source):
        prov = aggregate.read_provenance(source)
        summary, curves = aggregate.read_summary(source)  # checked against the records in ``prov``
        path = source / "oracle.csv"
        oracle = pd.read_csv(path) if path.exists() else oracle_table(summary, frontier_points)
        return ResultSet(summary, curves, oracle, prov)
    hashes, expected = None, None
    if suite is not None:
        from benchmark.store import run_dir
        from benchmark.suite import load_suite

        parsed = load_suite(suite)
        hashes = {cfg.config_hash for cfg in parsed.runs}
        expected = [run_dir(Path(), cfg) for cfg in parsed.runs]
    summary, curves, left_out = aggregate.read_results(source, hashes, expected)
    prov = provenance(source, hashes)
    if suite is not None:
        prov.update(suite=parsed.name, suite_runs=len(parsed.runs))
    if left_out:
        prov["left_out"] = left_out
    return ResultSet(summary, curves, oracle_table(summary, frontier_points), prov)


# ----------------------------------------------------------------------------------------------------------- tables


def _ci(i: stats.Interval, percent: bool = False) -> str:
    if percent:
        return f"{100 * i.estimate:.2f}% [{100 * i.low:.2f}, {100 * i.high:.2f}]"
    return f"{i.estimate:.4g} [{i.low:.4g}, {i.high:.4g}]"


def _header(tabular: bool, deterministic: bool = False) -> list[str]:
    cols = ["method", "seeds n"]
    if tabular:
        cols += ["exact J_R [95% CI]", "exact J_C [95% CI]", "gap to optimum [95% CI]"]
    cols += ["return (MC) [95% CI]", "constraint (MC) [95% CI]", "feasible seeds [95% CI]", "feasible"]
    if deterministic:
        cols += ["return, mean action [95% CI]", "constraint, mean action [95% CI]", "feasible, mean action"]
    return cols


def _cells(r: MethodRow, tabular: bool) -> list[str]:
    cells = [r.label, f"{r.seeds}{'†' if r.seeds < FEW_SEEDS else ''}"]
    if tabular:
        cells += [_ci(r.ret), _ci(r.constraint), _ci(r.gap, percent=True) if r.gap else "-"]
    rate = r.feasible_rate
    cells += [
        _ci(r.mc_return) + (f" {BELOW_DO_NOTHING}" if r.below_do_nothing else ""),
        _ci(r.mc_constraint),
        f"{r.feasible}/{r.seeds} [{rate.low:.2f}, {rate.high:.2f}]",
        MARKS[r.mark],
    ]
    if r.det_return is not None:
        below = f" {BELOW_DO_NOTHING}" if r.det_below_do_nothing else ""
        cells += [_ci(r.det_return) + below, _ci(r.det_constraint), MARKS[r.det_mark]]
    return cells


def _optimum_line(oracle: pd.DataFrame, task: str, limit: float) -> str | None:
    ref = oracle[(oracle["task"] == task) & (oracle["kind"] == "limit") & np.isclose(oracle["limit"], limit)]
    if ref.empty:
        return None
    o = ref.iloc[0]
    return (
        f"Exact optimum J_R* = {o['optimal_reward']:.4f} (J_C* = {o['optimal_cost']:.4f}, λ* = "
        f"{o['optimal_multiplier']:.4f}); unconstrained optimum J_R = {o['unconstrained_reward']:.4f} (J_C = "
        f"{o['unconstrained_cost']:.4f}); uniform random policy J_R = {o['uniform_reward']:.4f}."
    )


def markdown_tables(result: ResultSet) -> str:
    """One Markdown table per (task, limit); the best feasible method in bold."""
    out = []
    for task, limit, g in groups(result.summary):
        tabular = is_tabular(g)
        out += [f"### {task}, α = {limit:g}", ""]
        line = _optimum_line(result.oracle, task, limit)
        if line:
            out += [line, ""]
        header = _header(tabular, has_deterministic(g))
        out += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for r in method_rows(g):
            cells = _cells(r, tabular)
            if r.best:
                cells[0] = f"**{cells[0]}** (best feasible)"
            out.append("| " + " | ".join(cells) + " |")
        out.append("")
        if _few_seeds(g):
            out += [FEW_SEEDS_NOTE, ""]
        if DO_NOTHING in set(g["label"]):
            out += [DO_NOTHING_NOTE, ""]
    return "\n".join(out)


def _few_seeds(group: pd.DataFrame) -> bool:
    return bool((group.groupby("label")["seed"].count() < FEW_SEEDS).any())


def _tex(text: str) -> str:
    for a, b in (
        ("%", r"\%"),
        ("_", r"\_"),
        ("α", r"$\alpha$"),
        ("λ", r"$\lambda$"),
        ("✓", r"\checkmark"),
        ("↓", r"$\downarrow$"),
    ):
        text = text.replace(a, b)
    return text.replace("✗", r"$\times$").replace("~", r"$\sim$").replace("†", r"$^\dagger$")


def latex_tables(result: ResultSet) -> str:
    """The same tables as LaTeX ``tabular`` environments (booktabs), one per (task, limit)."""
    out = ["% Generated by `rcpo-bench report`; needs \\usepackage{booktabs,amssymb}.", ""]
    for task, limit, g in groups(result.summary):
        tabular = is_tabular(g)
        header = [h.replace("[95% CI]", "").strip() for h in _header(tabular, has_deterministic(g))]
        few = " " + _tex(FEW_SEEDS_NOTE.split(":")[0]) + "." if _few_seeds(g) else ""
        out += [
            r"\begin{table}[ht]",
            r"\centering\small",
            rf"\caption{{{_tex(task)}, $\alpha = {limit:g}$: mean over n seeds [95\% Student-t CI].{few}}}",
            r"\begin{tabular}{" + "l" * len(header) + "}",
            r"\toprule",
            " & ".join(_tex(h) for h in header) + r" \\",
            r"\midrule",
        ]
        for r in method_rows(g):
            cells = [_tex(c) for c in _cells(r, tabular)]
            if r.best:
                cells[0] = rf"\textbf{{{cells[0]}}}"
            out.append(" & ".join(cells) + r" \\")
        out += [r"\bottomrule", r"\end{tabular}", r"\end{table}", ""]
    return "\n".join(out)


# ---------------------------------------------------------------------------------------------------------- figures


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

    named = {"rcpo": ("tab:blue", 2.0, "*"), "lagrange": ("tab:red", 1.6, "D"), "unconstrained": ("k", 1.2, "s")}
    if label in named:
        return named[label]
    cmap = matplotlib.colormaps["viridis"]
    i = fixed_labels.index(label) if label in fixed_labels else 0
    return (cmap(i / max(len(fixed_labels) - 1, 1) * 0.85), 0.8, "o")


def _band(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean over seeds (rows) per curve point (columns) with a 95% Student-t band (NaN points left out)."""
    return stats.mean_interval(matrix, axis=0)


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
    fig, axes = plt.subplots(len(rows), len(limits), figsize=(5.2 * len(limits), 8.4), sharex=True, squeeze=False)
    for j, a in enumerate(limits):
        ca = c[c["limit"] == a]
        for label in sorted(ca["label"].unique(), key=method_order):
            color, lw, _ = _style(label, fixed)
            for i, (metric, _) in enumerate(rows):
                if metric == "multiplier" and label not in LEARNED:
                    continue
                m = ca[(ca["label"] == label) & (ca["metric"] == metric)]
                wide = m.pivot(index="seed", columns="env_steps", values="value")
                mean, low, high = _band(wide.to_numpy(dtype=np.float64))
                x = wide.columns.to_numpy(dtype=np.float64)
                n = len(wide)
                axes[i, j].plot(x, mean, color=color, lw=lw, label=f"{label} ({n} seeds)")
                axes[i, j].fill_between(x, low, high, color=color, alpha=0.15, lw=0)
        axes[1, j].axhline(a, color="k", ls="--", lw=1, label=f"limit α = {a:g}")
        # Early exploration (returns of -2 and below) would squash the rest: scale to the last 80% of training.
        late = ca[(ca["metric"] == "ep_return") & (ca["env_steps"] >= 0.2 * ca["env_steps"].max())]
        means = late.groupby(["label", "env_steps"])["value"].mean()
        if means.notna().any():
            low, high = float(means.min()), float(means.max())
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
        axes[1, j].legend(fontsize=6, ncol=2, loc="best")
        axes[2, j].legend(fontsize=7)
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
    fig, axes = plt.subplots(1, len(limits), figsize=(5.2 * len(limits), 4.4), squeeze=False)
    frontier = result.oracle[(result.oracle["task"] == task) & (result.oracle["kind"] == "frontier")]
    for j, a in enumerate(limits):
        ax = axes[0, j]
        ta = t[t["limit"] == a]
        points = {}
        for label in sorted(ta["label"].unique(), key=method_order):
            g = ta[ta["label"] == label]
            points[label] = (stats.mean_ci(g[ccol]), stats.mean_ci(g[rcol]))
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
                ms=11 if label == "rcpo" else 6,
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
                ax.annotate(f"{label}: {y.estimate:.3g}", (x.estimate, low), textcoords="offset points",
                            xytext=(4, 4 + 10 * k), fontsize=7, color="0.2")  # fmt: skip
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
        ax.legend(fontsize=6, loc="best")
    fig.tight_layout()
    paths = _save(fig, out / f"pareto-{task}")
    plt.close(fig)
    return paths


# ----------------------------------------------------------------------------------------------------------- report


def protocol(result: ResultSet) -> list[str]:
    """How the numbers were made: seeds, budget, final-value measurement, statistics, provenance."""
    s = result.summary
    seeds = sorted(s["seed"].unique())
    budgets = sorted(s["env_steps"].unique())
    episodes = sorted(s["eval_episodes"].unique())
    unique_runs = s.drop_duplicates("config_hash")
    lines = [
        f"- Runs: {len(unique_runs)} ({', '.join(f'{n} {lab}' for lab, n in _counts(unique_runs))}); seeds "
        f"{_span(seeds)}; budget {', '.join(f'{b:,}' for b in budgets)} env steps per run.",
        f"- Final values: the final policy (stochastic) on {', '.join(str(e) for e in episodes)} fresh evaluation "
        "episodes seeded apart from training, one episode per env copy (return and constraint, MC)."
        + (
            " For tabular tasks also its exact J_R and J_C from the oracle's policy evaluation (no sampling), which "
            "the feasibility columns and marks use; gap = (J_R* − J_R) / (J_R* − J_R(uniform))."
            if s["exact_reward"].notna().any()
            else ""
        )
        + (
            " Learners with a mean action (PPO) are also evaluated with it (deterministic, on the same initial "
            "states); marks and best feasible use the stochastic policy, the one trained and constrained."
            if "final_return_deterministic" in s and s["final_return_deterministic"].notna().any()
            else ""
        ),
        "- Frozen multipliers (fixed, unconstrained) never read α: each run is scored against every limit of its "
        "task. Learned multipliers (rcpo, lagrange) are trained and scored per limit.",
        "- Intervals: mean over the n seeds (column `seeds n`) with a 95% Student-t interval, x̄ ± t(n − 1) · s / √n, "
        "whose simulated coverage on normal data is 0.95 at n = 3, 5 and 10 (README, Statistics; a percentile "
        f"bootstrap of 3 seeds is [min, max] and covers about 75%); † marks fewer than {FEW_SEEDS} seeds. Feasible "
        "seeds with an exact Clopper-Pearson 95% interval. ✓: the interval of the mean constraint lies at or below α; "
        "✗: above α; ~: it straddles α. Best feasible: the ✓ method with the highest mean return.",
        "- Claims: differences of means with Welch's interval and test; the tests behind one claim are "
        f"Holm-adjusted together at {claims.SIGNIFICANCE:g}, and each claim says how many it made.",
        "- Training curves: each run's metrics rows (one per multiplier update) averaged in "
        f"{aggregate.CURVE_POINTS} consecutive chunks; bands are 95% Student-t bands over seeds.",
    ]
    p = result.provenance
    if p.get("suite"):
        lines.append(
            f"- Suite `{p['suite']}`: {p['runs']} of its {p['suite_runs']} runs complete"
            + ("." if p["runs"] == p["suite_runs"] else " (the report covers the complete ones only).")
        )
    if p.get("runs"):
        lines.append(
            f"- Provenance: commit {', '.join(p['commits'])}; {', '.join(p['platforms'])}; Python "
            f"{', '.join(p['python'])}; {p['threads_per_run']} torch thread(s) per run. Runs from {p['first_start']} "
            f"to {p['last_end']} (UTC); the runs' own wall times add up to {p['run_wall_s'] / 3600:.2f} h."
        )
    return lines


def _counts(frame: pd.DataFrame):
    counts = frame["label"].value_counts()
    return [(lab, int(counts[lab])) for lab in sorted(counts.index, key=method_order)]


def _span(values) -> str:
    values = [int(v) for v in values]
    if values == list(range(values[0], values[-1] + 1)) and len(values) > 2:
        return f"{values[0]}–{values[-1]}"
    return ", ".join(map(str, values))


def write_report(
    source: Path,
    out: Path | None = None,
    title: str | None = None,
    frontier_points: int = FRONTIER_POINTS,
    suite: Path | None = None,
) -> list[Path]:
    """Build every table, figure and ``REPORT.md`` of a result set into ``out``; returns the files written.

    ``out`` defaults to ``source``: run on a committed report folder, this regenerates the report from its tables.
    The row count and SHA-256 of each table written go into ``provenance.json``, so a cut or edited table is
    refused when the report is rebuilt from it.

    Raises:
        benchmark.store.StoreError: if ``out`` is not a folder that can be written (checked before any work).
    """
    from benchmark.store import check_output_folder

    source = Path(source)
    out = Path(out) if out is not None else source
    if source.is_dir():  # a missing source is named by `load`, not by a folder made for it here
        check_output_folder(out)
    result = load(source, frontier_points, suite)
    title = title or result.provenance.get("title") or "Results"
    result.provenance["title"] = title  # kept, so regenerating the report needs no arguments
    # The tables the report is made from travel with it, so it can be rebuilt from them alone.
    data = [out / "summary.csv", out / "curves.csv", out / "provenance.json"]
    aggregate.write_csv(result.summary, data[0])
    aggregate.write_csv(result.curves, data[1])
    if not result.oracle.empty:
        data.append(out / "oracle.csv")
        aggregate.write_csv(result.oracle, data[-1])
    result.provenance["tables"] = integrity.table_records([data[0], data[1], *data[3:]])
    data[2].write_text(json.dumps(result.provenance, indent=1, sort_keys=True) + "\n")
    # Everything below is drawn from the tables as written (10 significant digits), not from the runs' full
    # precision: otherwise a report built from runs and its regeneration from the tables differ in figure pixels.
    written = [frame if frame.empty else pd.read_csv(path) for frame, path in
               ((result.summary, data[0]), (result.curves, data[1]), (result.oracle, out / "oracle.csv"))]  # fmt: skip
    result = dataclasses.replace(result, summary=written[0], curves=written[1], oracle=written[2])
    md, tex = out / "tables.md", out / "tables.tex"
    tables = markdown_tables(result)
    md.write_text(tables)
    tex.write_text(latex_tables(result))
    figs = figures(result, out / "figures")
    report = [f"# {title}", "", "## Protocol", "", *protocol(result), "", "## Tables", ""]
    report += [tables, *integrity.report_section(result.summary, result.provenance), "## Figures", ""]
    for f in figs:
        if f.suffix == ".png":
            report += [f"![{f.stem}](figures/{f.name})", ""]
    checked = claims.check(result.summary)
    if checked:
        report += ["## The paper's claims against this data", "", *checked]
    report_path = out / "REPORT.md"
    report_path.write_text("\n".join(report).rstrip() + "\n")
    return [*data, md, tex, report_path, *figs]
