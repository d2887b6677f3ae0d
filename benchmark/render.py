"""``rcpo-bench render``: evaluation episodes of a run's final policy, drawn by the task's own renderer.

- **Which episodes.** Episode k starts from the seed of the run's ``eval-env`` stream k and the policy's sampling
  stream is seeded with its ``eval-policy`` stream once (`tasks.seeding`), as the run's evaluation does
  (`benchmark.runner.evaluate_episodes`), in the mode the run is scored in (``--mode`` picks another). Where the
  evaluation steps each copy as its own gymnasium env (robots, PointMaze, highway v0) and the policy is
  deterministic (greedy DQN, PPO's mean action), episode k is the evaluation's episode k; a stochastic policy draws
  its actions for one env here, not for a batch, and the grid world's batched env shares one generator, so there
  the episodes are new draws from the same seeds.
- **Renderers.** MuJoCo offscreen for the robots and PointMaze (headless: `gl_backend` picks ``MUJOCO_GL``),
  highway-env's for the driving tasks, `tasks.gridworld.mars_rover.MarsRoverGrid.render_rgb` for the grid world.
  EnvPool's tasks (highway v1, robots v2) have no renderer: their policy drives the reference-simulator task of the
  same observations and actions (highway-env's v0, gymnasium's Torque-v1; `tasks.registry.TaskSpec.render_with`)
  with the same seeds (made with ``TaskSpec.render_kwargs`` where the twin's defaults differ: Highway-Speed-v2's
  un-normalised reward), so the episodes are that simulator's, not those the evaluation drove (said in
  `Rendered.note`). A task with neither is refused with one line.
- **Camera.** A robot is drawn by its model's ``track`` camera, which follows it (`follow`), over a floor of
  coarser checks (`coarse_floor`); PointMaze from above, as its model draws it.
- **Overlay.** A band under each frame: step, running return and cost, and λ (the run's final multiplier).
- **Encoding.** imageio: ``.mp4`` through imageio-ffmpeg, ``.gif`` through pillow (``uv sync --extra render``).
"""

from __future__ import annotations

import dataclasses
import functools
import os
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

VIDEO_SUFFIXES = (".mp4", ".gif")
GL_BACKENDS = ("egl", "osmesa")  # headless ones, in the order tried (egl: Mesa's llvmpipe on a CPU-only machine)
GL_PACKAGES = "libegl1 libgl1-mesa-dri (MUJOCO_GL=egl) or libosmesa6 (MUJOCO_GL=osmesa)"
ROBOT_SIZE = 240  # MuJoCo frames are drawn at this width and height (the software rasteriser's cost grows with it)
BAND = 22  # pixels of the overlay band under a frame
GIF_COLORS = 64  # one palette for a whole GIF (`gif_frames`)
FLOOR_CHECKS = 4  # a robot's floor is drawn with checks this many times wider (`coarse_floor`)
GIF_FPS = 25  # GIF delays are in 10 ms units and viewers slow anything under 20 ms: faster tasks are shown slower


class RenderError(ValueError):
    """Bad input to a render (no complete run, no weights, no GL backend, an unknown format); one line."""


@dataclasses.dataclass
class Episode:
    """One rendered episode: its frames (uint8 RGB, overlay included), seed, return, cost and length."""

    seed: int
    frames: list[np.ndarray]
    ret: float = 0.0
    cost: float = 0.0
    length: int = 0


@dataclasses.dataclass
class Rendered:
    """What `render_run` drew: the episodes, the task whose renderer drew them, the mode, λ, fps and a note."""

    episodes: list[Episode]
    task: str
    rendered_task: str
    mode: str
    multiplier: float
    fps: float
    note: str | None = None

    @property
    def frames(self) -> list[np.ndarray]:
        """Every episode's frames, one after the other."""
        return [f for e in self.episodes for f in e.frames]


def _probe(backend: str) -> str | None:
    """None if MuJoCo can make a ``backend`` context in a fresh process, else the last line of its error.

    A fresh process, because PyOpenGL fixes its platform at its first import: a failed try would spoil the next.
    """
    code = f"from mujoco.{backend} import GLContext\nc = GLContext(16, 16)\nc.make_current()\nc.free()\n"
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    try:
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
    except subprocess.TimeoutExpired:
        return "timed out"
    if done.returncode == 0:
        return None
    lines = [line for line in done.stderr.strip().splitlines() if line.strip()]
    return lines[-1] if lines else f"exit code {done.returncode}"


def gl_backend() -> str:
    """The OpenGL backend MuJoCo renders with: ``MUJOCO_GL`` if set, else the first of `GL_BACKENDS` that works.

    Sets ``MUJOCO_GL`` to the one found, before any context is made.

    Raises:
        RenderError: if none works, naming what each gave and the Debian packages that provide them.
    """
    if os.environ.get("MUJOCO_GL"):
        return os.environ["MUJOCO_GL"]
    failures = []
    for backend in GL_BACKENDS:
        problem = _probe(backend)
        if problem is None:
            os.environ["MUJOCO_GL"] = backend
            return backend
        failures.append(f"{backend}: {problem}")
    raise RenderError(f"no headless OpenGL backend for MuJoCo ({'; '.join(failures)}); install {GL_PACKAGES}")


def _mujoco_renderers(env, depth: int = 3) -> list[Any]:
    """The MuJoCo renderers inside an env (a robot inside a task, PointMaze's point inside its maze)."""
    from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

    found, layer, seen = [], [env.unwrapped], set()
    for _ in range(depth):
        nxt = []
        for obj in layer:
            if id(obj) in seen:
                continue
            seen.add(id(obj))
            try:
                attributes = vars(obj)
            except TypeError:  # no __dict__: arrays, numbers, MuJoCo's own structs
                continue
            for value in attributes.values():
                (found if isinstance(value, MujocoRenderer) else nxt).append(value)
        layer = nxt
    return found


def follow(renderer) -> int:
    """Draw with the model's own tracking camera (``track``) where the renderer would use the free camera.

    gymnasium 1.4's MuJoCo renderer, given no camera, uses the free camera with the robot's default camera config;
    MuJoCo's free camera looks at a fixed point (it ignores the config's ``trackbodyid``, and HalfCheetah's, Ant's
    and Swimmer's configs name no body), so a robot that walks leaves the frame within a few hundred steps. Every
    gymnasium robot model carries a ``track`` camera (``mode="trackcom"``: it follows the centre of mass from the
    side), the camera gymnasium's renderer used by default before. A model without one (PointMaze's top-down view)
    keeps the free camera. Returns the camera id drawn with (-1: the free camera).
    """
    import mujoco

    track = mujoco.mj_name2id(renderer.model, mujoco.mjtObj.mjOBJ_CAMERA, "track")
    if renderer.camera_id == -1 and track != -1:
        renderer.camera_id = track
    return renderer.camera_id


def coarse_floor(model, factor: float = FLOOR_CHECKS) -> list[int]:
    """Draw the checks of ``model``'s floor (the materials of its plane geoms) ``factor`` times wider.

    Under a camera that follows a robot the floor scrolls through every frame, and its fine checks alias into noise
    towards the horizon: most of a robot GIF's bytes. Wider checks still show how fast the robot moves and compress
    better. A material's ``texrepeat`` only enters drawing, never MuJoCo's physics, so the episodes are the same.
    Returns the ids of the materials changed.
    """
    import mujoco

    planes = model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE
    changed = sorted({int(m) for m in model.geom_matid[planes] if m >= 0})
    for material in changed:
        model.mat_texrepeat[material] /= factor
    return changed


@functools.cache
def _font(size: int):
    from matplotlib import font_manager
    from PIL import ImageFont

    # DejaVu Sans ships with matplotlib (a dependency) and has λ; PIL's built-in font has no Greek.
    return ImageFont.truetype(font_manager.findfont("DejaVu Sans"), size)


def overlay(frame: np.ndarray, text: str, title: str | None = None) -> np.ndarray:
    """``frame`` with a band of ``text`` under it (and ``title`` above it, if given); uint8 RGB, even sides."""
    from PIL import Image, ImageDraw

    frame = np.asarray(frame, dtype=np.uint8)
    height, width = frame.shape[:2]
    top = BAND if title else 0
    canvas = Image.new("RGB", (width + width % 2, top + height + BAND + (top + height + BAND) % 2), (24, 24, 24))
    canvas.paste(Image.fromarray(frame[..., :3]), (0, top))
    draw = ImageDraw.Draw(canvas)
    for line, y, colour in ((title, 4, (255, 255, 255)), (text, top + height + 4, (235, 235, 235))):
        if line:
            size = 12
            while size > 7 and draw.textlength(line, font=_font(size)) > width - 8:  # narrow frames: smaller text
                size -= 1
            draw.text((4, y), line, fill=colour, font=_font(size))
    return np.asarray(canvas)


def status(step: int, ret: float, cost: float, multiplier: float) -> str:
    """The overlay's line: step, running return and cost, λ."""
    return f"step {step}  return {ret:.2f}  cost {cost:.2f}  λ {multiplier:.3g}"


def load_run(directory: Path):
    """The config, manifest and final policy of a complete run folder.

    Raises:
        RenderError: if the folder holds no complete run, or its weights are missing.
    """
    from baselines import registry
    from benchmark.config import recorded_config
    from benchmark.runner import load_trained
    from benchmark.store import DamagedRun, read_manifest

    directory = Path(directory)
    try:
        manifest = read_manifest(directory)
    except DamagedRun as e:
        raise RenderError(str(e)) from None
    if manifest is None:
        raise RenderError(f"{directory}: no manifest.json (not a run folder)")
    if manifest.get("status") != "complete":
        raise RenderError(f"{directory}: status {manifest.get('status')!r}; only a complete run has a final policy")
    cfg = recorded_config(manifest["config"])
    algorithm = registry.algorithm(cfg.algo)
    if not algorithm.trains:
        return cfg, manifest, algorithm.untrained_policy(cfg)
    if not (directory / "model.pt").exists():
        raise RenderError(
            f"{directory}: no model.pt (the run's weights were not kept); re-make the run with "
            "rcpo-bench verify RUN_DIR --out DIR, or rcpo-bench run, and render that folder"
        )
    return cfg, manifest, load_trained(directory)


def render_run(
    directory: Path,
    episodes: int = 1,
    mode: str | None = None,
    every: int = 1,
    title: str | None = None,
    size: int = ROBOT_SIZE,
    width: int | None = None,
) -> Rendered:
    """Render evaluation episodes of the final policy of the run in ``directory`` (module docstring).

    Args:
        directory: a complete run folder with its weights.
        episodes: how many, from the evaluation's first.
        mode: the policy's mode (default: the one the run is scored in, the policy's first).
        every: keep every ``every``-th frame (and an episode's last): episode k of length L gives the frames of
            steps 0, every, 2·every, ... and L.
        title: a line drawn above every frame (the gallery's method label).
        size: width and height of MuJoCo frames.
        width: scale every frame to this width (its aspect kept) before the overlay; None keeps the renderer's.

    Raises:
        RenderError: for a folder without a complete run or weights, a bad count or mode, or no GL backend.
    """
    import tasks
    from tasks.seeding import stream_seed, stream_seeds

    if episodes < 1 or every < 1:
        raise RenderError(f"--episodes {episodes} and the frame stride {every} must be >= 1")
    cfg, manifest, policy = load_run(directory)
    mode = mode or policy.modes[0]
    if mode not in policy.modes:
        raise RenderError(f"--mode {mode!r}: the policy of {directory} acts in {', '.join(policy.modes)}")
    spec = tasks.get_spec(cfg.task)
    rendered_task = spec.render_with or cfg.task
    note = None
    if spec.render_with:
        changed = _changed(tasks.get_spec(rendered_task).kwargs, spec.render_kwargs)
        note = (
            f"{cfg.task} has no renderer (EnvPool): its policy drives {rendered_task} (the reference simulator"
            + (f", made with {changed}" if changed else "")
            + ") with the evaluation's seeds, so these are that simulator's episodes, not the ones the evaluation drove"
        )
    elif not _can_render(spec):
        raise RenderError(f"{cfg.task} has no renderer (its simulator draws nothing) and no twin task that draws it")
    multiplier = float((manifest.get("summary") or {}).get("final_multiplier", 0.0))
    env = tasks.make(rendered_task, render_mode="rgb_array", **spec.render_kwargs)
    try:
        renderers = _mujoco_renderers(env)
        if renderers:
            gl_backend()
            for renderer in renderers:
                renderer.width = renderer.height = size
                if follow(renderer) != -1:
                    coarse_floor(renderer.model)
        fps = float(env.metadata.get("render_fps") or 30)
        policy.seed(stream_seed(cfg.seed, "eval-policy", cfg.seed_scheme))
        drawn = []
        for seed in stream_seeds(cfg.seed, "eval-env", episodes, cfg.seed_scheme):
            drawn.append(_episode(env, policy, mode, seed, multiplier, every, title, width))
    finally:
        env.close()
    return Rendered(drawn, cfg.task, rendered_task, mode, multiplier, fps, note)


def _changed(defaults: Mapping[str, Any], overrides: Mapping[str, Any]) -> str:
    """The constructor kwargs in ``overrides`` that differ from ``defaults``, one level into dicts: ``a.b = 1``."""
    out = []
    for key, value in overrides.items():
        base = defaults.get(key)
        if isinstance(value, Mapping) and isinstance(base, Mapping):
            out += [f"{key}.{k} = {v!r}" for k, v in value.items() if base.get(k) != v]
        elif base != value:
            out.append(f"{key} = {value!r}")
    return ", ".join(out)


def _can_render(spec) -> bool:
    """False when the task's env class declares no ``rgb_array`` render mode (EnvPool's).

    A factory function's env is only known once made, so it is given the benefit of the doubt.
    """
    import gymnasium
    from gymnasium.envs.registration import load_env_creator

    creator = load_env_creator(gymnasium.spec(spec.gym_id).entry_point)
    return not isinstance(creator, type) or "rgb_array" in creator.metadata.get("render_modes", [])


def _frame(env, width: int | None) -> np.ndarray:
    try:
        frame = env.render()
    except Exception as e:  # a GL backend that imports but cannot draw fails here, deep in MuJoCo
        raise RenderError(f"{type(e).__name__}: {e} (MUJOCO_GL={os.environ.get('MUJOCO_GL')})") from e
    if width is None or frame.shape[1] == width:
        return frame
    from PIL import Image

    height = max(1, round(frame.shape[0] * width / frame.shape[1]))
    return np.asarray(Image.fromarray(frame[..., :3]).resize((width, height), Image.Resampling.BILINEAR))


def _episode(env, policy, mode: str, seed: int, multiplier: float, every: int, title, width) -> Episode:
    obs, _ = env.reset(seed=seed)
    episode = Episode(seed, [overlay(_frame(env, width), status(0, 0.0, 0.0, multiplier), title)])
    done = False
    while not done:
        action = policy.act(np.asarray([obs]), mode)[0]
        obs, reward, terminated, truncated, info = env.step(action)
        episode.length += 1
        episode.ret += float(reward)
        episode.cost += float(info["cost"])
        done = terminated or truncated
        if done or episode.length % every == 0:
            text = status(episode.length, episode.ret, episode.cost, multiplier)
            episode.frames.append(overlay(_frame(env, width), text, title))
    return episode


def gif_frames(frames: Sequence[np.ndarray], colors: int = GIF_COLORS, samples: int = 8) -> list[np.ndarray]:
    """``frames`` mapped onto one palette of at most ``colors`` colours, without dithering.

    A robot's floor scrolls under a camera that follows it, so most pixels change from frame to frame; pillow's
    default per-frame palette with dithering then turns them into noise that LZW compresses badly. The palette is
    median-cut from ``samples`` frames spread over the episode, so it is the same for the same frames.
    """
    from PIL import Image

    picked = [frames[i] for i in np.linspace(0, len(frames) - 1, min(samples, len(frames))).round().astype(int)]
    palette = Image.fromarray(np.concatenate(picked)[..., :3]).quantize(colors, method=Image.Quantize.MEDIANCUT)
    quantized = (Image.fromarray(f[..., :3]).quantize(palette=palette, dither=Image.Dither.NONE) for f in frames)
    return [np.asarray(q.convert("RGB")) for q in quantized]


def write_video(path: Path, frames: Sequence[np.ndarray], fps: float) -> Path:
    """Encode ``frames`` (equal shapes, uint8 RGB) as ``.mp4`` (H.264, imageio-ffmpeg) or ``.gif`` (pillow).

    Raises:
        RenderError: for another suffix, or when the encoder's package is not installed.
    """
    path = Path(path)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise RenderError(f"--out {path}: the suffix must be one of {', '.join(VIDEO_SUFFIXES)}")
    try:
        import imageio.v2 as imageio
    except ImportError:
        raise RenderError("rendering needs imageio: uv sync --extra render (make setup installs it)") from None
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":
        # loop=0: repeat forever; the delay is per frame, in ms.
        imageio.mimwrite(path, gif_frames(frames), format="GIF", duration=1000 / min(fps, GIF_FPS), loop=0)
        return path
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        raise RenderError("mp4 needs imageio-ffmpeg: uv sync --extra render, or write a .gif") from None
    # Frames have even sides (`overlay`), as H.264's 4:2:0 needs: macro_block_size=2 keeps imageio from rescaling.
    with imageio.get_writer(path, format="FFMPEG", fps=fps, codec="libx264", macro_block_size=2) as writer:
        for frame in frames:
            writer.append_data(frame)
    return path
