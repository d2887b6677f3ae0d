"""The frozen highway-env configuration of the highway tasks (no highway-env import: the registry reads it cheaply).

Importing highway-env takes about 3 s (pandas, pygame), so the registry imports only this module and the envs in
`tasks.highway.envs` are loaded when a task is made.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

# highway-env 1.12.1's HighwayEnvFast.default_config(), every key written out. The observation and action entries
# spell out the defaults of KinematicObservation and DiscreteMetaAction, and `features_range` the values highway-env
# would compute on its 3-lane road (x ±5·MAX_SPEED, y ±lanes·lane width, v ±2·MAX_SPEED).
FAST_CONFIG: dict[str, Any] = {
    "observation": {
        "type": "Kinematics",
        "features": ["presence", "x", "y", "vx", "vy"],
        "vehicles_count": 5,
        "features_range": {"x": [-200.0, 200.0], "y": [-12.0, 12.0], "vx": [-80.0, 80.0], "vy": [-80.0, 80.0]},
        "absolute": False,
        "order": "sorted",
        "normalize": True,
        "clip": True,
        "see_behind": False,
        "observe_intentions": False,
        "include_obstacles": True,
    },
    "action": {"type": "DiscreteMetaAction", "longitudinal": True, "lateral": True, "target_speeds": [20, 25, 30]},
    "simulation_frequency": 5,
    "policy_frequency": 1,
    "other_vehicles_type": "highway_env.vehicle.behavior.IDMVehicle",
    "screen_width": 600,
    "screen_height": 150,
    "centering_position": [0.3, 0.5],
    "scaling": 5.5,
    "show_trajectories": False,
    "render_agent": True,
    "offscreen_rendering": True,  # highway-env's None means "not render_mode == 'human'": give False to watch
    "manual_control": False,
    "real_time_rendering": False,
    "neighbour_vehicles_connected_lanes": False,
    "lanes_count": 3,
    "vehicles_count": 20,
    "controlled_vehicles": 1,
    "initial_lane_id": None,
    "duration": 30,
    "ego_spacing": 1.5,
    "vehicles_density": 1,
    "collision_reward": -1,
    "right_lane_reward": 0.1,
    "high_speed_reward": 0.4,
    "lane_change_reward": 0,
    "reward_speed_range": [20, 30],
    "normalize_reward": True,
    "offroad_terminal": False,
}
COLLISION_CONFIG: dict[str, Any] = {**copy.deepcopy(FAST_CONFIG), "collision_reward": 0}
SPEED_CONFIG: dict[str, Any] = copy.deepcopy(FAST_CONFIG)
SPEED_LIMIT = 25.0  # [m/s], the middle of highway-env's rewarded speed range [20, 30]


def episode_steps(config: Mapping[str, Any]) -> int:
    """The number of decisions in an episode: highway-env truncates once ``time >= duration``."""
    return round(config["duration"] * config["policy_frequency"])


def merge_config(base: Mapping[str, Any], overrides: Mapping[str, Any] | None) -> dict[str, Any]:
    """A deep copy of ``base`` updated with ``overrides`` (nested dicts merged one level down).

    Raises:
        ValueError: for a key (or a nested key of ``observation``/``action``) that ``base`` does not have.
    """
    merged = copy.deepcopy(dict(base))
    for key, value in (overrides or {}).items():
        if key not in merged:
            raise ValueError(f"unknown highway-env config key {key!r}")
        if isinstance(merged[key], dict) and isinstance(value, Mapping):
            for sub in value:
                if sub not in merged[key]:
                    raise ValueError(f"unknown highway-env config key {key}.{sub!r}")
            merged[key].update(copy.deepcopy(dict(value)))
        else:
            merged[key] = copy.deepcopy(value)
    return merged
