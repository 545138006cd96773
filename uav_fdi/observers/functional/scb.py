"""Special coordinate basis (SCB) of a strictly proper system (A, G, C).

Only the case the UIDFO needs is supported: ``rank(C G) = rank(G) = q``, so
every infinite zero has order one and there is no ``x_c`` block (the system is
left invertible).  The state is split into

``x_bar = [x_a^-, x_a^0, x_a^+, x_b, x_d]``

with ``x = Gamma1 x_bar``, ``y = Gamma2 [y_d; y_b]`` and ``d = Gamma3 d_bar``::

    x_a' = A_aa x_a + L_ab C_b x_b + L_ad x_d        (A_aa block diagonal)
    x_b' = A_bb x_b + L_bd x_d ,          y_b = C_b x_b
    x_d' = E_da x_a + E_db x_b + A_d x_d + d_bar ,   y_d = x_d

The invariant zeros of (A, G, C) are the eigenvalues of ``A_aa``: stable ones
in ``x_a^-``, imaginary-axis ones in ``x_a^0`` and unstable ones in ``x_a^+``.

The construction (reference notes section 3.2) uses an SVD of ``C G``,
an orthogonal complement of ``G``, an SVD-based observability staircase,
ordered real Schur forms and Sylvester decouplings; zeros are cross-checked
against SLICOT ``ab08nd`` (through slycot).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from uav_fdi.errors import DesignError, UserInputError
from uav_fdi.lazy import lazy_module

sla = lazy_module("scipy.linalg")
so = lazy_module("scipy.optimize")

__all__ = [
    "SCB",
    "special_coordinate_basis",
    "invariant_zeros_ab08nd",
    "as_matrix",
    "match_eigenvalues",
    "observability_staircase",
]


def as_matrix(name, M, rows=None, cols=None):
    """Validate a finite real 2-D matrix (optionally of given rows / columns) at the boundary.

    Parameters
    ----------
    name : str
        The matrix's name, for the error message.
    M : array_like
        The matrix.
    rows, cols : int, optional
        The number of rows and columns it must have.
    """
    try:
        M = np.array(M, dtype=float)
    except (TypeError, ValueError) as exc:
        raise UserInputError(f"{name} must be a real numeric matrix ({exc})") from None
    if M.ndim == 1 and cols == 1:
        M = M.reshape(-1, 1)
    if M.ndim != 2:
        raise UserInputError(f"{name} must be a 2-D matrix, got an array of shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise UserInputError(f"{name} contains NaN or infinite entries; give finite values")
    if rows is not None and M.shape[0] != rows:
        raise UserInputError(f"{name} must have {rows} rows, got shape {M.shape}")
    if cols is not None and M.shape[1] != cols:
        raise UserInputError(f"{name} must have {cols} columns, got shape {M.shape}")
    return M


def match_eigenvalues(a, b):
    """Pair two sets of complex numbers so the summed distance is minimal.

    Parameters
    ----------
    a, b : array_like
        Two 1-D sets of the same length.

    Returns
    -------
    (ndarray, ndarray)
        ``a`` and ``b`` reordered so that ``a[i]`` is paired with ``b[i]``.

    Example
    -------
    >>> match_eigenvalues([1, 2j], [2j, 1.1])[1]
    array([1.1+0.j, 0. +2.j])
    """
    a = np.asarray(a, dtype=complex).ravel()
    b = np.asarray(b, dtype=complex).ravel()
    if a.size != b.size:
        raise ValueError(f"cannot match {a.size} values with {b.size} values")
    if a.size == 0:
        return a, b
    cost = np.abs(a[:, None] - b[None, :])
    i, j = so.linear_sum_assignment(cost)
    return a[i], b[j]


def observability_staircase(A, C, tol):
    """Orthogonal observability staircase of (A, C).

    Parameters
    ----------
    A : (n, n) ndarray
    C : (m, n) ndarray
    tol : float
        Absolute tolerance of the SVD rank decisions.

    Returns
    -------
    Z : (n, n) ndarray
        Orthogonal; ``Z.T A Z = [[A_uo, A_12], [0, A_o]]`` and
        ``C Z = [0, C_o]`` with (A_o, C_o) observable.
    n_o : int
        Dimension of the observable part.

    Example
    -------
    >>> Z, n_o = observability_staircase(np.diag([1.0, 2.0]), np.array([[1.0, 0.0]]), 1e-12)
    >>> n_o
    1
    """
    n = A.shape[0]
    # controllability staircase of the dual (A^T, C^T)
    Ad = A.T.copy()
    Z = np.eye(n)
    Bcur = C.T.copy()
    k = 0
    while k < n and Bcur.size:
        U, s, _ = sla.svd(Bcur, full_matrices=True)
        r = int(np.sum(s > tol))
        if r == 0:
            break
        Tk = np.eye(n)
        Tk[k:, k:] = U
        Ad = Tk.T @ Ad @ Tk
        Z = Z @ Tk
        Bcur = Ad[k + r:, k:k + r]
        k += r
    n_o = k
    # unobservable coordinates first
    Z = np.hstack([Z[:, n_o:], Z[:, :n_o]])
    return Z, n_o


def invariant_zeros_ab08nd(A, G, C, D=None, *, tol=1e-10):
    """Invariant zeros and Kronecker data of (A, G, C, D) from SLICOT ab08nd.

    Parameters
    ----------
    A, G, C : ndarray
        System matrices (n x n, n x q, p x n).
    D : ndarray, optional
        Feedthrough (p x q); zero by default.
    tol : float, optional
        ab08nd's rank tolerance (a lower bound on reciprocal condition
        numbers).  ``tol=0`` selects SLICOT's default, which misses zeros of
        some non-square systems (seen on random hidden-SCB test systems).

    Returns
    -------
    dict
        ``zeros`` (complex ndarray), ``rank`` (normal rank), ``infz``
        (infinite-zero counts by order), ``kronr``, ``kronl`` (right and left
        Kronecker indices).

    Example
    -------
    >>> A = np.array([[-1.0, 1.0], [0.0, -2.0]])
    >>> r = invariant_zeros_ab08nd(A, np.array([[0.0], [1.0]]), np.array([[1.0, 1.0]]))
    >>> np.round(r["zeros"].real, 6)
    array([-2.])
    """
    from slycot import ab08nd

    A = np.asarray(A, dtype=float)
    G = np.asarray(G, dtype=float)
    C = np.asarray(C, dtype=float)
    n, q = G.shape
    p = C.shape[0]
    D = np.zeros((p, q)) if D is None else np.asarray(D, dtype=float)
    nu, rank, dinfz, nkror, nkrol, infz, kronr, kronl, Af, Bf = ab08nd(
        n, q, p, A, G, C, D, equil="N", tol=tol)
    zeros = (sla.eigvals(Af[:nu, :nu], Bf[:nu, :nu]) if nu > 0
             else np.zeros(0, dtype=complex))
    return {"zeros": np.asarray(zeros, dtype=complex), "rank": int(rank),
            "infz": np.asarray(infz[:dinfz]).tolist(),
            "kronr": np.asarray(kronr[:nkror]).tolist(),
            "kronl": np.asarray(kronl[:nkrol]).tolist()}


@dataclass
class SCB:
    """Special coordinate basis of (A, G, C) in the case rank(CG) = rank(G).

    Attributes
    ----------
    A, G, C : ndarray
        The original system.
    Gamma1, Gamma1_inv : ndarray
        State transformation ``x = Gamma1 x_bar`` and its inverse.
    Gamma2 : ndarray
        Orthogonal output transformation ``y = Gamma2 [y_d; y_b]``.
    Gamma3, Gamma3_inv : ndarray
        Input transformation ``d = Gamma3 d_bar`` and its inverse.
    A_bar, G_bar, C_bar : ndarray
        The system in SCB coordinates (as computed, not idealised).
    dims : dict
        Block sizes ``a_minus, a_zero, a_plus, b, d`` (``c`` is always 0).
    blocks : dict
        The named SCB blocks (``A_aa_minus``, ``L_ab``, ``C_b``, ``E_da`` ...).
    invariant_zeros : ndarray
        Eigenvalues of ``A_aa`` (complex), ordered ``[-, 0, +]``.
    zeros_ab08nd : ndarray
        The same zeros from SLICOT ab08nd, paired with ``invariant_zeros``.
    zero_margin : float
        Zeros with ``Re z < -zero_margin`` are stable.
    structure_residual : float
        Largest relative size of the entries the SCB form requires to be
        zero (``E_da`` of the x_a^0/x_a^+ blocks excluded: that is
        condition (ii), checked by the UIDFO design).
    conditioning : dict
        ``cond_Gamma1``, ``cond_Gamma3`` and the Sylvester separations.

    Example
    -------
    >>> A = np.array([[-1.0, 1.0], [0.0, -2.0]])
    >>> scb = special_coordinate_basis(A, np.array([[0.0], [1.0]]), np.array([[0.0, 1.0]]))
    >>> scb.dims["a_minus"], scb.dims["d"]
    (1, 1)
    """

    A: np.ndarray
    G: np.ndarray
    C: np.ndarray
    Gamma1: np.ndarray
    Gamma1_inv: np.ndarray
    Gamma2: np.ndarray
    Gamma3: np.ndarray
    Gamma3_inv: np.ndarray
    A_bar: np.ndarray
    G_bar: np.ndarray
    C_bar: np.ndarray
    dims: dict
    blocks: dict
    invariant_zeros: np.ndarray
    zeros_ab08nd: np.ndarray
    zero_margin: float
    structure_residual: float
    conditioning: dict = field(default_factory=dict)

    @property
    def slices(self):
        """Index slices of the blocks ``a_minus, a_zero, a_plus, a, b, d``."""
        d = self.dims
        i0 = 0
        out = {}
        for key in ("a_minus", "a_zero", "a_plus", "b", "d"):
            out[key] = slice(i0, i0 + d[key])
            i0 += d[key]
        out["a"] = slice(0, d["a_minus"] + d["a_zero"] + d["a_plus"])
        return out

    @property
    def zero_mismatch(self):
        """Largest distance between the SCB zeros and ab08nd's (paired)."""
        if self.invariant_zeros.size != self.zeros_ab08nd.size:
            return np.inf
        if self.invariant_zeros.size == 0:
            return 0.0
        return float(np.max(np.abs(self.invariant_zeros - self.zeros_ab08nd)))

    def structured(self):
        """The SCB matrices (A_bar, G_bar, C_bar) rebuilt from the named blocks.

        Entries the SCB requires to be zero are exactly zero here.
        """
        b = self.blocks
        s = self.slices
        n = self.A.shape[0]
        q = self.dims["d"]
        p = self.C.shape[0]
        Ab = np.zeros((n, n))
        Ab[s["a_minus"], s["a_minus"]] = b["A_aa_minus"]
        Ab[s["a_zero"], s["a_zero"]] = b["A_aa_zero"]
        Ab[s["a_plus"], s["a_plus"]] = b["A_aa_plus"]
        Ab[s["a"], s["b"]] = b["L_ab"] @ b["C_b"]
        Ab[s["a"], s["d"]] = b["L_ad"]
        Ab[s["b"], s["b"]] = b["A_bb"]
        Ab[s["b"], s["d"]] = b["L_bd"]
        Ab[s["d"], s["a"]] = b["E_da"]
        Ab[s["d"], s["b"]] = b["E_db"]
        Ab[s["d"], s["d"]] = b["A_d"]
        Gb = np.zeros((n, q))
        Gb[s["d"], :] = np.eye(q)
        Cb = np.zeros((p, n))
        Cb[:q, s["d"]] = np.eye(q)
        Cb[q:, s["b"]] = b["C_b"]
        return Ab, Gb, Cb

    def rebuild(self):
        """Rebuild (A, G, C) in the original coordinates from the blocks."""
        Ab, Gb, Cb = self.structured()
        A = self.Gamma1 @ Ab @ self.Gamma1_inv
        G = self.Gamma1 @ Gb @ self.Gamma3_inv
        C = self.Gamma2 @ Cb @ self.Gamma1_inv
        return A, G, C


def _pick_output_injection(A_uo, A_o, C_o, A12):
    """K making the Sylvester solution R of the x_b -> x_a decoupling small.

    Any K with lambda(A_o - K C_o) disjoint from lambda(A_uo) gives a valid
    SCB; the size of R sets the conditioning of Gamma1.  Candidates are K = 0
    and pole placements at the eigenvalues of A_o reflected into the left half
    plane and shifted left; the candidate with the smallest ||R|| wins.

    Returns
    -------
    (K, R)
    """
    n_a, n_o = A_uo.shape[0], A_o.shape[0]
    K0 = np.zeros((n_o, C_o.shape[0]))
    if n_a == 0 or n_o == 0:
        return K0, np.zeros((n_a, n_o))
    zo = sla.eigvals(A_o)
    size = max(1.0, np.max(np.abs(sla.eigvals(A_uo))), np.max(np.abs(zo)))
    candidates = [K0]
    real = np.abs(zo.imag) <= 1e-12 * size
    for shift in size * np.array([0.25, 0.5, 1.0, 2.0]):
        targets = -np.abs(zo.real) - shift + 1j * np.where(real, 0.0, zo.imag)
        # spread the real targets so no pole repeats more than place_poles allows
        targets[real] -= 0.05 * shift * np.arange(np.count_nonzero(real))
        pp = targets.real if np.all(real) else targets
        try:
            from scipy.signal import place_poles  # here: importing scipy.signal takes ~2 s

            candidates.append(np.real(place_poles(A_o.T, C_o.T, pp).gain_matrix.T))
        except (ValueError, np.linalg.LinAlgError):
            continue
    best = None
    for K in candidates:
        try:
            R = sla.solve_sylvester(A_uo, -(A_o - K @ C_o), -A12)
        except (ValueError, np.linalg.LinAlgError):
            continue
        if not np.all(np.isfinite(R)):
            continue
        if best is None or sla.norm(R) < sla.norm(best[1]):
            best = (K, R)
    if best is None:
        raise DesignError("SCB: no output injection separates the zero dynamics from the "
                          "observable part (Sylvester equation singular); rescale the model")
    return best


def _split_schur(M, select, margin):
    """Block-diagonalise M into [selected, rest] with an ordered Schur form.

    Returns (U, Uinv, M1, M2, sep) with ``Uinv M U = blkdiag(M1, M2)``.
    """
    m = M.shape[0]
    if m == 0:
        return np.eye(0), np.eye(0), np.zeros((0, 0)), np.zeros((0, 0)), np.inf
    Ts, Us, sdim = sla.schur(M, output="real", sort=lambda x, y: select(x, margin))
    M1 = Ts[:sdim, :sdim]
    M12 = Ts[:sdim, sdim:]
    M2 = Ts[sdim:, sdim:]
    sep = np.inf
    Y = np.zeros((sdim, m - sdim))
    if 0 < sdim < m:
        # x1 <- x1 + Y x2 removes the coupling:  M1 Y - Y M2 = M12
        Y = sla.solve_sylvester(M1, -M2, M12)
        sep = float(np.min(np.abs(sla.eigvals(M1)[:, None] - sla.eigvals(M2)[None, :])))
    E = np.eye(m)
    E[:sdim, sdim:] = -Y
    Einv = np.eye(m)
    Einv[:sdim, sdim:] = Y
    return Us @ E, Einv @ Us.T, M1, M2, sep


def special_coordinate_basis(A, G, C, *, rtol=1e-9, zero_margin=None):
    """Compute the SCB of a strictly proper (A, G, C) with rank(CG) = rank(G).

    Parameters
    ----------
    A : (n, n) array_like
        State matrix.
    G : (n, q) array_like
        Input matrix (the unknown-input matrix for the UIDFO), full column rank.
    C : (p, n) array_like
        Output matrix, full row rank.
    rtol : float, optional
        Relative tolerance of the rank decisions (SVDs).
    zero_margin : float, optional
        Zeros with ``Re z < -zero_margin`` count as stable, zeros with
        ``|Re z| <= zero_margin`` as imaginary-axis zeros.  Default
        ``1e-8 * max(1, ||A||_2)``.

    Returns
    -------
    SCB

    Raises
    ------
    DesignError
        If G is not of full column rank, C not of full row rank, or
        rank(CG) < rank(G) (infinite zeros of order > 1 or an x_c block:
        outside the supported case).

    Example
    -------
    >>> A = np.array([[-1.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, -1.0]])
    >>> G = np.array([[-1.0], [0.0], [0.0]])
    >>> C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    >>> scb = special_coordinate_basis(A, G, C)
    >>> scb.dims
    {'a_minus': 0, 'a_zero': 0, 'a_plus': 0, 'b': 2, 'c': 0, 'd': 1}
    """
    # 1. shapes, ranks and condition (i); the SVD of CG
    A, G, C, sC, U, s, Vt = _check_scb_input(A, G, C, rtol)
    n, q = A.shape[0], G.shape[1]
    normA = max(sla.norm(A, 2), 1e-300)
    if zero_margin is None:
        zero_margin = 1e-8 * max(1.0, normA)
    # 2. the output and input bases; x_d split off, leaving the (n - q)-state system (A00, C20)
    Gamma2, Gamma3, Gamma3_inv, C1, Gt, M0, X, A00, C20 = _input_output_bases(A, G, C, U, s, Vt)
    n0 = n - q
    # 3. the observability staircase of (A00, C20): x_a (the zero dynamics) and x_b
    Z, n_a, n_b, A_uo, K, R, sep_ab = _observable_split(A00, C20, rtol, normA)
    # 4. the zero dynamics split into stable | imaginary axis | unstable
    Ua, Uai, Am, A0z, Ap, sep1, sep2 = _split_zero_dynamics(A_uo, zero_margin)
    na_m, na_0 = Am.shape[0], A0z.shape[0]
    na_p = n_a - na_m - na_0
    # 5. Gamma1 and the SCB matrices
    Gamma1, Gamma1_inv = _state_basis(X, Gt, M0, C1, Z, R, Ua, Uai, n_a, n_b, n0)
    A_bar = Gamma1_inv @ A @ Gamma1
    G_bar = Gamma1_inv @ G @ Gamma3
    C_bar = Gamma2.T @ C @ Gamma1
    dims = {"a_minus": na_m, "a_zero": na_0, "a_plus": na_p, "b": n_b, "c": 0, "d": q}
    blocks = _named_blocks(A_bar, C_bar, Uai, R, K, dims)
    # 6. the invariant zeros, cross-checked with ab08nd
    zeros, z_ab, ab = _invariant_zeros_checked(A, G, C, Am, A0z, Ap)
    scb = SCB(A=A, G=G, C=C, Gamma1=Gamma1, Gamma1_inv=Gamma1_inv, Gamma2=Gamma2,
              Gamma3=Gamma3, Gamma3_inv=Gamma3_inv, A_bar=A_bar, G_bar=G_bar, C_bar=C_bar,
              dims=dims, blocks=blocks, invariant_zeros=zeros, zeros_ab08nd=z_ab,
              zero_margin=float(zero_margin), structure_residual=0.0,
              conditioning={"cond_Gamma1": float(np.linalg.cond(Gamma1)),
                            "cond_Gamma3": float(s[0] / s[q - 1]),
                            "sep_a_b": sep_ab, "sep_minus_rest": sep1,
                            "sep_zero_plus": sep2, "ab08nd": ab})
    # 7. how far the computed matrices are from the structure they should have
    scb.structure_residual = _structure_residual(scb, normA, sC[0])
    return scb


def _check_scb_input(A, G, C, rtol):
    """Step 1: the matrices' shapes and ranks and condition (i) rank(CG) = rank(G); the SVD of CG."""
    A = as_matrix("A", A)
    n = A.shape[0]
    if A.shape != (n, n) or n == 0:
        raise UserInputError(f"A must be a non-empty square matrix, got shape {A.shape}")
    G = as_matrix("G", G, rows=n)
    C = as_matrix("C", C, cols=n)
    q = G.shape[1]
    p = C.shape[0]
    if q == 0:
        raise UserInputError("G has no columns: name at least one unknown input")
    if p == 0:
        raise UserInputError("C has no rows: at least one measured output is needed")
    sG = sla.svdvals(G)
    rG = int(np.sum(sG > rtol * sG[0])) if sG[0] > 0 else 0
    if rG < q:
        raise DesignError(
            f"G must have full column rank: rank(G) = {rG} < {q} columns; "
            "remove or merge unknown inputs whose columns are linearly dependent")
    sC = sla.svdvals(C)
    rC = int(np.sum(sC > rtol * sC[0])) if sC[0] > 0 else 0
    if rC < p:
        raise DesignError(
            f"C must have full row rank: rank(C) = {rC} < {p} rows; "
            "remove redundant (linearly dependent) sensor rows")
    U, s, Vt = sla.svd(C @ G)
    rCG = int(np.sum(s > rtol * sG[0] * sC[0]))
    if rCG < q:
        raise DesignError(
            f"condition (i) rank(CG) = rank(G) fails: rank(CG) = {rCG} < rank(G) = {q}; "
            "the supported SCB/UIDFO case needs every unknown input to act directly on a "
            "measured output (infinite zeros of order one, no x_c block): add sensors or "
            "estimate fewer inputs")
    return A, G, C, sC, U, s, Vt


def _input_output_bases(A, G, C, U, s, Vt):
    """Step 2: ``Gamma2``, ``Gamma3`` from the SVD of CG, and the system ``(A00, C20)`` left once x_d is split off."""
    n, q = G.shape
    Gamma2 = U
    Gamma3 = Vt.T / s[None, :q]
    Gamma3_inv = s[:q, None] * Vt
    C1 = U[:, :q].T @ C
    C2 = U[:, q:].T @ C
    Gt = G @ Gamma3
    M0 = sla.null_space(Gt.T).T          # rows: orthonormal left null space of G
    X = (np.eye(n) - Gt @ C1) @ M0.T     # [M0; C1] [X, Gt] = I
    n0 = n - q
    A0 = np.vstack([M0, C1]) @ A @ np.hstack([X, Gt])
    A00 = A0[:n0, :n0]
    C20 = C2 @ X
    return Gamma2, Gamma3, Gamma3_inv, C1, Gt, M0, X, A00, C20


def _observable_split(A00, C20, rtol, normA):
    """Step 3: the staircase ``Z`` of (A00, C20) into unobservable x_a and observable x_b, and the injection ``K``, ``R``."""
    n0 = A00.shape[0]
    scale = max(normA, sla.norm(C20, 2) if C20.size else 0.0, 1.0)
    Z, n_b = observability_staircase(A00, C20, rtol * scale)
    n_a = n0 - n_b
    Az = Z.T @ A00 @ Z
    A_uo, A12, A_o = Az[:n_a, :n_a], Az[:n_a, n_a:], Az[n_a:, n_a:]
    C_o = (C20 @ Z)[:, n_a:]
    K, R = _pick_output_injection(A_uo, A_o, C_o, A12)
    sep_ab = np.inf
    if n_a and n_b:
        Acl = A_o - K @ C_o
        sep_ab = float(np.min(np.abs(sla.eigvals(A_uo)[:, None] - sla.eigvals(Acl)[None, :])))
    return Z, n_a, n_b, A_uo, K, R, sep_ab


def _split_zero_dynamics(A_uo, zero_margin):
    """Step 4: the Schur basis ``Ua`` splitting the zero dynamics into stable, imaginary-axis and unstable parts."""
    U1, U1i, Am, Arest, sep1 = _split_schur(A_uo, lambda x, m: x < -m, zero_margin)
    U2, U2i, A0z, Ap, sep2 = _split_schur(Arest, lambda x, m: abs(x) <= m, zero_margin)
    na_m = Am.shape[0]
    Ua = U1 @ sla.block_diag(np.eye(na_m), U2)
    Uai = sla.block_diag(np.eye(na_m), U2i) @ U1i
    return Ua, Uai, Am, A0z, Ap, sep1, sep2


def _state_basis(X, Gt, M0, C1, Z, R, Ua, Uai, n_a, n_b, n0):
    """Step 5: the state transformation ``Gamma1`` and its inverse."""
    # x = Gam0 blkdiag(Z, I) blkdiag([[I, R], [0, I]], I) blkdiag(Ua, I, I) x_bar
    Rm = np.eye(n0)
    Rm[:n_a, n_a:] = R
    Rmi = np.eye(n0)
    Rmi[:n_a, n_a:] = -R
    S = Z @ Rm @ sla.block_diag(Ua, np.eye(n_b))
    Si = sla.block_diag(Uai, np.eye(n_b)) @ Rmi @ Z.T
    Gamma1 = np.hstack([X @ S, Gt])
    Gamma1_inv = np.vstack([Si @ M0, C1])
    return Gamma1, Gamma1_inv


def _named_blocks(A_bar, C_bar, Uai, R, K, dims):
    """Step 5: the named blocks of the SCB matrices (``A_aa_minus``, ``A_bb``, ``E_da``, ...)."""
    na_m, na_0, n_b, q = dims["a_minus"], dims["a_zero"], dims["b"], dims["d"]
    n_a = na_m + na_0 + dims["a_plus"]
    n0 = n_a + n_b
    n = n0 + q
    ia = slice(0, n_a)
    ib = slice(n_a, n0)
    idd = slice(n0, n)
    sl_m = slice(0, na_m)
    sl_0 = slice(na_m, na_m + na_0)
    sl_p = slice(na_m + na_0, n_a)
    C_b = C_bar[q:, ib]
    L_ab = Uai @ (-R @ K)
    return {
        "A_aa_minus": A_bar[sl_m, sl_m], "A_aa_zero": A_bar[sl_0, sl_0],
        "A_aa_plus": A_bar[sl_p, sl_p], "A_aa": A_bar[ia, ia],
        "L_ab": L_ab, "L_ad": A_bar[ia, idd],
        "A_bb": A_bar[ib, ib], "C_b": C_b, "L_bd": A_bar[ib, idd],
        "E_da": A_bar[idd, ia], "E_db": A_bar[idd, ib], "A_d": A_bar[idd, idd],
        "E_da_minus": A_bar[idd, sl_m], "E_da_zero": A_bar[idd, sl_0],
        "E_da_plus": A_bar[idd, sl_p], "K_scb": K,
    }


def _invariant_zeros_checked(A, G, C, Am, A0z, Ap):
    """Step 6: the invariant zeros of the x_a blocks, and ab08nd's, matched to them (a warning if they differ in number)."""
    zeros = np.concatenate([sla.eigvals(M) if M.size else np.zeros(0, complex)
                            for M in (Am, A0z, Ap)]).astype(complex)
    ab = invariant_zeros_ab08nd(A, G, C)
    z_ab = ab["zeros"]
    if z_ab.size == zeros.size:
        _, z_ab = match_eigenvalues(zeros, z_ab)
    else:
        warnings.warn(
            f"SCB found {zeros.size} invariant zeros but ab08nd {z_ab.size}; the system "
            "is numerically close to a structural change: scale the model or adjust rtol",
            RuntimeWarning, stacklevel=3)
    return zeros, z_ab, ab


def _structure_residual(scb, normA, sC_max):
    """Step 7: the largest deviation of the SCB matrices from their structured form (relative)."""
    dims = scb.dims
    n_a = dims["a_minus"] + dims["a_zero"] + dims["a_plus"]
    n0 = n_a + dims["b"]
    Ab, Gb, Cb = scb.structured()
    mask = np.ones_like(scb.A_bar, dtype=bool)
    mask[n0:, dims["a_minus"]:n_a] = False           # E_da^{0,+}: condition (ii), not structure
    res_A = np.max(np.abs((scb.A_bar - Ab)[mask]), initial=0.0) / normA
    res_G = np.max(np.abs(scb.G_bar - Gb), initial=0.0)
    res_C = np.max(np.abs(scb.C_bar - Cb), initial=0.0) / max(sC_max, 1e-300)
    return float(max(res_A, res_G, res_C))
