"""The highway tasks on EnvPool's native C++ ``HighwayFast-v0`` (``Highway-Collision-v1``, ``Highway-Speed-v1``).

Same tasks as v0 (`tasks.highway.envs`): highway-env's ``highway-fast-v0`` scene (3 lanes, 20 IDM/MOBIL vehicles,
simulation at 5 Hz, one decision per second, 30-step episodes), the crash cost or the speed limit, the same
Kinematics observation (presence, x, y, vx, vy of the ego vehicle and the 4 nearest vehicles, normalised and
clipped to [−1, 1]) and the same 5 meta-actions. The simulator is EnvPool 1.2.7's C++ port of highway-env, which
steps about 100× as fast. EnvPool documents bitwise agreement with highway-env without traffic; with traffic its
random scenes come from its own generator, so a seed gives a different episode than on v0 (hence the new version),
and the two are compared statistically (``python -m tasks.highway.bench fidelity`` writes
``results/highway/fidelity.csv``; docs/highway.md).

- ``Highway-Collision-v1``: ``collision_reward = 0``; a crash (``info["crashed"]``) costs 1 and ends the episode.
  Constraint ``probability`` ≤ α = 0.1.
- ``Highway-Speed-v1``: highway-fast's reward unchanged; cost ``clip((v − 25) / (30 − 25), 0, 1)`` of the ego speed
  ``info["speed"]``. Constraint ``mean`` ≤ α = 0.1.
- ``Highway-Speed-v2``: the same cost and constraint on highway-fast's un-normalised reward (``normalize_reward =
  False``: 0.1 on the right lane + 0.4 · (v − 20) / 10 per step, −1 on a crash), so that speed, not survival,
  is what the reward pays for (`SpeedRawPoolEnv`).

`HighwayPoolVec` serves all env copies of a run from one EnvPool instance (the batched ``vector_entry_point``);
`HighwayPoolEnv` is one copy as a gymnasium env (``tasks.make``, the registry's contract tests).

Version History:
    - v1: EnvPool 1.2.7's ``HighwayFast-v0`` (v0: highway-env 1.12.1's ``HighwayEnvFast``).
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

from tasks.highway.config import SPEED_LIMIT, merge_config

# EnvPool 1.2.7's HighwayFast-v0 options, every key written out (EnvPool's names: the reward speed range is two keys,
# the observation size is `observation_vehicles_count`). Runtime keys (num_envs, batch_size, num_threads, seeds,
# base_path, thread affinity, max_num_players, gym_reset_return_info) are set by `HighwayPoolVec`, not here. Values
# are highway-env's HighwayEnvFast defaults (`tasks.highway.config.FAST_CONFIG`); a test checks both.
POOL_CONFIG: dict[str, Any] = {
    "max_episode_steps": 30,
    "lanes_count": 3,
    "vehicles_count": 20,
    "observation_vehicles_count": 5,
    "controlled_vehicles": 1,
    "initial_lane_id": -1,
    "duration": 30,
    "simulation_frequency": 5,
    "policy_frequency": 1,
    "ego_spacing": 1.5,
    "vehicles_density": 1.0,
    "collision_reward": -1.0,
    "right_lane_reward": 0.1,
    "high_speed_reward": 0.4,
    "lane_change_reward": 0.0,
    "reward_speed_low": 20.0,
    "reward_speed_high": 30.0,
    "normalize_reward": True,
    "offroad_terminal": False,
    "other_vehicles_check_collisions": False,
    "screen_width": 600,
    "screen_height": 150,
    "centering_position_x": 0.3,
    "centering_position_y": 0.5,
    "scaling": 5.5,
}
COLLISION_POOL_CONFIG: dict[str, Any] = {**copy.deepcopy(POOL_CONFIG), "collision_reward": 0.0}
SPEED_POOL_CONFIG: dict[str, Any] = copy.deepcopy(POOL_CONFIG)
SPEED_RAW_POOL_CONFIG: dict[str, Any] = {**copy.deepcopy(POOL_CONFIG), "normalize_reward": False}
TASK_ID = "HighwayFast-v0"  # EnvPool's id


def make_pool(num_envs: int, seeds: Sequence[int], config: Mapping[str, Any]):
    """One EnvPool ``HighwayFast-v0`` instance of ``num_envs`` copies, copy i seeded ``seeds[i]``, on one thread."""
    import envpool  # a C++ extension: imported when a task is made, not when the registry is read

    return envpool.make_gymnasium(TASK_ID, num_envs=num_envs, seed=[int(s) for s in seeds], num_threads=1, **config)


class _Cost:
    """The task-specific part: configuration rules and the per-step cost from EnvPool's ``info``."""

    CONFIG: ClassVar[Mapping[str, Any]] = POOL_CONFIG

    def _setup(self, config: Mapping[str, Any] | None, speed_limit: float | None = None) -> dict[str, Any]:
        merged = merge_config(self.CONFIG, config)
        if merged["controlled_vehicles"] != 1:
            raise ValueError("highway tasks control exactly one vehicle (controlled_vehicles = 1)")
        if merged["max_episode_steps"] != round(merged["duration"] * merged["policy_frequency"]):
            raise ValueError("max_episode_steps must equal duration × policy_frequency (highway-env's time limit)")
        return merged

    def cost(self, info: Mapping[str, np.ndarray]) -> np.ndarray:
        """The per-step cost of every copy."""
        raise NotImplementedError


class _CollisionCost(_Cost):
    CONFIG = COLLISION_POOL_CONFIG

    def _setup(self, config, speed_limit=None):
        merged = super()._setup(config)
        if merged["collision_reward"] != 0:
            raise ValueError("collision_reward is fixed to 0 on collision tasks: the crash is the cost, not a reward")
        if not merged["normalize_reward"]:
            raise ValueError("normalize_reward must stay True on collision tasks (rewards in [0, 1])")
        return merged

    def cost(self, info):
        """1.0 where the ego vehicle has crashed, else 0.0."""
        return np.asarray(info["crashed"], dtype=np.float64)


class _SpeedCost(_Cost):
    CONFIG = SPEED_POOL_CONFIG

    def _setup(self, config, speed_limit=SPEED_LIMIT):
        merged = super()._setup(config)
        self.speed_limit = float(speed_limit)
        self.top_speed = float(merged["reward_speed_high"])
        if not self.speed_limit < self.top_speed:
            raise ValueError(f"speed_limit {speed_limit} must be below the top rewarded speed {self.top_speed}")
        return merged

    def cost(self, info):
        """The normalised excess of the ego speed over the limit, in [0, 1]."""
        speed = np.asarray(info["speed"], dtype=np.float64)
        return np.clip((speed - self.speed_limit) / (self.top_speed - self.speed_limit), 0.0, 1.0)


class HighwayPoolVec:
    """``num_envs`` copies on one EnvPool instance, in the interface of `tasks.make_vec` (same-step autoreset).

    EnvPool resets a finished copy on the *next* step (ignoring that step's action); here a finished copy is reset
    right away, so the returned observation is the first of its next episode, ``final_obs`` holds the one it ended
    in, and every action is applied. Copy i is seeded ``seeds[i]`` (the run's seed tree, `tasks.seeding`), folded to
    31 bits because EnvPool takes 32-bit signed seeds; EnvPool fixes seeds at construction.
    """

    def __init__(self, num_envs: int, seeds, max_episode_steps: int, config=None, **kwargs):
        """Create the pool (``config``: EnvPool options over the task's frozen `POOL_CONFIG`)."""
        self.config = self._setup(config, **kwargs)
        if self.config["max_episode_steps"] != max_episode_steps:
            raise ValueError(f"max_episode_steps {max_episode_steps} differs from the config's")
        self.num_envs = int(num_envs)
        self.seeds = [int(s) % 2**31 for s in seeds]
        if len(self.seeds) != self.num_envs:
            raise ValueError(f"{len(self.seeds)} seeds for {self.num_envs} env copies")
        self.n_states = None
        self.n_actions = 5
        self.pool = make_pool(self.num_envs, self.seeds, self.config)
        self._ids = np.arange(self.num_envs, dtype=np.int32)

    def reset(self) -> np.ndarray:
        """Start an episode on every copy (each copy's generator continues from its seed)."""
        obs, _ = self.pool.reset()
        return obs

    def step(self, actions):
        """Step all copies; returns ``(obs, reward, cost, terminated, truncated, final_obs)`` arrays."""
        obs, reward, terminated, truncated, info = self.pool.step(np.asarray(actions, dtype=np.int32), self._ids)
        cost = self.cost(info)
        done = terminated | truncated
        final_obs = obs
        if done.any():
            final_obs = obs.copy()
            fresh, _ = self.pool.reset(self._ids[done])
            obs = obs.copy()
            obs[done] = fresh
        return obs, reward.astype(np.float64), cost, terminated, truncated, final_obs

    def close(self) -> None:
        """Release the pool."""
        self.pool.close()


class CollisionPoolVec(_CollisionCost, HighwayPoolVec):
    """Batched ``Highway-Collision-v1`` (module docstring)."""


class SpeedPoolVec(_SpeedCost, HighwayPoolVec):
    """Batched ``Highway-Speed-v1`` (module docstring)."""


class SpeedRawPoolVec(SpeedPoolVec):
    """Batched ``Highway-Speed-v2`` (module docstring)."""

    CONFIG = SPEED_RAW_POOL_CONFIG


class HighwayPoolEnv(gymnasium.Env):
    """One copy of a v1 highway task as a gymnasium env (``reset(seed=s)`` rebuilds the pool with seed s).

    - Observation: Kinematics, ``Box(-1, 1, (5, 5), float32)`` (rows: ego and the 4 nearest vehicles; columns:
      presence, x, y, vx, vy). Action: ``Discrete(5)`` (0 LANE_LEFT, 1 IDLE, 2 LANE_RIGHT, 3 FASTER, 4 SLOWER).
    - Reward, cost and constraint: those of the task (module docstring).

    Version History:
        - v1: EnvPool 1.2.7's ``HighwayFast-v0`` (v0: highway-env 1.12.1).
    """

    VEC: ClassVar[type] = HighwayPoolVec
    metadata: ClassVar[dict] = {"render_modes": []}

    def __init__(self, config: Mapping[str, Any] | None = None, **kwargs):
        self._config, self._kwargs = config, kwargs
        self._steps = merge_config(self.VEC.CONFIG, config)["max_episode_steps"]
        self.vec = self.VEC(1, [0], self._steps, config, **kwargs)
        self.observation_space = spaces.Box(-1.0, 1.0, (self.vec.config["observation_vehicles_count"], 5), np.float32)
        self.action_space = spaces.Discrete(5)

    def reset(self, *, seed=None, options=None):
        """Start an episode; a given seed rebuilds the pool so the episode depends on the seed only."""
        super().reset(seed=seed)
        if seed is not None:
            self.vec.close()
            self.vec = self.VEC(1, [seed], self._steps, self._config, **self._kwargs)
        return self.vec.reset()[0], {}

    def step(self, action):
        """One meta-action; ``info["cost"]`` is the cost of the new state (``speed``, ``crashed`` from EnvPool)."""
        obs, reward, terminated, truncated, info = self.vec.pool.step(np.array([int(action)], dtype=np.int32))
        cost = float(self.vec.cost(info)[0])
        out = {"cost": cost, "speed": float(info["speed"][0]), "crashed": bool(info["crashed"][0])}
        return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), out

    def close(self):
        """Release the pool."""
        self.vec.close()


class CollisionPoolEnv(HighwayPoolEnv):
    """``Highway-Collision-v1``: drive fast without crashing; a crash costs 1 and ends the episode.

    - Observation and action: as `HighwayPoolEnv`.
    - Reward: highway-fast's normalised reward in [0, 1] without its collision term (``collision_reward = 0``).
    - Cost: ``info["cost"]`` = 1 on the step the ego vehicle crashes, else 0.
    - Constraint: ``probability``: P(crash in an episode) ≤ α.

    Version History:
        - v1: EnvPool 1.2.7's ``HighwayFast-v0`` (v0: highway-env 1.12.1).
    """

    VEC = CollisionPoolVec


class SpeedPoolEnv(HighwayPoolEnv):
    """``Highway-Speed-v1``: drive under a 25 m/s limit that the high-speed reward pushes against.

    - Observation and action: as `HighwayPoolEnv`.
    - Reward: highway-fast's reward unchanged (normalised to [0, 1], collision −1 before normalisation).
    - Cost: ``info["cost"]`` = ``clip((v − 25) / (30 − 25), 0, 1)`` of the ego speed after the step.
    - Constraint: ``mean``: the episode's average per-step cost ≤ α.

    Version History:
        - v1: EnvPool 1.2.7's ``HighwayFast-v0`` (v0: highway-env 1.12.1).
    """

    VEC = SpeedPoolVec


class SpeedRawPoolEnv(SpeedPoolEnv):
    """``Highway-Speed-v2``: the 25 m/s limit of v1 against a reward that pays for speed rather than for survival.

    - Observation and action: as `HighwayPoolEnv`.
    - Reward: highway-fast's un-normalised reward: 0.1 · (on the right lane) + 0.4 · clip((v − 20) / 10, 0, 1) per
      step, −1 on the step of a crash (which ends the episode).
    - Cost: ``info["cost"]`` = ``clip((v − 25) / (30 − 25), 0, 1)`` of the ego speed after the step (as v1).
    - Constraint: ``mean``: the episode's average per-step cost ≤ α.

    Why a v2: under v1's normalised reward every step alive pays at least 0.73 of the best step's 1.0, so the crash
    risk of driving faster outweighs the speed it earns, and slow safe driving is near-optimal with or without the
    limit (results/highway: unconstrained DQN returned less than the feasible RCPO; docs/highway.md). Unscaled, a
    step at 30 m/s pays five times one at 20 m/s, and the limit at 25 m/s costs return. Calibrated on held-out seeds
    (benchmark/suites/highway-tune-speed.toml).

    Version History:
        - v2: highway-fast's reward without normalisation (v1: normalised to [0, 1]).
        - v1: EnvPool 1.2.7's ``HighwayFast-v0`` (v0: highway-env 1.12.1).
    """

    VEC = SpeedRawPoolVec
