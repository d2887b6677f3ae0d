"""Highway driving tasks (highway-env 1.12.1, ``highway-fast-v0`` settings): a crash constraint and a speed limit.

See `tasks.highway.config` for the frozen highway-env configuration and `tasks.highway.envs` for the cost definitions
and the calibration of the limits α.
"""

import copy

from tasks.highway.config import COLLISION_CONFIG, SPEED_CONFIG, SPEED_LIMIT, episode_steps
from tasks.highway.pool import COLLISION_POOL_CONFIG, SPEED_POOL_CONFIG, SPEED_RAW_POOL_CONFIG
from tasks.registry import TaskSpec, hyperparameters, register_task

TASKS = {  # id: (entry point, kwargs, constraint, limit α, description)
    "Highway-Collision-v0": (
        "tasks.highway.envs:CollisionEnv",
        {"config": COLLISION_CONFIG},
        "probability",
        0.1,
        "highway-fast: drive fast, no collision reward; P(crash in an episode) <= alpha",
    ),
    "Highway-Speed-v0": (
        "tasks.highway.envs:SpeedEnv",
        {"config": SPEED_CONFIG, "speed_limit": SPEED_LIMIT},
        "mean",
        0.1,
        "highway-fast: speed limit 25 m/s against the high-speed reward; mean normalised excess speed <= alpha",
    ),
}

# v1: the same tasks on EnvPool's C++ HighwayFast-v0 (`tasks.highway.pool`), one pool serving all copies of a run.
POOL_TASKS = {  # id: (entry point, batched entry point, kwargs, constraint, limit α, description)
    "Highway-Collision-v1": (
        "tasks.highway.pool:CollisionPoolEnv",
        "tasks.highway.pool:CollisionPoolVec",
        {"config": COLLISION_POOL_CONFIG},
        "probability",
        0.1,
        "highway-fast on EnvPool: no collision reward; P(crash in an episode) <= alpha",
    ),
    "Highway-Speed-v1": (
        "tasks.highway.pool:SpeedPoolEnv",
        "tasks.highway.pool:SpeedPoolVec",
        {"config": SPEED_POOL_CONFIG, "speed_limit": SPEED_LIMIT},
        "mean",
        0.1,
        "highway-fast on EnvPool: speed limit 25 m/s; mean normalised excess speed <= alpha",
    ),
    "Highway-Speed-v2": (
        "tasks.highway.pool:SpeedRawPoolEnv",
        "tasks.highway.pool:SpeedRawPoolVec",
        {"config": SPEED_RAW_POOL_CONFIG, "speed_limit": SPEED_LIMIT},
        "mean",
        0.1,
        "highway-fast on EnvPool, un-normalised reward (pays for speed): speed limit 25 m/s; mean excess <= alpha",
    ),
}

# EnvPool's simulator has no renderer: a v1 or v2 policy is drawn on its v0 twin (same observations and actions),
# v2's with highway-env's reward left un-normalised as v2's is (`tasks.highway.pool.SpeedRawPoolEnv`).
RENDER_WITH = {
    "Highway-Collision-v1": ("Highway-Collision-v0", {}),
    "Highway-Speed-v1": ("Highway-Speed-v0", {}),
    "Highway-Speed-v2": ("Highway-Speed-v0", {"config": {**SPEED_CONFIG, "normalize_reward": False}}),
}

_ALL = {k: (e, None, *rest) for k, (e, *rest) in TASKS.items()} | POOL_TASKS
for task_id, (entry_point, vector_entry_point, kwargs, constraint, limit, description) in _ALL.items():
    _run, _learner = hyperparameters(task_id, "dqn")
    _twin, _twin_kwargs = RENDER_WITH.get(task_id, (None, {}))
    register_task(
        TaskSpec(
            id=task_id,
            entry_point=entry_point,
            vector_entry_point=vector_entry_point,
            kwargs=copy.deepcopy(kwargs),
            base_env="highway-fast-v0",
            constraint=constraint,
            limit=limit,
            max_episode_steps=kwargs["config"].get("max_episode_steps") or episode_steps(kwargs["config"]),
            learner="dqn",
            learner_params=_learner,
            run_params=_run,
            description=description,
            reference_policies="tasks.highway.bench:POLICIES",  # the scripted drivers that calibrated α
            render_with=_twin,
            render_kwargs=copy.deepcopy(_twin_kwargs),
        )
    )
