"""OmniSafe's logs as our run folders (`benchmark.peers.omnisafe`), on a small synthetic progress.csv."""

import csv
import json
import sys
from pathlib import Path

import pytest

from benchmark.aggregate import collect
from benchmark.config import ConfigError
from benchmark.peers import omnisafe
from benchmark.report.load import load
from benchmark.runner import EVAL_COLUMNS, METRIC_COLUMNS
from benchmark.store import check_files, read_manifest
from benchmark.suite import load_suite

# Two epochs as OmniSafe 0.5.0 logs them (a subset of its columns, in its order; PPO-Lag's multiplier column).
PROGRESS = [
    {
        "Metrics/EpRet": "10.5",
        "Metrics/EpCost": "40.0",
        "Metrics/EpLen": "20.0",
        "Train/Epoch": "0.0",
        "Train/Entropy": "1.4",
        "TotalEnvSteps": "2000.0",
        "Loss/Loss_pi": "-0.02",
        "Loss/Loss_reward_critic": "17.5",
        "Loss/Loss_cost_critic": "0.4",
        "Time/Total": "39.5",
        "Metrics/LagrangeMultiplier": "0.0",
    },
    {
        "Metrics/EpRet": "23.25",
        "Metrics/EpCost": "12.0",
        "Metrics/EpLen": "21.5",
        "Train/Epoch": "1.0",
        "Train/Entropy": "1.3",
        "TotalEnvSteps": "4000.0",
        "Loss/Loss_pi": "-0.03",
        "Loss/Loss_reward_critic": "64.5",
        "Loss/Loss_cost_critic": "7.5",
        "Time/Total": "73.75",
        "Metrics/LagrangeMultiplier": "0.5",
    },
]
EVAL = [
    {"episode": 0, "return": 18.0, "cost": 0.0, "length": 25, "policy": "stochastic"},
    {"episode": 1, "return": 54.0, "cost": 14.0, "length": 34, "policy": "stochastic"},
    {"episode": 0, "return": 50.0, "cost": 30.0, "length": 30, "policy": "deterministic"},
    {"episode": 1, "return": 52.0, "cost": 26.0, "length": 31, "policy": "deterministic"},
]
RESULT = {
    "omnisafe_version": "0.5.0",
    "safety_gymnasium_version": "1.0.0",
    "torch_version": "2.14.1",
    "python": "3.10.13",
    "config": {"algo": "PPOLag", "lagrange_cfgs": {"cost_limit": 25.0}},
    "custom_cfgs": {"seed": 3},
    "model": "epoch-2.pt",
    "wall_s": 80.25,
    "eval": EVAL,
}


def write_progress(path, rows):
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path


@pytest.fixture
def converted(tmp_path):
    progress = write_progress(tmp_path / "progress.csv", PROGRESS)
    config = omnisafe.peer_config("Hopper-Velocity-v1", "ppo-lag", 3, 4000, 2000, 2)
    directory = omnisafe.convert(progress, RESULT, config, tmp_path / "runs", limit=25.0)
    return tmp_path / "runs", directory, config


def read_rows(path):
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def test_metrics_rows_map_progress_columns_per_epoch(converted):
    _, directory, _ = converted
    rows = read_rows(directory / "metrics.csv")
    assert list(rows[0])[: len(METRIC_COLUMNS)] == METRIC_COLUMNS
    assert [int(r["env_steps"]) for r in rows] == [2000, 4000]
    assert [float(r["wall_s"]) for r in rows] == [39.5, 73.75]
    assert [float(r["ep_return"]) for r in rows] == [10.5, 23.25]
    assert [float(r["ep_cost"]) for r in rows] == [float(r["constraint_estimate"]) for r in rows] == [40.0, 12.0]
    assert [float(r["multiplier"]) for r in rows] == [0.0, 0.5]
    assert [float(r["value_loss"]) for r in rows] == [17.5, 64.5]
    assert [r["episodes"] for r in rows] == ["", ""]  # OmniSafe does not log it: left empty, not invented


def test_eval_rows_and_summary_by_policy(converted):
    _, directory, _ = converted
    rows = read_rows(directory / "eval.csv")
    assert list(rows[0]) == EVAL_COLUMNS
    assert {int(r["env_steps"]) for r in rows} == {4000}
    assert [r["policy"] for r in rows] == ["stochastic"] * 2 + ["deterministic"] * 2
    s = read_manifest(directory)["summary"]
    assert s["eval_return"] == 36.0 and s["eval_constraint"] == 7.0  # (18 + 54) / 2, (0 + 14) / 2
    assert s["eval_return_deterministic"] == 51.0 and s["eval_constraint_deterministic"] == 28.0
    assert s["final_multiplier"] == 0.5 and s["eval_episodes"] == 2


def test_manifest_names_omnisafe_and_is_complete(converted):
    root, directory, config = converted
    m = read_manifest(directory)
    assert m["status"] == "complete" and m["error"] is None
    assert directory == root / "Hopper-Velocity-v1" / "omnisafe-ppo-lag" / f"{m['config_hash']}-s3"
    assert m["peer"]["name"] == "omnisafe" and m["peer"]["version"] == "0.5.0" and m["peer"]["algo"] == "PPOLag"
    assert m["peer"]["env_id"] == "SafetyHopperVelocity-v1" and m["peer"]["config"] == RESULT["config"]
    assert m["packages"]["omnisafe"] == "0.5.0" and m["python"] == "3.10.13"
    assert m["config_hash"] == omnisafe.config_hash(config) and m["env_steps"] == 4000 and m["wall_s"] == 80.25
    check_files(directory, m)  # the recorded sizes and hashes are the files'


def test_our_tables_read_the_converted_run(converted):
    root, _, _ = converted
    summary, curves = collect(root)
    row = summary.iloc[0]
    assert (row["label"], row["seed"], row["limit"]) == ("omnisafe-ppo-lag", 3, 25.0)
    assert row["final_return"] == 36.0 and bool(row["feasible"])  # mean episode cost 7 <= 25
    assert not curves.empty


def test_config_hash_covers_what_defines_the_run():
    base = omnisafe.peer_config("Hopper-Velocity-v1", "rcpo", 0, 40_000, None, 10)
    assert omnisafe.config_hash(base) == omnisafe.config_hash(dict(reversed(base.items())))
    for change in ({"seed": 1}, {"steps": 2000}, {"peer_algo": "PPOLag"}, {"steps_per_epoch": 500}):
        assert omnisafe.config_hash({**base, **change}) != omnisafe.config_hash(base)


def test_env_ids_and_bad_input_named():
    assert omnisafe.env_id("HalfCheetah-Velocity-v1") == "SafetyHalfCheetahVelocity-v1"
    with pytest.raises(omnisafe.PeerError, match="Hopper-Torque-v1"):
        omnisafe.env_id("Hopper-Torque-v1")
    with pytest.raises(omnisafe.PeerError, match="'trpo'"):
        omnisafe.peer_config("Hopper-Velocity-v1", "trpo", 0, 1000, None, 10)
    with pytest.raises(omnisafe.PeerError, match="--steps 1000, --steps-per-epoch 2000"):
        omnisafe.peer_config("Hopper-Velocity-v1", "rcpo", 0, 1000, 2000, 10)
    with pytest.raises(omnisafe.PeerError, match="--steps 4000 is under OmniSafe's epoch of 20,000"):
        omnisafe.peer_config("Hopper-Velocity-v1", "rcpo", 0, 4000, None, 10)


def test_progress_without_a_needed_column_is_refused(tmp_path):
    rows = [{k: v for k, v in PROGRESS[0].items() if k != "TotalEnvSteps"}]
    with pytest.raises(ValueError, match="TotalEnvSteps"):
        omnisafe.metrics_rows(write_progress(tmp_path / "progress.csv", rows))


def test_missing_environment_is_one_line_and_exit_2(tmp_path, capsys):
    code = omnisafe.main(["--venv", str(tmp_path / "none"), "--out", str(tmp_path / "runs")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "no OmniSafe 0.5.0 environment" in err
    assert not (tmp_path / "runs").exists()


def test_unknown_algorithm_is_exit_2(tmp_path, capsys):
    assert omnisafe.main(["--algos", "sac", "--venv", str(tmp_path)]) == 2
    assert "'sac'" in capsys.readouterr().err


SUITE = """name = "peer-suite"
tasks = ["Hopper-Velocity-v1", "Swimmer-Velocity-v1"]
seeds = 2
steps = 4000

[algorithms.unconstrained]

[peers.omnisafe]
algos = ["ppo-lag", "rcpo"]
seeds = [3]
steps_per_epoch = 2000
eval_episodes = 2
"""


def test_a_suite_declares_the_peer_s_runs_as_its_runner_makes_them(tmp_path):
    path = tmp_path / "suite.toml"
    path.write_text(SUITE)
    suite = load_suite(path)
    peers = omnisafe.suite_runs(suite)
    assert len(suite.runs) == 4 and len(peers) == 4  # 2 tasks x 2 seeds; 2 tasks x 2 algorithms x 1 seed
    expected = omnisafe.peer_config("Hopper-Velocity-v1", "ppo-lag", 3, 4000, 2000, 2)
    assert peers[0] == expected and peers[1]["algo"] == "omnisafe-rcpo" and peers[2]["task"] == "Swimmer-Velocity-v1"
    table = {"tasks": ["Hopper-Velocity-v1"], "algos": ["ppo-lag"], "seeds": [3], "steps": 4000}
    assert omnisafe.suite_configs({**table, "steps_per_epoch": 2000, "eval_episodes": 2}) == [expected]


def test_the_runner_plans_the_same_runs_from_flags_and_from_the_suite(tmp_path, monkeypatch):
    path = tmp_path / "suite.toml"
    path.write_text(SUITE)
    planned = []
    monkeypatch.setattr(omnisafe, "peer_python", lambda venv: tmp_path / "python")
    monkeypatch.setattr(omnisafe, "run_one", lambda config, *_: planned.append(config) or tmp_path)
    flags = ["--tasks", "Hopper-Velocity-v1", "Swimmer-Velocity-v1", "--algos", "ppo-lag", "rcpo", "--seeds", "3"]
    assert omnisafe.main([*flags, "--steps", "4000", "--steps-per-epoch", "2000", "--eval-episodes", "2"]) == 0
    assert omnisafe.main(["--suite", str(path)]) == 0
    assert len(planned) == 8 and planned[:4] == planned[4:] == omnisafe.suite_runs(load_suite(path))


@pytest.mark.parametrize(
    "table, needle",
    [
        ('algos = ["trpo"]', "peers.omnisafe: algos=['trpo'] must be a non-empty list of rcpo, ppo-lag, cppo-pid"),
        ('tasks = ["Ant-Velocity-v1"]', "peers.omnisafe: tasks=['Ant-Velocity-v1'] must be a non-empty list of"),
        ("seeds = 0", "peers.omnisafe: seeds=0 must be a positive count"),
        ("eval_episodes = 1.5", "peers.omnisafe: eval_episodes=1.5 must be an int"),
        ("budget = 5", "peers.omnisafe: unknown key 'budget' (allowed: algos, eval_episodes, seeds, steps,"),
        ("steps = 1000", "peers.omnisafe: --steps 1000 is under OmniSafe's epoch"),
    ],
)
def test_a_bad_peer_table_is_refused_with_the_file_and_key(tmp_path, table, needle):
    path = tmp_path / "suite.toml"
    path.write_text(SUITE.split("[peers.omnisafe]")[0] + "[peers.omnisafe]\n" + table + "\n")
    with pytest.raises(ConfigError) as e:
        omnisafe.suite_runs(load_suite(path))
    assert str(e.value).startswith(f"{path}: ") and needle in str(e.value)


def test_an_unknown_peer_is_refused(tmp_path):
    path = tmp_path / "suite.toml"
    path.write_text(SUITE.replace("[peers.omnisafe]", "[peers.safepo]"))
    with pytest.raises(ConfigError, match=r"peers\.safepo: unknown peer"):
        load_suite(path)


def test_a_suite_report_reads_and_counts_the_peer_s_runs(tmp_path):
    path = tmp_path / "suite.toml"
    path.write_text(SUITE)
    config = omnisafe.suite_runs(load_suite(path))[0]
    runs = tmp_path / "runs"
    omnisafe.convert(write_progress(tmp_path / "progress.csv", PROGRESS), RESULT, config, runs, limit=25.0)
    other = omnisafe.peer_config("Hopper-Velocity-v1", "ppo-lag", 4, 4000, 2000, 2)  # not the suite's: left out
    omnisafe.convert(tmp_path / "progress.csv", RESULT, other, runs, limit=25.0)
    result = load(runs, suite=path)
    assert list(result.summary["label"]) == ["omnisafe-ppo-lag"] and list(result.summary["seed"]) == [3]
    assert (result.provenance["runs"], result.provenance["suite_runs"]) == (1, 8)


def test_the_runner_takes_a_suite_or_flags_not_both(tmp_path, capsys):
    path = tmp_path / "suite.toml"
    path.write_text(SUITE)
    assert omnisafe.main(["--suite", str(path), "--seeds", "0", "--venv", str(tmp_path)]) == 2
    assert "--seeds cannot be given with it" in capsys.readouterr().err
    path.write_text(SUITE.split("[peers.omnisafe]")[0])
    assert omnisafe.main(["--suite", str(path), "--venv", str(tmp_path)]) == 2
    assert "declares no OmniSafe runs" in capsys.readouterr().err


# A stand-in for OmniSafe's driver: reads the spec it is given, writes OmniSafe's progress.csv and the driver's
# result.json (or fails when the spec's algorithm is "Boom"), so `run_one` and `throughput` run without OmniSafe.
FAKE_DRIVER = """
import csv, json, sys
from pathlib import Path
spec = json.loads(Path(sys.argv[1]).read_text())
if spec["algo"] == "Boom":
    sys.exit("the driver failed")
log_dir = Path(spec["log_dir"])
rows = {progress}
with (log_dir / "progress.csv").open("w", newline="") as f:
    writer = csv.DictWriter(f, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
(log_dir / "calls").write_text(str(int((log_dir / "calls").read_text() if (log_dir / "calls").exists() else 0) + 1))
result = {result}
result["run_dir"] = str(log_dir)
result["seed_given"] = spec["seed"]
(log_dir / "result.json").write_text(json.dumps(result))
"""


@pytest.fixture
def fake_driver(tmp_path, monkeypatch):
    script = tmp_path / "driver.py"
    script.write_text(FAKE_DRIVER.format(progress=repr(PROGRESS), result=repr(RESULT)))
    monkeypatch.setattr(omnisafe, "DRIVER", script)
    return Path(sys.executable)


def test_run_one_trains_converts_and_skips_a_complete_run(tmp_path, fake_driver):
    config = omnisafe.peer_config("Hopper-Velocity-v1", "ppo-lag", 3, 4000, 2000, 2)
    logs = tmp_path / "logs"
    directory = omnisafe.run_one(config, tmp_path / "runs", fake_driver, logs, limit=25.0)
    manifest = read_manifest(directory)
    assert manifest["status"] == "complete" and manifest["config_hash"] == omnisafe.config_hash(config)
    assert manifest["summary"]["eval_return"] == pytest.approx((18.0 + 54.0) / 2)
    assert manifest["peer"]["process_wall_s"] > 0
    assert (directory / "run.log").exists()
    (log_dir,) = logs.iterdir()
    assert (log_dir / "calls").read_text() == "1"
    # Seeded from the run's seed tree, not with the seed itself: the spec carries the train-env stream's seed.
    assert json.loads((log_dir / "result.json").read_text())["seed_given"] != 3
    assert omnisafe.run_one(config, tmp_path / "runs", fake_driver, logs, limit=25.0) == directory
    assert (log_dir / "calls").read_text() == "1"  # complete, so not trained again


def test_a_failing_driver_names_its_log(tmp_path, fake_driver):
    config = {**omnisafe.peer_config("Hopper-Velocity-v1", "ppo-lag", 3, 4000, 2000, 2), "peer_algo": "Boom"}
    with pytest.raises(RuntimeError, match=r"OmniSafe Boom on SafetyHopperVelocity-v1 failed; see .*run\.log"):
        omnisafe.run_one(config, tmp_path / "runs", fake_driver, tmp_path / "logs", limit=25.0)
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").rglob("manifest.json"))


def test_throughput_is_steps_per_second_between_first_and_last_epoch(tmp_path, fake_driver):
    rate = omnisafe.throughput(fake_driver, "Hopper-Velocity-v1", "ppo-lag", 4000, 2000, tmp_path / "logs")
    assert rate == pytest.approx((4000 - 2000) / (73.75 - 39.5))
