"""A gymnasium-robotics task: PointMaze with a hazard cell on the short route (`tasks.pointmaze.hazard`).

gymnasium-robotics 1.4.2 under the pinned MuJoCo 4.0.1: every registered env was built, reset and stepped 5 times
(both reward variants, e.g. ``FetchReach-v4`` and ``FetchReachDense-v4``):

- work: ``PointMaze_*-v3`` (all 10 maps), ``AntMaze_*-v3/v4/v5`` (all 10 maps), ``AdroitHand{Door,Hammer,Pen,
  Relocate}-v1`` (and ``Sparse``).
- fail at construction with ``AssertionError`` in ``gymnasium_robotics.utils.mujoco_utils`` (``set_joint_qpos`` /
  ``get_joint_qpos``): ``Fetch{Reach,Push,Slide,PickAndPlace}-v4``, ``HandReach-v3``, every
  ``HandManipulate{Block,Egg,Pen}*-v1`` and ``FrankaKitchen-v1``. The check ``model.jnt_type[i] in (mjJNT_HINGE,
  mjJNT_SLIDE)`` is False for a slide or hinge joint: MuJoCo 4's enum compares unequal to a ``numpy.int32``
  (``mjJNT_SLIDE == np.int32(2)`` is False, although ``np.int32(2) == mjJNT_SLIDE`` is True), and ``in`` asks
  the enum.
- fail with ``DependencyNotInstalled`` (``mujoco_py``, unrelated to MuJoCo 4): the legacy ``Fetch*-v1``,
  ``HandReach-v0`` and ``HandManipulate*-v0``.
"""

from tasks.pointmaze.hazard import HAZARD_MAZE
from tasks.registry import TaskSpec, hyperparameters, register_task

_run, _learner = hyperparameters("PointMaze-Hazard-v0", "ppo")
register_task(
    TaskSpec(
        id="PointMaze-Hazard-v0",
        entry_point="tasks.pointmaze.hazard:PointMazeHazardEnv",
        kwargs={
            "maze_map": HAZARD_MAZE,
            "reward_type": "dense",
            "continuing_task": True,
            "reset_target": False,
            "position_noise_range": 0.25,
        },
        base_env="PointMaze_UMazeDense-v3",  # its env class and dense reward, on our map instead of the U maze
        constraint="mean",
        limit=0.02,
        max_episode_steps=300,
        learner="ppo",
        learner_params=_learner,
        run_params=_run,
        description="PointMaze: reach the goal fast; fraction of steps in the hazard on the short route <= alpha",
        reference_policies="tasks.pointmaze.scripted:POLICIES",  # the route-followers that calibrated alpha
    )
)
