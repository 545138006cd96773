"""Flight-control design: eigenstructure assignment and PI augmentation."""

from uav_fdi.control.eigenstructure import (
    EigenstructureResult,
    allowable_subspace,
    assign_eigenstructure,
    augment_with_integrators,
    eigenvector_angle_deg,
    split_augmented_gain,
    uncontrollable_eigenvalues,
)

__all__ = [
    "EigenstructureResult",
    "allowable_subspace",
    "assign_eigenstructure",
    "augment_with_integrators",
    "eigenvector_angle_deg",
    "split_augmented_gain",
    "uncontrollable_eigenvalues",
]
