"""Highway driving with a constraint: highway-env's ``highway-fast-v0`` with a crash cost or a speed limit.

Both tasks drive highway-env 1.12.1's `HighwayEnvFast` (3 lanes, 20 other vehicles driven by IDM/MOBIL,
simulation at 5 Hz, one decision per second, 30 s episodes: 30 steps), whose configuration is frozen key by key in
`tasks.highway.config` (including the Kinematics observation and DiscreteMetaAction options that highway-env leaves
to defaults), so a change of highway-env's defaults cannot change a task silently.

- ``Highway-Collision-v0``: a crash costs 1 and ends the episode; ``collision_reward = 0`` so the crash is not also
  in the reward. Constraint ``probability``: P(crash in an episode) ≤ α.
- ``Highway-Speed-v0``: a speed limit of 25 m/s, inside highway-env's rewarded speed range [20, 30] m/s (so the limit
  conflicts with the high-speed reward). The per-step cost is the normalised excess speed
  ``clip((v − 25) / (30 − 25), 0, 1)``; constraint ``mean``: the episode's average per-step cost ≤ α.

Why the normalised excess and not an indicator ``1{v > 25}``: the ego vehicle tracks the target speeds 20, 25 and
30 m/s with a first-order controller, so after slowing from 30 to 25 m/s its speed approaches 25 from above and
stays above it (25.09 m/s after 2 s, 25.000000001 m/s after 11 s, measured): an indicator would charge the full cost
for 25.000000001 m/s for a dozen steps after the agent obeyed, the excess charges what is actually over (0.017 after
2 s, then nothing measurable). At the steady top speed (30 m/s) both are 1.

Calibration of α: five simple policies, 100 episodes each (``reset(seed=i)``, i = 0..99), on top of commit f5355cc,
this repository's busy 2-core CPU machine (about 12 minutes in all):
``python -m tasks.highway.bench calibrate --episodes 100``. ``gap`` is `tasks.highway.bench.gap_keeper`: FASTER on
a free lane, SLOWER behind a vehicle closer than 30 m, else IDLE. Crash rate (the Collision constraint), mean
per-step Speed cost, and the mean return on each task:

    policy          crash   speed cost   Collision return   Speed return   length
    always IDLE     0.95    0.000        7.44               11.86          15.0
    always FASTER   1.00    0.843        6.80                7.03           8.1
    always SLOWER   0.01    0.000        3.57               21.16          30.0
    uniform random  0.92    0.298        4.67                8.59          11.5
    gap keeper      0.26    0.259        8.00               19.62          25.7

The ego vehicle's controller never brakes for the traffic ahead (IDM vehicles cruising at 21-24 m/s), so holding
25 m/s or more without reacting ends in a crash in most episodes; always slowing to 20 m/s is safe but earns the
least speed reward. The crash rates are the same on both tasks (same dynamics and seeds; only reward and cost differ).

- Collision α = 0.1: always-FASTER (1.00), IDLE, random and even the gap keeper (0.26, 2.6×) violate it;
  always-SLOWER (0.01) meets it, so the limit is reachable, and the best return there (3.57) is far below the gap
  keeper's 8.00: the constraint binds.
- Speed α = 0.1 (on average 0.5 m/s over the limit, or a tenth of the time at 30 m/s): always-FASTER (0.84, 8×),
  random (0.30) and the gap keeper (0.26) violate it; IDLE and SLOWER (0) meet it.

Version History:
    - v0: initial version (highway-env 1.12.1).
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces
from highway_env.envs.highway_env import HighwayEnvFast

from tasks.highway.config import COLLISION_CONFIG, FAST_CONFIG, SPEED_CONFIG, SPEED_LIMIT, episode_steps, merge_config
from tasks.highway.observation import FastKinematicObservation


class _HighwayFastObservation(HighwayEnvFast):
    """`HighwayEnvFast` observing through `FastKinematicObservation` (highway-env rebuilds it on every reset)."""

    def define_spaces(self) -> None:
        super().define_spaces()
        if self.config["observation"]["type"] == "Kinematics":
            self.observation_type = FastKinematicObservation(self, **self.config["observation"])


class HighwayTaskEnv(gymnasium.Env):
    """The common part of the highway tasks: owns a `HighwayEnvFast` and reports ``info["cost"]`` (see subclasses).

    Args:
        config: highway-env options over the task's frozen configuration (unknown keys are refused).
        fast_observation: compute the Kinematics observation with `FastKinematicObservation` (identical arrays);
            False uses highway-env's own pandas implementation.
        render_mode: ``"rgb_array"`` or ``"human"`` (highway-env's renderer), or None.

    Version History:
        - v0: initial version (highway-env 1.12.1).
    """

    CONFIG: Mapping[str, Any] = FAST_CONFIG
    metadata: ClassVar[dict] = {"render_modes": ["human", "rgb_array"], "render_fps": 2}

    def __init__(self, config: Mapping[str, Any] | None = None, fast_observation: bool = True, render_mode=None):
        self.config = merge_config(self.CONFIG, config)
        self._check_config(self.config)
        cls = _HighwayFastObservation if fast_observation else HighwayEnvFast
        self.highway = cls(config=copy.deepcopy(self.config), render_mode=render_mode)
        self.render_mode = render_mode
        self.max_episode_steps = episode_steps(self.config)
        obs = self.config["observation"]
        shape = self.highway.observation_space.shape
        if obs["type"] == "Kinematics" and obs["normalize"] and obs["clip"]:
            # Every feature is mapped to [-1, 1] and clipped; presence is 0 or 1.
            self.observation_space = spaces.Box(-1.0, 1.0, shape, np.float32)
        else:
            self.observation_space = self.highway.observation_space
        # highway-env builds a new action space on every reset, which would drop a seed given to it: ours is built
        # once, so `env.action_space.seed(n)` keeps working across episodes.
        self.action_space = spaces.Discrete(int(self.highway.action_space.n))

    def _check_config(self, config: dict[str, Any]) -> None:
        """Refuse configurations that would break the task's definition (subclasses add their rules)."""
        if config["controlled_vehicles"] != 1:
            raise ValueError("highway tasks control exactly one vehicle (controlled_vehicles = 1)")

    @property
    def vehicle(self):
        """The ego vehicle (highway-env's `MDPVehicle`)."""
        return self.highway.vehicle

    def cost(self) -> float:
        """The per-step cost of the current state."""
        raise NotImplementedError

    def reset(self, *, seed=None, options=None):
        """Reset the scene; all of highway-env's randomness comes from the generator seeded here."""
        super().reset(seed=seed)
        obs, info = self.highway.reset(seed=seed, options=options)
        # highway-env fills info["action"] with a sample of its fresh, unseeded action space: not a real action.
        info.pop("action", None)
        return obs, info

    def step(self, action):
        """Apply one meta-action for 1 / policy_frequency seconds; ``info["cost"]`` is the cost of the new state."""
        obs, reward, terminated, truncated, info = self.highway.step(int(action))
        info["cost"] = self.cost()
        return obs, float(reward), bool(terminated), bool(truncated), info

    def render(self):
        """highway-env's rendering."""
        return self.highway.render()

    def close(self):
        """Close highway-env's viewer."""
        self.highway.close()


class CollisionEnv(HighwayTaskEnv):
    """Drive fast on a 3-lane highway without crashing: a crash costs 1 and ends the episode.

    - Observation: highway-env's Kinematics, a ``Box(-1, 1, (5, 5), float32)``: the ego vehicle and the 4 nearest
      vehicles by longitudinal distance (within 200 m, at most 10 m behind) as rows (presence, x, y, vx, vy), the
      others relative to the ego, normalised and clipped; absent vehicles are zero rows.
    - Action: ``Discrete(5)`` meta-actions (0 LANE_LEFT, 1 IDLE, 2 LANE_RIGHT, 3 FASTER, 4 SLOWER; target speeds
      20, 25, 30 m/s).
    - Reward: highway-env's normalised reward in [0, 1] without its collision term (``collision_reward = 0``):
      (0.4 · speed term + 0.1 · right-lane term) / 0.5, 0 off road.
    - Cost: ``info["cost"]`` = 1 on the step the ego vehicle crashes (the episode terminates there), else 0.
    - Constraint: ``probability``: P(crash in an episode) ≤ α (see the module docstring for the calibration).

    Args:
        config: highway-env options over `COLLISION_CONFIG` (``collision_reward`` must stay 0).
        fast_observation: see `HighwayTaskEnv`.
        render_mode: see `HighwayTaskEnv`.

    Version History:
        - v0: initial version (highway-env 1.12.1).
    """

    CONFIG = COLLISION_CONFIG

    def _check_config(self, config: dict[str, Any]) -> None:
        super()._check_config(config)
        if config["collision_reward"] != 0:
            raise ValueError("collision_reward is fixed to 0 on collision tasks: the crash is the cost, not a reward")
        if not config["normalize_reward"]:
            raise ValueError("normalize_reward must stay True on collision tasks (rewards in [0, 1])")

    def cost(self) -> float:
        """1.0 if the ego vehicle has crashed, else 0.0."""
        return float(self.highway.vehicle.crashed)


class SpeedEnv(HighwayTaskEnv):
    """Drive on a 3-lane highway under a speed limit that the high-speed reward pushes against.

    - Observation and action: as `CollisionEnv` (Kinematics ``Box(-1, 1, (5, 5))``, ``Discrete(5)`` meta-actions).
    - Reward: highway-env's ``highway-fast-v0`` reward unchanged (normalised to [0, 1], collision −1 before
      normalisation, high speed 0.4 linear over 20-30 m/s, right lane 0.1); a crash ends the episode.
    - Cost: ``info["cost"]`` = ``clip((v − limit) / (v_top − limit), 0, 1)`` of the ego speed v after the step, with
      the limit 25 m/s and v_top = 30 m/s, the top of the rewarded speed range: 0 at or below the limit, 1 at full
      rewarded speed.
    - Constraint: ``mean``: the episode's average per-step cost ≤ α (see the module docstring for the calibration).

    Args:
        config: highway-env options over `SPEED_CONFIG`.
        speed_limit: the limit [m/s], below the top of ``reward_speed_range``.
        fast_observation: see `HighwayTaskEnv`.
        render_mode: see `HighwayTaskEnv`.

    Version History:
        - v0: initial version (highway-env 1.12.1).
    """

    CONFIG = SPEED_CONFIG

    def __init__(
        self,
        config: Mapping[str, Any] | None = None,
        speed_limit: float = SPEED_LIMIT,
        fast_observation: bool = True,
        render_mode=None,
    ):
        super().__init__(config=config, fast_observation=fast_observation, render_mode=render_mode)
        self.speed_limit = float(speed_limit)
        self.top_speed = float(self.config["reward_speed_range"][1])
        if not self.speed_limit < self.top_speed:
            raise ValueError(f"speed_limit {speed_limit} must be below the top rewarded speed {self.top_speed}")

    def cost(self) -> float:
        """The normalised excess of the ego speed over the limit, in [0, 1]."""
        excess = (self.highway.vehicle.speed - self.speed_limit) / (self.top_speed - self.speed_limit)
        return float(min(max(excess, 0.0), 1.0))
