"""Grid-world tasks: the Mars rover of RCPO's Section 5.1."""

from tasks.registry import TaskSpec, hyperparameters, register_task

_run, _learner = hyperparameters("GridWorld-MarsRover-v0", "a2c")
register_task(
    TaskSpec(
        id="GridWorld-MarsRover-v0",
        entry_point="tasks.gridworld.mars_rover:MarsRoverEnv",
        vector_entry_point="tasks.gridworld.mars_rover:MarsRoverVec",
        constraint="probability",
        limit=0.01,
        max_episode_steps=200,
        learner="a2c",
        learner_params=_learner,
        run_params=_run,
        description="Mars rover: reach the goal fast; P(hit a rock) <= alpha (paper: 0.01 and 0.5)",
    )
)
