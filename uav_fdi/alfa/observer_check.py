"""Can the project's UIDFO run on the identified T-28 model with ALFA's sensors?

The identified linear model (:class:`~uav_fdi.alfa.identify.PlantModel`,
states V, roll, pitch, p, q, r) with the sensors of the September flights
(no airspeed: ``C`` keeps roll, pitch, p, q, r, so ``C != I``) and the
surfaces as unknown inputs (``G`` = the aileron, elevator and rudder columns
of ``B``; the two aileron columns are identical, so their mean is one input).
:func:`uidfo_check` runs :func:`uav_fdi.observers.design_uidfo` (SCB, existence
conditions, design) and reports what it found, including the reason when the
design is refused.

Example
-------
>>> import numpy as np
>>> out = uidfo_check(-np.eye(6), np.eye(6)[:, :5], rate_hz=10.0)
>>> out["rank_CG"], out["designed"]
(3, True)
"""

from __future__ import annotations

import numpy as np

from uav_fdi import defaults
from uav_fdi.errors import DesignError, UserInputError
from uav_fdi.observers import DiscreteUIDFO, design_uidfo, invariant_zeros_ab08nd

__all__ = ["uidfo_check", "run_uidfo", "SENSOR_ROWS"]

#: Measured states in the September flights (index into V, roll, pitch, p, q, r).
SENSOR_ROWS = (1, 2, 3, 4, 5)


def uidfo_check(A, B, *, sensor_rows=SENSOR_ROWS, bandwidth_rad_s=defaults.ALFA_UIDFO_BANDWIDTH_RAD_S,
                rate_hz=defaults.ALFA_RATE_HZ):
    """Existence conditions and, if they hold, a design; returns a JSON-able dict.

    Parameters
    ----------
    A : array_like
        State matrix (6, 6) of the plant model (:class:`~uav_fdi.alfa.identify.PlantModel`; states V, roll,
        pitch, p, q, r in m/s, rad, rad/s), SI per second.
    B : array_like
        Input matrix (6, 5), columns in the order of :data:`~uav_fdi.alfa.reader.ACTUATORS` (normalised
        commands): column 0 (throttle) is the known input, columns 1 + 2 (ailerons), 3 and 4 the unknown ones.
    sensor_rows : sequence of int
        Measured states (rows of the identity that form ``C``; default :data:`SENSOR_ROWS`).
    bandwidth_rad_s : float
        Bandwidth passed to :func:`~uav_fdi.observers.design_uidfo`, rad/s.
    rate_hz : float
        Rate of the discrete observer whose spectral radius is reported, Hz.
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    C = np.eye(A.shape[0])[list(sensor_rows)]
    G = np.column_stack([B[:, 1] + B[:, 2], B[:, 3], B[:, 4]])  # aileron (both), elevator, rudder
    B_known = B[:, [0]]
    out = {"states": ["airspeed", "roll", "pitch", "p", "q", "r"], "measured_rows": list(sensor_rows),
           "unknown_inputs": ["aileron (left + right)", "elevator", "rudder"], "known_inputs": ["throttle"],
           "A_eigenvalues": [[float(e.real), float(e.imag)] for e in np.linalg.eigvals(A)],
           "rank_G": int(np.linalg.matrix_rank(G)), "rank_CG": int(np.linalg.matrix_rank(C @ G)),
           "cond_CG": float(np.linalg.cond(C @ G))}
    try:
        z = invariant_zeros_ab08nd(A, G, C)["zeros"]
        out["invariant_zeros"] = [[float(v.real), float(v.imag)] for v in np.atleast_1d(z)]
    except Exception as exc:  # report, do not hide
        out["invariant_zeros"] = f"not computed: {exc}"
    try:
        d = design_uidfo(A, G, C, B_known, bandwidth_rad_s=bandwidth_rad_s)
        obs = DiscreteUIDFO(d, rate_hz)
        out.update(designed=True, error_eigenvalues=[[float(e.real), float(e.imag)] for e in d.error_eigenvalues],
                   H0=np.asarray(d.H0).tolist(), order=int(d.order),
                   discrete_spectral_radius=float(max(abs(np.linalg.eigvals(obs.Phi)))), reason=None)
        out["_design"] = d
    except (DesignError, UserInputError, np.linalg.LinAlgError) as exc:
        out.update(designed=False, reason=str(exc))
    return out


def run_uidfo(design, rec_x, u_throttle, rate_hz):
    """Surface estimates (K, 3: aileron sum, elevator, rudder) of the discrete UIDFO on one flight.

    ``rec_x`` are the measured states (K, 6: V, roll, pitch, p, q, r; V is not
    used), ``u_throttle`` the intended throttle (the known input).  Rows with a
    NaN restart the observer.

    Parameters
    ----------
    design
        UIDFO design from :func:`~uav_fdi.observers.design_uidfo` (``uidfo_check(...)["_design"]``).
    rec_x : ndarray
        Measured states (K, 6): V, m/s, roll, pitch, rad, and p, q, r, rad/s.
    u_throttle : array_like
        Intended throttle (K,), normalised 0..1.
    rate_hz : float
        Sample rate of ``rec_x``, Hz.
    """
    obs = DiscreteUIDFO(design, rate_hz)
    out = np.full((rec_x.shape[0], 3), np.nan)
    y = rec_x[:, list(SENSOR_ROWS)]
    for k in range(len(y)):
        if not (np.all(np.isfinite(y[k])) and np.isfinite(u_throttle[k])):
            obs.reset()
            continue
        out[k] = obs.step(y[k], [u_throttle[k]])
    return out
