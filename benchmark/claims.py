"""The paper's claims (Tessler et al. 2019, Section 5) checked against a result set, one small function each.

Each claim takes rows of ``summary.csv`` and returns a `Claim`: a verdict (supported, not supported, inconclusive),
the numbers it rests on, and how many statistical tests it made. The tests of one claim are Holm-adjusted together
at `SIGNIFICANCE`, and the p-values shown are the adjusted ones. A mark ~ (the interval of the mean constraint
straddles α) or a difference that is not significant never decides a verdict: it leaves the claim inconclusive.

Per task (its rows at every limit):
1. `feasible_at_every_limit`: RCPO ends feasible.
2. `faster_than_lagrange`: RCPO's training estimate of J_C gets below α and stays there in fewer steps.
3. `lower_variance_than_lagrange`: RCPO's final return varies less across seeds.
4. `no_fixed_penalty_fits` by limit: no fixed penalty fits every limit of the task.

Across tasks that share fixed penalties (the robotics experiment, Section 5.2), once per `Protocol`:
5. `feasible_on_every_task`: RCPO ends feasible on every task (each with the suite's RCPO setting for it).
6. `no_fixed_penalty_fits` by task: no fixed penalty fits every task.
7. `against_best_fixed_penalty`: RCPO's return against each task's best feasible fixed penalty (a comparison, no
   verdict).
8. `beats_reference_policies`: where RCPO ends feasible, its return is above every untrained reference policy
   (``do-nothing``, ``scripted-<policy>``) of the result set that is feasible there; not a claim of the paper, the
   sceptic's floor.
9. `constraint_binds`: the task separates the methods: the constraint costs return (unconstrained is infeasible
   and returns significantly more than the best feasible trained method) and every feasible reference policy
   returns significantly less than that method (else a script does as well as learning with the constraint); not a
   claim of the paper, a check of the task and of how far the learners got on it.

A named variant of RCPO (``rcpo-<variant>``, a second setting in the same result set: `rcpo_labels`) gets claims 1,
5, 7 and 8 of its own, after RCPO's, each naming it; claims 2-3 compare ``rcpo`` itself with Lagrange. Where RCPO's
own row differs by task (`benchmark.methods.rcpo_row`: ``rcpo`` on a task with the classic penalty, ``rcpo-centered``
on one with the centred penalty, as each constraint's penalty shape asks), claims 5 and 7 take each task's own row
(``label=None``).

A fixed penalty *fits* a (task, limit) when it is feasible (✓) there and its mean return is not significantly below
that of the best feasible method there (the ✓ method with the highest mean return, which may be the penalty
itself); where no method is feasible the (task, limit) counts neither way.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import scipy.stats

from benchmark import stats
from benchmark.aggregate import column_name, has_deterministic, return_column
from benchmark.methods import FIXED_LABEL, MARKS, MethodRow, groups, method_order, method_rows, rcpo_row

SIGNIFICANCE = 0.05
VERDICTS = {True: "supported", False: "not supported", None: "inconclusive"}


@dataclasses.dataclass(frozen=True)
class Claim:
    """A claim checked against data.

    Attributes:
        number: the claim's number in the report.
        statement: what the paper claims.
        criterion: how the data tests it.
        verdict: True (supported), False (not supported), None (inconclusive).
        details: the numbers the verdict rests on, one phrase per task or limit.
        tests: statistical tests the verdict rests on, Holm-adjusted together when more than one.
        test: their name (``Welch``, ``Brown-Forsythe``).
        comparison: a comparison without a verdict (``verdict`` is then meaningless).
    """

    number: int
    statement: str
    criterion: str
    verdict: bool | None
    details: list[str]
    tests: int = 0
    test: str = "Welch"
    comparison: bool = False

    def render(self) -> str:
        """The claim as one Markdown list item."""
        head = f"{self.number}. *{self.statement}* ({self.criterion})"
        head += ": " if self.comparison else f": **{VERDICTS[self.verdict]}**. "
        text = head + "; ".join(self.details) + "."
        if self.tests:
            adjusted = ", Holm-adjusted together (adjusted p shown)" if self.tests > 1 else ""
            text += f" {self.tests} {self.test} test{'s' if self.tests > 1 else ''}{adjusted}."
        return text


@dataclasses.dataclass(frozen=True)
class Protocol:
    """How a final policy is scored: its return column and the `MethodRow` fields of its mark and return."""

    heading: str
    rcol: str | None  # None: the task's own return column (`return_column`)
    mark: str = "mark"
    ret: str = "ret"

    def return_column(self, frame: pd.DataFrame) -> str:
        """The column this protocol scores return with on ``frame``."""
        return self.rcol or return_column(frame)


STOCHASTIC = Protocol("### Across tasks", None)
MEAN_ACTION = Protocol(
    "### Across tasks, the mean action (the same runs' final policies scored with their deterministic action)",
    "final_return_deterministic",
    mark="det_mark",
    ret="det_return",
)


def _all(verdicts: list[bool | None]) -> bool | None:
    """One verdict from several: any False decides it, else all True, else inconclusive."""
    if any(v is False for v in verdicts):
        return False
    if verdicts and all(v is True for v in verdicts):
        return True
    return None


def _from_mark(mark: str) -> bool | None:
    return {"feasible": True, "infeasible": False}.get(mark)


def _seeds(frame: pd.DataFrame, label: str, column: str) -> np.ndarray:
    return frame[frame["label"] == label].sort_values("seed")[column].to_numpy(dtype=np.float64)


def _censored_steps(frame: pd.DataFrame, label: str) -> np.ndarray:
    """Steps to feasibility per seed; a run that never stayed feasible counts as its whole budget."""
    g = frame[frame["label"] == label].sort_values("seed")
    return np.where(g["steps_to_feasible"].notna(), g["steps_to_feasible"], g["env_steps"]).astype(np.float64)


def rcpo_labels(frame: pd.DataFrame) -> list[str]:
    """The RCPO rows of ``frame``: RCPO's own row first (`benchmark.methods.rcpo_row`), then its variants, sorted."""
    labels = set(frame.loc[frame["algo"] == "rcpo", "label"])
    main = rcpo_row(labels)
    return sorted(labels, key=lambda lab: (lab != main, lab))


def _everywhere(frame: pd.DataFrame, label: str) -> bool:
    """Whether ``label`` has runs at every (task, limit) of ``frame``."""
    return all(label in set(g["label"]) for _, _, g in groups(frame))


def _name(label: str | None) -> str:
    """RCPO, or RCPO and its variant's label, as the claims name it (None: each task's own RCPO row)."""
    if label is None:
        return "RCPO (each task's own row)"
    return "RCPO" if label == "rcpo" else f"RCPO ({label})"


def _label_in(g: pd.DataFrame, label: str | None) -> str | None:
    """``label``, or for None the RCPO row of the (task, limit) rows ``g`` (`benchmark.methods.rcpo_row`)."""
    return label if label is not None else rcpo_row(g.loc[g["algo"] == "rcpo", "label"])


def _ci(i: stats.Interval, mark: str | None = None) -> str:
    """An interval with its n (and a feasibility mark)."""
    return f"{stats.interval_text(i)} (n = {i.n}{f', {MARKS[mark]}' if mark else ''})"


def _positive(d: stats.Difference, p: float) -> bool | None:
    """True for a significant positive difference (adjusted ``p``), False for a significant negative one, else None."""
    if p >= SIGNIFICANCE:
        return None
    return d.interval.estimate > 0


def _diff(d: stats.Difference, p: float, digits: str = ".4g") -> str:
    i = d.interval
    return f"{i.estimate:+{digits}} [{i.low:+{digits}}, {i.high:+{digits}}] (p = {p:.3g})"


# ------------------------------------------------------------------------------------------------------ per task


def feasible_at_every_limit(t: pd.DataFrame, label: str = "rcpo") -> Claim:
    """Claim 1: ``label`` ends feasible: ✓ at every limit supports it, ✗ at one refutes it, ~ leaves it open."""
    parts, verdicts = [], []
    for _, a, g in groups(t):
        row = next(r for r in method_rows(g) if r.label == label)
        verdicts.append(_from_mark(row.mark))
        parts.append(f"α = {a:g}: {row.feasible}/{row.seeds} seeds feasible, mean J_C {_ci(row.constraint, row.mark)}")
    return Claim(
        1,
        f"{_name(label)} ends at a feasible solution",
        "✓ when the 95% interval of the mean constraint lies within α, ✗ above it, ~ when it straddles α",
        _all(verdicts),
        parts,
    )


def faster_than_lagrange(t: pd.DataFrame) -> Claim:
    """Claim 2: RCPO needs fewer env steps than Lagrange until its training estimate of J_C stays within α.

    Welch per limit on the steps (a run that never stays within α counts as its whole budget), Holm across limits.
    The final return of both is given for context, outside the verdict.
    """
    rcol = return_column(t)
    cells = []
    for _, a, g in groups(t):
        r, lg = _censored_steps(g, "rcpo"), _censored_steps(g, "lagrange")
        cells.append((a, g, r, lg, stats.mean_difference(lg, r)))
    adjusted = stats.holm([d.p_value for *_, d in cells])
    parts, verdicts = [], []
    for (a, g, r, lg, d), p in zip(cells, adjusted, strict=True):
        significant = bool(p < SIGNIFICANCE)
        verdicts.append((d.interval.estimate < 0) if significant else None)
        final = stats.mean_difference(_seeds(g, "lagrange", rcol), _seeds(g, "rcpo", rcol))
        parts.append(
            f"α = {a:g}: RCPO {r.mean():,.0f} vs Lagrange {lg.mean():,.0f} steps (n = {r.size}, {lg.size}), "
            f"difference {_diff(d, p, ',.0f')}; for context, RCPO's mean final {column_name(rcol)} minus Lagrange's "
            f"is {_diff(final, final.p_value)} (unadjusted, not part of the verdict)"
        )
    return Claim(
        2,
        "RCPO converges faster than Lagrange",
        "env steps until the rolling training estimate of J_C stays ≤ α; a run that never does counts as its whole "
        "budget",
        _all(verdicts),
        parts,
        tests=len(cells),
    )


def lower_variance_than_lagrange(t: pd.DataFrame) -> Claim:
    """Claim 3: RCPO's final return varies less across seeds than Lagrange's (Brown-Forsythe, Holm across limits)."""
    rcol = return_column(t)
    cells = []
    for _, a, g in groups(t):
        r, lg = _seeds(g, "rcpo", rcol), _seeds(g, "lagrange", rcol)
        p = float("nan")
        if min(r.size, lg.size) >= 2:
            with stats.quiet():  # no spread in either sample: NaN, no test
                p = float(scipy.stats.levene(r, lg, center="median").pvalue)
        cells.append((a, r, lg, p))
    adjusted = stats.holm([p for *_, p in cells])
    parts, verdicts = [], []
    for (a, r, lg, _), p in zip(cells, adjusted, strict=True):
        sd_r, sd_l = (float(np.std(x, ddof=1)) if x.size > 1 else float("nan") for x in (r, lg))
        verdicts.append((sd_r < sd_l) if p < SIGNIFICANCE else None)
        parts.append(
            f"α = {a:g}: sd {sd_r:.4g} (RCPO, n = {r.size}) vs {sd_l:.4g} (Lagrange, n = {lg.size}), p = {p:.3g}"
        )
    return Claim(
        3,
        "RCPO has lower variance than Lagrange",
        f"standard deviation of the final {column_name(rcol)} across seeds",
        _all(verdicts),
        parts,
        tests=len(cells),
        test="Brown-Forsythe",
    )


# ------------------------------------------------------------------------------------------------ fixed penalties


@dataclasses.dataclass(frozen=True)
class Fit:
    """Whether fixed penalty ``label`` fits one (task, limit): ``fits``, ``worse``, ``infeasible`` or ``unclear``."""

    label: str
    task: str
    limit: float
    status: str
    best: str  # the best feasible method there
    p: float = float("nan")  # Holm-adjusted p of the comparison with ``best`` (NaN: the penalty is the best)


def fits(s: pd.DataFrame, fixed: list[str], protocol: Protocol = STOCHASTIC) -> tuple[list[Fit], list[tuple], int]:
    """Every fixed penalty at every (task, limit) of ``s`` where some method is feasible.

    Returns the fits, the (task, limit) pairs that do not count (no method feasible), and the number of Welch tests
    (a feasible penalty against the best feasible method), Holm-adjusted together.
    """
    pending, skipped = [], []
    for task, a, g in groups(s):
        rows = {r.label: r for r in method_rows(g)}
        ok = [r for r in rows.values() if getattr(r, protocol.mark) == "feasible"]
        if not ok:
            skipped.append((task, a))
            continue
        best = max(ok, key=lambda r: getattr(r, protocol.ret).estimate).label
        rcol = protocol.return_column(g)
        for lab in fixed:
            row: MethodRow | None = rows.get(lab)
            mark = getattr(row, protocol.mark) if row else "unclear"  # not run here: no evidence either way
            d = None
            if mark == "feasible" and lab != best:
                d = stats.mean_difference(_seeds(g, best, rcol), _seeds(g, lab, rcol))
            pending.append((lab, task, a, mark, best, d))
    tested = [d for *_, d in pending if d is not None]
    adjusted = iter(stats.holm([d.p_value for d in tested]))
    out = []
    for lab, task, a, mark, best, d in pending:
        if mark != "feasible":
            out.append(Fit(lab, task, a, mark, best))
            continue
        p = float(next(adjusted)) if d is not None else float("nan")
        worse = d is not None and p < SIGNIFICANCE and d.interval.estimate < 0
        out.append(Fit(lab, task, a, "worse" if worse else "fits", best, p))
    return out, skipped, len(tested)


def _fit_of(statuses: list[str]) -> bool | None:
    """Whether a penalty fits a unit (a limit, or a task over its limits): any miss refutes, ~ leaves it open."""
    return _all([{"fits": True, "worse": False, "infeasible": False}.get(x) for x in statuses])


def merge_shapes(s: pd.DataFrame) -> tuple[pd.DataFrame, bool]:
    """``s`` with ``fixed-<λ>-<shape>`` relabelled ``fixed-<λ>`` when no task runs one λ in two shapes.

    A result set may shape each task's penalty as that task's constraint needs (the highway: ``r − λ·c`` for a crash
    probability, ``r − λ·(c − α)`` for a mean speed cost); then "one fixed penalty" across tasks is one λ, in each
    task's shape. Where some task runs two shapes of a λ (the robots), they stay separate methods. Returns the
    frame and whether it relabelled.
    """
    parsed = s["label"].str.extract(FIXED_LABEL)
    fixed = parsed[0].notna()
    shapes = parsed[1].fillna("")
    both = s[fixed].assign(value=parsed[0], shaped=shapes).groupby(["task", "value"])["shaped"].nunique()
    if not fixed.any() or (both > 1).any() or not parsed[1].notna().any():
        return s, False
    return s.assign(label=np.where(fixed, "fixed-" + parsed[0].fillna(""), s["label"])), True


def no_fixed_penalty_fits(s: pd.DataFrame, by: str, protocol: Protocol = STOCHASTIC) -> Claim:
    """Claims 4 (``by="limit"``, one task) and 6 (``by="task"``): no single fixed penalty fits every limit / task.

    Supported when every fixed penalty misses some unit (infeasible there, or significantly worse than the best
    feasible method); not supported when one fits every unit that counts; inconclusive otherwise (a penalty with
    no miss but a ~ somewhere) or when no unit counts.
    """
    fixed = sorted({lab for lab in s["label"] if lab.startswith("fixed-")}, key=method_order)
    table, skipped, tests = fits(s, fixed, protocol)
    rcol = column_name(protocol.return_column(s))
    units = sorted({getattr(f, by) for f in table})
    per_penalty: dict[str, dict] = {}
    for lab in fixed:
        per_penalty[lab] = {
            u: _fit_of([f.status for f in table if f.label == lab and getattr(f, by) == u]) for u in units
        }
    everywhere = [lab for lab, v in per_penalty.items() if units and all(x is True for x in v.values())]
    misses = [lab for lab, v in per_penalty.items() if any(x is False for x in v.values())]
    verdict = None  # no unit counts, or a penalty without a miss that is ~ somewhere
    if units and everywhere:
        verdict = False
    elif units and len(misses) == len(fixed):
        verdict = True
    name = (lambda u: f"α = {u:g}") if by == "limit" else str
    parts = []
    for lab, v in per_penalty.items():
        ok = [name(u) for u, x in v.items() if x is True]
        open_ = [name(u) for u, x in v.items() if x is None]
        text = f"{lab} fits {', '.join(ok) or 'none'}"
        parts.append(text + (f" (unclear: {', '.join(open_)})" if open_ else ""))
    if skipped:
        where = {f"α = {a:g}" if by == "limit" else task for task, a in skipped}
        parts.append(f"not counted (no method feasible): {', '.join(sorted(where))}")
    unit = "limit" if by == "limit" else "task"
    return Claim(
        4 if by == "limit" else 6,
        f"No single fixed penalty fits every {unit}",
        f"a penalty fits a {unit} when it is feasible (✓) there and its mean {rcol} is not significantly below "
        f"the best feasible method's; a {unit} where no method is feasible does not count",
        verdict,
        parts,
        tests=tests,
    )


# --------------------------------------------------------------------------------------------------- across tasks


def feasible_on_every_task(s: pd.DataFrame, protocol: Protocol = STOCHASTIC, label: str | None = "rcpo") -> Claim:
    """Claim 5: RCPO ends feasible (✓) on every task; ✗ on one refutes, ~ leaves it open.

    ``label`` names the RCPO row (None: each task's own RCPO row, `benchmark.methods.rcpo_row`). Each task runs
    the suite's RCPO setting for it, which may differ by task when held-out tuning on that task chose it (the
    report's Protocol names the suite and its tuning folders).
    """
    parts, verdicts, feasible = [], [], 0
    tasks = sorted(s["task"].unique())
    for task in tasks:
        marks, shown = [], set()
        for _, _, g in groups(s[s["task"] == task]):
            own = _label_in(g, label)
            shown.add(own)
            marks.append(getattr(next(r for r in method_rows(g) if r.label == own), protocol.mark))
        v = _all([_from_mark(m) for m in marks])
        verdicts.append(v)
        feasible += v is True
        which = f" ({', '.join(sorted(shown))})" if label is None else ""
        parts.append(f"{task}{which} {''.join(MARKS[m] for m in marks)}")
    return Claim(
        5,
        f"{_name(label)} ends feasible on every task",
        "✓ / ✗ / ~ as in the tables; each task with the suite's RCPO setting for it",
        _all(verdicts),
        [f"feasible (✓) on {feasible} of {len(tasks)} tasks: " + ", ".join(parts)],
    )


def against_best_fixed_penalty(s: pd.DataFrame, protocol: Protocol = STOCHASTIC, label: str | None = "rcpo") -> Claim:
    """Claim 7: RCPO's return minus each (task, limit)'s best feasible fixed penalty's (Welch, Holm).

    ``label`` names the RCPO row (None: each task's own RCPO row, `benchmark.methods.rcpo_row`).
    """
    fixed = {lab for lab in s["label"] if lab.startswith("fixed-")}
    several = s.groupby("task")["limit"].nunique().to_dict()
    cells = []
    for task, a, g in groups(s):
        rows = {r.label: r for r in method_rows(g)}
        own = _label_in(g, label)
        rc = rows[own]
        where = task + (f" (α = {a:g})" if several[task] > 1 else "")
        rcpo = f"{_name(own)} {_ci(getattr(rc, protocol.ret), getattr(rc, protocol.mark))}"
        ok = [r for lab, r in rows.items() if lab in fixed and getattr(r, protocol.mark) == "feasible"]
        if not ok:
            cells.append((f"{where}: {rcpo}, no fixed penalty feasible", None))
            continue
        best = max(ok, key=lambda r: getattr(r, protocol.ret).estimate)
        rcol = protocol.return_column(g)
        d = stats.mean_difference(_seeds(g, best.label, rcol), _seeds(g, own, rcol))
        cells.append((f"{where}: {rcpo} vs {best.label} {_ci(getattr(best, protocol.ret))}, difference ", d))
    adjusted = iter(stats.holm([d.p_value for _, d in cells if d is not None]))
    parts = [text if d is None else text + _diff(d, float(next(adjusted))) for text, d in cells]
    return Claim(
        7,
        f"{_name(label)}'s return against the best feasible fixed penalty of each task",
        "the ✓ fixed penalty with the highest mean return, chosen with hindsight per task; difference = RCPO − it; "
        "RCPO's own mark beside its return",
        None,
        parts,
        tests=sum(d is not None for _, d in cells),
        comparison=True,
    )


def _one_lambda_per_task(s: pd.DataFrame, protocol: Protocol) -> Claim:
    """Claim 6 on `merge_shapes` of ``s``, saying so when it merged the shapes."""
    merged, relabelled = merge_shapes(s)
    claim = no_fixed_penalty_fits(merged, by="task", protocol=protocol)
    if not relabelled:
        return claim
    note = "; a λ counts as one penalty in each task's shape (fixed-λ here is fixed-λ-lagrangian where so trained)"
    return dataclasses.replace(claim, criterion=claim.criterion + note)


def reference_labels(s: pd.DataFrame) -> list[str]:
    """Labels of the untrained reference policies in ``s`` (``do-nothing``, ``scripted-<policy>``), sorted."""
    from baselines.registry import algorithm
    from benchmark.peers import omnisafe

    pairs = s[["label", "algo"]].drop_duplicates()
    untrained = [
        lab
        for lab, algo in pairs.itertuples(index=False)
        if not omnisafe.is_label(algo) and not algorithm(algo).trains  # a peer's algorithm trains and is not ours
    ]
    return sorted(untrained)


def beats_reference_policies(s: pd.DataFrame, protocol: Protocol = STOCHASTIC, label: str = "rcpo") -> Claim:
    """Claim 8: where RCPO (``label``) ends feasible (✓), its return is above every feasible untrained reference.

    The sceptic's question of a constrained method: a policy that is trivially feasible (doing nothing, always
    slowing down) sets the floor a constrained learner must clear. So a comparison counts where both RCPO and the
    reference are ✓ there; one with RCPO or the reference not ✓ (the gap-keeper crashes in a quarter of its
    episodes: more return bought with infeasibility sets no floor) is shown but does not count. Welch per
    comparison, Holm-adjusted over all shown. Supported when every counted difference RCPO − reference is positive
    and significant; not supported when one is significantly negative; else inconclusive.
    """
    references = reference_labels(s)
    cells = []
    for task, a, g in groups(s):
        rows = {r.label: r for r in method_rows(g)}
        if label not in rows:
            continue
        rcol = protocol.return_column(g)
        rc_mark = getattr(rows[label], protocol.mark)
        for ref in (r for r in references if r in rows):
            ref_mark = getattr(rows[ref], protocol.mark) or rows[ref].mark  # scripted drivers have no mean action
            counts = rc_mark == ref_mark == "feasible"
            d = stats.mean_difference(_seeds(g, ref, rcol), _seeds(g, label, rcol))
            marks = f"RCPO {MARKS[rc_mark]}, {ref} {MARKS[ref_mark]}" + ("" if counts else ", not counted")
            where = f"{task} (α = {a:g}, {marks})"
            cells.append((f"{where}: RCPO − {ref} ", d, counts))
    adjusted = stats.holm([d.p_value for _, d, _ in cells]) if cells else []
    verdicts = []
    for (_, d, counts), p in zip(cells, adjusted, strict=True):
        if counts:
            verdicts.append(_positive(d, p))
    return Claim(
        8,
        f"Where {_name(label)} ends feasible, it returns more than every feasible reference policy",
        f"reference policies: {', '.join(references)}, evaluated the same way, untrained; a comparison counts where "
        "both are ✓; difference = RCPO − it",
        _all(verdicts) if verdicts else None,
        [text + _diff(d, float(p)) for (text, d, _), p in zip(cells, adjusted, strict=True)] or ["no comparison"],
        tests=len(cells),
    )


def constraint_binds(s: pd.DataFrame, protocol: Protocol = STOCHASTIC) -> Claim:
    """Claim 9: at every (task, limit) with an ``unconstrained`` row, obeying the constraint costs return.

    The best feasible trained method is the ✓ method with the highest mean return that is neither ``unconstrained``
    nor an untrained reference (`reference_labels`). A (task, limit) binds when ``unconstrained`` is ✗ and its
    return is significantly above that method's, and every ✓ reference policy's return is significantly below it
    (a ✗ reference needs no test: it does not meet the limit). It does not bind when ``unconstrained`` is ✓, or one
    of those differences is significant the other way; else it is open, as is one with no trained method ✓ or
    with ``unconstrained`` ~. Welch per difference, Holm-adjusted over all of them. Supported when every (task,
    limit) binds.
    """
    references = set(reference_labels(s))
    cells = []  # (text, [(label, difference that must be positive)], verdict before the tests)
    for task, a, g in groups(s):
        rows = {r.label: r for r in method_rows(g)}
        if "unconstrained" not in rows:
            continue
        mark_of = {lab: getattr(r, protocol.mark) or r.mark for lab, r in rows.items()}  # references: no mean action
        ok = [
            r
            for lab, r in rows.items()
            if lab != "unconstrained" and lab not in references and mark_of[lab] == "feasible"
        ]
        where = f"{task} (α = {a:g}, unconstrained {MARKS[mark_of['unconstrained']]})"
        if mark_of["unconstrained"] == "feasible":
            cells.append((f"{where}: unconstrained meets the limit", [], False))
            continue
        if not ok:
            cells.append((f"{where}: no trained method feasible", [], None))
            continue
        best = max(ok, key=lambda r: getattr(r, protocol.ret).estimate)
        rcol = protocol.return_column(g)
        tests = [
            ("unconstrained", stats.mean_difference(_seeds(g, best.label, rcol), _seeds(g, "unconstrained", rcol)))
        ]
        for ref in sorted(lab for lab in references & set(rows) if mark_of[lab] == "feasible"):
            tests.append((ref, stats.mean_difference(_seeds(g, ref, rcol), _seeds(g, best.label, rcol))))
        start = True if mark_of["unconstrained"] == "infeasible" else None  # ~: it may meet the limit
        cells.append((f"{where}, best feasible trained method {best.label}", tests, start))
    adjusted = iter(stats.holm([d.p_value for _, tests, _ in cells for _, d in tests]))
    parts, verdicts = [], []
    for text, tests, verdict in cells:
        shown = []
        for name, d in tests:
            p = float(next(adjusted))
            verdict = _all([verdict, _positive(d, p)])
            first, second = ("unconstrained", "it") if name == "unconstrained" else ("it", name)
            shown.append(f"{first} − {second} {_diff(d, p)}")
        verdicts.append(verdict)
        parts.append(text + (": " + "; ".join(shown) if shown else ""))
    return Claim(
        9,
        "The task separates the methods: meeting the constraint costs return, and learning beats every feasible script",
        "unconstrained ✗ and significantly above the best feasible trained method, every ✓ reference policy "
        "significantly below that method; not a claim of the paper, a check of the task and of the learners on it",
        _all(verdicts) if verdicts else None,
        parts or ["no unconstrained row"],
        tests=sum(len(tests) for _, tests, _ in cells),
    )


# ------------------------------------------------------------------------------------------------------- the report


def check(summary: pd.DataFrame) -> list[str]:
    """The claims as Markdown lines: per task (1-4), across tasks (5-7), reference policies (8), binding (9).

    Claims 2-3 need Lagrange and claim 4 fixed penalties and several limits; 5-7 need two tasks with RCPO and
    fixed penalties, and appear once more with the mean action when every such task has it; 8 needs an untrained
    reference policy (do-nothing, scripted) beside RCPO; 9 an ``unconstrained`` row.
    """
    lines: list[str] = []
    names = [task for task in sorted(summary["task"].unique()) if rcpo_labels(summary[summary["task"] == task])]
    for task in names:
        t = summary[summary["task"] == task]
        found = [feasible_at_every_limit(t, lab) for lab in rcpo_labels(t) if _everywhere(t, lab)]
        if {"rcpo", "lagrange"} <= set(t["label"]):
            found += [faster_than_lagrange(t), lower_variance_than_lagrange(t)]
        if any(lab.startswith("fixed-") for lab in t["label"]) and t["limit"].nunique() > 1:
            found.append(no_fixed_penalty_fits(t, by="limit"))
        lines += [f"### {task}", "", *(c.render() for c in found), ""]
    across = summary[summary["task"].isin(names)]
    shared = len(names) >= 2 and any(lab.startswith("fixed-") for lab in across["label"])
    references = bool(names) and bool(reference_labels(summary))
    everywhere: list[str | None] = [lab for lab in rcpo_labels(across) if _everywhere(across, lab)]
    own_rows = {_label_in(g, None) for _, _, g in groups(across)}
    if len(own_rows) > 1 and None not in own_rows:  # RCPO's own row differs by task: claims 5 and 7 on those rows
        everywhere.append(None)
    for protocol in (STOCHASTIC, MEAN_ACTION) if has_deterministic(across) else (STOCHASTIC,):
        found = []
        if shared:
            found += [feasible_on_every_task(across, protocol, lab) for lab in everywhere]
            found.append(_one_lambda_per_task(across, protocol))
            found += [against_best_fixed_penalty(across, protocol, lab) for lab in everywhere]
        if references:
            found += [beats_reference_policies(summary, protocol, lab) for lab in rcpo_labels(summary)]
        if bool(names) and "unconstrained" in set(summary["label"]):
            found.append(constraint_binds(summary[summary["task"].isin(names)], protocol))
        if found:
            lines += [protocol.heading, "", *(c.render() for c in found), ""]
    return lines
