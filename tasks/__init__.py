"""Constrained tasks: the registry and the built-in tasks (registered on import, nothing else happens)."""

from tasks import gridworld, highway, mujoco, pointmaze  # noqa: F401  (register the built-in tasks)
from tasks.registry import (
    CONSTRAINT_KINDS,
    TaskError,
    TaskSpec,
    get_spec,
    is_tabular,
    list_tasks,
    make,
    make_vec,
    register_task,
    tabular_model,
    unregister_task,
)

__all__ = [
    "CONSTRAINT_KINDS",
    "TaskError",
    "TaskSpec",
    "get_spec",
    "is_tabular",
    "list_tasks",
    "make",
    "make_vec",
    "register_task",
    "tabular_model",
    "unregister_task",
]
