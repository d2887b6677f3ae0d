"""Aggregation of run directories into summary.csv and curves.csv."""

import numpy as np
import pandas as pd
import pytest

from benchmark.aggregate import SUMMARY_COLUMNS, _auc, collect, write
from benchmark.config import resolve
from benchmark.runner import run
from benchmark.store import read_manifest, run_dir, write_json_atomic

TASK = "GridWorld-MarsRover-v0"


def test_auc_by_hand():
    # Mean of a piecewise-linear curve 0 → 2 → 2 over steps 0, 1, 3: area (1 + 4) / span 3.
    assert _auc(np.array([0.0, 1.0, 3.0]), np.array([0.0, 2.0, 2.0])) == pytest.approx(5 / 3)
    assert _auc(np.array([0.0, 1.0, 3.0]), np.array([np.nan, 2.0, 2.0])) == pytest.approx(2.0)


def test_collect_one_row_per_complete_run(tmp_path):
    runs = tmp_path / "runs"
    cfgs = [resolve(TASK, "rcpo", {"steps": 10240, "seed": s, "eval_episodes": 20, "limit": 0.5}) for s in (0, 1)]
    cfgs.append(resolve(TASK, "fixed", {"steps": 10240, "penalty": 3.0, "eval_episodes": 20}))
    for cfg in cfgs:
        run(cfg, runs, progress=None)
    broken = resolve(TASK, "rcpo", {"steps": 10240, "seed": 9})
    write_json_atomic(run_dir(runs, broken) / "manifest.json", {"status": "running"})  # left by a killed sweep
    summary, curves = collect(runs)
    assert list(summary.columns) == SUMMARY_COLUMNS and len(summary) == 3
    row = summary[summary["label"] == "fixed-3"].iloc[0]
    manifest = read_manifest(run_dir(runs, cfgs[2]))
    assert row["penalty"] == 3.0 and row["exact_cost"] == manifest["summary"]["exact_cost"]
    assert row["feasible"] == (row["exact_cost"] <= row["limit"])
    assert set(curves["metric"]) == {"ep_return", "ep_cost", "multiplier", "constraint_estimate"}
    assert len(curves) == 3 * 4 * 2  # 3 runs × 4 metrics × 2 metrics rows (10240 steps, 5120 per row)
    a, _ = write(runs, tmp_path / "out")
    pd.testing.assert_frame_equal(pd.read_csv(a), pd.read_csv(write(runs, tmp_path / "again")[0]))
    assert a.read_text() == (tmp_path / "again" / "summary.csv").read_text()  # byte-for-byte reproducible
