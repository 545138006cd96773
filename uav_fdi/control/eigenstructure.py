"""Eigenstructure assignment by state feedback, in real arithmetic.

For ``u = -K x`` the closed loop ``A - B K`` has eigenvalue ``lam`` with
eigenvector ``v`` exactly when ``(A - lam I) v = B w`` with ``w = K v``.
The pairs ``(v, w)`` therefore span the *allowable subspace* of ``lam``,
the null space of ``[A - lam I, -B]`` (Moore 1976).  Desired eigenvectors
are projected onto that subspace by least squares on the entries that
matter (Andry, Shapiro & Chung 1983), and the gain follows from
``K V = W``.  A complex pair ``lam = s +/- j w`` is handled through the
real and imaginary parts of its eigenvector, so ``V``, ``W`` and ``K`` are
real.

References
----------
B. C. Moore, "On the flexibility offered by state feedback in multivariable
systems beyond closed loop eigenvalue assignment", IEEE Trans. Automatic
Control 21(5), 689-692, 1976.

A. N. Andry, E. Y. Shapiro and J. C. Chung, "Eigenstructure assignment for
linear systems", IEEE Trans. Aerospace and Electronic Systems 19(5),
711-729, 1983.
"""


from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uav_fdi.errors import DesignError
from uav_fdi.control.eigen_requests import _parse_eigenvalues, _parse_vectors
from uav_fdi.control.eigen_tolerances import SAME_EIG_RTOL, SINGULAR_RCOND, UNCONTROLLABLE_MATCH_RTOL, VERIFY_RTOL
from uav_fdi.control.integrators import augment_with_integrators, split_augmented_gain
from uav_fdi.control.subspaces import (_as_system, _complex_basis, _real_subspace, _rotate_pair, _scale,
                                       allowable_subspace, eigenvector_angle_deg, uncontrollable_eigenvalues)
from uav_fdi.lazy import lazy_module

sla = lazy_module("scipy.linalg")
so = lazy_module("scipy.optimize")

__all__ = [
    "EigenstructureResult",
    "assign_eigenstructure",
    "allowable_subspace",
    "uncontrollable_eigenvalues",
    "eigenvector_angle_deg",
    "augment_with_integrators",
    "split_augmented_gain",
]



@dataclass
class EigenstructureResult:
    """Outcome of :func:`assign_eigenstructure`.

    Attributes
    ----------
    K : ndarray, shape (m, n)
        State-feedback gain for ``u = -K x``.
    eigenvalues : ndarray, shape (n,), complex
        Assigned eigenvalues, in the order requested (conjugate pairs are made
        exactly conjugate; a requested value matching an uncontrollable
        open-loop eigenvalue is snapped to it).
    closed_loop_eigenvalues : ndarray, shape (n,), complex
        Eigenvalues of ``A - B K``, matched one-to-one to ``eigenvalues``.
    eigenvectors : ndarray, shape (n, n), complex
        Achieved closed-loop eigenvectors, column ``i`` for ``eigenvalues[i]``.
        Specified vectors keep the least-squares scale (closest to the desired
        vector); free vectors have unit norm.
    desired_eigenvectors : ndarray, shape (n, n), complex
        Desired vectors as given (``nan`` where not given or masked out).
    masks : ndarray, shape (n, n), bool
        Entries of each desired vector that were matched.
    specified : ndarray, shape (n,), bool
        Whether a desired vector was used for each eigenvalue.
    angles_deg : ndarray, shape (n,)
        Angle between achieved and desired vector on the masked entries, deg
        (``nan`` for free vectors).  Phase/sign invariant.
    angles_full_deg : ndarray, shape (n,)
        Same angle over all entries, with unspecified desired entries taken as
        zero (``nan`` for free vectors).
    V, W : ndarray, shape (n, n) and (m, n)
        Real modal matrices with ``K V = W``: a real eigenvalue contributes
        ``v``, a pair contributes ``Re v`` then ``Im v`` (of the member with
        positive imaginary part, wherever it sits in the list).
    allowable_v, allowable_w : list of ndarray
        Per eigenvalue, complex bases ``N_v`` (orthonormal columns, n x d) and
        ``N_w`` (m x d) of the allowable subspace: every achievable vector is
        ``N_v z`` with ``K N_v z = N_w z``.
    condition_number : float
        2-norm condition number of ``V`` with unit columns.
    """

    K: np.ndarray
    eigenvalues: np.ndarray
    closed_loop_eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    desired_eigenvectors: np.ndarray
    masks: np.ndarray
    specified: np.ndarray
    angles_deg: np.ndarray
    angles_full_deg: np.ndarray
    V: np.ndarray
    W: np.ndarray
    allowable_v: list = field(repr=False)
    allowable_w: list = field(repr=False)
    condition_number: float = float("nan")

    @property
    def max_angle_deg(self) -> float:
        """Largest masked-entry angle over the specified vectors (deg)."""
        a = self.angles_deg[np.isfinite(self.angles_deg)]
        return float(a.max()) if a.size else 0.0

    def summary(self) -> str:
        """Plain-text table of eigenvalues and eigenvector angles."""
        lines = ["  #  eigenvalue                 angle_masked_deg  angle_all_deg"]
        for i, lam in enumerate(self.eigenvalues):
            if self.specified[i]:
                a = f"{self.angles_deg[i]:16.4f}  {self.angles_full_deg[i]:13.4f}"
            else:
                a = f"{'free':>16}  {'free':>13}"
            lines.append(f"{i:3d}  {lam.real:+11.5f}{lam.imag:+11.5f}j  {a}")
        lines.append(f"cond(V) = {self.condition_number:.3g}")
        return "\n".join(lines)


# ----------------------------------------------------------------- helpers


def assign_eigenstructure(A, B, eigenvalues, desired_eigenvectors=None,
                          masks=None, *, tol=None, free_sweeps=4):
    """State feedback ``u = -K x`` assigning eigenvalues and eigenvectors.

    ``A - B K`` gets exactly the requested eigenvalues; each desired
    eigenvector is replaced by the achievable vector closest to it in least
    squares on its masked entries (projection onto the allowable subspace,
    Moore 1976; Andry, Shapiro & Chung 1983).  Everything is real: a complex
    pair uses the real and imaginary parts of its eigenvector.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    B : array_like, shape (n, m)
        Input matrix (a 1-D array is one input).
    eigenvalues : array_like, shape (n,)
        Closed-loop eigenvalues (rad/s), real or complex-conjugate pairs.
        An eigenvalue may repeat at most ``rank B`` times (``m`` for a full
        rank ``B``); uncontrollable open-loop eigenvalues must be listed.
    desired_eigenvectors : sequence or ndarray, optional
        One entry per eigenvalue: a length-``n`` vector or ``None`` (free).
        A 2-D ``(n, n)`` array gives them as columns (an all-nan column is
        free).  ``nan`` entries are don't-care.  For a complex pair give the
        vector of either member; the other member may be ``None`` or the
        conjugate vector.
    masks : sequence or ndarray, optional
        Per eigenvalue, a boolean length-``n`` array of the entries to match
        (``None``: every finite entry).  An all-False mask makes it free.
    tol : float, optional
        Rank threshold for the PBH tests and allowable subspaces; default
        ``1e-9 * max(1, ||[A, B]||)``.
    free_sweeps : int, optional
        Sweeps of the conditioning heuristic: each free vector is re-chosen
        as the direction of its allowable subspace farthest from the span of
        all other eigenvectors; a desired vector whose masked fit leaves
        freedom (fewer masked entries than subspace dimensions) uses that
        freedom to minimise its projection onto the other eigenvectors,
        without changing its masked-entry error.

    Returns
    -------
    EigenstructureResult
        Gain, achieved eigenvalues and eigenvectors, angles to the desired
        vectors and the allowable-subspace bases.

    Raises
    ------
    DesignError
        Wrong sizes, a complex eigenvalue without its conjugate, an
        uncontrollable eigenvalue missing from the list, an eigenvalue
        repeated more often than the inputs allow, or linearly dependent
        achieved eigenvectors (singular ``V``).

    Example
    -------
    >>> A = np.array([[0.0, 1.0], [-2.0, -0.5]]); B = np.array([[0.0], [1.0]])
    >>> res = assign_eigenstructure(A, B, [-3.0, -4.0])
    >>> np.sort(np.linalg.eigvals(A - B @ res.K).real).round(8)
    array([-4., -3.])
    """
    A, B = _as_system(A, B)
    n, m = B.shape
    if tol is None:
        tol = 1e-9 * _scale(A, B)
    # 1. the requests: eigenvalues with their conjugate partners, desired vectors and masks
    lams, partner = _parse_eigenvalues(eigenvalues, n)
    D, Mk, given = _parse_vectors(desired_eigenvectors, masks, n)
    # 2. uncontrollable modes stay in A - B K whatever K is (PBH): snap the requests onto them
    _snap_to_uncontrollable_eigenvalues(A, B, lams, partner, tol)
    # Representative index per mode: real eigenvalues and the +imag member.
    reps = [i for i in range(n) if partner[i] < 0 or lams[i].imag > 0]
    # 3. one desired vector per conjugate pair, on its representative
    _fold_conjugate_requests(lams, partner, D, Mk, given, reps)
    # 4. repeated eigenvalues made exactly equal; the allowable subspace of each mode
    groups = _group_repeated_eigenvalues(lams, partner, reps)
    subspaces = _real_allowable_subspaces(A, B, lams, partner, reps, tol)
    _check_repetition_limit(groups, subspaces, lams, B)
    # 5. the desired vectors projected onto their subspaces (masked least squares)
    modal = _ModalMatrices(subspaces, reps, n, m)
    _fit_desired_eigenvectors(modal, D, Mk, given, lams)
    # 6. the free vectors, and the sweeps that keep V well conditioned
    _choose_free_eigenvectors(modal, given, free_sweeps)
    # 7. V nonsingular, K from K V = W
    Vr, Wr = modal.Vr, modal.Wr
    rcond = _check_independent_eigenvectors(Vr, modal.slots, reps, lams, partner, given, Mk)
    K = np.linalg.solve(Vr.T, Wr.T).T
    # 8. the result: complex eigenvectors, the verified closed loop, angles and subspace bases
    Vc = _complex_eigenvectors(Vr, modal.slots, reps, partner, n)
    cl_matched = _verify_closed_loop(A, B, K, lams, rcond)
    angles, angles_full = _eigenvector_angles(Vc, D, Mk, given)
    Nv_list, Nw_list = _complex_allowable_bases(subspaces, partner, lams, n, m)

    return EigenstructureResult(
        K=K,
        eigenvalues=lams,
        closed_loop_eigenvalues=cl_matched,
        eigenvectors=Vc,
        desired_eigenvectors=D,
        masks=Mk,
        specified=given.copy(),
        angles_deg=angles,
        angles_full_deg=angles_full,
        V=Vr,
        W=Wr,
        allowable_v=Nv_list,
        allowable_w=Nw_list,
        condition_number=float(1 / rcond),
    )


def _snap_to_uncontrollable_eigenvalues(A, B, lams, partner, tol):
    """Step 2: move each requested eigenvalue that matches an uncontrollable mode onto it (in place)."""
    n = A.shape[0]
    unc = uncontrollable_eigenvalues(A, B, tol)
    used = np.zeros(n, dtype=bool)
    for lu in unc:
        lu = complex(lu)
        if lu.imag < 0:
            continue  # handled with its positive-imaginary conjugate
        d = np.abs(lams - lu)
        d[used] = np.inf
        j = int(np.argmin(d))
        if d[j] > UNCONTROLLABLE_MATCH_RTOL * max(1.0, abs(lu)):
            raise DesignError(
                f"(A, B) has an uncontrollable eigenvalue {lu:.6g} (PBH test: "
                f"rank [A - lam I, B] < n = {n}) that is not in the requested list; "
                "no state feedback can move it. Fix: include it among the "
                "eigenvalues, or add/rearrange inputs so that the mode is "
                "controllable."
            )
        used[j] = True
        lams[j] = lu if lu.imag > 0 else lu.real
        if partner[j] >= 0:
            lams[partner[j]] = np.conj(lams[j])
            used[partner[j]] = True


def _fold_conjugate_requests(lams, partner, D, Mk, given, reps):
    """Step 3: fold a conjugate member's desired vector onto its pair's representative (in place)."""
    n = len(lams)
    for i in range(n):
        j = partner[i]
        if j >= 0 and lams[i].imag < 0 and given[i]:
            if not given[j]:
                D[:, j], Mk[:, j], given[j] = np.conj(D[:, i]), Mk[:, i], True
            else:
                same = (np.array_equal(Mk[:, i], Mk[:, j])
                        and eigenvector_angle_deg(np.conj(D[Mk[:, i], i]),
                                                  D[Mk[:, j], j]) < 1e-6)
                if not same:
                    raise DesignError(
                        f"desired eigenvectors #{i} and #{j} belong to the conjugate "
                        f"pair {lams[j]:.6g} / {lams[i]:.6g} but are not complex "
                        "conjugates (with the same mask); give one of them and "
                        "None for the other."
                    )
    for i in reps:
        j = partner[i]
        if j >= 0 and given[i]:
            D[:, j], Mk[:, j], given[j] = np.conj(D[:, i]), Mk[:, i], True


def _group_repeated_eigenvalues(lams, partner, reps):
    """Step 4a: group the representatives of (nearly) equal eigenvalues and make them exactly equal."""
    groups = []
    for i in reps:
        for g in groups:
            if abs(lams[g[0]] - lams[i]) <= SAME_EIG_RTOL * max(1.0, abs(lams[g[0]])):
                g.append(i)
                break
        else:
            groups.append([i])
    for g in groups:
        for j in g[1:]:
            lams[j] = lams[g[0]]
            if partner[j] >= 0:
                lams[partner[j]] = np.conj(lams[j])
    return groups


def _real_allowable_subspaces(A, B, lams, partner, reps, tol):
    """Step 4b: per representative, the real allowable subspace ``(Sv, Sw)`` and its column count k (1 or 2)."""
    subspaces = {}
    for i in reps:
        Sv, Sw = _real_subspace(A, B, lams[i], tol)
        k = 1 if partner[i] < 0 else 2
        subspaces[i] = (Sv, Sw, k)
    return subspaces


def _check_repetition_limit(groups, subspaces, lams, B):
    """Step 4c: each copy of a repeated eigenvalue needs its own independent eigenvector."""
    m = B.shape[1]
    for g in groups:
        i = g[0]
        dim = subspaces[i][0].shape[1] // subspaces[i][2]
        if len(g) > dim:
            raise DesignError(
                f"eigenvalue {lams[i]:.6g} is requested {len(g)} times but only "
                f"{dim} independent closed-loop eigenvectors exist for it "
                f"(number of inputs m = {m}, rank B = {np.linalg.matrix_rank(B)}); "
                "state feedback can repeat an eigenvalue at most that many times. "
                "Fix: separate the repeated values slightly or add inputs."
            )


class _ModalMatrices:
    """The real modal matrices ``V``, ``W`` being built, with each mode's subspace coordinates ``z``."""

    def __init__(self, subspaces, reps, n, m):
        self.subspaces, self.reps, self.n, self.m = subspaces, reps, n, m
        # Real column slots in V for each representative.
        self.slots, c = {}, 0
        for i in reps:
            k = subspaces[i][2]
            self.slots[i] = list(range(c, c + k))
            c += k
        self.Vr = np.zeros((n, n))
        self.Wr = np.zeros((m, n))
        self.Z = {}
        self.flex = {}
        self.Z0 = {}

    def fill(self, i):
        """Write mode i's vectors ``v = Sv z``, ``w = Sw z`` into its columns of V and W."""
        Sv, Sw, k = self.subspaces[i]
        z = self.Z[i]
        v, w = Sv @ z, Sw @ z
        self.Vr[:, self.slots[i]] = v.reshape(k, self.n).T
        self.Wr[:, self.slots[i]] = w.reshape(k, self.m).T

    def choose_free(self, i, placed):
        """Free mode i: the direction of its subspace farthest from the span of the placed modes' vectors."""
        n, Vr, slots, Z = self.n, self.Vr, self.slots, self.Z
        Sv, Sw, k = self.subspaces[i]
        others = [s for j in placed if j != i for s in slots[j]]
        if others:
            Q = sla.orth(Vr[:, others])
            P = np.eye(n) - Q @ Q.T
        else:
            P = np.eye(n)
        PS = np.vstack([P @ Sv[b * n:(b + 1) * n] for b in range(k)])
        _, _, Zh = np.linalg.svd(PS, full_matrices=False)
        z = Zh[0]
        if k == 2:
            z = _rotate_pair(Sv, z, n)
        z = z / np.linalg.norm(Sv @ z)
        if Z.get(i) is not None and z @ Z[i] < 0:
            z = -z
        Z[i] = z
        self.fill(i)

    def choose_flexible(self, i):
        """Desired mode i with freedom left by its fit: use it to move away from the other vectors."""
        n, Vr, slots, flex, Z0 = self.n, self.Vr, self.slots, self.flex, self.Z0
        Sv, Sw, k = self.subspaces[i]
        Q = sla.orth(Vr[:, [s for j in self.reps if j != i for s in slots[j]]])
        # Minimise the component of v inside the span of the others; the
        # ridge term stops the free entries from growing without bound.
        QS = np.vstack([Q.T @ Sv[b * n:(b + 1) * n] for b in range(k)])
        nf = flex[i].shape[1]
        y = np.linalg.lstsq(np.vstack([QS @ flex[i], 0.3 * np.eye(nf)]),
                            np.concatenate([-QS @ Z0[i], np.zeros(nf)]),
                            rcond=None)[0]
        z = Z0[i] + flex[i] @ y
        Vi = (Sv @ z).reshape(k, n).T
        sep = np.linalg.svd(Vi - Q @ (Q.T @ Vi), compute_uv=False)[-1]
        if sep < 0.2 * np.linalg.norm(Vi):
            # Still nearly dependent on the others (or Re v nearly parallel
            # to Im v): add, on the unmasked entries, the free direction
            # farthest from all of them, as large as the fitted part.
            Q2 = sla.orth(np.hstack([Q, Vi]))
            P2 = np.eye(n) - Q2 @ Q2.T
            PS = np.vstack([P2 @ Sv[b * n:(b + 1) * n] for b in range(k)])
            _, sv2, Yh = np.linalg.svd(PS @ flex[i], full_matrices=False)
            if sv2.size and sv2[0] > 1e-8:
                zu = flex[i] @ Yh[0]
                if k == 2:
                    zu = _rotate_pair(Sv, zu, n)
                z = z + zu * (np.linalg.norm(Vi) / np.linalg.norm(Sv @ zu))
        self.Z[i] = z
        self.fill(i)


def _fit_desired_eigenvectors(modal, D, Mk, given, lams):
    """Step 5: each desired vector's closest achievable vector on its masked entries (least squares)."""
    n = modal.n
    for i in modal.reps:
        if not given[i]:
            continue
        Sv, Sw, k = modal.subspaces[i]
        d = D[:, i]
        mk = Mk[:, i]
        if k == 1:
            target = d.real if np.all(np.abs(d[mk].imag) == 0) else None
            if target is None:
                raise DesignError(
                    f"desired eigenvector #{i} for the real eigenvalue {lams[i]:.6g} "
                    "has complex entries; give a real vector."
                )
            rows, tgt = np.flatnonzero(mk), target[mk]
        else:
            rows = np.concatenate([np.flatnonzero(mk), n + np.flatnonzero(mk)])
            tgt = np.concatenate([d[mk].real, d[mk].imag])
        L = Sv[rows]
        z, _, rank, _ = np.linalg.lstsq(L, tgt, rcond=None)
        if rank < L.shape[1]:
            # Underdetermined: every z + Nf y fits equally well; the sweeps
            # below use y to keep V well conditioned.
            modal.flex[i] = sla.null_space(L)
        v = Sv @ z
        if np.linalg.norm(v) <= 1e-12 * np.linalg.norm(tgt):
            raise DesignError(
                f"desired eigenvector #{i} ({lams[i]:.6g}) has no component in the "
                "allowable subspace on its masked entries, so the closest "
                "achievable vector is zero. Fix: change the desired entries or "
                "the mask, or pass None."
            )
        modal.Z[i] = modal.Z0[i] = z
    for i in modal.Z:
        modal.fill(i)


def _choose_free_eigenvectors(modal, given, free_sweeps):
    """Step 6: place the free vectors one by one, then sweep free and flexible vectors for conditioning."""
    reps = modal.reps
    free = [i for i in reps if not given[i]]
    placed = [i for i in reps if given[i]]
    for i in free:
        modal.choose_free(i, placed)
        placed.append(i)
    if (free or modal.flex) and len(reps) > 1:
        for _ in range(int(free_sweeps)):
            for i in reps:
                if i in modal.flex:
                    modal.choose_flexible(i)
                elif not given[i]:
                    modal.choose_free(i, placed)


def _check_independent_eigenvectors(Vr, slots, reps, lams, partner, given, Mk):
    """Step 7: the reciprocal condition number of V with unit columns; a singular V names its eigenvectors."""
    colnorm = np.linalg.norm(Vr, axis=0)
    Vn = Vr / colnorm
    _, sv, Xh = np.linalg.svd(Vn)
    rcond = sv[-1] / sv[0]
    if rcond < SINGULAR_RCOND:
        x = np.abs(Xh[-1])
        cols = np.flatnonzero(x > 0.1 * x.max())
        involved = sorted({i for i in reps for s in slots[i] if s in cols})
        desc = ", ".join(f"#{i} ({lams[i]:.6g}, {'given' if given[i] else 'free'})"
                         for i in involved)
        if any(partner[i] >= 0 and given[i] and Mk[:, i].sum() < 2 for i in involved):
            desc += (" (a complex eigenvector matched on a single entry is real up "
                     "to a phase, so its Re and Im parts are parallel: mask at least "
                     "two entries)")
        raise DesignError(
            f"the achievable eigenvectors are linearly dependent (V singular, "
            f"cond = {1 / max(rcond, 1e-300):.3g}): eigenvectors {desc}. Fix: give "
            "these eigenvalues different desired eigenvectors (or masks), leave one "
            "of them free (None), or move the eigenvalues apart."
        )
    return rcond


def _complex_eigenvectors(Vr, slots, reps, partner, n):
    """Step 8a: complex eigenvectors for every eigenvalue in the requested order."""
    Vc = np.zeros((n, n), dtype=complex)
    for i in reps:
        s = slots[i]
        if len(s) == 1:
            Vc[:, i] = Vr[:, s[0]]
        else:
            v = Vr[:, s[0]] + 1j * Vr[:, s[1]]
            Vc[:, i] = v
            Vc[:, partner[i]] = np.conj(v)
    return Vc


def _verify_closed_loop(A, B, K, lams, rcond):
    """Step 8b: the eigenvalues of A - B K, matched one-to-one to the requests and checked against them."""
    n = A.shape[0]
    cl = np.linalg.eigvals(A - B @ K)
    r, cidx = so.linear_sum_assignment(np.abs(lams[:, None] - cl[None, :]))
    cl_matched = np.empty(n, dtype=complex)
    cl_matched[r] = cl[cidx]
    err = np.abs(cl_matched - lams) / np.maximum(1.0, np.abs(lams))
    if np.max(err) > VERIFY_RTOL:
        j = int(np.argmax(err))
        raise DesignError(
            f"the closed-loop eigenvalue for #{j} came out {cl_matched[j]:.8g} instead "
            f"of {lams[j]:.8g} (cond(V) = {1 / rcond:.3g}): the eigenstructure is "
            "too ill-conditioned (or an uncontrollable mode is defective). Fix: "
            "relax the desired eigenvectors/masks or move eigenvalues apart."
        )
    return cl_matched


def _eigenvector_angles(Vc, D, Mk, given):
    """Step 8c: angles between achieved and desired vectors, on the masked entries and on all entries."""
    n = Vc.shape[0]
    angles = np.full(n, np.nan)
    angles_full = np.full(n, np.nan)
    for i in range(n):
        if given[i]:
            angles[i] = eigenvector_angle_deg(Vc[:, i], D[:, i], Mk[:, i])
            dfull = np.where(np.isfinite(D[:, i]), D[:, i], 0.0)
            angles_full[i] = eigenvector_angle_deg(Vc[:, i], dfull)
    return angles, angles_full


def _complex_allowable_bases(subspaces, partner, lams, n, m):
    """Step 8d: per eigenvalue, the complex bases ``N_v``, ``N_w`` of its allowable subspace."""
    Nv_list, Nw_list = [], []
    for i in range(n):
        rep = i if i in subspaces else partner[i]
        Sv, Sw, _ = subspaces[rep]
        Cv, Cw = _complex_basis(Sv, Sw, n, m, lams[rep])
        if rep != i:
            Cv, Cw = Cv.conj(), Cw.conj()
        Nv_list.append(Cv)
        Nw_list.append(Cw)
    return Nv_list, Nw_list


# ------------------------------------------------------ PI augmentation
