"""The learned multipliers over training, in numbers: where λ peaked, where it ended, and what the policy did.

The figures draw these curves; this table holds the values a reader checks when a learned rule fails. Two failures
it tells apart:
- λ still rising at the end of the budget while the training estimate Ĵ_C stays above α: the learner never found a
  feasible policy it preferred (on a robot that can fall, short episodes are the sign: while J_C > α, any penalty
  summed over steps pays for ending early);
- λ that overshot: it peaked early, fell back, and the training return at the end is that of a policy driven to the
  zero action.

Every value comes from ``curves.csv`` (`benchmark.aggregate`: each run's metrics rows averaged in consecutive
chunks), so a peak is the highest chunk mean, not the highest single update. Per method, the seeds' values are
pooled: a mean with its 95% Student-t interval, or for the step of the peak the median over seeds.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from baselines.registry import learned
from benchmark import stats
from benchmark.aggregate import SETTLE_FRACTION, SETTLE_TOLERANCE, within_tolerance
from benchmark.methods import cost_ci, method_order
from benchmark.report.tables import interval_text, md_header, md_row

INTRO = (  # the report's words above the table
    "The learned multipliers' curves (Figures) in numbers, from `curves.csv`: λ's peak (the mean over seeds of "
    "each run's highest chunk) and the env step it came at (the end of its chunk, median over seeds), then the "
    "last chunk's λ, training estimate Ĵ_C and training return (mean over seeds [95% Student-t interval]). A λ "
    "still rising at the end with Ĵ_C above α never reached a feasible policy; a λ that peaked and fell back while "
    "the final return is near the do-nothing policy's overshot and drove the policy to the zero action."
)


def _per_seed(c: pd.DataFrame, with_length: bool) -> dict[str, float]:
    """One run's curve (rows of one seed, wide by metric, in env-step order) reduced to the table's values."""
    lam = c["multiplier"].to_numpy()
    peak = int(np.nanargmax(lam))
    values = {
        "peak": float(lam[peak]),
        "peak_at": float(c["env_steps"].iloc[peak]),
        "final": float(lam[-1]),
        "estimate": float(c["constraint_estimate"].iloc[-1]),
        "return": float(c["ep_return"].iloc[-1]),
    }
    if with_length:
        length = c["ep_length"].to_numpy()
        shortest = float(np.nanmin(length)) if np.isfinite(length).any() else np.nan  # a task that logs none
        values |= {"first": float(length[0]), "shortest": shortest, "last": float(length[-1])}
    return values


def multiplier_table(curves: pd.DataFrame, summary: pd.DataFrame | None = None) -> list[str]:
    """Markdown lines of the table (empty when no learned multiplier has a curve): one row per task, limit, method.

    Columns: λ's peak (mean over seeds of each run's highest chunk) and the env step it came at (median over
    seeds); λ at the end and the training estimate Ĵ_C and training return of the last chunk (mean [95% CI]); where
    the task logs episode lengths, the training episode length in the first chunk, the shortest chunk and the last
    (means over seeds); where ``summary`` has the column ``multiplier_drift`` (tables made since it was added), the
    seeds whose λ settled by the stopping rule (`benchmark.aggregate.settled`, on every metrics row), as k/n.
    """
    if curves.empty:
        return []
    c = curves[curves["label"].isin([lab for lab in curves["label"].unique() if learned(lab)])]
    if c.empty or "multiplier" not in set(c["metric"]):
        return []
    wide = c.pivot_table(index=["task", "limit", "label", "seed", "env_steps"], columns="metric", values="value")
    with_length = "ep_length" in wide and wide["ep_length"].notna().any()
    header = ["task", "α", "method", "seeds n", "λ peak", "peak at (env steps)", "λ final [95% CI]"]
    header += ["Ĵ_C final [95% CI]", "training return, final [95% CI]"]
    if with_length:
        header.append("episode length: first → shortest → final")
    settled = None  # (task, limit, label) -> "k/n" seeds whose λ settled
    if summary is not None and "multiplier_drift" in summary and summary["multiplier_drift"].notna().any():
        drifts = summary.dropna(subset=["multiplier_drift"]).groupby(["task", "limit", "label"])["multiplier_drift"]
        settled = {key: f"{sum(map(within_tolerance, d))}/{len(d)}" for key, d in drifts}
        header.append(f"λ settled (last-quarter drift within ±{SETTLE_TOLERANCE:.0%})")
    lines = md_header(header)
    keys = wide.index.droplevel(["seed", "env_steps"]).unique()
    for task, limit, label in sorted(keys, key=lambda k: (k[0], k[1], method_order(k[2]))):
        runs = wide.loc[(task, limit, label)]
        seeds = pd.DataFrame([_per_seed(runs.loc[s].reset_index(), with_length) for s in runs.index.unique("seed")])
        cells = [task, f"{limit:g}", label, str(len(seeds)), f"{seeds['peak'].mean():.4g}"]
        lam, j = (cost_ci(seeds[k]) for k in ("final", "estimate"))
        cells += [f"{seeds['peak_at'].median():,.0f}", interval_text(lam)]
        cells += [interval_text(j), interval_text(stats.mean_ci(seeds["return"]))]
        if with_length:
            means = [seeds[k].mean() for k in ("first", "shortest", "last")]
            cells.append(" → ".join(f"{m:.4g}" for m in means) if np.isfinite(means).all() else "—")
        if settled is not None:
            cells.append(settled.get((task, limit, label), "—"))
        lines.append(md_row(cells))
    if settled is not None:
        lines += [
            "",
            f"λ settled: the seeds whose λ passes the stopping rule written before the settling runs: over the last "
            f"{SETTLE_FRACTION:.0%} of a run's env steps, the least-squares drift of λ (slope × that span, on every "
            f"metrics row) is within ±{SETTLE_TOLERANCE:.0%} of λ's mean there (`benchmark.aggregate.settled`). A "
            "method whose λ has not settled is still moving: its numbers describe the budget, not a converged result.",
        ]
    return lines
