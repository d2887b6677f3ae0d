"""Aggregation: every complete run directory under a folder into a tidy ``summary.csv`` and a long ``curves.csv``.

``summary.csv`` has one row per run and scored limit. The final values are measured on the evaluation episodes of
the final policy (``eval.csv``): ``final_*`` of the stochastic policy (the one trained and constrained) and, for
learners with a mean action (PPO), ``final_*_deterministic`` with that action (NaN otherwise). For tabular tasks
the exact values of the final policy (from the oracle) are columns as well, and feasibility uses them. A frozen
multiplier (``fixed``, ``unconstrained``) never reads the limit, so its run is scored against every limit its task
has in the result set (one row each); a learned multiplier's run is scored against its own limit only. A learned
multiplier's row also has ``multiplier_drift``, λ's least-squares drift over the last quarter of its metrics rows as
a fraction of its mean there: the stopping rule `settled` (written before the settling runs) holds within
±`SETTLE_TOLERANCE`.

``curves.csv`` has one row per (run, scored limit, curve point, metric). Each training curve is cut into
`CURVE_POINTS` consecutive chunks of metrics rows; a point is the chunk's mean (NaN rows left out) at the chunk's
last env step, which keeps committed curves small and smooths the per-period Monte-Carlo noise.

The summary's schema is read here too, for the report, the claims and `rcpo-bench compare` alike: which column scores
return and constraint (`return_column`, `constraint_column`: exact values on tabular tasks), how a column is named
(`column_name`), and the gap to the exact optimum (`normalised_gap`).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pandas as pd

import tasks
from baselines.registry import algorithm, learned
from benchmark import store

SUMMARY_COLUMNS = [
    "task",
    "label",
    "algo",
    "penalty",
    "limit",
    "seed",
    "final_return",
    "final_constraint",
    "final_return_deterministic",
    "final_constraint_deterministic",
    "exact_reward",
    "exact_cost",
    "gap",
    "feasible",
    "final_multiplier",
    "multiplier_drift",
    "auc_return",
    "auc_constraint",
    "steps_to_feasible",
    "env_steps",
    "wall_s",
    "eval_episodes",
    "config_hash",
    "commit",
    "dirty",
]
CURVE_COLUMNS = ["task", "label", "limit", "seed", "env_steps", "metric", "value"]
CURVE_METRICS = ["ep_return", "ep_cost", "multiplier", "constraint_estimate", "ep_length"]
CURVE_POINTS = 40
FEASIBLE_WINDOW = 20  # metrics rows in the rolling mean that `steps_to_feasible` reads


def is_tabular(frame: pd.DataFrame) -> bool:
    """Whether the rows carry exact values (a tabular task)."""
    return bool(frame["exact_reward"].notna().all())


def return_column(frame: pd.DataFrame) -> str:
    """The column that scores return: the exact J_R for tabular tasks, else the evaluation episodes' mean."""
    return "exact_reward" if is_tabular(frame) else "final_return"


def constraint_column(frame: pd.DataFrame) -> str:
    """The column that scores the constraint: the exact J_C for tabular tasks, else the evaluation estimate."""
    return "exact_cost" if is_tabular(frame) else "final_constraint"


def column_name(column: str) -> str:
    """How a summary column is named in reports and claims."""
    names = {"exact_reward": "exact J_R", "final_return": "return", "exact_cost": "exact J_C"}
    names |= {
        "final_return_deterministic": "return (mean action)",
        "final_constraint": "constraint (evaluation episodes)",
    }
    return names.get(column, column)


def has_deterministic(frame: pd.DataFrame) -> bool:
    """Whether the rows carry a deterministic (mean-action) evaluation (older result sets lack the column)."""
    return "final_return_deterministic" in frame and bool(frame["final_return_deterministic"].notna().all())


def normalised_gap(optimal: float, reward: float, uniform: float) -> float:
    """The gap of a policy's exact return to the constrained optimum, normalised by the uniform random policy's.

    ``gap = (J_R* − J_R) / (J_R* − J_R(uniform))``: 0 at the constrained optimum, 1 at the uniform random policy,
    above 1 for a policy worse than uniform.

    Args:
        optimal: J_R*, the exact return of the constrained optimum at the scored limit.
        reward: J_R, the exact return of the policy.
        uniform: J_R(uniform), the exact return of the uniform random policy.

    Returns:
        The gap, or NaN when the denominator is not > 0 (the optimum does no better than uniform, so there is no
        scale to measure the gap on).
    """
    denom = optimal - uniform
    return (optimal - reward) / denom if denom > 0 else float("nan")


SETTLE_FRACTION, SETTLE_TOLERANCE = 0.25, 0.05  # the stopping rule of `settled`, fixed before the runs it judged


def tail_start(env_steps, fraction: float = SETTLE_FRACTION) -> float:
    """The first env step of a run's last ``fraction`` of steps (the span `drift` and the settling table judge)."""
    steps = np.asarray(env_steps, dtype=np.float64)
    steps = steps[np.isfinite(steps)]
    return float(steps.max() - fraction * (steps.max() - steps.min()))


def drift(env_steps, multiplier, fraction: float = SETTLE_FRACTION) -> tuple[float, float]:
    """λ's least-squares drift over the last ``fraction`` of the steps (slope × that span) and λ's mean there.

    Rows with a NaN λ are left out; (NaN, NaN) when fewer than 3 rows remain, or fall in that span.
    """
    steps, lam = np.asarray(env_steps, dtype=np.float64), np.asarray(multiplier, dtype=np.float64)
    keep = np.isfinite(lam) & np.isfinite(steps)
    steps, lam = steps[keep], lam[keep]
    if len(steps) < 3:
        return float("nan"), float("nan")
    start = tail_start(steps, fraction)
    tail_steps, tail = steps[steps >= start], lam[steps >= start]
    if len(tail) < 3:
        return float("nan"), float("nan")
    if not tail.any():
        return 0.0, 0.0
    slope = np.polyfit(tail_steps, tail, 1)[0]
    return float(slope * (tail_steps.max() - tail_steps.min())), float(tail.mean())


def settled(env_steps, multiplier, fraction: float = SETTLE_FRACTION, tolerance: float = SETTLE_TOLERANCE) -> bool:
    """Whether λ has settled by the end of a run: its drift over the last ``fraction`` of the steps is small.

    The drift is the least-squares slope of λ against env steps over the rows in the last ``fraction`` of the run's
    steps, times that span (`drift`); λ has settled when ``|drift| ≤ tolerance · |mean λ|`` there (a λ that stays
    at 0 throughout that span has settled too). Rows with a NaN λ are left out; fewer than 3 rows cannot settle.
    """
    return within_tolerance(_relative(*drift(env_steps, multiplier, fraction)), tolerance)


def within_tolerance(relative: float, tolerance: float = SETTLE_TOLERANCE) -> bool:
    """The stopping rule on a relative drift (`relative_drift`): finite and of magnitude ≤ ``tolerance``."""
    return bool(np.isfinite(relative) and abs(relative) <= tolerance)


def _relative(change: float, mean: float) -> float:
    """A `drift` over its mean's magnitude: 0 for no change at a mean of 0, NaN for no drift."""
    if not np.isfinite(change):
        return float("nan")
    if mean:
        return float(change / abs(mean))
    return 0.0 if change == 0 else float("inf")


def relative_drift(steps: np.ndarray, metrics: pd.DataFrame, label: str) -> float:
    """A learned λ's `drift` over the last quarter as a fraction of its mean there (the summary's column).

    0 for a λ at 0 throughout that span; NaN for a frozen multiplier or too few rows. `settled` holds when its
    magnitude is ≤ `SETTLE_TOLERANCE` (`within_tolerance`).
    """
    if not learned(label) or "multiplier" not in metrics:
        return float("nan")
    return _relative(*drift(steps, metrics["multiplier"].to_numpy(dtype=np.float64)))


def _auc(steps: np.ndarray, values: np.ndarray) -> float:
    """Mean of a curve over training (trapezoid area divided by the span); NaN points are left out."""
    ok = np.isfinite(values)
    steps, values = steps[ok], values[ok]
    if steps.size < 2 or steps[-1] == steps[0]:
        return float(values.mean()) if values.size else float("nan")
    return float(np.trapezoid(values, steps) / (steps[-1] - steps[0]))


def steps_to_feasible(steps: np.ndarray, estimate: np.ndarray, limit: float, window: int = FEASIBLE_WINDOW) -> float:
    """The first env step from which the training constraint estimate stays ≤ α to the end of training.

    The estimate is the rolling mean of the last ``window`` metrics rows (NaN rows, periods without a finished
    episode, left out). NaN if it ends above α.
    """
    rolling = pd.Series(estimate).rolling(window, min_periods=1).mean().to_numpy()
    above = np.flatnonzero(~(rolling <= limit))  # NaN counts as "not shown feasible"
    if above.size == 0:
        return float(steps[0]) if steps.size else float("nan")
    last = above[-1]
    return float(steps[last + 1]) if last + 1 < steps.size else float("nan")


def complete_runs(root: Path, hashes: set[str] | None = None) -> list[tuple[Path, dict]]:
    """``(directory, manifest)`` of every run under ``root`` that is complete with its files intact, sorted.

    With ``hashes`` (e.g. the config hashes of a suite), only those runs.
    """
    return [(s.directory, s.manifest) for s in store.scan(root, hashes) if s.status == "complete"]


def left_out(root: Path, hashes: set[str] | None = None, expected: list[Path] | None = None) -> list[dict[str, str]]:
    """The runs under ``root`` that are not complete and intact, and the ``expected`` run folders that are missing.

    Each is ``{"run": folder relative to root, "status": failed | damaged | running | missing, "reason": ...}``,
    sorted by folder.
    """
    root = Path(root)
    out, seen = [], set()
    for state in store.scan(root, hashes):
        seen.add(state.directory)
        if state.status == "running":
            reason = "left running: running now, or its process was killed"
        else:
            reason = state.problem or state.status
        if state.status != "complete":  # paths relative to the folder, so the list reads the same on any machine
            reason = reason.replace(f"{state.directory}{os.sep}", "")
            out.append({"run": str(state.directory.relative_to(root)), "status": state.status, "reason": reason})
    for directory in expected or []:
        if root / directory not in seen:
            out.append({"run": str(directory), "status": "missing", "reason": "no run folder (not run yet)"})
    return sorted(out, key=lambda r: r["run"])


def reads_limit(manifest: dict) -> bool:
    """Whether the run's training used α: a learned multiplier, or a penalty shaped by α.

    The ``lagrangian`` shape r − λ·(c − α) reads α on every step, the ``centered`` one in its first period (J̄ = α
    before the first estimate). Such a run is scored at its own limit only; any other (a frozen classic penalty,
    unconstrained, an untrained reference policy) is scored against every limit of its task. Only a rule that reads
    a penalty λ (``fixed``) is shaped by α: at λ = 0 or untrained, the shape changes nothing. A peer's run (``peer`` in
    its manifest, e.g. OmniSafe's, `benchmark.peers.omnisafe`) trained at its own limit.
    """
    if manifest.get("peer"):
        return True
    shaped = manifest.get("config", {}).get("penalty_shape") in ("lagrangian", "centered")
    return learned(manifest["algo"]) or (shaped and "penalty" in algorithm(manifest["algo"]).reads)


def scored_limits(manifests: list[dict]) -> dict[str, list[float]]:
    """Per task, the limits runs are scored against: those of its learned-multiplier runs (else its own)."""
    limits: dict[str, set[float]] = {}
    for m in manifests:
        if reads_limit(m):
            limits.setdefault(m["task"], set()).add(float(m["limit"]))
    for m in manifests:
        limits.setdefault(m["task"], {float(m["limit"])})
    return {task: sorted(v) for task, v in limits.items()}


def _metrics(path: Path, manifest: dict) -> pd.DataFrame:
    """A run's metrics rows; an untrained policy (do-nothing, scripted) has none, and its log is an empty file."""
    trains = bool(manifest.get("peer")) or algorithm(manifest["algo"]).trains  # a peer's algorithm is not ours
    if not trains and path.stat().st_size == 0:
        return pd.DataFrame(columns=["env_steps", *CURVE_METRICS], dtype=np.float64)
    return pd.read_csv(path)


def _curve_points(metrics: pd.DataFrame) -> pd.DataFrame:
    if metrics.empty:
        return pd.DataFrame(columns=["env_steps", *CURVE_METRICS])
    chunks = np.array_split(np.arange(len(metrics)), min(CURVE_POINTS, len(metrics)))
    rows = []
    for idx in chunks:
        part = metrics.iloc[idx]
        rows.append({"env_steps": int(part["env_steps"].iloc[-1]), **{k: part[k].mean() for k in CURVE_METRICS}})
    return pd.DataFrame(rows)


def collect(root: Path, hashes: set[str] | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The summary (one row per complete run and scored limit) and the long curves table of the runs under ``root``.

    With ``hashes``, only the runs of those config hashes.

    Raises:
        ValueError: if two runs of different configs claim the same (task, limit, label, seed).
    """
    return collect_runs(root, hashes)[:2]


def collect_runs(
    root: Path, hashes: set[str] | None = None, expected: list[Path] | None = None
) -> tuple[pd.DataFrame, pd.DataFrame, list[dict[str, str]]]:
    """`collect`, and the runs left out of the tables (`left_out`, plus complete runs whose metrics do not parse).

    Raises:
        ValueError: if two runs of different configs claim the same (task, limit, label, seed).
    """
    from benchmark import oracle

    skipped = left_out(root, hashes, expected)
    runs = []
    for directory, m in complete_runs(root, hashes):
        try:
            runs.append((m, _metrics(directory / "metrics.csv", m)))
        except (OSError, ValueError) as e:  # pandas' parser errors are ValueErrors
            reason = f"metrics.csv: unreadable ({type(e).__name__}: {e})"
            skipped.append({"run": str(directory.relative_to(root)), "status": "damaged", "reason": reason})
    limits = scored_limits([m for m, _ in runs])
    rows, curves = [], []
    for m, metrics in runs:
        s = m.get("summary") or {}
        steps = metrics["env_steps"].to_numpy(dtype=np.float64)
        estimate = metrics["constraint_estimate"].to_numpy(dtype=np.float64)
        points = _curve_points(metrics).melt(id_vars=["env_steps"], var_name="metric", value_name="value")
        exact_reward = s.get("exact_reward", float("nan"))
        exact_cost = s.get("exact_cost", float("nan"))
        final_constraint = s.get("eval_constraint", float("nan"))
        measured = exact_cost if np.isfinite(exact_cost) else final_constraint
        for limit in [float(m["limit"])] if reads_limit(m) else limits[m["task"]]:
            gap = float("nan")
            if tasks.is_tabular(m["task"]) and np.isfinite(exact_reward):
                ref = oracle.reference(m["task"], limit)
                gap = normalised_gap(ref["optimal_reward"], exact_reward, ref["uniform_reward"])
            rows.append(
                {
                    "task": m["task"],
                    "label": m["label"],
                    "algo": m["algo"],
                    "penalty": m["config"].get("penalty"),
                    "limit": limit,
                    "seed": m["seed"],
                    "final_return": s.get("eval_return", float("nan")),
                    "final_constraint": final_constraint,
                    "final_return_deterministic": s.get("eval_return_deterministic", float("nan")),
                    "final_constraint_deterministic": s.get("eval_constraint_deterministic", float("nan")),
                    "exact_reward": exact_reward,
                    "exact_cost": exact_cost,
                    "gap": gap,
                    "feasible": bool(np.isfinite(measured) and measured <= limit),
                    "final_multiplier": s.get("final_multiplier", float("nan")),
                    "multiplier_drift": relative_drift(steps, metrics, m["label"]),
                    "auc_return": _auc(steps, metrics["ep_return"].to_numpy(dtype=np.float64)),
                    "auc_constraint": _auc(steps, estimate),
                    "steps_to_feasible": steps_to_feasible(steps, estimate, limit),
                    "env_steps": m["env_steps"],
                    "wall_s": m["wall_s"],
                    "eval_episodes": s.get("eval_episodes", 0),
                    "config_hash": m["config_hash"],
                    "commit": m.get("commit"),
                    "dirty": m.get("dirty"),
                }
            )
            curves.append(points.assign(task=m["task"], label=m["label"], limit=limit, seed=m["seed"]))
    summary = pd.DataFrame(rows, columns=SUMMARY_COLUMNS)
    key = ["task", "limit", "label", "seed"]
    clash = summary[summary.duplicated(key, keep=False)]
    if not clash.empty:
        first = clash.iloc[0]
        hashes = ", ".join(clash[(clash[key] == first[key]).all(axis=1)]["config_hash"])
        raise ValueError(
            f"{root}: runs of {first['label']} seed {first['seed']} on {first['task']} at limit {first['limit']:g} "
            f"have different configs ({hashes}); a result set holds one config per method and seed"
        )
    summary = summary.sort_values(["task", "limit", "label", "seed"], kind="stable").reset_index(drop=True)
    curve_table = pd.concat(curves, ignore_index=True)[CURVE_COLUMNS] if curves else pd.DataFrame(columns=CURVE_COLUMNS)
    # A run without metrics rows (do-nothing) melts to an object column, which would make the whole column object
    # and be written at full precision, unlike the same table read back and rewritten: always write floats.
    curve_table["value"] = curve_table["value"].astype(np.float64)
    curve_table = curve_table.sort_values(["task", "limit", "label", "seed", "metric", "env_steps"], kind="stable")
    return summary, curve_table.reset_index(drop=True), sorted(skipped, key=lambda r: r["run"])


def write(root: Path, out: Path) -> tuple[Path, Path]:
    """Write ``summary.csv`` and ``curves.csv`` for the runs under ``root`` into ``out``."""
    summary, curves = collect(root)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(summary, out / "summary.csv")
    write_csv(curves, out / "curves.csv")
    return out / "summary.csv", out / "curves.csv"


def write_csv(frame: pd.DataFrame, path: Path) -> None:
    """Write a table with a fixed float format, so the same data gives the same bytes."""
    frame.to_csv(path, index=False, float_format="%.10g", lineterminator="\n")


def holds_tables(source: Path) -> bool:
    """Whether ``source`` is a committed result folder (``summary.csv`` and no run directories under it)."""
    source = Path(source)
    return (source / "summary.csv").exists() and next(source.rglob("manifest.json"), None) is None


def read_summary(
    source: Path, hashes: set[str] | None = None, strict: bool = False
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Summary and curves of a result folder: its tables if it holds them (`holds_tables`), else `collect`.

    Tables are checked against the records of the folder's ``provenance.json`` first (`integrity.check_tables`).

    Raises:
        FileNotFoundError: if the folder does not exist or holds neither tables nor complete runs.
        ValueError: if a table is truncated or changed since its report, naming it.
    """
    summary, curves, _ = read_results(source, hashes, strict=strict)
    return summary, curves


def read_provenance(source: Path) -> dict:
    """The ``provenance.json`` of a result folder (empty if it has none).

    Raises:
        ValueError: if it cannot be parsed, naming the file.
    """
    path = Path(source) / "provenance.json"
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        return {}
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: unreadable ({e})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: not a JSON object")
    return data


# Summary columns added after some committed tables were written: their readers check for them (`has_mean_action`,
# `benchmark.integrity.commit_warnings`), so a table without them is still read.
OPTIONAL_COLUMNS = (
    "final_return_deterministic",
    "final_constraint_deterministic",
    "commit",
    "dirty",
    "multiplier_drift",
)


def read_table(path: Path, columns: list[str]) -> pd.DataFrame:
    """A committed table (``summary.csv``, ``curves.csv``) with every one of ``columns``.

    Raises:
        ValueError: naming the file, if it is empty, not UTF-8 text, not CSV or lacks a column.
    """
    try:
        table = pd.read_csv(path)
    except pd.errors.EmptyDataError:
        raise ValueError(f"{path}: empty (no header row); rebuild it from the runs") from None
    except (UnicodeDecodeError, pd.errors.ParserError) as e:
        raise ValueError(
            f"{path}: not a CSV table of UTF-8 text ({type(e).__name__}); rebuild it from the runs"
        ) from None
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise ValueError(f"{path}: no column {', '.join(map(repr, missing))}; rebuild it from the runs")
    return table


def read_results(
    source: Path, hashes: set[str] | None = None, expected: list[Path] | None = None, strict: bool = False
) -> tuple[pd.DataFrame, pd.DataFrame, list[dict[str, str]]]:
    """`read_summary`, and the runs left out of the tables (`collect_runs`; empty for a folder of tables).

    ``strict`` refuses a folder of tables without the records of a ``provenance.json`` to check them against
    (`benchmark.integrity.check_tables`); otherwise that is a warning (`benchmark.integrity.UncheckedTables`).
    """
    from benchmark import integrity

    source = Path(source)
    if source.exists() and not source.is_dir():
        raise FileNotFoundError(f"{source} is a file; give a folder of runs, or one holding summary.csv")
    if not source.is_dir():
        raise FileNotFoundError(f"result folder {source} does not exist")
    if holds_tables(source):
        summary = read_table(source / "summary.csv", [c for c in SUMMARY_COLUMNS if c not in OPTIONAL_COLUMNS])
        curves = source / "curves.csv"
        curve_table = read_table(curves, CURVE_COLUMNS) if curves.exists() else pd.DataFrame()
        integrity.check_tables(source, read_provenance(source), strict)
        return summary, curve_table, []
    summary, curves, skipped = collect_runs(source, hashes, expected)
    if summary.empty:
        hint = ""
        if skipped:
            hint = f" ({len(skipped)} run folders not complete, e.g. {skipped[0]['run']}: {skipped[0]['reason']})"
        raise FileNotFoundError(f"{source} holds no summary.csv and no complete runs{hint}")
    return summary, curves, skipped
