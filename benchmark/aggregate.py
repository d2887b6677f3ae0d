"""Aggregation: every complete run directory under a folder into a tidy ``summary.csv`` and a long ``curves.csv``.

``summary.csv`` has one row per run. The final values are measured on the evaluation episodes of the final policy
(``eval.csv``); for tabular tasks the exact values of the final policy (from the oracle) are columns as well, and
feasibility uses them. ``curves.csv`` has one row per (run, metrics row, metric) for figures.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

SUMMARY_COLUMNS = [
    "task", "label", "algo", "penalty", "limit", "seed", "final_return", "final_constraint", "exact_reward",
    "exact_cost", "gap", "feasible", "auc_return", "auc_constraint", "env_steps", "wall_s", "config_hash", "commit",
]  # fmt: skip
CURVE_METRICS = ["ep_return", "ep_cost", "multiplier", "constraint_estimate"]


def _auc(steps: np.ndarray, values: np.ndarray) -> float:
    """Mean of a curve over training (trapezoid area divided by the span); NaN points are left out."""
    ok = np.isfinite(values)
    steps, values = steps[ok], values[ok]
    if steps.size < 2 or steps[-1] == steps[0]:
        return float(values.mean()) if values.size else float("nan")
    return float(np.trapezoid(values, steps) / (steps[-1] - steps[0]))


def complete_runs(root: Path) -> list[tuple[Path, dict]]:
    """``(directory, manifest)`` of every run under ``root`` whose manifest says ``complete``, sorted."""
    out = []
    for path in sorted(Path(root).rglob("manifest.json")):
        manifest = json.loads(path.read_text())
        if manifest.get("status") == "complete":
            out.append((path.parent, manifest))
    return out


def collect(root: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The summary (one row per complete run) and the long curves table of all runs under ``root``."""
    rows, curves = [], []
    for directory, m in complete_runs(root):
        s = m.get("summary") or {}
        metrics = pd.read_csv(directory / "metrics.csv")
        steps = metrics["env_steps"].to_numpy(dtype=np.float64)
        exact_cost = s.get("exact_cost", float("nan"))
        final_constraint = s.get("eval_constraint", float("nan"))
        measured = exact_cost if np.isfinite(exact_cost) else final_constraint
        rows.append({
            "task": m["task"], "label": m["label"], "algo": m["algo"], "penalty": m["config"].get("penalty"),
            "limit": m["limit"], "seed": m["seed"], "final_return": s.get("eval_return", float("nan")),
            "final_constraint": final_constraint, "exact_reward": s.get("exact_reward", float("nan")),
            "exact_cost": exact_cost, "gap": s.get("gap", float("nan")),
            "feasible": bool(np.isfinite(measured) and measured <= m["limit"]),
            "auc_return": _auc(steps, metrics["ep_return"].to_numpy(dtype=np.float64)),
            "auc_constraint": _auc(steps, metrics["constraint_estimate"].to_numpy(dtype=np.float64)),
            "env_steps": m["env_steps"], "wall_s": m["wall_s"], "config_hash": m["config_hash"],
            "commit": m.get("commit"),
        })  # fmt: skip
        long = metrics.melt(id_vars=["env_steps"], value_vars=CURVE_METRICS, var_name="metric", value_name="value")
        long.insert(0, "seed", m["seed"])
        long.insert(0, "limit", m["limit"])
        long.insert(0, "label", m["label"])
        long.insert(0, "task", m["task"])
        curves.append(long)
    summary = pd.DataFrame(rows, columns=SUMMARY_COLUMNS)
    summary = summary.sort_values(["task", "label", "limit", "seed"], kind="stable").reset_index(drop=True)
    curve_table = (
        pd.concat(curves, ignore_index=True)
        if curves
        else pd.DataFrame(columns=["task", "label", "limit", "seed", "env_steps", "metric", "value"])
    )
    return summary, curve_table


def write(root: Path, out: Path) -> tuple[Path, Path]:
    """Write ``summary.csv`` and ``curves.csv`` for the runs under ``root`` into ``out``."""
    summary, curves = collect(root)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary.to_csv(out / "summary.csv", index=False, float_format="%.10g")
    curves.to_csv(out / "curves.csv", index=False, float_format="%.10g")
    return out / "summary.csv", out / "curves.csv"
