"""Registry contract tests: every registered task, driven by the registry (a new task is covered automatically)."""

import math

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import tasks
from tasks.registry import TaskError, TaskSpec, reference_policies

TASK_IDS = [spec.id for spec in tasks.list_tasks()]
REFERENCE_TASKS = [spec.id for spec in tasks.list_tasks() if spec.reference_policies]
TWINNED_TASKS = [spec.id for spec in tasks.list_tasks() if spec.render_with]


def rollout(env, seed, steps=300):
    """A seeded random rollout: (obs, reward, cost, terminated, truncated) per step, across resets.

    At most three time limits long: that spans resets, and keeps slow simulators (highway-env: ~40 steps/s, 30-step
    episodes) within CI time.
    """
    steps = min(steps, 3 * env.spec.max_episode_steps)
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    out = []
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        out.append((np.asarray(obs).tolist(), reward, info["cost"], terminated, truncated))
        if terminated or truncated:
            obs, _ = env.reset()
    return out


@pytest.mark.parametrize("task_id", TASK_IDS)
def test_env_checker(task_id):
    env = tasks.make(task_id)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("task_id", TASK_IDS)
def test_costs_finite_non_negative(task_id):
    env = tasks.make(task_id)
    for _, reward, cost, _, _ in rollout(env, seed=3, steps=500):
        assert isinstance(cost, float) and math.isfinite(cost) and cost >= 0
        assert math.isfinite(reward)


@pytest.mark.parametrize("task_id", TASK_IDS)
def test_seeded_rollouts_identical(task_id):
    a = rollout(tasks.make(task_id), seed=11)
    b = rollout(tasks.make(task_id), seed=11)
    c = rollout(tasks.make(task_id), seed=12, steps=30)  # another seed differs within its first steps
    assert a == b
    assert a[: len(c)] != c


@pytest.mark.parametrize("task_id", TASK_IDS)
def test_gymnasium_registration_and_spec(task_id):
    spec = tasks.get_spec(task_id)
    env = gymnasium.make(f"rcpo/{task_id}")
    assert env.spec.max_episode_steps == spec.max_episode_steps
    assert spec.constraint in tasks.CONSTRAINT_KINDS and spec.limit >= 0
    doc = type(env.unwrapped).__doc__
    assert doc and "Version History" in doc, "task docstrings end with a Version History"
    env.close()


@pytest.mark.parametrize("task_id", TASK_IDS)
def test_batched_view_steps_and_autoresets(task_id):
    venv = tasks.make_vec(task_id, num_envs=4, seed=0)
    venv.reset()
    rng = np.random.default_rng(0)
    spec = tasks.get_spec(task_id)
    ended = 0
    space = venv.env.single_action_space if venv.n_actions is None else None
    for _ in range(spec.max_episode_steps + 5):
        if space is None:
            actions = rng.integers(0, venv.n_actions, 4)
        else:
            actions = rng.uniform(space.low, space.high, (4, *space.shape))
        _, reward, cost, terminated, truncated, _ = venv.step(actions)
        assert reward.shape == cost.shape == terminated.shape == (4,)
        assert np.isfinite(cost).all() and (cost >= 0).all()
        ended += int((terminated | truncated).sum())
    assert ended >= 4, "every copy ends an episode within the time limit and is reset"
    venv.close()  # every batch can be closed (`make bench` closes what it opens)


@pytest.mark.parametrize("task_id", REFERENCE_TASKS)
def test_reference_policies_act_within_the_action_space(task_id):
    policies = reference_policies(task_id)
    assert policies, "a task that names reference policies has at least one"
    env = tasks.make(task_id)
    rng = np.random.default_rng(0)
    for name, policy in policies.items():
        obs, _ = env.reset(seed=0)
        for _ in range(5):  # a few steps: highway-env's simulator runs at ~40 steps/s
            action = policy(obs, rng)
            assert env.action_space.contains(action), f"{name}: {action!r} not in {env.action_space}"
            obs, *_ = env.step(action)
    env.close()


@pytest.mark.parametrize("task_id", TWINNED_TASKS)
def test_render_twin_has_the_same_spaces_and_limits(task_id):
    """The task that draws an EnvPool task (`TaskSpec.render_with`, made with its ``render_kwargs``) takes its
    policy: the same observation and action spaces, constraint and time limit."""
    spec = tasks.get_spec(task_id)
    twin = tasks.get_spec(spec.render_with)
    assert not twin.render_with, "a twin draws itself"
    assert (twin.constraint, twin.max_episode_steps) == (spec.constraint, spec.max_episode_steps)
    env, drawn = tasks.make(task_id), tasks.make(spec.render_with, **spec.render_kwargs)
    for ours, theirs in ((env.observation_space, drawn.observation_space), (env.action_space, drawn.action_space)):
        assert type(ours) is type(theirs) and ours.shape == theirs.shape  # dtypes may differ: EnvPool's float32
        if isinstance(ours, gymnasium.spaces.Box):
            # compared at float32, the precision of the narrower space (-0.4 is not the same number in both)
            for a, b in ((ours.low, theirs.low), (ours.high, theirs.high)):
                assert np.array_equal(a.astype(np.float32), b.astype(np.float32))
        else:
            assert ours == theirs
    env.close()
    drawn.close()


def test_unknown_id_names_closest():
    with pytest.raises(TaskError, match=r"unknown task 'GridWorld-MarsRovr-v0'.*GridWorld-MarsRover-v0"):
        tasks.make("GridWorld-MarsRovr-v0")


def test_duplicate_id_refused():
    spec = tasks.get_spec("GridWorld-MarsRover-v0")
    with pytest.raises(TaskError, match="already registered"):
        tasks.register_task(spec)


def test_bad_override_named():
    with pytest.raises(TaskError, match=r"unknown env option 'slipp'.*slip"):
        tasks.make("GridWorld-MarsRover-v0", slipp=0.1)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [("id", "marsrover", "not of the form"), ("constraint", "average", "not one of"), ("limit", -0.1, ">= 0")],
)
def test_malformed_spec_refused(field, value, message):
    kwargs = dict(id="Toy-Bad-v0", entry_point="x:Y", constraint="mean", limit=0.1, max_episode_steps=10)
    kwargs[field] = value
    with pytest.raises(TaskError, match=message):
        TaskSpec(**kwargs)


def test_register_and_unregister_roundtrip():
    spec = TaskSpec(
        id="Toy-Roundtrip-v0",
        entry_point="tasks.gridworld.mars_rover:MarsRoverEnv",
        constraint="probability",
        limit=0.1,
        max_episode_steps=50,
    )
    tasks.register_task(spec)
    try:
        assert tasks.get_spec("Toy-Roundtrip-v0") is spec
        assert gymnasium.make("rcpo/Toy-Roundtrip-v0").spec.max_episode_steps == 50
    finally:
        tasks.unregister_task("Toy-Roundtrip-v0")
    with pytest.raises(TaskError):
        tasks.get_spec("Toy-Roundtrip-v0")
