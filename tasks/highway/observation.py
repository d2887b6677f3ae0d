"""A vectorised Kinematics observation: the same arrays as highway-env's `KinematicObservation`, 30-50× faster.

highway-env builds each Kinematics observation with pandas (a DataFrame per vehicle row, concatenation, column-wise
normalisation and clipping). Measured on this repository's busy 2-core machine with random actions: 4.3 ms of a
23 ms ``highway-fast-v0`` step by wall clock (19%), 27% of the step under cProfile; `FastKinematicObservation`
computes the same rows with a handful of numpy operations in 0.14-0.23 ms (1.2% of the step under cProfile), and the
tasks step 1.4-1.5× as fast as ``highway-fast-v0`` (``python -m tasks.highway.bench throughput``).

Exactness: every number is produced by the same floating-point operations as highway-env's code (positions and
velocities read from the same properties, the same ``utils.lmap`` and ``np.clip``), with two places needing care:

- highway-env filters vehicles with ``np.linalg.norm(v.position - ego.position) < distance``, whose 1-D dot product
  runs in BLAS with fused multiply-adds and differs from the vectorised ``sqrt(dx² + dy²)`` in the last bit for
  about 8% of inputs. Only a vehicle within a few ulps of the perception distance can be affected, so those few are
  re-checked with highway-env's own expression.
- the longitudinal lane distance used to filter and sort is computed in closed form only on straight lanes along the
  x axis (all of highway-env's ``highway`` roads), where ``np.dot(delta, [1, 0])`` is exactly ``delta[0]``; on any
  other lane it is read from ``lane_distance_to`` vehicle by vehicle.

Configurations outside what this class reproduces (shuffled order, features other than presence/x/y/vx/vy, road
objects, a single observed vehicle) fall back to highway-env's own ``observe``.
"""

from __future__ import annotations

import numpy as np
from highway_env import utils
from highway_env.envs.common.observation import KinematicObservation
from highway_env.road.lane import AbstractLane, StraightLane
from highway_env.vehicle.kinematics import Vehicle

FAST_FEATURES = frozenset({"presence", "x", "y", "vx", "vy"})
# Relative margin around the perception distance inside which the vectorised norm may differ from numpy's 1-D norm
# (observed differences are ≤ 1 ulp ≈ 2.2e-16 relative).
_NORM_MARGIN = 1e-12


class FastKinematicObservation(KinematicObservation):
    """highway-env's `KinematicObservation` with a vectorised ``observe`` (identical arrays, see the module doc)."""

    def _fast_path(self) -> bool:
        road = self.env.road
        return (
            road is not None
            and self.order == "sorted"
            and self.vehicles_count >= 2  # highway-env's own slicing misbehaves for 1 (count=0 means "all")
            and set(self.features) <= FAST_FEATURES
            and not (self.include_obstacles and road.objects)
        )

    def _ranges(self) -> dict:
        if not self.features_range:  # highway-env's default, computed on first use in `normalize_obs`
            side_lanes = self.env.road.network.all_side_lanes(self.observer_vehicle.lane_index)
            self.features_range = {
                "x": [-5.0 * Vehicle.MAX_SPEED, 5.0 * Vehicle.MAX_SPEED],
                "y": [-AbstractLane.DEFAULT_WIDTH * len(side_lanes), AbstractLane.DEFAULT_WIDTH * len(side_lanes)],
                "vx": [-2 * Vehicle.MAX_SPEED, 2 * Vehicle.MAX_SPEED],
                "vy": [-2 * Vehicle.MAX_SPEED, 2 * Vehicle.MAX_SPEED],
            }
        return self.features_range

    def _close_vehicles(self, ego) -> list:
        """The vehicles `Road.close_objects_to` returns (same filter, same stable sort, same count)."""
        others = [v for v in self.env.road.vehicles if v is not ego]
        if not others:
            return []
        distance = self.env.PERCEPTION_DISTANCE
        positions = np.array([v.position for v in others])
        delta = positions - ego.position
        norm = np.sqrt(delta[:, 0] * delta[:, 0] + delta[:, 1] * delta[:, 1])
        near = norm < distance
        for i in np.flatnonzero(np.abs(norm - distance) <= _NORM_MARGIN * distance):
            near[i] = np.linalg.norm(others[i].position - ego.position) < distance
        lane = ego.lane
        if isinstance(lane, StraightLane) and lane.direction[0] == 1.0 and lane.direction[1] == 0.0:
            start = lane.start[0]
            ahead = (positions[:, 0] - start) - (ego.position[0] - start)
        else:
            ahead = np.array([ego.lane_distance_to(v) for v in others])
        keep = near if self.see_behind else near & (-2 * ego.LENGTH < ahead)
        index = np.flatnonzero(keep)
        index = index[np.argsort(np.abs(ahead[index]), kind="stable")][: self.vehicles_count - 1]
        return [others[i] for i in index]

    def observe(self) -> np.ndarray:
        """The Kinematics observation of the scene, equal (``np.array_equal``) to highway-env's."""
        if not self._fast_path():
            return super().observe()
        ego = self.observer_vehicle
        rows = [ego, *self._close_vehicles(ego)]
        table = np.empty((len(rows), 5))  # presence, x, y, vx, vy
        table[:, 0] = 1.0
        table[:, 1:3] = [v.position for v in rows]
        table[:, 3:5] = [v.velocity for v in rows]
        if not self.absolute:
            table[1:, 1:5] -= table[0, 1:5]
        column = {"presence": 0, "x": 1, "y": 2, "vx": 3, "vy": 4}
        values = table[:, [column[f] for f in self.features]]
        if self.normalize:
            for feature, (low, high) in self._ranges().items():
                if feature in column and feature in self.features:
                    j = self.features.index(feature)
                    values[:, j] = utils.lmap(values[:, j], [low, high], [-1, 1])
                    if self.clip:
                        values[:, j] = np.clip(values[:, j], -1, 1)
        obs = np.zeros((self.vehicles_count, len(self.features)))
        obs[: len(rows)] = values
        return obs.astype(self.space().dtype)
