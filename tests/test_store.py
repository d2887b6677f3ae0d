"""The result store: claims under concurrent sweeps, atomic files, damaged run folders, checked tables."""

import concurrent.futures as cf
import json
import os
import re
import shutil
import signal
import subprocess
import sys

import pandas as pd
import pytest

from benchmark import integrity, oracle
from benchmark.report import write_report
from benchmark.runner import run
from benchmark.store import (
    RunHeld,
    claim,
    inspect_run,
    read_manifest,
    run_dir,
    run_identity,
    write_atomic,
    write_json_atomic,
)
from benchmark.suite import load_suite
from benchmark.sweep import Progress, plan, run_sweep
from tests.conftest import ROOT

SUITE = """
name = "store"
tasks = ["GridWorld-MarsRover-v0"]
seeds = {seeds}
steps = {steps}
[settings]
eval_episodes = 10
[algorithms.rcpo]
limit = {limit}
"""


def write_suite(path, seeds=5, steps=10_240, limit="0.5"):
    path.write_text(SUITE.format(seeds=seeds, steps=steps, limit=limit))
    return path


def quiet():
    return Progress(total=0, stream=open(os.devnull, "w"))


@pytest.mark.e2e
def test_two_sweeps_at_once_run_each_run_exactly_once(tmp_path):
    suite = write_suite(tmp_path / "suite.toml", seeds=2, steps=4096, limit="[0.01, 0.5]")  # 4 runs of about 1 s
    out = tmp_path / "runs"
    command = [sys.executable, "-m", "benchmark", "sweep", str(suite), "--workers", "1", "--out", str(out)]
    sweeps = [subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outputs = [p.communicate(timeout=600) for p in sweeps]
    assert [p.returncode for p in sweeps] == [0, 0], outputs
    counts = [re.search(r"(\d+) done, (\d+) skipped.*, (\d+) failed of 4", o).groups() for o, _ in outputs]
    done = [int(c[0]) for c in counts]
    assert sum(done) == 4, counts  # each run executed by exactly one of the two sweeps
    assert all(int(d) + int(s) == 4 and f == "0" for d, s, f in counts)
    for cfg in load_suite(suite).runs:
        directory = run_dir(out, cfg)
        assert inspect_run(directory, cfg.config_hash).status == "complete"  # every file as its manifest records
        steps = pd.read_csv(directory / "metrics.csv")["env_steps"]
        assert steps.is_monotonic_increasing and steps.iloc[-1] == 4096  # one run's log, written once
        assert not list(directory.glob(".*.tmp"))


def test_a_claim_excludes_others_and_dies_with_its_process(tmp_path):
    directory = tmp_path / "run"
    with claim(directory):
        with pytest.raises(RunHeld, match=rf"being run by another process \(pid {os.getpid()}@"):
            with claim(directory):
                pass
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time\nfrom benchmark.store import claim\n"
            f"with claim({str(directory)!r}):\n    print('held', flush=True)\n    time.sleep(600)",
        ],
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    assert holder.stdout.readline().strip() == "held"
    with pytest.raises(RunHeld):
        with claim(directory):
            pass
    holder.send_signal(signal.SIGKILL)  # kill -9: the kernel drops its lock
    holder.wait()
    with claim(directory):
        pass


def test_run_refuses_a_run_another_process_holds(tmp_path):
    cfg = load_suite(write_suite(tmp_path / "suite.toml", seeds=1)).runs[0]
    with claim(run_dir(tmp_path / "runs", cfg)):
        with pytest.raises(RunHeld):
            run(cfg, tmp_path / "runs", progress=None)
    assert read_manifest(run_dir(tmp_path / "runs", cfg)) is None  # nothing written over the holder's run


def test_atomic_write_keeps_the_old_file_when_the_writer_fails(tmp_path):
    path = tmp_path / "manifest.json"
    write_json_atomic(path, {"status": "complete"})
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask  # like every other file, not mkstemp's 0600

    def half_then_crash(f):
        f.write(b'{"status": "runn')
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        write_atomic(path, half_then_crash)
    assert json.loads(path.read_text()) == {"status": "complete"} and list(tmp_path.iterdir()) == [path]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A suite of 5 seeds: 0-2 complete, 3 failed, 4 never run."""
    root = tmp_path_factory.mktemp("store")
    suite = write_suite(root / "suite.toml")
    cfgs = load_suite(suite).runs
    for cfg in cfgs[:3]:
        run(cfg, root / "runs", progress=None)
    failed = {**run_identity(cfgs[3]), "status": "failed", "error": "RuntimeError: boom", "start_time": "t"}
    write_json_atomic(run_dir(root / "runs", cfgs[3]) / "manifest.json", failed)
    return root


def damage(runs, tmp_path):
    """A copy of the runs with seed 0's manifest cut in half and seed 1's metrics.csv deleted."""
    shutil.copytree(runs, tmp_path, dirs_exist_ok=True)
    cfgs = load_suite(tmp_path / "suite.toml").runs
    dirs = [run_dir(tmp_path / "runs", cfg) for cfg in cfgs]
    manifest = dirs[0] / "manifest.json"
    manifest.write_text(manifest.read_text()[:1000])
    (dirs[1] / "metrics.csv").unlink()
    return dirs


def test_sweep_names_damaged_runs_and_runs_them_again(runs, tmp_path):
    dirs = damage(runs, tmp_path)
    suite = load_suite(tmp_path / "suite.toml")
    todo = plan(suite, tmp_path / "runs")
    named = dict(todo.damaged)
    assert set(named) == {str(dirs[0]), str(dirs[1])}
    assert "manifest.json" in named[str(dirs[0])] and "metrics.csv" in named[str(dirs[1])]
    assert todo.complete == 1 and [d for d, _ in todo.failed] == [str(dirs[3])]
    assert {c.seed for c in todo.todo} == {0, 1, 4}

    result = run_sweep(suite, tmp_path / "runs", cf.ThreadPoolExecutor(1), progress=quiet())
    assert (result.done, result.skipped, len(result.failed)) == (3, 1, 1)
    assert [inspect_run(d).status for d in dirs] == ["complete"] * 3 + ["failed", "complete"]


def test_a_committed_run_folder_is_complete_with_or_without_its_weights(runs, tmp_path):
    """Result sets committed before weights were kept lack model.pt: a clone must resume without redoing them."""
    shutil.copytree(runs, tmp_path, dirs_exist_ok=True)
    cfgs = load_suite(tmp_path / "suite.toml").runs
    assert inspect_run(run_dir(tmp_path / "runs", cfgs[0])).status == "complete", "with its weights"
    (run_dir(tmp_path / "runs", cfgs[2]) / "model.pt").unlink()
    assert inspect_run(run_dir(tmp_path / "runs", cfgs[2])).status == "complete", "without them"
    (run_dir(tmp_path / "runs", cfgs[1]) / "model.pt").write_bytes(b"other weights")
    damaged = inspect_run(run_dir(tmp_path / "runs", cfgs[1]))
    assert damaged.status == "damaged" and "model.pt: 13 bytes" in damaged.problem, "present weights must match"


def test_git_keeps_the_weights_of_committed_runs_but_not_their_claim_files():
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("needs git and the repository's work tree")
    folder = "results/mujoco/Hopper-Torque-v1/rcpo/0123456789-s0"

    def ignored(name: str) -> bool:
        return subprocess.run(["git", "check-ignore", "-q", f"{folder}/{name}"], cwd=ROOT).returncode == 0

    assert not ignored("model.pt") and not ignored("eval.csv")
    assert ignored(".lock") and ignored("render.mp4") and ignored("events.out.tfevents.1.host.1.0")


def test_report_names_damaged_failed_and_missing_runs_and_goes_on(runs, tmp_path):
    dirs = damage(runs, tmp_path)
    written = write_report(tmp_path / "runs", tmp_path / "report", frontier_points=0, suite=tmp_path / "suite.toml")
    summary = pd.read_csv(written[0])
    assert list(summary["seed"]) == [2]  # the one intact complete run
    left_out = json.loads(written[2].read_text())["left_out"]
    by_seed = {r["run"]: r for r in left_out}
    assert [by_seed[str(d.relative_to(tmp_path / "runs"))]["status"] for d in dirs[:2]] == ["damaged", "damaged"]
    assert "manifest.json" in by_seed[str(dirs[0].relative_to(tmp_path / "runs"))]["reason"]
    assert "metrics.csv" in by_seed[str(dirs[1].relative_to(tmp_path / "runs"))]["reason"]
    assert sorted(r["status"] for r in left_out) == ["damaged", "damaged", "failed", "missing"]
    report = (tmp_path / "report" / "REPORT.md").read_text()
    assert all(r["run"] in report for r in left_out)
    assert report.splitlines()[2].startswith("**Interim report: 1 of the suite's 5 runs are complete.**")

    # Rebuilt from its tables, the report is the same; with summary.csv cut short, it is refused and left alone.
    rebuilt = write_report(tmp_path / "report")
    assert (tmp_path / "report" / "REPORT.md").read_text() == report
    assert rebuilt[0].read_text() == written[0].read_text()
    table = tmp_path / "report" / "summary.csv"
    table.write_text("".join(table.read_text().splitlines(keepends=True)[:1]))  # the header, no rows
    with pytest.raises(ValueError, match=r"summary\.csv: 0 rows, provenance\.json records 1"):
        write_report(tmp_path / "report")
    assert (tmp_path / "report" / "REPORT.md").read_text() == report


def test_only_a_report_of_part_of_its_suite_says_it_is_interim():
    from benchmark.report.assemble import interim_notice

    assert interim_notice({"suite": "s", "runs": 5, "suite_runs": 5}) == []
    assert interim_notice({"runs": 5}) == [], "no suite given: nothing to be part of"
    assert "2 of the suite's 5 runs" in interim_notice({"suite": "s", "runs": 2, "suite_runs": 5})[0]


def test_a_table_cut_mid_row_is_refused_without_a_record(tmp_path):
    header, row = ",".join(integrity.TABLES), "1,2,3"
    (tmp_path / "summary.csv").write_text(f"{header}\n{row}\n{row[:2]}")
    with pytest.raises(ValueError, match=r"summary\.csv: the last row is cut"):
        integrity.check_tables(tmp_path, {})
    (tmp_path / "summary.csv").write_text(f"{header}\n{row}\n")
    integrity.check_tables(tmp_path, {})


def test_commit_mix_is_warned_per_table():
    rows = [("T-A-v0", 0.1, "a" * 40, False), ("T-A-v0", 0.1, "b" * 40, False), ("T-A-v0", 0.5, "a" * 40, False)]
    rows += [("T-A-v0", 0.5, "a" * 40, False), ("T-B-v0", 0.1, "a" * 40, False), ("T-B-v0", 0.1, "a" * 40, True)]
    summary = pd.DataFrame(rows, columns=["task", "limit", "commit", "dirty"])
    warnings = integrity.commit_warnings(summary)
    assert len(warnings) == 2 and warnings[0].startswith("T-A-v0 at α = 0.1") and warnings[1].startswith("T-B-v0")
    assert integrity.commit_warnings(summary[summary["limit"] == 0.5]) == []


def test_exact_references_are_solved_once_per_task_and_limit(tmp_path, monkeypatch):
    monkeypatch.setenv("RCPO_CACHE", str(tmp_path))
    oracle.reference.cache_clear()
    first = oracle.reference("GridWorld-MarsRover-v0", 0.25)
    assert list((tmp_path / "oracle").glob("GridWorld-MarsRover-v0-*.json"))

    def no_solver(*args, **kwargs):
        raise RuntimeError("HiGHS failed: (test)")

    real = oracle.solve_cmdp
    monkeypatch.setattr(oracle, "solve_cmdp", no_solver)
    oracle.reference.cache_clear()
    assert oracle.reference("GridWorld-MarsRover-v0", 0.25) == first  # from disk, in a fresh process's place
    with pytest.raises(RuntimeError, match="HiGHS failed"):
        oracle.reference("GridWorld-MarsRover-v0", 0.125)
    monkeypatch.setattr(oracle, "solve_cmdp", real)
    with pytest.raises(RuntimeError, match="HiGHS failed"):  # a failed solve is kept too: it can take a minute
        oracle.reference("GridWorld-MarsRover-v0", 0.125)
    oracle.reference.cache_clear()
