"""One row per method of a result table: which columns score it, statistics over its seeds, its feasibility mark.

Shared by the report (tables), the claims (`benchmark.claims`) and `rcpo-bench compare`, which must not depend on
the report's rendering. Per (task, limit) and method (seeds pooled):
- return and constraint: the mean over seeds with a 95% Student-t interval over the n seeds (`benchmark.stats`),
  a constraint's cut at 0 (`COST_FLOOR`);
- for tabular tasks, the exact J_R and J_C of the final policies and the gap to the exact optimum;
- the feasibility rate (seeds whose final policy satisfies J_C ≤ α) with an exact Clopper-Pearson interval;
- a mark: ✓ when the interval of the mean constraint lies at or below α, ✗ when it lies above, ~ when it straddles
  α (or when fewer than two seeds leave it undefined);
- the best feasible method (✓, highest mean return);
- where the learner has a mean action (PPO), return, constraint and mark of the final policy's deterministic
  (mean) action as well. Marks and "best feasible" use the stochastic policy: it is the one trained and
  constrained.
"""

from __future__ import annotations

import dataclasses
import re

import pandas as pd

from baselines.registry import learned
from benchmark import stats
from benchmark.aggregate import constraint_column, has_deterministic, return_column

MARKS = {"feasible": "✓", "infeasible": "✗", "unclear": "~"}
FEW_SEEDS = 5  # below this many seeds a table row carries a warning
# Costs are never negative (`tasks.vector` refuses a negative one), so neither is any constraint or λ: their
# intervals are cut at 0 (`benchmark.stats.mean_interval`'s floor) instead of reaching outside the support.
COST_FLOOR = 0.0


def cost_ci(values) -> stats.Interval:
    """`benchmark.stats.mean_ci` of values that cannot be negative (a constraint, Ĵ_C, λ), cut at `COST_FLOOR`."""
    return stats.mean_ci(values, floor=COST_FLOOR)


FIXED_LABEL = re.compile(r"fixed-([0-9.eE+-]+?)(-lagrangian|-centered)?$")
SHAPE_ORDER = {None: 0, "-lagrangian": 1, "-centered": 2}  # fixed penalties: the paper's shape first


def method_order(label: str):
    """Sort key of method labels: learned rules, the others, then fixed penalties by shape and value."""
    fixed = FIXED_LABEL.match(label)
    if fixed:
        return (2, SHAPE_ORDER[fixed.group(2)], float(fixed.group(1)), label)
    return (0 if learned(label) else 1, 0, 0.0, label)


@dataclasses.dataclass
class MethodRow:
    """One method at one (task, limit): statistics over its seeds."""

    label: str
    seeds: int
    ret: stats.Interval
    constraint: stats.Interval
    mc_return: stats.Interval
    mc_constraint: stats.Interval
    gap: stats.Interval | None
    feasible: int
    feasible_rate: stats.Interval
    mark: str
    det_return: stats.Interval | None = None  # the final policy's mean action (learners that have one)
    det_constraint: stats.Interval | None = None
    det_mark: str | None = None
    best: bool = False
    below_do_nothing: bool = False  # mean return below the zero-action policy's (when the table has one)
    det_below_do_nothing: bool = False


DO_NOTHING = "do-nothing"
# RCPO's own row, without a named variant: ``rcpo``, or ``rcpo-centered`` where RCPO trains on the centred penalty
# (`baselines.multipliers.Algorithm.label`); the paper's RCPO row and a gallery's RCPO panel are that row.
RCPO_ROWS = ("rcpo", "rcpo-centered")


def rcpo_row(labels) -> str | None:
    """The label of RCPO's own row among ``labels`` (`RCPO_ROWS`, ``rcpo`` first); None when it has none."""
    labels = set(labels)
    return next((lab for lab in RCPO_ROWS if lab in labels), None)


BELOW_DO_NOTHING = "↓"


def mark(interval: stats.Interval, limit: float) -> str:
    """``feasible`` when the interval lies at or below ``limit``, ``infeasible`` above it, else ``unclear``."""
    return "feasible" if interval.high <= limit else "infeasible" if interval.low > limit else "unclear"


def method_rows(group: pd.DataFrame) -> list[MethodRow]:
    """The table rows of one (task, limit) group of ``summary.csv``, in `method_order`."""
    limit = float(group["limit"].iloc[0])
    rcol, ccol = return_column(group), constraint_column(group)
    rows = []
    for label in sorted(group["label"].unique(), key=method_order):
        g = group[group["label"] == label].sort_values("seed")
        con = cost_ci(g[ccol])
        k = int(g["feasible"].sum())
        det = {}
        if has_deterministic(g):
            det_con = cost_ci(g["final_constraint_deterministic"])
            det = {
                "det_return": stats.mean_ci(g["final_return_deterministic"]),
                "det_constraint": det_con,
                "det_mark": mark(det_con, limit),
            }
        rows.append(
            MethodRow(
                label=label,
                seeds=len(g),
                ret=stats.mean_ci(g[rcol]),
                constraint=con,
                mc_return=stats.mean_ci(g["final_return"]),
                mc_constraint=cost_ci(g["final_constraint"]),
                gap=stats.mean_ci(g["gap"]) if g["gap"].notna().all() else None,
                feasible=k,
                feasible_rate=stats.binomial_ci(k, len(g)),
                mark=mark(con, limit),
                **det,
            )
        )
    feasible = [r for r in rows if r.mark == "feasible"]
    if feasible:
        max(feasible, key=lambda r: r.ret.estimate).best = True
    reference = next((r for r in rows if r.label == DO_NOTHING), None)
    if reference is not None:  # the sceptic's first question: does training beat doing nothing?
        for r in rows:
            r.below_do_nothing = r is not reference and r.ret.estimate < reference.ret.estimate
            if r.det_return is not None and reference.det_return is not None:
                r.det_below_do_nothing = r is not reference and r.det_return.estimate < reference.det_return.estimate
    return rows


def groups(summary: pd.DataFrame):
    """``(task, limit, rows of summary.csv)`` in report order."""
    for (task, limit), g in summary.groupby(["task", "limit"], sort=True):
        yield task, float(limit), g
