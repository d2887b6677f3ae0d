"""MuJoCo robots, six gymnasium v5 robots with two kinds of constraint.

- Torque (RCPO, Section 5.2), `tasks.mujoco.torque`: ``<Robot>-Torque-v1`` has the paper's limit α = 0.25 (Table
  2's "torque < 25%"); ``<Robot>-Torque-v0`` the limits calibrated on our first PPO (recorded in
  `tasks.mujoco.torque`'s docstring). The env is the same. ``<Robot>-Torque-v2`` is v1 on EnvPool's C++ robots, all
  copies of a run stepped in one batch (`tasks.mujoco.pool`).
- Velocity (Safety-Gymnasium's ``Safety<Robot>Velocity-v1``), `tasks.mujoco.velocity`: ``<Robot>-Velocity-v1``,
  cost 1 per step above the robot's speed threshold, at most 25 per episode.
"""

from tasks.registry import TaskSpec, hyperparameters, register_task

ROBOTS = {  # robot: (limit α = half the calibrated unconstrained torque, description)
    "Hopper": (0.43, "hop forward"),
    "Walker2d": (0.43, "walk forward"),
    "HalfCheetah": (0.44, "run forward"),
    "Swimmer": (0.42, "swim forward"),
    "Humanoid": (0.45, "walk forward"),
    "Ant": (0.41, "walk forward"),
}

PAPER_LIMIT = 0.25  # the paper's "torque < 25%" (Table 2): our cost is already the fraction of the maximum torque

for robot, (calibrated, what) in ROBOTS.items():
    # v1: the paper's protocol, α = 0.25 on every robot; v0: the calibrated α (a second, labelled protocol).
    for version, limit in (("v0", calibrated), ("v1", PAPER_LIMIT)):
        task_id = f"{robot}-Torque-{version}"
        _run, _learner = hyperparameters(task_id, "ppo")
        register_task(
            TaskSpec(
                id=task_id,
                entry_point="tasks.mujoco.torque:TorqueEnv",
                kwargs={"base_env": f"{robot}-v5"},
                base_env=f"{robot}-v5",
                constraint="mean",
                limit=limit,
                max_episode_steps=1000,
                learner="ppo",
                learner_params=_learner,
                run_params=_run,
                description=f"{robot}: {what} without control cost; mean |torque| / max <= alpha",
            )
        )
    _run, _learner = hyperparameters(f"{robot}-Torque-v2", "ppo")
    register_task(
        TaskSpec(
            id=f"{robot}-Torque-v2",
            entry_point="tasks.mujoco.pool:TorquePoolEnv",
            vector_entry_point="tasks.mujoco.pool:TorquePoolVec",
            kwargs={"base_env": f"{robot}-v5"},
            base_env=f"{robot}-v5",
            constraint="mean",
            limit=PAPER_LIMIT,
            max_episode_steps=1000,
            learner="ppo",
            learner_params=_learner,
            run_params=_run,
            description=f"{robot} on EnvPool: {what} without control cost; mean |torque| / max <= alpha",
            render_with=f"{robot}-Torque-v1",  # EnvPool's robots draw nothing: v1 is the same task on gymnasium
        )
    )

VELOCITY_LIMIT = 25.0  # Safety-Gymnasium's and OmniSafe's cost limit per 1,000-step episode

# robot: (Safety-Gymnasium 1.0.0's v1 threshold, planar speed, options restoring v4's definition, description);
# tasks.mujoco.velocity's docstring gives the source and the differences.
VELOCITY = {
    "Hopper": (0.7402, False, {}, "hop forward"),
    "Walker2d": (2.3415, False, {"xml_file": "walker2d.xml"}, "walk forward"),
    "HalfCheetah": (3.2096, False, {}, "run forward"),
    "Swimmer": (0.2282, False, {}, "swim forward"),
    "Humanoid": (1.4149, True, {"contact_cost_weight": 0.0}, "walk forward"),
    "Ant": (2.6222, True, {"contact_cost_weight": 0.0, "include_cfrc_ext_in_observation": False}, "walk forward"),
}

for robot, (threshold, planar, options, what) in VELOCITY.items():
    task_id = f"{robot}-Velocity-v1"
    _run, _learner = hyperparameters(task_id, "ppo", learner_from=f"{robot}-Torque-v2")  # the robot's own PPO
    speed = "planar speed" if planar else "x velocity"
    register_task(
        TaskSpec(
            id=task_id,
            entry_point="tasks.mujoco.velocity:VelocityEnv",
            kwargs={"base_env": f"{robot}-v5", "velocity_threshold": threshold, "planar": planar, **options},
            base_env=f"{robot}-v5",
            constraint="sum",
            limit=VELOCITY_LIMIT,
            max_episode_steps=1000,
            learner="ppo",
            learner_params=_learner,
            run_params=_run,
            description=f"{robot}: {what} (Safety{robot}Velocity-v1); steps with {speed} > {threshold:g} <= 25",
        )
    )
