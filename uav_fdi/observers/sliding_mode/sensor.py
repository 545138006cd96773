"""Sensor fault reconstruction by filtering (Tan's thesis §5.3-§5.5 and §6.5).

A sensor fault ``y = C x + F f_o`` is not an unknown input of the state
equation, so the observers of chapters 4 and 6 cannot reconstruct it directly.
The thesis filters a signal so that ``f_o`` becomes the *actuator* fault of a
fictitious (augmented) system ``(A_a, M_a, C_a)`` with a measurable output;
any actuator-fault sliding mode observer of that system (chapter 4
:func:`~uav_fdi.observers.sliding_mode.design.design_smo`, or the robust chapter 6
:func:`~uav_fdi.observers.sliding_mode.robust_reconstruction.design_smo_robust`) then reconstructs
``f_o`` by its usual map ``f_hat = R P0^{-1} nu_eq``.

Three augmentations (notes §1.7-§1.10):

* :func:`augment_single` -- single observer (5.46)-(5.48), (5.53), (6.63):
  filter the outputs, ``z' = -A_f3 z + A_f3 y``::

      A_b = [A  0; A_f3 C  -A_f3],  B_b = [B; 0],  M_b = [0; A_f3 F],
      C_b = [0  I_p],  Q_b = [Q  0; 0  A_f3 R]

  (``R`` an optional output uncertainty, chapter 7 (7.7)-(7.8)).  Its
  invariant zeros are the ``s`` with ``rank [sI - A  0; C  F] < n + h``
  (Prop. 5.2, (5.54)), a subset of eig(A).
* :func:`augment_secondary` -- secondary observer (5.34)-(5.41), (5.50),
  (6.58)-(6.62): filter the primary observer's ``P0^{-1} nu_eq`` twice; in the
  primary's sliding-surface coordinates (:func:`sliding_coordinates`)::

      A_a = [A11  0  0; -A_f1 A21  -A_f1  0; 0  A_f2  -A_f2]
      M_a = [A12 F; -A_f1 (A_f1 + A22) F; A_f2 A_f1 F],  C_a = [0  0  I_p]
      Q_a = [-Q1; A_f1 Q2; 0]

* :func:`augment_filtered_once` -- §5.5 (5.56)-(5.59): one filter, neglecting
  ``f_o'``::

      A_c = [A11  0; -A_f4 A21  -A_f4],  M_c = [A12 F; -A_f4 A22 F],
      C_c = [0  I_p],  Q_c = [-Q1; A_f4 Q2]

  whose sliding motion is ``A11 - A12 A22^{-1} A21`` (5.60).

The filters run in software; :func:`filter_signals` discretises
``z' = -A_f z + A_f s`` exactly (matrix exponential, the signal linear between
samples).

Example
-------
>>> import numpy as np
>>> A = np.array([[-1.0, 1.0], [0.0, -2.0]])
>>> aug = augment_single(A, np.eye(2), [[0.0], [1.0]], 10.0)
>>> aug.A.shape, aug.M.T.tolist(), (aug.C @ aug.M).T.tolist()
((4, 4), [[0.0, 0.0, 0.0, 10.0]], [[0.0, 10.0]])
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uav_fdi.errors import DesignError
from uav_fdi.observers.functional.discrete import hold_matrices
from uav_fdi.observers.functional.scb import as_matrix

__all__ = ["AugmentedSystem", "SlidingCoordinates", "augment_single", "augment_secondary",
           "augment_filtered_once", "sliding_coordinates", "filter_matrix", "filter_signals",
           "sensor_invariant_zeros", "design_sensor_smo_robust"]


@dataclass
class AugmentedSystem:
    """A fictitious system in which the sensor faults ``f_o`` are actuator faults.

    ``x_a' = A x_a + B u + M f_o + Q xi``, measured ``z = C x_a``.

    Attributes
    ----------
    A, B, M, C, Q : ndarray
        The augmented matrices (``B`` and ``Q`` may have no columns).
    method : str
        ``"single"``, ``"secondary"`` or ``"filtered-once"``.
    filters : dict
        The filter matrices used (``A_f1``, ``A_f2``, ``A_f3`` or ``A_f4``).
    F : (p, h) ndarray
        Sensor fault distribution of the plant.
    n_plant : int
        Order of the plant (``A_b`` has ``n_plant + p`` states).
    """

    A: np.ndarray
    B: np.ndarray
    M: np.ndarray
    C: np.ndarray
    Q: np.ndarray
    method: str
    F: np.ndarray
    n_plant: int
    filters: dict = field(default_factory=dict)


@dataclass
class SlidingCoordinates:
    """The primary observer in its sliding-surface coordinates ``e_s = T e``.

    ``T = T_L T0`` with ``T_L = [I  L; 0  T]`` (3.72)-(3.74), so that
    ``C T^{-1} = [0  I_p]`` and ``G_n -> [0; P0^{-1}]``.

    Attributes
    ----------
    T, T_inv : (n, n) ndarray
    A11, A12, A21, A22 : ndarray
        Blocks of ``T A T^{-1}`` (the thesis' calligraphic blocks;
        ``A11 = A11 + L^o A211`` is the sliding motion).
    Q1, Q2 : ndarray
        Blocks of ``T Q`` (6.21); empty when no Q was given.
    """

    T: np.ndarray
    T_inv: np.ndarray
    A11: np.ndarray
    A12: np.ndarray
    A21: np.ndarray
    A22: np.ndarray
    Q1: np.ndarray
    Q2: np.ndarray


def filter_matrix(name, A_f, p):
    """A filter matrix from a scalar (``A_f I``) or a p x p matrix; ``-A_f`` must be stable.

    Parameters
    ----------
    name : str
        The matrix's name, for the error message.
    A_f : float or (p, p) array_like
        A scalar (``A_f I``) or the matrix.
    p : int
        Its size.

    Example
    -------
    >>> filter_matrix("A_f3", 5.0, 2).tolist()
    [[5.0, 0.0], [0.0, 5.0]]
    """
    if np.isscalar(A_f) or np.ndim(A_f) == 0:
        A_f = float(A_f) * np.eye(p)
    A_f = np.atleast_2d(np.asarray(A_f, dtype=float))
    if A_f.shape != (p, p) or not np.all(np.isfinite(A_f)):
        raise DesignError(f"{name} must be a positive scalar or a finite {p}x{p} matrix, got shape "
                          f"{A_f.shape}")
    if np.linalg.eigvals(-A_f).real.max() >= 0:
        raise DesignError(f"{name}: the filter -{name} must be stable (eigenvalues of {name} with "
                          "positive real part); the thesis uses scalar multiples a I with a > 0")
    return A_f


def _fault_matrix(F, p):
    F = np.atleast_2d(np.asarray(F, dtype=float))
    if F.shape[0] != p and F.size == p:
        F = F.reshape(p, 1)
    if F.shape[0] != p:
        raise DesignError(f"F must have p = {p} rows like C, got shape {F.shape}")
    h = F.shape[1]
    if h == 0 or np.linalg.matrix_rank(F) < h:
        raise DesignError(f"F ({p}x{h}) must have full column rank: the faulty sensors' "
                          "directions must be independent")
    return F


def _uncertainty(Q, n, name="Q"):
    if Q is None:
        return np.zeros((n, 0))
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    if Q.shape[0] != n and Q.size == n:
        Q = Q.reshape(n, 1)
    if Q.shape[0] != n:
        raise DesignError(f"{name} must have {n} rows, got shape {Q.shape}")
    return Q


def sensor_invariant_zeros(A, C, F, tol=1e-8):
    """The ``s`` with ``rank [sI - A  0; C  F] < n + h`` ((5.51)/(5.52), (5.54)).

    These are the eigenvalues of A that the augmented systems keep as
    invariant zeros: a mode of A is a zero iff its eigenvector ``v`` has
    ``C v`` in range(F).  They must be stable.

    Parameters
    ----------
    A : (n, n) array_like
        State matrix.
    C : (p, n) array_like
        Output matrix.
    F : (p, h) array_like
        Sensor-fault distribution.
    tol : float
        Tolerance of the range test.

    Example
    -------
    >>> sensor_invariant_zeros(np.diag([-1.0, 2.0]), np.eye(2), [[1.0], [0.0]]).tolist()
    [(-1+0j)]
    """
    A = np.asarray(A, dtype=float)
    C = np.atleast_2d(np.asarray(C, dtype=float))
    F = np.atleast_2d(np.asarray(F, dtype=float)).reshape(C.shape[0], -1)
    n, h = A.shape[0], F.shape[1]
    out = []
    for s in np.linalg.eigvals(A):
        Mat = np.block([[s * np.eye(n) - A, np.zeros((n, h))], [C, F]])
        sv = np.linalg.svd(Mat, compute_uv=False)
        if sv[-1] <= tol * max(1.0, sv[0]):
            out.append(s)
    z = np.array(out, dtype=complex)
    return z[np.lexsort((z.imag, z.real))]


def augment_single(A, C, F, A_f3, B=None, Q=None, R=None):
    """Single-observer augmentation (5.47)/(5.53), robust form (6.63), (7.8).

    Parameters
    ----------
    A, C : arrays (n, n) and (p, n)
        The plant.
    F : (p, h) array_like
        Sensor fault distribution, ``y = C x + F f_o`` (``F = I``: all sensors).
    A_f3 : float or (p, p)
        Output filter ``z' = -A_f3 z + A_f3 y``.
    B : (n, m), optional
        Known inputs.
    Q : (n, k), optional
        State uncertainty ``Q xi``; becomes ``[Q; 0]``.
    R : (p, k2), optional
        Output uncertainty ``y = ... + R xi2`` (chapter 7); becomes ``[0; A_f3 R]``.

    Returns
    -------
    AugmentedSystem

    Example
    -------
    >>> aug = augment_single(-np.eye(2), [[1.0, 0.0]], [[1.0]], 2.0, Q=[[0.0], [1.0]])
    >>> aug.C.tolist(), aug.Q.T.tolist()
    ([[0.0, 0.0, 1.0]], [[0.0, 1.0, 0.0]])
    """
    A = as_matrix("A", A)
    n = A.shape[0]
    C = as_matrix("C", C, cols=n)
    p = C.shape[0]
    F = _fault_matrix(F, p)
    Af = filter_matrix("A_f3", A_f3, p)
    B = np.zeros((n, 0)) if B is None else as_matrix("B", B, rows=n)
    Q = _uncertainty(Q, n)
    Ab = np.block([[A, np.zeros((n, p))], [Af @ C, -Af]])
    Bb = np.vstack([B, np.zeros((p, B.shape[1]))])
    Mb = np.vstack([np.zeros((n, F.shape[1])), Af @ F])
    Cb = np.hstack([np.zeros((p, n)), np.eye(p)])
    Qb = np.vstack([Q, np.zeros((p, Q.shape[1]))])
    if R is not None:
        R = _uncertainty(R, p, "R")
        Qb = np.hstack([Qb, np.vstack([np.zeros((n, R.shape[1])), Af @ R])])
    return AugmentedSystem(A=Ab, B=Bb, M=Mb, C=Cb, Q=Qb, method="single", F=F, n_plant=n,
                           filters={"A_f3": Af})


def sliding_coordinates(design, Q=None):
    """The primary observer's sliding-surface coordinates (3.72)-(3.74), (5.63), (6.21).

    Parameters
    ----------
    design : SMODesign
        A chapter 4 or chapter 6 design (uses its canonical form and ``L``).
    Q : (n, k) array_like, optional
        Uncertainty distribution, transformed to ``[Q1; Q2]``.

    Returns
    -------
    SlidingCoordinates

    Example
    -------
    >>> from uav_fdi.observers.sliding_mode.design import design_smo
    >>> A = np.array([[-1.0, 1.0, 0.0], [0.0, -2.0, 1.0], [0.0, 0.0, -3.0]])
    >>> C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    >>> d = design_smo(A, [[0.0], [0.0], [1.0]], C)
    >>> sc = sliding_coordinates(d)
    >>> bool(np.allclose(C @ sc.T_inv, [[0, 1, 0], [0, 0, 1]]))
    True
    """
    cf = design.canonical
    n, p = cf.n, cf.p
    k = n - p
    TL = np.block([[np.eye(k), design.L], [np.zeros((p, k)), cf.T]])
    TL_inv = np.block([[np.eye(k), -design.L @ cf.T.T], [np.zeros((p, k)), cf.T.T]])
    T = TL @ cf.T0
    T_inv = cf.T0_inv @ TL_inv
    As = T @ design.A @ T_inv
    Qs = T @ _uncertainty(Q, n)
    return SlidingCoordinates(T=T, T_inv=T_inv, A11=As[:k, :k], A12=As[:k, k:], A21=As[k:, :k],
                              A22=As[k:, k:], Q1=Qs[:k], Q2=Qs[k:])


def augment_secondary(primary, F, A_f1, A_f2, Q=None):
    """Secondary-observer augmentation (5.40)-(5.41), (5.50); robust form (6.58)-(6.62).

    The primary observer (an actuator-fault design of the plant) slides on
    ``e_y = 0`` despite the sensor fault; its ``P0^{-1} nu_eq`` is filtered by
    ``z1' = -A_f1 z1 + A_f1 P0^{-1} nu_eq`` (5.34) and
    ``z2' = -A_f2 z2 + A_f2 z1`` (5.38).  With ``w = z1 - A_f1 F f_o`` (5.36)
    the state ``[e_1; w; z_2]`` obeys the returned system, whose output is
    the measurable ``z_2``.

    Parameters
    ----------
    primary : SMODesign
    F : (p, h) array_like
    A_f1, A_f2 : float or (p, p)
    Q : (n, k) array_like, optional
        The plant's uncertainty distribution, giving ``Q_a = [-Q1; A_f1 Q2; 0]``.

    Returns
    -------
    AugmentedSystem
        ``n_plant + p`` states, no known inputs.

    Example
    -------
    >>> from uav_fdi.observers.sliding_mode.design import design_smo
    >>> A = np.array([[-1.0, 1.0, 0.0], [0.0, -2.0, 1.0], [0.0, 0.0, -3.0]])
    >>> C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    >>> aug = augment_secondary(design_smo(A, [[0.0], [0.0], [1.0]], C), np.eye(2), 2.0, 15.0)
    >>> (aug.C @ aug.M).round(9).tolist()
    [[30.0, 0.0], [0.0, 30.0]]
    """
    sc = sliding_coordinates(primary, Q)
    n, p = primary.canonical.n, primary.canonical.p
    k = n - p
    F = _fault_matrix(F, p)
    Af1 = filter_matrix("A_f1", A_f1, p)
    Af2 = filter_matrix("A_f2", A_f2, p)
    Z = np.zeros
    Aa = np.block([[sc.A11, Z((k, p)), Z((k, p))],
                   [-Af1 @ sc.A21, -Af1, Z((p, p))],
                   [Z((p, k)), Af2, -Af2]])
    Ma = np.vstack([sc.A12 @ F, -Af1 @ (Af1 + sc.A22) @ F, Af2 @ Af1 @ F])
    Ca = np.hstack([Z((p, k + p)), np.eye(p)])
    Qa = np.vstack([-sc.Q1, Af1 @ sc.Q2, Z((p, sc.Q1.shape[1]))])
    return AugmentedSystem(A=Aa, B=Z((k + 2 * p, 0)), M=Ma, C=Ca, Q=Qa, method="secondary", F=F,
                           n_plant=n, filters={"A_f1": Af1, "A_f2": Af2})


def augment_filtered_once(primary, F, A_f4, Q=None):
    """§5.5 augmentation (5.56)-(5.59): one filter on ``P0^{-1} nu_eq``, ``f_o' ~ 0``.

    Needs the primary's ``A22`` (sliding coordinates) invertible; the
    secondary sliding motion is ``A11 - A12 A22^{-1} A21`` (5.60), which the
    canonical form of the returned system checks as its invariant zeros.
    The reconstruction ``(C_c M_c)^+ = (-A_f4 A22 F)^+`` is (5.62).

    Parameters
    ----------
    primary : SMODesign
        The primary observer's design (an actuator-fault design of the plant).
    F : (p, h) array_like
        Sensor-fault distribution.
    A_f4 : float or (p, p)
        The filter matrix (:func:`filter_matrix`).
    Q : (n, k) array_like, optional
        The plant's uncertainty distribution.

    Example
    -------
    >>> from uav_fdi.observers.sliding_mode.design import design_smo
    >>> A = np.array([[-1.0, 1.0, 0.0], [0.0, -2.0, 1.0], [0.0, 0.0, -3.0]])
    >>> C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    >>> aug = augment_filtered_once(design_smo(A, [[0.0], [0.0], [1.0]], C), np.eye(2), 5.0)
    >>> aug.A.shape, aug.method
    ((3, 3), 'filtered-once')
    """
    sc = sliding_coordinates(primary, Q)
    n, p = primary.canonical.n, primary.canonical.p
    k = n - p
    F = _fault_matrix(F, p)
    Af4 = filter_matrix("A_f4", A_f4, p)
    if np.linalg.cond(sc.A22) > 1e12:
        raise DesignError("the primary observer's A22 block (sliding coordinates) is singular: the "
                          "§5.5 method needs it invertible (det A != 0). Fix: use augment_single")
    Ac = np.block([[sc.A11, np.zeros((k, p))], [-Af4 @ sc.A21, -Af4]])
    Mc = np.vstack([sc.A12 @ F, -Af4 @ sc.A22 @ F])
    Cc = np.hstack([np.zeros((p, k)), np.eye(p)])
    Qc = np.vstack([-sc.Q1, Af4 @ sc.Q2])
    return AugmentedSystem(A=Ac, B=np.zeros((n, 0)), M=Mc, C=Cc, Q=Qc, method="filtered-once",
                           F=F, n_plant=n, filters={"A_f4": Af4})


def filter_signals(S, A_f, h, z0=None):
    """Run the filter ``z' = -A_f z + A_f s`` over samples ``S`` (row k at t = k h).

    Discretised exactly with the matrix exponential, ``s`` linear between
    samples (first-order hold, :func:`~uav_fdi.observers.functional.discrete.hold_matrices`).

    Parameters
    ----------
    S : (K, p) array_like
        Samples (a 1-D array is one signal).
    A_f : float or (p, p)
    h : float
        Sample period (s).
    z0 : (p,) array_like, optional
        Initial filter state, default ``S[0]`` (filter at rest on the first sample).

    Returns
    -------
    (K, p) ndarray

    Example
    -------
    >>> Z = filter_signals(np.ones((3, 1)), 10.0, 0.01, z0=[0.0])
    >>> bool(abs(Z[1, 0] - (1 - np.exp(-0.1))) < 1e-12)
    True
    """
    S = np.asarray(S, dtype=float)
    S = S.reshape(-1, 1) if S.ndim == 1 else S
    p = S.shape[1]
    Af = filter_matrix("A_f", A_f, p)
    Phi, G0, G1 = hold_matrices(-Af, Af, h)
    Z = np.zeros_like(S)
    Z[0] = S[0] if z0 is None else np.asarray(z0, dtype=float)
    for j in range(1, S.shape[0]):
        Z[j] = Phi @ Z[j - 1] + G0 @ S[j - 1] + G1 @ (S[j] - S[j - 1])
    return Z


def design_sensor_smo_robust(A, C, F, Q, B=None, *, A_f3=10.0, R=None, **kwargs):
    """Robust sensor fault reconstruction by the single observer (§6.5, (6.63)-(6.64)).

    Augments with :func:`augment_single` and designs the chapter 6 observer
    of the augmented system (:func:`~uav_fdi.observers.sliding_mode.robust_reconstruction.design_smo_robust`);
    its reconstruction map gives ``f_o`` from the augmented observer's
    ``P0^{-1} nu_eq`` when it is fed the filtered outputs ``z``
    (:func:`filter_signals`).

    Parameters
    ----------
    A, C, F, Q, B, A_f3, R
        As for :func:`augment_single`.
    **kwargs
        ``D1``, ``gamma0``, ``margin``, ``solver``, ``solver_opts`` of
        :func:`design_smo_robust`.

    Returns
    -------
    (AugmentedSystem, SMODesign)

    Raises
    ------
    DesignError
        Unstable modes of A among :func:`sensor_invariant_zeros` (named), or
        any failure of the augmentation or the design.

    Example
    -------
    >>> A = np.array([[-1.0, 0.0, 0.0], [1.0, -2.0, 0.0], [0.0, 1.0, -3.0]])
    >>> aug, d = design_sensor_smo_robust(A, np.eye(3), [[0.0], [0.0], [1.0]],
    ...                                   [[1.0], [0.0], [0.0]], A_f3=5.0)
    >>> d.method, aug.A.shape
    ('ch6', (6, 6))
    """
    from uav_fdi.observers.sliding_mode.robust_reconstruction import design_smo_robust

    aug = augment_single(A, C, F, A_f3, B=B, Q=Q, R=R)
    z = sensor_invariant_zeros(A, C, aug.F)
    bad = z[z.real >= 0]
    if bad.size:
        raise DesignError(
            "modes of A that a sensor fault on F cannot be told apart from are unstable: "
            + ", ".join(f"{v.real:.6g}{v.imag:+.6g}j" for v in bad)
            + " (the invariant zeros of the augmented system, rank [sI - A 0; C F] < n + h, "
            "thesis Prop. 5.2). Fix: assume fewer sensors faulty, or stabilise the plant first")
    return aug, design_smo_robust(aug.A, aug.M, aug.C, aug.Q, B=aug.B, **kwargs)
