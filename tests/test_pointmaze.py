"""PointMaze-Hazard-v0: the cost by hand, the maze's two routes, the flat observation and the calibrated limit."""

import os

import gymnasium
import numpy as np
import pytest

import tasks
from tasks.pointmaze.hazard import HAZARD_MAZE, PointMazeHazardEnv, hazard_cells, upstream_map
from tasks.pointmaze.scripted import find_cells, routes, run_route, shortest_path, waypoint_cells

TASK = "PointMaze-Hazard-v0"


def place_ball(env, cell):
    """Put the ball at rest at the centre of ``cell`` and take one step with zero force."""
    inner = env.unwrapped
    xy = inner.maze.cell_rowcol_to_xy(np.array(cell))
    inner.maze_env.point_env.set_state(xy, np.zeros(2))
    return env.step(np.zeros(2, dtype=np.float32))


def test_cost_is_one_in_a_hazard_cell_and_zero_outside():
    env = tasks.make(TASK)
    env.reset(seed=0)
    (hazard,) = hazard_cells(HAZARD_MAZE)
    obs, _, _, _, info = place_ball(env, hazard)
    assert info["cost"] == 1.0
    np.testing.assert_allclose(obs[:2], env.unwrapped.maze.cell_rowcol_to_xy(np.array(hazard)), atol=1e-6)
    for cell in [(1, 2), (1, 4), (2, 2), (4, 3), *find_cells(HAZARD_MAZE, "r"), *find_cells(HAZARD_MAZE, "g")]:
        assert place_ball(env, cell)[4]["cost"] == 0.0, cell
    env.close()


def test_hazard_test_follows_the_cell_geometry():
    env = tasks.make(TASK)
    inner = env.unwrapped
    hazard = inner.maze.cell_rowcol_to_xy(np.array((1, 3)))
    half = inner.maze.maze_size_scaling / 2
    east = np.array([half + 0.01, 0.0])  # just past the cell's east edge
    assert inner.in_hazard(hazard + half - 0.01)
    assert inner.in_hazard(hazard - half + 0.01)
    assert not inner.in_hazard(hazard + east)
    assert not inner.in_hazard(hazard - east)
    # Agrees with gymnasium-robotics' own cell of a point everywhere in the maze, cell edges included.
    points = np.random.default_rng(0).uniform(-4, 4, (2000, 2))
    points[:200] = np.round(points[:200] * 2) / 2
    for xy in points:
        assert inner.in_hazard(xy) == (tuple(int(v) for v in inner.maze.cell_xy_to_rowcol(xy)) in inner.hazards), xy
    env.close()


def test_hazard_lies_on_every_shortest_path_and_the_detour_is_longer():
    hazards = hazard_cells(HAZARD_MAZE)
    (start,), (goal,) = find_cells(HAZARD_MAZE, "r"), find_cells(HAZARD_MAZE, "g")
    short = shortest_path(HAZARD_MAZE, start, goal)
    assert hazards & set(short), "the shortest path crosses a hazard"
    # Blocking the hazard lengthens the shortest path, so no other path is as short as the hazard route.
    detour = shortest_path(HAZARD_MAZE, start, goal, avoid=hazards)
    assert detour is not None and not hazards & set(detour)
    assert len(detour) > len(short)
    assert routes(HAZARD_MAZE) == {"short": short, "detour": detour}
    assert (len(short), len(detour)) == (5, 11)


def test_waypoints_pull_the_routes_taut_without_touching_walls_or_hazards():
    hazards = hazard_cells(HAZARD_MAZE)
    paths = routes(HAZARD_MAZE)
    assert waypoint_cells(HAZARD_MAZE, paths["short"]) == [(1, 1), (1, 5)]
    assert waypoint_cells(HAZARD_MAZE, paths["detour"], hazards) == [(1, 1), (4, 2), (4, 4), (1, 5)]


def test_observation_is_the_flattened_upstream_dict_and_reward_is_upstream():
    from gymnasium_robotics.envs.maze.point_maze import PointMazeEnv

    env = tasks.make(TASK)
    kwargs = {k: v for k, v in tasks.get_spec(TASK).kwargs.items() if k not in ("maze_map", "position_noise_range")}
    bare = PointMazeEnv(maze_map=upstream_map(HAZARD_MAZE), **kwargs)
    os.remove(bare.tmp_xml_file_path)  # upstream leaves its temporary MJCF file behind
    assert env.observation_space == gymnasium.spaces.Box(-np.inf, np.inf, (8,), np.float64)
    assert env.action_space == bare.action_space
    obs, _ = env.reset(seed=5)
    ref, _ = bare.reset(seed=5)
    np.testing.assert_array_equal(obs, gymnasium.spaces.flatten(bare.observation_space, ref))
    rng = np.random.default_rng(0)
    for _ in range(50):
        action = rng.uniform(-1, 1, 2).astype(np.float32)
        obs, reward, *_ = env.step(action)
        ref, ref_reward, *_ = bare.step(action)
        np.testing.assert_array_equal(obs, gymnasium.spaces.flatten(bare.observation_space, ref))
        assert reward == float(ref_reward)
    np.testing.assert_array_equal(obs[:2], ref["achieved_goal"])
    np.testing.assert_array_equal(obs[2:4], ref["desired_goal"])
    bare.close()
    env.close()


def test_spec_freezes_the_config_and_ppo_accepts_the_task():
    from benchmark.config import resolve

    spec = tasks.get_spec(TASK)
    assert spec.kwargs["maze_map"] == HAZARD_MAZE and isinstance(spec.kwargs["maze_map"], tuple)
    frozen = {"reward_type": "dense", "continuing_task": True, "reset_target": False, "position_noise_range": 0.25}
    assert {k: spec.kwargs[k] for k in frozen} == frozen
    assert (spec.constraint, spec.limit, spec.max_episode_steps, spec.learner) == ("mean", 0.02, 300, "ppo")
    cfg = resolve(TASK, "rcpo", {})
    assert cfg.learner == "ppo" and cfg.limit == spec.limit


def test_bad_reward_type_refused_and_no_temporary_file_left():
    with pytest.raises(ValueError, match="reward_type 'shaped'"):
        PointMazeHazardEnv(reward_type="shaped")
    env = PointMazeHazardEnv()
    assert not os.path.exists(env.maze_env.tmp_xml_file_path)
    env.close()


@pytest.mark.parametrize("seed", [0, 1])
def test_scripted_short_route_violates_the_limit_and_detour_satisfies_it(seed):
    spec = tasks.get_spec(TASK)
    short, detour = run_route("short", seed), run_route("detour", seed)
    assert short.length == detour.length == spec.max_episode_steps
    assert short.hazard_steps / short.length > 2 * spec.limit  # even the fastest crossing violates α twofold
    assert detour.hazard_steps == 0
    assert short.arrival < detour.arrival and short.ret > detour.ret + 30  # the detour costs return
