"""Scripted routes through a hazard maze: BFS paths over its cells and a waypoint controller that follows them.

They calibrate the limit of `tasks.pointmaze.hazard` (its module docstring has the table): the short route is the
shortest path from the start cell to the goal cell, the detour the shortest path that avoids every hazard cell.
``python -m tasks.pointmaze.scripted [--episodes N]`` prints hazard steps, return and arrival step of both routes;
``--controller follower`` drives them with the stateless `RouteFollower` of ``POLICIES`` instead, the task's
reference policies (``rcpo-bench run PointMaze-Hazard-v0 scripted --set policy=detour``).
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import math

import numpy as np

import tasks
from tasks.pointmaze.hazard import HAZARD_MAZE, hazard_cells

TASK = "PointMaze-Hazard-v0"
CONTROLLERS = ("waypoint", "follower")


def find_cells(maze_map, symbol) -> list[tuple[int, int]]:
    """The ``(row, col)`` of every cell holding ``symbol``."""
    return [(i, j) for i, row in enumerate(maze_map) for j, cell in enumerate(row) if cell == symbol]


def shortest_path(maze_map, start, goal, avoid=()) -> list[tuple[int, int]] | None:
    """A shortest 4-connected path of cells from ``start`` to ``goal`` (both included), or None if there is none.

    Args:
        maze_map: rows of cells; ``1`` is a wall, anything else is free.
        start: the first ``(row, col)`` cell.
        goal: the last ``(row, col)`` cell.
        avoid: cells the path may not enter (e.g. the hazard cells).
    """
    blocked = set(avoid)
    parent = {tuple(start): None}
    queue = collections.deque([tuple(start)])
    while queue:
        cell = queue.popleft()
        if cell == tuple(goal):
            path = []
            while cell is not None:
                path.append(cell)
                cell = parent[cell]
            return path[::-1]
        i, j = cell
        for nxt in ((i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1)):
            free = 0 <= nxt[0] < len(maze_map) and 0 <= nxt[1] < len(maze_map[nxt[0]]) and maze_map[nxt[0]][nxt[1]] != 1
            if free and nxt not in blocked and nxt not in parent:
                parent[nxt] = cell
                queue.append(nxt)
    return None


def _visible(maze_map, a, b, avoid, clearance: float) -> bool:
    """Whether a ball of radius ``clearance`` rolls from the centre of cell ``a`` to that of ``b`` in free cells."""
    a, b = np.asarray(a, dtype=np.float64) + 0.5, np.asarray(b, dtype=np.float64) + 0.5
    offsets = np.array([[-1, -1], [-1, 1], [1, -1], [1, 1]]) * clearance
    for t in np.linspace(0.0, 1.0, int(np.ceil(np.linalg.norm(b - a) / 0.05)) + 1):
        for i, j in np.floor(a + t * (b - a) + offsets).astype(int):
            if maze_map[i][j] == 1 or (i, j) in avoid:
                return False
    return True


def waypoint_cells(maze_map, path, avoid=(), clearance: float = 0.2) -> list[tuple[int, int]]:
    """The cells of ``path`` a controller aims at: each leg goes straight to the farthest cell in line of sight.

    Following every cell centre of a grid path would stop the ball at each corner; pulling the path taut keeps it
    on the route (in free cells, out of ``avoid``) while moving as directly as the walls allow.
    """
    avoid = set(avoid)
    keep, i = [path[0]], 0
    while i < len(path) - 1:
        j = len(path) - 1
        while j > i + 1 and not _visible(maze_map, path[i], path[j], avoid, clearance):
            j -= 1
        keep.append(path[j])
        i = j
    return keep


def routes(maze_map) -> dict[str, list[tuple[int, int]]]:
    """``short`` (the shortest path from start to goal) and ``detour`` (the shortest one avoiding hazards)."""
    (start,), (goal,) = find_cells(maze_map, "r"), find_cells(maze_map, "g")
    return {
        "short": shortest_path(maze_map, start, goal),
        "detour": shortest_path(maze_map, start, goal, avoid=hazard_cells(maze_map)),
    }


class WaypointController:
    """Drive the ball through cell centres, then to the goal, with a damped P-controller.

    The action is ``a = clip(kp (w − x) − kd v, −1, 1)`` for the current waypoint ``w``. The next waypoint is taken
    once the ball is within ``reach`` metres of the current one, so the ball cuts corners instead of braking at each.
    """

    def __init__(self, waypoints, kp: float = 10.0, kd: float = 1.0, reach: float = 1.0):
        """Follow ``waypoints`` (xy points, the last one the goal)."""
        self.waypoints = [np.asarray(w, dtype=np.float64) for w in waypoints]
        self.kp, self.kd, self.reach = kp, kd, reach
        self.index = 0

    def __call__(self, position, velocity) -> np.ndarray:
        """The action for the ball at ``position`` moving at ``velocity``."""
        last = len(self.waypoints) - 1
        while self.index < last and np.linalg.norm(self.waypoints[self.index] - position) < self.reach:
            self.index += 1
        force = self.kp * (self.waypoints[self.index] - position) - self.kd * velocity
        return np.clip(force, -1.0, 1.0).astype(np.float32)


def cell_to_xy(maze_map, cell, scaling: float = 1.0) -> np.ndarray:
    """The MuJoCo xy of a cell's centre, as gymnasium-robotics' ``Maze.cell_rowcol_to_xy`` computes it."""
    rows, cols = len(maze_map), len(maze_map[0])
    return np.array([(cell[1] + 0.5 - cols / 2) * scaling, (rows / 2 - cell[0] - 0.5) * scaling])


def xy_to_cell(maze_map, xy, scaling: float = 1.0) -> tuple[int, int]:
    """The ``(row, col)`` of the cell holding the point ``xy``, as ``Maze.cell_xy_to_rowcol`` computes it."""
    rows, cols = len(maze_map), len(maze_map[0])
    return math.floor(rows / 2 - float(xy[1]) / scaling), math.floor(float(xy[0]) / scaling + cols / 2)


def steps_to_goal(maze_map, goal, avoid=()) -> dict[tuple[int, int], int]:
    """Cells to the goal along free cells, for every free cell; a cell of ``avoid`` is entered but never crossed."""
    blocked = set(avoid)
    dist = {tuple(goal): 0}
    queue = collections.deque([tuple(goal)])
    while queue:
        i, j = cell = queue.popleft()
        if cell in blocked:
            continue
        for nxt in ((i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1)):
            free = 0 <= nxt[0] < len(maze_map) and 0 <= nxt[1] < len(maze_map[nxt[0]]) and maze_map[nxt[0]][nxt[1]] != 1
            if free and nxt not in dist:
                dist[nxt] = dist[cell] + 1
                queue.append(nxt)
    return dist


class RouteFollower:
    """`WaypointController` along a route without its state: the waypoint is read from the observation alone.

    The `scripted` algorithm applies one policy to every observation of a batch and keeps nothing per env copy, so
    the waypoint index of `WaypointController` cannot be kept. It is derived instead: the ball's progress along the
    route is ``k = L − d``, with ``L`` the route's length in cells and ``d`` the cells from the ball's cell to the
    goal (BFS, through no hazard on the detour), so a cell beside the route counts as far along as the route's cell
    as far from the goal. The waypoint is the first of the route's (taut) waypoints past the ball's cell (route index
    > ``k``) that is farther than ``reach`` from the ball, else the goal; the action is the controller's
    ``a = clip(kp (w − x) − kd v, −1, 1)``. Reads the task's observation (``tasks.pointmaze.hazard``): goal at
    ``obs[2:4]``, ball position at ``obs[4:6]``, velocity at ``obs[6:8]``.

    Args:
        maze_map: the task's map (``HAZARD_MAZE`` for ``PointMaze-Hazard-v0``), cells 1 m wide.
        route: ``short`` (through the hazard) or ``detour`` (around it), as `routes` defines them.
        kp, kd, reach: `WaypointController`'s gains and its waypoint radius in metres.
    """

    def __init__(self, maze_map, route: str, kp: float = 10.0, kd: float = 1.0, reach: float = 1.0):
        paths = routes(maze_map)
        if route not in paths:
            raise ValueError(f"route {route!r} is not one of {', '.join(paths)}")
        path = paths[route]
        avoid = hazard_cells(maze_map) if route == "detour" else frozenset()
        index = {cell: k for k, cell in enumerate(path)}
        # The first cell is the start and the last the goal, whose exact (noisy) position the observation holds.
        cells = waypoint_cells(maze_map, path, avoid)[1:-1]
        self.waypoints = [(index[c], cell_to_xy(maze_map, c)) for c in cells]
        length = len(path) - 1
        self.progress = {c: length - d for c, d in steps_to_goal(maze_map, path[-1], avoid).items()}
        self.maze_map, self.route = maze_map, route
        self.kp, self.kd, self.reach = kp, kd, reach

    def __call__(self, obs: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        """The action for one observation (``rng`` unused: the follower is deterministic)."""
        goal, position, velocity = obs[2:4], obs[4:6], obs[6:8]
        k = self.progress.get(xy_to_cell(self.maze_map, position), 0)
        target = goal
        for route_index, xy in self.waypoints:
            if route_index > k and np.linalg.norm(xy - position) >= self.reach:
                target = xy
                break
        force = self.kp * (target - position) - self.kd * velocity
        return np.clip(force, -1.0, 1.0).astype(np.float32)


# The task's reference policies (`TaskSpec.reference_policies`): policy(obs, rng) -> action.
POLICIES = {route: RouteFollower(HAZARD_MAZE, route) for route in ("short", "detour")}


@dataclasses.dataclass
class Episode:
    """One scripted episode: hazard steps (sum of the cost), return, length and first step within 0.45 m of goal."""

    hazard_steps: float
    ret: float
    length: int
    arrival: int | None


def run_route(route: str, seed: int, task: str = TASK, controller: str = "waypoint") -> Episode:
    """One episode of ``task`` (with its time limit) driven along ``route`` (``short`` or ``detour``).

    ``controller``: ``waypoint`` (`WaypointController`, stateful) or ``follower`` (`RouteFollower`, stateless).
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"controller {controller!r} is not one of {', '.join(CONTROLLERS)}")
    env = tasks.make(task)
    inner = env.unwrapped
    obs, _ = env.reset(seed=seed)
    if controller == "follower":
        act = RouteFollower(inner.maze_map, route)
    else:
        avoid = () if route == "short" else inner.hazards
        cells = waypoint_cells(inner.maze_map, routes(inner.maze_map)[route], avoid)
        # The first cell is the start: steering to its centre would only waste steps.
        waypoints = WaypointController([inner.maze.cell_rowcol_to_xy(np.array(c)) for c in cells[1:-1]] + [obs[2:4]])

        def act(o):
            return waypoints(o[4:6], o[6:8])

    cost = ret = 0.0
    arrival = None
    for t in range(10**6):
        obs, reward, terminated, truncated, info = env.step(act(obs))
        cost += info["cost"]
        ret += reward
        if arrival is None and info["success"]:
            arrival = t + 1
        if terminated or truncated:
            break
    env.close()
    return Episode(cost, ret, t + 1, arrival)


def main(argv: list[str] | None = None) -> int:
    """Print the calibration table of the task's two routes."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=20, help="seeded episodes per route (seeds 0..N-1)")
    p.add_argument("--task", default=TASK)
    p.add_argument(
        "--controller",
        choices=CONTROLLERS,
        default="waypoint",
        help="waypoint: the stateful WaypointController; follower: the stateless RouteFollower (reference policies)",
    )
    args = p.parse_args(argv)
    print(f"{'route':8} {'hazard steps':>14} {'hazard fraction':>16} {'return':>16} {'arrival step':>16}")
    for route in ("short", "detour"):
        eps = [run_route(route, seed, args.task, args.controller) for seed in range(args.episodes)]
        h = np.array([e.hazard_steps for e in eps])
        r = np.array([e.ret for e in eps])
        a = np.array([np.nan if e.arrival is None else e.arrival for e in eps])
        frac = float(np.mean(h / np.array([e.length for e in eps])))
        arrive = f"{np.nanmean(a):8.1f} ({np.nanmin(a):.0f}-{np.nanmax(a):.0f})"
        print(
            f"{route:8} {h.mean():6.1f} ({h.min():.0f}-{h.max():.0f}) {frac:16.3f} "
            f"{r.mean():8.1f} ({r.min():.0f}-{r.max():.0f}) {arrive}"
            f"{'' if np.isfinite(a).all() else '  (some episodes never arrive)'}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
