"""Multiplier rules with hand-computed values."""

import math

import numpy as np
import pytest

from baselines import registry
from baselines.multipliers import FixedMultiplier, RCPOMultiplier


def test_rcpo_projected_ascent_by_hand():
    m = RCPOMultiplier(limit=0.1, learning_rate=0.5, initial=0.0, max_value=1.0)
    assert m.update(0.5) == pytest.approx(0.2)  # 0 + 0.5 (0.5 − 0.1)
    assert m.update(0.3) == pytest.approx(0.3)  # 0.2 + 0.5 (0.3 − 0.1)
    assert m.update(0.0) == pytest.approx(0.25)  # 0.3 + 0.5 (0.0 − 0.1)
    assert m.update(2.9) == pytest.approx(1.0)  # 0.25 + 1.4 = 1.65, projected onto λ_max = 1
    for _ in range(30):
        m.update(0.0)
    assert m.value == 0.0  # projected onto 0, never negative


def test_fixed_never_moves_and_unconstrained_is_zero():
    f = FixedMultiplier(2.5)
    assert f.update(100.0) == 2.5 and f.update(0.0) == 2.5
    u = registry.algorithm("unconstrained").multiplier(None, None)
    u.update(1.0)
    assert u.value == 0.0


def test_zero_learning_rate_freezes_rcpo():
    m = RCPOMultiplier(limit=0.1, learning_rate=0.0, initial=0.7)
    m.update(0.9)
    assert m.value == 0.7


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(limit=-0.1, learning_rate=0.1), "limit must be >= 0"),
        (dict(limit=0.1, learning_rate=-1.0), "multiplier_lr must be >= 0"),
        (dict(limit=0.1, learning_rate=0.1, initial=5.0, max_value=1.0), "multiplier_init 5.0 must be in"),
        (dict(limit=math.nan, learning_rate=0.1), "limit must be finite"),
    ],
)
def test_bad_values_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        RCPOMultiplier(**kwargs)


def test_nan_measurement_is_an_error():
    with pytest.raises(ValueError, match="measured constraint must be finite"):
        RCPOMultiplier(0.1, 0.1).update(math.nan)
    with pytest.raises(ValueError, match="penalty must be >= 0"):
        FixedMultiplier(-1.0)
    with pytest.raises(ValueError, match="unknown algorithm 'ppo-lag'"):
        registry.algorithm("ppo-lag")


def test_pid_by_hand():
    from baselines.pid import PIDMultiplier

    m = PIDMultiplier(limit=0.1, kp=1.0, ki=0.5, kd=2.0, max_value=10.0)
    # k = 1: Δ = 0.4, I = 0.4, rise = (0.5 − 0)+ = 0.5: λ = 0.4 + 0.2 + 1.0
    assert m.update(0.5) == pytest.approx(1.6)
    # k = 2: Δ = 0.2, I = 0.6, rise = (0.3 − 0.5)+ = 0: λ = 0.2 + 0.3 + 0
    assert m.update(0.3) == pytest.approx(0.5)
    # k = 3: Δ = −0.1, I = 0.5, rise 0: λ = −0.1 + 0.25 = 0.15
    assert m.update(0.0) == pytest.approx(0.15)
    # k = 4: Δ = −0.1, I = 0.4: λ = −0.1 + 0.2 = 0.1; k = 5..9 empty the integral (0.4 − 4 × 0.1, then 0), λ → 0
    assert m.update(0.0) == pytest.approx(0.1)
    for _ in range(4):
        m.update(0.0)
    m.update(0.0)
    assert m.value == 0.0 and m.integral == 0.0, "integral and λ projected onto 0, never negative"
    assert m.update(20.0) == 10.0, "λ capped at λ_max"


def test_pid_integral_alone_is_rcpo_and_initial_value():
    from baselines.pid import PIDMultiplier

    pid = PIDMultiplier(limit=0.1, kp=0.0, ki=0.5, kd=0.0, initial=0.3)
    rcpo = RCPOMultiplier(limit=0.1, learning_rate=0.5, initial=0.3)
    assert pid.value == 0.3
    for measured in (0.5, 0.3, 0.0, 0.0, 0.9, 0.05):
        assert pid.update(measured) == pytest.approx(rcpo.update(measured))
    with pytest.raises(ValueError, match="pid_kd must be >= 0"):
        PIDMultiplier(limit=0.1, kp=1.0, ki=1.0, kd=-1.0)
    with pytest.raises(ValueError, match="needs pid_ki > 0"):
        PIDMultiplier(limit=0.1, kp=1.0, ki=0.0, kd=0.0, initial=1.0)
    with pytest.raises(ValueError, match="measured constraint must be finite"):
        PIDMultiplier(limit=0.1, kp=1.0, ki=1.0, kd=0.0).update(math.nan)


def test_the_multiplier_step_decays_as_the_square_of_the_remaining_budget():
    rule = RCPOMultiplier(limit=0.1, learning_rate=2.0, decay_steps=100)
    assert rule.step_size() == 2.0  # before the first advance: t = 0
    rule.advance(50)
    assert rule.step_size() == pytest.approx(2.0 * 0.25)
    assert rule.update(0.5) == pytest.approx(0.5 * 0.4)  # λ = 0 + 0.5 · (0.5 − 0.1)
    rule.advance(150)  # past the budget: the step is 0, λ stays
    assert rule.step_size() == 0.0 and rule.update(0.9) == pytest.approx(0.2)
    assert RCPOMultiplier(limit=0.1, learning_rate=2.0).step_size() == 2.0  # no decay: constant
    with pytest.raises(ValueError, match="decay_steps must be >= 1"):
        RCPOMultiplier(limit=0.1, learning_rate=2.0, decay_steps=0)


def test_the_tracker_moves_a_scheduled_rule_at_the_period_s_env_steps():
    from baselines.constraints import ConstraintTracker

    rule = RCPOMultiplier(limit=0.0, learning_rate=1.0, decay_steps=40)
    tracker = ConstraintTracker("mean", rule, n_envs=1, gamma=0.99)
    for end in (10, 20, 30, 40):
        for _ in range(10):
            tracker.step(np.zeros(1), np.ones(1), np.zeros(1, dtype=bool))
        tracker.end_period(end)
    # Ĵ_C = 1 every period; the steps are (1 − 10/40)², (1 − 20/40)², (1 − 30/40)², 0.
    assert rule.value == pytest.approx(0.75**2 + 0.5**2 + 0.25**2)


def test_the_decay_is_in_the_hash_only_when_on():
    from benchmark.config import resolve

    off = resolve("GridWorld-MarsRover-v0", "rcpo", {})
    on = resolve("GridWorld-MarsRover-v0", "rcpo", {"multiplier_lr_decay": True})
    assert "multiplier_lr_decay" not in off.semantic() and on.semantic()["multiplier_lr_decay"] is True
    assert on.config_hash != off.config_hash
    fixed = resolve("GridWorld-MarsRover-v0", "fixed", {"penalty": 1.0, "multiplier_lr_decay": True})
    assert "multiplier_lr_decay" not in fixed.semantic()  # a frozen λ does not read it
