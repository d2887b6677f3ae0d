"""Sweeps: suite validation, resume after SIGKILL, failure isolation, serial = parallel, the Ray executor."""

import itertools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from benchmark.config import ConfigError
from benchmark.executors import LocalExecutor, NodeLost, RemoteError, WorkerDied
from benchmark.store import read_manifest, run_dir, run_identity, write_json_atomic
from benchmark.suite import load_suite
from benchmark.sweep import Progress, plan, run_sweep
from tasks.mujoco import ROBOTS
from tests.conftest import ROOT, cli

TINY = """
name = "tiny"
tasks = ["GridWorld-MarsRover-v0"]
seeds = {seeds}
steps = {steps}
[settings]
eval_episodes = 20
[algorithms.rcpo]
limit = [0.01, 0.5]
{extra}
"""


def write_suite(tmp_path, seeds=2, extra="", name="suite.toml", steps=2048):
    path = tmp_path / name
    path.write_text(TINY.format(seeds=seeds, extra=extra, steps=steps))
    return path


def quiet():
    return Progress(total=0, stream=open(os.devnull, "w"))


@pytest.mark.e2e
@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        ('[algorithms.fixed]\npenalty = [0.1, "big"]', "algorithms.fixed: penalty='big' has type str, expected float"),
        ("[algorithms.rcpoo]", "algorithms.rcpoo: unknown algorithm"),
        ("[algorithms.fixed]\npenaltee = [1.0]", "algorithms.fixed: unknown key 'penaltee'"),
        ("budget = 3", "unknown key 'budget'"),
        ('[task_settings."Nope-Task-v0"]\nlimit = 0.1', "task_settings.'Nope-Task-v0' names a task not in tasks"),
    ],
)
def test_bad_suite_refused_before_any_run(tmp_path, extra, needle):
    path = write_suite(tmp_path, extra=extra)
    with pytest.raises(ConfigError, match=r"suite\.toml") as err:
        load_suite(path)
    assert needle in str(err.value)
    res = cli("sweep", str(path), "--out", str(tmp_path / "runs"))
    assert res.returncode == 2 and needle in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "runs").exists()


def test_unknown_task_and_bad_toml(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(TINY.format(seeds=1, extra="", steps=2048).replace("GridWorld-MarsRover-v0", "GridWorld-Mars-v0"))
    with pytest.raises(ConfigError, match=r"s\.toml: tasks: unknown task 'GridWorld-Mars-v0'"):
        load_suite(path)
    path.write_text("tasks = [")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_suite(path)


def test_expansion_and_dedup(tmp_path):
    suite = load_suite(write_suite(tmp_path, seeds=3, extra="[algorithms.fixed]\npenalty = [0.3, 0.3, 3]"))
    labels = sorted((c.label, c.limit, c.seed) for c in suite.runs)
    assert len(suite.runs) == 2 * 3 + 2 * 3  # rcpo × 2 limits × 3 seeds, fixed × {0.3, 3} × 3 seeds (0.3 once)
    assert ("fixed-3", 0.01, 0) in labels and ("rcpo", 0.5, 2) in labels


def test_a_table_may_name_its_own_tasks(tmp_path):
    two = TINY.replace('tasks = ["GridWorld-MarsRover-v0"]', 'tasks = ["GridWorld-MarsRover-v0", "Hopper-Torque-v1"]')
    path = tmp_path / "s.toml"
    path.write_text(
        two.format(seeds=1, steps=2048, extra='[algorithms.fixed]\npenalty = 1.0\ntasks = ["Hopper-Torque-v1"]')
    )
    runs = sorted((c.task, c.label) for c in load_suite(path).runs)
    assert runs == [
        ("GridWorld-MarsRover-v0", "rcpo"),
        ("GridWorld-MarsRover-v0", "rcpo"),
        ("Hopper-Torque-v1", "fixed-1-lagrangian"),
        ("Hopper-Torque-v1", "rcpo"),
        ("Hopper-Torque-v1", "rcpo"),
    ]
    path.write_text(
        two.format(seeds=1, steps=2048, extra='[algorithms.fixed]\npenalty = 1.0\ntasks = ["Ant-Torque-v1"]')
    )
    with pytest.raises(
        ConfigError, match=r"algorithms.fixed: tasks=\['Ant-Torque-v1'\] must be a non-empty list of the suite's tasks"
    ):
        load_suite(path)


def test_plan_skips_complete_redoes_running_keeps_failed(tmp_path):
    suite = load_suite(write_suite(tmp_path, seeds=2))
    out = tmp_path / "runs"
    states = ["complete", "running", "failed", "complete"]
    for cfg, status in zip(suite.runs, states, strict=True):
        closing = {"limit": cfg.limit, "summary": {}, "env_steps": 0, "wall_s": 0.0, "start_time": "", "end_time": ""}
        manifest = {**run_identity(cfg), **closing, "status": status, "error": "boom"}
        write_json_atomic(run_dir(out, cfg) / "manifest.json", manifest)
    for name in ("metrics.csv", "eval.csv"):  # the first complete run has its files, the last one lost them
        (run_dir(out, suite.runs[0]) / name).write_text("x\n")
    p = plan(suite, out)
    assert p.complete == 1 and len(p.failed) == 1 and len(p.todo) == len(suite.runs) - 2
    assert suite.runs[1] in p.todo  # the one left running by a killed sweep
    assert suite.runs[3] in p.todo and p.damaged == [(str(run_dir(out, suite.runs[3])), p.damaged[0][1])]
    assert "metrics.csv: missing" in p.damaged[0][1]
    p = plan(suite, out, retry_failed=True)
    assert len(p.todo) == len(suite.runs) - 1 and not p.failed


def _ok(x):
    return x * 2


def _killed(_):
    os.kill(os.getpid(), signal.SIGKILL)


def _raises(_):
    raise ValueError("bad value 7")


def test_local_executor_isolates_a_killed_worker():
    ex = LocalExecutor(workers=2)
    futures = [ex.submit(f, 3) for f in (_ok, _killed, _raises, _ok)]
    assert futures[0].result() == 6 and futures[3].result() == 6
    with pytest.raises(WorkerDied, match="killed by signal SIGKILL"):
        futures[1].result()
    with pytest.raises(RemoteError, match="ValueError: bad value 7"):
        futures[2].result()
    ex.shutdown()


@pytest.mark.e2e
def test_failed_run_isolated_and_summarised(tmp_path):
    path = write_suite(tmp_path, seeds=1, extra="[algorithms.fixed]\npenalty = 0.3\nlr = [3e-3, 1e30]")
    res = cli("sweep", str(path), "--workers", "2", "--out", str(tmp_path / "runs"))
    assert res.returncode == 1, res.stderr
    assert "3 done, 0 skipped (complete), 1 failed of 4" in res.stdout
    failed = [m for m in map(read_manifest, (tmp_path / "runs").glob("*/*/*")) if m["status"] == "failed"]
    assert (
        len(failed) == 1
        and "NonFiniteError" in failed[0]["error"]
        and failed[0]["config"]["learner_params"]["lr"] == 1e30
    )
    again = cli("sweep", str(path), "--workers", "2", "--out", str(tmp_path / "runs"))
    assert "0 done, 3 skipped (complete), 1 failed of 4" in again.stdout  # not retried without --retry-failed


def _contents(directory: Path):
    metrics = pd.read_csv(directory / "metrics.csv").drop(columns="wall_s")
    return metrics, (directory / "eval.csv").read_text(), np.load(directory / "policy.npy")


@pytest.mark.e2e
def test_sigkill_halfway_then_resume_finishes_the_rest_exactly_once(tmp_path):
    path = write_suite(tmp_path, seeds=3, steps=51_200)  # 6 runs of ~1 s of training each, so the kill lands mid-sweep
    out = tmp_path / "runs"
    proc = subprocess.Popen(
        [sys.executable, "-m", "benchmark", "sweep", str(path), "--workers", "2", "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.time() + 300
    complete = 0
    while time.time() < deadline and complete < 2:
        time.sleep(0.5)
        complete = sum(read_manifest(d)["status"] == "complete" for d in out.glob("*/*/*") if read_manifest(d))
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its workers, mid-run
    proc.wait()
    before = {d.name: read_manifest(d)["status"] for d in out.glob("*/*/*") if read_manifest(d)}
    assert 2 <= list(before.values()).count("complete") < 6, before

    res = cli("sweep", str(path), "--workers", "2", "--out", str(out))
    assert res.returncode == 0, res.stderr
    n_before = list(before.values()).count("complete")
    assert f"{6 - n_before} done, {n_before} skipped (complete), 0 failed of 6" in res.stdout
    dirs = sorted(out.glob("*/*/*"))
    assert len(dirs) == 6 and len({d.name for d in dirs}) == 6  # each run exactly once
    for d in dirs:
        manifest = json.loads((d / "manifest.json").read_text())
        assert manifest["status"] == "complete"
        metrics, evals, policy = _contents(d)
        assert len(metrics) == 10 and metrics["env_steps"].iloc[-1] == 51_200
        assert len(evals.splitlines()) == 21 and np.allclose(policy.sum(1), 1.0)


@pytest.mark.e2e
def test_parallel_sweep_equals_serial(tmp_path):
    path = write_suite(tmp_path, seeds=1)
    serial = run_sweep(load_suite(path), tmp_path / "a", LocalExecutor(1), progress=quiet())
    parallel = run_sweep(load_suite(path), tmp_path / "b", LocalExecutor(2), progress=quiet())
    assert serial.done == parallel.done == 2 and not serial.failed and not parallel.failed
    for d in (tmp_path / "a").glob("*/*/*"):
        a, b = _contents(d), _contents(tmp_path / "b" / d.relative_to(tmp_path / "a"))
        pd.testing.assert_frame_equal(a[0], b[0])
        assert a[1] == b[1] and np.array_equal(a[2], b[2])


@pytest.mark.e2e
def test_ray_executor_runs_the_same_suite(tmp_path):
    pytest.importorskip("ray", reason="Ray is an optional extra: pip install 'rcpo-bench[ray]'")
    from benchmark.executors import RayExecutor

    path = write_suite(tmp_path, seeds=1)
    ex = RayExecutor(workers=2)
    try:
        result = run_sweep(load_suite(path), tmp_path / "ray", ex, progress=quiet())
    finally:
        ex.shutdown()
    assert result.done == 2 and not result.failed
    local = run_sweep(load_suite(path), tmp_path / "local", LocalExecutor(2), progress=quiet())
    assert local.done == 2
    for d in (tmp_path / "local").glob("*/*/*"):
        a, b = _contents(d), _contents(tmp_path / "ray" / d.relative_to(tmp_path / "local"))
        pd.testing.assert_frame_equal(a[0], b[0])


class _DeadWorkers:
    """An executor whose every worker is killed before it writes anything."""

    def submit(self, fn, *args):
        import concurrent.futures as cf

        future = cf.Future()
        future.set_exception(WorkerDied("worker process killed by signal SIGKILL"))
        return future


def test_killed_worker_is_recorded_as_failed_by_the_sweep(tmp_path):
    suite = load_suite(write_suite(tmp_path, seeds=1))
    result = run_sweep(suite, tmp_path / "runs", _DeadWorkers(), progress=quiet())
    assert result.done == 0 and len(result.failed) == 2
    for cfg in suite.runs:
        manifest = read_manifest(run_dir(tmp_path / "runs", cfg))
        assert manifest["status"] == "failed" and "killed by signal SIGKILL" in manifest["error"]
        assert manifest["config_hash"] == cfg.config_hash


class _LostNode:
    """An executor whose first call's node is lost (`NodeLost`) and whose other calls' workers are killed."""

    def __init__(self):
        self.calls = 0

    def submit(self, fn, *args):
        import concurrent.futures as cf

        self.calls += 1
        future = cf.Future()
        lost = self.calls == 1
        future.set_exception(NodeLost("the Ray node running it was lost") if lost else WorkerDied("killed by SIGKILL"))
        return future


def test_a_run_of_a_lost_node_is_failed_and_run_again_by_the_next_sweep(tmp_path):
    suite = load_suite(write_suite(tmp_path, seeds=1))
    result = run_sweep(suite, tmp_path / "runs", _LostNode(), progress=quiet())
    assert len(result.failed) == 2
    lost, killed = (read_manifest(run_dir(tmp_path / "runs", cfg)) for cfg in suite.runs)
    assert lost["status"] == "failed" and "NodeLost: the Ray node running it was lost" in lost["error"]
    assert lost["node_lost"] is True and "node_lost" not in killed
    again = plan(suite, tmp_path / "runs")  # no retry_failed: only the lost node's run is run again
    assert [c.config_hash for c in again.todo] == [suite.runs[0].config_hash]
    assert [d for d, _ in again.failed] == [str(run_dir(tmp_path / "runs", suite.runs[1]))]


SUITES = sorted((Path(__file__).resolve().parent.parent / "benchmark" / "suites").glob("*.toml"))


@pytest.mark.parametrize("path", SUITES, ids=[p.stem for p in SUITES])
def test_committed_suites_load(path):
    suite = load_suite(path)  # every run validated by `resolve`
    assert suite.runs and len({cfg.config_hash for cfg in suite.runs}) == len(suite.runs)


ROBOT_TASKS = {f"{r}-Torque-v2" for r in ROBOTS}
ROBOT_TUNING = (
    "results/mujoco-tune/runs",
    "results/mujoco-tune-centered/runs",
    "results/mujoco-tune-round4/runs",
    "results/mujoco-tune-round5/runs",
    "results/mujoco-tune-fixed/runs",
)


def _rcpo_setting(c) -> tuple:
    """What a robot's RCPO tuning may set for it: the multiplier step, the margin, the initial σ."""
    return (c.multiplier_lr, c.limit_margin, c.learner_params.get("init_std"))


def test_mujoco_suites_are_the_issue_s_design():
    """Issue 35.4: six robots on EnvPool × (RCPO centred; RCPO `lagrangian`, the ablation, with the same per-robot
    settings; PID centred; the paper's classic λ ∈ {1e-5, 0.1, 1, 10, 100}; fixed-{0.1, 1, 10}-centered;
    unconstrained; do-nothing) × ≥ 5 seeds on seed scheme 2 × 1M steps; the lite suite is smaller."""
    full, lite = (load_suite(SUITES[0].parent / f"{name}.toml") for name in ("mujoco", "mujoco-lite"))
    for suite in (full, lite):
        assert {c.task for c in suite.runs} == ROBOT_TASKS and {c.limit for c in suite.runs} == {0.25}
        assert {c.seed_scheme for c in suite.runs} == {2}
        fixed = [c for c in suite.runs if c.algo == "fixed"]
        assert {c.penalty for c in fixed if c.penalty_shape == "classic"} == {0.00001, 0.1, 1.0, 10.0, 100.0}
        assert {c.penalty_shape for c in fixed} == {"classic", "centered"}
        for task in ROBOT_TASKS:
            assert {0.1, 1.0, 10.0} <= {c.penalty for c in fixed if c.task == task and c.penalty_shape == "centered"}
        rcpo = [c for c in suite.runs if c.label == "rcpo-centered"]
        assert {c.task for c in rcpo} == ROBOT_TASKS and {c.algo for c in suite.runs} >= {"unconstrained", "do-nothing"}
        for task in ROBOT_TASKS:  # one RCPO setting per robot
            assert len({_rcpo_setting(c) for c in rcpo if c.task == task}) == 1, task
    # The ablation differs from RCPO in the penalty's shape only, robot by robot; PID runs the centred shape.
    ablation = {c.task: _rcpo_setting(c) for c in full.runs if c.label == "rcpo-lagrangian"}
    assert ablation == {c.task: _rcpo_setting(c) for c in full.runs if c.label == "rcpo-centered"}
    assert {c.penalty_shape for c in full.runs if c.label == "rcpo-lagrangian"} == {"lagrangian"}
    pid = [c for c in full.runs if c.algo == "pid"]
    assert {c.task for c in pid} == ROBOT_TASKS and {c.label for c in pid} == {"pid-centered"}
    assert {(c.algo_params["pid_kp"], c.algo_params["pid_ki"], c.algo_params["pid_kd"]) for c in pid} == {(1, 0.1, 0)}
    trained = [c for c in full.runs if c.algo != "do-nothing"]
    assert {c.steps for c in trained} == {1_000_000} and {c.seed for c in full.runs} == set(range(5))
    assert max(c.steps for c in lite.runs) < 1_000_000 and len({c.seed for c in lite.runs}) < 5


def _adopted(rows: pd.DataFrame, by: str, alpha: float = 0.25):
    """The robot tuning rounds' rule on one robot's rows: among the candidates (grouped by ``by``) feasible on both
    held-out seeds, the one with the highest mean final return; None if none is."""
    eligible = rows.groupby(by).filter(lambda g: len(g) == 2 and (g["final_constraint"] <= alpha).all())
    return None if eligible.empty else eligible.groupby(by)["final_return"].mean().idxmax()


def test_the_robots_rcpo_settings_are_their_tuning_rounds_outcomes():
    """tasks/hyperparams.toml's rounds 4 and 5, applied to their committed summaries: on each robot a candidate is
    eligible when feasible on both held-out seeds, the eligible one with the higher mean return is adopted (a later
    round decides a robot an earlier one left open), and a robot without an adopted candidate keeps the shared
    setting (round 3's `rcpo-centered` of mujoco-tune-centered.toml)."""
    suites = SUITES[0].parent
    round3 = load_suite(suites / "mujoco-tune-centered.toml").runs
    shared = {_rcpo_setting(c) for c in round3 if c.label == "rcpo-centered"}
    assert len(shared) == 1
    adopted = dict.fromkeys(ROBOT_TASKS, next(iter(shared)))
    for name in ("mujoco-tune-round4", "mujoco-tune-round5"):
        summary = pd.read_csv(ROOT / "results" / name / "summary.csv")
        runs = {c.config_hash: c for c in load_suite(suites / f"{name}.toml").runs}
        assert set(summary["config_hash"]) == set(runs), f"{name}: the rule reads the complete round"
        for task, rows in summary.groupby("task"):
            best = _adopted(rows, "label")
            if best is not None:
                adopted[task] = _rcpo_setting(runs[rows.loc[rows["label"] == best, "config_hash"].iloc[0]])
    for name in ("mujoco", "mujoco-lite"):
        runs = load_suite(suites / f"{name}.toml").runs
        rcpo = {c.task: _rcpo_setting(c) for c in runs if c.label == "rcpo-centered"}
        assert rcpo == adopted, name
    assert adopted["Humanoid-Torque-v2"][0] == 0.3 and adopted["HalfCheetah-Torque-v2"][1] == 0.2


def tuned_centred_penalty(summary: pd.DataFrame, alpha: float = 0.25) -> dict[str, float | None]:
    """mujoco-tune-fixed.toml's adoption rule, applied to its runs: per robot, the grid value with the highest mean
    final return over the two held-out seeds among those whose final torque is <= α on both; None if none is."""
    out = {}
    for task, rows in summary[summary["algo"] == "fixed"].groupby("task"):
        best = _adopted(rows, "penalty", alpha)
        out[task] = None if best is None else float(best)
    return out


def test_the_robots_fixed_centred_rows_are_the_issue_s_and_the_tuned_value():
    """On each robot the suite's centred fixed penalties are 0.1, 1, 10 and the fixed tuning's adopted value (rule
    in mujoco-tune-fixed.toml, applied here to its complete committed summary)."""
    suites = SUITES[0].parent
    summary = pd.read_csv(ROOT / "results" / "mujoco-tune-fixed" / "summary.csv")
    assert len(summary) == len(load_suite(suites / "mujoco-tune-fixed.toml").runs), "the rule reads the complete sweep"
    tuned = tuned_centred_penalty(summary)
    assert set(tuned) == ROBOT_TASKS
    suite = load_suite(suites / "mujoco.toml")
    for task, value in tuned.items():
        grid = {c.penalty for c in suite.runs if c.task == task and c.algo == "fixed" and c.penalty_shape == "centered"}
        assert grid == {0.1, 1.0, 10.0} | ({value} if value is not None else set()), task


def test_the_robot_suite_names_its_tuning_and_shares_nothing_with_it():
    """The robot reproduction names every folder its settings were chosen with (rounds 1-5 and the fixed tuning) and
    the diagnostics that chose nothing; none shares a config hash or a (task, seed) with a reported run, and every
    committed result set is disjoint from every tuning run."""
    from benchmark.report.load import tuning_record
    from benchmark.store import scan

    suite = load_suite(SUITES[0].parent / "mujoco.toml")
    assert suite.tuning == ROBOT_TUNING and suite.diagnostics == ("results/mujoco-diagnostics/runs",)
    for folder in (*suite.tuning, *suite.diagnostics):
        record = tuning_record(folder, suite.runs)
        assert record["runs"] > 0 and record["shared_hashes"] == record["shared_seeds"] == 0, folder
        assert min(min(t["seeds"]) for t in record["tasks"].values()) >= 100, folder
    tuned = {s.manifest["config_hash"] for folder in (*ROBOT_TUNING, *HIGHWAY_TUNING) for s in scan(ROOT / folder)}
    for summary in ROOT.glob("results/*/summary.csv"):
        if "-tune" not in summary.parent.name and "-settle" not in summary.parent.name:
            assert not tuned & set(pd.read_csv(summary)["config_hash"].astype(str)), summary.parent.name


def test_every_tuning_suite_is_held_out_from_every_reported_suite():
    """No tuning run (a suite named ``*-tune*`` or ``*-settle*``: seeds 100+) shares a config hash or a (task, seed)
    with a run of a reported suite; distinct seeds are distinct seed trees (`tasks.seeding`), so no stream either."""
    tuning = [p for p in SUITES if "-tune" in p.stem or "-settle" in p.stem]
    reported = [p for p in SUITES if p not in tuning and p.stem not in ("compare-ci", "gridworld-smoke")]
    assert {"mujoco-tune-centered", "highway-settle"} <= {p.stem for p in tuning}
    tune = [c for p in tuning for c in load_suite(p).runs]
    assert min(c.seed for c in tune) >= 100
    hashes, pairs = {c.config_hash for c in tune}, {(c.task, c.seed) for c in tune}
    for path in reported:
        runs = load_suite(path).runs
        assert not hashes & {c.config_hash for c in runs}, path.stem
        assert not pairs & {(c.task, c.seed) for c in runs}, path.stem


def test_an_algorithm_may_have_several_tables(tmp_path):
    path = tmp_path / "two.toml"
    path.write_text(
        'name = "two"\ntasks = ["Hopper-Torque-v1"]\nseeds = 1\n'
        '[[algorithms.fixed]]\npenalty = [0.1, 1.0]\npenalty_shape = "classic"\n'
        '[[algorithms.fixed]]\npenalty = [1.0]\npenalty_shape = "lagrangian"\n'
    )
    runs = load_suite(path).runs
    assert sorted(c.label for c in runs) == ["fixed-0.1", "fixed-1", "fixed-1-lagrangian"], "each table on its own"
    path.write_text('name = "bad"\ntasks = ["Hopper-Torque-v1"]\n[[algorithms.fixed]]\npenalty = -1.0\n')
    with pytest.raises(ConfigError, match=r"algorithms\.fixed\[0\].*penalty=-1.0"):
        load_suite(path)


def test_a_table_may_name_its_own_seeds_and_a_variant(tmp_path):
    path = tmp_path / "variant.toml"
    path.write_text(
        'name = "v"\ntasks = ["GridWorld-MarsRover-v0"]\nseeds = 2\n[[algorithms.rcpo]]\n'
        '[[algorithms.rcpo]]\nvariant = "margin0.7"\nlimit_margin = 0.7\nseeds = [5, 6, 7]\n'
    )
    runs = load_suite(path).runs
    assert [(c.label, c.seed) for c in runs] == [("rcpo", 0), ("rcpo", 1)] + [("rcpo-margin0.7", s) for s in (5, 6, 7)]
    assert {c.limit_margin for c in runs if c.variant} == {0.7}
    path.write_text('name = "v"\ntasks = ["GridWorld-MarsRover-v0"]\n[[algorithms.rcpo]]\nseeds = [-1, "x"]\n')
    with pytest.raises(ConfigError, match=r"algorithms\.rcpo\[0\]: seeds=\[-1, 'x'\] must be"):
        load_suite(path)


HIGHWAY_TUNING = (
    "results/highway-tune/runs",
    "results/highway-settle/runs",
    "results/highway-tune-fixed/runs",
    "results/highway-tune-speed/runs",
)


def test_highway_tuning_runs_are_held_out():
    """Highway tuning on held-out seeds only; no reported or committed run shares a config hash or a seed with one."""
    from benchmark.store import scan

    suites = SUITES[0].parent
    tune = [
        c
        for name in ("highway-tune", "highway-settle", "highway-tune-fixed")
        for c in load_suite(suites / f"{name}.toml").runs
    ]
    assert {c.task for c in tune} == {"Highway-Collision-v1"} and min(c.seed for c in tune) >= 100
    tuned = {c.config_hash for c in tune} | {c.config_hash for c in load_suite(suites / "highway-tune-speed.toml").runs}
    for folder in HIGHWAY_TUNING:
        tuned |= {s.manifest["config_hash"] for s in scan(ROOT / folder)}
    reported = load_suite(suites / "highway.toml").runs
    assert not tuned & {c.config_hash for c in reported} and max(c.seed for c in reported) < 100
    committed = ROOT / "results" / "highway" / "runs"
    assert not tuned & {s.manifest["config_hash"] for s in scan(committed)}


def tuned_fixed_grid(summary: pd.DataFrame, alpha: float = 0.1) -> list[float]:
    """highway-tune-fixed.toml's adoption rule, applied to its runs: the value with the highest mean return among
    those whose final crash rate is <= α on every seed, its two neighbours on the grid, and 1, 10, 100."""
    fixed = summary[summary["algo"] == "fixed"]
    grid = sorted(fixed["penalty"].unique())
    by = fixed.groupby("penalty")
    eligible = by.filter(lambda g: len(g) == 3 and (g["final_constraint"] <= alpha).all())
    best = eligible.groupby("penalty")["final_return"].mean().idxmax()
    i = grid.index(best)
    return sorted({*grid[max(i - 1, 0) : i + 2], 1.0, 10.0, 100.0})


def test_the_highway_suite_is_the_issue_protocol():
    """Issue 36.3: both tasks (Collision, and Speed-v2, the one that binds) × (RCPO, unconstrained, fixed penalties)
    × >= 5 seeds on seed scheme 2 at 150k, one DQN/RCPO setting for both; Collision's fixed grid is the tuning
    rule's outcome on the committed tuning runs, Speed-v2's brackets RCPO's calibration λ; the untrained reference
    drivers beside them; every tuning folder named, none sharing a run with the suite."""
    from benchmark.report.load import tuning_record

    suites = SUITES[0].parent
    suite = load_suite(suites / "highway.toml")
    assert {c.task for c in suite.runs} == {"Highway-Collision-v1", "Highway-Speed-v2"}
    assert {c.seed for c in suite.runs} == set(range(5)) and {c.seed_scheme for c in suite.runs} == {2}
    assert {c.algo for c in suite.runs} == {"rcpo", "fixed", "unconstrained", "scripted"}
    assert not any(c.variant for c in suite.runs), "one RCPO row, the setting chosen before the sweep"
    trained = [c for c in suite.runs if c.algo != "scripted"]
    settings = {(c.steps, c.multiplier_lr, c.limit_margin, tuple(sorted(c.learner_params.items()))) for c in trained}
    assert len(settings) == 1, "the same DQN and RCPO settings on both tasks"
    assert next(iter(settings))[:3] == (150_000, 0.1, 0.5)
    assert {(c.task, c.penalty_shape) for c in trained} == {
        ("Highway-Collision-v1", "classic"),
        ("Highway-Speed-v2", "centered"),
    }
    assert len({c.eval_episodes for c in suite.runs}) == 1, "the references are scored on as many episodes"
    for task in ("Highway-Collision-v1", "Highway-Speed-v2"):
        labels = {c.label for c in suite.runs if c.task == task and c.algo == "scripted"}
        assert labels == {"scripted-slower", "scripted-gap"}

    def grid(task):
        return sorted({c.penalty for c in suite.runs if c.algo == "fixed" and c.task == task})

    tuning = pd.read_csv(ROOT / "results" / "highway-tune-fixed" / "summary.csv")
    complete = len(load_suite(suites / "highway-tune-fixed.toml").runs)
    assert len(tuning) == complete, "the grid is chosen from the complete tuning sweep"
    assert grid("Highway-Collision-v1") == tuned_fixed_grid(tuning)
    speed = pd.read_csv(ROOT / "results" / "highway-tune-speed" / "summary.csv")
    lam = speed.loc[speed["algo"] == "rcpo", "final_multiplier"]
    values = grid("Highway-Speed-v2")
    assert len(values) == 4 and len({round(b / a, 2) for a, b in itertools.pairwise(values)}) == 1
    assert round(values[1] / values[0], 2) == round(10**0.5, 2)
    assert values[1] < lam.min() and lam.max() < values[2], "two values below RCPO's calibration λ, two above"
    assert suite.tuning == HIGHWAY_TUNING
    for folder in suite.tuning:
        record = tuning_record(folder, suite.runs)
        assert record["shared_hashes"] == record["shared_seeds"] == 0, folder


def test_the_report_lists_the_tuning_runs_and_their_overlap_with_the_suite(tmp_path):
    """`tuning` in a suite: the report's record of the tuning runs, and an overlap is counted, not hidden."""
    from benchmark.report.load import tuning_record

    suites = SUITES[0].parent
    reported = load_suite(suites / "highway.toml")
    record = tuning_record("results/highway-tune/runs", reported.runs)
    assert (
        set(record["tasks"]) == {"Highway-Collision-v1"}
        and min(record["tasks"]["Highway-Collision-v1"]["seeds"]) >= 100
    )
    assert record["shared_hashes"] == record["shared_seeds"] == 0
    # Reporting the tuning suite's own runs would be in-sample: every one of them is counted.
    tuned = load_suite(suites / "highway-tune.toml").runs
    overlap = tuning_record("results/highway-tune/runs", tuned)
    assert overlap["shared_hashes"] >= len(tuned) and overlap["shared_seeds"] == overlap["runs"]
    path = tmp_path / "t.toml"
    path.write_text('tasks = ["GridWorld-MarsRover-v0"]\ntuning = "runs"\n[algorithms.rcpo]\n')
    with pytest.raises(ConfigError, match=r"tuning='runs' must be a list of folders"):
        load_suite(path)
    path.write_text('tasks = ["GridWorld-MarsRover-v0"]\ndiagnostics = [""]\n[algorithms.rcpo]\n')
    with pytest.raises(ConfigError, match=r"diagnostics=\[''\] must be a list of folders"):
        load_suite(path)
    with pytest.raises(FileNotFoundError, match="tuning folder nowhere/runs"):
        tuning_record("nowhere/runs", tuned)


@pytest.mark.parametrize("name", ["mujoco", "highway"])
def test_committed_run_folders_resume_their_suite(name):
    """Every committed run folder of a reproduction is a complete, undamaged run of its suite, so a fresh clone's
    `make reproduce-<name>` skips exactly those and runs the rest."""
    from benchmark.store import MANIFEST

    suite = load_suite(SUITES[0].parent / f"{name}.toml")
    runs = ROOT / "results" / name / "runs"
    committed = list(runs.rglob(MANIFEST))
    p = plan(suite, runs)
    assert p.complete == len(committed) and not p.failed
    assert len(p.todo) == len(suite.runs) - len(committed)


def test_the_robot_reproduction_is_made_on_one_clean_commit():
    """Issue 35.4: the robot suite runs on one commit, so its committed run folders name one clean commit."""
    manifests = [read_manifest(p.parent) for p in (ROOT / "results" / "mujoco" / "runs").rglob("manifest.json")]
    assert len({m["commit"] for m in manifests}) <= 1 and not any(m["dirty"] for m in manifests)
