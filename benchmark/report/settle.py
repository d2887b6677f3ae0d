"""The settling study: has λ settled by the end of each run, by the stopping rule written before the runs?

``python -m benchmark.report.settle RUNS --out FILE.md`` reads every complete run under ``RUNS`` (a suite's run
folder, e.g. ``results/highway-settle/runs``) and writes one table row per run from its own ``metrics.csv`` rows (not
the report's chunked curves, so the rule sees what it was written for): λ at the end, λ's drift over the last
quarter of the run's steps as a percentage of its mean there, whether that is within the rule's tolerance
(`benchmark.aggregate.settled`), the training estimate Ĵ_C over that quarter (its mean over the rows) and the
final policy's evaluation (``summary`` of the manifest: return and constraint). A row per method then counts the
settled seeds. ``make report-settle`` rebuilds ``results/highway-settle/settle.md`` from the committed runs; a test
checks that it regenerates byte for byte.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

from benchmark.aggregate import SETTLE_FRACTION, SETTLE_TOLERANCE, drift, settled, tail_start
from benchmark.methods import method_order
from benchmark.report.tables import md_header, md_row


def rows(runs: Path) -> list[dict]:
    """One dict per complete trained run under ``runs`` (sorted by method, then seed).

    Untrained runs (a scripted driver, do-nothing: an empty ``metrics.csv``) have no λ to judge and are left out.
    """
    from benchmark.store import scan

    out = []
    for state in scan(Path(runs)):
        m = state.manifest
        path = state.directory / "metrics.csv"
        if state.status != "complete" or m is None or path.stat().st_size == 0:
            continue
        metrics = pd.read_csv(path)
        steps, lam = metrics["env_steps"].to_numpy(), metrics["multiplier"].to_numpy()
        change, mean = drift(steps, lam)
        quarter = metrics[metrics["env_steps"] >= tail_start(steps)]
        summary = m.get("summary") or {}
        out.append(
            {
                "task": m["task"],
                "label": m["label"],
                "seed": int(m["seed"]),
                "steps": int(m["env_steps"]),
                "final": float(lam[-1]),
                "drift_pct": 100 * change / mean if mean else 0.0,
                "settled": settled(steps, lam),
                "estimate": float(quarter["constraint_estimate"].mean()),
                "eval_constraint": float(summary.get("eval_constraint", float("nan"))),
                "eval_return": float(summary.get("eval_return", float("nan"))),
            }
        )
    return sorted(out, key=lambda r: (r["task"], method_order(r["label"]), r["seed"]))


def table(runs: Path) -> str:
    """The study's markdown: the rule, one row per run, then the settled seeds per method."""
    found = rows(runs)
    if not found:
        raise FileNotFoundError(f"{runs}: no complete run")
    lines = [
        "# Has λ settled? (the stopping rule, written before the runs)",
        "",
        f"Rule (`benchmark.aggregate.settled`): over the last {SETTLE_FRACTION:.0%} of a run's env steps, the "
        f"least-squares drift of λ (slope × that span) is within ±{SETTLE_TOLERANCE:.0%} of λ's mean there. "
        f"Computed from each run's `metrics.csv` (`python -m benchmark.report.settle {runs}`). Ĵ_C is the training "
        "estimate that moved λ, averaged over the same last rows; the evaluation is the final policy's.",
        "",
        *md_header(
            [
                "task",
                "method",
                "seed",
                "env steps",
                "λ final",
                "λ drift, last quarter (% of its mean)",
                "settled",
                "Ĵ_C, last quarter",
                "final policy: constraint",
                "final policy: return",
            ]
        ),
    ]
    for r in found:
        lines.append(
            md_row(
                [
                    r["task"],
                    r["label"],
                    str(r["seed"]),
                    f"{r['steps']:,}",
                    f"{r['final']:.4g}",
                    f"{r['drift_pct']:+.1f}%",
                    "yes" if r["settled"] else "no",
                    f"{r['estimate']:.4g}",
                    f"{r['eval_constraint']:.4g}",
                    f"{r['eval_return']:.4g}",
                ]
            )
        )
    lines += ["", *md_header(["task", "method", "runs", "settled"])]
    frame = pd.DataFrame(found)
    for (task, label), g in sorted(frame.groupby(["task", "label"]), key=lambda kv: (kv[0][0], method_order(kv[0][1]))):
        lines.append(md_row([task, label, str(len(g)), f"{int(g['settled'].sum())}/{len(g)}"]))
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write (or print) the study's table; exit 2 on a folder without complete runs."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", type=Path, help="a folder of run folders (e.g. results/highway-settle/runs)")
    p.add_argument("--out", type=Path, help="the markdown file to write (default: print)")
    args = p.parse_args(argv)
    try:
        text = table(args.runs)
    except FileNotFoundError as e:
        print(f"rcpo-bench: {e}", file=sys.stderr)
        return 2
    if args.out:
        args.out.write_text(text, encoding="utf-8")
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
