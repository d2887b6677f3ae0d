"""Algorithms: multiplier rules (rcpo, fixed, unconstrained) and learners (a2c)."""
