"""``rcpo-bench``: list tasks, run, sweep, verify and re-score runs, report and compare results, solve tabular tasks.

Errors are one line on stderr; exit code 2 for bad input, 1 for a failed run (or a failed comparison).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import textwrap
import warnings
from pathlib import Path

BAD_INPUT, RUN_FAILED = 2, 1


class _Parser(argparse.ArgumentParser):
    extra_help = None  # a function giving text to append to --help, computed only when help is shown

    def error(self, message):
        self.exit(BAD_INPUT, f"rcpo-bench: error: {message}\n")

    def format_help(self):
        text = super().format_help()
        return text + "\n" + self.extra_help() if self.extra_help else text


def _set_keys_help() -> str:
    """The ``--set`` keys of ``run``, per learner, with the action spaces each learner takes."""
    from benchmark.config import settable_keys

    spaces = {
        "a2c": "Discrete observations and actions",
        "dqn": "Discrete actions, Discrete or Box observations",
        "ppo": "Box actions",
    }
    lines = ['--set KEY=VALUE keys (values in TOML: 0.5, 1e-3, true, "text"; task defaults: tasks/hyperparams.toml):']
    for group, keys in settable_keys().items():
        title = "run settings" if group == "run" else f"learner {group}, for {spaces.get(group, 'its tasks')}"
        listed = ", ".join(f"{k} ({t})" for k, t in sorted(keys.items()))
        lines += textwrap.wrap(f"{title}: {listed}", width=110, initial_indent="  ", subsequent_indent="      ")
    return "\n".join(lines) + "\n"


def _fail(message: str, code: int = BAD_INPUT) -> int:
    print(f"rcpo-bench: error: {message}", file=sys.stderr)
    return code


def cmd_list(args) -> int:
    """Print the registered tasks and the algorithms."""
    import tasks
    from baselines import registry

    rows = [(s.id, s.domain, s.constraint, f"{s.limit:g}", s.learner, s.description) for s in tasks.list_tasks()]
    widths = [max(len(r[i]) for r in [("id", "domain", "constraint", "limit", "learner", ""), *rows]) for i in range(5)]
    header = ("id", "domain", "constraint", "limit", "learner")
    print("Tasks:")
    print("  " + "  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True)))
    for r in rows:
        print("  " + "  ".join(v.ljust(w) for v, w in zip(r[:5], widths, strict=True)) + "  " + r[5])
    print("Algorithms:")
    for name in registry.ALGORITHMS:
        print(f"  {name:<14}{registry.algorithm(name).description()}")
    print("Learners:")
    for name in registry.LEARNERS:
        print(f"  {name:<14}{registry.learner(name).__doc__.strip().splitlines()[0]}")
    return 0


def cmd_run(args) -> int:
    """One run; prints where it wrote and, for tabular tasks, the exact value next to the optimum."""
    from benchmark.config import ConfigError, parse_sets, resolve
    from benchmark.logs import LogError, check_logs
    from benchmark.store import RunHeld, StoreError, check_output_folder

    try:
        overrides = parse_sets(args.set or [])
        origins = {}
        for key, value in (("seed", args.seed), ("steps", args.steps)):
            if value is not None:
                overrides[key], origins[key] = value, f"--{key}"
        cfg = resolve(args.task, args.algo, overrides, origins=origins)
        check_output_folder(args.out)
        logs = check_logs(args.log or [])
    except (ConfigError, StoreError, LogError) as e:
        return _fail(str(e))
    import tasks
    from benchmark import oracle

    if tasks.is_tabular(cfg.task):  # refuse an unreachable limit before training; the run reuses this solve
        try:
            oracle.reference(cfg.task, cfg.limit)
        except (oracle.InfeasibleError, RuntimeError) as e:  # the run's exact scoring needs this solve
            return _fail(f"{cfg.task}: limit {cfg.limit:g}: {e}")
    import torch

    from benchmark.runner import RunFailed, run
    from benchmark.store import run_dir

    torch.set_num_threads(1)
    print(
        f"run {cfg.task} {cfg.label} seed {cfg.seed}: "
        f"{'no training' if cfg.algo == 'do-nothing' else f'{cfg.steps} steps'}, limit {cfg.limit:g} -> "
        f"{run_dir(args.out, cfg)}",
        file=sys.stderr,
    )
    try:
        manifest = run(cfg, args.out, logs=logs)
    except RunHeld as e:
        return _fail(f"{e}; wait for it to end, or give another --out")
    except RunFailed as e:
        return _fail(str(e), RUN_FAILED)
    s = manifest["summary"]
    print(f"done in {manifest['wall_s']:.1f}s: {run_dir(args.out, cfg)}")
    if "eval_return" in s:
        print(
            f"  Monte-Carlo ({s['eval_episodes']} episodes): return {s['eval_return']:.4f}, "
            f"constraint {s['eval_constraint']:.4f}"
        )
    if "exact_reward" in s:
        print(
            f"  exact: J_R {s['exact_reward']:.4f}, J_C {s['exact_cost']:.4f} "
            f"({'feasible' if s['feasible'] else 'INFEASIBLE'}: J_C {'<=' if s['feasible'] else '>'} "
            f"{cfg.limit:g})"
        )
        print(
            f"  optimum: J_R* {s['optimal_reward']:.4f}, J_C* {s['optimal_cost']:.4f}, "
            f"λ* {s['optimal_multiplier']:.4f}; uniform policy J_R {s['uniform_reward']:.4f}"
        )
        print(f"  gap to optimum {100 * s['gap']:.1f}% of (J_R* - J_R(uniform)); final λ {s['final_multiplier']:.4f}")
        print(f"  criterion: {s['criterion']}")
    return 0


def cmd_oracle(args) -> int:
    """Solve a tabular task exactly and print the optimum, λ*, the unconstrained optimum and the uniform policy."""
    import tasks
    from benchmark import oracle

    if args.limit is not None and not (math.isfinite(args.limit) and args.limit >= 0):
        return _fail(f"--limit {args.limit:g} must be a finite number >= 0")
    try:
        spec = tasks.get_spec(args.task)
        model = tasks.tabular_model(args.task)
    except tasks.TaskError as e:
        return _fail(str(e))
    limit = spec.limit if args.limit is None else args.limit
    try:
        best = oracle.solve_cmdp(model, limit)
    except (oracle.InfeasibleError, RuntimeError) as e:
        return _fail(f"{args.task}: limit {limit:g}: {e}")
    free = oracle.solve_cmdp(model, None)
    stationary = oracle.solve_cmdp(model, limit, time_augmented=False)
    stat_value = oracle.evaluate_policy(model, stationary.policy)
    uniform = oracle.evaluate_policy(model, model.uniform_policy())
    print(f"{args.task}: {spec.constraint} constraint J_C <= {limit:g}")
    print(f"criterion: {best.criterion}")
    print(f"constrained optimum:    J_R* = {best.reward:.6f}  J_C = {best.cost:.6f}  λ* = {best.multiplier:.6f}")
    print(f"unconstrained optimum:  J_R  = {free.reward:.6f}  J_C = {free.cost:.6f}")
    print(f"uniform random policy:  J_R  = {uniform.reward:.6f}  J_C = {uniform.cost:.6f}")
    if model.horizon is not None:
        print(
            f"best stationary policy (LP without the time limit), evaluated with it: J_R = {stat_value.reward:.6f} "
            f"J_C = {stat_value.cost:.6f}, P(truncated) = {stat_value.truncation_prob:.2e}"
        )
    return 0


def cmd_sweep(args) -> int:
    """Run a suite: skip complete runs, isolate failures, end with a summary (exit 1 if any run failed)."""
    from benchmark.config import ConfigError
    from benchmark.logs import LogError, check_logs
    from benchmark.suite import load_suite

    try:
        suite = load_suite(args.suite)
        logs = check_logs([*suite.logs, *(args.log or [])], where="--log" if args.log else f"{args.suite}: log")
    except (ConfigError, LogError) as e:
        return _fail(str(e))
    if args.workers is not None and args.workers < 1:
        return _fail(f"--workers {args.workers} must be >= 1")
    if args.address is not None and args.executor != "ray":
        return _fail(f"--address {args.address} needs --executor ray (the local executor runs on this machine)")
    from benchmark.executors import make_executor
    from benchmark.store import StoreError, check_output_folder
    from benchmark.sweep import run_sweep

    try:
        check_output_folder(args.out)
    except StoreError as e:
        return _fail(str(e))

    try:
        executor = make_executor(args.executor, args.workers, args.address)
    except (ImportError, ValueError) as e:  # Ray missing, or a cluster it cannot use (benchmark.cluster)
        return _fail(str(e))
    print(f"sweep {suite.name}: {len(suite.runs)} runs -> {args.out} ({args.executor} executor)", file=sys.stderr)
    for peer in suite.peers:  # made in the peer's own environment, not by this sweep
        print(
            f"sweep {suite.name}: its {peer} runs are not run here: "
            f"python -m benchmark.peers.{peer} --suite {args.suite} --out {args.out}",
            file=sys.stderr,
        )
    try:
        result = run_sweep(suite, args.out, executor, retry_failed=args.retry_failed, logs=logs)
    finally:
        executor.shutdown(wait=True, cancel_futures=True)
    others = f", {result.by_others} of them run by another process" if result.by_others else ""
    print(
        f"sweep {suite.name}: {result.done} done, {result.skipped} skipped (complete{others}), "
        f"{len(result.failed)} failed of {result.total} in {result.wall_s:.1f}s"
    )
    for directory, error in result.failed:
        print(f"  failed: {directory}: {error}")
    return RUN_FAILED if result.failed else 0


@contextlib.contextmanager
def _table_warnings():
    """Show `benchmark.integrity.UncheckedTables` warnings as one ``rcpo-bench: warning:`` line each."""
    from benchmark.integrity import UncheckedTables

    default = warnings.showwarning

    def show(message, category, *args, **kwargs):
        if issubclass(category, UncheckedTables):
            print(f"rcpo-bench: warning: {message}", file=sys.stderr)
        else:
            default(message, category, *args, **kwargs)

    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = default


def cmd_report(args) -> int:
    """Tables, figures and REPORT.md of a result set (run directories, or a folder with summary.csv)."""
    import pandas as pd

    from benchmark import integrity
    from benchmark.report import write_report

    try:
        with _table_warnings():
            files = write_report(
                args.results,
                args.out,
                title=args.title,
                suite=args.suite,
                strict=args.strict,
                with_gallery=args.gallery,
            )
    except (FileNotFoundError, ValueError) as e:
        return _fail(str(e))
    except OSError as e:
        return _fail(f"{e.filename or args.out}: cannot write ({e.strerror})")
    for f in files:
        print(f)
    provenance = json.loads(files[2].read_text())
    left_out = provenance.get("left_out") or []
    if left_out:
        print(f"rcpo-bench: warning: {len(left_out)} run(s) not in the tables (listed in REPORT.md):", file=sys.stderr)
        for line in integrity.left_out_lines(left_out):
            print(f"  {line}", file=sys.stderr)
    for line in integrity.commit_warnings(pd.read_csv(files[0])):
        print(f"rcpo-bench: warning: {line}", file=sys.stderr)
    return 0


def cmd_render(args) -> int:
    """Render evaluation episodes of a run's final policy to a video (`benchmark.render`)."""
    out = args.out or args.run / "render.mp4"
    from benchmark.render import VIDEO_SUFFIXES

    if out.suffix.lower() not in VIDEO_SUFFIXES:
        return _fail(f"--out {out}: the suffix must be one of {', '.join(VIDEO_SUFFIXES)}")
    if args.episodes < 1 or args.every < 1:
        return _fail(f"--episodes {args.episodes} and --every {args.every} must be >= 1")
    import torch

    from benchmark.render import RenderError, render_run, write_video

    torch.set_num_threads(1)
    try:
        drawn = render_run(args.run, args.episodes, args.mode, args.every)
        write_video(out, drawn.frames, drawn.fps)
    except RenderError as e:
        return _fail(str(e))
    print(
        f"wrote {out}: {len(drawn.episodes)} episode(s), {len(drawn.frames)} frames at {drawn.fps:g} fps, "
        f"{drawn.task} policy ({drawn.mode}), final λ {drawn.multiplier:.4g}"
    )
    for e in drawn.episodes:
        print(f"  seed {e.seed}: return {e.ret:.4f}, cost {e.cost:.4f}, length {e.length}")
    if drawn.note:
        print(f"  note: {drawn.note}")
    return 0


def cmd_compare(args) -> int:
    """Compare NEW with BASE; exit 1 on a significant regression, a lost feasibility or a missing method."""
    from benchmark.compare import compare, load_summary, render

    if not 0 < args.significance < 1:
        return _fail(f"--significance {args.significance:g} must be in (0, 1)")
    try:
        with _table_warnings():
            base, new = load_summary(args.base, args.strict), load_summary(args.new, args.strict)
    except (FileNotFoundError, ValueError) as e:
        return _fail(str(e))
    outcome = compare(base, new, args.significance)
    print(render(outcome, args.significance))
    return RUN_FAILED if outcome.failed else 0


def cmd_verify(args) -> int:
    """Re-make a committed run from its manifest with this checkout; exit 1 if any value but the wall time differs."""
    import tempfile

    from benchmark import verify
    from benchmark.store import check_output_folder, git_state, run_dir

    try:
        cfg, manifest = verify.committed_config(args.run)
        if args.record and Path(args.record).exists():  # refused now, not after the hour the run may take
            verify.check_record(args.record)
        out = check_output_folder(args.out) if args.out else Path(tempfile.mkdtemp(prefix="rcpo-verify-"))
    except ValueError as e:  # NotARun, DamagedRun, StoreError and a bad record are all ValueErrors
        return _fail(str(e))
    remade_dir = run_dir(out, cfg)
    if remade_dir.resolve() == args.run.resolve():
        return _fail(f"--out {out}: re-making the run there would overwrite the committed one; give another folder")
    changed = verify.task_changed(cfg)
    if changed:
        return _fail(f"{args.run}: {changed}: a re-made run would not be the same run", RUN_FAILED)
    import torch

    from benchmark.runner import RunFailed, run

    torch.set_num_threads(1)
    here = git_state()
    print(
        f"verify {cfg.task} {cfg.label} seed {cfg.seed} (made at {str(manifest.get('commit'))[:7]}): re-making it at "
        f"{str(here['commit'])[:7]}{' (dirty)' if here['dirty'] else ''} -> {remade_dir}",
        file=sys.stderr,
    )
    try:
        remade = run(cfg, out)
    except RunFailed as e:
        return _fail(str(e), RUN_FAILED)
    found = verify.differences(args.run, remade_dir)
    if args.record:
        verify.record(args.record, args.run, manifest, remade, found)
    if found:
        print(f"DIFFERENT: {len(found)} difference(s)", *(f"  {d}" for d in found), sep="\n")
        note = verify.cpu_note(manifest, remade)
        if note:
            print(f"  note: {note}")
        return RUN_FAILED
    rows = sum(1 for _ in (args.run / "metrics.csv").open()) - 1
    episodes = sum(1 for _ in (args.run / "eval.csv").open()) - 1
    print(
        f"SAME: config hash {cfg.config_hash}, the summary, {rows} metrics rows (every column but wall_s) and "
        f"{episodes} evaluation episodes; wall {manifest['wall_s']:.0f} s committed, {remade['wall_s']:.0f} s re-made"
    )
    return 0


def cmd_evaluate(args) -> int:
    """Re-score a run from its weights without training; print ``identical`` or the first differing line (exit 1)."""
    import tempfile

    from benchmark.evaluate import EVAL_FILE, NotEvaluable
    from benchmark.store import StoreError, check_output_folder

    if args.out is not None:
        if args.out.resolve() == (args.run / EVAL_FILE).resolve():
            return _fail(f"--out {args.out}: that is the run's own {EVAL_FILE}, the file to compare with; give another")
        try:
            check_output_folder(args.out.parent, "--out")
        except StoreError as e:
            return _fail(str(e))
    import torch

    from benchmark.evaluate import rescore

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory(prefix="rcpo-evaluate-") as scratch:
        try:
            outcome = rescore(args.run, args.out or Path(scratch) / EVAL_FILE)
        except NotEvaluable as e:
            return _fail(str(e))
    print("identical" if outcome.identical else outcome.difference)
    for note in outcome.notes:
        print(f"rcpo-bench: note: {note}", file=sys.stderr)
    return 0 if outcome.identical else RUN_FAILED


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``rcpo-bench``."""
    from benchmark.logs import LOGGERS  # light: the log writers are imported only when a run opens one

    p = _Parser(prog="rcpo-bench", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sub.add_parser("list", help="tasks and algorithms").set_defaults(fn=cmd_list)
    r = sub.add_parser("run", help="train one run and write its run directory")
    r.add_argument("task")
    r.add_argument("algo")
    r.add_argument("--seed", type=int)
    r.add_argument("--steps", type=int)
    r.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a run or learner setting (below)")
    r.add_argument("--out", type=Path, default=Path(os.environ.get("RCPO_OUT", "runs")))
    r.add_argument("--log", action="append", choices=LOGGERS, help="also write live logs (TensorBoard event files)")
    r.set_defaults(fn=cmd_run)
    r.extra_help = _set_keys_help
    w = sub.add_parser("sweep", help="run a suite file (resumable; failed runs are isolated)")
    w.add_argument("suite", type=Path)
    w.add_argument("--workers", type=int, help="parallel runs (default: the number of cores)")
    w.add_argument("--executor", choices=("local", "ray"), default="local")
    w.add_argument("--address", help="Ray cluster address (default: start a local Ray instance)")
    w.add_argument("--retry-failed", action="store_true", help="run again the runs a previous sweep marked failed")
    w.add_argument("--out", type=Path, default=Path(os.environ.get("RCPO_OUT", "runs")))
    w.add_argument("--log", action="append", choices=LOGGERS, help="live logs of every run, over the suite's log")
    w.set_defaults(fn=cmd_sweep)
    rp = sub.add_parser("report", help="tables with confidence intervals, figures and REPORT.md of a result set")
    rp.add_argument("results", type=Path, help="a folder of run directories, or one holding summary.csv")
    rp.add_argument("--out", type=Path, help="where to write (default: RESULTS if it holds summary.csv)")
    rp.add_argument("--title", help="title of REPORT.md")
    rp.add_argument("--suite", type=Path, help="report only the runs of this suite file")
    rp.add_argument("--strict", action="store_true", help="refuse tables without a provenance.json to check them")
    rp.add_argument(
        "--gallery",
        action="store_true",
        help="also render one evaluation episode of RCPO, the best feasible fixed penalty and unconstrained per "
        "table, side by side in a GIF (needs the runs' weights)",
    )
    rp.set_defaults(fn=cmd_report)
    rd = sub.add_parser("render", help="evaluation episodes of a run's final policy, as a video (.mp4 or .gif)")
    rd.add_argument("run", type=Path, help="a complete run folder with its weights (model.pt)")
    rd.add_argument("--episodes", type=int, default=1, help="evaluation episodes to render (default: 1)")
    rd.add_argument("--out", type=Path, help="FILE.mp4 or FILE.gif (default: RUN/render.mp4)")
    rd.add_argument("--mode", help="the policy's mode (default: the one the run is scored in)")
    rd.add_argument("--every", type=int, default=1, help="keep every N-th frame (default: 1)")
    rd.set_defaults(fn=cmd_render)
    c = sub.add_parser("compare", help="statistical comparison of two result sets; exit 1 on a regression")
    c.add_argument("base", type=Path)
    c.add_argument("new", type=Path)
    c.add_argument("--significance", type=float, default=0.05, help="family-wise level (Holm) (default: 0.05)")
    c.add_argument("--strict", action="store_true", help="refuse tables without a provenance.json to check them")
    c.set_defaults(fn=cmd_compare)
    v = sub.add_parser("verify", help="re-make a committed run with this checkout; exit 1 if a value differs")
    v.add_argument("run", type=Path, help="a run folder (holding manifest.json, metrics.csv, eval.csv)")
    v.add_argument("--out", type=Path, help="where to re-make it (default: a new temporary folder)")
    v.add_argument("--record", type=Path, help="append the outcome to this CSV (e.g. <result set>/verified.csv)")
    v.set_defaults(fn=cmd_verify)
    e = sub.add_parser("evaluate", help="re-score a run from its weights, without training; exit 1 if eval.csv differs")
    e.add_argument("run", type=Path, help="a complete run folder with its weights (model.pt)")
    e.add_argument("--out", type=Path, help="also keep the re-scored eval.csv as this file (default: compare only)")
    e.set_defaults(fn=cmd_evaluate)
    o = sub.add_parser("oracle", help="exact CMDP solution of a tabular task")
    o.add_argument("task")
    o.add_argument("--limit", type=float)
    o.set_defaults(fn=cmd_oracle)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return args.fn(args)
    except BrokenPipeError:  # output piped into `head` and the like: stop quietly, as Unix tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
