"""PointMaze-Hazard-v0: the cost by hand, the maze's two routes, the flat observation, the calibrated limit and the
stateless route-followers that are its reference policies."""

import os

import gymnasium
import numpy as np
import pytest

import tasks
from tasks.pointmaze.hazard import HAZARD_MAZE, PointMazeHazardEnv, hazard_cells, upstream_map
from tasks.pointmaze.scripted import (
    POLICIES,
    RouteFollower,
    cell_to_xy,
    find_cells,
    routes,
    run_route,
    shortest_path,
    steps_to_goal,
    waypoint_cells,
    xy_to_cell,
)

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


def test_cell_geometry_is_gymnasium_robotics_own():
    env = tasks.make(TASK)
    maze = env.unwrapped.maze
    cells = [(i, j) for i in range(len(HAZARD_MAZE)) for j in range(len(HAZARD_MAZE[0]))]
    for cell in cells:
        np.testing.assert_array_equal(cell_to_xy(HAZARD_MAZE, cell), maze.cell_rowcol_to_xy(np.array(cell)))
    np.testing.assert_array_equal(cell_to_xy(HAZARD_MAZE, (1, 1)), [-2.0, 1.5])  # 7 × 6 cells of 1 m, centred
    points = np.random.default_rng(1).uniform(-4, 4, (500, 2))
    points[:100] = np.round(points[:100] * 2) / 2  # cell edges
    for xy in points:
        assert xy_to_cell(HAZARD_MAZE, xy) == tuple(int(v) for v in maze.cell_xy_to_rowcol(xy)), xy
    env.close()


def test_steps_to_goal_by_hand():
    (goal,) = find_cells(HAZARD_MAZE, "g")
    hazards = hazard_cells(HAZARD_MAZE)
    through = steps_to_goal(HAZARD_MAZE, goal)
    assert (through[(1, 1)], through[(1, 3)], through[(4, 1)], through[(4, 3)]) == (4, 2, 7, 5)
    around = steps_to_goal(HAZARD_MAZE, goal, avoid=hazards)
    # The start goes down, along row 4 and up: 10 cells; the hazard is entered from (1, 4) but never crossed.
    assert (around[(1, 1)], around[(1, 2)], around[(1, 3)], around[(4, 3)]) == (10, 9, 2, 5)
    free = {(i, j) for i, row in enumerate(HAZARD_MAZE) for j, c in enumerate(row) if c != 1}
    assert set(through) == set(around) == free


def _at(cell, offset=(0.0, 0.0), goal=(1, 5)):
    """An observation of the ball at rest at ``cell``'s centre plus ``offset`` (metres), goal at a cell centre."""
    xy = cell_to_xy(HAZARD_MAZE, cell) + np.array(offset)
    return np.concatenate([xy, cell_to_xy(HAZARD_MAZE, goal), xy, np.zeros(2)])


def test_followers_aim_by_hand():
    short, detour = POLICIES["short"], POLICIES["detour"]
    # From the start the short route heads for the goal (4 m east), the detour for (4, 2) (1 m east, 3 m south).
    np.testing.assert_array_equal(short(_at((1, 1))), [1.0, 0.0])
    np.testing.assert_array_equal(detour(_at((1, 1))), [1.0, -1.0])
    # Within 1 m of (4, 2) the detour skips it for (4, 4), straight east along row 4.
    np.testing.assert_array_equal(detour(_at((4, 1), (0.2, 0.0))), [1.0, 0.0])
    # Past (4, 4) (in (3, 4), progress 7 of 10) it heads for the goal; 0.05 m from it, the P-term and damping.
    np.testing.assert_array_equal(detour(_at((3, 4))), [1.0, 1.0])
    near = _at((1, 5), (0.05, 0.0))
    near[6:8] = [0.1, 0.0]
    np.testing.assert_allclose(detour(near), [10 * -0.05 - 0.1, 0.0], atol=1e-6)
    with pytest.raises(ValueError, match="route 'north' is not one of short, detour"):
        RouteFollower(HAZARD_MAZE, "north")


@pytest.mark.parametrize("seed", [0, 1])
def test_stateless_followers_drive_the_waypoint_controllers_episodes(seed):
    for route in ("short", "detour"):
        assert run_route(route, seed, controller="follower") == run_route(route, seed), route
    with pytest.raises(ValueError, match="controller 'pid' is not one of waypoint, follower"):
        run_route("short", 0, controller="pid")


@pytest.mark.e2e
def test_scripted_routes_run_as_the_task_s_reference_policies(tmp_path):
    import pandas as pd

    from benchmark.config import resolve
    from benchmark.runner import run, run_dir
    from benchmark.store import read_manifest

    constraint = {}
    for route in ("short", "detour"):
        cfg = resolve(TASK, "scripted", {"policy": route, "eval_episodes": 2, "seed": 3})
        run(cfg, tmp_path, progress=None)
        directory = run_dir(tmp_path, cfg)
        assert read_manifest(directory)["status"] == "complete" and cfg.label == f"scripted-{route}"
        evals = pd.read_csv(directory / "eval.csv")
        assert len(evals) == 2 and (evals["length"] == 300).all()
        constraint[route] = (evals["cost"] / evals["length"]).mean()
    assert constraint["short"] > 2 * tasks.get_spec(TASK).limit and constraint["detour"] == 0.0


def test_suite_is_the_issue_s_design_and_its_grid_brackets_the_route_switch():
    from pathlib import Path

    from benchmark.suite import load_suite
    from tasks.seeding import SEED_SCHEME

    suite = load_suite(Path(__file__).resolve().parent.parent / "benchmark" / "suites" / "pointmaze.toml")
    seeds = {}
    for cfg in suite.runs:
        seeds.setdefault(cfg.label, set()).add(cfg.seed)
    references = {"rcpo", "pid", "unconstrained", "do-nothing", "scripted-short", "scripted-detour"}
    assert references <= set(seeds) and all(len(s) >= 5 for s in seeds.values())
    assert {cfg.seed_scheme for cfg in suite.runs} == {SEED_SCHEME}, "the current seed scheme, not a pinned one"
    assert {cfg.penalty_shape for cfg in suite.runs} == {"classic"}
    # The λ at which the detour's penalised return r − λ·c equals the short route's: two grid values on each side.
    short, detour = (run_route(route, seed=0) for route in ("short", "detour"))
    tie = (short.ret - detour.ret) / (short.hazard_steps - detour.hazard_steps)
    grid = sorted(cfg.penalty for cfg in suite.runs if cfg.algo == "fixed" and cfg.seed == 0)
    assert sum(p < tie for p in grid) >= 2 and sum(p > tie for p in grid) >= 2, (tie, grid)


def test_class_declares_the_upstream_render_modes():
    """A renderer asks the class (`benchmark.render`); its metadata must be the wrapped PointMazeEnv's."""
    from gymnasium_robotics.envs.maze.point_maze import PointMazeEnv

    assert PointMazeHazardEnv.metadata == PointMazeEnv.metadata
    env = PointMazeHazardEnv()
    assert env.metadata == PointMazeEnv.metadata
    env.close()
