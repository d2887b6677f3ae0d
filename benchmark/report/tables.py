"""The report's tables: one per (task, limit), one row per method (`benchmark.methods`), as Markdown and LaTeX.

Each row gives means over seeds with 95% Student-t intervals, the number of seeds n beside them (with a warning below
`benchmark.methods.FEW_SEEDS`) and the feasibility mark from those intervals; the best feasible method is in bold.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from benchmark import stats
from benchmark.aggregate import is_tabular
from benchmark.methods import BELOW_DO_NOTHING, DO_NOTHING, FEW_SEEDS, MARKS, MethodRow, groups, method_rows
from benchmark.report.load import ResultSet

DO_NOTHING_NOTE = (
    f"{BELOW_DO_NOTHING} the mean return is below that of {DO_NOTHING}, the zero action on every step (evaluated the "
    "same way): training did worse than doing nothing."
)
FEW_SEEDS_NOTE = (
    f"† fewer than {FEW_SEEDS} seeds: the t-interval is wide and its coverage rests on near-normal values across "
    "seeds (docs/statistics.md); read ~ as unknown, not as borderline."
)


def interval_text(i: stats.Interval, percent: bool = False) -> str:
    """An interval as the report prints it (`stats.interval_text`): 4 significant digits, or in % to 2 decimals."""
    if percent:
        return stats.interval_text(i, ".2f", 100.0, "%")
    return stats.interval_text(i)


def md_row(cells) -> str:
    """One Markdown table row."""
    return "| " + " | ".join(cells) + " |"


def md_header(header: list[str]) -> list[str]:
    """A Markdown table's header row and its rule."""
    return [md_row(header), "|" + "---|" * len(header)]


def _header(tabular: bool, deterministic: bool = False) -> list[str]:
    cols = ["method", "seeds n"]
    if tabular:
        cols += ["exact J_R [95% CI]", "exact J_C [95% CI]", "gap to optimum [95% CI]"]
    cols += ["return (MC) [95% CI]", "constraint (MC) [95% CI]", "feasible seeds [95% CI]", "feasible"]
    if deterministic:
        cols += ["return, mean action [95% CI]", "constraint, mean action [95% CI]", "feasible, mean action"]
    return cols


def _with_mean_action(rows: list[MethodRow]) -> bool:
    """Whether a table gets the mean-action columns: some row has them (an untrained script has none: "—")."""
    return any(r.det_return is not None for r in rows)


def _cells(r: MethodRow, tabular: bool, deterministic: bool = False) -> list[str]:
    cells = [r.label, f"{r.seeds}{'†' if r.seeds < FEW_SEEDS else ''}"]
    if tabular:
        cells += [
            interval_text(r.ret),
            interval_text(r.constraint),
            interval_text(r.gap, percent=True) if r.gap else "-",
        ]
    rate = r.feasible_rate
    cells += [
        interval_text(r.mc_return) + (f" {BELOW_DO_NOTHING}" if r.below_do_nothing else ""),
        interval_text(r.mc_constraint),
        f"{r.feasible}/{r.seeds} [{rate.low:.2f}, {rate.high:.2f}]",
        MARKS[r.mark],
    ]
    if r.det_return is not None:
        below = f" {BELOW_DO_NOTHING}" if r.det_below_do_nothing else ""
        cells += [interval_text(r.det_return) + below, interval_text(r.det_constraint), MARKS[r.det_mark]]
    elif deterministic:
        cells += ["—"] * 3
    return cells


def _optimum_line(oracle: pd.DataFrame, task: str, limit: float) -> str | None:
    ref = oracle[(oracle["task"] == task) & (oracle["kind"] == "limit") & np.isclose(oracle["limit"], limit)]
    if ref.empty:
        return None
    o = ref.iloc[0]
    return (
        f"Exact optimum J_R* = {o['optimal_reward']:.4f} (J_C* = {o['optimal_cost']:.4f}, λ* = "
        f"{o['optimal_multiplier']:.4f}); unconstrained optimum J_R = {o['unconstrained_reward']:.4f} (J_C = "
        f"{o['unconstrained_cost']:.4f}); uniform random policy J_R = {o['uniform_reward']:.4f}."
    )


def markdown_tables(result: ResultSet) -> str:
    """One Markdown table per (task, limit); the best feasible method in bold."""
    out = []
    for task, limit, g in groups(result.summary):
        tabular = is_tabular(g)
        out += [f"### {task}, α = {limit:g}", ""]
        line = _optimum_line(result.oracle, task, limit)
        if line:
            out += [line, ""]
        rows = method_rows(g)
        deterministic = _with_mean_action(rows)
        out += md_header(_header(tabular, deterministic))
        for r in rows:
            cells = _cells(r, tabular, deterministic)
            if r.best:
                cells[0] = f"**{cells[0]}** (best feasible)"
            out.append(md_row(cells))
        out.append("")
        if _few_seeds(g):
            out += [FEW_SEEDS_NOTE, ""]
        # The legend of ↓ only where some row carries it.
        if any(r.below_do_nothing or r.det_below_do_nothing for r in rows):
            out += [DO_NOTHING_NOTE, ""]
    return "\n".join(out)


def _few_seeds(group: pd.DataFrame) -> bool:
    return bool((group.groupby("label")["seed"].count() < FEW_SEEDS).any())


def _tex(text: str) -> str:
    for a, b in (
        ("%", r"\%"),
        ("_", r"\_"),
        ("α", r"$\alpha$"),
        ("λ", r"$\lambda$"),
        ("✓", r"\checkmark"),
        ("↓", r"$\downarrow$"),
    ):
        text = text.replace(a, b)
    return text.replace("✗", r"$\times$").replace("~", r"$\sim$").replace("†", r"$^\dagger$")


def latex_tables(result: ResultSet) -> str:
    """The same tables as LaTeX ``tabular`` environments (booktabs), one per (task, limit)."""
    out = ["% Generated by `rcpo-bench report`; needs \\usepackage{booktabs,amssymb}.", ""]
    for task, limit, g in groups(result.summary):
        tabular = is_tabular(g)
        rows = method_rows(g)
        deterministic = _with_mean_action(rows)
        header = [h.replace("[95% CI]", "").strip() for h in _header(tabular, deterministic)]
        few = " " + _tex(FEW_SEEDS_NOTE.split(":")[0]) + "." if _few_seeds(g) else ""
        out += [
            r"\begin{table}[ht]",
            r"\centering\small",
            rf"\caption{{{_tex(task)}, $\alpha = {limit:g}$: mean over n seeds [95\% Student-t CI].{few}}}",
            r"\begin{tabular}{" + "l" * len(header) + "}",
            r"\toprule",
            " & ".join(_tex(h) for h in header) + r" \\",
            r"\midrule",
        ]
        for r in rows:
            cells = [_tex(c) for c in _cells(r, tabular, deterministic)]
            if r.best:
                cells[0] = rf"\textbf{{{cells[0]}}}"
            out.append(" & ".join(cells) + r" \\")
        out += [r"\bottomrule", r"\end{tabular}", r"\end{table}", ""]
    return "\n".join(out)
