"""Sweeps: run a suite's runs on an executor, resumable and failure-isolated.

- A run whose directory holds a ``complete`` manifest with the same config hash is skipped.
- A run left ``running`` (its sweep was killed) is redone from scratch.
- A ``failed`` run is retried only with ``retry_failed``.
- A run that raises, meets a NaN, or whose worker the OS kills is marked ``failed`` with the error; the sweep goes on
  and its summary counts done, skipped and failed runs.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import dataclasses
import sys
import time
from pathlib import Path
from typing import Any

from benchmark.config import RunConfig
from benchmark.store import read_manifest, run_dir, run_identity, write_json_atomic
from benchmark.suite import Suite


def execute(config: dict[str, Any], out: str) -> dict[str, Any]:
    """Worker side: one run, its output going to ``run.log`` in its directory; returns a small summary."""
    import torch

    from benchmark.runner import run

    torch.set_num_threads(1)
    cfg = RunConfig(**config)
    directory = run_dir(Path(out), cfg)
    directory.mkdir(parents=True, exist_ok=True)
    with (directory / "run.log").open("w") as log, contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
        manifest = run(cfg, Path(out), progress=log)
    return {"dir": str(directory), "status": manifest["status"], "wall_s": manifest["wall_s"]}


@dataclasses.dataclass
class SweepResult:
    """What a sweep did: counts and the failed runs' directories with their errors."""

    total: int
    done: int = 0
    skipped: int = 0
    failed: list[tuple[str, str]] = dataclasses.field(default_factory=list)
    wall_s: float = 0.0


class Progress:
    """One sweep-level progress line: a bar on a terminal, plain lines (at most every ``every`` s) otherwise."""

    def __init__(self, total: int, stream=sys.stderr, every: float = 10.0):
        """Start the clock."""
        self.total, self.stream, self.every = total, stream, every
        self.start = time.perf_counter()
        self.last = -float("inf")
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self._shown: tuple[int, ...] | None = None

    def update(self, r: SweepResult, final: bool = False) -> None:
        """Show the counts, elapsed time and an ETA from the runs done so far."""
        now = time.perf_counter()
        counts = (r.done, r.skipped, len(r.failed))
        if not (final or self.tty or now - self.last >= self.every) or (
            final and not self.tty and counts == self._shown
        ):
            return
        self.last, self._shown = now, counts
        finished = r.done + r.skipped + len(r.failed)
        elapsed = now - self.start
        ran = r.done + len(r.failed)
        remaining = self.total - finished
        eta = f"{elapsed / ran * remaining:6.0f}s" if ran and remaining else "     -"
        text = (
            f"{finished}/{self.total} runs: {r.done} done, {r.skipped} skipped, {len(r.failed)} failed; "
            f"elapsed {elapsed:6.0f}s, ETA {eta}"
        )
        if self.tty:
            width = 24
            filled = int(width * finished / max(self.total, 1))
            end = "\n" if final else ""
            print(f"\r[{'#' * filled}{'.' * (width - filled)}] {text}", end=end, file=self.stream, flush=True)
        else:
            print(text, file=self.stream, flush=True)


def _mark_failed(cfg: RunConfig, out: Path, error: str) -> None:
    """Record a failure the worker could not record itself (it was killed, or died before writing)."""
    directory = run_dir(out, cfg)
    manifest = read_manifest(directory) or run_identity(cfg)
    if manifest.get("status") != "failed":
        manifest.update(status="failed", error=error)
        write_json_atomic(directory / "manifest.json", manifest)


def plan(suite: Suite, out: Path, retry_failed: bool = False) -> tuple[list[RunConfig], int, list[tuple[str, str]]]:
    """Split the suite's runs into (to run, number already complete, failed ones not retried)."""
    todo, complete, failed = [], 0, []
    for cfg in suite.runs:
        directory = run_dir(out, cfg)
        manifest = read_manifest(directory)
        status = manifest.get("status") if manifest and manifest.get("config_hash") == cfg.config_hash else None
        if status == "complete":
            complete += 1
        elif status == "failed" and not retry_failed:
            failed.append((str(directory), manifest.get("error") or "failed"))
        else:
            todo.append(cfg)
    return todo, complete, failed


def run_sweep(suite: Suite, out: Path, executor, retry_failed: bool = False, progress: Progress | None = None):
    """Run every run of the suite not already complete; return a `SweepResult`."""
    out = Path(out)
    start = time.perf_counter()
    todo, complete, old_failures = plan(suite, out, retry_failed)
    result = SweepResult(total=len(suite.runs), skipped=complete, failed=list(old_failures))
    progress = progress or Progress(result.total)
    progress.update(result)
    futures = {executor.submit(execute, dataclasses.asdict(cfg), str(out)): cfg for cfg in todo}
    for future in cf.as_completed(futures):
        cfg = futures[future]
        try:
            future.result()
            result.done += 1
        except Exception as e:
            error = f"{type(e).__name__}: {e}"
            _mark_failed(cfg, out, error)
            result.failed.append((str(run_dir(out, cfg)), error))
        progress.update(result)
    result.wall_s = time.perf_counter() - start
    progress.update(result, final=True)
    return result
