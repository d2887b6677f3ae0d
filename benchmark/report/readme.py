"""``make readme``: the generated blocks of ``README.md`` and ``docs/``, rewritten from committed data.

The README and the docs carry no hand-typed measured value. Their numbers sit in blocks between
``<!-- NAME:begin -->`` and ``<!-- NAME:end -->`` lines, each written here by code:

- ``results`` (README.md): one table per domain, from the committed reports' ``summary.csv`` (checked against
  their ``provenance.json`` first, as ``rcpo-bench report`` does), with the method rows, intervals and marks of
  `benchmark.methods` printed by the report's own formatters (`benchmark.report.tables.interval_text`);
  under each table, the first GIF of the report's gallery (``gallery/gallery.json``, `benchmark.report.gallery`)
  when it has one, captioned from that index;
- ``coverage`` (docs/statistics.md): the simulated coverage of the report's intervals (`benchmark.stats`).

Everything outside the markers is left as it is, so running it twice changes nothing the second time, and a test
rebuilds each block and compares it with the committed text (``tests/test_readme_results.py``).

Usage: ``python -m benchmark.report.readme [--check]`` (``--check``: exit 1 and name the stale blocks, write
nothing).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Callable
from pathlib import Path

import pandas as pd

from benchmark import aggregate, integrity, stats
from benchmark.aggregate import is_tabular
from benchmark.methods import BELOW_DO_NOTHING, MARKS, MethodRow, groups, method_rows
from benchmark.report import gallery, peers
from benchmark.report.assemble import suite_coverage
from benchmark.report.paper import TABLE2
from benchmark.report.tables import interval_text, md_header, md_row

ROOT = Path(__file__).resolve().parents[2]


@dataclasses.dataclass(frozen=True)
class Domain:
    """One table of the README's results block: a committed report folder and how to show it.

    Attributes:
        title: the table's heading.
        folder: the report's folder under ``results/``.
        make: the ``make`` target that reproduces it.
        methods: the method labels shown, in this order (None: every method of the report, in its order).
        by_task: rows are tasks with a column pair per method (else rows are methods with a pair per task and limit).
        reference: with ``by_task``, a published reference set beside each task: its column header and a function of
            the task giving the cell (None when it has none; the column is left out when no task has one).
    """

    title: str
    folder: str
    make: str
    methods: tuple[str, ...] | None = None
    by_task: bool = False
    reference: tuple[str, Callable[[str], str | None]] | None = None


def paper_rcpo(task: str) -> str | None:
    """The paper's RCPO cell of Table 2 for a robot task (``Hopper-Torque-v2`` → ``26 / 1138.5``), None if none."""
    cells = TABLE2.get(task.split("-")[0])
    return "{:g} / {:g}".format(*cells["rcpo"]) if cells else None


def omnisafe_rcpo(task: str) -> str | None:
    """OmniSafe's published RCPO return / episode cost of a velocity task (`benchmark.report.peers`), None if none."""
    m = peers.TASK.fullmatch(task)
    p = peers.PUBLISHED.get(m["robot"], {}).get("RCPO") if m else None
    return f"{p.ret:.2f} / {p.cost:.2f}" if p else None


DOMAINS = (
    Domain("Grid world: the Mars rover (the paper's Section 5.1)", "gridworld", "make reproduce-gridworld"),
    Domain(
        "MuJoCo robots with a torque constraint (the paper's Section 5.2)",
        "mujoco",
        "make reproduce-mujoco SUITE=full",
        methods=("rcpo-centered", "rcpo-lagrangian", "pid-centered", "unconstrained", "do-nothing"),
        by_task=True,
        reference=("paper's RCPO: torque % / reward", paper_rcpo),
    ),
    Domain("Highway driving (RCPO on DQN)", "highway", "make reproduce-highway"),
    Domain("PointMaze with a hazard (gymnasium-robotics)", "pointmaze", "make reproduce-pointmaze"),
    Domain(
        "Safety-Gymnasium's velocity tasks, OmniSafe beside us",
        "velocity",
        "make reproduce-velocity",
        methods=("rcpo", "pid", "unconstrained", *peers.PEERS),
        by_task=True,
        reference=(
            f"OmniSafe's published RCPO ({peers.PUBLISHED_STEPS:,} steps): return / episode cost",
            omnisafe_rcpo,
        ),
    ),
    Domain("The reference of `make compare-ci` (grid world)", "reference", "make reference"),
)


def committed_summary(folder: Path, provenance: dict | None = None) -> pd.DataFrame:
    """A committed report's ``summary.csv``, checked against its ``provenance.json`` records.

    ``provenance`` passes those records when the caller has read them already.

    Raises:
        ValueError: if the table was cut or changed since its report (named by `benchmark.integrity`).
        FileNotFoundError: if the folder has no ``summary.csv``.
    """
    integrity.check_tables(folder, aggregate.read_provenance(folder) if provenance is None else provenance)
    return pd.read_csv(folder / "summary.csv")


def _pair(r: MethodRow | None, tabular: bool) -> list[str]:
    """The two cells of one method at one (task, limit): the constraint with its mark, then return (or gap).

    The second is in bold for the best feasible method of the (task, limit), ↓ when below do-nothing's return.
    """
    if r is None:
        return ["—", "—"]
    score = interval_text(r.gap, percent=True) if tabular and r.gap else interval_text(r.ret)
    if r.below_do_nothing:
        score += f" {BELOW_DO_NOTHING}"
    return [f"{interval_text(r.constraint)} {MARKS[r.mark]}", f"**{score}**" if r.best else score]


def _seed_counts(shown: list[list[MethodRow]]) -> str:
    """The seed counts of the cells: one n for all, or each method's (several when they differ across tasks)."""
    counts: dict[str, set[int]] = {}
    for rows in shown:
        for r in rows:
            counts.setdefault(r.label, set()).add(r.seeds)
    values = set().union(*counts.values())
    if len(values) == 1:
        return f"n = {values.pop()} seeds per cell"
    return "seeds n per method: " + ", ".join(f"{k} {'/'.join(map(str, sorted(v)))}" for k, v in counts.items())


def domain_table(domain: Domain, summary: pd.DataFrame, provenance: dict | None = None) -> list[str]:
    """The Markdown lines of one domain: its heading, a caption computed from its data, the table.

    A report that covers only part of its suite (``provenance``'s ``runs`` below its ``suite_runs``: a sweep still
    under way) is marked interim in the caption, as its REPORT.md is under its title.
    """
    tables = [(task, limit, method_rows(g)) for task, limit, g in groups(summary)]
    keep = domain.methods
    shown = [[r for r in rows if keep is None or r.label in keep] for *_, rows in tables]
    tabular = is_tabular(summary)
    con, score = ("exact J_C", "gap to optimum") if tabular else ("constraint", "return")
    below = any(r.below_do_nothing for rows in shown for r in rows)
    trained = summary.loc[summary["env_steps"] > 0, "env_steps"]
    report = f"results/{domain.folder}/REPORT.md"
    coverage = suite_coverage(provenance or {})
    interim = "**Interim: {} of its suite's {} runs.** ".format(*coverage) if coverage else ""
    caption = (
        f"{interim}[`{report}`]({report}), reproduced by `{domain.make}`: {summary['config_hash'].nunique()} runs, "
        f"{', '.join(f'{b:,}' for b in sorted(trained.unique()))} env steps per trained run, "
        f"{_seed_counts(shown)}; the {'gap' if tabular else 'return'} in bold: the best feasible method (✓, highest "
        f"mean {'exact J_R' if tabular else 'return'}) where it is shown"
        + (f"; {BELOW_DO_NOTHING}: a mean return below do-nothing's." if below else ".")
    )
    lines = [f"### {domain.title}", ""]
    if domain.by_task:
        found = list(dict.fromkeys(r.label for rows in shown for r in rows))
        labels = [m for m in keep if m in found] if keep else found
        name, cell = domain.reference or ("", lambda task: None)
        beside = {task: cell(task) for task, *_ in tables}
        shown_beside = any(v is not None for v in beside.values())
        header = ["task", "α"] + ([name] if shown_beside else [])
        body = []
        for (task, limit, _), rows in zip(tables, shown, strict=True):
            cells = [task, f"{limit:g}"]
            if shown_beside:
                cells.append(beside[task] or "—")
            for label in labels:
                cells += _pair(next((r for r in rows if r.label == label), None), tabular)
            body.append(md_row(cells))
        header += [f"{label}: {name}" for label in labels for name in (con, score)]
    else:
        one_task = len({task for task, *_ in tables}) == 1
        header = ["method"]
        for task, limit, _ in tables:
            where = f"α = {limit:g}" if one_task else f"{task}, α = {limit:g}"
            header += [f"{where}: {con} [95% CI]", f"{where}: {score} [95% CI]"]
        body = []
        for label in dict.fromkeys(r.label for rows in shown for r in rows):
            cells = [label]
            for rows in shown:
                cells += _pair(next((r for r in rows if r.label == label), None), tabular)
            body.append(md_row(cells))
    return [*lines, caption, "", *md_header(header), *body, ""]


def gallery_lines(domain: Domain, root: Path = ROOT) -> list[str]:
    """The first GIF of a committed report's gallery with a caption from its index (none without a gallery)."""
    index = gallery.read_index(root / "results" / domain.folder)
    gifs = index["gifs"] if index else []
    if not gifs:
        return []
    first = gifs[0]
    shown = gallery.panels_text(first["panels"])
    where = f"results/{domain.folder}"
    more = f"; the report's Gallery has all {len(gifs)}" if len(gifs) > 1 else ""
    caption = (
        f"What the final policies do: one evaluation episode of the median seed of {shown} on {first['task']} at "
        f"α = {first['limit']:g} ([`{where}/REPORT.md`]({where}/REPORT.md#gallery){more})."
    )
    return [caption, "", f"![{first['task']}]({where}/{gallery.FOLDER}/{first['file']})", ""]


def results_block(root: Path = ROOT) -> list[str]:
    """The README's results block: one table per domain whose committed report exists, with its gallery's first GIF."""
    lines: list[str] = []
    for domain in DOMAINS:
        folder = root / "results" / domain.folder
        if (folder / "summary.csv").exists():
            provenance = aggregate.read_provenance(folder)
            lines += domain_table(domain, committed_summary(folder, provenance), provenance)
            lines += gallery_lines(domain, root)
    return lines


def coverage_block(root: Path = ROOT) -> list[str]:
    """docs/statistics.md's coverage table, simulated by `benchmark.stats` (seeded, so the same on every run)."""
    return ["`python -m benchmark.stats` prints this table:", "", *stats.coverage_table(), ""]


# (file, block name, builder) for every generated block.
BLOCKS: tuple[tuple[str, str, Callable[[Path], list[str]]], ...] = (
    ("README.md", "results", results_block),
    ("docs/statistics.md", "coverage", coverage_block),
)


def markers(name: str) -> tuple[str, str]:
    """The lines that open and close the block ``name``."""
    return f"<!-- {name}:begin -->", f"<!-- {name}:end -->"


def replace_block(text: str, name: str, body: list[str]) -> str:
    """``text`` with the lines between the markers of block ``name`` replaced by ``body``.

    Raises:
        ValueError: if the markers are missing, repeated or out of order.
    """
    begin, end = markers(name)
    lines = text.split("\n")
    starts, ends = [i for i, x in enumerate(lines) if x == begin], [i for i, x in enumerate(lines) if x == end]
    if len(starts) != 1 or len(ends) != 1 or ends[0] < starts[0]:
        raise ValueError(f"needs one line {begin!r} followed by one line {end!r}")
    return "\n".join([*lines[: starts[0] + 1], "", *body, *lines[ends[0] :]])


def rebuilt(root: Path = ROOT) -> dict[Path, str]:
    """Every file that holds a generated block, with its blocks rebuilt from the committed data."""
    out: dict[Path, str] = {}
    for file, name, build in BLOCKS:
        path = root / file
        text = out.get(path, path.read_text())
        try:
            out[path] = replace_block(text, name, build(root))
        except ValueError as e:
            raise ValueError(f"{file}: block {name!r} {e}") from None
    return out


def main(argv: list[str] | None = None) -> int:
    """Rewrite the generated blocks in place (or, with ``--check``, exit 1 naming each file whose blocks are stale)."""
    parser = argparse.ArgumentParser(prog="python -m benchmark.report.readme", description=__doc__.split("\n")[0])
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 if a block is out of date")
    args = parser.parse_args(argv)
    try:
        files = rebuilt()
    except (ValueError, FileNotFoundError) as e:
        print(f"readme: error: {e}", file=sys.stderr)
        return 2
    stale = [path for path, text in files.items() if path.read_text() != text]
    for path in stale:
        if args.check:
            print(f"{path.relative_to(ROOT)}: generated block out of date (make readme)", file=sys.stderr)
        else:
            path.write_text(files[path])
            print(f"wrote {path.relative_to(ROOT)}")
    return 1 if args.check and stale else 0


if __name__ == "__main__":
    sys.exit(main())
