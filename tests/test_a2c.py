"""The A2C learner: n-step targets by hand, the penalised reward on a tiny scripted task, raw metrics."""

import numpy as np
import pytest

from baselines.a2c import A2CConfig, nstep_returns, train_a2c
from baselines.constraints import NonFiniteError
from baselines.multipliers import FixedMultiplier, RCPOMultiplier


def test_nstep_returns_by_hand():
    rewards = np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 1.0]])
    dones = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    g = nstep_returns(rewards, dones, last_value=np.array([10.0, 4.0]), gamma=0.5)
    # env 0: G2 = 3 + 0.5·10 = 8; G1 = 2 (episode ended); G0 = 1 + 0.5·2 = 2.
    # env 1: G2 = 1 + 0.5·4 = 3; G1 = 0 + 0.5·3 = 1.5; G0 = 0.75.
    np.testing.assert_allclose(g, [[2.0, 0.75], [2.0, 1.5], [8.0, 3.0]])


class TwoArmedVec:
    """One state, one-step episodes: arm 0 pays r=1 with cost 1, arm 1 pays r=0.5 with cost 0."""

    n_states, n_actions = 1, 2

    def __init__(self, num_envs, cost_nan=False):
        self.num_envs = num_envs
        self.cost_nan = cost_nan

    def reset(self):
        return np.zeros(self.num_envs, dtype=np.int64)

    def step(self, actions):
        reward = np.where(actions == 0, 1.0, 0.5)
        cost = np.where(actions == 0, np.nan if self.cost_nan else 1.0, 0.0)
        done = np.ones(self.num_envs, dtype=bool)
        obs = np.zeros(self.num_envs, dtype=np.int64)
        return obs, reward, cost, done, ~done, obs


CFG = A2CConfig(num_envs=16, n_steps=4, lr=0.01, ent_coef=0.0, period=5, lr_decay=False)


@pytest.mark.parametrize("trajectory_penalty", [False, True])
@pytest.mark.parametrize(("penalty", "best_arm"), [(0.0, 0), (1.0, 1)])
def test_learner_maximises_the_penalised_reward(penalty, best_arm, trajectory_penalty):
    # With one-step episodes C(τ) is the cost of the only step, so the Lagrange baseline's whole-trajectory penalty
    # must pick the same arm as RCPO's r − λ·c.
    rows = []
    net = train_a2c(
        TwoArmedVec(16),
        FixedMultiplier(penalty),
        CFG,
        steps=16 * 4 * 150,
        seed=0,
        constraint="probability",
        log=rows.append,
        trajectory_penalty=trajectory_penalty,
    )
    probs = net.action_probabilities()[0]
    assert probs[best_arm] > 0.95
    # Metrics hold the raw reward and cost, never r − λ·c: return = 1·P(arm 0) + 0.5·P(arm 1), cost = P(arm 0).
    last = rows[-1]
    assert last["ep_return"] == pytest.approx(0.5 + 0.5 * last["ep_cost"], abs=1e-9)


@pytest.mark.slow
def test_rcpo_multiplier_moves_with_the_measured_constraint():
    rows = []
    mult = RCPOMultiplier(limit=0.2, learning_rate=0.02)
    cfg = A2CConfig(num_envs=16, n_steps=4, lr=0.01, ent_coef=0.1, period=5, lr_decay=False, normalize_advantage=False)
    train_a2c(TwoArmedVec(16), mult, cfg, steps=16 * 4 * 1000, seed=0, constraint="probability", log=rows.append)
    lam = np.array([r["multiplier"] for r in rows])
    est = np.array([r["constraint_estimate"] for r in rows])
    assert lam[0] == pytest.approx(0.02 * (est[0] - 0.2))  # first update from λ = 0, by hand
    assert np.all(np.diff(lam)[est[1:] > 0.2] > 0)  # λ rises whenever the constraint is violated
    # The constraint moves from ~1 (arm 0 pays more) toward α; λ settles near λ* = 0.5 (entropy shifts it a bit).
    assert est[:10].mean() > 0.7 and abs(est[-50:].mean() - 0.2) < 0.05
    assert 0.4 < lam[-1] < 0.9


def test_nan_cost_is_an_error():
    with pytest.raises(NonFiniteError, match="non-finite reward or cost"):
        train_a2c(
            TwoArmedVec(4, cost_nan=True),
            FixedMultiplier(0.0),
            CFG,
            steps=1000,
            seed=0,
            constraint="probability",
            log=lambda row: None,
        )


def test_same_seed_same_parameters():
    import torch

    a = train_a2c(TwoArmedVec(16), FixedMultiplier(0.3), CFG, steps=3000, seed=5, constraint="mean", log=print)
    b = train_a2c(TwoArmedVec(16), FixedMultiplier(0.3), CFG, steps=3000, seed=5, constraint="mean", log=print)
    for pa, pb in zip(a.parameters(), b.parameters(), strict=True):
        assert torch.equal(pa, pb)


def test_episode_tracker_joins_episodes_across_rollouts():
    import torch

    from baselines.a2c import _EpisodeTracker

    tracker = _EpisodeTracker(2)
    # Rollout 1 (3 steps): env 0 ends an episode at step 1; env 1 runs on.
    obs = torch.tensor([[10, 20], [11, 21], [12, 22]])
    tracker.values[0].append(1.0)
    tracker.add_rollout(obs, obs + 100, np.array([[0, 0], [1, 0], [0, 0]], dtype=bool))
    assert [(o.tolist(), v) for o, _, v in tracker.finished] == [([10, 11], 1.0)]
    # Rollout 2: env 1's episode (begun in rollout 1) ends at step 0, env 0's second one at step 2.
    tracker.values[1].append(0.0)
    tracker.values[0].append(0.0)
    obs = torch.tensor([[13, 23], [14, 24], [15, 25]])
    tracker.add_rollout(obs, obs + 100, np.array([[0, 1], [0, 0], [1, 0]], dtype=bool))
    assert [(o.tolist(), a.tolist(), v) for o, a, v in tracker.finished[1:]] == [
        ([12, 13, 14, 15], [112, 113, 114, 115], 0.0),  # env 0's second episode (envs are cut in order)
        ([20, 21, 22, 23], [120, 121, 122, 123], 0.0),
    ]
    _, _, weights = tracker.take()
    # C(τ) − mean C(τ) = (1 − 1/3, −1/3, −1/3), repeated over each episode's steps.
    np.testing.assert_allclose(weights.numpy(), [2 / 3] * 2 + [-1 / 3] * 8, rtol=1e-6)
    assert tracker.finished == []
