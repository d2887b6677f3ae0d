"""``REPORT.md`` assembled from a result set: protocol, tables, integrity, figures and the paper's claims.

The tables the report is made from are written beside it, with their row counts and checksums in
``provenance.json``, so the report can be rebuilt from them alone (`write_report` on the report's own folder).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pandas as pd

from benchmark import aggregate, claims, integrity
from benchmark.methods import COST_FLOOR, FEW_SEEDS, method_order
from benchmark.report import gallery, paper, peers, training
from benchmark.report.figures import figures
from benchmark.report.load import FRONTIER_POINTS, ResultSet, load
from benchmark.report.tables import latex_tables, markdown_tables


def protocol(result: ResultSet) -> list[str]:
    """How the numbers were made: seeds, budget, final-value measurement, statistics, provenance."""
    s = result.summary
    seeds = sorted(s["seed"].unique())
    budgets = sorted(s.loc[s["env_steps"] > 0, "env_steps"].unique())  # untrained references train for 0 steps
    episodes = sorted(s["eval_episodes"].unique())
    unique_runs = s.drop_duplicates("config_hash")
    lines = [
        f"- Runs: {len(unique_runs)} ({', '.join(f'{n} {lab}' for lab, n in _counts(unique_runs))}); seeds "
        f"{_span(seeds)}; budget {', '.join(f'{b:,}' for b in budgets)} env steps per run"
        + (" (the untrained reference policies: no training)." if (s["env_steps"] == 0).any() else "."),
        f"- Final values: the final policy in the mode it was trained in (stochastic; greedy in Q for DQN, which "
        f"trains ε-greedy) on {', '.join(str(e) for e in episodes)} fresh evaluation "
        "episodes seeded apart from training, one episode per env copy (return and constraint, MC)."
        + (
            " For tabular tasks also its exact J_R and J_C from the oracle's policy evaluation (no sampling), which "
            "the feasibility columns and marks use; gap = (J_R* − J_R) / (J_R* − J_R(uniform))."
            if s["exact_reward"].notna().any()
            else ""
        )
        + (
            " Learners with a mean action (PPO) are also evaluated with it (deterministic, on the same initial "
            "states); marks and best feasible use the stochastic policy, the one trained and constrained."
            if "final_return_deterministic" in s and s["final_return_deterministic"].notna().any()
            else ""
        ),
        "- Frozen multipliers (fixed, unconstrained) never read α: each run is scored against every limit of its "
        "task. Learned multipliers (rcpo, lagrange) are trained and scored per limit.",
        "- Intervals: mean over the n seeds (column `seeds n`) with a 95% Student-t interval, x̄ ± t(n − 1) · s / √n, "
        "whose simulated coverage on normal data is 0.95 at n = 3, 5 and 10 (docs/statistics.md; a percentile "
        f"bootstrap of 3 seeds is [min, max] and covers about 75%); † marks fewer than {FEW_SEEDS} seeds. A cost is "
        "never negative, so the intervals of a constraint, of Ĵ_C and of λ (and their bands) are cut at "
        f"{COST_FLOOR:g}, which keeps their coverage. Feasible seeds with an exact Clopper-Pearson 95% interval. ✓: "
        "the interval of the mean constraint lies at or below α; "
        "✗: above α; ~: it straddles α. Best feasible: the ✓ method with the highest mean return.",
        "- Claims: differences of means with Welch's interval and test; the tests behind one claim are "
        f"Holm-adjusted together at {claims.SIGNIFICANCE:g}, and each claim says how many it made.",
        "- Training curves: each run's metrics rows (one per multiplier update) averaged in "
        f"{aggregate.CURVE_POINTS} consecutive chunks; bands are 95% Student-t bands over seeds.",
    ]
    p = result.provenance
    if p.get("suite"):
        lines.append(
            f"- Suite `{p['suite']}`: {p['runs']} of its {p['suite_runs']} runs complete"
            + ("." if p["runs"] == p["suite_runs"] else " (the report covers the complete ones only).")
        )
    heads = {"tuning": "Tuning runs (the settings' record", "diagnostics": "Diagnostic runs (they chose no setting"}
    for kind, t in ((k, t) for k in heads for t in p.get(k, [])):
        per_task = "; ".join(
            f"{task} {v['runs']} run{'s' if v['runs'] > 1 else ''} ({_seeds(v['seeds'])})"
            for task, v in t["tasks"].items()
        )
        shared = (
            "none shares a config hash or a (task, seed) with this suite's runs"
            if not (t["shared_hashes"] or t["shared_seeds"])
            else f"{t['shared_hashes']} share a config hash and {t['shared_seeds']} a (task, seed) with this "
            "suite's runs: those results are in-sample"
        )
        # Records written before the per-algorithm counts were kept leave them out: their reports stay as they were.
        if t.get("methods"):
            budget = ", ".join(
                f"{algo} {v['runs']} ({v['tasks']} task{'s' if v['tasks'] > 1 else ''}, {_seeds(v['seeds'])})"
                for algo, v in t["methods"].items()
            )
            budget = f"; runs per method (tasks, seeds): {budget}"
        else:
            budget = ", ".join(f"{algo} {n}" for algo, n in t.get("algorithms", {}).items())
            budget = f"; runs per algorithm: {budget}" if budget else ""
        lines.append(f"- {heads[kind]}, `{t['folder']}`, {t['runs']} runs): {per_task}{budget}; {shared}.")
    if p.get("runs"):
        # Older provenance records have no CPU capabilities: a committed report rebuilt from them stays as it was.
        cpu = f"torch CPU capability {', '.join(p['cpu_capabilities'])}; " if p.get("cpu_capabilities") else ""
        if p.get("seed_schemes"):  # records before it have none: their reports stay as they were
            schemes = " and ".join(map(str, p["seed_schemes"]))
            cpu += f"seed scheme {schemes} (docs/architecture.md, Random streams); "
        lines.append(
            f"- Provenance: commit {', '.join(p['commits'])}; {', '.join(p['platforms'])}; {cpu}Python "
            f"{', '.join(p['python'])}; {p['threads_per_run']} torch thread(s) per run. Runs from {p['first_start']} "
            f"to {p['last_end']} (UTC); the runs' own wall times add up to {p['run_wall_s'] / 3600:.2f} h."
        )
    return lines


def tuning_budget(provenance: dict) -> list[str]:
    """The tuning runs per method summed over every tuning folder of the suite, printed beside the claims.

    A claim that RCPO beats a baseline is only as fair as their tuning was equal: the per-folder counts are in the
    protocol, this is their total per method (`benchmark.report.load.tuning_record`'s ``methods``). Records kept
    before the per-method counts existed give nothing, so their reports stay as they were.
    """
    records = [t for t in provenance.get("tuning", []) if t.get("methods")]
    if not records:
        return []
    totals: dict[str, dict] = {}
    for t in records:
        for algo, v in t["methods"].items():
            total = totals.setdefault(algo, {"runs": 0, "seeds": set()})
            total["runs"] += v["runs"]
            total["seeds"].update(v["seeds"])
    budget = ", ".join(
        f"{algo} {v['runs']} ({_seeds(sorted(v['seeds']))})"
        for algo, v in sorted(totals.items(), key=lambda kv: (-kv[1]["runs"], kv[0]))
    )
    folders = len(records)
    return [
        f"Tuning budget behind these claims: held-out runs per method over the suite's {folders} tuning "
        f"folder{'s' if folders > 1 else ''} (Protocol): {budget}.",
        "",
    ]


def _counts(frame: pd.DataFrame):
    counts = frame["label"].value_counts()
    return [(lab, int(counts[lab])) for lab in sorted(counts.index, key=method_order)]


def _seeds(values) -> str:
    """``seed 100`` or ``seeds 100–102`` (`_span`)."""
    return f"seed{'s' if len(values) > 1 else ''} {_span(values)}"


def _span(values) -> str:
    values = [int(v) for v in values]
    if values == list(range(values[0], values[-1] + 1)) and len(values) > 2:
        return f"{values[0]}–{values[-1]}"
    return ", ".join(map(str, values))


def suite_coverage(provenance: dict) -> tuple[int, int] | None:
    """(complete runs, the suite's runs) when a report covers only part of its suite, else None."""
    runs, total = provenance.get("runs"), provenance.get("suite_runs")
    if not provenance.get("suite") or runs == total:
        return None
    return runs, total


def interim_notice(provenance: dict) -> list[str]:
    """A bold warning under the title when the report covers only part of its suite (a sweep still under way)."""
    coverage = suite_coverage(provenance)
    if coverage is None:
        return []
    runs, total = coverage
    return [
        f"**Interim report: {runs} of the suite's {total} runs are complete.** Every table, claim and figure below "
        "covers those runs only; a method with no complete run is missing from them, and the numbers of one with "
        "fewer seeds than the suite's will change as the rest arrive.",
        "",
    ]


def write_report(
    source: Path,
    out: Path | None = None,
    title: str | None = None,
    frontier_points: int = FRONTIER_POINTS,
    suite: Path | None = None,
    strict: bool = False,
    with_gallery: bool = False,
) -> list[Path]:
    """Build every table, figure and ``REPORT.md`` of a result set into ``out``; returns the files written.

    With ``with_gallery``, also the GIFs of `benchmark.report.gallery` from the run folders (``source``, or its
    ``runs/``); a gallery made before is linked from REPORT.md either way.

    ``out`` defaults to ``source``: run on a committed report folder, this regenerates the report from its tables.
    The row count and SHA-256 of each table written go into ``provenance.json``, so a cut or edited table is
    refused when the report is rebuilt from it (and, with ``strict``, a folder of tables without those records).

    Raises:
        benchmark.store.StoreError: if ``out`` is not a folder that can be written (checked before any work).
    """
    from benchmark.store import check_output_folder

    source = Path(source)
    out = Path(out) if out is not None else source
    if source.is_dir():  # a missing source is named by `load`, not by a folder made for it here
        check_output_folder(out)
    result = load(source, frontier_points, suite, strict)
    title = title or result.provenance.get("title") or "Results"
    result.provenance["title"] = title  # kept, so regenerating the report needs no arguments
    # The tables the report is made from travel with it, so it can be rebuilt from them alone.
    data = [out / "summary.csv", out / "curves.csv", out / "provenance.json"]
    aggregate.write_csv(result.summary, data[0])
    aggregate.write_csv(result.curves, data[1])
    if not result.oracle.empty:
        data.append(out / "oracle.csv")
        aggregate.write_csv(result.oracle, data[-1])
    result.provenance["tables"] = integrity.table_records([data[0], data[1], *data[3:]])
    data[2].write_text(json.dumps(result.provenance, indent=1, sort_keys=True) + "\n")
    # Everything below is drawn from the tables as written (10 significant digits), not from the runs' full
    # precision: otherwise a report built from runs and its regeneration from the tables differ in figure pixels.
    written = {
        name: frame if frame.empty else pd.read_csv(path)
        for name, frame, path in (
            ("summary", result.summary, data[0]),
            ("curves", result.curves, data[1]),
            ("oracle", result.oracle, out / "oracle.csv"),
        )
    }
    result = dataclasses.replace(result, **written)
    md, tex = out / "tables.md", out / "tables.tex"
    tables = markdown_tables(result)
    md.write_text(tables)
    tex.write_text(latex_tables(result))
    figs = figures(result, out / "figures")
    if with_gallery:
        runs = source / "runs" if (source / "runs").is_dir() else None if aggregate.holds_tables(source) else source
        gallery.build(result.summary, runs, out)
    report = [f"# {title}", "", *interim_notice(result.provenance), "## Protocol", "", *protocol(result), ""]
    report += ["## Tables", ""]
    report += [tables, *integrity.report_section(result.summary, result.provenance)]
    beside = paper.side_by_side(result.summary)
    if beside:
        report += ["## The paper's Table 2 beside ours", "", *beside]
    floor_lines = paper.floors(result.summary)
    if floor_lines:
        report += ["## Unconstrained PPO against the floors", "", *floor_lines]
    beside_peers = peers.section(result.summary)
    if beside_peers:
        report += ["## OmniSafe beside ours on the velocity tasks", "", *beside_peers]
    over_training = training.multiplier_table(result.curves, result.summary)
    if over_training:
        report += ["## Learned multipliers over training", "", training.INTRO, "", *over_training, ""]
    report += ["## Figures", ""]
    for f in figs:
        if f.suffix == ".png":
            report += [f"![{f.stem}](figures/{f.name})", ""]
    report += gallery.section(out)
    checked = claims.check(result.summary)
    if checked:
        report += ["## The paper's claims against this data", "", *tuning_budget(result.provenance), *checked]
    report_path = out / "REPORT.md"
    report_path.write_text("\n".join(report).rstrip() + "\n")
    return [*data, md, tex, report_path, *figs]
