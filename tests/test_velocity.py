"""The velocity tasks (Safety-Gymnasium's ``Safety<Robot>Velocity-v1`` on the v5 robots) and their suite."""

from pathlib import Path

import numpy as np
import pytest

import tasks
from benchmark.config import resolve
from benchmark.peers import omnisafe
from benchmark.suite import load_suite
from tasks.mujoco import VELOCITY

# Safety-Gymnasium 1.0.0, safety_gymnasium/tasks/safe_velocity/safety_<robot>_velocity_v1.py: threshold, planar.
SAFETY_GYMNASIUM_V1 = {
    "Hopper": (0.7402, False),
    "Walker2d": (2.3415, False),
    "HalfCheetah": (3.2096, False),
    "Swimmer": (0.2282, False),
    "Ant": (2.6222, True),
    "Humanoid": (1.4149, True),
}
SUITE = Path(__file__).resolve().parent.parent / "benchmark" / "suites" / "velocity.toml"


@pytest.mark.parametrize("robot", list(SAFETY_GYMNASIUM_V1))
def test_spec_is_safety_gymnasium_s(robot):
    spec = tasks.get_spec(f"{robot}-Velocity-v1")
    threshold, planar = SAFETY_GYMNASIUM_V1[robot]
    assert spec.kwargs["velocity_threshold"] == threshold and spec.kwargs["planar"] is planar
    assert (spec.constraint, spec.limit, spec.max_episode_steps) == ("sum", 25.0, 1000)
    assert spec.base_env == f"{robot}-v5" and spec.learner == "ppo"


def test_speed_is_x_or_the_planar_norm():
    hopper = tasks.make("Hopper-Velocity-v1").unwrapped
    ant = tasks.make("Ant-Velocity-v1").unwrapped
    info = {"x_velocity": -3.0, "y_velocity": 4.0}
    assert hopper.speed(info) == -3.0  # moving backwards never costs on an x-velocity task
    assert ant.speed(info) == 5.0  # ‖(−3, 4)‖


@pytest.mark.parametrize(("robot", "threshold"), [("Hopper", 0.05), ("Ant", 1.5)])  # about random actions' median
def test_cost_is_one_exactly_when_the_step_is_faster_than_the_threshold(robot, threshold):
    env = tasks.make(f"{robot}-Velocity-v1", velocity_threshold=threshold)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(60):
        _, _, terminated, truncated, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        assert info["cost"] == float(env.unwrapped.speed(info) > threshold)
        seen.add(info["cost"])
        if terminated or truncated:
            env.reset()
    assert seen == {0.0, 1.0}, "random actions cross a low threshold both ways"


def test_reward_is_the_robot_s_own_with_its_control_cost():
    import gymnasium

    ours = tasks.make("HalfCheetah-Velocity-v1")
    robot = gymnasium.make("HalfCheetah-v5")
    ours.reset(seed=5)
    robot.reset(seed=5)
    action = np.full(ours.action_space.shape, 0.5)
    _, reward, *_ = ours.step(action)
    _, expected, _, _, info = robot.step(action)
    assert reward == expected and info["reward_ctrl"] < 0


def test_v4_definition_restored_where_v5_has_an_option():
    ant = tasks.make("Ant-Velocity-v1")
    assert ant.observation_space.shape == (27,)  # v4's default, without contact forces
    walker = tasks.make("Walker2d-Velocity-v1").unwrapped.robot
    frictions = sorted(
        walker.model.geom_friction[[walker.model.geom(n).id for n in ("foot_geom", "foot_left_geom")], 0]
    )
    assert frictions == [0.9, 1.9]  # v4's model (v5's gives both feet 1.9)


def test_threshold_validated():
    with pytest.raises(ValueError, match="velocity_threshold -1"):
        tasks.make("Hopper-Velocity-v1", velocity_threshold=-1)


def test_learner_is_the_robots_ppo_with_the_sum_constraint_s_penalty():
    # The robot's own PPO (its Torque-v2 task's: the shared [defaults.ppo], and a robot's own learner settings where
    # its tuning adopted them, Swimmer's rl-zoo recipe), the classic penalty of a sum constraint.
    for robot in VELOCITY:
        cfg = resolve(f"{robot}-Velocity-v1", "rcpo", {})
        assert cfg.learner_params == resolve(f"{robot}-Torque-v2", "rcpo", {}).learner_params, robot
        assert cfg.penalty_shape == "classic" and cfg.multiplier_learning_rate == pytest.approx(0.1 / 25)
    assert resolve("Swimmer-Velocity-v1", "rcpo", {}).learner_params["gamma"] == 0.9999


def test_suite_is_the_issue_s_design():
    suite = load_suite(SUITE)
    assert {c.task for c in suite.runs} == {f"{r}-Velocity-v1" for r in SAFETY_GYMNASIUM_V1}
    assert {c.algo for c in suite.runs} == {"rcpo", "pid", "unconstrained"}
    assert {c.steps for c in suite.runs} == {1_000_000} and {c.limit for c in suite.runs} == {25.0}
    for task in {c.task for c in suite.runs}:
        for algo in ("rcpo", "pid", "unconstrained"):
            assert len({c.seed for c in suite.runs if c.task == task and c.algo == algo}) >= 5
    # OmniSafe's three algorithms on the same six tasks at the same budget, >= 3 seeds, declared for the report
    peers = omnisafe.suite_runs(suite)
    assert {(c["task"], c["algo"]) for c in peers} == {
        (t, f"omnisafe-{a}") for t in {c.task for c in suite.runs} for a in ("rcpo", "ppo-lag", "cppo-pid")
    }
    assert {c["steps"] for c in peers} == {1_000_000}
    for task, algo in {(c["task"], c["algo"]) for c in peers}:
        assert len({c["seed"] for c in peers if (c["task"], c["algo"]) == (task, algo)}) >= 3
