"""Multiplier rules: how the penalty λ of ``r̂ = r − λ·c`` is chosen (RCPO, Tessler et al. 2019, Section 4).

Every rule has one interface: ``value`` (the current λ ≥ 0) and ``update(measured_constraint)``, called once per
update period with the Monte-Carlo estimate Ĵ_C of the *original* constraint. Learners only ever see ``value``;
``fixed`` and ``unconstrained`` are the same code path as ``rcpo`` with the multiplier frozen, so a comparison
between them changes exactly one thing.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Protocol


class Multiplier(Protocol):
    """The interface of a multiplier rule."""

    @property
    def value(self) -> float:
        """The current penalty λ ≥ 0."""
        ...

    def update(self, measured_constraint: float) -> float:
        """Take one step from the Monte-Carlo estimate Ĵ_C of the constraint; return the new λ.

        A rule whose step follows a schedule also has ``advance(env_steps)``, which the tracker calls with the run's
        env steps so far before each `update` (`RCPOMultiplier` with a decay).
        """
        ...


PENALTY_SHAPES = ("classic", "lagrangian", "centered")
CENTERED_SCALES = ("lambda", "inverse_length")


def penalised_reward(reward, cost, penalty: float, offset: float = 0.0):
    """The reward a learner trains on: ``r̂ = r − κ·(c − offset)``, κ the coefficient of `PenaltyShape`.

    ``offset = 0`` is the paper's guiding penalty ``r − λ·c`` (shape ``classic``). For a ``mean`` constraint the
    shape ``lagrangian`` uses ``offset = α``, which makes the sum of r̂ over an episode exactly the Lagrangian of
    the constraint. With J_C the per-step average cost E[Σ_t c_t] / E[L] (L the episode length),

        J_C ≤ α  ⇔  E[Σ_t c_t] − α·E[L] ≤ 0  ⇔  E[Σ_t (c_t − α)] ≤ 0,

    so  L(π, λ) = E[Σ_t r_t] − λ·E[Σ_t (c_t − α)] = E[Σ_t (r_t − λ·(c_t − α))].

    What it fixes: under ``r − λ·c`` every step costs λ·c ≥ 0, so ending an episode early lowers the penalty even
    at a feasible average cost, and a robot that can fall learns to fall once λ·c outweighs its reward. Under
    ``r − λ·(c − α)`` a step at c ≤ α carries a bonus λ·(α − c) ≥ 0: ending early never pays by itself while the
    policy is feasible. What it does not fix: while the average cost is above α, each step still carries
    −λ·(c − α) < 0, so shorter episodes lower any penalty summed over steps; only lowering c helps then, which the
    multiplier forces. The equivalence is for the undiscounted sum; a critic with γ < 1 learns its discounted
    version. The shape ``centered`` (`PenaltyShape`) removes that push as well.
    """
    return reward - penalty * (cost - offset)


@dataclasses.dataclass(frozen=True)
class PenaltyShape:
    """How λ enters the per-step reward ``r̂ = r − κ·(c − b)``: the coefficient κ and the offset b of each shape.

    - ``classic``: κ = λ, b = 0 (the paper's ``r − λ·c``).
    - ``lagrangian``: κ = λ, b = α (`penalised_reward`: the episode sum is the Lagrangian of a ``mean`` constraint).
    - ``centered``: b = J̄, the current policy's own average cost, and κ = λ (``scale = "lambda"``) or λ / Ê[L]
      (``scale = "inverse_length"``). For a ``mean`` constraint J_C(π) = E[Σ_t c_t] / E[L] the quotient rule gives

          ∇J_C = (∇E[Σ_t c_t] − J_C · ∇E[L]) / E[L] = ∇E[Σ_t (c_t − J̄)] / E[L],   J̄ = J_C(π) held fixed,

      so the ascent direction of the Lagrangian J_R − λ·(J_C − α) is the policy gradient of
      Σ_t [r_t − (λ / E[L])·(c_t − J̄)]: the per-step penalty is centred at the policy's own average cost, not
      at α. ``r − λ·(c − α)`` is the gradient of E[Σ_t (c_t − α)] = E[Σ_t c_t] − α·E[L] instead, which differs
      from the ratio's by λ·(J_C − α)·∇E[L]: a push towards shorter episodes whenever J_C > α. Under the centred
      shape an episode's length moves the penalty sum only through how its steps' costs differ from the average,
      so ending early never pays by itself, feasible or not.

      What λ* means: with ``inverse_length`` the direction is ∇J_R − λ·∇J_C, so λ* is the multiplier of the
      constraint J_C ≤ α itself (return per unit of average cost; it scales with the episode length, ~E[L] times
      the other shapes' λ, so η_λ and λ_max must be scaled with it). With ``lambda`` the direction is
      ∇J_R − λ·E[L]·∇J_C: λ·E[L] plays the multiplier's part and λ* = μ* / E[L] under the optimal policy (μ* the
      multiplier of J_C ≤ α), the price of one unit of cost per step, in the units of ``classic`` and
      ``lagrangian`` (so their η_λ, λ_max and fixed λ carry over). The default is ``lambda`` for that reason.

      What it does not fix: it is a first-order statement at the current policy (J̄ and E[L] are held fixed in
      the derivative: it gives the Lagrangian's ascent direction at the current policy, not an objective whose
      maximiser is the Lagrangian's); J̄ and Ê[L] are estimates one update period late (the previous period's
      Ĵ_C, from the same `baselines.constraints.ConstraintTracker` that moves λ, and its finished episodes' mean
      length; α and the time limit before the first); and a critic with γ < 1 learns the discounted version of
      the sum.

    Attributes:
        name: one of `PENALTY_SHAPES`.
        limit: α (the ``lagrangian`` offset; the ``centered`` offset before the first estimate).
        scale: κ of ``centered``, one of `CENTERED_SCALES` (the other shapes ignore it).
        initial_length: Ê[L] before the first finished episode (the task's time limit), for ``inverse_length``.
    """

    name: str = "classic"
    limit: float = 0.0
    scale: str = "lambda"
    initial_length: float = 1.0

    def __post_init__(self):
        if self.name not in PENALTY_SHAPES:
            raise ValueError(f"penalty_shape={self.name!r} must be one of {', '.join(PENALTY_SHAPES)}")
        if self.scale not in CENTERED_SCALES:
            raise ValueError(f"centered_scale={self.scale!r} must be one of {', '.join(CENTERED_SCALES)}")
        if not self.initial_length >= 1:
            raise ValueError(f"initial_length={self.initial_length!r} must be >= 1")

    @property
    def follows_policy(self) -> bool:
        """Whether κ and b follow the policy's own estimates (``centered``), i.e. change between periods."""
        return self.name == "centered"

    def offset(self, average_cost: float) -> float:
        """b, given J̄ (the previous period's Ĵ_C; used by ``centered`` only)."""
        if self.name == "classic":
            return 0.0
        return float(self.limit) if self.name == "lagrangian" else float(average_cost)

    def coefficient(self, penalty: float, mean_length: float) -> float:
        """κ, given λ and Ê[L] (the previous period's mean episode length; used by ``inverse_length`` only)."""
        if self.name == "centered" and self.scale == "inverse_length":
            return penalty / mean_length
        return penalty


def check_finite(name: str, value: float) -> float:
    """``float(value)``; ValueError naming ``name`` if it is NaN or infinite."""
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    return value


class LearnedMultiplier:
    """What the learned rules share: the bounds' validation and the current λ."""

    def _init_bounds(self, limit: float, initial: float, max_value: float) -> None:
        if not 0.0 <= initial <= max_value:
            raise ValueError(f"multiplier_init {initial} must be in [0, multiplier_max={max_value}]")
        self.limit, self.max_value = float(limit), float(max_value)
        self._value = float(initial)

    @property
    def value(self) -> float:
        """The current λ."""
        return self._value


class RCPOMultiplier(LearnedMultiplier):
    """RCPO's multiplier: projected gradient ascent on the Lagrangian (Tessler et al. 2019, Eq. 7 and Algorithm 1).

        λ ← Γ_λ[λ + η_λ · (Ĵ_C − α)],   Γ_λ(x) = clip(x, 0, λ_max)

    ``learning_rate`` η_λ must be on the slow timescale (small next to the policy's step size), so that the policy
    tracks the best response to the current λ (the paper's two-timescale condition, Assumption 2).

    With ``decay_steps = T`` the step shrinks over the run as η_λ(t) = η_λ · (1 − t/T)², t the env steps so far: a
    learner whose own step decays linearly to 0 (DQN's and PPO's ``lr_decay``) then keeps η_λ / η_θ → 0, the
    paper's ordering of the timescales, instead of a constant η_λ outgrowing the vanishing policy step at the end.
    """

    def __init__(
        self,
        limit: float,
        learning_rate: float,
        initial: float = 0.0,
        max_value: float = 1000.0,
        decay_steps: int | None = None,
    ):
        """Create the rule.

        Raises:
            ValueError: for a negative limit, learning rate or bound, an initial value outside [0, max_value], or
                a ``decay_steps`` below 1.
        """
        for name, v in (("limit", limit), ("multiplier_lr", learning_rate), ("multiplier_max", max_value)):
            if check_finite(name, v) < 0:
                raise ValueError(f"{name} must be >= 0, got {v}")
        if decay_steps is not None and decay_steps < 1:
            raise ValueError(f"decay_steps must be >= 1, got {decay_steps}")
        self._init_bounds(limit, initial, max_value)
        self.learning_rate = float(learning_rate)
        self.decay_steps = decay_steps
        self.env_steps = 0

    def advance(self, env_steps: int) -> None:
        """Where the run is (its env steps so far): the position on the step's schedule."""
        self.env_steps = int(env_steps)

    def step_size(self) -> float:
        """η_λ now: η_λ · (1 − t/T)² with a decay (t the env steps of the last `advance`), else η_λ."""
        if self.decay_steps is None:
            return self.learning_rate
        return self.learning_rate * (1.0 - min(max(self.env_steps, 0), self.decay_steps) / self.decay_steps) ** 2

    def update(self, measured_constraint: float) -> float:
        """One projected ascent step from the measured constraint Ĵ_C (step size `step_size`)."""
        measured = check_finite("measured constraint", measured_constraint)
        self._value = min(max(self._value + self.step_size() * (measured - self.limit), 0.0), self.max_value)
        return self._value


class FixedMultiplier:
    """A frozen penalty λ (reward shaping with a hand-picked coefficient); ``update`` leaves it unchanged."""

    def __init__(self, penalty: float):
        """Create the rule.

        Raises:
            ValueError: for a negative or non-finite penalty.
        """
        if check_finite("penalty", penalty) < 0:
            raise ValueError(f"penalty must be >= 0, got {penalty}")
        self._value = float(penalty)

    @property
    def value(self) -> float:
        """The frozen λ."""
        return self._value

    def update(self, measured_constraint: float) -> float:
        """Validate the measurement (a NaN is still an error) and keep λ."""
        check_finite("measured constraint", measured_constraint)
        return self._value


LEARNING_SETTINGS = (
    "multiplier_lr",
    "multiplier_lr_relative",
    "limit_margin",
    "multiplier_init",
    "multiplier_max",
    "multiplier_lr_decay",
)


class Algorithm:
    """An algorithm plug-in: a multiplier rule and what it reads (registered in `baselines.registry.ALGORITHMS`).

    A subclass sets the class attributes below and implements `multiplier`; its docstring's first line is its
    description in ``rcpo-bench list``.

    Attributes:
        learned: λ moves (the rule reads the limit); its runs are scored at their own limit only.
        penalty: ``step`` (the learner trains on ``r − λ·c`` per step) or ``trajectory`` (a penalty λ·C(τ) on each
            whole episode; only learners that list it in ``penalties`` run it).
        trains: false for a policy that is not trained (``do-nothing``, `baselines.policies`): its `untrained_policy`
            gives it.
        reads: the run settings of `benchmark.config.RunConfig` the rule uses, among ``penalty`` and
            `LEARNING_SETTINGS`; the others are left out of the run's config hash.
        Params: a dataclass of the rule's own settable parameters (``--set`` keys; it validates itself and names
            the bad key and value), or None.
    """

    learned: bool = False
    penalty: str = "step"
    trains: bool = True
    reads: tuple[str, ...] = ()
    Params: type | None = None

    @classmethod
    def description(cls) -> str:
        """The first line of the docstring."""
        return (cls.__doc__ or cls.__name__).strip().splitlines()[0]

    @staticmethod
    def multiplier(run, params) -> Multiplier:
        """The rule for one run: ``run`` is its `benchmark.config.RunConfig`, ``params`` its `Params` (or None)."""
        raise NotImplementedError

    @classmethod
    def label(cls, run) -> str:
        """The method's label in paths and tables: the algorithm's name (``rcpo``), ``-centered`` for that shape.

        A learned rule's label names the shape only when it is ``centered``: its ``classic`` and ``lagrangian``
        runs were labelled ``rcpo`` before the shape existed (each task ran one of them), and their committed
        folders keep that name. A frozen λ = 0 or an untrained policy is not shaped at all.
        """
        return run.algo + ("-centered" if cls.learned and run.penalty_shape == "centered" else "")

    @staticmethod
    def check(run) -> None:
        """Refuse a run the rule cannot serve (ValueError naming the setting); the default accepts all."""


class RCPO(Algorithm):
    """Learned λ: projected gradient ascent on the constraint violation (RCPO)."""

    learned, reads = True, LEARNING_SETTINGS

    @staticmethod
    def multiplier(run, params) -> Multiplier:
        """`RCPOMultiplier` toward α·(1 − limit_margin) with the run's η_λ, initial value and cap."""
        return RCPOMultiplier(
            run.multiplier_target,
            run.multiplier_learning_rate,
            run.multiplier_init,
            run.multiplier_max,
            decay_steps=run.steps if run.multiplier_lr_decay else None,
        )


class Lagrange(RCPO):
    """Learned λ as rcpo, penalty λ·C(τ) on the whole trajectory (the paper's Lagrange baseline)."""

    penalty = "trajectory"


class Fixed(Algorithm):
    """Fixed λ = --set penalty=x (reward shaping)."""

    reads = ("penalty",)

    @staticmethod
    def multiplier(run, params) -> Multiplier:
        """`FixedMultiplier` at the run's penalty."""
        return FixedMultiplier(run.penalty)

    @classmethod
    def label(cls, run) -> str:
        """``fixed-<λ>``, with ``-lagrangian`` or ``-centered`` for those shapes: one table may hold all three."""
        return f"fixed-{run.penalty:g}" + ("" if run.penalty_shape == "classic" else f"-{run.penalty_shape}")


class Unconstrained(Algorithm):
    """λ = 0."""

    @staticmethod
    def multiplier(run, params) -> Multiplier:
        """`FixedMultiplier` at 0."""
        return FixedMultiplier(0.0)
