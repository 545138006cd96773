"""Unknown Input Decoupled Functional Observer (UIDFO) design.

Observer (eq. 4 of Bateman, Noura & Ouladsine, after Xiong & Saif)::

    z'    = F z + L y + T B u + T G d_hat
    d_hat = gamma (W y - N z)

built with the appendix steps 1-8 in the special coordinate basis of
(A, G, C), in the real-arithmetic variant of step 3 (reference notes 1.2).
The estimation error ``e = z - T x`` obeys ``e' = (F - gamma T G N) e - T G d``
and ``d_hat = -gamma N e``, so ``D_hat(s) = H(s) D(s)`` with
``H(s) = gamma N (sI - F + gamma T G N)^-1 T G``.

Existence: (i) rank(CG) = rank(G); (ii) every invariant zero with
``Re z >= -zero_margin`` (unstable or on the imaginary axis) is an
unobservable mode of (A, C), i.e. ``E_da^{0,+} = 0`` in the SCB.  Stable zeros
become eigenvalues of F.

Free poles: the eigenvalues of ``A_b_hat = A_bb - K_b C_b`` do not enter H(s)
but set how a wrong known input (a fault in the other group) leaks into the
estimates and how noise is filtered.  The default, all at -5 rad/s, is the
value a linear noise study on an Aerosonde-class model found near-optimal for
noise (F_b = -5) while keeping the cross-group fault signatures clearly above
the noise level (uidfo-noise-study.md, Q3/Q4); it sits between the rigid-body
modes and any useful observer bandwidth.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uav_fdi import defaults
from uav_fdi.errors import DesignError, UserInputError
from uav_fdi.observers.functional.scb import SCB, as_matrix, match_eigenvalues, special_coordinate_basis
from uav_fdi.observers.functional.tuning import TuningResult, closed_form_tuning, fmincon_tuning
from uav_fdi.lazy import lazy_module

sla = lazy_module("scipy.linalg")

__all__ = ["UIDFODesign", "design_uidfo", "DEFAULT_FREE_POLE", "free_pole_gain"]

#: Default eigenvalue (rad/s) of every free x_b observer pole (see module docstring):
#: :data:`uav_fdi.defaults.FREE_POLE_RAD_S`.
DEFAULT_FREE_POLE = defaults.FREE_POLE_RAD_S


def _real_matrix_with_eigs(poles):
    """Real block-diagonal matrix with the given (conjugate-closed) eigenvalues."""
    poles = list(np.asarray(poles, dtype=complex))
    blocks = []
    while poles:
        p = poles.pop(0)
        if abs(p.imag) <= 1e-12 * max(1.0, abs(p)):
            blocks.append(np.array([[p.real]]))
            continue
        k = int(np.argmin([abs(c - np.conj(p)) for c in poles])) if poles else -1
        if k < 0 or abs(poles[k] - np.conj(p)) > 1e-9 * max(1.0, abs(p)):
            raise UserInputError(
                f"free_poles: complex pole {p} has no conjugate partner; give pairs a+bj, a-bj")
        poles.pop(k)
        blocks.append(np.array([[p.real, abs(p.imag)], [-abs(p.imag), p.real]]))
    return sla.block_diag(*blocks) if blocks else np.zeros((0, 0))


def free_pole_gain(A_bb, C_b, free_poles=None):
    """Output-injection gain K_b placing the eigenvalues of A_bb - K_b C_b.

    Parameters
    ----------
    A_bb : (n_b, n_b) ndarray
    C_b : (p - q, n_b) ndarray
        (A_bb, C_b) is observable by construction of the SCB.
    free_poles : float or sequence, optional
        One pole value for all (default :data:`DEFAULT_FREE_POLE`) or n_b
        poles (complex ones in conjugate pairs), all with negative real part.
        With a single value and ``rank(C_b) < n_b`` the poles are spread
        over ``p, 1.25 p, 1.5 p, ...`` in groups of rank(C_b), because output
        injection cannot place a pole with multiplicity above rank(C_b).

    Returns
    -------
    (K_b, poles) : (ndarray, ndarray)

    Example
    -------
    >>> K, p = free_pole_gain(np.zeros((2, 2)), np.eye(2), -3.0)
    >>> np.linalg.eigvals(-K).real.tolist()
    [-3.0, -3.0]
    """
    n_b = A_bb.shape[0]
    m = C_b.shape[0]
    if n_b == 0:
        return np.zeros((0, m)), np.zeros(0)
    if free_poles is None:
        free_poles = DEFAULT_FREE_POLE
    poles = np.atleast_1d(np.asarray(free_poles, dtype=complex)).ravel()
    if poles.size == 1:
        base = poles[0]
        poles = np.array([base * (1.0 + 0.25 * (k // m)) for k in range(n_b)])
    if poles.size != n_b:
        raise UserInputError(
            f"free_poles: give one value or n_b = {n_b} poles for the x_b block, got {poles.size}")
    if not np.all(np.isfinite(poles)) or np.any(poles.real >= 0):
        raise UserInputError(
            f"free_poles must have negative real parts (stable x_b block), got {poles.tolist()}")
    if m == n_b:
        # C_b square and invertible: A_b_hat is any matrix we like
        M = _real_matrix_with_eigs(poles)
        K_b = np.linalg.solve(C_b.T, (A_bb - M).T).T
    else:
        real = np.all(np.abs(poles.imag) < 1e-12)
        pp = poles.real if real else poles
        from scipy.signal import place_poles  # here: importing scipy.signal takes ~2 s

        try:
            K_b = place_poles(A_bb.T, C_b.T, pp).gain_matrix.T
        except ValueError as exc:
            raise DesignError(
                f"free_poles: cannot place {poles.tolist()} with {m} output(s) y_b ({exc}); "
                "no pole may repeat more than rank(C_b) times") from None
    return K_b, poles


@dataclass
class UIDFODesign:
    """A designed UIDFO and its certificates.

    Attributes
    ----------
    A, G, C : ndarray
        System; G is the unknown-input matrix.
    B_known : ndarray
        Known-input matrix (n x m, possibly m = 0).
    scb : SCB
        The special coordinate basis used.
    F, T, L, N, W, P, Q : ndarray
        Observer matrices (eq. 4-5) and Lyapunov pair ``PF + F^T P = -Q``.
    gamma : float
        Observer gain gamma (d_hat = gamma (W y - N z)).
    tuning : TuningResult
        F_d, P_d, desired and obtained eigenvalues of eq. (7), H(0), J.
    K_b : ndarray
        Free output-injection gain of the x_b block.
    free_poles : ndarray
        Eigenvalues of ``A_bb - K_b C_b``.
    alpha : float
        Step-6 scalar (P_ab solves P_ab F_ab + F_ab^T P_ab = -alpha I).
    certificate : dict
        Step-6 Schur-complement tests (``schur_Q``, ``schur_P``, both < 1).
    error_eigenvalues : ndarray
        Spectrum of the estimation-error dynamics ``F - gamma T G N``.
    H0 : ndarray
        H(0) of the built observer.
    J : float
        Cost (10) of the design.
    residuals : dict
        Relative identity residuals: ``FT-TA+LC`` (/||A||), ``NT-WC`` (/||N||),
        ``N-(TG)^T P`` (/||N||), and ``min_eig_P``, ``min_eig_Q``, ``rank_TG``.
    estimated_names, known_names : list of str
        Names of the estimated and known inputs (for reports).

    Example
    -------
    >>> A = np.array([[-1.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, -1.0]])
    >>> G = np.array([[-1.0], [0.0], [0.0]])
    >>> C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    >>> d = design_uidfo(A, G, C, bandwidth_rad_s=100.0)
    >>> round(float(d.H0[0, 0]), 6)
    0.9999
    """

    A: np.ndarray
    G: np.ndarray
    C: np.ndarray
    B_known: np.ndarray
    scb: SCB
    F: np.ndarray
    T: np.ndarray
    L: np.ndarray
    N: np.ndarray
    W: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    gamma: float
    tuning: TuningResult
    K_b: np.ndarray
    free_poles: np.ndarray
    alpha: float
    certificate: dict
    error_eigenvalues: np.ndarray
    H0: np.ndarray
    J: float
    residuals: dict
    estimated_names: list = field(default_factory=list)
    known_names: list = field(default_factory=list)

    @property
    def order(self):
        """Number of observer states (n minus the x_a^0 and x_a^+ blocks)."""
        return self.F.shape[0]

    def closed_loop(self):
        """Matrices of ``z' = A_o z + B_y y + B_u u``, ``d_hat = C_o z + D_y y``.

        Returns
        -------
        (A_o, B_y, B_u, C_o, D_y)
        """
        TG = self.T @ self.G
        g = self.gamma
        return (self.F - g * TG @ self.N, self.L + g * TG @ self.W, self.T @ self.B_known,
                -g * self.N, g * self.W)

    def H(self, s):
        """H(s) = gamma N (sI - F + gamma T G N)^-1 T G from the built observer.

        Parameters
        ----------
        s : complex or array_like of complex
            Laplace variable(s).

        Returns
        -------
        ndarray
            (q, q), or (k, q, q) for k values of s.
        """
        s_arr = np.atleast_1d(np.asarray(s, dtype=complex))
        Ao = self.F - self.gamma * self.T @ self.G @ self.N
        TG = self.T @ self.G
        I = np.eye(Ao.shape[0])
        out = np.array([self.gamma * self.N @ np.linalg.solve(sk * I - Ao, TG) for sk in s_arr])
        return out[0] if np.ndim(s) == 0 else out

    def H_closed_form(self, s):
        """H(s) from F_d, P_d and Gamma3 only (notes 1.3, V_d = I)."""
        s_arr = np.atleast_1d(np.asarray(s, dtype=complex))
        G3, G3i = self.scb.Gamma3, self.scb.Gamma3_inv
        K = self.gamma * G3i @ G3i.T @ self.tuning.P_d
        Acl = self.tuning.F_d - K
        I = np.eye(K.shape[0])
        out = np.array([G3 @ K @ np.linalg.solve(sk * I - Acl, G3i) for sk in s_arr])
        return out[0] if np.ndim(s) == 0 else out

    def statespace(self):
        """The observer as a control.StateSpace from [y; u_known] to d_hat."""
        import control

        Ao, By, Bu, Co, Dy = self.closed_loop()
        return control.ss(Ao, np.hstack([By, Bu]), Co,
                          np.hstack([Dy, np.zeros((Dy.shape[0], Bu.shape[1]))]))

    def error_statespace(self):
        """The transfer d -> d_hat as a control.StateSpace (H(s))."""
        import control

        Ao, _, _, Co, _ = self.closed_loop()
        # e' = A_o e - T G d,  d_hat = -gamma N e = C_o e
        return control.ss(Ao, -self.T @ self.G, Co, np.zeros((Co.shape[0], self.G.shape[1])))

    def to_dict(self):
        """JSON-ready summary (complex numbers as [re, im])."""
        def c(z):
            return [[float(np.real(v)), float(np.imag(v))] for v in np.ravel(z)]

        def m(M):
            return np.asarray(M, dtype=float).tolist()

        return {
            "estimated_inputs": list(self.estimated_names),
            "known_inputs": list(self.known_names),
            "scb_block_sizes": dict(self.scb.dims),
            "invariant_zeros": c(self.scb.invariant_zeros),
            "invariant_zeros_ab08nd": c(self.scb.zeros_ab08nd),
            "F": m(self.F), "T": m(self.T), "L": m(self.L), "N": m(self.N),
            "W": m(self.W), "P": m(self.P), "G": m(self.G), "B_known": m(self.B_known),
            "gamma": self.gamma,
            "tuning": self.tuning.method,
            "F_d": m(self.tuning.F_d), "P_d": m(self.tuning.P_d),
            "desired_eigenvalues": c(self.tuning.desired),
            "eigenvalues_eq7": c(self.tuning.eigenvalues),
            "eigenvalue_errors": np.asarray(self.tuning.eigenvalue_errors, float).tolist(),
            "error_eigenvalues": c(self.error_eigenvalues),
            "free_poles": c(self.free_poles),
            "H0": m(self.H0), "J": self.J,
            "alpha": self.alpha, "certificate": dict(self.certificate),
            "identity_residuals": {k: (float(v) if not isinstance(v, int) else v)
                                   for k, v in self.residuals.items()},
        }


def design_uidfo(A, G, C, B_known=None, *, bandwidth_rad_s=defaults.STANDALONE_UIDFO_BANDWIDTH_RAD_S,
                 tuning="closed-form",
                 f=None, free_poles=None, K_b=None, F_d=None, P_d=None, gamma=1.0,
                 alpha=None, rtol=1e-9, zero_margin=None, estimated_names=None,
                 known_names=None, fmincon_options=None):
    """Design a UIDFO for x' = A x + B_known u + G d, y = C x (appendix steps 1-8).

    Parameters
    ----------
    A : (n, n) array_like
    G : (n, q) array_like
        Unknown-input matrix (full column rank).
    C : (p, n) array_like
        Output matrix (full row rank).
    B_known : (n, m) array_like, optional
        Known-input matrix (enters only ``T B u``); default none.
    bandwidth_rad_s : float or sequence of float
        |lambda_i| of each estimated channel (rad/s); eigenvalues of eq. (7)
        are placed at ``-bandwidth`` (default
        :data:`uav_fdi.defaults.STANDALONE_UIDFO_BANDWIDTH_RAD_S` = 1000 rad/s, the paper's anchor).
    tuning : {"closed-form", "fmincon"}
        How F_d and P_d are chosen (see :mod:`uav_fdi.observers.functional.tuning`).
        Ignored if both ``F_d`` and ``P_d`` are given.
    f : float, optional
        ``F_d = f I`` of the closed-form tuning (default ``max(lambda)/1000``).
    free_poles : float or sequence, optional
        Eigenvalues of the x_b block ``A_bb - K_b C_b`` (default
        :data:`DEFAULT_FREE_POLE` = -5 rad/s for all).
    K_b : ndarray, optional
        Give the x_b output-injection gain directly instead of poles.
    F_d, P_d : ndarray, optional
        Give the x_d block tuning directly (step 4).
    gamma : float
        Observer gain gamma > 0.
    alpha : float, optional
        Step-6 scalar; default 10 times the smallest value passing both tests.
    rtol, zero_margin : float
        Passed to :func:`special_coordinate_basis`.
    estimated_names, known_names : list of str, optional
        Labels for reports.
    fmincon_options : dict, optional
        Extra keyword arguments of :func:`fmincon_tuning`.

    Returns
    -------
    UIDFODesign

    Raises
    ------
    DesignError
        Condition (i) or (ii) fails, the Sylvester equations of step 3 are
        singular (F_d shares an eigenvalue with a stable zero or a free
        pole), or the tuning violates F_d < 0, P_d > 0, Q_d > 0.

    Example
    -------
    >>> A = np.array([[0.0, 1.0], [-2.0, -3.0]])
    >>> d = design_uidfo(A, np.array([[0.0], [1.0]]), np.eye(2), bandwidth_rad_s=50.0)
    >>> np.round(d.error_eigenvalues.real, 6).tolist()
    [-50.0, -5.0]
    """
    A, G, C, B_known = _check_system(A, G, C, B_known)
    if not (np.isfinite(gamma) and gamma > 0):
        raise UserInputError(f"gamma must be positive and finite, got {gamma}")
    # step 1: the special coordinate basis, condition (i) checked there, condition (ii) here
    scb = special_coordinate_basis(A, G, C, rtol=rtol, zero_margin=zero_margin)
    q = scb.dims["d"]
    normA = max(sla.norm(A, 2), 1e-300)
    _check_condition_ii(scb, normA)
    # step 2: free poles of x_b and the x_d gain
    K_b, poles, Ab_hat = _free_pole_block(scb, K_b, free_poles)
    # step 4 (the paper's modification): F_d and P_d from the tuning
    tun, Q_d = _tune_x_d_block(scb, F_d, P_d, tuning, bandwidth_rad_s, f, gamma, fmincon_options)
    F_d, P_d = tun.F_d, tun.P_d
    # step 3 (real variant): the Sylvester equations, T_bar, F_bar, L_bar
    T_bar, F_ab, F_bar, L_bar, V_dd = _sylvester_step(scb, F_d, K_b, Ab_hat, C.shape[0])
    # steps 5-6: the Lyapunov matrix P_bar and its certificate
    P_bar, Q_bar, alpha, cert = _lyapunov_step(F_ab, F_bar, F_d, P_d, Q_d, V_dd, alpha)
    # steps 7-8: N and W, and every gain back in the original coordinates
    F, T, L, N, W, W_scb, P, Q = _original_coordinates(scb, C, T_bar, F_bar, L_bar, P_bar, Q_bar)

    TG = T @ G
    residuals = _identity_residuals(A, C, scb, F, T, L, N, W, W_scb, P, Q, TG, normA)
    err_eigs = sla.eigvals(F - gamma * TG @ N)
    design = UIDFODesign(
        A=A, G=G, C=C, B_known=B_known, scb=scb, F=F, T=T, L=L, N=N, W=W, P=P, Q=Q,
        gamma=float(gamma), tuning=tun, K_b=K_b, free_poles=np.asarray(poles), alpha=alpha,
        certificate=cert, error_eigenvalues=err_eigs, H0=np.zeros((q, q)), J=0.0,
        residuals=residuals,
        estimated_names=list(estimated_names) if estimated_names else [f"d{i}" for i in range(q)],
        known_names=(list(known_names) if known_names is not None
                     else [f"u{i}" for i in range(B_known.shape[1])]))
    _dc_gain_and_cost(design, tun, q)
    return design


def _check_system(A, G, C, B_known):
    """The matrices of ``x' = A x + B_known u + G d, y = C x`` as float arrays of consistent shapes."""
    A = as_matrix("A", A)
    n = A.shape[0]
    G = as_matrix("G", G, rows=n, cols=None if np.ndim(G) == 2 else 1)
    C = as_matrix("C", C, cols=n)
    B_known = (np.zeros((n, 0)) if B_known is None
               else as_matrix("B_known", B_known, rows=n, cols=None if np.ndim(B_known) == 2 else 1))
    return A, G, C, B_known


def _check_condition_ii(scb, normA):
    """Condition (ii): the invariant zeros that are not stable must not reach the outputs."""
    b, dims = scb.blocks, scb.dims
    E_np = np.hstack([b["E_da_zero"], b["E_da_plus"]])
    if E_np.size and sla.norm(E_np, 2) > 1e-7 * normA:
        bad = scb.invariant_zeros[dims["a_minus"]:]
        raise DesignError(
            "condition (ii) fails: invariant zero(s) "
            f"{np.round(bad, 6).tolist()} with Re >= -{scb.zero_margin:.3g} "
            f"(unstable or on the imaginary axis) are observable from y "
            f"(||E_da^+|| = {sla.norm(E_np, 2):.3g}); they would be eigenvalues of F. "
            "Measure other outputs, estimate other inputs, or move the zero")


def _free_pole_block(scb, K_b, free_poles):
    """Step 2: the x_b output-injection gain ``K_b``, its poles and ``A_bb - K_b C_b``."""
    b, dims = scb.blocks, scb.dims
    A_bb, C_b = b["A_bb"], b["C_b"]
    if K_b is None:
        K_b, poles = free_pole_gain(A_bb, C_b, free_poles)
    else:
        K_b = as_matrix("K_b", K_b, rows=dims["b"], cols=C_b.shape[0])
        poles = sla.eigvals(A_bb - K_b @ C_b)
        if np.any(poles.real >= 0):
            raise DesignError(f"K_b: A_bb - K_b C_b must be Hurwitz, eigenvalues {poles.tolist()}")
    return K_b, poles, A_bb - K_b @ C_b


def _tune_x_d_block(scb, F_d, P_d, tuning, bandwidth_rad_s, f, gamma, fmincon_options):
    """Step 4: the tuning of the x_d block (``F_d``, ``P_d``) and ``Q_d``, with the Lyapunov checks."""
    q = scb.dims["d"]
    if (F_d is None) != (P_d is None):
        raise UserInputError("F_d and P_d must be given together (or neither)")
    if F_d is not None:
        F_d = as_matrix("F_d", F_d, rows=q, cols=q)
        P_d = as_matrix("P_d", P_d, rows=q, cols=q)
        from uav_fdi.observers.functional.tuning import _result, desired_eigenvalues
        tun = _result("given", F_d, P_d, scb.Gamma3, desired_eigenvalues(bandwidth_rad_s, q),
                      gamma, {})
    elif tuning == "closed-form":
        tun = closed_form_tuning(scb.Gamma3, bandwidth_rad_s, f=f, gamma=gamma)
    elif tuning == "fmincon":
        tun = fmincon_tuning(scb.Gamma3, bandwidth_rad_s, gamma=gamma, **(fmincon_options or {}))
    else:
        raise UserInputError(f"tuning must be 'closed-form' or 'fmincon', got {tuning!r}")
    F_d, P_d = tun.F_d, tun.P_d
    if np.any(sla.eigvals(F_d).real >= 0):
        raise DesignError("F_d must be Hurwitz (negative definite); choose f < 0")
    if np.min(sla.eigvalsh(0.5 * (P_d + P_d.T))) <= 0:
        raise DesignError("P_d must be symmetric positive definite; check the tuning")
    Q_d = -(P_d @ F_d + F_d.T @ P_d)
    Q_d = 0.5 * (Q_d + Q_d.T)
    if np.min(sla.eigvalsh(Q_d)) <= 0:
        raise DesignError("Q_d = -(P_d F_d + F_d^T P_d) must be positive definite (Lyapunov, "
                          "step 4); choose F_d = f I or a P_d that commutes better with F_d")
    return tun, Q_d


def _sylvester_step(scb, F_d, K_b, Ab_hat, p):
    """Step 3: ``F_ab = blkdiag(A_aa^-, A_b_hat)``, the Sylvester solutions ``V_dd`` and ``T_bar, F_bar, L_bar``."""
    b, dims, s = scb.blocks, scb.dims, scb.slices
    n, q = scb.A_bar.shape[0], dims["d"]
    nam, nb = dims["a_minus"], dims["b"]
    A_m = b["A_aa_minus"]
    F_ab = sla.block_diag(A_m, Ab_hat) if (nam + nb) else np.zeros((0, 0))
    lam_ab = sla.eigvals(F_ab) if F_ab.size else np.zeros(0)
    lam_d = sla.eigvals(F_d)
    if lam_ab.size:
        gap = np.min(np.abs(lam_d[:, None] - lam_ab[None, :]))
        if gap <= 1e-6 * max(1.0, np.max(np.abs(lam_d))):
            raise DesignError(
                f"step 3: an eigenvalue of F_d ({np.round(lam_d, 6).tolist()}) coincides with a "
                f"stable zero or free pole ({np.round(lam_ab, 6).tolist()}); the Sylvester "
                "equations are singular: change f or free_poles")
    V_ad = sla.solve_sylvester(F_d, -A_m, b["E_da_minus"]) if nam else np.zeros((q, 0))
    V_bd = sla.solve_sylvester(F_d, -Ab_hat, b["E_db"]) if nb else np.zeros((q, 0))
    r = nam + nb + q
    T_bar = np.zeros((r, n))
    T_bar[:nam, s["a_minus"]] = np.eye(nam)
    T_bar[nam:nam + nb, s["b"]] = np.eye(nb)
    T_bar[nam + nb:, s["a_minus"]] = V_ad
    T_bar[nam + nb:, s["b"]] = V_bd
    T_bar[nam + nb:, s["d"]] = np.eye(q)
    F_bar = sla.block_diag(F_ab, F_d)
    # K_bar: columns act on [y_d; y_b]
    K_bar = np.zeros((n, p))
    K_bar[s["a"], :q] = b["L_ad"]
    K_bar[s["a"], q:] = b["L_ab"]
    K_bar[s["b"], :q] = b["L_bd"]
    K_bar[s["b"], q:] = K_b
    K_bar[s["d"], :q] = b["A_d"] - F_d
    L_bar = T_bar @ K_bar
    return T_bar, F_ab, F_bar, L_bar, np.hstack([V_ad, V_bd])


def _lyapunov_step(F_ab, F_bar, F_d, P_d, Q_d, V_dd, alpha):
    """Steps 5-6: ``P_bd``, ``P_ab = alpha P_0``, the Schur certificate, ``P_bar`` and ``Q_bar``."""
    # step 5
    P_bd = -P_d @ V_dd
    Q_bd = -(P_bd @ F_ab + F_d.T @ P_bd)
    # step 6: P_ab = alpha P_0 with P_0 F_ab + F_ab^T P_0 = -I
    nab = F_ab.shape[0]
    if nab:
        P_0 = sla.solve_continuous_lyapunov(F_ab.T, -np.eye(nab))
        P_0 = 0.5 * (P_0 + P_0.T)
        a_Q = float(np.max(np.abs(sla.eigvals(Q_bd @ Q_bd.T @ np.linalg.inv(Q_d)))))
        a_P = float(np.max(np.abs(sla.eigvals(P_bd @ np.linalg.solve(P_0, P_bd.T)
                                                @ np.linalg.inv(P_d)))))
        if alpha is None:
            alpha = 10.0 * max(a_Q, a_P, 1e-12)
        alpha = float(alpha)
        P_ab = alpha * P_0
        cert = {"schur_Q": a_Q / alpha, "schur_P": a_P / alpha}
        P_bar = np.block([[P_ab, P_bd.T], [P_bd, P_d]])
    else:
        alpha = 0.0 if alpha is None else float(alpha)
        cert = {"schur_Q": 0.0, "schur_P": 0.0}
        P_bar = P_d.copy()
    if cert["schur_Q"] >= 1 or cert["schur_P"] >= 1:
        raise DesignError(
            f"step 6 certificate fails with alpha = {alpha:.3g} (Schur tests "
            f"{cert['schur_Q']:.3g}, {cert['schur_P']:.3g} must be < 1): increase alpha")
    Q_bar = -(P_bar @ F_bar + F_bar.T @ P_bar)
    return P_bar, Q_bar, alpha, cert


def _original_coordinates(scb, C, T_bar, F_bar, L_bar, P_bar, Q_bar):
    """Steps 7-8: ``N_bar``, ``W_bar`` in the basis, then ``F T L N W P Q`` in the original coordinates."""
    # step 7
    TG_bar = T_bar @ scb.G_bar
    N_bar = TG_bar.T @ P_bar
    W_bar = N_bar @ T_bar @ np.linalg.pinv(scb.C_bar)
    # step 8
    G3i = scb.Gamma3_inv
    F = F_bar
    T = T_bar @ scb.Gamma1_inv
    N = G3i.T @ N_bar
    # W_bar Gamma2^-1 = N T C^+ mathematically (C full row rank); solving in the
    # original coordinates keeps rounding from the cancellation P_bd + P_d V_dd
    # (amplified by Gamma1^-1) out of the residual of NT = WC where C can absorb it.
    W = np.linalg.lstsq(C.T, (N @ T).T, rcond=None)[0].T
    W_scb = G3i.T @ W_bar @ scb.Gamma2.T
    L = L_bar @ scb.Gamma2.T
    P = 0.5 * (P_bar + P_bar.T)
    Q = 0.5 * (Q_bar + Q_bar.T)
    return F, T, L, N, W, W_scb, P, Q


def _identity_residuals(A, C, scb, F, T, L, N, W, W_scb, P, Q, TG, normA):
    """The defining conditions (5a)-(5e) recomputed from the gains, relative to their matrices' norms."""
    normN = max(sla.norm(N, 2), 1e-300)
    return {
        "FT-TA+LC": float(sla.norm(F @ T - T @ A + L @ C, 2) / normA),
        "NT-WC": float(sla.norm(N @ T - W @ C, 2) / normN),
        "N-(TG)^T P": float(sla.norm(N - TG.T @ P, 2) / normN),
        "min_eig_P": float(np.min(sla.eigvalsh(P))),
        "min_eig_Q": float(np.min(sla.eigvalsh(Q))),
        "rank_TG": int(np.linalg.matrix_rank(TG)),
        "F_hurwitz_max_real": float(np.max(sla.eigvals(F).real)),
        "scb_structure": float(scb.structure_residual),
        "W_step7_vs_lstsq": float(sla.norm(W - W_scb, 2) / max(sla.norm(W, 2), 1e-300)),
    }


def _dc_gain_and_cost(design, tun, q):
    """The DC gain ``H(0)`` and the tuning cost J of the finished design (set on it)."""
    H0 = np.real(design.H(0.0))
    design.H0 = H0
    desired = tun.desired
    _, lam = match_eigenvalues(desired, tun.eigenvalues)
    design.J = float(np.sum((H0 - np.eye(q)) ** 2) + np.sum(np.abs(desired - lam) ** 2))
