"""Aggregation of run directories into summary.csv and curves.csv."""

import numpy as np
import pandas as pd
import pytest

from benchmark.aggregate import SUMMARY_COLUMNS, _auc, collect, normalised_gap, steps_to_feasible, write, write_csv
from benchmark.config import resolve
from benchmark.runner import run
from benchmark.store import read_manifest, run_dir, write_json_atomic

TASK = "GridWorld-MarsRover-v0"


def test_auc_by_hand():
    # Mean of a piecewise-linear curve 0 → 2 → 2 over steps 0, 1, 3: area (1 + 4) / span 3.
    assert _auc(np.array([0.0, 1.0, 3.0]), np.array([0.0, 2.0, 2.0])) == pytest.approx(5 / 3)
    assert _auc(np.array([0.0, 1.0, 3.0]), np.array([np.nan, 2.0, 2.0])) == pytest.approx(2.0)


def test_normalised_gap_by_hand():
    # J_R* = -10, J_R(uniform) = -50: a scale of 40, so J_R = -20 is 10 / 40 of the way to uniform.
    assert normalised_gap(-10.0, -20.0, -50.0) == 0.25
    assert normalised_gap(-10.0, -10.0, -50.0) == 0.0  # at the optimum
    assert normalised_gap(-10.0, -50.0, -50.0) == 1.0  # as good as uniform
    assert normalised_gap(-10.0, -60.0, -50.0) == 1.25  # worse than uniform
    assert np.isnan(normalised_gap(-10.0, -20.0, -10.0))  # the optimum no better than uniform: no scale
    assert np.isnan(normalised_gap(-10.0, -20.0, -5.0))


def test_steps_to_feasible_by_hand():
    steps = np.array([10.0, 20.0, 30.0, 40.0, 50.0])
    # Rolling mean over 2 rows: 1, 0.75, 0.25, 0.05, 0.05 → stays ≤ 0.3 from the third row (step 30) on.
    assert steps_to_feasible(steps, np.array([1.0, 0.5, 0.0, 0.1, 0.0]), 0.3, window=2) == 30.0
    assert np.isnan(steps_to_feasible(steps, np.array([1.0, 0.5, 0.0, 0.1, 0.9]), 0.3, window=2))
    assert steps_to_feasible(steps, np.zeros(5), 0.3, window=2) == 10.0


def test_collect_one_row_per_complete_run(tmp_path):
    runs = tmp_path / "runs"
    cfgs = [resolve(TASK, "rcpo", {"steps": 10240, "seed": s, "eval_episodes": 20, "limit": 0.5}) for s in (0, 1)]
    cfgs.append(resolve(TASK, "fixed", {"steps": 10240, "penalty": 3.0, "eval_episodes": 20}))
    for cfg in cfgs:
        run(cfg, runs, progress=None)
    broken = resolve(TASK, "rcpo", {"steps": 10240, "seed": 9})
    write_json_atomic(run_dir(runs, broken) / "manifest.json", {"status": "running"})  # left by a killed sweep
    cfgs.append(resolve(TASK, "rcpo", {"steps": 10240, "seed": 0, "eval_episodes": 20, "limit": 0.01}))
    run(cfgs[-1], runs, progress=None)
    summary, curves = collect(runs)
    # The fixed run never reads α: it is scored at both limits of the rcpo runs; each rcpo run at its own.
    assert list(summary.columns) == SUMMARY_COLUMNS and len(summary) == 5
    fixed = summary[summary["label"] == "fixed-3"]
    assert sorted(fixed["limit"]) == [0.01, 0.5] and fixed["exact_cost"].nunique() == 1
    manifest = read_manifest(run_dir(runs, cfgs[2]))
    row = fixed[fixed["limit"] == 0.01].iloc[0]  # its own limit: the gap the run itself reported
    assert row["penalty"] == 3.0 and row["exact_cost"] == manifest["summary"]["exact_cost"]
    assert row["gap"] == pytest.approx(manifest["summary"]["gap"])
    assert (fixed["feasible"] == (fixed["exact_cost"] <= fixed["limit"])).all()
    assert fixed["gap"].nunique() == 2  # the optimum differs between the limits
    assert set(curves["metric"]) == {"ep_return", "ep_cost", "multiplier", "constraint_estimate", "ep_length"}
    assert len(curves) == 5 * 5 * 2  # 5 scored rows × 5 metrics × 2 points (10240 steps, 5120 per metrics row)
    only, _ = collect(runs, hashes={cfgs[0].config_hash})  # e.g. the runs of one suite
    assert list(only["config_hash"]) == [cfgs[0].config_hash]
    a, _ = write(runs, tmp_path / "out")
    pd.testing.assert_frame_equal(pd.read_csv(a), pd.read_csv(write(runs, tmp_path / "again")[0]))
    assert a.read_text() == (tmp_path / "again" / "summary.csv").read_text()  # byte-for-byte reproducible


def test_untrained_runs_are_rows_without_curves(tmp_path):
    """A do-nothing run has no metrics rows (its metrics.csv is empty): it is a table row, not a damaged run."""
    from benchmark.aggregate import collect_runs

    runs = tmp_path / "runs"
    cfg = resolve("Hopper-Torque-v1", "do-nothing", {"eval_episodes": 2, "seed": 3})
    run(cfg, runs, progress=None)
    assert (run_dir(runs, cfg) / "metrics.csv").stat().st_size == 0
    summary, curves, skipped = collect_runs(runs)
    assert skipped == [] and curves.empty
    row = summary.iloc[0]
    assert row["label"] == "do-nothing" and row["env_steps"] == 0 and row["final_constraint"] == 0.0
    assert np.isfinite(row["final_return"]) and np.isnan(row["auc_return"]) and np.isnan(row["steps_to_feasible"])
    # Beside a trained run its missing curve must not turn the curve values into objects, which would be written
    # at full precision the first time and at 10 digits once read back: a report and its rebuild would differ.
    tiny = {"steps": 256, "eval_episodes": 2, "num_envs": 4, "num_steps_per_env": 32, "num_mini_batches": 2}
    run(resolve("Hopper-Torque-v1", "rcpo", {"seed": 3, **tiny}), runs, progress=None)
    _, curves, _ = collect_runs(runs)
    assert curves["value"].dtype == np.float64 and not curves.empty
    write_csv(curves, tmp_path / "curves.csv")
    write_csv(pd.read_csv(tmp_path / "curves.csv"), tmp_path / "again.csv")
    assert (tmp_path / "curves.csv").read_bytes() == (tmp_path / "again.csv").read_bytes()
