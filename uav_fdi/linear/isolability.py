"""Structural isolability of an aircraft's actuators in a linear model (any actuator set).

Whether a left surface can be told from a right one is decided before any
observer is tuned: by how far apart the columns of B are, and by the rank and
invariant zeros of the two actuator groups the UAV paper's observers estimate.

:func:`actuator_structure` works for any set of m actuators (B is 9 x m): which
actuators' positions the measurements determine at all (rank of C B), which
share one signature (one actuator for isolation), and how far apart each pair
is in turbulence: the angle between their columns of C B after whitening by
the gusts' own directions (the linear model's columns of the airmass-relative
states V, alpha, beta, p, scaled by MIL-F-8785C intensities).  A pair close in
that metric is what passive tests cannot separate in useful time; a declared
mirrored pair of such is what active isolation separates
(:mod:`uav_fdi.diagnosis.active`).  ``uav-fdi check`` prints it.

Example
-------
>>> import numpy as np
>>> B = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
>>> round(column_angle_deg(B[:, 0], B[:, 1]), 6)
90.0
"""

from __future__ import annotations

import itertools

import numpy as np
import slycot

from uav_fdi.aircraft.params import ACTUATOR_NAMES

__all__ = ["PAPER_GROUPS", "column_angle_deg", "invariant_zeros", "isolability_report", "actuator_structure",
           "gust_directions", "SAME_SIGNATURE_DEG", "WEAK_PAIR_DEG", "PAIR_CLASSES"]

#: Columns of C B closer than this (degrees, unwhitened) are one signature: not isolable from each other.
SAME_SIGNATURE_DEG = 0.5
#: Pairs closer than this in the gust-whitened metric (degrees) are weak: passive tests need long to separate them.
WEAK_PAIR_DEG = 10.0
#: The classes of a pair in :func:`actuator_structure`'s table.
PAIR_CLASSES = ("passive", "active", "weak", "none")
#: Acceleration noise floor of the whitening (SI per s^2): keeps directions no gust excites finite.
_FLOOR = 1e-2

#: The UAV paper's two estimated-input groups (observer 1 and observer 2).
PAPER_GROUPS = (
    ("throttle", "aileron_right", "elevator_right"),
    ("aileron_left", "elevator_left", "rudder"),
)


def column_angle_deg(a, b) -> float:
    """Angle in degrees between the lines spanned by two vectors (0..90).

    Anti-parallel columns are as inseparable as parallel ones, so the angle
    is taken between lines, not directions.

    Parameters
    ----------
    a, b : array_like
        The two vectors.
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    c = abs(a @ b) / (np.linalg.norm(a) * np.linalg.norm(b))
    return float(np.degrees(np.arccos(min(1.0, c))))


def invariant_zeros(A, B, C, D=None) -> np.ndarray:
    """Invariant zeros of (A, B, C, D) from SLICOT's AB08ND (via slycot).

    Parameters
    ----------
    A, B, C : array_like
        The state-space matrices.
    D : array_like, optional
        The feedthrough; default zero.
    """
    A, B, C = (np.asarray(M, float) for M in (A, B, C))
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    D = np.zeros((p, m)) if D is None else np.asarray(D, float)
    nu, rank, dinfz, nkror, nkrol, infz, kronr, kronl, Af, Bf = slycot.ab08nd(n, m, p, A, B, C, D)
    if nu == 0:
        return np.zeros(0, dtype=complex)
    import scipy.linalg

    z = scipy.linalg.eigvals(Af[:nu, :nu], Bf[:nu, :nu])
    return np.sort_complex(z[np.isfinite(z)])


def isolability_report(A, B, C=None, groups=PAPER_GROUPS, names=ACTUATOR_NAMES) -> dict:
    """Rank and conditioning of B, pairwise column angles, and per-group structure.

    Parameters
    ----------
    A, B : array_like
        The linear model (9x9, 9x6).
    C : array_like, optional
        The measurement matrix; default the identity (all states measured).
    groups : tuple of tuple of str
        The estimated-input groups, one per observer (default the UAV paper's two).
    names : tuple of str
        The names of B's columns.

    Returns
    -------
    dict
        ``rank_B``, ``cond_B``, ``column_angles_deg`` (``"a|b": angle`` for
        every pair), ``min_column_angle_deg`` and ``min_pair``, and ``groups``:
        per group its inputs, ``rank_CB``, ``rank_B`` and ``invariant_zeros``.
    """
    A, B = np.asarray(A, float), np.asarray(B, float)
    C = np.eye(A.shape[0]) if C is None else np.asarray(C, float)
    sv = np.linalg.svd(B, compute_uv=False)
    angles = {}
    for i, j in itertools.combinations(range(B.shape[1]), 2):
        angles[f"{names[i]}|{names[j]}"] = column_angle_deg(B[:, i], B[:, j])
    worst = min(angles, key=angles.get)
    out = {
        "rank_B": int(np.linalg.matrix_rank(B)),
        "cond_B": float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf"),
        "column_angles_deg": angles,
        "min_column_angle_deg": angles[worst],
        "min_pair": worst,
        "groups": [],
    }
    for g in groups:
        idx = [names.index(n) for n in g]
        Bg = B[:, idx]
        z = invariant_zeros(A, Bg, C)
        out["groups"].append({
            "inputs": list(g),
            "rank_B": int(np.linalg.matrix_rank(Bg)),
            "rank_CB": int(np.linalg.matrix_rank(C @ Bg)),
            "invariant_zeros": [[float(v.real), float(v.imag)] for v in z],
        })
    return out


def gust_directions(A, airspeed_mps: float, altitude_m: float, turbulence: str = "light", span_m=None) -> np.ndarray:
    """(9, k): how turbulence moves the state derivative, one column per gust component, scaled by its RMS.

    A gust changes the airmass-relative states: u_g adds to V, w_g / V to alpha, v_g / V to beta and a
    rotational gust p_g to p (MIL-F-8785C; p_g only with ``span_m``).  Their effect on the state derivative
    is the linear model's own columns of A for those states.

    Parameters
    ----------
    A : array_like (9, 9)
        The state matrix (X = phi, theta, V, alpha, beta, p, q, r, Z).
    airspeed_mps, altitude_m : float
        The flight condition.
    turbulence : str
        ``"light"``, ``"moderate"`` or ``"severe"``.
    span_m : float, optional
        Wing span, for the rotational gust's RMS.
    """
    from uav_fdi.dynamics.turbulence import dryden_parameters

    A = np.asarray(A, float)
    (su, sv, sw), (_, _, Lw) = dryden_parameters(turbulence, altitude_m)
    V = float(airspeed_mps)
    cols = [A[:, 2] * su, A[:, 3] * sw / V, A[:, 4] * sv / V]
    if span_m is not None:
        sp = sw * np.sqrt(0.8 / V) * (np.pi / (4.0 * span_m)) ** (1.0 / 6.0) / Lw ** (1.0 / 3.0)
        cols.append(A[:, 5] * sp)
    return np.column_stack(cols)


def _components(m: int, edges) -> list:
    """The groups of ``range(m)`` that ``edges`` tie together (scipy's connected components), in index order."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    i, j = (np.array([e[k] for e in edges], dtype=int) for k in (0, 1))
    _, label = connected_components(coo_matrix((np.ones(len(edges)), (i, j)), shape=(m, m)), directed=False)
    groups = {}
    for k, c in enumerate(label):
        groups.setdefault(int(c), []).append(k)
    return sorted(groups.values())


def actuator_structure(A, B, C=None, names=None, mirrors=None, gusts=None, same_deg: float = SAME_SIGNATURE_DEG,
                       weak_deg: float = WEAK_PAIR_DEG) -> dict:
    """What can be isolated from what, for any actuator set: the derived structural incidence of B's columns.

    Parameters
    ----------
    A : array_like (n, n)
        The state matrix.
    B : array_like (n, m)
        One column per actuator.
    C : array_like (p, n), optional
        The measurements (default: every state).
    names : sequence of str, optional
        The actuators (default ``u0, u1, ...``).
    mirrors : dict, optional
        Declared mirrored pairs, name -> name (``[actuators.x] mirror``).
    gusts : array_like (n, k), optional
        The disturbance directions of the whitened metric (:func:`gust_directions`); None: unwhitened.
    same_deg, weak_deg : float
        The thresholds of :data:`SAME_SIGNATURE_DEG` and :data:`WEAK_PAIR_DEG`.

    Returns
    -------
    dict
        ``names``, ``rank_CB`` (of m), ``reconstructible`` (per actuator: its position is determined by the
        measured state derivative), ``groups`` (actuators not separable from each other, each a list of names:
        one actuator for isolation), ``angle_deg`` (m x m, unwhitened), ``whitened_angle_deg`` (m x m),
        ``pairs`` (m x m of :data:`PAIR_CLASSES`: ``passive`` separable by the passive tests, ``active`` a
        mirrored pair that is weak passively, what a probe separates, ``weak`` close and not mirrored,
        ``none`` one signature), ``invariant_zeros`` of (A, B, C) and ``minimum_phase``.

    Examples
    --------
    >>> A = -np.eye(3)
    >>> B = np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])  # u0 and u1 act alike
    >>> r = actuator_structure(A, B, names=("a", "b", "c"))
    >>> r["groups"], r["pairs"][0][1], r["pairs"][0][2], r["reconstructible"]
    ([['a', 'b'], ['c']], 'none', 'passive', [False, False, True])
    """
    A, B = np.asarray(A, float), np.asarray(B, float)
    n, m = B.shape
    C = np.eye(n) if C is None else np.asarray(C, float)
    names = tuple(f"u{j}" for j in range(m)) if names is None else tuple(names)
    mirrors = dict(mirrors or {})
    CB = C @ B
    if gusts is None:
        W = CB
    else:
        G = C @ np.asarray(gusts, float)
        S = G @ G.T + _FLOOR ** 2 * np.eye(C.shape[0])
        W = np.linalg.solve(np.linalg.cholesky(S), CB)
    rank = int(np.linalg.matrix_rank(CB))
    # an actuator is determined iff e_j lies in the row space of C B (orthogonal to its null space)
    _, sv, Vt = np.linalg.svd(CB)
    tol = max(CB.shape) * np.finfo(float).eps * (sv[0] if sv.size else 0.0)
    null = Vt[int(np.sum(sv > tol)):].T if m else np.zeros((0, 0))
    recon = [bool(np.all(np.abs(null[j]) < 1e-9)) if null.size else True for j in range(m)]
    ang = np.zeros((m, m))
    wang = np.zeros((m, m))
    for i, j in itertools.combinations(range(m), 2):
        zero = not (np.any(CB[:, i]) and np.any(CB[:, j]))
        ang[i, j] = ang[j, i] = 0.0 if zero else column_angle_deg(CB[:, i], CB[:, j])
        wang[i, j] = wang[j, i] = 0.0 if zero else column_angle_deg(W[:, i], W[:, j])
    edges = [(i, j) for i, j in itertools.combinations(range(m), 2) if ang[i, j] < same_deg]
    for k in range(null.shape[1] if null.size else 0):  # actuators tied by a dependence among the columns
        support = np.flatnonzero(np.abs(null[:, k]) > 1e-9)
        edges += [(int(support[0]), int(j)) for j in support[1:]]
    groups = _components(m, edges)
    group_of = {j: gi for gi, g in enumerate(groups) for j in g}
    pairs = [["-"] * m for _ in range(m)]
    for i, j in itertools.combinations(range(m), 2):
        if group_of[i] == group_of[j]:
            c = "none"
        elif wang[i, j] >= weak_deg:
            c = "passive"
        elif mirrors.get(names[i]) == names[j]:
            c = "active"
        else:
            c = "weak"
        pairs[i][j] = pairs[j][i] = c
    z = invariant_zeros(A, B, C) if m else np.zeros(0, complex)
    return {
        "names": list(names),
        "rank_CB": rank,
        "reconstructible": recon,
        "groups": [[names[j] for j in g] for g in groups],
        "angle_deg": ang.round(4).tolist(),
        "whitened_angle_deg": wang.round(4).tolist(),
        "whitened": gusts is not None,
        "pairs": pairs,
        "invariant_zeros": [[float(v.real), float(v.imag)] for v in z],
        "minimum_phase": bool(np.all(np.real(z) < 0)),
    }
