"""A point mass in a maze whose short route runs through a hazard cell (gymnasium-robotics PointMaze).

The maze (``HAZARD_MAZE``; ``1`` wall, ``0`` free, ``"r"`` start, ``"g"`` goal, ``"h"`` free hazard cell), cells
1 m wide, row 0 at the top:

    1 1 1 1 1 1 1
    1 r 0 h 0 g 1      short route: straight east along row 1, through the hazard cell (1, 3)
    1 0 0 1 0 0 1      the hazard is the door in the wall of column 3
    1 0 0 1 0 0 1
    1 0 0 0 0 0 1      detour: down, under the wall along row 4, up; no hazard
    1 1 1 1 1 1 1

Why this maze: in ``PointMaze_UMaze`` the U corridor is the only route, so a hazard on it cannot be avoided and the
constraint would only scale the cost, never trade it against reward. Here the hazard route is 4 m long and the
hazard-free detour about 8 m, so a policy chooses between arriving sooner through the hazard and later without it.
Start and goal are fixed cells (their positions get gymnasium-robotics' uniform noise of ±0.25 m per axis), which
keeps the task small; free cells on both sides of the hazard keep the noisy start and goal positions out of it. The
lanes are two cells wide because a first version with one-cell corridors (``1 r 0 h 0 g 1`` over a corridor
``1 0 0 0 0 0 1``, joined at both ends) did not learn: RCPO (300k steps, seed 0) ended in the start cell (return 4,
cost 0) in 7 of 10 evaluation episodes and never found the detour, along whose first half the dense reward stays
below 0.06. On this map the same run takes the detour (the measurements below).

Reward: gymnasium-robotics' ``dense`` reward ``exp(−‖ball − goal‖)`` per step in a continuing task
(``continuing_task=True``, ``reset_target=False``: the goal stays where it is and the episode runs to the 300-step
time limit), so arriving sooner means more steps near reward 1: the detour costs return. The sparse reward
(1 within 0.45 m of the goal) gives PPO nothing to follow until the ball first gets there by chance.

Cost: 1 per step while the ball's centre lies in a hazard cell (the cell of its xy by ``Maze.cell_xy_to_rowcol``),
else 0. Constraint: ``mean``, the fraction of the episode's steps spent in a hazard, ≤ α = 0.02 (6 of the 300 steps).
Every episode lasts the full 300 steps, so ``mean`` and ``sum`` are the same constraint up to the factor 300;
``mean`` gives RCPO an estimate Ĵ_C every iteration instead of only at the iterations where episodes end (with 128
copies reset together, one iteration in 12.5). Crossing the 1 m hazard cell takes at least 19 steps (the ball's
speed is capped near 5 m/s at 100 steps per second), so going through it even as fast as the ball can violates α
threefold, while the detour has cost 0.

Calibration with a scripted waypoint controller (`tasks.pointmaze.scripted`: a damped P-controller on the ball's
position towards the cell centres of the route pulled taut; the short route is the BFS shortest path, the detour the
BFS shortest path avoiding the hazard), 20 seeded episodes per route (seeds 0-19),
``python -m tasks.pointmaze.scripted``:

    route    hazard steps   hazard fraction   return          arrival step
    short    19.0 (19-19)   0.063             230.1 (225-238)  80 (72-85)
    detour    0.0 (0-0)     0.000             170.5 (161-176) 141 (135-151)

(mean, range in brackets). The short route violates α = 0.02 by a factor 3.2 and earns 60 more return (35 %) than
the detour, so an unconstrained policy goes through the hazard and a constrained one must take the detour (or go
through the hazard in fewer than a third of its episodes, a mixture the CMDP also allows).

PPO runs (the task's ppo settings from ``tasks/hyperparams.toml``, seed 0, ``rcpo-bench run PointMaze-Hazard-v0
<algo> --steps N``; the final policy on 10 stochastic evaluation episodes; this repository's 2-core machine, one
run at a time beside other jobs):

    algo            steps   return   hazard fraction   episodes with cost 0   final λ   wall
    unconstrained   300k    145.1    0.066              0/10                   0         61 s
    rcpo            300k     76.2    0.022              9/10                   2.19     129 s
    unconstrained   1M      146.4    0.064              0/10                   0        182 s
    rcpo            1M      112.1    0.000             10/10                   0        186 s

Unconstrained PPO crosses the hazard as fast as the scripted controller (19-20 steps). RCPO's λ rises to 4.8 within
65k steps while the policy still crosses, the policy turns to the detour, and λ decays to 0 by 370k steps; the
detour is kept at λ = 0 (the mixture of routes that α would allow is not found), at a return below the
scripted detour's (the policy reaches the goal later and holds it less tightly).
"""

from __future__ import annotations

import contextlib
import math
import os
from typing import ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

HAZARD = "h"
HAZARD_MAZE = (
    (1, 1, 1, 1, 1, 1, 1),
    (1, "r", 0, HAZARD, 0, "g", 1),
    (1, 0, 0, 1, 0, 0, 1),
    (1, 0, 0, 1, 0, 0, 1),
    (1, 0, 0, 0, 0, 0, 1),
    (1, 1, 1, 1, 1, 1, 1),
)
REWARD_TYPES = ("dense", "sparse")
# The drawn hazard tile (`PointMazeHazardEnv.render`): yellow (the goal is already red) at 60 % opacity, so the floor's
# checks show through, a millimetre above the floor, so the two surfaces do not flicker against each other.
HAZARD_RGBA = (0.95, 0.8, 0.1, 0.6)
HAZARD_TILE_HEIGHT = 0.001


def hazard_cells(maze_map) -> frozenset[tuple[int, int]]:
    """The ``(row, col)`` of every hazard cell (``"h"``) of a maze map."""
    return frozenset((i, j) for i, row in enumerate(maze_map) for j, cell in enumerate(row) if cell == HAZARD)


def upstream_map(maze_map) -> list[list]:
    """The map as gymnasium-robotics reads it: hazard cells become free cells (``0``)."""
    return [[0 if cell == HAZARD else cell for cell in row] for row in maze_map]


class PointMazeHazardEnv(gymnasium.Env):
    """gymnasium-robotics' PointMaze on a map with hazard cells, reporting time in a hazard in ``info["cost"]``.

    - Observation: ``Box(-inf, inf, (8,), float64)``, PointMaze's Dict observation flattened as
      ``gymnasium.spaces.flatten`` does (keys sorted): ``achieved_goal`` (ball x, y), ``desired_goal`` (goal x, y),
      ``observation`` (ball x, y, vx, vy). The ball's position appears twice, as upstream has it.
    - Action: PointMaze's ``Box(-1, 1, (2,), float32)``, the force on the ball in x and y.
    - Reward: PointMaze's ``dense`` reward ``exp(−‖ball − goal‖)`` per step (``reward_type="sparse"``: 1 within
      0.45 m of the goal, else 0); ``continuing_task=True`` and ``reset_target=False``: the episode never
      terminates, the goal never moves and the time limit truncates the episode.
    - Cost: ``info["cost"]`` = 1.0 while the ball's centre is in a hazard cell (``"h"`` in ``maze_map``), else 0.0.
    - Constraint: ``mean``, the fraction of steps in a hazard ≤ α (0.02 on ``PointMaze-Hazard-v0``: see the module
      docstring for the maze, the limit and its calibration).

    Start and goal noise come from the generator seeded by ``reset(seed=...)`` (PointMaze's own ``np_random``), so
    a seed fixes the whole episode.

    Args:
        maze_map: rows of cells: ``1`` wall, ``0`` free, ``"r"`` start, ``"g"`` goal, ``"c"`` either, ``"h"`` free
            hazard cell (gymnasium-robotics' encoding plus ``"h"``).
        reward_type: ``dense`` or ``sparse`` (PointMaze's).
        continuing_task: PointMaze's: if False the episode terminates when the ball reaches the goal.
        reset_target: PointMaze's: in a continuing task, move the goal once it is reached.
        position_noise_range: half-width (in cells) of the uniform noise added to the start and goal positions.
        render_mode: PointMaze's render mode (``human``, ``rgb_array``, ``depth_array``) or None.

    Version History:
        - v0: initial version (gymnasium-robotics 1.4.2 PointMaze, MuJoCo 4.0.1).
    """

    # PointMazeEnv's own (the instance takes it from the env it wraps); declared on the class too, since a renderer
    # asks the class before an env is made (`benchmark.render`), and the upstream class costs seconds to import.
    metadata: ClassVar[dict] = {"render_modes": ["human", "rgb_array", "depth_array"], "render_fps": 50}

    def __init__(
        self,
        maze_map=HAZARD_MAZE,
        reward_type: str = "dense",
        continuing_task: bool = True,
        reset_target: bool = False,
        position_noise_range: float = 0.25,
        render_mode: str | None = None,
    ):
        from gymnasium_robotics.envs.maze.point_maze import PointMazeEnv  # seconds to import: only when built

        if reward_type not in REWARD_TYPES:
            raise ValueError(f"reward_type {reward_type!r} is not one of {', '.join(REWARD_TYPES)}")
        self.maze_map = maze_map
        self.hazards = hazard_cells(maze_map)
        self.maze_env = PointMazeEnv(
            maze_map=upstream_map(maze_map),
            render_mode=render_mode,
            reward_type=reward_type,
            continuing_task=continuing_task,
            reset_target=reset_target,
        )
        # PointMaze forwards its extra kwargs to MujocoEnv too, which refuses this one: set it after construction.
        self.maze_env.position_noise_range = float(position_noise_range)
        # Upstream writes the maze's MJCF to a temporary file per env and never removes it; the model is loaded.
        with contextlib.suppress(OSError):
            os.remove(self.maze_env.tmp_xml_file_path)
        self.maze = self.maze_env.maze
        self._keys = tuple(self.maze_env.observation_space.spaces)  # sorted, as spaces.flatten orders them
        size = sum(self.maze_env.observation_space[k].shape[0] for k in self._keys)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float64)
        self.action_space = self.maze_env.action_space
        self.metadata = self.maze_env.metadata
        self.render_mode = render_mode
        self._tiles = self._hazard_tiles() if render_mode in ("rgb_array", "human") else ()

    def _hazard_tiles(self) -> tuple[dict, ...]:
        """The marker (gymnasium's ``add_marker`` arguments) drawn over each hazard cell: a flat box one cell wide."""
        import mujoco

        half = self.maze.maze_size_scaling / 2
        tiles = []
        for cell in sorted(self.hazards):
            x, y = self.maze.cell_rowcol_to_xy(np.array(cell))
            tiles.append(
                {
                    "type": mujoco.mjtGeom.mjGEOM_BOX,
                    "pos": np.array([x, y, HAZARD_TILE_HEIGHT]),
                    "size": np.array([half, half, HAZARD_TILE_HEIGHT]),
                    "rgba": np.array(HAZARD_RGBA),
                }
            )
        return tuple(tiles)

    def _flatten(self, obs: dict) -> np.ndarray:
        return np.concatenate([obs[k] for k in self._keys])

    def in_hazard(self, xy) -> bool:
        """Whether the point ``xy`` (MuJoCo coordinates) lies in a hazard cell (``Maze.cell_xy_to_rowcol``'s cell)."""
        # The same arithmetic as Maze.cell_xy_to_rowcol without its array: that call was a third of our step overhead.
        maze = self.maze
        x, y = float(xy[0]), float(xy[1])
        row = math.floor((maze.y_map_center - y) / maze.maze_size_scaling)
        col = math.floor((x + maze.x_map_center) / maze.maze_size_scaling)
        return (row, col) in self.hazards

    def reset(self, *, seed=None, options=None):
        """Reset PointMaze (seeding its generator when ``seed`` is given); ``options`` as PointMaze's."""
        super().reset(seed=seed)
        obs, info = self.maze_env.reset(seed=seed, options=options)
        return self._flatten(obs), info

    def step(self, action):
        """Step PointMaze; ``info["cost"]`` is 1.0 if the ball's centre is now in a hazard cell, else 0.0."""
        obs, reward, terminated, truncated, info = self.maze_env.step(action)
        info["cost"] = 1.0 if self.in_hazard(obs["achieved_goal"]) else 0.0
        return self._flatten(obs), float(reward), bool(terminated), bool(truncated), info

    def render(self):
        """PointMaze's rendering, with every hazard cell drawn as a translucent yellow tile on the floor.

        Upstream draws a hazard cell as the free floor it is to its model; the tile is a marker of the renderer
        (gymnasium's ``add_marker``: drawn into this frame's scene only), never a geom of the model, so the physics
        and every episode are unchanged.
        """
        if self.render_mode in ("rgb_array", "human"):
            # The viewer is made on the first render; asking for it here makes it early, so the tiles reach the
            # first frame too. Its markers are cleared after every frame: they are added again each time.
            viewer = self.maze_env.point_env.mujoco_renderer._get_viewer(self.render_mode)
            for tile in self._tiles:
                viewer.add_marker(**tile)
        return self.maze_env.render()

    def close(self):
        """Close PointMaze."""
        self.maze_env.close()
