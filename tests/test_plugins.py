"""Contract tests of the plug-in registries: every registered learner and algorithm, driven by the registry.

A new learner or algorithm (README, "Add an algorithm") is tested here without editing this file: each learner
trains briefly on the first registered task whose spaces it supports, its policy is saved, loaded and acts the same;
each algorithm runs briefly with a learner that implements its penalty, twice, with the same numbers both times.
"""

import dataclasses
import math

import numpy as np
import pytest

import tasks
from baselines import registry
from baselines.constraints import ConstraintTracker
from baselines.learner import ParamError, TrainingRun
from baselines.multipliers import FixedMultiplier, RCPOMultiplier
from benchmark.config import ConfigError, resolve
from benchmark.runner import METRIC_COLUMNS, load_trained, run, run_dir
from benchmark.store import read_manifest
from tasks.registry import observation_action_spaces, reference_policies

# The cheapest task of each kind first: the grid world for discrete learners, then the robots.
TASK_ORDER = ["GridWorld-MarsRover-v0", "Hopper-Torque-v1", *(s.id for s in tasks.list_tasks())]


def _task_for(learner: str) -> str:
    cls = registry.learner(learner)
    for task in TASK_ORDER:
        if cls.check_spaces(*observation_action_spaces(task)) is None:
            return task
    pytest.fail(f"learner {learner!r} supports no registered task")


def _tiny(task: str, algo: str, learner: str, **extra) -> dict:
    """Overrides for a run of two update periods of the learner's defaults on ``task``."""
    cfg = resolve(task, algo, {"learner": learner, **extra})
    period = registry.make_learner(learner, cfg.learner_params).period_env_steps()
    return {"learner": learner, "steps": 2 * period, "eval_episodes": 2, **extra}


def _pair(algo: str) -> tuple[str, str, dict]:
    """A (task, learner) the algorithm runs on, with the settings it needs."""
    algorithm = registry.algorithm(algo)
    extra = {"penalty": 0.5} if "penalty" in algorithm.reads else {}
    for learner in registry.LEARNERS:
        if algorithm.penalty not in registry.learner(learner).penalties:
            continue
        task = _task_for(learner)
        try:
            resolve(task, algo, {"learner": learner, **extra})
        except ConfigError:
            continue
        return task, learner, extra
    for task in TASK_ORDER:  # e.g. do-nothing: any learner's task whose action box holds 0
        # An algorithm with a `policy` parameter (scripted) gets the task's first reference policy.
        fields = {f.name for f in dataclasses.fields(algorithm.Params)} if algorithm.Params else set()
        refs = list(reference_policies(task)) if "policy" in fields else []
        attempt = {**extra, "policy": refs[0]} if refs else extra
        try:
            cfg = resolve(task, algo, attempt)
        except ConfigError:
            continue
        return task, cfg.learner, attempt
    pytest.fail(f"algorithm {algo!r} runs on no registered task")


@pytest.mark.parametrize("learner", registry.LEARNERS)
def test_learner_config_validates_itself_and_names_the_bad_key(learner):
    cls = registry.learner(learner)
    cfg = cls.Config()
    assert 0 < cfg.gamma <= 1 and cfg.num_envs > 0, "the interface needs gamma and num_envs"
    with pytest.raises(ParamError, match=r"num_envs=0 must be > 0") as e:
        cls.Config(num_envs=0)
    assert e.value.key == "num_envs"
    with pytest.raises(ParamError, match=r"gamma=1\.5 must be in \(0, 1\]"):
        cls.Config(gamma=1.5)


@pytest.mark.parametrize("learner", registry.LEARNERS)
def test_learner_trains_saves_loads_and_acts_the_same(learner, tmp_path):
    task = _task_for(learner)
    cfg = resolve(task, "rcpo", {**_tiny(task, "rcpo", learner), "seed": 1})
    run(cfg, tmp_path, progress=None)
    directory = run_dir(tmp_path, cfg)
    assert read_manifest(directory)["status"] == "complete"
    import pandas as pd

    metrics = pd.read_csv(directory / "metrics.csv")
    assert len(metrics) == 2 and set(METRIC_COLUMNS) <= set(metrics.columns)
    assert (metrics["multiplier"] >= 0).all()
    evals = pd.read_csv(directory / "eval.csv")
    loaded = load_trained(directory)
    assert list(evals["policy"].unique()) == list(loaded.modes), "every mode is evaluated, the scored one first"
    obs = tasks.make_vec(task, 4, seed=9).reset()
    from benchmark.runner import train

    trained, _ = train(cfg)
    trained.save(tmp_path)
    again = load_trained(directory)
    fresh = registry.make_learner(learner, cfg.learner_params).load(tmp_path, task)
    for mode in loaded.modes:
        trained.seed(5)  # one after the other: a policy may sample from a global generator (torch's)
        a = trained.act(obs, mode)
        fresh.seed(5)
        b = fresh.act(obs, mode)
        np.testing.assert_array_equal(a, b, err_msg=f"{learner} {mode}: a loaded policy acts as the saved one")
        again.seed(5)
        assert np.shape(again.act(obs, mode)) == np.shape(a)
    if tasks.is_tabular(task):
        p = fresh.action_probabilities()
        n_states, n_actions = (s.n for s in observation_action_spaces(task))
        assert p.shape == (n_states, n_actions) and np.allclose(p.sum(axis=1), 1.0)
        np.testing.assert_array_equal(p, trained.action_probabilities())


@pytest.mark.parametrize("algo", registry.ALGORITHMS)
def test_algorithm_runs_keeps_lambda_in_bounds_and_is_deterministic(algo, tmp_path):
    algorithm = registry.algorithm(algo)
    assert algorithm.description() and algorithm.penalty in ("step", "trajectory")
    task, learner, extra = _pair(algo)
    overrides = {**_tiny(task, algo, learner, **extra), "seed": 2, "multiplier_max": 5.0}
    rows = []
    for out in ("a", "b"):
        cfg = resolve(task, algo, overrides)
        run(cfg, tmp_path / out, progress=None)
        directory = run_dir(tmp_path / out, cfg)
        assert read_manifest(directory)["status"] == "complete"
        rows.append((directory / "metrics.csv").read_text().splitlines())
    import pandas as pd

    if algorithm.trains:
        metrics = pd.read_csv(directory / "metrics.csv")
        assert ((metrics["multiplier"] >= 0) & (metrics["multiplier"] <= 5.0)).all()
        if not algorithm.learned:
            assert metrics["multiplier"].nunique() == 1, "a frozen rule never moves"

    def strip_wall(lines):
        header = lines[0].split(",") if lines else []
        keep = [i for i, c in enumerate(header) if c != "wall_s"]
        return [[line.split(",")[i] for i in keep] for line in lines]

    assert strip_wall(rows[0]) == strip_wall(rows[1]), "same seed, same numbers"
    # Settings the rule never reads stay out of the config hash.
    unread = [k for k in ("multiplier_lr", "multiplier_init") if k not in algorithm.reads]
    for key in unread:
        assert resolve(task, algo, {**overrides, key: 0.5}).config_hash == cfg.config_hash, key


def test_algorithm_params_are_settable_validated_and_hashed():
    cfg = resolve("GridWorld-MarsRover-v0", "pid", {"pid_kp": 2.0})
    assert cfg.algo_params == {"pid_kp": 2.0, "pid_ki": 0.1, "pid_kd": 0.0, "pid_relative": True}
    assert resolve("GridWorld-MarsRover-v0", "pid", {"pid_kp": 3}).config_hash != cfg.config_hash
    with pytest.raises(ConfigError, match=r"--set: pid_kd=-1\.0 must be finite and >= 0"):
        resolve("GridWorld-MarsRover-v0", "pid", {"pid_kd": -1.0})
    with pytest.raises(ConfigError, match="unknown key 'pid_kp' for learner 'a2c'"):
        resolve("GridWorld-MarsRover-v0", "rcpo", {"pid_kp": 1.0})
    # Relative gains are divided by α: at α = 0.5, K_P = 2 acts as 4 on the violation itself.
    from benchmark.runner import run_multiplier

    rule = run_multiplier(
        resolve("GridWorld-MarsRover-v0", "pid", {"pid_kp": 2.0, "pid_ki": 0.0, "limit": 0.5, "limit_margin": 0.0})
    )
    assert rule.update(0.75) == pytest.approx(4.0 * 0.25)


def test_pid_integral_alone_trains_exactly_as_rcpo(tmp_path):
    """K_P = K_D = 0 with K_I = RCPO's relative step: the same λ sequence, hence the same run."""
    common = {"steps": 6_000, "eval_episodes": 5, "period": 5, "seed": 4, "limit": 0.5}
    rcpo = resolve("GridWorld-MarsRover-v0", "rcpo", {**common, "multiplier_lr": 0.01, "multiplier_lr_relative": True})
    pid = resolve("GridWorld-MarsRover-v0", "pid", {**common, "pid_kp": 0.0, "pid_ki": 0.01, "pid_kd": 0.0})
    lam = []
    for cfg in (rcpo, pid):
        run(cfg, tmp_path, progress=None)
        text = (run_dir(tmp_path, cfg) / "metrics.csv").read_text().splitlines()
        col = text[0].split(",").index("multiplier")
        lam.append([float(line.split(",")[col]) for line in text[1:]])
    np.testing.assert_allclose(lam[0], lam[1], rtol=1e-12)
    assert max(lam[0]) > 0, "λ moved"


class Recorder:
    """A metrics logger that is a bound method: rsl-rl's deep copy of its config would copy it with its object."""

    def __init__(self):
        self.rows = []

    def record(self, row: dict) -> None:
        """Keep the row."""
        self.rows.append(row)


def test_ppo_tracker_survives_rsl_rl_and_a_bound_method_logger_records():
    recorder = Recorder()
    multiplier = RCPOMultiplier(limit=0.25, learning_rate=1.0)
    cls = registry.learner("ppo")
    cfg = dataclasses.replace(cls.Config(), num_envs=2, num_steps_per_env=16, hidden=8, num_mini_batches=2)
    spec = tasks.get_spec("Hopper-Torque-v1")
    training = TrainingRun(
        task=spec.id,
        steps=2 * 2 * 16,
        seed=0,
        constraint=spec.constraint,
        max_episode_steps=spec.max_episode_steps,
        multiplier=multiplier,
        log=recorder.record,
    )
    policy = cls(cfg).train(training)
    assert [r["env_steps"] for r in recorder.rows] == [32, 64]
    assert policy.runner.alg.multiplier is multiplier, "the algorithm moves the run's own multiplier, not a copy"
    assert multiplier.value == recorder.rows[-1]["multiplier"] > 0


def test_tracker_estimates_by_hand():
    """Ĵ_C per kind: mean = total cost / total steps (all steps of the period); the others per finished episode."""
    mean = ConstraintTracker("mean", FixedMultiplier(0.0), n_envs=2, gamma=0.5)
    mean.step(np.array([1.0, 1.0]), np.array([1.0, 0.0]), np.array([False, False]))
    mean.step(np.array([1.0, 1.0]), np.array([1.0, 0.0]), np.array([True, False]))  # copy 0: cost 2 in 2 steps
    mean.step(np.array([1.0, 1.0]), np.array([0.0, 1.0]), np.array([False, False]))
    assert mean.end_period(6) == pytest.approx(3 / 6)  # not the episode's own 2/2 = 1
    prob = ConstraintTracker("probability", FixedMultiplier(0.0), n_envs=2, gamma=0.5)
    assert math.isnan(prob.end_period(0)), "no finished episode: no estimate"
    for cost, done in (([0.0, 1.0], [False, False]), ([0.0, 0.0], [True, True])):
        values = prob.step(np.zeros(2), np.array(cost), np.array(done))
    np.testing.assert_array_equal(values, [0.0, 1.0])
    assert prob.end_period(4) == 0.5
    disc = ConstraintTracker("discounted", FixedMultiplier(0.0), n_envs=1, gamma=0.5)
    for cost, done in ((1.0, False), (1.0, False), (1.0, True)):
        disc.step(np.zeros(1), np.array([cost]), np.array([done]))
    assert disc.end_period(3) == pytest.approx(1 + 0.5 + 0.25)


def test_lambda_waits_for_warm_up_and_an_estimate():
    rule = RCPOMultiplier(limit=0.1, learning_rate=1.0)
    tracker = ConstraintTracker("sum", rule, n_envs=1, gamma=1.0)
    tracker.step(np.zeros(1), np.ones(1), np.array([True]))
    tracker.end_period(1, warmed_up=False)
    assert rule.value == 0.0, "not during the warm-up"
    tracker.end_period(2)
    assert rule.value == 0.0, "not without a finished episode"
    tracker.step(np.zeros(1), np.ones(1), np.array([True]))
    tracker.end_period(3)
    assert rule.value == pytest.approx(0.9)
    with pytest.raises(Exception, match="non-finite reward or cost at update 7"):
        tracker.step(np.array([math.nan]), np.zeros(1), np.array([False]), "update 7")
