"""The task registry: one `TaskSpec` per constrained task, mirrored into gymnasium's registry.

A task is a gymnasium env whose ``step`` returns the per-step constraint signal in ``info["cost"]``, plus the
metadata a benchmark needs to use it honestly: the kind of constraint, its default limit α, the default learner and
its hyperparameters. ``register_task`` refuses duplicate ids (gymnasium would silently override) and ``make``
refuses unknown ids and unknown keyword overrides, naming the bad value.

The step contract, checked on every step of every run (`make_vec` wraps the batch in `tasks.vector.CheckedVec`):
the reward is a finite number; the cost is a finite number ≥ 0, and exactly 0 or 1 under a ``probability``
constraint (1 marks the failure). A step that breaks it stops the run with one line naming the task, the step of
the env copy, the field and the value.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import functools
import importlib
import re
from collections.abc import Mapping
from typing import Any

import gymnasium

from tasks.seeding import SEED_SCHEME, stream_seeds

NAMESPACE = "rcpo"
CONSTRAINT_KINDS = ("mean", "discounted", "probability", "sum")
_ID_PATTERN = re.compile(r"^[A-Z][A-Za-z0-9]*-[A-Z][A-Za-z0-9]*-v[0-9]+$")


class TaskError(ValueError):
    """Bad task input: an unknown id, a malformed spec or an unknown override. The message names the bad value."""


@dataclasses.dataclass(frozen=True)
class TaskSpec:
    """Everything the benchmark needs to know about one constrained task.

    Attributes:
        id: ``<Domain>-<Scenario>-v<N>``, each segment UpperCamelCase (e.g. ``GridWorld-MarsRover-v0``).
        entry_point: ``"module:Class"`` of the gymnasium env (imported lazily, so specs stay serialisable).
        constraint: how the per-step cost becomes the constrained quantity J_C: ``mean`` (per-step average over an
            episode), ``discounted`` (discounted sum), ``probability`` (probability that an episode ends in a failure
            whose step costs 1), ``sum`` (undiscounted sum per episode).
        limit: the default threshold α of the constraint ``J_C ≤ α``; a run may override it.
        max_episode_steps: the time limit (episodes are truncated after this many steps).
        kwargs: keyword arguments of the env constructor (frozen into the spec; ``make`` may override them).
        base_env: the upstream env this task wraps (e.g. ``Hopper-v5``), or None for our own envs.
        vector_entry_point: ``"module:Class"`` of a batched implementation (many copies stepped at once), or None.
        learner: the default learner (``a2c``, ``dqn``, ``ppo``).
        learner_params: task-specific hyperparameters of the learner, over the learner's defaults.
        run_params: task-specific run settings (``steps``, ``multiplier_lr``, ...), over the run defaults.
        extras: optional dependency groups the task needs (``pip install rcpo-bench[<extra>]``).
        description: one line for ``rcpo-bench list``.
        reference_policies: ``"module:NAME"`` of a dict ``{name: policy(obs, rng) -> action}`` of scripted policies
            (one observation in, one action out; ``rng`` a `numpy.random.Generator`), the reference points of the
            task's results (algorithm ``scripted``), or None. Not part of the task's definition: a reference
            policy does not change the task.
        render_with: the id of a task whose env draws this task's episodes, when this one's has no renderer and
            that one has the same observations, actions and dynamics' definition (EnvPool's twins: highway-env's v0
            task for highway v1, gymnasium's Torque-v1 for a robot's Torque-v2), or None. Not part of the
            definition either.
        render_kwargs: constructor kwargs that make ``render_with``'s env this task's twin where its own
            defaults differ (highway v2's un-normalised reward on highway-env's v0 task); empty for most.
    """

    id: str
    entry_point: str
    constraint: str
    limit: float
    max_episode_steps: int
    kwargs: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    base_env: str | None = None
    vector_entry_point: str | None = None
    learner: str = "a2c"
    learner_params: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    run_params: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    extras: tuple[str, ...] = ()
    description: str = ""
    reference_policies: str | None = None
    render_with: str | None = None
    render_kwargs: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        """Validate the spec so a malformed registration fails at import time, not mid-run."""
        if not _ID_PATTERN.match(self.id):
            raise TaskError(
                f"task id {self.id!r} is not of the form <Domain>-<Scenario>-v<N> (UpperCamelCase segments)"
            )
        if self.constraint not in CONSTRAINT_KINDS:
            raise TaskError(
                f"task {self.id}: constraint {self.constraint!r} is not one of {', '.join(CONSTRAINT_KINDS)}"
            )
        if not (isinstance(self.limit, int | float) and self.limit >= 0):
            raise TaskError(f"task {self.id}: limit {self.limit!r} must be a number >= 0")
        if not (isinstance(self.max_episode_steps, int) and self.max_episode_steps > 0):
            raise TaskError(f"task {self.id}: max_episode_steps {self.max_episode_steps!r} must be a positive int")
        for name in ("entry_point", "vector_entry_point", "reference_policies"):
            value = getattr(self, name)
            if value is not None and ":" not in value:
                raise TaskError(f"task {self.id}: {name} {value!r} must look like 'package.module:Class'")
        self.definition()  # the kwargs must be plain data: they are hashed into every run's config

    def definition(self) -> dict[str, Any]:
        """What defines the task's outcome, as plain JSON data (part of every run's config hash).

        The entry points, env kwargs, base env, constraint, default limit and time limit; the id (with its
        version) is in the run's config already. Learner settings are left out: runs record their own.

        Raises:
            TaskError: if the kwargs are not plain data (numbers, strings, booleans, None, lists, tables).
        """
        return {
            "entry_point": self.entry_point,
            "vector_entry_point": self.vector_entry_point,
            "base_env": self.base_env,
            "kwargs": _plain(self.id, "kwargs", self.kwargs),
            "constraint": self.constraint,
            "limit": float(self.limit),
            "max_episode_steps": self.max_episode_steps,
        }

    @property
    def gym_id(self) -> str:
        """The id under which gymnasium knows this task (``rcpo/<id>``)."""
        return f"{NAMESPACE}/{self.id}"

    @property
    def domain(self) -> str:
        """The first segment of the id (``GridWorld``, ``Hopper``, ...)."""
        return self.id.split("-")[0]


def _plain(task_id: str, where: str, value: Any) -> Any:
    """``value`` as JSON data (tables with sorted string keys, tuples as lists), or a `TaskError` naming it."""
    if value is None or isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, Mapping):
        return {str(k): _plain(task_id, f"{where}.{k}", value[k]) for k in sorted(value, key=str)}
    if isinstance(value, list | tuple):
        return [_plain(task_id, f"{where}[{i}]", v) for i, v in enumerate(value)]
    raise TaskError(
        f"task {task_id}: {where} = {value!r} is a {type(value).__name__}; spec kwargs must be plain data "
        "(numbers, strings, booleans, None, lists, tables)"
    )


_REGISTRY: dict[str, TaskSpec] = {}


def register_task(spec: TaskSpec) -> TaskSpec:
    """Add a task to our registry and to gymnasium's (under the ``rcpo/`` namespace).

    What a task must satisfy (the contract tests in ``tests/test_registry.py`` run on every registered id):

    - ``step`` returns gymnasium's 5-tuple with the per-step cost in ``info["cost"]``: a finite float ≥ 0, and 0 or
      1 under a ``probability`` constraint; the reward is finite. Runs check this on every step
      (`tasks.vector.CheckedVec`).
    - The env passes gymnasium's ``check_env``, and the same seed gives the same rollout.
    - The env class has a docstring stating the reward, cost, constraint and limit, and ending with a
      ``Version History:`` section (gymnasium's convention); a changed task gets a new ``-vN`` id.
    - Its module imports from ``tasks.registry`` (not from the ``tasks`` package, which is still being imported
      when a task module registers itself).

    Raises:
        TaskError: if a task with the same id is already registered (ids are never silently overridden).
    """
    if spec.id in _REGISTRY:
        raise TaskError(f"task id {spec.id!r} is already registered; bump its version (-vN) for a changed task")
    _REGISTRY[spec.id] = spec
    gymnasium.register(
        id=spec.gym_id,
        entry_point=spec.entry_point,
        max_episode_steps=spec.max_episode_steps,
        kwargs=dict(spec.kwargs),
    )
    return spec


def unregister_task(task_id: str) -> None:
    """Remove a task from both registries (for tests and interactive experiments)."""
    spec = _REGISTRY.pop(task_id, None)
    if spec is not None:
        gymnasium.registry.pop(spec.gym_id, None)


def get_spec(task_id: str) -> TaskSpec:
    """Return the spec of a registered task.

    Raises:
        TaskError: for an unknown id, naming the closest registered ids.
    """
    try:
        return _REGISTRY[task_id]
    except KeyError:
        close = difflib.get_close_matches(task_id, list(_REGISTRY), n=3, cutoff=0.4)
        hint = f"; did you mean {', '.join(close)}?" if close else f"; known tasks: {', '.join(sorted(_REGISTRY))}"
        raise TaskError(f"unknown task {task_id!r}{hint}") from None


def list_tasks() -> list[TaskSpec]:
    """All registered tasks, sorted by id."""
    return [_REGISTRY[k] for k in sorted(_REGISTRY)]


def _load(entry_point: str):
    module, _, attr = entry_point.partition(":")
    return getattr(importlib.import_module(module), attr)


def _check_overrides(spec: TaskSpec, overrides: Mapping[str, Any], target) -> None:
    import inspect

    params = inspect.signature(target).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return
    allowed = sorted(k for k in params if k not in ("self", "render_mode"))
    for key in overrides:
        if key not in params:
            raise TaskError(f"task {spec.id}: unknown env option {key!r} (allowed: {', '.join(allowed) or 'none'})")


def make(task_id: str, **overrides) -> gymnasium.Env:
    """Create the gymnasium env of a task (with its time limit), overriding constructor kwargs.

    Raises:
        TaskError: for an unknown id or an override the env constructor does not take.
    """
    spec = get_spec(task_id)
    _check_overrides(spec, overrides, _load(spec.entry_point))
    return gymnasium.make(spec.gym_id, **overrides)


def make_vec(
    task_id: str, num_envs: int, seed: int, purpose: str = "train-env", scheme: int = SEED_SCHEME, **overrides
):
    """Create ``num_envs`` copies of a task stepped as one batch, copy i on stream (``seed``, ``purpose``, i).

    The copies' seeds come from the run's seed tree (`tasks.seeding.stream_seeds`): ``purpose`` is ``train-env`` for
    a learner's copies and ``eval-env`` for the evaluation episodes, ``scheme`` the run's seed scheme.

    Uses the task's batched implementation (``vector_entry_point``) when it has one, else gymnasium's
    `SyncVectorEnv` (`tasks.vector.GymVecAdapter`). The interface: ``reset() -> obs``, ``step(actions) -> (obs,
    reward, cost, terminated, truncated, final_obs)`` on arrays, with same-step autoreset (``obs`` is the first
    observation of the next episode where an episode ended; ``final_obs`` holds the observation it ended in).

    Every step is checked against the task contract (`tasks.vector.CheckedVec`): a reward or cost that breaks it
    stops the caller with a `tasks.vector.ContractError` naming the task, the step, the field and the value.

    Raises:
        TaskError: for an unknown id or a bad override.
    """
    from tasks.vector import CheckedVec, GymVecAdapter

    spec = get_spec(task_id)
    seeds = stream_seeds(seed, purpose, num_envs, scheme)
    if spec.vector_entry_point is None:
        _check_overrides(spec, overrides, _load(spec.entry_point))
        vec = GymVecAdapter([functools.partial(make, task_id, **overrides) for _ in range(num_envs)], seeds)
    else:
        cls = _load(spec.vector_entry_point)
        _check_overrides(spec, overrides, cls)
        kwargs = {**spec.kwargs, **overrides}
        vec = cls(num_envs=num_envs, seeds=seeds, max_episode_steps=spec.max_episode_steps, **kwargs)
    return CheckedVec(vec, spec.id, spec.constraint)


def tabular_model(task_id: str, **overrides):
    """The exact model (`tasks.tabular.TabularCMDP`) of a tabular task, with the task's time limit as its horizon.

    Raises:
        TaskError: if the task has no tabular model.
    """
    spec = get_spec(task_id)
    env = make(task_id, **overrides)
    try:
        model_fn = getattr(env.unwrapped, "tabular_model", None)
        if model_fn is None:
            raise TaskError(f"task {task_id} is not tabular: it exposes no tabular_model()")
        return model_fn().with_horizon(spec.max_episode_steps)
    finally:
        env.close()


@functools.lru_cache(maxsize=64)
def observation_action_spaces(task_id: str) -> tuple[gymnasium.Space, gymnasium.Space]:
    """The observation and action spaces of a task (one env is built once per process to read them)."""
    env = make(task_id)
    try:
        return env.observation_space, env.action_space
    finally:
        env.close()


def reference_policies(task_id: str) -> dict[str, Any]:
    """The task's scripted reference policies by name (`TaskSpec.reference_policies`); empty if it has none."""
    entry = get_spec(task_id).reference_policies
    return dict(_load(entry)) if entry is not None else {}


def is_tabular(task_id: str) -> bool:
    """Whether the task's env exposes an exact tabular model."""
    return hasattr(_load(get_spec(task_id).entry_point), "tabular_model")


@functools.cache
def _hyperparams_file() -> dict[str, Any]:
    """``tasks/hyperparams.toml``, parsed once (every task's registration reads it)."""
    import tomllib
    from pathlib import Path

    return tomllib.loads((Path(__file__).with_name("hyperparams.toml")).read_text())


def hyperparameters(
    task_id: str, learner: str, learner_from: str | None = None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The run settings and learner hyperparameters of a task from ``tasks/hyperparams.toml`` (empty if absent).

    Merge order: ``[defaults.<learner>.run]`` < the task's table < its ``[<task>.<learner>.run]`` table (run
    settings), and ``[defaults.<learner>]`` < ``learner_from``'s ``[<task>.<learner>]`` table, when given (a task
    that runs another's learner: a robot's velocity task takes its Torque-v2 task's) < the task's own.
    """
    data = _hyperparams_file()
    defaults = dict(data.get("defaults", {}).get(learner, {}))
    default_run = defaults.pop("run", {})
    table = data.get(task_id, {})
    learner_table = dict(table.get(learner, {}))
    learner_run = learner_table.pop("run", {})
    inherited = {k: v for k, v in data.get(learner_from, {}).get(learner, {}).items() if k != "run"}
    run = {**default_run, **{k: v for k, v in table.items() if not isinstance(v, dict)}, **learner_run}
    return copy.deepcopy(run), copy.deepcopy({**defaults, **inherited, **learner_table})  # the cache stays as read
