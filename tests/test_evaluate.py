"""`rcpo-bench evaluate`: a run re-scored from its saved weights reproduces its eval.csv byte for byte."""

import json
import shutil

import numpy as np
import pytest
import torch

from benchmark.config import recorded_config
from benchmark.store import inspect_run
from tests.conftest import ROOT, cli

PPO_TASK = "Hopper-Torque-v1"
PPO_SETTINGS = ("steps=4096", "num_envs=8", "num_steps_per_env=64", "num_learning_epochs=2", "num_mini_batches=2")
DQN_TASK = "GridWorld-MarsRover-v0"
DQN_SETTINGS = ("learner=dqn", "steps=2000", "learning_starts=500", "period=25", "buffer_size=2000", "batch_size=32")


def _made(out, task: str, settings: tuple[str, ...], episodes: int, algo: str = "rcpo"):
    sets = [arg for s in (*settings, f"eval_episodes={episodes}") for arg in ("--set", s)]
    made = cli("run", task, algo, "--seed", "1", *sets, "--out", str(out))
    assert made.returncode == 0, made.stderr
    return next(out.glob(f"{task}/{algo}/*-s1"))


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
    """A tiny RCPO run on a robot (8 iterations of 8 × 64 steps), 3 evaluation episodes per mode."""
    return _made(tmp_path_factory.mktemp("ppo"), PPO_TASK, PPO_SETTINGS, 3)


@pytest.fixture(scope="module")
def dqn_run(tmp_path_factory):
    """A tiny RCPO run of DQN on the Mars rover, 5 evaluation episodes."""
    return _made(tmp_path_factory.mktemp("dqn"), DQN_TASK, DQN_SETTINGS, 5)


@pytest.fixture(scope="module")
def untrained_run(tmp_path_factory):
    """A ``do-nothing`` run: no weights, its policy rebuilt from the config (which records no learner)."""
    return _made(tmp_path_factory.mktemp("untrained"), PPO_TASK, (), 2, algo="do-nothing")


def _copy(run, tmp_path):
    return shutil.copytree(run, tmp_path / run.name)


@pytest.mark.e2e
@pytest.mark.parametrize("made", ["ppo_run", "dqn_run", "untrained_run"])
def test_a_run_rescored_from_its_weights_is_identical(made, request, tmp_path):
    run = request.getfixturevalue(made)
    out = tmp_path / "kept" / "eval.csv"
    result = cli("evaluate", str(run), "--out", str(out))
    assert (result.returncode, result.stdout) == (0, "identical\n"), result.stderr
    assert out.read_bytes() == (run / "eval.csv").read_bytes()


@pytest.mark.e2e
@pytest.mark.parametrize("name", ["gridworld", "highway", "mujoco"])
def test_a_committed_reproduction_run_rescores_from_its_committed_weights(name, tmp_path):
    """A reproduction's committed run folders keep their final policy, so a reader re-scores one without training."""
    runs = sorted(p.parent for p in (ROOT / "results" / name / "runs").rglob("model.pt"))
    if not runs:
        pytest.skip(f"results/{name}/runs holds no committed run with weights yet")
    result = cli("evaluate", str(runs[0]), "--out", str(tmp_path / "eval.csv"))
    assert (result.returncode, result.stdout) == (0, "identical\n"), result.stderr
    assert (tmp_path / "eval.csv").read_bytes() == (runs[0] / "eval.csv").read_bytes()


@pytest.mark.e2e
def test_the_saved_ppo_weights_are_the_actor_alone(ppo_run):
    state = torch.load(ppo_run / "model.pt", weights_only=True)
    assert set(state) == {"actor_state_dict", "infos"}, "no critic, no optimizer state"
    actor = state["actor_state_dict"]
    # The observation normaliser's statistics are the actor's: rsl-rl updates them once per iteration with the
    # rollout's observations, so over the run they have counted every env step.
    env_steps = json.loads((ppo_run / "manifest.json").read_text())["env_steps"]
    assert actor["obs_normalizer.count"].item() == env_steps == 4096
    assert not torch.equal(actor["obs_normalizer._mean"], torch.zeros_like(actor["obs_normalizer._mean"]))


@pytest.mark.e2e
def test_ppo_weights_do_not_depend_on_the_folder_they_are_saved_in(ppo_run, tmp_path):
    from benchmark.runner import load_trained

    policy = load_trained(ppo_run)
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
        policy.save(tmp_path / name)
    assert (tmp_path / "a" / "model.pt").read_bytes() == (tmp_path / "b" / "model.pt").read_bytes()
    assert (tmp_path / "a" / "model.pt").read_bytes() == (ppo_run / "model.pt").read_bytes()


@pytest.mark.e2e
def test_ppo_load_still_reads_a_full_rsl_rl_checkpoint(ppo_run, tmp_path):
    """Runs saved before the actor-only file hold rsl-rl's whole checkpoint (actor, critic, optimizer)."""
    from baselines import registry
    from benchmark.runner import load_trained

    policy = load_trained(ppo_run)
    policy.runner.save(str(tmp_path / "model.pt"))
    assert "optimizer_state_dict" in torch.load(tmp_path / "model.pt", weights_only=True)
    cfg = recorded_config(json.loads((ppo_run / "manifest.json").read_text())["config"])
    old = registry.make_learner(cfg.learner, cfg.learner_params).load(tmp_path, PPO_TASK)
    obs = np.random.default_rng(0).normal(size=(4, 11))
    for mode in policy.modes:
        policy.seed(7)
        a = policy.act(obs, mode)
        old.seed(7)
        np.testing.assert_array_equal(old.act(obs, mode), a)


@pytest.mark.e2e
def test_an_edited_eval_csv_exits_1_naming_the_first_differing_line(dqn_run, tmp_path):
    run = _copy(dqn_run, tmp_path)
    lines = (run / "eval.csv").read_bytes().split(b"\r\n")
    fields = lines[3].split(b",")
    fields[2] = b"-123.5"  # the third episode's return
    lines[3] = b",".join(fields)
    (run / "eval.csv").write_bytes(b"\r\n".join(lines))
    result = cli("evaluate", str(run))
    assert result.returncode == 1 and result.stderr == "", "same task, same CPU: nothing else to note"
    assert result.stdout.count("\n") == 1 and result.stdout.startswith("line 4 of eval.csv differs: ")
    assert "-123.5" in result.stdout


@pytest.mark.e2e
def test_a_folder_without_weights_exits_2_with_one_line(dqn_run, tmp_path):
    run = _copy(dqn_run, tmp_path)
    (run / "model.pt").unlink()
    assert inspect_run(run).status == "complete", "a committed run without weights is still complete"
    result = cli("evaluate", str(run))
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr.count("\n") == 1 and str(run) in result.stderr and "no model.pt" in result.stderr


@pytest.mark.e2e
def test_edited_weights_are_refused_as_the_store_refuses_them(dqn_run, tmp_path):
    run = _copy(dqn_run, tmp_path)
    weights = bytearray((run / "model.pt").read_bytes())
    weights[-30] ^= 1
    (run / "model.pt").write_bytes(bytes(weights))
    assert inspect_run(run).status == "damaged"
    result = cli("evaluate", str(run))
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    assert "model.pt: its SHA-256 differs" in result.stderr


@pytest.mark.e2e
def test_not_a_complete_run_or_an_unknown_task_exits_2_naming_the_folder(dqn_run, tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    result = cli("evaluate", str(empty))
    assert result.returncode == 2 and f"{empty}: no manifest.json" in result.stderr

    running = _copy(dqn_run, tmp_path / "running")
    manifest = json.loads((running / "manifest.json").read_text())
    (running / "manifest.json").write_text(json.dumps({**manifest, "status": "running"}))
    result = cli("evaluate", str(running))
    assert result.returncode == 2 and f"{running}: status 'running'" in result.stderr

    unknown = _copy(dqn_run, tmp_path / "unknown")
    config = {**manifest["config"], "task": "GridWorld-Nowhere-v0"}
    renamed = {**manifest, "config": config, "config_hash": recorded_config(config).config_hash}
    (unknown / "manifest.json").write_text(json.dumps(renamed))
    result = cli("evaluate", str(unknown))
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    assert str(unknown) in result.stderr and "GridWorld-Nowhere-v0" in result.stderr


def test_out_may_not_be_the_runs_own_eval_csv(tmp_path):
    result = cli("evaluate", str(tmp_path), "--out", str(tmp_path / "eval.csv"))
    assert result.returncode == 2 and "the run's own eval.csv" in result.stderr
