"""Structural isolability of the six actuators in a linear model.

Whether a left surface can be told from a right one is decided before any
observer is tuned: by how far apart the columns of B are, and by the rank and
invariant zeros of the two actuator groups the UAV paper's observers estimate.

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

__all__ = ["PAPER_GROUPS", "column_angle_deg", "invariant_zeros", "isolability_report"]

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
