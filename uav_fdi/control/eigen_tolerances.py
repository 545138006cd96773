"""Tolerances of the eigenstructure assignment, shared by its modules."""

__all__ = ["SAME_EIG_RTOL", "UNCONTROLLABLE_MATCH_RTOL", "SINGULAR_RCOND", "VERIFY_RTOL"]

# Relative tolerance under which two requested eigenvalues count as repeated
# (or as a conjugate pair).
SAME_EIG_RTOL = 1e-9
# Relative tolerance matching a requested eigenvalue to an uncontrollable one.
UNCONTROLLABLE_MATCH_RTOL = 1e-6
# Column-normalised V with sigma_min/sigma_max below this is singular.
SINGULAR_RCOND = 1e-12
# Post-design check of the closed-loop eigenvalues (relative to max(1, |lam|)).
VERIFY_RTOL = 1e-6
