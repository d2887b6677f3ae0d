"""The constraint bookkeeping every learner shares: one Ĵ_C definition, one rule for moving λ, one metrics row.

**Ĵ_C, the Monte-Carlo estimate of the original constraint J_C** (one definition per kind, used in training and
in evaluation alike, `constraint_estimate`):

- ``mean``: J_C = E[Σ_t c_t] / E[L], the average per-step cost (L the episode length). Its estimate is the total
  cost over the total number of observed steps. In training those are all steps of the update period, including
  those of episodes still running (by the renewal-reward theorem the long-run step average converges to the same
  ratio, and it exists in every period); in evaluation, the steps of the complete evaluation episodes. It is the
  ratio whose Lagrangian is the ``lagrangian`` penalty (`baselines.multipliers.penalised_reward`); the mean of
  per-episode averages, E[Σc / L], would weigh a 10-step episode like a 1,000-step one.
- ``discounted``: the mean over finished episodes of Σ_t γ^t c_t (γ the learner's discount).
- ``probability``: the fraction of finished episodes with a failure (any step with c > 0).
- ``sum``: the mean over finished episodes of Σ_t c_t.

**When λ moves** (`ConstraintTracker.end_period`): at the end of each update period, once, from that period's
Ĵ_C, if the estimate exists (a per-episode kind needs a finished episode in the period) and the learner's warm-up
is over (DQN waits for its ε decay; the others have none). The ``centered`` penalty shape
(`baselines.multipliers.PenaltyShape`) is re-centred at the same moment from the same Ĵ_C (and the period's mean
episode length), so every reward of one period is shaped with one offset and one coefficient. Non-finite rewards
or costs from the task and non-finite losses stop the run with `NonFiniteError`.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from baselines.multipliers import Multiplier, PenaltyShape, penalised_reward


class NonFiniteError(RuntimeError):
    """A NaN or infinity appeared in the env's reward or cost or in the learner's loss."""


def episode_constraint(kind: str, cost_sum, discounted_cost, length) -> np.ndarray:
    """The per-episode value of the constraint (``mean``: the episode's own average cost Σc / L).

    Args:
        kind: ``mean``, ``discounted``, ``probability`` or ``sum`` (module docstring).
        cost_sum: undiscounted cost per episode.
        discounted_cost: discounted cost per episode.
        length: steps per episode.
    """
    cost_sum = np.asarray(cost_sum, dtype=np.float64)
    if kind == "mean":
        return cost_sum / np.maximum(np.asarray(length, dtype=np.float64), 1.0)
    if kind == "discounted":
        return np.asarray(discounted_cost, dtype=np.float64)
    if kind == "probability":
        return (cost_sum > 0).astype(np.float64)
    if kind == "sum":
        return cost_sum
    raise ValueError(f"unknown constraint kind {kind!r}")


def constraint_estimate(kind: str, cost_sum, discounted_cost, length, step_cost: float, steps: int) -> float:
    """Ĵ_C of the module docstring: ``mean`` from the observed steps, the other kinds from finished episodes.

    Args:
        kind: the constraint kind.
        cost_sum: undiscounted cost per finished episode.
        discounted_cost: discounted cost per finished episode.
        length: steps per finished episode.
        step_cost: the total cost of all observed steps (``mean`` only).
        steps: the number of all observed steps (``mean`` only).

    Returns:
        The estimate, NaN when it does not exist (no step, or no finished episode for a per-episode kind).
    """
    if kind == "mean":
        return float(step_cost) / steps if steps else float("nan")
    if len(cost_sum) == 0:
        return float("nan")
    return float(episode_constraint(kind, cost_sum, discounted_cost, length).mean())


class EpisodeAccumulator:
    """Running return, cost, discounted cost (Σ γ^t c_t) and length of each env copy's current episode."""

    def __init__(self, n_envs: int, gamma: float):
        """Track ``n_envs`` copies; ``gamma`` discounts the cost."""
        self.gamma = gamma
        self.ret, self.cost, self.disc_cost = np.zeros(n_envs), np.zeros(n_envs), np.zeros(n_envs)
        self.length = np.zeros(n_envs, dtype=np.int64)

    def add(self, reward: np.ndarray, cost: np.ndarray, mask: np.ndarray | None = None) -> None:
        """Add one step of every copy (only of the copies where ``mask`` is true, when given)."""
        if mask is None:
            self.disc_cost += self.gamma**self.length * cost
            self.ret += reward
            self.cost += cost
            self.length += 1
            return
        self.disc_cost += np.where(mask, self.gamma**self.length * cost, 0.0)
        self.ret += np.where(mask, reward, 0.0)
        self.cost += np.where(mask, cost, 0.0)
        self.length += mask

    def pop(self, done: np.ndarray) -> dict[str, np.ndarray]:
        """The totals of the copies whose episode ended (``done``), in env order; their totals restart at 0."""
        out = {"return": self.ret[done], "cost": self.cost[done], "disc_cost": self.disc_cost[done]}
        out["length"] = self.length[done]
        self.ret[done] = self.cost[done] = self.disc_cost[done] = 0.0
        self.length[done] = 0
        return out


class ConstraintTracker:
    """A learner's constraint bookkeeping: raw episode statistics, Ĵ_C, λ's step and the metrics row.

    The learner calls `step` after every batched env step, `penalised` for the reward it trains on (or reads
    `coefficient` and `offset`, when it prices stored raw rewards itself), and `end_period` at the end of each
    update period (module docstring: the rules).

    Args:
        kind: the task's constraint kind.
        multiplier: the run's multiplier rule (`baselines.multipliers`); only `end_period` moves it.
        n_envs: env copies of the learner's batched env.
        gamma: the learner's discount (for ``discounted`` constraints).
        log: receives each period's metrics row (docs/architecture.md columns: raw reward and raw cost), or None.
        shape: the penalty's shape (`baselines.multipliers.PenaltyShape`; default: the classic ``r − λ·c``).
        metrics: names of the learner metrics `record` collects, so every row has them (NaN before the first).
    """

    def __init__(
        self,
        kind: str,
        multiplier: Multiplier,
        n_envs: int,
        gamma: float,
        log: Callable[[dict], None] | None = None,
        shape: PenaltyShape | None = None,
        metrics: tuple[str, ...] = (),
    ):
        self.kind, self.multiplier, self.log = kind, multiplier, log
        self.shape = shape or PenaltyShape()
        if self.shape.follows_policy and kind != "mean":
            raise ValueError(f"penalty_shape={self.shape.name!r} is defined for mean constraints, not {kind!r}")
        # J̄ and Ê[L] of the centred shape: the last period's estimates (α and the time limit before the first).
        self.average_cost, self.mean_length = float(self.shape.limit), float(self.shape.initial_length)
        self.episodes = EpisodeAccumulator(n_envs, gamma)
        self.finished: dict[str, list] = {"return": [], "cost": [], "disc_cost": [], "length": []}
        self.step_cost, self.steps = 0.0, 0
        self.recorded: dict[str, list[float]] = {k: [] for k in metrics}
        self.start = time.perf_counter()

    @property
    def penalty(self) -> float:
        """The current λ."""
        return self.multiplier.value

    @property
    def coefficient(self) -> float:
        """The coefficient κ of the penalised reward ``r − κ·(c − b)`` (λ, or λ / Ê[L] for ``inverse_length``)."""
        return self.shape.coefficient(self.multiplier.value, self.mean_length)

    @property
    def offset(self) -> float:
        """The offset b of the penalised reward: 0, α, or J̄ (the previous period's Ĵ_C) by shape."""
        return self.shape.offset(self.average_cost)

    def penalised(self, reward, cost):
        """The reward to train on, ``r − κ·(c − b)`` at the current λ (numpy arrays or torch tensors)."""
        return penalised_reward(reward, cost, self.coefficient, self.offset)

    def step(self, reward: np.ndarray, cost: np.ndarray, done: np.ndarray, where: str = "") -> np.ndarray:
        """Add one step of every copy; return the constraint value of each episode that ended on it (env order).

        Raises:
            NonFiniteError: if a reward or cost is NaN or infinite (``where`` names the point of training).
        """
        if not (np.isfinite(reward).all() and np.isfinite(cost).all()):
            raise NonFiniteError(f"task returned a non-finite reward or cost at {where or 'a step'}")
        self.episodes.add(reward, cost)
        self.step_cost += float(np.sum(cost))
        self.steps += len(cost)
        if not done.any():
            return np.empty(0)
        ended = self.episodes.pop(done)
        for key, values in ended.items():
            self.finished[key].extend(values)
        return episode_constraint(self.kind, ended["cost"], ended["disc_cost"], ended["length"])

    def record(self, **values: float) -> None:
        """Add learner metrics of one update (losses, ...); the period's row has their means (NaN if none)."""
        for key, value in values.items():
            self.recorded.setdefault(key, []).append(value)

    @staticmethod
    def check_loss(loss: float, where: str) -> None:
        """Raise `NonFiniteError` for a NaN or infinite loss (``where`` names the update)."""
        if not np.isfinite(loss):
            raise NonFiniteError(f"non-finite loss {float(loss)} at {where}")

    def end_period(
        self, env_steps: int, warmed_up: bool = True, probe: dict[str, np.ndarray] | None = None, **columns: float
    ) -> float:
        """Close an update period: Ĵ_C, λ's step (if it may move), the metrics row; return Ĵ_C (NaN if none).

        ``probe``: complete episodes of the policy being optimised, run apart from the behaviour policy (DQN's
        greedy probe, `baselines.dqn`), as arrays ``cost``, ``disc_cost`` and ``length`` per episode. When given,
        Ĵ_C is theirs (the same definition: ``mean`` is their total cost over their total steps), so λ and the
        centred offset follow the policy that is scored instead of its ε-greedy behaviour; the row's ``ep_*`` and
        ``step_cost`` columns stay the behaviour's. The row ends with the means of what `record` collected in the
        period and then ``columns``, the learner's own values (ε, ...).
        """
        f = self.finished
        n = len(f["return"])
        if probe is not None:
            lengths = np.asarray(probe["length"], dtype=np.float64)
            total = float(np.sum(probe["cost"]))
            estimate = constraint_estimate(
                self.kind, probe["cost"], probe["disc_cost"], lengths, total, int(lengths.sum())
            )
        else:
            estimate = constraint_estimate(
                self.kind, f["cost"], f["disc_cost"], f["length"], self.step_cost, self.steps
            )
        if warmed_up and np.isfinite(estimate):
            advance = getattr(self.multiplier, "advance", None)  # a rule whose step follows a schedule
            if advance is not None:
                advance(env_steps)
            self.multiplier.update(estimate)
        if np.isfinite(estimate):  # J̄ follows the policy from the start, warm-up or not
            self.average_cost = estimate
        if n:
            self.mean_length = float(np.mean(f["length"]))
        row = {
            "env_steps": env_steps,
            "wall_s": round(time.perf_counter() - self.start, 3),
            "ep_return": float(np.mean(f["return"])) if n else float("nan"),
            "ep_cost": float(np.mean(f["cost"])) if n else float("nan"),
            "ep_length": float(np.mean(f["length"])) if n else float("nan"),
            "episodes": n,
            "multiplier": self.multiplier.value,
            "constraint_estimate": estimate,
            "step_cost": self.step_cost / self.steps if self.steps else float("nan"),
            **{k: float(np.mean(v)) if v else float("nan") for k, v in self.recorded.items()},
            **columns,
        }
        for v in [*f.values(), *self.recorded.values()]:
            v.clear()
        self.step_cost, self.steps = 0.0, 0
        if self.log is not None:
            self.log(row)
        return estimate
