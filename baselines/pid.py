"""PID-Lagrangian: λ from the proportional, integral and derivative terms of the constraint violation.

Stooke, Achiam, Abbeel, "Responsive Safety in Reinforcement Learning by PID Lagrangian Methods", ICML 2020,
Algorithm 2. An algorithm plug-in (registered as ``pid`` in `baselines.registry.ALGORITHMS`): the multiplier rule
`PIDMultiplier`, its gains `PIDGains` (``--set pid_kp=…``) and the plug-in `PID` that builds it for a run. Every
learner runs it unchanged: it sees λ only.
"""

from __future__ import annotations

import dataclasses

from baselines.learner import check_fields
from baselines.multipliers import Algorithm, LearnedMultiplier, Multiplier, check_finite


class PIDMultiplier(LearnedMultiplier):
    """PID Lagrangian multiplier (Stooke, Achiam, Abbeel, ICML 2020, Algorithm 2).

    "Responsive Safety in Reinforcement Learning by PID Lagrangian Methods". With the violation Δ_k = Ĵ_C,k − α of
    update k and the cost's rise ∂_k = (Ĵ_C,k − Ĵ_C,k−1)_+ (Ĵ_C,0 = 0, as in the paper):

        I_k = (I_{k−1} + Δ_k)_+,   λ_k = clip(K_P·Δ_k + K_I·I_k + K_D·∂_k, 0, λ_max)

    The integral term alone (K_P = K_D = 0) is RCPO's projected ascent with η_λ = K_I (while λ stays below λ_max:
    the integral is not clipped at the cap, as in the paper); the proportional term reacts
    to the current violation and damps the integral's overshoot, the derivative term to a rising cost. λ starts at
    ``initial`` (I_0 = initial / K_I when K_I > 0).
    """

    def __init__(
        self, limit: float, kp: float, ki: float, kd: float, initial: float = 0.0, max_value: float = 1000.0
    ) -> None:
        """Create the rule.

        Raises:
            ValueError: for a negative or non-finite limit, gain or bound, or an initial value outside
                [0, max_value] (or above 0 without an integral gain to hold it).
        """
        for name, v in (
            ("limit", limit),
            ("pid_kp", kp),
            ("pid_ki", ki),
            ("pid_kd", kd),
            ("multiplier_max", max_value),
        ):
            if check_finite(name, v) < 0:
                raise ValueError(f"{name} must be >= 0, got {v}")
        self._init_bounds(limit, initial, max_value)
        if initial > 0 and ki == 0:
            raise ValueError(f"multiplier_init {initial} needs pid_ki > 0 (the integral term holds the initial λ)")
        self.kp, self.ki, self.kd = float(kp), float(ki), float(kd)
        self.integral = float(initial) / self.ki if self.ki > 0 else 0.0
        self.previous = 0.0

    def update(self, measured_constraint: float) -> float:
        """One PID step from the measured constraint Ĵ_C."""
        measured = check_finite("measured constraint", measured_constraint)
        error = measured - self.limit
        self.integral = max(self.integral + error, 0.0)
        rise = max(measured - self.previous, 0.0)
        self.previous = measured
        raw = self.kp * error + self.ki * self.integral + self.kd * rise
        self._value = min(max(raw, 0.0), self.max_value)
        return self._value


@dataclasses.dataclass
class PIDGains:
    """The gains of `PIDMultiplier` (defaults chosen on the tuning robot: ``benchmark/suites/mujoco-tune.toml``).

    Attributes:
        pid_kp, pid_ki, pid_kd: K_P, K_I, K_D, all ≥ 0.
        pid_relative: the gains act on the relative violation (Ĵ_C − α)/α, i.e. K/α on the violation itself (as
            RCPO's ``multiplier_lr_relative``), so one set serves limits of very different scale.
    """

    pid_kp: float = 1.0
    pid_ki: float = 0.1
    pid_kd: float = 0.0
    pid_relative: bool = True

    def __post_init__(self):
        """Refuse a negative or non-finite gain, naming it (`baselines.learner.check_fields`)."""
        check_fields(self)


class PID(Algorithm):
    """Learned λ: PID control of the constraint violation (PID-Lagrangian, Stooke et al. 2020)."""

    learned = True
    reads = ("limit_margin", "multiplier_init", "multiplier_max")
    Params = PIDGains

    @staticmethod
    def check(run) -> None:
        """Relative gains need a positive limit."""
        if run.algo_params.get("pid_relative", True) and run.limit <= 0:
            raise ValueError(f"pid_relative=true needs limit > 0, got limit={run.limit!r}")

    @staticmethod
    def multiplier(run, params: PIDGains) -> Multiplier:
        """`PIDMultiplier` toward α·(1 − limit_margin), gains divided by α when ``pid_relative``."""
        scale = 1.0 / run.limit if params.pid_relative else 1.0
        return PIDMultiplier(
            run.multiplier_target,
            kp=params.pid_kp * scale,
            ki=params.pid_ki * scale,
            kd=params.pid_kd * scale,
            initial=run.multiplier_init,
            max_value=run.multiplier_max,
        )
