"""Monte-Carlo estimates of the original constraint J_C from finished episodes, one per constraint kind."""

from __future__ import annotations

import numpy as np


def episode_constraint(kind: str, cost_sum, discounted_cost, length) -> np.ndarray:
    """The per-episode value whose mean over episodes estimates J_C.

    Args:
        kind: ``mean`` (average per-step cost), ``discounted`` (discounted cost sum), ``probability`` (1 if the
            episode had a failure, i.e. any positive cost, else 0) or ``sum`` (undiscounted cost sum).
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


class EpisodeStats:
    """Running totals of each env copy's current episode, and the episodes finished in the current period.

    The learners' shared bookkeeping: `step` adds one batched env step, `period` closes an update period with the
    Monte-Carlo estimate Ĵ_C of the original constraint over its finished episodes (NaN if none finished) and the
    metrics columns of DESIGN.md (raw return, raw cost, length, episodes).
    """

    def __init__(self, n_envs: int, gamma: float, constraint: str):
        """Track ``n_envs`` copies; ``gamma`` discounts the cost of ``discounted`` constraints."""
        self.gamma, self.constraint = gamma, constraint
        self.ret, self.cost, self.disc_cost = np.zeros(n_envs), np.zeros(n_envs), np.zeros(n_envs)
        self.length = np.zeros(n_envs, dtype=np.int64)
        self.finished: dict[str, list] = {"return": [], "cost": [], "disc_cost": [], "length": []}

    def step(self, reward: np.ndarray, cost: np.ndarray, done: np.ndarray) -> np.ndarray:
        """Add a step of every copy; return the constraint value of each episode that ended on it (in env order)."""
        self.disc_cost += self.gamma**self.length * cost
        self.ret += reward
        self.cost += cost
        self.length += 1
        if not done.any():
            return np.empty(0)
        values = episode_constraint(self.constraint, self.cost[done], self.disc_cost[done], self.length[done])
        self.finished["return"].extend(self.ret[done])
        self.finished["cost"].extend(self.cost[done])
        self.finished["disc_cost"].extend(self.disc_cost[done])
        self.finished["length"].extend(self.length[done])
        self.ret[done] = self.cost[done] = self.disc_cost[done] = 0.0
        self.length[done] = 0
        return values

    def period(self) -> tuple[float, dict]:
        """``(Ĵ_C, metrics columns)`` of the episodes finished since the last call; forgets them."""
        f = self.finished
        n = len(f["return"])
        estimate = (
            float(episode_constraint(self.constraint, f["cost"], f["disc_cost"], f["length"]).mean())
            if n
            else float("nan")
        )
        row = {
            "ep_return": float(np.mean(f["return"])) if n else float("nan"),
            "ep_cost": float(np.mean(f["cost"])) if n else float("nan"),
            "ep_length": float(np.mean(f["length"])) if n else float("nan"),
            "episodes": n,
        }
        for v in f.values():
            v.clear()
        return estimate, row
