"""MuJoCo robots with a torque constraint (RCPO, Tessler et al. 2019, Section 5.2).

Each task is a gymnasium v5 MuJoCo locomotion env with its control cost removed from the reward
(``ctrl_cost_weight=0``), so torque is constrained, not also penalised. The per-step cost is the mean over motors
of the normalised absolute torque,

    c(a) = (1/m) Σ_i |a_i| / a_max,i ∈ [0, 1],

of the action actually applied (clipped to the action box), and the constraint is of kind ``mean``: the average
per-step cost over an episode must stay ≤ α. A do-nothing policy (a = 0) has cost 0, so every limit is reachable.

Calibration of α: unconstrained PPO (the task's ppo settings), 300k env steps, seed 0, commit 9ec9048, this
repository's 2-core CPU machine, one run at a time beside other jobs:
``rcpo-bench run <Robot>-Torque-v0 unconstrained --steps 300000 --seed 0``. Its final policy's mean normalised
torque on 10 evaluation episodes, and α = half of it (rounded to 0.01), so the unconstrained policy violates α
twofold and a do-nothing policy (cost 0) satisfies it:

    robot         unconstrained torque   return   wall     α
    Hopper        0.8587                  580.6   155 s    0.43
    Walker2d      0.8525                  234.6   177 s    0.43
    HalfCheetah   0.8767                 2096.3   116 s    0.44
    Swimmer       0.8473                   13.8   147 s    0.42
    Humanoid      0.8978                  402.0   399 s    0.45
    Ant           0.8272                  499.7   293 s    0.41

Unconstrained PPO saturates the torque on every robot: its Gaussian starts with σ = 1 (E|clip(N(0,1))| ≈ 0.64)
and nothing in the reward holds it back, so the six limits are close to one another.

Version History:
    - v1: the paper's limit α = 0.25 on every robot (Table 2, "torque < 25%"); env unchanged.
    - v0: initial version (gymnasium 1.4.0 v5 envs, MuJoCo 4.0.1), limits calibrated as above.
"""

from __future__ import annotations

import numpy as np

from tasks.mujoco.robot import RobotEnv


def torque_weights(low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """``w`` with ``c(a) = |a| · w``: ``w_i = 1 / (m · a_max,i)``, the cost as one dot product per step."""
    return 1.0 / (np.maximum(np.abs(low), np.abs(high)) * low.size)


class TorqueEnv(RobotEnv):
    """A v5 MuJoCo robot without control cost in the reward, reporting the normalised torque in ``info["cost"]``.

    - Observation and action spaces: the robot's (``base_env``); actions are clipped to the action box.
    - Reward: the robot's reward with ``ctrl_cost_weight = 0`` (forward progress, health; Ant and Humanoid keep
      their contact cost).
    - Cost: ``info["cost"]`` = mean_i |a_i| / a_max,i of the clipped action, in [0, 1].
    - Constraint: ``mean``: the episode's average per-step cost ≤ α (per robot, from calibration runs: see the
      module docstring).

    Args:
        base_env: the gymnasium id of the robot, e.g. ``Hopper-v5``.
        **kwargs: options of the robot (``ctrl_cost_weight`` is fixed to 0 and may not be given).

    Version History:
        - v1: the paper's limit α = 0.25 on every robot; env unchanged.
        - v0: initial version (gymnasium 1.4.0 v5 robots, MuJoCo 4.0.1), calibrated limits.
    """

    def __init__(self, base_env: str, **kwargs):
        if "ctrl_cost_weight" in kwargs:
            raise ValueError("ctrl_cost_weight is fixed to 0 on torque tasks: torque is the constraint, not a reward")
        super().__init__(base_env, ctrl_cost_weight=0.0, **kwargs)
        self._low = self.action_space.low.astype(np.float64)
        self._high = self.action_space.high.astype(np.float64)
        self._weights = torque_weights(self._low, self._high)  # numpy's mean would cost ~10 µs a step here

    def step(self, action):
        """Step with the action clipped to the box; ``info["cost"]`` is its mean normalised absolute value."""
        applied = np.minimum(np.maximum(action, self._low), self._high)  # np.clip is slower on tiny arrays
        obs, reward, terminated, truncated, info = self.robot.step(applied)
        info["cost"] = float(np.abs(applied) @ self._weights)
        return obs, float(reward), terminated, truncated, info
