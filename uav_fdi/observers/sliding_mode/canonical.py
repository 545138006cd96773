"""Edwards-Spurgeon canonical form of (A, M, C) for sliding mode observers.

The construction follows Tan's thesis §3.5 / the notes §1.3 (the variant that
reproduces the printed numbers of the thesis' aircraft example):

1. ``T_c = [N_c^T; C]`` with ``N_c`` an orthonormal basis of null(C), so that
   ``C T_c^{-1} = [0  I_p]``;
2. a full QR factorisation of ``CM`` with its rows reordered, so that the
   output block of M becomes ``[0; M0]`` and ``C = [0  T]`` (T orthogonal);
3. a shear that removes the top block of M;
4. an orthogonal observability staircase of ``(A11, A211)``, unobservable part
   first (MATLAB ``obsvf`` order): its unobservable block ``A11o`` carries the
   invariant zeros of (A, M, C).

In the new coordinates ``x_c = T0 x``::

    A_c = [A11 A12; A21 A22],  M_c = [0; 0; M0],  C_c = [0  T]
    A11 = [A11o  A12o; 0  A22o],  A21 = [A211; A212],  A211 = [0  A21o]

The form exists iff rank(CM) = q; a sliding mode observer exists iff, in
addition, the invariant zeros (eig A11o) are stable (Edwards & Spurgeon,
Prop. 6.2 of their book).  Both conditions are checked here and reported with
:class:`~uav_fdi.errors.DesignError`.

Example
-------
>>> import numpy as np
>>> A = np.array([[-1.0, 1.0, 0.0], [0.0, -2.0, 1.0], [0.0, 0.0, -3.0]])
>>> M = np.array([[0.0], [0.0], [1.0]])
>>> C = np.array([[0.0, 0.0, 1.0]])
>>> cf = canonical_form(A, M, C)
>>> np.round(cf.invariant_zeros.real, 6)
array([-2., -1.])
>>> bool(np.allclose(cf.M_c[:cf.n - cf.q], 0.0))
True
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from uav_fdi.errors import DesignError
from uav_fdi.linear.isolability import invariant_zeros
from uav_fdi.observers.functional.scb import as_matrix, observability_staircase

__all__ = ["CanonicalForm", "canonical_form", "check_smo_conditions"]


@dataclass
class CanonicalForm:
    """Canonical coordinates ``x_c = T0 x`` of (A, M, C) (notes §1.3).

    Attributes
    ----------
    T0, T0_inv : (n, n) ndarray
        The transformation and its inverse.
    A_c, M_c, C_c : ndarray
        ``T0 A T0^{-1}``, ``T0 M``, ``C T0^{-1} = [0  T]``.
    B_c : ndarray or None
        ``T0 B`` when a known-input matrix was given.
    T : (p, p) ndarray
        Orthogonal output block of ``C_c``; canonical output coordinates are
        ``T^T y``.
    M0 : (q, q) ndarray
        Nonsingular bottom block of ``M_c``.
    n, p, q, r : int
        States, outputs, unknown inputs, number of invariant zeros.
    invariant_zeros : ndarray
        ``eig(A11o)`` (complex, sorted).
    zeros_ab08nd : ndarray
        The invariant zeros from SLICOT's AB08ND, the cross-check of ``invariant_zeros``.
    """

    T0: np.ndarray
    T0_inv: np.ndarray
    A_c: np.ndarray
    M_c: np.ndarray
    C_c: np.ndarray
    T: np.ndarray
    M0: np.ndarray
    n: int
    p: int
    q: int
    r: int
    invariant_zeros: np.ndarray
    B_c: np.ndarray | None = None
    zeros_ab08nd: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))

    @property
    def A11(self):
        """(n-p, n-p) top-left block of ``A_c``."""
        k = self.n - self.p
        return self.A_c[:k, :k]

    @property
    def A12(self):
        k = self.n - self.p
        return self.A_c[:k, k:]

    @property
    def A21(self):
        """(p, n-p) bottom-left block of ``A_c`` (``[A211; A212]``)."""
        k = self.n - self.p
        return self.A_c[k:, :k]

    @property
    def A22(self):
        k = self.n - self.p
        return self.A_c[k:, k:]

    @property
    def A211(self):
        """(p-q, n-p): the rows of ``A21`` not affected by the unknown inputs."""
        return self.A21[: self.p - self.q]

    @property
    def A11o(self):
        """(r, r) block whose eigenvalues are the invariant zeros."""
        return self.A_c[: self.r, : self.r]

    @classmethod
    def from_canonical(cls, A_c, M_c, C_c, *, r=None, B_c=None, atol=1e-3):
        """Wrap matrices that are already in canonical form (``T0 = I``).

        Used to start a design from printed canonical matrices (e.g. the
        thesis' (4.11)).  The structure ``M_c = [0; M0]``, ``C_c = [0  T]``
        with T orthogonal is checked to ``atol``.

        Example
        -------
        >>> cf = CanonicalForm.from_canonical(np.diag([-1.0, -2.0]), [[0.0], [1.0]],
        ...                                   [[0.0, 1.0]])
        >>> cf.r, cf.invariant_zeros.real.tolist()
        (1, [-1.0])
        """
        A_c = as_matrix("A_c", A_c)
        n = A_c.shape[0]
        M_c = as_matrix("M_c", M_c, rows=n)
        C_c = as_matrix("C_c", C_c, cols=n)
        p, q = C_c.shape[0], M_c.shape[1]
        T = C_c[:, n - p:]
        if np.abs(C_c[:, : n - p]).max(initial=0.0) > atol or \
                np.abs(T.T @ T - np.eye(p)).max() > atol:
            raise DesignError("C_c is not of the form [0  T] with T orthogonal")
        if np.abs(M_c[: n - q]).max(initial=0.0) > atol:
            raise DesignError("M_c is not of the form [0; M0]")
        k = n - p
        if r is None:
            _, n_o = observability_staircase(A_c[:k, :k], A_c[k:k + p - q, :k], 1e-9)
            r = k - n_o
        z = np.sort_complex(np.linalg.eigvals(A_c[:r, :r])) if r else np.zeros(0, complex)
        return cls(T0=np.eye(n), T0_inv=np.eye(n), A_c=A_c, M_c=M_c, C_c=C_c, T=T,
                   M0=M_c[n - q:], n=n, p=p, q=q, r=int(r), invariant_zeros=z,
                   B_c=None if B_c is None else as_matrix("B_c", B_c, rows=n))


def check_smo_conditions(A, M, C, *, rtol=1e-9, zero_margin=0.0):
    """Check the existence conditions of a sliding mode observer for (A, M, C).

    Raises :class:`DesignError` naming the failed condition and the fix:
    C of full row rank, M of full column rank, rank(CM) = q, and every
    invariant zero of (A, M, C) with real part below ``-zero_margin``.

    Parameters
    ----------
    A : (n, n) array_like
        State matrix.
    M : (n, q) array_like
        Unknown-input (fault) distribution.
    C : (p, n) array_like
        Output matrix.
    rtol : float
        Relative tolerance of the rank tests.
    zero_margin : float
        How far left of the imaginary axis every invariant zero must lie.

    Returns
    -------
    ndarray
        The invariant zeros (from SLICOT ab08nd).

    Example
    -------
    >>> check_smo_conditions(np.diag([-1.0, -2.0]), [[1.0], [0.0]], np.eye(2)).size
    0
    """
    A = as_matrix("A", A)
    n = A.shape[0]
    if A.shape != (n, n):
        raise DesignError(f"A must be square, got shape {A.shape}")
    M = as_matrix("M", M, rows=n)
    C = as_matrix("C", C, cols=n)
    p, q = C.shape[0], M.shape[1]
    rC = np.linalg.matrix_rank(C, tol=rtol * np.linalg.norm(C, 2))
    if rC < p:
        raise DesignError(f"C has rank {rC} < p = {p}: the outputs are linearly dependent. "
                          "Fix: remove redundant output rows from C.")
    rM = np.linalg.matrix_rank(M, tol=rtol * max(np.linalg.norm(M, 2), 1e-300))
    if rM < q:
        raise DesignError(f"M has rank {rM} < q = {q}: the unknown-input directions are "
                          "dependent. Fix: merge dependent fault/unknown-input columns.")
    CM = C @ M
    rCM = np.linalg.matrix_rank(CM, tol=rtol * np.linalg.norm(C, 2) * np.linalg.norm(M, 2))
    if rCM < q:
        raise DesignError(
            f"rank(CM) = {rCM} < q = {q}: the unknown inputs do not all act directly on the "
            "measured outputs (condition A1 of Tan's thesis; needs p >= q). Fix: measure an "
            "output with relative degree one to every column of M (e.g. add a sensor), or "
            "estimate fewer unknown inputs.")
    z = invariant_zeros(A, M, C)
    bad = z[z.real >= -zero_margin]
    if bad.size:
        raise DesignError(
            "unstable invariant zeros of (A, M, C): "
            + ", ".join(f"{v.real:.6g}{v.imag:+.6g}j" for v in bad)
            + f" (need Re < {-zero_margin:g}; condition A2). The sliding motion always "
            "contains the invariant zeros, so no sliding mode observer exists for this "
            "triple. Fix: choose other outputs or unknown-input groups (minimum phase), "
            "or treat part of the unknown inputs as known.")
    return z


def canonical_form(A, M, C, B=None, *, rtol=1e-9, zero_margin=0.0):
    """Compute the Edwards-Spurgeon canonical form (notes §1.3, (3.69)).

    Parameters
    ----------
    A : (n, n) array_like
    M : (n, q) array_like
        Unknown input (fault / uncertainty) distribution.
    C : (p, n) array_like
        Output matrix, full row rank.
    B : (n, m) array_like, optional
        Known-input matrix, transformed along (``B_c``).
    rtol : float
        Relative tolerance of the rank decisions.
    zero_margin : float
        Invariant zeros must satisfy ``Re z < -zero_margin``.

    Returns
    -------
    CanonicalForm

    Raises
    ------
    DesignError
        If rank(CM) < q or an invariant zero is not stable (see
        :func:`check_smo_conditions`).

    Example
    -------
    >>> cf = canonical_form(np.diag([-1.0, -2.0]), [[1.0], [1.0]], [[1.0, 0.0]])
    >>> cf.r, bool(np.allclose(cf.C_c, [[0.0, cf.T[0, 0]]]))
    (1, True)
    """
    zeros_slicot = check_smo_conditions(A, M, C, rtol=rtol, zero_margin=zero_margin)
    A, M, C = (np.atleast_2d(np.asarray(X, dtype=float)) for X in (A, M, C))
    n, p, q = A.shape[0], C.shape[0], M.shape[1]
    k = n - p
    # 1. T_c = [N_c^T; C]
    Nc = sla.null_space(C)
    Tc = np.vstack([Nc.T, C])
    Tc_inv = np.hstack([Nc, np.linalg.pinv(C)])
    # 2. orthogonal output transformation from the QR factors of CM
    Qr, _ = sla.qr(C @ M)
    Tr = np.vstack([Qr[:, q:].T, Qr[:, :q].T])
    S2 = sla.block_diag(np.eye(k), Tr)
    S2_inv = sla.block_diag(np.eye(k), Tr.T)
    Mt = S2 @ Tc @ M
    M1, M0 = Mt[:k], Mt[n - q:]
    # 3. shear removing the top block of M
    S3 = np.eye(n)
    S3[:k, n - q:] = -np.linalg.solve(M0.T, M1.T).T
    S3_inv = np.eye(n)
    S3_inv[:k, n - q:] = -S3[:k, n - q:]
    T1 = S3 @ S2 @ Tc
    T1_inv = Tc_inv @ S2_inv @ S3_inv
    A1 = T1 @ A @ T1_inv
    # 4. observability staircase of (A11, A211), unobservable part first
    stair_tol = rtol * 10 * max(1.0, np.linalg.norm(A1, 2))
    Z, n_o = observability_staircase(A1[:k, :k], A1[k:k + p - q, :k], stair_tol)
    S4 = sla.block_diag(Z.T, np.eye(p))
    S4_inv = sla.block_diag(Z, np.eye(p))
    T0 = S4 @ T1
    T0_inv = T1_inv @ S4_inv
    A_c = T0 @ A @ T0_inv
    M_c = T0 @ M
    C_c = C @ T0_inv
    # clean the structural zeros (they are exact up to rounding)
    M_c[: n - q] = 0.0
    C_c[:, :k] = 0.0
    r = k - n_o
    A_c[k:k + p - q, :r] = 0.0
    A_c[r:k, :r] = 0.0
    z = np.sort_complex(np.linalg.eigvals(A_c[:r, :r])) if r else np.zeros(0, complex)
    if z.size != zeros_slicot.size:
        raise DesignError(
            f"the staircase found {z.size} invariant zeros but SLICOT ab08nd found "
            f"{zeros_slicot.size}: (A, M, C) is numerically close to losing observability "
            "of the reduced pair. Fix: rescale the states/outputs or adjust rtol.")
    if z.size and z.real.max() >= -zero_margin:
        raise DesignError(f"unstable invariant zeros of (A, M, C): {z} (staircase). "
                          "Fix: choose other outputs or unknown-input groups.")
    B_c = None if B is None else T0 @ as_matrix("B", B, rows=n)
    return CanonicalForm(T0=T0, T0_inv=T0_inv, A_c=A_c, M_c=M_c, C_c=C_c, T=C_c[:, k:].copy(),
                         M0=M_c[n - q:].copy(), n=n, p=p, q=q, r=r, invariant_zeros=z,
                         B_c=B_c, zeros_ab08nd=zeros_slicot)
