"""``make demo``: RCPO vs unconstrained vs fixed penalties on the Mars rover at α = 0.01 and α = 0.5.

Every method's final policy is scored exactly (the oracle's policy evaluation, no sampling noise) and compared with
the exact constrained optimum. Writes ``table.md`` and ``rcpo_training.png`` under ``--out``; finished runs are
reused (their run directories are found by config hash), so an interrupted demo continues where it stopped.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import multiprocessing
import sys
import time
from pathlib import Path

import numpy as np

TASK = "GridWorld-MarsRover-v0"
LIMITS = (0.01, 0.5)


def plan(seeds: int, penalties: list[float], steps: int | None) -> list[tuple[str, dict]]:
    """The runs of the demo: (algo, overrides). Frozen-λ runs do not depend on α, so they run once."""
    budget = {"steps": steps} if steps else {}
    runs = [("rcpo", {"limit": a, "seed": s, **budget}) for a in LIMITS for s in range(seeds)]
    runs += [("unconstrained", {"seed": s, **budget}) for s in range(seeds)]
    runs += [("fixed", {"penalty": p, "seed": s, **budget}) for p in penalties for s in range(seeds)]
    return runs


def _worker(algo: str, overrides: dict, out: str) -> dict:
    import torch

    from benchmark.config import resolve
    from benchmark.runner import RunFailed, run_or_reuse
    from benchmark.store import run_dir

    torch.set_num_threads(1)
    cfg = resolve(TASK, algo, overrides, source="demo")
    try:
        manifest = run_or_reuse(cfg, Path(out), progress=None)
    except RunFailed as e:
        return {"label": cfg.label, "seed": cfg.seed, "error": str(e)}
    return {
        "label": cfg.label,
        "algo": algo,
        "seed": cfg.seed,
        "limit": cfg.limit,
        "wall_s": manifest["wall_s"],
        "limit_margin": cfg.limit_margin,
        "dir": str(run_dir(Path(out), cfg)),
    }


def _table(results: list[dict]) -> str:
    from benchmark import oracle
    from benchmark.runner import load_policy

    model = oracle.task_model(TASK)
    ok = [r for r in results if "error" not in r]
    # A policy's exact value does not depend on the limit: evaluate each final policy once.
    values = {r["dir"]: oracle.evaluate_policy(model, load_policy(r["dir"])) for r in ok}
    lines = [f"# Mars rover (`{TASK}`): exact values of the final policies", ""]
    for limit in LIMITS:
        ref = oracle.reference(TASK, limit)
        denom = ref["optimal_reward"] - ref["uniform_reward"]
        lines += [
            f"## α = {limit:g}",
            "",
            f"Exact optimum J_R* = {ref['optimal_reward']:.4f} (J_C* = {ref['optimal_cost']:.4f}, "
            f"λ* = {ref['optimal_multiplier']:.3f}); unconstrained optimum J_R = {ref['unconstrained_reward']:.4f} "
            f"(J_C = {ref['unconstrained_cost']:.3f}); uniform random policy J_R = {ref['uniform_reward']:.4f}. "
            "Gap = (J_R* − J_R) / (J_R* − J_R(uniform)).",
            "",
            "| method | seeds | exact J_R (mean ± sd) | exact J_C (mean ± sd) | feasible | gap to optimum |",
            "|---|---|---|---|---|---|",
        ]
        groups: dict[str, list] = {}
        for r in ok:
            if r["algo"] != "rcpo" or r["limit"] == limit:
                groups.setdefault(r["label"], []).append(values[r["dir"]])
        for label in sorted(groups, key=_label_order):
            vals = groups[label]
            rew = np.array([v.reward for v in vals])
            cost = np.array([v.cost for v in vals])
            feas = int((cost <= limit).sum())
            gap = (ref["optimal_reward"] - rew) / denom
            lines.append(
                f"| {label} | {len(vals)} | {rew.mean():.4f} ± {rew.std():.4f} | {cost.mean():.4f} ± "
                f"{cost.std():.4f} | {feas}/{len(vals)} | {100 * gap.mean():.1f}% |"
            )
        lines.append("")
    failed = [r for r in results if "error" in r]
    if failed:
        lines += ["Failed runs:", *[f"- {r['label']} seed {r['seed']}: {r['error']}" for r in failed], ""]
    lines.append(
        "Made by `make demo` (`python -m benchmark.demo`); J_R and J_C are the exact undiscounted values "
        "of each final stochastic policy under the 200-step limit, from the oracle's policy evaluation."
    )
    return "\n".join(lines) + "\n"


def _label_order(label: str):
    if label == "rcpo":
        return (0, 0.0)
    if label == "unconstrained":
        return (1, 0.0)
    return (2, float(label.split("-", 1)[1]))


def _figure(results: list[dict], path: Path) -> None:
    import matplotlib

    from benchmark import oracle

    optimum_multiplier = {a: oracle.reference(TASK, a)["optimal_multiplier"] for a in LIMITS}

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    fig, axes = plt.subplots(2, len(LIMITS), figsize=(5 * len(LIMITS), 6), sharex=True, squeeze=False)
    for j, limit in enumerate(LIMITS):
        runs = sorted((r for r in results if r.get("algo") == "rcpo" and r["limit"] == limit), key=lambda r: r["seed"])
        for r in runs:
            m = pd.read_csv(Path(r["dir"]) / "metrics.csv")
            axes[0, j].plot(m["env_steps"], m["multiplier"], lw=1, label=f"seed {r['seed']}")
            axes[1, j].plot(m["env_steps"], m["constraint_estimate"].rolling(10, min_periods=1).mean(), lw=1)
        axes[1, j].axhline(limit, color="k", ls="--", lw=1, label=f"limit α = {limit:g}")
        if runs:
            margin = runs[0]["limit_margin"]
            axes[1, j].axhline(limit * (1 - margin), color="gray", ls=":", lw=1, label=f"RCPO target α(1 − {margin:g})")
        axes[0, j].axhline(optimum_multiplier[limit], color="k", ls="--", lw=1, label="exact λ*")
        axes[0, j].set_title(f"RCPO, α = {limit:g}")
        axes[0, j].set_ylabel("multiplier λ")
        axes[1, j].set_ylabel("P(hit a rock), Monte-Carlo")
        axes[1, j].set_xlabel("env steps")
        axes[1, j].set_yscale("log")
        axes[0, j].legend(fontsize=7)
        axes[1, j].legend(fontsize=7)
    fig.tight_layout()
    for suffix in (".png", ".pdf"):
        fig.savefig(
            path.with_suffix(suffix),
            dpi=120,
            metadata={"Software": None, "CreationDate": None} if suffix == ".pdf" else {"Software": None},
        )
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Run the demo; returns the exit code (1 if any run failed)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("results/demo"))
    p.add_argument("--runs", type=Path, default=None, help="where run directories go (default: OUT/runs)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--steps", type=int, default=None, help="budget per run (default: the task's)")
    p.add_argument("--penalties", type=float, nargs="+", default=[0.03, 0.3, 3.0])
    args = p.parse_args(argv)
    runs_dir = args.runs or args.out / "runs"
    todo = plan(args.seeds, args.penalties, args.steps)
    start = time.perf_counter()
    results = []
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=args.workers, mp_context=ctx) as pool:
        futures = {pool.submit(_worker, algo, ov, str(runs_dir)): (algo, ov) for algo, ov in todo}
        for i, fut in enumerate(cf.as_completed(futures), 1):
            try:
                r = fut.result()
            except Exception as e:  # a worker killed by the OS: record it, keep the others
                algo, ov = futures[fut]
                r = {"label": algo, "seed": ov.get("seed"), "error": f"{type(e).__name__}: {e}"}
            results.append(r)
            status = r["error"] if "error" in r else f"{r['wall_s']:.0f}s"
            where = f" α={r['limit']:g}" if r.get("algo") == "rcpo" else ""
            print(f"[{i}/{len(todo)}] {r['label']}{where} seed {r['seed']}: {status}", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "table.md").write_text(_table(results))
    _figure(results, args.out / "rcpo_training")
    print(f"wrote {args.out / 'table.md'} and {args.out / 'rcpo_training.png'} in {time.perf_counter() - start:.0f}s")
    print((args.out / "table.md").read_text())
    return 1 if any("error" in r for r in results) else 0


if __name__ == "__main__":
    sys.exit(main())
