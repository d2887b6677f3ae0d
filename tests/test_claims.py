"""Each claim on synthetic tables whose answer is known: supported, not supported, inconclusive."""

import numpy as np
import pandas as pd

from benchmark import claims
from benchmark.aggregate import SUMMARY_COLUMNS
from benchmark.stats import mean_difference
from tests.test_report import robots_summary, summary_rows, toy_summary

STEADY = [1.0, 1.01, 0.99, 1.0, 1.02]


def table(*groups) -> pd.DataFrame:
    return pd.DataFrame([row for g in groups for row in g], columns=SUMMARY_COLUMNS)


def per_limit(label, returns_at, constraints_at, **kw) -> list[dict]:
    """Rows of ``label`` at limits 0.1 and 0.5: ``returns_at(limit)``, ``constraints_at(limit)``."""
    return [row for a in (0.1, 0.5) for row in summary_rows(label, a, returns_at(a), constraints_at(a), **kw)]


def with_task(frame: pd.DataFrame, task: str) -> pd.DataFrame:
    return frame.assign(task=task, config_hash=task + frame["config_hash"])


# ------------------------------------------------------------------------------------------------------ claim 1


def test_feasible_at_every_limit():
    assert claims.feasible_at_every_limit(toy_summary()).verdict is True
    above = table(per_limit("rcpo", lambda a: STEADY, lambda a: [0.12] * 4 + [0.13] if a == 0.1 else [0.1] * 5))
    assert claims.feasible_at_every_limit(above).verdict is False
    straddles = table(per_limit("rcpo", lambda a: [1.0] * 3, lambda a: [0.05, 0.15, 0.1] if a == 0.1 else [0.1] * 3))
    claim = claims.feasible_at_every_limit(straddles)
    assert claim.verdict is None and "n = 3, ~" in claim.details[0]


# ------------------------------------------------------------------------------------------------------ claim 2


FAST = [100, 110, 90, 100, 105]


def _race(lagrange_steps) -> pd.DataFrame:
    rcpo = per_limit("rcpo", lambda a: STEADY, lambda a: [0.5 * a] * 5, steps_to_feasible=FAST)
    lagrange = per_limit("lagrange", lambda a: STEADY, lambda a: [0.5 * a] * 5, steps_to_feasible=lagrange_steps)
    return table(rcpo, lagrange)


def test_faster_than_lagrange():
    claim = claims.faster_than_lagrange(toy_summary())  # a Lagrange run that never stays within α counts as 1000
    assert claim.verdict is True and claim.tests == 2
    assert claims.faster_than_lagrange(_race([20, 25, 15, 20, 22])).verdict is False
    assert claims.faster_than_lagrange(_race([105, 95, 100, 110, 98])).verdict is None


def test_faster_than_lagrange_holm_adjusts_across_limits():
    # p ≈ 0.032 at each limit: significant alone, not once Holm doubles the smaller one.
    slower = [116, 116, 104, 108, 116]
    assert mean_difference(slower, FAST).p_value < 0.05
    assert claims.faster_than_lagrange(_race(slower)).verdict is None


# ------------------------------------------------------------------------------------------------------ claim 3


def _spread(rcpo_returns, lagrange_returns) -> pd.DataFrame:
    return table(
        per_limit("rcpo", lambda a: rcpo_returns, lambda a: [0.5 * a] * 5),
        per_limit("lagrange", lambda a: lagrange_returns, lambda a: [0.5 * a] * 5),
    )


def test_lower_variance_than_lagrange():
    wide = [0.5, 1.5, 0.2, 1.8, 1.0]
    claim = claims.lower_variance_than_lagrange(_spread(STEADY, wide))
    assert claim.verdict is True and claim.tests == 2 and claim.test == "Brown-Forsythe"
    assert claims.lower_variance_than_lagrange(_spread(wide, STEADY)).verdict is False
    assert claims.lower_variance_than_lagrange(_spread(STEADY, [1.0, 1.02, 0.98, 1.01, 0.99])).verdict is None
    flat = claims.lower_variance_than_lagrange(_spread([1.0] * 5, [1.0] * 5))  # no spread at all: no test
    assert flat.verdict is None


# ------------------------------------------------------------------------------------------------------ claim 4


def test_no_fixed_penalty_fits_every_limit():
    # toy: fixed-1 is infeasible at α = 0.1; fixed-10 is feasible everywhere but far below the best at α = 0.5.
    claim = claims.no_fixed_penalty_fits(toy_summary(), by="limit")
    assert claim.verdict is True and claim.number == 4
    fits, skipped, tests = claims.fits(toy_summary(), ["fixed-1", "fixed-10"])
    status = {(f.label, f.limit): f.status for f in fits}
    assert status == {
        ("fixed-1", 0.1): "infeasible",
        ("fixed-10", 0.1): "fits",
        ("fixed-1", 0.5): "fits",
        ("fixed-10", 0.5): "worse",
    }
    assert claim.tests == tests == 3 and not skipped  # each feasible penalty that is not itself the best


def test_a_penalty_that_fits_every_limit_refutes_claim_4():
    s = toy_summary()
    s.loc[s["label"] == "fixed-10", "final_return"] = np.tile(STEADY, 2)
    assert claims.no_fixed_penalty_fits(s, by="limit").verdict is False


def test_a_straddling_penalty_leaves_claim_4_open():
    s = toy_summary()
    s.loc[(s["label"] == "fixed-10") & (s["limit"] == 0.5), ["final_return", "final_constraint"]] = np.column_stack(
        [STEADY, [0.3, 0.7, 0.5, 0.4, 0.6]]
    )
    claim = claims.no_fixed_penalty_fits(s, by="limit")
    assert claim.verdict is None and any("unclear: α = 0.5" in d for d in claim.details)


def test_the_yardstick_is_the_best_feasible_method_not_an_infeasible_rcpo():
    # RCPO returns far more but violates α: it cannot make a feasible penalty "significantly worse".
    rcpo = per_limit("rcpo", lambda a: [5.0, 5.1, 4.9], lambda a: [0.9, 0.92, 0.91])
    fixed = per_limit("fixed-3", lambda a: [1.0, 1.1, 0.9], lambda a: [0.01, 0.02, 0.015])
    fits, _, tests = claims.fits(table(rcpo, fixed), ["fixed-3"])
    assert {f.status for f in fits} == {"fits"} and {f.best for f in fits} == {"fixed-3"} and tests == 0


def test_a_limit_where_nothing_is_feasible_counts_neither_way():
    s = toy_summary()
    nothing = table(
        summary_rows("rcpo", 0.01, STEADY, [0.5] * 5),
        summary_rows("fixed-1", 0.01, STEADY, [0.3] * 5),
        summary_rows("fixed-10", 0.01, STEADY, [0.05] * 5),
    )
    claim = claims.no_fixed_penalty_fits(pd.concat([s, nothing], ignore_index=True), by="limit")
    assert claim.verdict is claims.no_fixed_penalty_fits(s, by="limit").verdict
    assert claims.fits(pd.concat([s, nothing]), ["fixed-1", "fixed-10"])[1] == [("Toy-Synthetic-v0", 0.01)]
    assert any(d.startswith("not counted") and "α = 0.01" in d for d in claim.details)


# ------------------------------------------------------------------------------------------------- claims 5 to 7


def test_feasible_on_every_task():
    s = robots_summary()  # RCPO's constraint 0.35-0.38 at α = 0.4: the 3-seed t-interval reaches 0.401
    assert claims.feasible_on_every_task(s).verdict is None
    assert claims.feasible_on_every_task(s, claims.MEAN_ACTION).verdict is True  # 0.1 lower
    high = s.copy()
    high.loc[(high["label"] == "rcpo") & (high["task"] == "Toy-B-v0"), "final_constraint"] = [0.6, 0.62, 0.61]
    assert claims.feasible_on_every_task(high).verdict is False


def test_no_fixed_penalty_fits_every_task():
    s = robots_summary()  # fixed-1 fits task A only, fixed-10 task B only
    claim = claims.no_fixed_penalty_fits(s, by="task")
    assert claim.verdict is True and claim.number == 6
    # A third task where nothing is feasible does not count, even though no penalty fits it.
    c = with_task(
        table(*(summary_rows(lab, 0.4, [1.0, 1.1, 0.9], [0.9, 0.91, 0.92]) for lab in ("rcpo", "fixed-1", "fixed-10"))),
        "Toy-C-v0",
    )
    c[["final_return_deterministic", "final_constraint_deterministic"]] = c[["final_return", "final_constraint"]]
    assert claims.no_fixed_penalty_fits(pd.concat([s, c], ignore_index=True), by="task").verdict is True
    # fixed-10 made as good as fixed-1 on task A: it fits both tasks.
    fit = s.copy()
    fit.loc[(fit["label"] == "fixed-10") & (fit["task"] == "Toy-A-v0"), "final_return"] = [11.0, 11.1, 10.9]
    assert claims.no_fixed_penalty_fits(fit, by="task").verdict is False
    # ... but with a straddling constraint on task A it might or might not: inconclusive.
    fit.loc[(fit["label"] == "fixed-10") & (fit["task"] == "Toy-A-v0"), "final_constraint"] = [0.2, 0.6, 0.4]
    assert claims.no_fixed_penalty_fits(fit, by="task").verdict is None


def test_against_best_fixed_penalty_is_rcpo_minus_the_best_feasible_one():
    s = robots_summary()
    claim = claims.against_best_fixed_penalty(s)
    assert claim.comparison and claim.tests == 2
    # Task A: fixed-1 (mean 11.0) is the best feasible fixed penalty; RCPO's mean is 10.033.
    a = next(d for d in claim.details if d.startswith("Toy-A-v0"))
    assert "vs fixed-1 11 [" in a and "difference -0.9667 [" in a and "(n = 3, ~)" in a


def test_check_runs_the_claims_that_fit_the_data():
    lines = claims.check(toy_summary())
    assert [line.split(".")[0] for line in lines if line[:1].isdigit()] == ["1", "2", "3", "4"]
    across = claims.check(robots_summary())
    headings = [line for line in across if line.startswith("### Across")]
    assert headings == [claims.STOCHASTIC.heading, claims.MEAN_ACTION.heading]
    assert sum(line.startswith("6.") for line in across) == 2
    no_mean_action = robots_summary().assign(final_return_deterministic=np.nan)
    assert [line for line in claims.check(no_mean_action) if line.startswith("### Across")] == ["### Across tasks"]


# ------------------------------------------------------------------------------------------------------ claim 8


def _with_references(rcpo_constraints, slower_returns) -> pd.DataFrame:
    """RCPO (returns ≈ 10) at α = 0.1 beside a scripted driver and the zero action (returns ≈ 3 and 1)."""
    return table(
        summary_rows("rcpo", 0.1, [10.0, 10.2, 9.8, 10.1, 9.9], rcpo_constraints),
        summary_rows("scripted-slower", 0.1, slower_returns, [0.02] * 5),
        summary_rows("do-nothing", 0.1, [1.0, 1.1, 0.9, 1.0, 1.0], [0.0] * 5, algo="do-nothing"),
        summary_rows("fixed-1", 0.1, [12.0] * 5, [0.5] * 5),
    )


def test_beats_reference_policies():
    s = _with_references([0.05] * 5, [3.0, 3.1, 2.9, 3.0, 3.0])
    assert claims.reference_labels(s) == ["do-nothing", "scripted-slower"]  # fixed-1 trains: not a reference
    claim = claims.beats_reference_policies(s)
    assert claim.verdict is True and claim.tests == 2 and claim.number == 8
    # RCPO − scripted-slower = 10.0 − 3.0 by hand.
    assert any("RCPO − scripted-slower +7 [" in d for d in claim.details)
    # A reference that returns more than a feasible RCPO refutes it.
    assert (
        claims.beats_reference_policies(_with_references([0.05] * 5, [12.0, 12.1, 11.9, 12.0, 12.0])).verdict is False
    )
    # Where RCPO is infeasible the comparison is shown but does not count.
    infeasible = claims.beats_reference_policies(_with_references([0.5] * 5, [12.0, 12.1, 11.9, 12.0, 12.0]))
    assert infeasible.verdict is None and all("not counted" in d for d in infeasible.details)
    # An infeasible reference that returns more (a driver that crashes often) sets no floor: shown, not counted.
    reckless = _with_references([0.05] * 5, [12.0, 12.1, 11.9, 12.0, 12.0])
    reckless.loc[reckless["label"] == "scripted-slower", "final_constraint"] = 0.3
    claim = claims.beats_reference_policies(reckless)
    assert claim.verdict is True and claim.tests == 2
    assert any("scripted-slower ✗, not counted): RCPO − scripted-slower -2" in d for d in claim.details)


def test_check_adds_claim_8_only_with_reference_policies():
    s = _with_references([0.05] * 5, [3.0, 3.1, 2.9, 3.0, 3.0])
    assert any(line.startswith("8.") for line in claims.check(s))
    assert not any(line.startswith("8.") for line in claims.check(toy_summary()))


def test_claim_6_merges_shapes_only_where_each_task_has_one():
    rows = [summary_rows(label, 0.4, [1.0] * 3, [0.1] * 3) for label in ("rcpo", "fixed-1")]
    a = with_task(table(*rows), "Toy-A-v0")
    b = with_task(table(summary_rows("fixed-1-lagrangian", 0.4, [1.0] * 3, [0.1] * 3)), "Toy-B-v0")
    merged, relabelled = claims.merge_shapes(pd.concat([a, b], ignore_index=True))
    assert relabelled and set(merged["label"]) == {"rcpo", "fixed-1"}
    # Task A running both shapes of λ = 1 keeps them two methods.
    both = pd.concat([a, b, with_task(b, "Toy-A-v0")], ignore_index=True)
    assert claims.merge_shapes(both)[1] is False
    assert claims.merge_shapes(a)[1] is False  # nothing to merge
    # Two non-classic shapes of one λ on one task are two methods too (they would merge into one label).
    centred = with_task(table(summary_rows("fixed-1-centered", 0.4, [1.0] * 3, [0.1] * 3)), "Toy-B-v0")
    assert claims.merge_shapes(pd.concat([b, centred], ignore_index=True))[1] is False


# ------------------------------------------------------------------------------------------------- RCPO variants


def test_a_named_variant_of_rcpo_gets_claims_of_its_own():
    # rcpo-margin0.7 on fresh seeds: feasible where rcpo straddles α, with a lower return (≈ 9 vs ≈ 10).
    s = _with_references([0.05, 0.15, 0.1, 0.05, 0.08], [3.0, 3.1, 2.9, 3.0, 3.0])
    variant = table(summary_rows("rcpo-margin0.7", 0.1, [9.0, 9.2, 8.8, 9.1, 8.9], [0.03] * 5))
    s = pd.concat([s, variant], ignore_index=True)
    assert claims.rcpo_labels(s) == ["rcpo", "rcpo-margin0.7"]
    assert claims.feasible_at_every_limit(s).verdict is None
    own = claims.feasible_at_every_limit(s, "rcpo-margin0.7")
    assert own.verdict is True and own.statement == "RCPO (rcpo-margin0.7) ends at a feasible solution"
    beats = claims.beats_reference_policies(s, label="rcpo-margin0.7")
    assert beats.verdict is True and any("RCPO − scripted-slower +6 [" in d for d in beats.details)  # 9.0 − 3.0
    lines = claims.check(s)
    statements = [line.split("*")[1] for line in lines if line[:1].isdigit()]
    assert statements == [
        "RCPO ends at a feasible solution",
        "RCPO (rcpo-margin0.7) ends at a feasible solution",
        "Where RCPO ends feasible, it returns more than every feasible reference policy",
        "Where RCPO (rcpo-margin0.7) ends feasible, it returns more than every feasible reference policy",
    ]


def test_variant_claims_across_tasks_name_the_variant():
    s = robots_summary()
    v = s[s["label"] == "rcpo"].assign(label="rcpo-x", final_constraint=0.2, config_hash=lambda f: f.config_hash + "x")
    lines = claims.check(pd.concat([s, v], ignore_index=True))
    stochastic = lines[lines.index(claims.STOCHASTIC.heading) : lines.index(claims.MEAN_ACTION.heading)]
    numbered = [(line.split(".")[0], line.split("*")[1]) for line in stochastic if line[:1].isdigit()]
    assert numbered == [
        ("5", "RCPO ends feasible on every task"),
        ("5", "RCPO (rcpo-x) ends feasible on every task"),
        ("6", "No single fixed penalty fits every task"),
        ("7", "RCPO's return against the best feasible fixed penalty of each task"),
        ("7", "RCPO (rcpo-x)'s return against the best feasible fixed penalty of each task"),
    ]


def test_claims_5_and_7_take_each_tasks_own_rcpo_row_when_it_differs_by_task():
    """``rcpo`` on task B and ``rcpo-centered`` on task A (each constraint's own penalty shape): claims 5 and 7 are
    made on those rows, named so, where no single RCPO label runs on both tasks."""
    s = robots_summary()
    a = (s["label"] == "rcpo") & (s["task"] == "Toy-A-v0")
    s.loc[a, "label"] = "rcpo-centered"
    lines = claims.check(s)
    stochastic = lines[lines.index(claims.STOCHASTIC.heading) : lines.index(claims.MEAN_ACTION.heading)]
    numbered = [(line.split(".")[0], line.split("*")[1]) for line in stochastic if line[:1].isdigit()]
    assert ("5", "RCPO (each task's own row) ends feasible on every task") in numbered
    assert ("7", "RCPO (each task's own row)'s return against the best feasible fixed penalty of each task") in numbered
    claim = claims.against_best_fixed_penalty(s, label=None)
    assert claim.tests == 2
    # The difference on task A is rcpo-centered's, the same numbers as rcpo's before the relabelling.
    before = claims.against_best_fixed_penalty(robots_summary())
    after_a = next(d for d in claim.details if d.startswith("Toy-A-v0"))
    assert after_a.startswith("Toy-A-v0: RCPO (rcpo-centered) ")
    assert (
        after_a.split("RCPO (rcpo-centered) ")[1]
        == next(d for d in before.details if d.startswith("Toy-A-v0")).split("RCPO ")[1]
    )
    five = claims.feasible_on_every_task(s, label=None)
    assert "Toy-A-v0 (rcpo-centered)" in five.details[0] and "Toy-B-v0 (rcpo)" in five.details[0]


# ------------------------------------------------------------------------------------------------------ claim 9


def _binding(unconstrained_returns, unconstrained_costs, slower_cost=0.02) -> pd.DataFrame:
    """At α = 0.1: fixed-10 feasible at ≈ 10 (the best feasible trained method), fixed-1 infeasible at 12, RCPO
    feasible at ≈ 9, a scripted driver at ≈ 3, unconstrained as given."""
    return table(
        summary_rows("rcpo", 0.1, [9.0, 9.2, 8.8, 9.1, 8.9], [0.05] * 5),
        summary_rows("fixed-10", 0.1, [10.0, 10.2, 9.8, 10.1, 9.9], [0.03] * 5),
        summary_rows("fixed-1", 0.1, [12.0] * 5, [0.5] * 5),
        summary_rows("scripted-slower", 0.1, [3.0, 3.1, 2.9, 3.0, 3.0], [slower_cost] * 5),
        summary_rows("unconstrained", 0.1, unconstrained_returns, unconstrained_costs),
    )


def test_constraint_binds():
    binds = claims.constraint_binds(_binding([15.0, 15.2, 14.8, 15.1, 14.9], [0.6] * 5))
    assert binds.verdict is True and binds.tests == 2  # unconstrained − fixed-10 and fixed-10 − scripted-slower
    assert "best feasible trained method fixed-10" in binds.details[0]
    assert "unconstrained − it +5 [" in binds.details[0] and "it − scripted-slower +7 [" in binds.details[0]
    # Unconstrained meets the limit: the constraint costs nothing.
    loose = claims.constraint_binds(_binding([15.0] * 5, [0.01] * 5))
    assert loose.verdict is False and loose.tests == 0 and "meets the limit" in loose.details[0]
    # Unconstrained infeasible but no better than the best feasible method: obeying the limit costs no return.
    free = claims.constraint_binds(_binding([9.0, 9.3, 8.7, 9.2, 8.8], [0.6] * 5))
    assert free.verdict is False and "unconstrained − it -1 [" in free.details[0]
    # An infeasible reference needs no test; a straddling difference leaves it open.
    no_ref = claims.constraint_binds(_binding([15.0, 15.2, 14.8, 15.1, 14.9], [0.6] * 5, slower_cost=0.3))
    assert no_ref.verdict is True and no_ref.tests == 1
    close = claims.constraint_binds(_binding([10.0, 11.5, 8.6, 10.9, 9.6], [0.6] * 5))
    assert close.verdict is None
    straddles = claims.constraint_binds(_binding([15.0, 15.2, 14.8, 15.1, 14.9], [0.0, 0.2, 0.05, 0.15, 0.1]))
    assert straddles.verdict is None and "unconstrained ~" in straddles.details[0]
    # check() runs it where there is an unconstrained row.
    lines = claims.check(_binding([15.0, 15.2, 14.8, 15.1, 14.9], [0.6] * 5))
    assert any(line.startswith("9. *The task separates the methods") for line in lines)
