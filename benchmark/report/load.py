"""A result set read for a report: its summary and curves, the exact optima of its tabular tasks, its provenance.

A result set is either a folder of run directories (aggregated first, `benchmark.aggregate`) or a folder that
already holds ``summary.csv`` and ``curves.csv`` (a committed reproduction), so a committed report can be
regenerated from its committed data alone.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd

from benchmark import aggregate
from benchmark.aggregate import is_tabular
from benchmark.store import cpu_capability

FRONTIER_POINTS = 30


@dataclasses.dataclass
class ResultSet:
    """The tables a report is made from."""

    summary: pd.DataFrame
    curves: pd.DataFrame
    oracle: pd.DataFrame  # exact optima of tabular tasks: the scored limits and a frontier grid (may be empty)
    provenance: dict


ORACLE_COLUMNS = [
    "task",
    "kind",
    "limit",
    "optimal_reward",
    "optimal_cost",
    "optimal_multiplier",
    "unconstrained_reward",
    "unconstrained_cost",
    "uniform_reward",
]


def oracle_table(summary: pd.DataFrame, frontier_points: int = FRONTIER_POINTS) -> pd.DataFrame:
    """Exact optima of the tabular tasks in ``summary``: at each scored limit, and over a grid of limits (frontier).

    The grid is geometric from 10⁻⁴ of the unconstrained optimum's J_C (or ten times the least achievable J_C, if
    larger) up to the unconstrained optimum's J_C. A grid point the LP solver fails on is left out of the frontier.
    """
    from benchmark import oracle

    rows = []
    for task in sorted(summary["task"].unique()):
        if not is_tabular(summary[summary["task"] == task]):
            continue
        model = oracle.task_model(task)
        low = oracle.least_cost(model)
        high = oracle.reference(task, float(summary["limit"].max()))["unconstrained_cost"]
        grid = np.geomspace(max(10 * low, 1e-4 * high), high, frontier_points) if frontier_points else []
        scored = sorted(summary.loc[summary["task"] == task, "limit"].unique())
        for kind, limits in (("limit", scored), ("frontier", grid)):
            for limit in limits:
                try:
                    ref = oracle.reference(task, float(limit))
                except (oracle.InfeasibleError, RuntimeError):
                    if kind == "limit":
                        raise
                    continue
                rows.append(
                    {"task": task, "kind": kind, "limit": float(limit), **{k: ref[k] for k in ORACLE_COLUMNS[3:]}}
                )
    return pd.DataFrame(rows, columns=ORACLE_COLUMNS)


def provenance(root: Path, hashes: set[str] | None = None) -> dict:
    """Where the runs came from: commits, machines, package versions, run and sweep wall time."""
    manifests = [m for _, m in aggregate.complete_runs(root, hashes)]
    if not manifests:
        return {}
    starts = sorted(m["start_time"] for m in manifests)
    ends = sorted(m["end_time"] for m in manifests)
    return {
        "runs": len(manifests),
        "commits": sorted({f"{m.get('commit')}{' (dirty)' if m.get('dirty') else ''}" for m in manifests}),
        "platforms": sorted({m.get("platform", "?") for m in manifests}),
        # Manifests written before the CPU was recorded count as "unrecorded": their runs' capability is unknown.
        "cpu_capabilities": sorted({cpu_capability(m) or "unrecorded" for m in manifests}),
        "python": sorted({m.get("python", "?") for m in manifests}),
        "threads_per_run": sorted({m.get("threads") for m in manifests}),
        # A config without the key was made before the scheme was recorded: scheme 1 (`tasks.seeding`).
        "seed_schemes": sorted({int(m["config"].get("seed_scheme", 1)) for m in manifests}),
        "packages": manifests[0].get("packages", {}),
        "first_start": starts[0],
        "last_end": ends[-1],
        "run_wall_s": round(sum(float(m["wall_s"]) for m in manifests), 1),
    }


def load(
    source: Path, frontier_points: int = FRONTIER_POINTS, suite: Path | None = None, strict: bool = False
) -> ResultSet:
    """Read a result set: aggregate the run directories under ``source``, or read its ``summary.csv`` and friends.

    With ``suite`` (a suite file), only the runs of that suite (its peers' runs included) are aggregated, and the
    protocol says how many of the suite's runs were complete. ``strict``: see `benchmark.aggregate.read_results`.

    Raises:
        FileNotFoundError: if ``source`` does not exist or holds neither tables nor complete runs.
    """
    source = Path(source)
    if aggregate.holds_tables(source):
        prov = aggregate.read_provenance(source)
        summary, curves = aggregate.read_summary(source, strict=strict)  # checked against the records in ``prov``
        path = source / "oracle.csv"
        oracle = pd.read_csv(path) if path.exists() else oracle_table(summary, frontier_points)
        return ResultSet(summary, curves, oracle, prov)
    # A folder that holds runs and an earlier report (results/highway) is rebuilt with that report's suite and title.
    prior = aggregate.read_provenance(source) if source.is_dir() else {}
    if suite is None and prior.get("suite_file"):
        suite = _repo_path(prior["suite_file"])
    hashes, expected = None, None
    if suite is not None:
        from benchmark.peers import omnisafe
        from benchmark.store import run_dir
        from benchmark.suite import load_suite

        parsed = load_suite(suite)
        # A peer's runs (made by its own runner) are the suite's too: read, and counted, by their folders.
        peer_runs = omnisafe.suite_runs(parsed)
        hashes = {cfg.config_hash for cfg in parsed.runs} | {omnisafe.config_hash(c) for c in peer_runs}
        expected = [run_dir(Path(), cfg) for cfg in parsed.runs] + [omnisafe.run_folder(Path(), c) for c in peer_runs]
    # A report folder keeps its runs in runs/ (results/highway/runs): the suite's run paths are relative to that.
    runs = source / "runs" if (source / "runs").is_dir() else source
    summary, curves, left_out = aggregate.read_results(runs, hashes, expected)
    prov = provenance(runs, hashes)
    if suite is not None:
        suite_runs = len(parsed.runs) + len(peer_runs)
        prov.update(suite=parsed.name, suite_runs=suite_runs, suite_file=_suite_name(Path(suite)))
        if parsed.tuning:
            prov["tuning"] = [tuning_record(folder, parsed.runs) for folder in parsed.tuning]
        if parsed.diagnostics:
            prov["diagnostics"] = [tuning_record(folder, parsed.runs) for folder in parsed.diagnostics]
    if prior.get("title"):
        prov["title"] = prior["title"]
    if left_out:
        prov["left_out"] = left_out
    return ResultSet(summary, curves, oracle_table(summary, frontier_points), prov)


_ROOT = Path(__file__).resolve().parents[2]  # the repository, where suite files live under benchmark/suites/


def tuning_record(folder: str, runs) -> dict:
    """What a suite's tuning runs (complete run folders under ``folder``, relative to the repository) cover.

    Per task, the number of runs and their seeds; per algorithm (``rcpo``, ``fixed``, ...), the number of runs (the
    tuning budget each method got: ``algorithms``) and, in ``methods``, also how many tasks and which seeds they
    covered; and how many of them share a config hash, or a (task, seed), with
    the suite's ``runs`` (both should be 0: tuning on seeds that are never reported).

    Raises:
        FileNotFoundError: if the folder does not exist or holds no complete run.
    """
    from benchmark.store import scan

    path = _repo_path(folder)
    manifests = [st.manifest for st in scan(path) if st.manifest and st.manifest.get("status") == "complete"]
    if not manifests:
        raise FileNotFoundError(f"tuning folder {folder} ({path}) holds no complete run")
    tasks: dict[str, dict] = {}
    algorithms: dict[str, int] = {}
    methods: dict[str, dict] = {}
    for m in manifests:
        t = tasks.setdefault(m["task"], {"runs": 0, "seeds": set()})
        t["runs"] += 1
        t["seeds"].add(int(m["seed"]))
        algorithms[m["algo"]] = algorithms.get(m["algo"], 0) + 1
        method = methods.setdefault(m["algo"], {"runs": 0, "tasks": set(), "seeds": set()})
        method["runs"] += 1
        method["tasks"].add(m["task"])
        method["seeds"].add(int(m["seed"]))
    reported_hashes = {cfg.config_hash for cfg in runs}
    reported_seeds = {(cfg.task, cfg.seed) for cfg in runs}
    return {
        "folder": folder,
        "runs": len(manifests),
        "tasks": {k: {"runs": v["runs"], "seeds": sorted(v["seeds"])} for k, v in sorted(tasks.items())},
        "algorithms": dict(sorted(algorithms.items())),
        "methods": {
            k: {"runs": v["runs"], "tasks": len(v["tasks"]), "seeds": sorted(v["seeds"])}
            for k, v in sorted(methods.items())
        },
        "shared_hashes": sum(m["config_hash"] in reported_hashes for m in manifests),
        "shared_seeds": sum((m["task"], int(m["seed"])) in reported_seeds for m in manifests),
    }


def _suite_name(path: Path) -> str:
    """The suite file as recorded in ``provenance.json``: relative to the repository when inside it."""
    try:
        return str(path.resolve().relative_to(_ROOT))
    except ValueError:
        return str(path)


def _repo_path(recorded: str) -> Path:
    """A recorded path (a suite file, a tuning folder), relative to the repository unless absolute."""
    path = Path(recorded)
    return path if path.is_absolute() else _ROOT / path
