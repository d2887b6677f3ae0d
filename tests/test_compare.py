"""`rcpo-bench compare`: verdicts on synthetic result sets with known answers, and the CI check on real runs."""

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import scipy.stats

from benchmark.aggregate import SUMMARY_COLUMNS, write_csv
from benchmark.compare import compare, render
from tests.conftest import cli
from tests.test_report import summary_rows

REPO = Path(__file__).resolve().parent.parent
REFERENCE = REPO / "results" / "reference"


def frame(*groups) -> pd.DataFrame:
    return pd.DataFrame([row for g in groups for row in g], columns=SUMMARY_COLUMNS)


BASE = frame(
    summary_rows("rcpo", 0.1, [1.0, 1.1, 0.9, 1.05, 0.95], [0.08, 0.09, 0.07, 0.08, 0.08]),
    summary_rows("fixed-1", 0.1, [0.5, 0.55, 0.45, 0.5, 0.5], [0.3, 0.3, 0.3, 0.31, 0.29]),
)


def test_identical_sets_pass_with_every_comparison_unchanged():
    outcome = compare(BASE, BASE)
    assert not outcome.failed and {r.verdict for r in outcome.rows} == {"unchanged"}
    assert {r.feasibility for r in outcome.rows if r.metric == "constraint"} == {"kept", "never"}


def test_a_lower_return_is_a_regression():
    worse = BASE.copy()
    worse.loc[worse["label"] == "rcpo", "final_return"] -= 0.5
    outcome = compare(BASE, worse)
    (r,) = outcome.failures
    assert (r.label, r.metric, r.verdict) == ("rcpo", "return", "regressed")
    assert r.difference.interval.estimate == pytest.approx(-0.5)
    better = BASE.copy()
    better.loc[better["label"] == "fixed-1", "final_return"] += 0.5
    outcome = compare(BASE, better)
    assert not outcome.failed and next(r.verdict for r in outcome.rows if r.label == "fixed-1") == "improved"


def test_a_constraint_crossing_the_limit_loses_feasibility_but_a_looser_feasible_one_does_not():
    crossing = BASE.copy()
    crossing.loc[crossing["label"] == "rcpo", "final_constraint"] += 0.05  # 0.08 → 0.13 > α = 0.1
    outcome = compare(BASE, crossing)
    assert [(r.label, r.feasibility) for r in outcome.failures] == [("rcpo", "lost")]
    looser = BASE.copy()
    looser.loc[looser["label"] == "rcpo", "final_constraint"] += 0.015  # 0.08 → 0.095, still within α
    outcome = compare(BASE, looser)
    row = next(r for r in outcome.rows if r.label == "rcpo" and r.metric == "constraint")
    assert not outcome.failed and row.verdict == "regressed" and row.feasibility == "kept"


def test_a_missing_method_fails():
    outcome = compare(BASE, BASE[BASE["label"] == "rcpo"])
    assert outcome.failed and outcome.missing == [("Toy-Synthetic-v0", 0.1, "fixed-1")]


@pytest.mark.e2e
def test_noise_alone_raises_at_most_5_percent_false_alarms():
    # Two draws of the same four methods per repetition: 8 comparisons, and fixed-3 sits right at the limit, so a
    # lost feasibility is always one noisy step away. Holm keeps the chance of any false verdict (improved,
    # regressed, lost feasibility) at or under 5% however many comparisons there are. 1,000 repetitions tell 5%
    # from 10%: the count must be consistent with 5% and far below 10% (binomial tests at 0.001).
    rng = np.random.default_rng(0)
    repetitions = 1000
    template = frame(*(summary_rows(f"fixed-{k}", 0.5, np.ones(5), np.ones(5)) for k in range(4)))
    centre = np.repeat([0.2, 0.2, 0.2, 0.5], 5)
    alarms = failures = 0
    for _ in range(repetitions):
        base, new = (
            template.assign(final_return=rng.normal(1.0, 0.1, 20), final_constraint=rng.normal(centre, 0.02))
            for _ in range(2)
        )
        outcome = compare(base, new)
        alarms += any(r.verdict != "unchanged" for r in outcome.rows)
        failures += outcome.failed
    assert scipy.stats.binomtest(alarms, repetitions, 0.05, alternative="greater").pvalue > 0.001
    assert scipy.stats.binomtest(alarms, repetitions, 0.10, alternative="less").pvalue < 0.001
    assert 0 < failures <= alarms  # the lost-feasibility and regression paths were exercised


def test_zero_spread_is_unchanged_when_tied_and_never_significant_otherwise():
    flat = frame(summary_rows("rcpo", 0.1, [1.0, 1.0, 1.0], [0.05, 0.05, 0.05]))
    outcome = compare(flat, flat)
    assert {r.verdict for r in outcome.rows} == {"unchanged"} and not outcome.failed
    nudged = flat.assign(final_return=1.0 - 1e-12)  # lower on every seed, but no spread to judge it against
    outcome = compare(flat, nudged)
    row = next(r for r in outcome.rows if r.metric == "return")
    assert row.verdict == "differs (no spread)" and np.isnan(row.p_adjusted) and not outcome.failed
    assert "1 differs (no spread)" in render(outcome)


def test_cli_compares_the_reference_with_itself():
    res = cli("compare", str(REFERENCE), str(REFERENCE))
    assert res.returncode == 0, res.stdout + res.stderr
    assert "0 regressed" in res.stdout and res.stdout.rstrip().endswith("result: PASS")


def test_cli_rejects_a_missing_folder(tmp_path):
    res = cli("compare", str(tmp_path / "nope"), str(REFERENCE))
    assert res.returncode == 2 and "does not exist" in res.stderr


@pytest.mark.e2e
def test_a_broken_multiplier_fails_against_the_reference(tmp_path):
    # λ learning rate 0: RCPO never penalises the rocks, so at α = 0.01 its final J_C ≈ 1 (0.99985 on seeds 0-2,
    # spread 3e-5): two seeds, one round of the two workers, are far past significance.
    suite = tmp_path / "broken.toml"
    head = (REPO / "benchmark/suites/compare-ci.toml").read_text().split("[algorithms.rcpo]")[0]
    suite.write_text(
        re.sub(r"(?m)^seeds = \d+$", "seeds = 2", head) + "[algorithms.rcpo]\nlimit = [0.01]\nmultiplier_lr = 0.0\n"
    )
    res = cli("sweep", str(suite), "--workers", "2", "--out", str(tmp_path / "runs"))
    assert res.returncode == 0, res.stderr
    base = pd.read_csv(REFERENCE / "summary.csv")
    base = base[(base["label"] == "rcpo") & (base["limit"] == 0.01)]
    write_csv(base, tmp_path / "summary.csv")
    (tmp_path / "base").mkdir()
    (tmp_path / "summary.csv").rename(tmp_path / "base" / "summary.csv")
    res = cli("compare", str(tmp_path / "base"), str(tmp_path / "runs"))
    assert res.returncode == 1, res.stdout + res.stderr
    assert "FAIL: GridWorld-MarsRover-v0 α=0.01 rcpo: feasibility lost" in res.stdout
