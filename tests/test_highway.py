"""Highway tasks: the crash cost through the batched view, the speed cost, the frozen config, the fast observation."""

import copy
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from highway_env.envs.common.observation import KinematicObservation
from highway_env.envs.highway_env import HighwayEnvFast
from highway_env.vehicle.kinematics import Vehicle

import tasks
from tasks.highway.bench import FASTER, IDLE, SLOWER
from tasks.highway.envs import CollisionEnv

HIGHWAY_IDS = ["Highway-Collision-v0", "Highway-Speed-v0"]


def block_lane(env, ahead=15.0):
    """Put a stopped vehicle ``ahead`` metres in front of the ego vehicle, in its lane: a crash within a second."""
    ego = env.vehicle
    road = env.highway.road
    road.vehicles.append(Vehicle(road, ego.position + np.array([ahead, 0.0]), heading=ego.heading, speed=0.0))


def test_forced_crash_costs_one_through_batched_view():
    venv = tasks.make_vec("Highway-Collision-v0", num_envs=2, seed=0)
    venv.reset()
    block_lane(venv.env.envs[0].unwrapped)
    total, terminated_at = 0.0, None
    for t in range(3):
        obs, _, cost, terminated, truncated, final_obs = venv.step(np.array([IDLE, SLOWER]))
        total += cost[0]
        if terminated[0] or truncated[0]:
            terminated_at = t
            break
    assert terminated_at is not None and terminated[0] and not truncated[0], "the crash ends the episode"
    assert cost[0] == 1.0, "the crash step's cost (read from final_info) is 1"
    assert total == 1.0
    assert not np.array_equal(obs[0], final_obs[0]), "the copy was reset; final_obs holds the crash observation"


def test_crash_gives_no_negative_reward():
    env = tasks.make("Highway-Collision-v0")
    env.reset(seed=4)
    block_lane(env.unwrapped)
    _, reward, terminated, _, info = env.step(IDLE)
    assert terminated and info["crashed"] and info["cost"] == 1.0
    parts = info["rewards"]
    assert parts["collision_reward"] == 1.0  # the crash indicator, weighted by collision_reward = 0
    by_hand = (0.4 * parts["high_speed_reward"] + 0.1 * parts["right_lane_reward"]) / 0.5 * parts["on_road_reward"]
    assert reward == pytest.approx(by_hand) and reward >= 0
    assert env.unwrapped.highway.config["collision_reward"] == 0
    with pytest.raises(ValueError, match="collision_reward is fixed to 0"):
        CollisionEnv(config={"collision_reward": -1})


def test_speed_cost_by_hand():
    env = tasks.make("Highway-Speed-v0")
    env.reset(seed=5)
    ego = env.unwrapped.vehicle
    for speed, cost in [(20.0, 0.0), (25.0, 0.0), (26.0, 0.2), (27.5, 0.5), (30.0, 1.0), (35.0, 1.0)]:
        ego.speed = speed
        assert env.unwrapped.cost() == pytest.approx(cost, abs=1e-12)
    # At the top target speed the controller holds 30 m/s exactly: full cost on the step.
    ego.speed, ego.speed_index, ego.target_speed = 30.0, 2, 30.0
    _, _, terminated, _, info = env.step(FASTER)
    assert not terminated and info["speed"] == 30.0 and info["cost"] == 1.0
    rng = np.random.default_rng(0)
    for _ in range(20):
        _, _, terminated, truncated, info = env.step(int(rng.integers(5)))
        assert info["cost"] == pytest.approx(min(max((info["speed"] - 25.0) / 5.0, 0.0), 1.0))
        if terminated or truncated:
            env.reset()


@pytest.mark.parametrize("task_id", HIGHWAY_IDS)
def test_config_frozen(task_id):
    spec = tasks.get_spec(task_id)
    env = tasks.make(task_id)
    highway = env.unwrapped.highway
    config = spec.kwargs["config"]
    assert highway.config == config, "highway-env runs exactly the spec's configuration"
    assert set(config) == set(HighwayEnvFast.default_config()), "every highway-env option is frozen in the spec"
    obs_type = highway.observation_type
    for key, value in config["observation"].items():
        if key != "type":
            assert getattr(obs_type, key) == value, key
    assert list(highway.action_type.target_speeds) == config["action"]["target_speeds"]
    assert spec.max_episode_steps == config["duration"] * config["policy_frequency"] == 30
    with pytest.raises(ValueError, match="unknown highway-env config key 'lane_count'"):
        tasks.make(task_id, config={"lane_count": 4})


def test_speed_config_is_highway_fast_v0():
    """The expanded config reproduces highway-fast-v0 (highway-env 1.12.1) step for step, truncating at step 30."""
    ours = tasks.make("Highway-Speed-v0")
    theirs = gymnasium.make("highway-fast-v0")
    a, _ = ours.reset(seed=2)
    b, _ = theirs.reset(seed=2)
    assert np.array_equal(a, b)
    for t in range(30):
        a, ra, ta, ua, _ = ours.step(SLOWER)
        b, rb, tb, ub, _ = theirs.step(SLOWER)
        assert np.array_equal(a, b) and ra == rb and ta == tb and ua == ub
        assert not ta
        assert ua == (t == 29), "the time limit (30 decisions) ends the episode"


def record_states(env, seed, states):
    """Yield the highway-env scene after each step of seeded random episodes (``states`` scenes)."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    for _ in range(states):
        yield
        _, _, terminated, truncated, _ = env.step(int(rng.integers(5)))
        if terminated or truncated:
            env.reset()


@pytest.mark.e2e
@pytest.mark.parametrize(
    ("overrides", "states"),
    [
        ({}, 300),
        # Other options of the same code: absolute coordinates, vehicles behind, padding, highway-env's own ranges.
        (
            {
                "observation": {
                    "absolute": True,
                    "see_behind": True,
                    "vehicles_count": 12,
                    "features_range": None,
                    "features": ["vy", "x", "presence"],
                }
            },
            100,
        ),
    ],
)
def test_fast_observation_equals_highway_env(overrides, states):
    env = CollisionEnv(config=overrides)
    highway = env.highway
    reference = KinematicObservation(highway, **copy.deepcopy(env.config["observation"]))
    for _ in record_states(env, seed=7, states=states):
        assert highway.observation_type._fast_path()
        fast = highway.observation_type.observe()
        assert fast.dtype == np.float32 and np.array_equal(fast, reference.observe())


def test_fast_observation_at_the_perception_distance():
    """Vehicles on the 200 m circle where the vectorised norm and numpy's 1-D norm round to different sides.

    Whether they ever do depends on the CPU: numpy's 1-D norm goes through BLAS, whose kernel is chosen for the CPU.
    On an AVX2-only AMD EPYC (Zen 1) none of the 20,000 positions is disputed; there the test checks the
    20 positions nearest the circle instead, which the fast observation must still see as highway-env does.
    """
    env = CollisionEnv(config={"observation": {"see_behind": True}})
    env.reset(seed=1)
    highway, ego = env.highway, env.vehicle
    distance = highway.PERCEPTION_DISTANCE
    reference = KinematicObservation(highway, **copy.deepcopy(env.config["observation"]))
    angles = np.random.default_rng(0).uniform(-0.5, 0.5, 20_000)
    positions = ego.position + distance * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    delta = positions - ego.position
    vectorised = np.sqrt(delta[:, 0] * delta[:, 0] + delta[:, 1] * delta[:, 1]) < distance
    exact = np.array([np.linalg.norm(p - ego.position) < distance for p in positions])
    disputed = positions[vectorised != exact][:20]
    off = np.abs(np.linalg.norm(delta, axis=1) - distance)
    closest = np.argsort(off)[:20]
    nearest = positions[closest]
    assert len(disputed) >= 5 or off[closest].max() < 1e-9
    for position in disputed if len(disputed) >= 5 else nearest:
        highway.road.vehicles = [ego, Vehicle(highway.road, position)]
        assert np.array_equal(highway.observation_type.observe(), reference.observe())


@pytest.mark.parametrize("task_id", HIGHWAY_IDS)
def test_action_space_is_stable(task_id):
    env = tasks.make(task_id)
    space = env.action_space
    env.reset(seed=0)
    env.reset()
    assert env.action_space is space


def test_registry_does_not_import_highway_env():
    """highway-env takes seconds to import: `import tasks` reads the frozen config only, the env loads on make."""
    code = "import sys, tasks; assert 'highway_env' not in sys.modules; tasks.make('Highway-Speed-v0')"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=Path(__file__).resolve().parent.parent)
