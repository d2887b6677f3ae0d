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
