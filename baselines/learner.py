"""The learner plug-in interface: what the runner needs from a learner, and nothing learner-specific besides.

A learner (registered by entry point in `baselines.registry.LEARNERS`) is a subclass of `Learner` with

- ``Config``: a dataclass of its hyperparameters with ``gamma`` and ``num_envs`` fields; it validates itself in
  ``__post_init__`` (`check_fields`) and names the bad key and value (`ParamError`);
- `Learner.check_spaces`: which observation and action spaces it supports;
- ``penalties``: the penalty kinds of `baselines.multipliers.Algorithm` it implements;
- `Learner.train`: trains against the run's multiplier through one `baselines.constraints.ConstraintTracker` and
  returns a `Policy`; `Learner.load` rebuilds that policy from a saved run folder.

A `Policy` acts in each of its ``modes`` (the first is the one a run is scored on), is saved as ``model.pt`` and,
on tabular tasks, gives its action probabilities π[s, a] for exact evaluation.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from baselines.constraints import ConstraintTracker
from baselines.multipliers import Multiplier, PenaltyShape
from tasks.seeding import SEED_SCHEME

MODEL_FILE = "model.pt"
MAX_ENV_COPIES = 10_000  # env copies of one batch (training's num_envs, evaluation's eval_episodes)


class ParamError(ValueError):
    """A bad hyperparameter: ``key`` names it, the message gives the value and what is allowed."""

    def __init__(self, key: str, value: Any, why: str):
        super().__init__(f"{key}={value!r} {why}")
        self.key = key


def check_fields(config, positive=(), fractions=(), probabilities=(), choices: dict | None = None) -> None:
    """Validate a learner config: every float ≥ 0 and finite, plus the named rules.

    Args:
        config: the dataclass instance.
        positive: fields that must be > 0.
        fractions: fields in (0, 1] (discounts).
        probabilities: fields in [0, 1].
        choices: field → allowed values.

    Raises:
        ParamError: naming the first bad field.
    """
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if isinstance(value, float) and not isinstance(value, bool) and (not math.isfinite(value) or value < 0):
            raise ParamError(f.name, value, "must be finite and >= 0")
    for key in positive:
        if getattr(config, key) <= 0:
            raise ParamError(key, getattr(config, key), "must be > 0")
    copies = getattr(config, "num_envs", 1)
    if copies > MAX_ENV_COPIES:  # refused here, before the batch is allocated (a MemoryError after set-up)
        raise ParamError("num_envs", copies, f"must be at most {MAX_ENV_COPIES} (env copies in one batch)")
    for key in fractions:
        if not 0 < getattr(config, key) <= 1:
            raise ParamError(key, getattr(config, key), "must be in (0, 1]")
    for key in probabilities:
        if not 0 <= getattr(config, key) <= 1:
            raise ParamError(key, getattr(config, key), "must be in [0, 1]")
    for key, allowed in (choices or {}).items():
        if getattr(config, key) not in allowed:
            raise ParamError(key, getattr(config, key), f"must be one of {', '.join(map(repr, allowed))}")


@dataclasses.dataclass
class TrainingRun:
    """What a learner trains against: the task, the budget, the seed, the multiplier and where rows go.

    Attributes:
        task: registered task id.
        steps: training budget in env steps.
        seed: the run's seed, the root of its seed tree (`tasks.seeding`): the env copies, the network
            initialisation and the learner's sampling each draw from a stream of their own.
        constraint: the task's constraint kind.
        max_episode_steps: the task's time limit.
        multiplier: the run's multiplier rule.
        log: receives each period's metrics row.
        shape: the per-step penalty's shape (`baselines.multipliers.PenaltyShape`), applied by the tracker.
        penalty: ``step`` or ``trajectory`` (`baselines.multipliers.Algorithm.penalty`).
        seed_scheme: the version of the seed tree (`tasks.seeding.SEED_SCHEME`).
    """

    task: str
    steps: int
    seed: int
    constraint: str
    max_episode_steps: int
    multiplier: Multiplier
    log: Callable[[dict], None] | None = None
    shape: PenaltyShape = dataclasses.field(default_factory=PenaltyShape)
    penalty: str = "step"
    seed_scheme: int = SEED_SCHEME

    def make_env(self, n_envs: int, purpose: str = "train-env"):
        """The task's batched env (`tasks.make_vec`) with ``n_envs`` copies on the run's ``purpose`` streams."""
        import tasks

        return tasks.make_vec(self.task, n_envs, seed=self.seed, purpose=purpose, scheme=self.seed_scheme)

    def loop_args(self) -> dict[str, Any]:
        """The keyword arguments the training loops share: budget, seed tree, constraint kind, logger, penalty shape."""
        return {
            "steps": self.steps,
            "seed": self.seed,
            "seed_scheme": self.seed_scheme,
            "constraint": self.constraint,
            "log": self.log,
            "shape": self.shape,
        }

    def tracker(self, n_envs: int, gamma: float) -> ConstraintTracker:
        """The run's constraint tracker for a learner with ``n_envs`` copies and discount ``gamma``."""
        return ConstraintTracker(self.constraint, self.multiplier, n_envs, gamma, self.log, self.shape)


class Policy:
    """A trained policy: ``act(obs, mode)`` for each of ``modes``; save; action probabilities on tabular tasks."""

    modes: tuple[str, ...] = ()

    def act(self, obs: np.ndarray, mode: str) -> np.ndarray:
        """Actions for a batch of observations in ``mode`` (one of ``modes``)."""
        raise NotImplementedError

    def seed(self, seed: int) -> None:
        """Seed the random stream of sampled actions (called once before evaluation); default: none."""

    def save(self, directory: Path) -> None:
        """Write the policy's parameters to ``directory / MODEL_FILE``; default: nothing to save."""

    def action_probabilities(self) -> np.ndarray | None:
        """π[s, a] for every state of a tabular task, or None."""
        return None


class Learner:
    """Base class of learner plug-ins (module docstring); an instance holds one validated ``Config``."""

    Config: ClassVar[type]
    penalties: ClassVar[frozenset[str]] = frozenset({"step"})

    def __init__(self, config):
        self.config = config

    @staticmethod
    def check_spaces(observation_space, action_space) -> str | None:
        """None if the learner supports these spaces, else what it needs (``"needs discrete actions"``)."""
        raise NotImplementedError

    def period_env_steps(self) -> int:
        """Env steps per update period (per metrics row and λ step)."""
        raise NotImplementedError

    def train(self, run: TrainingRun) -> Policy:
        """Train for ``run.steps`` env steps; return the final policy."""
        raise NotImplementedError

    def load(self, directory: Path, task: str) -> Policy:
        """The policy saved in the run folder ``directory`` of ``task`` (trained with this config)."""
        raise NotImplementedError
