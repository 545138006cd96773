"""Allowable eigenvector subspaces and controllability: the geometry eigenstructure assignment works in.

For ``u = -K x`` the closed loop ``A - B K`` has eigenvalue ``lam`` with
eigenvector ``v`` exactly when ``(A - lam I) v = B w``; the pairs ``(v, w)``
span the null space of ``[A - lam I, -B]`` (Moore 1976), computed here in real
arithmetic (a complex ``lam`` through its real and imaginary parts).
"""

from __future__ import annotations

import numpy as np

from uav_fdi.errors import DesignError
from uav_fdi.control.eigen_tolerances import UNCONTROLLABLE_MATCH_RTOL

__all__ = ["allowable_subspace", "uncontrollable_eigenvalues", "eigenvector_angle_deg"]


def _as_system(A, B):
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise DesignError(
            f"A must be a square 2-D matrix, got shape {A.shape}; "
            "pass the n x n state matrix."
        )
    n = A.shape[0]
    if B.ndim == 1:
        B = B.reshape(-1, 1)
    if B.ndim != 2 or B.shape[0] != n or B.shape[1] == 0:
        raise DesignError(
            f"B must have n = {n} rows (one per state) and at least one column, "
            f"got shape {B.shape}; pass the n x m input matrix."
        )
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise DesignError("A and B must be finite; remove nan/inf entries.")
    return A, B


def _scale(A, B):
    return max(1.0, float(np.linalg.norm(np.hstack([A, B]), 2)))


def _real_pencil(A, B, lam):
    """Real form of ``[A - lam I, -B]`` acting on ``[v; w]`` (stacked Re/Im)."""
    n, m = B.shape
    if lam.imag == 0.0:
        return np.hstack([A - lam.real * np.eye(n), -B])
    s, w = lam.real, lam.imag
    I = np.eye(n)
    Z = np.zeros((n, m))
    # (A - lam I)(vr + j vi) = B (wr + j wi), split into real and imaginary.
    return np.block(
        [[A - s * I, w * I, -B, Z], [-w * I, A - s * I, Z, -B]]
    )


def _real_subspace(A, B, lam, tol):
    """Real basis of the allowable subspace of ``lam``.

    Returns ``(Sv, Sw)``: ``Sv`` has orthonormal columns (``n`` rows for real
    ``lam``, ``2n`` stacked Re/Im rows for complex) and ``Sw`` the matching
    inputs, with gain components in the null space of ``B`` removed.
    """
    n, m = B.shape
    k = 1 if lam.imag == 0.0 else 2
    M = _real_pencil(A, B, lam)
    _, s, Vh = np.linalg.svd(M)
    rank = int(np.sum(s > tol))
    N = Vh[rank:].T
    Nv, Nw = N[: k * n], N[k * n :]
    U, sv, Zh = np.linalg.svd(Nv, full_matrices=False)
    r = int(np.sum(sv > 1e-10 * max(1.0, sv[0] if sv.size else 1.0)))
    Sv = U[:, :r]
    Sw = Nw @ Zh[:r].T / sv[:r]
    # Drop input directions B cannot feel: they change K, not A - B K.
    sb = np.linalg.svd(B, compute_uv=False)
    if int(np.sum(sb > 1e-12 * max(1.0, sb[0]))) < m:
        Pb = np.linalg.pinv(B) @ B
        Sw = np.vstack([Pb @ Sw[i * m : (i + 1) * m] for i in range(k)])
    return Sv, Sw


def _complex_basis(Sv, Sw, n, m, lam):
    """Complex allowable-subspace basis from the real (Re/Im stacked) one."""
    if lam.imag == 0.0:
        return Sv.astype(complex), Sw.astype(complex)
    Cv = Sv[:n] + 1j * Sv[n:]
    Cw = Sw[:m] + 1j * Sw[m:]
    # The real basis spans a complex space of half its dimension; orthonormalise.
    U, s, Zh = np.linalg.svd(Cv, full_matrices=False)
    d = Sv.shape[1] // 2
    return U[:, :d], Cw @ Zh[:d].conj().T / s[:d]


def _rotate_pair(Sv, z, n):
    """Rotate the phase of ``v = Sv z`` (Re/Im stacked) so Re v is orthogonal to Im v."""
    vr, vi = Sv[:n] @ z, Sv[n:] @ z
    th = 0.5 * np.arctan2(2 * vr @ vi, vr @ vr - vi @ vi)
    c, s = np.cos(th), np.sin(th)
    # v exp(-j th) stays in the (complex-linear) subspace; Sv is orthonormal.
    return Sv.T @ np.concatenate([c * vr + s * vi, -s * vr + c * vi])


def eigenvector_angle_deg(v, v_desired, mask=None) -> float:
    """Angle between two (complex) vectors in degrees, phase invariant.

    Parameters
    ----------
    v, v_desired : array_like, shape (n,)
        Vectors to compare; only the direction matters.
    mask : array_like of bool, shape (n,), optional
        Entries compared; all by default.

    Returns
    -------
    float
        ``arccos(|v^H d| / (|v| |d|))`` in degrees, in ``[0, 90]``;
        ``nan`` if either vector is zero on the mask.

    Example
    -------
    >>> round(eigenvector_angle_deg([1, 0], [1, 1]), 6)
    45.0
    """
    v = np.asarray(v, dtype=complex)
    d = np.asarray(v_desired, dtype=complex)
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        v, d = v[mask], d[mask]
    nv, nd = np.linalg.norm(v), np.linalg.norm(d)
    if nv == 0.0 or nd == 0.0:
        return float("nan")
    c = min(1.0, abs(np.vdot(d, v)) / (nv * nd))
    # arctan2 form keeps accuracy for tiny angles, where arccos loses digits.
    s = np.linalg.norm(v / nv - d * (np.vdot(d, v) / (nd * nd * nv)))
    return float(np.degrees(np.arctan2(s, c)))


def allowable_subspace(A, B, lam, tol=None):
    """Basis of the allowable eigenvector subspace of ``lam`` for ``A - B K``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    lam : complex
        Closed-loop eigenvalue.
    tol : float, optional
        Singular-value threshold for the rank of ``[A - lam I, B]``; default
        ``1e-9 * max(1, ||[A, B]||)``.

    Returns
    -------
    Nv : ndarray, shape (n, d), complex
        Orthonormal basis of the achievable eigenvectors.
    Nw : ndarray, shape (m, d), complex
        Matching inputs: ``(A - lam I) Nv = B Nw`` and ``K Nv z = Nw z``.

    Example
    -------
    >>> A = np.array([[0.0, 1.0], [0.0, 0.0]]); B = np.array([[0.0], [1.0]])
    >>> Nv, Nw = allowable_subspace(A, B, -2.0)
    >>> bool(np.allclose((A + 2 * np.eye(2)) @ Nv, B @ Nw))
    True
    """
    A, B = _as_system(A, B)
    n, m = B.shape
    lam = complex(lam)
    if tol is None:
        tol = 1e-9 * _scale(A, B)
    Sv, Sw = _real_subspace(A, B, lam, tol)
    return _complex_basis(Sv, Sw, n, m, lam)


def uncontrollable_eigenvalues(A, B, tol=None):
    """Open-loop eigenvalues that fail the PBH rank test.

    ``lam`` is uncontrollable when ``rank [A - lam I, B] < n``; it is then an
    eigenvalue of ``A - B K`` for every ``K``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    tol : float, optional
        Threshold on the smallest singular value of ``[A - lam I, B]``;
        default ``1e-9 * max(1, ||[A, B]||)``.

    Returns
    -------
    lams : ndarray, complex
        Uncontrollable eigenvalues, each listed ``n - rank [A - lam I, B]``
        times (its number of uncontrollable directions).

    Example
    -------
    >>> uncontrollable_eigenvalues(np.diag([-1.0, -2.0]), [[1.0], [0.0]])
    array([-2.+0.j])
    """
    A, B = _as_system(A, B)
    n = A.shape[0]
    if tol is None:
        tol = 1e-9 * _scale(A, B)
    out = []
    seen = []
    for lam in np.linalg.eigvals(A):
        if any(abs(lam - s) <= UNCONTROLLABLE_MATCH_RTOL * max(1.0, abs(s)) for s in seen):
            continue
        seen.append(lam)
        sv = np.linalg.svd(np.hstack([A - lam * np.eye(n), B.astype(complex)]),
                           compute_uv=False)
        deficit = n - int(np.sum(sv > tol))
        out.extend([lam] * deficit)
    return np.array(out, dtype=complex)


# --------------------------------------------------------- input parsing
