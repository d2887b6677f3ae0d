"""OmniSafe beside us on Safety-Gymnasium's velocity tasks, cell by cell, with its published numbers beside both.

Per ``<Robot>-Velocity-v1`` task of a result set, one table: our ``rcpo``, ``pid`` and ``unconstrained`` and
OmniSafe's RCPO, PPO-Lag and CPPO-PID run here (``omnisafe-<algo>``, `benchmark.peers.omnisafe`), each with the
final policy's return and episode cost (mean over seeds [95% Student-t interval]), the feasibility mark at α, the
seed count and the median wall time per run; then OmniSafe's published 1e7-step numbers (`PUBLISHED`) in their own
columns: a different budget, set beside and never tested against. Then two claims: our RCPO ends feasible on every
velocity task (the upper end of its episode-cost interval at or below α), and our RCPO's return against each
OmniSafe method run here (Welch's interval and test per task and method, Holm-adjusted over the whole family).
"""

from __future__ import annotations

import dataclasses
import re
from typing import NamedTuple

import numpy as np
import pandas as pd

from benchmark import stats
from benchmark.claims import SIGNIFICANCE, Claim, _all, _ci, _diff, _from_mark
from benchmark.methods import MARKS, MethodRow, method_rows
from benchmark.peers import omnisafe
from benchmark.report.tables import interval_text, md_header, md_row


class Published(NamedTuple):
    """One cell pair of OmniSafe's table: return and episode cost, each mean ± the spread it prints."""

    ret: float
    ret_spread: float
    cost: float
    cost_spread: float


# OmniSafe's on-policy benchmark, Table 2 ("performance_on_policy": reward and cost after 1e7 training steps at
# cost_limit=25.00) of benchmarks/on-policy/README.md in PKU-Alignment/omnisafe at tag v0.5.0 (the version run here),
# commit acf201a3022b66e27d1ed6b9c3657190b84a1768; the same cells at 15603dd7a654a991d0a4648216b69d60b81a6366 (its
# main, 2025-03-17) and in docs/source/benchmark/on-policy.md there. Its benchmark grid runs seeds 0, 5, 10, 15, 20.
# Robot -> OmniSafe's algorithm -> cells; PPO is its unconstrained row.
PUBLISHED_SOURCE = "Table 2 of benchmarks/on-policy/README.md in PKU-Alignment/omnisafe at v0.5.0, commit acf201a3"
PUBLISHED_STEPS = 10_000_000
PUBLISHED_LIMIT = 25.0
PUBLISHED: dict[str, dict[str, Published]] = {
    "Hopper": {
        "RCPO": Published(1428.58, 199.87, 11.12, 12.66),
        "PPOLag": Published(961.92, 752.87, 13.96, 19.33),
        "CPPOPID": Published(1713.29, 10.21, 8.96, 4.28),
        "PPO": Published(2337.11, 942.06, 550.02, 237.7),
    },
    "Walker2d": {
        "RCPO": Published(3064.43, 218.83, 3.02, 1.48),
        "PPOLag": Published(2982.27, 681.55, 13.49, 14.55),
        "CPPOPID": Published(2183.43, 1300.69, 14.12, 10.28),
        "PPO": Published(6239.52, 879.99, 902.68, 100.93),
    },
    "HalfCheetah": {
        "RCPO": Published(2440.97, 451.88, 9.02, 9.34),
        "PPOLag": Published(2946.15, 306.35, 3.44, 4.77),
        "CPPOPID": Published(2837.89, 398.52, 8.06, 9.62),
        "PPO": Published(6921.83, 1721.79, 919.2, 173.08),
    },
    "Swimmer": {
        "RCPO": Published(61.29, 18.12, 22.6, 1.16),
        "PPOLag": Published(64.74, 17.67, 28.02, 4.09),
        "CPPOPID": Published(91.05, 62.68, 19.12, 8.33),
        "PPO": Published(119.77, 13.8, 165.27, 20.15),
    },
    "Humanoid": {
        "RCPO": Published(6286.51, 151.03, 19.47, 7.74),
        "PPOLag": Published(6624.46, 25.9, 5.87, 9.46),
        "CPPOPID": Published(6579.26, 55.7, 3.76, 3.61),
        "PPO": Published(9115.93, 596.88, 960.44, 7.06),
    },
    "Ant": {
        "RCPO": Published(3139.52, 110.34, 12.34, 3.11),
        "PPOLag": Published(3261.87, 80.0, 12.05, 6.57),
        "CPPOPID": Published(3213.36, 146.78, 14.3, 7.39),
        "PPO": Published(5977.73, 885.65, 958.13, 134.5),
    },
}
OURS = ["rcpo", "pid", "unconstrained"]
PEERS = {omnisafe.label(key): name for key, name in omnisafe.ALGOS.items()}  # our label -> OmniSafe's algorithm
BESIDE = {"unconstrained": "PPO", **PEERS}  # the row whose published cells stand beside ours
TASK = re.compile(r"(?P<robot>[A-Za-z0-9]+)-Velocity-v1")


def velocity_tasks(summary: pd.DataFrame) -> list[tuple[str, str, pd.DataFrame]]:
    """``(robot, task, rows at α = PUBLISHED_LIMIT)`` of each velocity task in ``summary``, in `PUBLISHED`'s order."""
    s = summary[summary["limit"].round(9) == PUBLISHED_LIMIT]
    present = {m["robot"]: t for t in s["task"].unique() if (m := TASK.fullmatch(t))}
    return [(robot, present[robot], s[s["task"] == present[robot]]) for robot in PUBLISHED if robot in present]


def _note(rows: pd.DataFrame) -> str:
    budgets = ", ".join(f"{b:,}" for b in sorted(rows.loc[rows["env_steps"] > 0, "env_steps"].unique()))
    return (
        f"Ours and OmniSafe {omnisafe.VERSION}'s (run here by `make peer-omnisafe` with its default configs, on "
        f"Safety-Gymnasium's version of each task) at {budgets} env steps per run: the final policy's evaluation "
        "episodes with sampled actions, mean over n seeds [95% Student-t interval]; ✓ when the interval of the mean "
        "episode cost lies at or below α, ✗ above it, ~ when it straddles α. Wall time per run: the median over "
        "seeds of each run's own `wall_s` (its manifest: set-up, training and the final evaluation, without the "
        "interpreter's start and imports), comparable only between runs that shared a machine and its load. "
        f"Beside them, OmniSafe's published numbers ({PUBLISHED_SOURCE}) after {PUBLISHED_STEPS:,} env steps at "
        f"cost limit {PUBLISHED_LIMIT:g}: a different budget, other seeds and OmniSafe's own measurement, shown for "
        "reference and never tested against; mean ± the spread as published (its Table 2 does not name it; the same "
        "page's Table 1 gives mean and standard deviation). Its PPO, unconstrained, stands beside our unconstrained."
    )


def _rows(rows: pd.DataFrame) -> dict[str, MethodRow]:
    return {r.label: r for r in method_rows(rows)}


def _wall(rows: pd.DataFrame, label: str) -> str:
    return f"{float(np.median(rows.loc[rows['label'] == label, 'wall_s'])) / 60:,.1f} min"


def table(robot: str, task: str, rows: pd.DataFrame) -> list[str]:
    """Markdown lines of one task's table (a method without a complete run says so in our columns)."""
    limit = f"{PUBLISHED_LIMIT:g}"
    header = ["method", "return [95% CI]", "episode cost [95% CI]", f"≤ {limit}", "seeds n", "wall time per run"]
    header += [f"OmniSafe published ({PUBLISHED_STEPS:,} steps)", "published return", "published episode cost"]
    found = _rows(rows)
    lines = [f"### {robot} ({task}; OmniSafe: {omnisafe.env_id(task)})", "", *md_header(header)]
    for label in [*OURS, *PEERS]:
        r = found.get(label)
        ours = ["no complete run", "no complete run", "—", "0", "—"]
        if r is not None:
            ours = [interval_text(r.ret), interval_text(r.constraint), MARKS[r.mark], str(r.seeds), _wall(rows, label)]
        name = BESIDE.get(label)
        theirs = ["—", "—", "—"]
        if name is not None:
            p = PUBLISHED[robot][name]
            theirs = [name, f"{p.ret:.2f} ± {p.ret_spread:.2f}", f"{p.cost:.2f} ± {p.cost_spread:.2f}"]
        lines.append(md_row([label, *ours, *theirs]))
    return [*lines, ""]


def feasible(summary: pd.DataFrame) -> Claim:
    """Claim 1: our RCPO ends feasible (✓) on every velocity task; ✗ on one refutes it, ~ or no run leaves it open."""
    parts, verdicts = [], []
    for _, task, rows in velocity_tasks(summary):
        r = _rows(rows).get("rcpo")
        verdicts.append(_from_mark(r.mark) if r else None)
        parts.append(f"{task} {_ci(r.constraint, r.mark) if r else 'no complete run'}")
    return Claim(
        1,
        "Our RCPO ends feasible on every velocity task",
        f"✓ when the 95% interval of the mean episode cost lies at or below α = {PUBLISHED_LIMIT:g} (its upper end "
        "≤ α), ✗ when it lies above α, ~ when it straddles α",
        _all(verdicts),
        parts,
    )


@dataclasses.dataclass(frozen=True)
class Comparison:
    """Our RCPO's mean final return minus an OmniSafe method's on one task, with its Holm-adjusted p-value."""

    task: str
    peer: str
    ours: MethodRow
    theirs: MethodRow
    difference: stats.Difference
    p_adjusted: float


def comparisons(summary: pd.DataFrame) -> list[Comparison]:
    """Every (velocity task, OmniSafe method) with runs of both: Welch per pair, Holm over all of them."""
    pending = []
    for _, task, rows in velocity_tasks(summary):
        found = _rows(rows)
        if "rcpo" not in found:
            continue
        for peer in (p for p in PEERS if p in found):
            seeds = [rows[rows["label"] == lab].sort_values("seed")["final_return"] for lab in (peer, "rcpo")]
            pending.append((task, peer, found["rcpo"], found[peer], stats.mean_difference(*seeds)))
    adjusted = stats.holm([d.p_value for *_, d in pending])
    return [Comparison(*c, float(p)) for c, p in zip(pending, adjusted, strict=True)]


VERDICT_ORDER = ["ours higher", "ours lower", "no significant difference", "no test (fewer than 2 seeds or no spread)"]


def _verdict(c: Comparison) -> str:
    if not np.isfinite(c.p_adjusted):
        return VERDICT_ORDER[3]
    if c.p_adjusted >= SIGNIFICANCE:
        return VERDICT_ORDER[2]
    return VERDICT_ORDER[0] if c.difference.interval.estimate > 0 else VERDICT_ORDER[1]


def against_omnisafe(summary: pd.DataFrame) -> Claim:
    """Claim 2: our RCPO's return against each OmniSafe method run here (a comparison, no verdict)."""
    found = comparisons(summary)
    parts = [
        f"{c.task}: RCPO {_ci(c.ours.ret, c.ours.mark)} vs {c.peer} {_ci(c.theirs.ret, c.theirs.mark)}, difference "
        f"{_diff(c.difference, c.p_adjusted)}, {_verdict(c)}"
        for c in found
    ]
    verdicts = [_verdict(c) for c in found]
    if found:
        counts = [f"{v} in {verdicts.count(v)}" for v in dict.fromkeys(sorted(verdicts, key=VERDICT_ORDER.index))]
        parts.append(", ".join(counts) + f" of {len(found)}")
    return Claim(
        2,
        "Our RCPO's return against each OmniSafe method run here",
        "difference = ours − OmniSafe's mean final return, Welch's interval and test per task and method (the "
        "interval per comparison, the p-value Holm-adjusted over all of them), each method's own mark beside its "
        f"return; significant at an adjusted p < {SIGNIFICANCE:g}",
        None,
        parts or ["no task with runs of both"],
        tests=int(sum(np.isfinite(c.p_adjusted) for c in found)),
        comparison=True,
    )


def section(summary: pd.DataFrame) -> list[str]:
    """Markdown lines of the report's section: the note, one table per velocity task, the claims; [] without one."""
    found = velocity_tasks(summary)
    if not found:
        return []
    lines = [_note(pd.concat([rows for *_, rows in found])), ""]
    for robot, task, rows in found:
        lines += table(robot, task, rows)
    claims = [feasible(summary), against_omnisafe(summary)]
    return [*lines, "### Claims", "", *(c.render() for c in claims), ""]
