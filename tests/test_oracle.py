"""The exact CMDP oracle: hand-solvable CMDPs, value iteration, and exact policy evaluation."""

import numpy as np
import pytest

from benchmark import oracle
from tasks.gridworld.mars_rover import MarsRoverGrid
from tasks.tabular import TabularCMDP


def bandit(gamma=1.0, horizon=None):
    """One decision, then a terminal state: action 0 pays 1 with cost 1, action 1 pays 0.2 with cost 0."""
    P = np.zeros((2, 2, 2))
    P[0, :, 1] = 1.0
    P[1, :, 1] = 1.0
    R = np.array([[1.0, 0.2], [0.0, 0.0]])
    C = np.array([[1.0, 0.0], [0.0, 0.0]])
    return TabularCMDP(P, R, C, np.array([1.0, 0.0]), np.array([False, True]), gamma, horizon)


@pytest.mark.parametrize("horizon", [None, 5])
def test_bandit_by_hand(horizon):
    # Mixing p on action 0: J_R = 0.2 + 0.8 p, J_C = p. Optimum at p = α; λ* = dJ_R*/dα = 0.8.
    sol = oracle.solve_cmdp(bandit(horizon=horizon), limit=0.25)
    assert sol.reward == pytest.approx(0.2 + 0.8 * 0.25)
    assert sol.cost == pytest.approx(0.25)
    assert sol.multiplier == pytest.approx(0.8)
    pol = sol.policy if horizon is None else sol.policy[0]
    np.testing.assert_allclose(pol[0], [0.25, 0.75], atol=1e-9)


def test_bandit_inactive_and_infeasible():
    assert oracle.solve_cmdp(bandit(), limit=2.0).multiplier == pytest.approx(0.0)
    assert oracle.solve_cmdp(bandit(), limit=None).reward == pytest.approx(1.0)
    chain = bandit()
    C = chain.C.copy()
    C[0, 1] = 0.5  # now every action costs at least 0.5
    with pytest.raises(oracle.InfeasibleError, match=r"least achievable J_C is 0\.5"):
        oracle.solve_cmdp(TabularCMDP(chain.P, chain.R, C, chain.mu, chain.terminal, 1.0), limit=0.1)


def test_discounted_chain_by_hand():
    # Two-state loop: stay (reward 1, cost 1) or leave to the terminal state (reward 0). γ = 0.5.
    # Staying forever: J_R = J_C = 1 / (1 − 0.5) = 2. With J_C ≤ 1: stay w.p. q, J_C = q / (1 − 0.5 q) = 1 → q = 2/3.
    P = np.zeros((2, 2, 2))
    P[0, 0, 0] = 1.0
    P[0, 1, 1] = 1.0
    P[1, :, 1] = 1.0
    R = np.array([[1.0, 0.0], [0.0, 0.0]])
    m = TabularCMDP(P, R, R.copy(), np.array([1.0, 0.0]), np.array([False, True]), 0.5)
    assert oracle.solve_cmdp(m, None).reward == pytest.approx(2.0)
    sol = oracle.solve_cmdp(m, 1.0)
    assert sol.reward == pytest.approx(1.0)
    np.testing.assert_allclose(sol.policy[0], [2 / 3, 1 / 3], atol=1e-8)
    assert oracle.evaluate_policy(m, sol.policy).cost == pytest.approx(1.0)


def test_lp_matches_value_iteration():
    grid = MarsRoverGrid(("S....G", ".#.#..", "......", "......"))
    model = grid.tabular_model(gamma=0.95)
    vi_value, vi_policy = oracle.value_iteration(model)
    lp = oracle.solve_cmdp(model, None)
    assert lp.reward == pytest.approx(vi_value, abs=1e-8)
    assert oracle.evaluate_policy(model, vi_policy).reward == pytest.approx(vi_value, abs=1e-8)


def test_constrained_optimum_is_exact_and_beats_every_deterministic_feasible_policy():
    grid = MarsRoverGrid(("S...G", "..#..", "....."))
    model = grid.tabular_model(gamma=1.0, horizon=40)
    sol = oracle.solve_cmdp(model, 0.05)
    value = oracle.evaluate_policy(model, sol.policy)  # time-dependent policy, evaluated exactly
    # HiGHS' feasibility tolerance is ~1e-7; policies extracted from tiny occupancies inherit it.
    assert value.reward == pytest.approx(sol.reward, abs=1e-6)
    assert value.cost == pytest.approx(sol.cost, abs=1e-6) and sol.cost <= 0.05 + 1e-7
    rng = np.random.default_rng(0)
    for _ in range(200):
        det = np.eye(4)[rng.integers(0, 4, model.n_states)]
        v = oracle.evaluate_policy(model, det)
        if v.cost <= 0.05:
            assert v.reward <= sol.reward + 1e-9


def test_time_augmented_agrees_with_stationary_when_the_limit_does_not_bind():
    grid = MarsRoverGrid(("S...G", "..#..", "....."))
    long = grid.tabular_model(gamma=1.0, horizon=300)
    aug, stat = oracle.solve_cmdp(long, 0.05), oracle.solve_cmdp(long, 0.05, time_augmented=False)
    assert aug.reward == pytest.approx(stat.reward, abs=1e-6)
    assert aug.multiplier == pytest.approx(stat.multiplier, rel=1e-4)


def test_finite_horizon_evaluation_by_hand():
    # Stay forever in the loop of the chain above: T steps of reward 1 each (γ = 1), truncated with probability 1.
    P = np.zeros((2, 2, 2))
    P[0, :, 0] = 1.0
    P[1, :, 1] = 1.0
    R = np.array([[1.0, 1.0], [0.0, 0.0]])
    m = TabularCMDP(P, R, np.zeros((2, 2)), np.array([1.0, 0.0]), np.array([False, True]), 1.0, horizon=7)
    v = oracle.evaluate_policy(m, m.uniform_policy())
    assert (v.reward, v.cost, v.truncation_prob) == (pytest.approx(7.0), 0.0, pytest.approx(1.0))


def test_bad_policy_refused():
    with pytest.raises(ValueError, match="rows summing to 1"):
        oracle.evaluate_policy(bandit(), np.ones((2, 2)))
