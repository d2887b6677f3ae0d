"""Multiplier rules with hand-computed values."""

import math

import pytest

from baselines.multipliers import FixedMultiplier, RCPOMultiplier, make_multiplier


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
    u = make_multiplier("unconstrained", limit=0.1, penalty=0.0, learning_rate=1.0, initial=0.0, max_value=10.0)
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
        make_multiplier("ppo-lag", limit=0.1, penalty=0.0, learning_rate=0.1, initial=0.0, max_value=1.0)
