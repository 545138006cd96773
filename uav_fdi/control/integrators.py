"""PI augmentation: integrators on tracked outputs, and the split of the augmented gain."""

from __future__ import annotations

import numpy as np

from uav_fdi.control.subspaces import _as_system
from uav_fdi.errors import DesignError

__all__ = ["augment_with_integrators", "split_augmented_gain"]


def augment_with_integrators(A, B, C_track, *, check=True):
    """Augment ``(A, B)`` with integrals of the tracking errors.

    The augmented state is ``[x; xi]`` with ``d xi/dt = r - C_track x``, so

    ``A_aug = [[A, 0], [-C_track, 0]]``, ``B_aug = [[B], [0]]``

    and the reference enters through ``[[0], [I]]``.  Designing
    ``u = -K_aug [x; xi]`` on the augmented pair gives a PI law
    ``u = -K_x x - K_i xi`` (split with :func:`split_augmented_gain`).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    C_track : array_like, shape (p, n) or (n,)
        Rows select the tracked outputs (e.g. airspeed in m/s, height in m).
    check : bool, optional
        Raise :class:`DesignError` if the augmented pair cannot be
        controllable: ``p > m`` or ``[[A, B], [C_track, 0]]`` rank deficient
        (a transmission zero at ``s = 0``).

    Returns
    -------
    A_aug : ndarray, shape (n + p, n + p)
    B_aug : ndarray, shape (n + p, m)

    Example
    -------
    >>> Aa, Ba = augment_with_integrators([[-1.0]], [[1.0]], [[1.0]])
    >>> Aa
    array([[-1.,  0.],
           [-1.,  0.]])
    """
    A, B = _as_system(A, B)
    n, m = B.shape
    C = np.asarray(C_track, dtype=float)
    if C.ndim == 1:
        C = C.reshape(1, -1)
    if C.ndim != 2 or C.shape[1] != n or C.shape[0] == 0:
        raise DesignError(
            f"C_track must be p x n with n = {n} columns (one per state), got "
            f"shape {np.shape(C_track)}; give one row per tracked output."
        )
    p = C.shape[0]
    if check:
        if p > m:
            raise DesignError(
                f"cannot integrate {p} tracking errors with only m = {m} inputs: "
                "the augmented system is uncontrollable. Fix: track at most m outputs."
            )
        R = np.block([[A, B], [C, np.zeros((p, m))]])
        if np.linalg.matrix_rank(R) < n + p:
            raise DesignError(
                "the integral-augmented system is uncontrollable: [[A, B], "
                "[C_track, 0]] is rank deficient (the tracked outputs have a "
                "transmission zero at s = 0, or C_track rows are dependent). "
                "Fix: choose other tracked outputs."
            )
    A_aug = np.block([[A, np.zeros((n, p))], [-C, np.zeros((p, p))]])
    B_aug = np.vstack([B, np.zeros((p, m))])
    return A_aug, B_aug


def split_augmented_gain(K_aug, n_states):
    """Split an augmented gain into state and integral parts.

    Parameters
    ----------
    K_aug : array_like, shape (m, n + p)
        Gain for ``u = -K_aug [x; xi]`` from the augmented design.
    n_states : int
        Number ``n`` of plant states.

    Returns
    -------
    K_x : ndarray, shape (m, n)
    K_i : ndarray, shape (m, p)
        ``u = -K_x x - K_i xi`` with ``xi = integral of (r - C_track x)``.

    Example
    -------
    >>> Kx, Ki = split_augmented_gain([[1.0, 2.0, 3.0]], 2)
    >>> Kx, Ki
    (array([[1., 2.]]), array([[3.]]))
    """
    K = np.asarray(K_aug, dtype=float)
    if K.ndim == 1:
        K = K.reshape(1, -1)
    n = int(n_states)
    if K.ndim != 2 or not (0 < n < K.shape[1]):
        raise DesignError(
            f"K_aug of shape {np.shape(K_aug)} cannot be split at n_states = "
            f"{n_states}; need 0 < n_states < number of columns."
        )
    return K[:, :n].copy(), K[:, n:].copy()
