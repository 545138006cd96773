"""Fault signatures: the incidence table derived from the observers, and the paper's Table I.

A fault on actuator ``j`` (true position minus expected position = ``Delta``)
moves residual ``i`` by ``G[i, j] Delta`` in steady state.  Inside the faulty
actuator's own group the observer is decoupled from it: ``G[j, j] = H_jj(0)``
(about 1) and the other two entries are 0.  The other observer is fed a wrong
known input; its residuals move by the DC leak ``-C_o (-A_o)^-1 T B_known``.
These leak entries are what tells a right-side fault from a left-side one, and
they depend on the free x_b poles of the observers.

The derived table turns ``G`` into logic states for a reference fault size
``Delta_ref`` and thresholds ``sigma``: 1 where ``|G_ij| Delta_ref > 2 sigma_i``,
0 where ``< sigma_i / 2``, and "x" (don't care) in between.

Example
-------
>>> import numpy as np
>>> derive_table(np.eye(2), sigma=np.array([0.1, 0.1]), delta_ref=np.array([1.0, 1.0])).tolist()
[[1, 0], [0, 1]]
"""

from __future__ import annotations

import itertools

import numpy as np

from uav_fdi.aircraft.params import ACTUATOR_NAMES
from uav_fdi.lazy import lazy_module

scipy_linalg = lazy_module("scipy.linalg")

__all__ = [
    "DONT_CARE",
    "PAPER_TABLE_I",
    "dc_signatures",
    "derive_table",
    "residual_noise_std",
    "isolation_margins",
    "table_to_text",
]

#: Marker of a "don't care" (x) entry.
DONT_CARE = -1

# Table I as printed (reference notes §1.7: rows mu, columns the faulty input, x = not
# determined), in the paper's order (thr, ar, er | al, el, r); PAPER_TABLE_I below is
# the same table re-indexed to ACTUATOR_NAMES (thr, ar, al, er, el, r).
_PAPER_ORDER = [0, 1, 3, 2, 4, 5]
_TABLE_I_PRINTED = np.array([
    [1, 0, 0, 1, 1, 1],
    [0, 1, 0, 1, 1, 1],
    [0, 0, 1, 1, 1, 1],
    [1, 1, 1, 1, 0, 0],
    [1, 1, 1, 0, 1, 0],
    [DONT_CARE, DONT_CARE, DONT_CARE, 0, 0, 1],
])
#: The paper's Table I (rows: logic states mu_i; columns: faulty actuator; -1 = x), input order.
PAPER_TABLE_I = _TABLE_I_PRINTED[np.ix_(np.argsort(_PAPER_ORDER), np.argsort(_PAPER_ORDER))]


def dc_signatures(gen) -> np.ndarray:
    """G (6x6): steady-state residual ``i`` per unit fault on actuator ``j``.

    Parameters
    ----------
    gen : ResidualGenerator
        The two-observer bank.
    """
    G = np.zeros((6, 6))
    for k, o in enumerate(gen.observers_design):
        est, known = gen.groups[k], gen.groups[1 - k]
        q = len(est)  # the actuator entries; the rest are gust directions
        Ao, _, Bu, Co, _ = o.closed_loop()
        leak = Co[:q] @ np.linalg.solve(-Ao, Bu)  # d_hat per unit of known input
        for a, j in enumerate(known):
            G[est, j] = -leak[:, a]  # the observer is told u_j - Delta
        H0 = o.H0[:q, :q]
        for a, j in enumerate(est):
            G[est, j] = H0[:, a]
    return G


def residual_noise_std(gen, sensor_sigma) -> np.ndarray:
    """Stationary std of each residual under white measurement noise (analytic).

    Each discrete observer ``z_k = Phi z_{k-1} + Y0 y_{k-1} + Y1 y_k``,
    ``d_k = Oz z_{k-1} + Oy0 y_{k-1} + Oy1 y_k`` is driven by white ``y`` of
    covariance ``diag(sensor_sigma^2)`` (mapped through C); the stationary
    covariance comes from a discrete Lyapunov equation, including the
    residual low-pass.  Command noise cancels in the residual and is not
    included.

    Parameters
    ----------
    gen : ResidualGenerator
        The two-observer bank.
    sensor_sigma : array_like (9,)
        The standard deviation of each measured state (SI).
    """
    R = gen.C @ np.diag(np.asarray(sensor_sigma, float) ** 2) @ gen.C.T
    out = np.zeros(6)
    for k, obs in enumerate(gen.observers):
        est = gen.groups[k]
        q = len(est)
        nz, ny = obs.Phi.shape[0], obs.Y0.shape[1]
        a = gen._lp_a[est]
        Oz, Oy0, Oy1 = obs.Oz[:q], obs.Oy0[:q], obs.Oy1[:q]
        # state [z_{k}; y_{k}; r_lp_{k}]
        n = nz + ny + q
        F = np.zeros((n, n))
        Gw = np.zeros((n, ny))
        F[:nz, :nz], F[:nz, nz:nz + ny] = obs.Phi, obs.Y0
        Gw[:nz], Gw[nz:nz + ny] = obs.Y1, np.eye(ny)
        # r_lp_k = a r_lp_{k-1} + (1 - a) (Oz z_{k-1} + Oy0 y_{k-1} + Oy1 w_k)
        F[nz + ny:, :nz] = (1 - a)[:, None] * Oz
        F[nz + ny:, nz:nz + ny] = (1 - a)[:, None] * Oy0
        F[nz + ny:, nz + ny:] = np.diag(a)
        Gw[nz + ny:] = (1 - a)[:, None] * Oy1
        P = scipy_linalg.solve_discrete_lyapunov(F, Gw @ R @ Gw.T)
        # r_lp_k itself is a state
        out[est] = np.sqrt(np.clip(np.diag(P[nz + ny:, nz + ny:]), 0, None))
    return out


def derive_table(G, sigma, delta_ref, hi=2.0, lo=0.5) -> np.ndarray:
    """Logic-state table (rows mu_i, columns faulty actuator): 1, 0 or DONT_CARE.

    Parameters
    ----------
    G : array_like (6, 6)
        The DC signatures (:func:`dc_signatures`).
    sigma : array_like (6,)
        The residuals' thresholds.
    delta_ref : array_like (6,)
        The reference fault size of each actuator (SI).
    hi, lo : float
        An entry is 1 above ``hi`` thresholds, 0 below ``lo``, don't care between.
    """
    G = np.asarray(G, float)
    level = np.abs(G) * np.asarray(delta_ref, float)[None, :] / np.asarray(sigma, float)[:, None]
    table = np.full(G.shape, DONT_CARE, dtype=int)
    table[level > hi] = 1
    table[level < lo] = 0
    return table


def isolation_margins(G, sigma, delta_ref, names=ACTUATOR_NAMES) -> dict:
    """For every pair of actuators: how far apart their signatures are, in thresholds.

    ``margin(j, k) = max_i | |G_ij| Delta_j - |G_ik| Delta_k | / sigma_i``:
    the logic states see magnitudes, so a pair is separable when some residual
    is far above threshold for one fault and far below for the other.

    Parameters
    ----------
    G : array_like (6, 6)
        The DC signatures (:func:`dc_signatures`).
    sigma : array_like (6,)
        The residuals' thresholds.
    delta_ref : array_like (6,)
        The reference fault size of each actuator (SI).
    names : sequence of str
        The actuators' names, for the keys.
    """
    G = np.asarray(G, float)
    lv = np.abs(G) * np.asarray(delta_ref, float)[None, :] / np.asarray(sigma, float)[:, None]
    out = {}
    for j, k in itertools.combinations(range(G.shape[1]), 2):
        out[f"{names[j]}|{names[k]}"] = float(np.max(np.abs(lv[:, j] - lv[:, k])))
    return out


def table_to_text(table, names=ACTUATOR_NAMES) -> str:
    """A table as text, rows mu_<name>, columns <name>^f, x for don't care.

    Parameters
    ----------
    table : array_like (6, 6)
        The logic-state table.
    names : sequence of str
        The actuators' names.
    """
    short = [n.replace("aileron_", "a").replace("elevator_", "e").replace("right", "r").replace("left", "l")
             for n in names]
    head = "            " + " ".join(f"{s + '^f':>8}" for s in short)
    rows = [head]
    for i, n in enumerate(short):
        cells = " ".join(f"{('x' if v == DONT_CARE else str(v)):>8}" for v in table[i])
        rows.append(f"mu_{n:<8} {cells}")
    return "\n".join(rows)
