"""Reports: table statistics and marks by hand, the n < 5 warning, byte-for-byte output (claims: test_claims.py)."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from benchmark import stats
from benchmark.aggregate import CURVE_COLUMNS, SUMMARY_COLUMNS, drift, settled, write_csv
from benchmark.methods import method_rows
from benchmark.report import FEW_SEEDS_NOTE, axis_showing, latex_tables, load, markdown_tables, write_report

TASK = "Toy-Synthetic-v0"  # not a registered task: the report works from the tables alone


def summary_rows(label, limit, returns, constraints, steps_to_feasible=None, algo=None):
    rows = []
    for seed, (r, c) in enumerate(zip(returns, constraints, strict=True)):
        rows.append(
            {
                "task": TASK,
                "label": label,
                "algo": algo or label.split("-")[0],
                "limit": limit,
                "seed": seed,
                "final_return": r,
                "final_constraint": c,
                "exact_reward": np.nan,
                "exact_cost": np.nan,
                "gap": np.nan,
                "feasible": c <= limit,
                "final_multiplier": 0.0,
                "auc_return": r,
                "auc_constraint": c,
                "steps_to_feasible": np.nan if steps_to_feasible is None else steps_to_feasible[seed],
                "env_steps": 1000,
                "wall_s": 1.0,
                "eval_episodes": 10,
                "config_hash": f"{label}{limit}{seed}",
                "commit": "abc",
                "dirty": False,
            }
        )
    return rows


def toy_summary() -> pd.DataFrame:
    """Two limits; RCPO feasible and faster with less spread than Lagrange; each fixed penalty fits one limit."""
    rows = []
    for limit, safe_fixed in ((0.1, "fixed-10"), (0.5, "fixed-1")):
        rows += summary_rows(
            "rcpo",
            limit,
            [1.0, 1.01, 0.99, 1.0, 1.02],
            [0.8 * limit] * 4 + [0.7 * limit],
            steps_to_feasible=[100, 110, 90, 100, 105],
        )
        rows += summary_rows(
            "lagrange",
            limit,
            [0.5, 1.5, 0.2, 1.8, 1.0],
            [0.5 * limit] * 5,
            steps_to_feasible=[600, 900, np.nan, 700, 800],
        )
        # fixed-1: constraint 0.3, so feasible at 0.5 only; fixed-10: feasible everywhere but poor return at 0.5.
        rows += summary_rows("fixed-1", limit, [1.0, 1.01, 0.99, 1.0, 1.0], [0.3, 0.31, 0.29, 0.3, 0.3])
        ret10 = [1.0, 1.0, 1.01, 0.99, 1.0] if safe_fixed == "fixed-10" else [0.2, 0.21, 0.19, 0.2, 0.2]
        rows += summary_rows("fixed-10", limit, ret10, [0.05] * 5)
    return pd.DataFrame(rows, columns=SUMMARY_COLUMNS)


def toy_curves(summary: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for _, r in summary.iterrows():
        for step in (500, 1000):
            for metric in ("ep_return", "ep_cost", "multiplier", "constraint_estimate"):
                value = r["final_return"] * step / 1000
                rows.append(
                    {
                        "task": TASK,
                        "label": r["label"],
                        "limit": r["limit"],
                        "seed": r["seed"],
                        "env_steps": step,
                        "metric": metric,
                        "value": value,
                    }
                )
    return pd.DataFrame(rows, columns=CURVE_COLUMNS)


@pytest.fixture
def toy_dir(tmp_path):
    s = toy_summary()
    d = tmp_path / "toy"
    d.mkdir()
    write_csv(s, d / "summary.csv")
    write_csv(toy_curves(s), d / "curves.csv")
    return d


def test_method_rows_marks_and_intervals():
    s = toy_summary()
    rows = {r.label: r for r in method_rows(s[s["limit"] == 0.1])}
    assert rows["rcpo"].mark == "feasible" and rows["fixed-1"].mark == "infeasible"
    assert rows["rcpo"].ret.estimate == pytest.approx(np.mean([1.0, 1.01, 0.99, 1.0, 1.02]))
    assert rows["rcpo"].ret == stats.mean_ci([1.0, 1.01, 0.99, 1.0, 1.02])
    assert rows["fixed-1"].feasible == 0 and rows["fixed-1"].feasible_rate == stats.binomial_ci(0, 5)
    # Best feasible = the ✓ method with the highest mean return: rcpo (1.004) over fixed-10 (1.0) and lagrange (1.0).
    assert [r.label for r in rows.values() if r.best] == ["rcpo"]
    straddle = pd.DataFrame(summary_rows("rcpo", 0.1, [1.0, 1.0, 1.0], [0.05, 0.15, 0.1]), columns=SUMMARY_COLUMNS)
    assert method_rows(straddle)[0].mark == "unclear"
    # Three seeds at 0.06-0.08 under α = 0.1 are all feasible, and so is their t-interval; with 0.05-0.09 it is not:
    # the interval reaches 0.1197 (a percentile bootstrap would have said [0.05, 0.09], ✓).
    close = pd.DataFrame(summary_rows("rcpo", 0.1, [1.0] * 3, [0.06, 0.07, 0.08]), columns=SUMMARY_COLUMNS)
    assert method_rows(close)[0].mark == "feasible"
    spread = pd.DataFrame(summary_rows("rcpo", 0.1, [1.0] * 3, [0.05, 0.07, 0.09]), columns=SUMMARY_COLUMNS)
    assert method_rows(spread)[0].mark == "unclear" and method_rows(spread)[0].constraint.high > 0.1


@pytest.mark.e2e
def test_report_files_are_byte_for_byte_reproducible(toy_dir, tmp_path):
    files = write_report(toy_dir, tmp_path / "a", title="Toy")
    again = write_report(toy_dir, tmp_path / "b", title="Toy")
    names = sorted(f.relative_to(tmp_path / "a") for f in files)
    assert {f.suffix for f in files} >= {".csv", ".json", ".md", ".tex", ".png", ".pdf"}
    for name in names:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    # Regenerating in place from the written tables (the committed-report case, title kept) gives the same bytes.
    before = {n: (tmp_path / "a" / n).read_bytes() for n in names}
    write_report(tmp_path / "a")
    assert (tmp_path / "a" / "REPORT.md").read_text().startswith("# Toy\n")
    assert {n: (tmp_path / "a" / n).read_bytes() for n in names} == before
    assert len(again) == len(files)


@pytest.mark.e2e
def test_report_from_full_precision_data_equals_its_regeneration(tmp_path):
    # Runs carry more digits than the written tables (10 significant); figures must not depend on the extra ones.
    s = toy_summary()
    s["final_constraint"] += 1e-12 * np.arange(len(s))
    d = tmp_path / "full"
    d.mkdir()
    s.to_csv(d / "summary.csv", index=False)  # pandas' lossless repr, like the in-memory aggregate of runs
    write_csv(toy_curves(s), d / "curves.csv")
    files = write_report(d, tmp_path / "a", title="Toy")
    before = {f: f.read_bytes() for f in files}
    write_report(tmp_path / "a")
    assert {f: f.read_bytes() for f in files} == before


def test_tables_mark_the_best_feasible_method(toy_dir):
    result = load(toy_dir)
    md = markdown_tables(result)
    assert "| **rcpo** (best feasible) | 5 |" in md and "| fixed-1 | 5 |" in md
    assert "✗" in md and "✓" in md
    assert "†" not in md  # five seeds: no warning
    tex = latex_tables(result)
    assert r"\textbf{rcpo}" in tex and r"\checkmark" in tex and r"$\times$" in tex and r"\toprule" in tex


def robots_summary() -> pd.DataFrame:
    """Two tasks, one limit each, with mean-action columns: fixed-1 fits task A only, fixed-10 task B only."""
    frames = []
    for task, limit, good, bad in (("Toy-A-v0", 0.4, "fixed-1", "fixed-10"), ("Toy-B-v0", 0.4, "fixed-10", "fixed-1")):
        rows = summary_rows("rcpo", limit, [10.0, 10.2, 9.9], [0.35, 0.38, 0.36])
        rows += summary_rows(good, limit, [11.0, 11.1, 10.9], [0.30, 0.31, 0.29])  # feasible, better than RCPO
        rows += summary_rows(
            bad,
            limit,
            [2.0, 2.1, 1.9] if bad == "fixed-10" else [12.0, 12.1, 11.9],
            [0.05, 0.06, 0.05] if bad == "fixed-10" else [0.8, 0.82, 0.79],
        )
        frame = pd.DataFrame(rows, columns=SUMMARY_COLUMNS).assign(task=task)
        frames.append(frame)
    s = pd.concat(frames, ignore_index=True)
    s["final_return_deterministic"] = s["final_return"] + 1.0
    s["final_constraint_deterministic"] = s["final_constraint"] * 0.7  # costs are never negative
    s["config_hash"] = s["task"] + s["config_hash"]
    return s


def test_mean_action_columns_and_the_few_seeds_warning(tmp_path):
    d = tmp_path / "robots"
    d.mkdir()
    s = robots_summary()
    write_csv(s, d / "summary.csv")
    write_csv(toy_curves(s).assign(task=np.repeat(s["task"].to_numpy(), 8)), d / "curves.csv")
    result = load(d)
    rows = {r.label: r for r in method_rows(s[s["task"] == "Toy-A-v0"])}
    assert rows["rcpo"].det_return == stats.mean_ci([11.0, 11.2, 10.9])
    assert rows["fixed-10"].det_mark == "feasible" and rows["fixed-1"].det_mark == "feasible"
    md = markdown_tables(result)
    assert (
        "| method | seeds n | return (MC) [95% CI] | constraint (MC) [95% CI] | feasible seeds [95% CI] | feasible | "
        "return, mean action [95% CI] | constraint, mean action [95% CI] | feasible, mean action |" in md
    )
    # Three seeds per method: every row warns, and each table says why once.
    rows_md = [line for line in md.splitlines() if line.startswith("| ") and "---" not in line and "method" not in line]
    assert rows_md and all(line.split(" | ")[1] == "3†" for line in rows_md)
    assert md.count(FEW_SEEDS_NOTE) == 2 and r"$^\dagger$" in latex_tables(result)
    # A result set without the columns (older committed reports) has no mean-action columns.
    assert "mean action" not in markdown_tables(load(toy_dir_from(tmp_path)))
    # An untrained script beside them has no mean action: its row keeps the header's width with "—".
    scripted = pd.DataFrame(summary_rows("scripted-detour", 0.4, [5.0] * 3, [0.0] * 3), columns=SUMMARY_COLUMNS)
    mixed = pd.concat([s, scripted.assign(task="Toy-A-v0", config_hash=lambda f: "A" + f.config_hash)])
    e = tmp_path / "mixed"
    e.mkdir()
    write_csv(mixed, e / "summary.csv")
    write_csv(toy_curves(s).assign(task=np.repeat(s["task"].to_numpy(), 8)), e / "curves.csv")
    table_a = markdown_tables(load(e)).split("### Toy-B-v0")[0]
    widths = {line.count(" | ") for line in table_a.splitlines() if line.startswith("| ")}
    assert len(widths) == 1 and "| scripted-detour | 3† |" in table_a and table_a.count("| — | — | — |") == 1


def toy_dir_from(tmp_path):
    d = tmp_path / "old"
    d.mkdir()
    write_csv(
        toy_summary().drop(columns=["final_return_deterministic", "final_constraint_deterministic"]), d / "summary.csv"
    )
    return d


def test_axis_showing_keeps_the_limit_on_the_plot():
    assert axis_showing(0.2, 0.6, 0.4) == (0.2, 0.6)  # already inside: unchanged
    # All methods at 0.85-0.9, α = 0.45: span 0.45, pad 0.0225 below α.
    assert axis_showing(0.85, 0.9, 0.45) == pytest.approx((0.4275, 0.9))
    assert axis_showing(0.1, 0.2, 0.3) == pytest.approx((0.1, 0.31))
    assert axis_showing(0.01, 0.1, 1.0, logscale=True) == pytest.approx((0.01, 1.2))


def test_methods_below_the_do_nothing_policy_are_marked(tmp_path):
    from benchmark.aggregate import SUMMARY_COLUMNS
    from benchmark.methods import BELOW_DO_NOTHING, method_rows

    rows = summary_rows("do-nothing", 0.25, [995.0] * 5, [0.0] * 5, algo="do-nothing")
    rows += summary_rows("rcpo", 0.25, [177.0, 180.0, 170.0, 175.0, 176.0], [0.2] * 5)
    rows += summary_rows("unconstrained", 0.25, [1300.0, 1290.0, 1310.0, 1305.0, 1295.0], [0.6] * 5)
    group = pd.DataFrame(rows, columns=SUMMARY_COLUMNS)
    by_label = {r.label: r for r in method_rows(group)}
    assert by_label["rcpo"].below_do_nothing and not by_label["unconstrained"].below_do_nothing
    assert not by_label["do-nothing"].below_do_nothing
    assert by_label["do-nothing"].best, "doing nothing is feasible, and here the best feasible method"
    from benchmark.report import markdown_tables

    class Result:  # the two fields markdown_tables reads
        summary = group
        oracle = pd.DataFrame(columns=["task", "kind", "limit"])

    text = markdown_tables(Result())
    rcpo_line = next(line for line in text.splitlines() if line.startswith("| rcpo"))
    assert BELOW_DO_NOTHING in rcpo_line and "training did worse than doing nothing" in text
    Result.summary = group[group["label"] != "rcpo"]  # nothing below doing nothing: no legend for ↓
    assert "training did worse than doing nothing" not in markdown_tables(Result())


def test_curves_figure_adds_episode_lengths_when_the_curves_have_them(toy_dir, tmp_path):
    """A fourth row of panels (episode length over training) only where the curves carry ``ep_length``."""
    import matplotlib.image

    curves = pd.read_csv(toy_dir / "curves.csv")
    lengths = curves[curves["metric"] == "ep_return"].assign(metric="ep_length", value=30.0)
    with_lengths = tmp_path / "lengths"
    with_lengths.mkdir()
    write_csv(pd.read_csv(toy_dir / "summary.csv"), with_lengths / "summary.csv")
    write_csv(pd.concat([curves, lengths], ignore_index=True), with_lengths / "curves.csv")
    heights = []
    for d in (toy_dir, with_lengths):
        write_report(d, title="Toy")
        heights.append(matplotlib.image.imread(d / "figures" / f"curves-{TASK}.png").shape[0])
    assert heights[1] == pytest.approx(heights[0] * (8.4 + 2.8) / 8.4, rel=0.01)


def test_multiplier_table_by_hand():
    """λ's peak, its step, λ / Ĵ_C / return at the end and episode lengths, from two seeds' curves, by hand."""
    from benchmark.report.training import multiplier_table

    steps = (100, 200, 300)
    per_seed = {  # seed: metric -> values at the three steps
        0: {
            "multiplier": (1.0, 4.0, 2.0),
            "constraint_estimate": (0.5, 0.3, 0.2),
            "ep_return": (1.0, 2.0, 3.0),
            "ep_length": (50, 10, 40),
        },
        1: {
            "multiplier": (2.0, 3.0, 6.0),
            "constraint_estimate": (0.6, 0.4, 0.3),
            "ep_return": (0.0, 1.0, 5.0),
            "ep_length": (30, 20, 60),
        },
    }
    rows = [
        {"task": TASK, "label": label, "limit": 0.25, "seed": seed, "env_steps": step, "metric": m, "value": v[i]}
        for label in ("rcpo", "fixed-1")  # a frozen λ has no row: nothing was learned
        for seed, metrics in per_seed.items()
        for m, v in metrics.items()
        for i, step in enumerate(steps)
    ]
    lines = multiplier_table(pd.DataFrame(rows, columns=CURVE_COLUMNS))
    assert len(lines) == 3 and lines[1].count("---") == 10
    cells = [c.strip() for c in lines[2].strip("|").split("|")]
    t = stats.mean_ci([2.0, 6.0])  # λ final
    j = stats.mean_ci([0.2, 0.3])
    r = stats.mean_ci([3.0, 5.0])
    assert cells[:6] == [TASK, "0.25", "rcpo", "2", "5", "250"]  # peaks 4 (step 200) and 6 (step 300)
    # λ and Ĵ_C are never negative: their intervals, which reach below 0 here, are cut at 0 (the return's is not).
    assert cells[6] == f"4 [0, {t.high:.4g}]" and t.low < 0 < 8 < t.high
    assert cells[7] == f"0.25 [0, {j.high:.4g}]" and j.low < 0
    assert r.low < 0
    assert cells[8] == f"4 [{r.low:.4g}, {r.high:.4g}]"
    assert cells[9] == "40 → 15 → 50"  # first (50, 30), shortest (10, 20), final (40, 60)
    assert multiplier_table(pd.DataFrame([r for r in rows if r["label"] != "rcpo"], columns=CURVE_COLUMNS)) == []
    # With the summary's drift column: seed 0 drifted 3% of its λ (settled), seed 1 -20% (not): 1/2 settled.
    summary = pd.DataFrame(
        [
            {"task": TASK, "limit": 0.25, "label": "rcpo", "seed": s, "multiplier_drift": d}
            for s, d in ((0, 0.03), (1, -0.2))
        ]
    )
    with_drift = multiplier_table(pd.DataFrame(rows, columns=CURVE_COLUMNS), summary)
    assert with_drift[0].count("|") == 12 and with_drift[2].rstrip(" |").endswith("1/2")
    assert with_drift[3] == "" and "±5%" in with_drift[4]  # the rule under the table, from its constants


def test_relative_drift_by_hand():
    # λ = 5 + 0.001·t on 100 rows 10 apart: the last quarter (t ≥ 742.5, rows 750..990) drifts 0.001 · 240 = 0.24
    # around a mean of 5.87: 0.0409 of it, inside 5%; a frozen multiplier has no drift; λ at 0 throughout drifts 0.
    from benchmark.aggregate import relative_drift

    steps = np.arange(100.0) * 10
    rising = pd.DataFrame({"multiplier": 5 + 0.001 * steps})
    assert relative_drift(steps, rising, "rcpo") == pytest.approx(0.24 / 5.87)
    assert np.isnan(relative_drift(steps, rising, "fixed-1"))
    assert relative_drift(steps, pd.DataFrame({"multiplier": np.zeros(100)}), "rcpo") == 0.0


def test_multiplier_table_marks_a_task_without_episode_lengths():
    """In a report mixing tasks that log episode lengths and tasks that do not, the latter's length cell is —."""
    from benchmark.report.training import multiplier_table

    rows = [
        {"task": task, "label": "rcpo", "limit": 0.1, "seed": 0, "env_steps": step, "metric": m, "value": 1.0}
        for task in ("A-v0", "B-v0")
        for step in (1, 2)
        for m in ("multiplier", "constraint_estimate", "ep_return", *(("ep_length",) if task == "A-v0" else ()))
    ]
    lines = multiplier_table(pd.DataFrame(rows, columns=CURVE_COLUMNS))
    assert [line.rsplit("|", 2)[1].strip() for line in lines[2:]] == ["1 → 1 → 1", "—"]


def test_settled_by_hand():
    steps = np.arange(0, 1000, 10)  # the last quarter: steps ≥ 742.5, 25 rows (750-990), a span of 240 steps
    assert settled(steps, np.full(100, 5.0))
    assert settled(steps, 5 + 0.001 * steps)  # drift 0.001 · 240 = 0.24 ≤ 0.05 · 5.87 = 0.29
    assert not settled(steps, 5 + 0.002 * steps)  # drift 0.48 > 0.05 · 6.74 = 0.34
    assert settled(steps, np.zeros(100)) and not settled(steps[:2], np.ones(2))
    rising_tail = np.where(steps < 750, 5.0, 5.0 + 0.01 * (steps - 750))  # flat, then up 2.4 in the last quarter
    assert not settled(steps, rising_tail)
    change, mean = drift(steps, 5 + 0.001 * steps)
    assert change == pytest.approx(0.24) and mean == pytest.approx(5 + 0.001 * 870)  # the tail's mean step: 870


def test_the_committed_settling_study_regenerates(monkeypatch):
    from benchmark.report import settle

    root = Path(__file__).resolve().parent.parent
    monkeypatch.chdir(root)  # the table names the folder as make report-settle gives it
    committed = root / "results" / "highway-settle" / "settle.md"
    assert committed.is_file(), "make report-settle writes it"
    assert settle.table(Path("results/highway-settle/runs")) == committed.read_text(encoding="utf-8")


def test_the_settling_table_leaves_out_untrained_runs():
    # The speed calibration's runs hold the scripted drivers (an empty metrics.csv: nothing trained, no λ to judge).
    from benchmark.report import settle

    runs = Path(__file__).resolve().parent.parent / "results" / "highway-tune-speed" / "runs"
    found = settle.rows(runs)
    labels = {r["label"] for r in found}
    assert found and not any(label.startswith("scripted") for label in labels)
    assert labels == {"rcpo-centered", "unconstrained"}


def test_the_tuning_budget_sums_each_method_over_every_tuning_folder():
    """Two tuning folders' per-method counts, added by hand: rcpo 21 + 14, fixed 4 + 36 (the highway record)."""
    from benchmark.report.assemble import tuning_budget

    def record(methods):
        return {"methods": {a: {"runs": n, "tasks": 1, "seeds": seeds} for a, (n, seeds) in methods.items()}}

    provenance = {
        "tuning": [
            record({"rcpo": (21, [100, 101, 102]), "fixed": (4, [100])}),
            record({"rcpo": (14, [100, 101, 102]), "fixed": (36, [100, 101, 102]), "unconstrained": (2, [101])}),
        ]
    }
    line = tuning_budget(provenance)[0]
    assert line.endswith(
        "2 tuning folders (Protocol): fixed 40 (seeds 100–102), rcpo 35 (seeds 100–102), unconstrained 2 (seed 101)."
    )
    assert tuning_budget({"tuning": [{"algorithms": {"rcpo": 3}}]}) == []  # an old record: the report as it was
