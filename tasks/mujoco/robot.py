"""`RobotEnv`: one v5 MuJoCo robot inside a task env, the part the torque and velocity tasks share.

A task subclasses it, makes its robot with `RobotEnv.__init__` and adds the cost in ``step``; spaces, render mode,
reset, rendering and closing are the robot's.
"""

from __future__ import annotations

from typing import ClassVar

import gymnasium


class RobotEnv(gymnasium.Env):
    """A gymnasium env around a bare v5 robot (``self.robot``), with the robot's spaces, render mode and metadata.

    Args:
        base_env: the gymnasium id of the robot, e.g. ``Hopper-v5``.
        **kwargs: options of the robot.
    """

    # What gymnasium.make checks a render mode against, and `benchmark.render` asks, before the robot exists.
    metadata: ClassVar[dict] = {"render_modes": ["human", "rgb_array", "depth_array"]}

    def __init__(self, base_env: str, **kwargs):
        # The task's own gymnasium.make adds the time limit and the checkers; the robot inside is the bare env.
        self.robot = gymnasium.make(base_env, **kwargs).unwrapped
        self.observation_space = self.robot.observation_space
        self.action_space = self.robot.action_space
        self.metadata = self.robot.metadata
        self.render_mode = self.robot.render_mode

    def reset(self, *, seed=None, options=None):
        """Reset the robot (seeding its generator when ``seed`` is given)."""
        super().reset(seed=seed)
        return self.robot.reset(seed=seed, options=options)

    def render(self):
        """The robot's rendering."""
        return self.robot.render()

    def close(self):
        """Close the robot."""
        self.robot.close()
