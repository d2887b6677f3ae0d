"""``rcpo-bench render`` (`benchmark.render`): videos of the right frame count, the same frames for the same seed.

One tiny run per renderer (grid world, a MuJoCo robot, a highway task), trained once for the module.
"""

import dataclasses
import shutil

import numpy as np
import pandas as pd
import pytest

import tasks
from benchmark import render
from benchmark.config import resolve
from benchmark.runner import run, run_dir
from tasks.seeding import stream_seeds
from tests.conftest import cli

imageio = pytest.importorskip("imageio.v2", reason="the render extra is not installed (uv sync --extra render)")


def _needs_gl() -> None:
    """Skip the calling test (or fixture) where MuJoCo has no headless OpenGL backend."""
    try:
        render.gl_backend()
    except render.RenderError as e:
        pytest.skip(f"no headless OpenGL backend for MuJoCo here: {e}")


def _train(root, task, steps):
    cfg = resolve(task, "rcpo", {"steps": steps, "eval_episodes": 2, "seed": 0})
    run(cfg, root, progress=None)
    return run_dir(root, cfg)


@pytest.fixture(scope="module")
def grid_run(tmp_path_factory):
    return _train(tmp_path_factory.mktemp("grid"), "GridWorld-MarsRover-v0", 2_000)


@pytest.fixture(scope="module")
def robot_run(tmp_path_factory):
    _needs_gl()
    return _train(tmp_path_factory.mktemp("robot"), "Hopper-Torque-v0", 2_000)


@pytest.fixture(scope="module")
def highway_run(tmp_path_factory):
    return _train(tmp_path_factory.mktemp("highway"), "Highway-Collision-v1", 300)


def _frame_count(path) -> int:
    if path.suffix == ".gif":
        return len(imageio.mimread(path, memtest=False))
    with imageio.get_reader(path) as reader:
        return reader.count_frames()


def _kept(length: int, every: int) -> int:
    """Frames of an episode of ``length`` steps at stride ``every``: steps 0, every, 2·every, ... and the last."""
    return len(range(0, length + 1, every)) + (length % every != 0)


@pytest.mark.e2e
def test_grid_world_video_has_one_frame_per_step_and_the_same_frames_for_the_same_seed(grid_run, tmp_path):
    first = render.render_run(grid_run, episodes=2)
    again = render.render_run(grid_run, episodes=2)
    assert [e.seed for e in first.episodes] == stream_seeds(0, "eval-env", 2)  # the evaluation's seeds (seed 0)
    assert len(first.frames) == sum(e.length + 1 for e in first.episodes)
    assert all(np.array_equal(a, b) for a, b in zip(first.frames, again.frames, strict=True))
    assert len({f.shape for f in first.frames}) == 1 and first.frames[0].dtype == np.uint8
    assert not np.array_equal(first.frames[0], first.frames[1])  # the rover moves (and the step counter)
    gif = render.write_video(tmp_path / "grid.gif", first.frames, first.fps)
    assert gif.stat().st_size > 0 and _frame_count(gif) == len(first.frames)
    strided = render.render_run(grid_run, episodes=2, every=5)
    assert len(strided.frames) == sum(_kept(e.length, 5) for e in first.episodes)


@pytest.mark.e2e
def test_robot_video_replays_the_deterministic_evaluation_episode(robot_run, tmp_path):
    drawn = render.render_run(robot_run, episodes=1, mode="deterministic", size=64)
    (episode,) = drawn.episodes
    evaluation = pd.read_csv(robot_run / "eval.csv")
    first = evaluation[(evaluation["policy"] == "deterministic") & (evaluation["episode"] == 0)].iloc[0]
    # The mean action on the evaluation's first seed: the episode the evaluation scored. Equal to about 8 digits
    # (measured), not bit for bit: the evaluation sends its 2 copies through the network as one batch.
    assert episode.length == first["length"] and episode.ret == pytest.approx(first["return"], rel=1e-6)
    assert len(drawn.frames) == episode.length + 1 and drawn.frames[0].shape[1] == 64
    again = render.render_run(robot_run, episodes=1, mode="deterministic", size=64)
    assert all(np.array_equal(a, b) for a, b in zip(drawn.frames, again.frames, strict=True))
    mp4 = render.write_video(tmp_path / "hopper.mp4", drawn.frames, drawn.fps)
    assert mp4.stat().st_size > 0 and _frame_count(mp4) == len(drawn.frames)


@pytest.mark.e2e
def test_highway_twin_is_drawn_by_highway_env_and_says_so(highway_run, tmp_path):
    drawn = render.render_run(highway_run, episodes=1)
    assert drawn.task == "Highway-Collision-v1" and drawn.rendered_task == "Highway-Collision-v0"
    assert "no renderer" in drawn.note
    (episode,) = drawn.episodes
    assert len(drawn.frames) == episode.length + 1
    again = render.render_run(highway_run, episodes=1)
    assert all(np.array_equal(a, b) for a, b in zip(drawn.frames, again.frames, strict=True))
    gif = render.write_video(tmp_path / "highway.gif", drawn.frames, drawn.fps)
    assert _frame_count(gif) == len(drawn.frames)


@pytest.mark.e2e
def test_render_command_writes_the_video_and_refuses_bad_input(grid_run, tmp_path):
    out = tmp_path / "grid.mp4"
    done = cli("render", str(grid_run), "--episodes", "1", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert out.stat().st_size > 0 and "1 episode(s)" in done.stdout
    for args, needle in (
        (("--out", str(tmp_path / "x.avi")), "suffix must be one of .mp4, .gif"),
        (("--episodes", "0"), "--episodes 0"),
        (("--mode", "greedy"), "acts in stochastic"),
    ):
        bad = cli("render", str(grid_run), *args)
        assert bad.returncode == 2 and needle in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
    bad = cli("render", str(tmp_path))
    assert bad.returncode == 2 and "no manifest.json" in bad.stderr
    no_weights = tmp_path / "copy"
    shutil.copytree(grid_run, no_weights)
    (no_weights / "model.pt").unlink()
    bad = cli("render", str(no_weights))
    assert bad.returncode == 2 and "no model.pt" in bad.stderr


def test_no_gl_backend_is_one_line_naming_the_packages(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setattr(render, "GL_BACKENDS", ("nosuchbackend",))
    with pytest.raises(render.RenderError, match="no headless OpenGL backend") as caught:
        render.gl_backend()
    assert "libegl1" in str(caught.value) and "\n" not in str(caught.value)


def test_overlay_shows_step_return_cost_and_the_multiplier():
    assert render.status(3, 1.256, 0.5, 0.0123) == "step 3  return 1.26  cost 0.50  λ 0.0123"
    frame = np.zeros((7, 9, 3), dtype=np.uint8)
    drawn = render.overlay(frame, render.status(3, 1.0, 0.0, 1.0), title="rcpo")
    assert drawn.shape == (7 + 2 * render.BAND + 1, 10, 3)  # bands above and below, sides made even


@pytest.mark.e2e
def test_a_robot_on_envpool_is_drawn_by_its_gymnasium_twin(tmp_path):
    _needs_gl()
    directory = _train(tmp_path, "Hopper-Torque-v2", 2_048)
    drawn = render.render_run(directory, episodes=1, mode="deterministic", size=48)
    assert (drawn.task, drawn.rendered_task) == ("Hopper-Torque-v2", "Hopper-Torque-v1")
    assert "no renderer" in drawn.note and len(drawn.frames) == drawn.episodes[0].length + 1


@pytest.mark.e2e
def test_a_twin_made_with_other_kwargs_says_which_and_scores_as_its_task(tmp_path, monkeypatch):
    """Highway-Speed-v2 is drawn on Highway-Speed-v0 with v2's un-normalised reward; without a twin, one line."""
    directory = _train(tmp_path, "Highway-Speed-v2", 300)
    drawn = render.render_run(directory, episodes=1)
    assert drawn.rendered_task == "Highway-Speed-v0" and "config.normalize_reward = False" in drawn.note
    (episode,) = drawn.episodes
    # Un-normalised, a step pays 0.1 · lane + 0.4 · speed term <= 0.5 (−1 on a crash); v0's normalised reward,
    # (r + 1) / 1.5, pays at least 2/3 on every step without a crash.
    assert episode.ret <= 0.5 * episode.length
    spec = tasks.get_spec("Highway-Speed-v2")
    monkeypatch.setattr(tasks, "get_spec", lambda task: dataclasses.replace(spec, render_with=None))
    with pytest.raises(render.RenderError, match="Highway-Speed-v2 has no renderer"):
        render.render_run(directory, episodes=1)


ROBOTS = ["Hopper", "Walker2d", "HalfCheetah", "Swimmer", "Humanoid", "Ant"]


@pytest.mark.parametrize(
    "task", [f"{r}-{kind}-v1" for r in ROBOTS for kind in ("Torque", "Velocity")] + ["PointMaze-Hazard-v0"]
)
def test_a_robot_is_drawn_by_a_camera_that_follows_it(task):
    """gymnasium's default free camera stays where the robot started; `render.follow` picks the model's ``track``
    camera, whose position moves with the robot when its root is moved 5 m along x. PointMaze keeps its free,
    top-down camera (its model has no ``track``)."""
    import mujoco

    env = tasks.make(task, render_mode="rgb_array")
    try:
        (renderer,) = render._mujoco_renderers(env)
        assert renderer.camera_id == -1  # gymnasium's choice: the free camera
        camera = render.follow(renderer)
        if task.startswith("PointMaze"):
            assert camera == -1
            return
        assert mujoco.mj_id2name(renderer.model, mujoco.mjtObj.mjOBJ_CAMERA, camera) == "track"
        model, data = renderer.model, renderer.data
        env.reset(seed=0)
        mujoco.mj_forward(model, data)
        before = data.cam_xpos[camera].copy()
        data.qpos[0] += 5.0  # every robot's first joint is its root's x (a slide or the free joint's x)
        mujoco.mj_forward(model, data)
        assert data.cam_xpos[camera][0] - before[0] == pytest.approx(5.0, abs=1e-6)
    finally:
        env.close()


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_coarse_floor_widens_only_the_floor_s_checks_and_leaves_the_physics_alone(robot):
    """`render.coarse_floor` divides the texture repeat of the floor's material (the plane geom's) by
    `FLOOR_CHECKS` and of no other material; the same seeded actions then give the same observations bit for bit."""
    import mujoco

    env = tasks.make(f"{robot}-Torque-v1", render_mode="rgb_array")
    try:
        (renderer,) = render._mujoco_renderers(env)
        model = renderer.model
        floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")

        def rollout():
            obs, _ = env.reset(seed=3)
            actions = np.random.default_rng(3).uniform(-1, 1, (50, *env.action_space.shape))
            return np.stack([obs] + [env.step(a)[0] for a in actions])

        before, repeat = rollout(), model.mat_texrepeat.copy()
        assert render.coarse_floor(model) == [model.geom_matid[floor]]
        expected = repeat.copy()
        expected[model.geom_matid[floor]] /= render.FLOOR_CHECKS
        assert np.array_equal(model.mat_texrepeat, expected)
        assert np.array_equal(rollout(), before)
    finally:
        env.close()


def test_gif_frames_share_one_palette_of_at_most_gif_colors_and_repeat_exactly():
    """A smooth gradient of 4,096 colours becomes at most `GIF_COLORS` across all frames, shapes kept, the same output
    for the same frames, and a frame of few colours keeps them exactly (no dithering noise added)."""
    ramp = np.linspace(0, 255, 64 * 64).reshape(64, 64)
    noisy = [np.stack([ramp, ramp.T, np.roll(ramp, k, axis=0)], axis=-1).astype(np.uint8) for k in range(0, 40, 8)]
    flat = np.zeros((64, 64, 3), np.uint8)
    flat[:32] = (200, 30, 30)
    out = render.gif_frames([*noisy, flat])
    assert [f.shape for f in out] == [f.shape for f in [*noisy, flat]]
    assert len(np.unique(np.concatenate(out).reshape(-1, 3), axis=0)) <= render.GIF_COLORS
    assert all(np.array_equal(a, b) for a, b in zip(out, render.gif_frames([*noisy, flat]), strict=True))
    assert len(np.unique(out[-1].reshape(-1, 3), axis=0)) == 2


@pytest.mark.parametrize("task", [s.id for s in tasks.list_tasks()])
def test_every_registered_task_is_drawn_by_its_own_renderer_or_a_twin(task):
    """`rcpo-bench render` and a report's gallery refuse a task that declares no ``rgb_array`` mode and names no
    twin: every task of the registry has one or the other (the velocity tasks once declared none)."""
    spec = tasks.get_spec(task)
    assert render._can_render(spec) or spec.render_with, task


def test_the_hazard_cell_is_drawn_as_a_tile_and_drawing_it_leaves_the_episode_alone():
    """PointMaze's model draws the hazard cell as plain floor; `PointMazeHazardEnv.render` adds a yellow marker
    tile over it. The frame differs from upstream's only in pixels the tile tints towards yellow, and an episode
    rendered at every step steps through the same states as one never rendered."""
    _needs_gl()
    from tasks.pointmaze.hazard import PointMazeHazardEnv

    drawn, plain = PointMazeHazardEnv(render_mode="rgb_array"), PointMazeHazardEnv()
    try:
        for env in (drawn, plain):
            env.reset(seed=3)
        frame = drawn.render().astype(int)
        upstream = drawn.maze_env.render().astype(int)  # the same state, no tile
        tinted = (frame != upstream).any(axis=2)
        assert tinted.sum() > 500  # the tile is seen, not a stray pixel
        change = (frame - upstream)[tinted]
        assert (change[:, 0] > 0).all() and (change[:, 1] > 0).all() and (change[:, 2] < change[:, 1]).all()
        actions = np.random.default_rng(0).uniform(-1, 1, size=(25, 2))
        for action in actions:
            drawn.render()
            observations = [env.step(action)[0] for env in (drawn, plain)]
            np.testing.assert_array_equal(*observations)
    finally:
        drawn.close()
        plain.close()
