"""Causal signal conditioning shared by the identification and the evaluation.

Every signal is passed through the same first-order low-pass
``x_f' = (x - x_f) / tau`` discretised exactly (``a = exp(-h / tau)``, zero-order
hold on x).  Its derivative is then known without differencing:
``d/dt x_f = (x - x_f) / tau``.  A linear model ``x' = A x + B u + c`` holds for
the filtered signals too (the filter commutes with it), so identification and
residuals use ``(x - x_f)/tau = A x_f + B u_f + c`` on the causally filtered
data, and the evaluation never looks ahead.

Example
-------
>>> import numpy as np
>>> y = lowpass(np.ones((50, 1)), 0.1, 0.5)
>>> round(float(y[-1, 0]), 6)
1.0
"""

from __future__ import annotations

import numpy as np

from uav_fdi.alfa.reader import FlightRecord

__all__ = ["LP_TAU_S", "lowpass", "cached", "logged_commands_f", "filtered_derivative", "flight_signals", "airborne_mask"]

#: Time constant of the common low-pass, s (the servo outputs are logged at 3 Hz).
LP_TAU_S = 0.5


def lowpass(x, dt, tau=LP_TAU_S):
    """Causal first-order low-pass of the columns of x (restarts after NaN rows).

    Example
    -------
    >>> float(lowpass(np.array([[0.0], [1.0]]), 0.1, 0.1)[1, 0])  # 1 - exp(-1)
    0.6321205588285577
    """
    from scipy.signal import lfilter

    x = np.asarray(x, dtype=float)
    one_d = x.ndim == 1
    X = x[:, None] if one_d else x
    a = np.exp(-dt / tau)
    out = np.full_like(X, np.nan)
    good = np.all(np.isfinite(X), axis=1)
    # contiguous runs of finite rows; each starts at its first value
    edges = np.flatnonzero(np.diff(np.concatenate([[0], good.astype(int), [0]])))
    for k0, k1 in zip(edges[::2], edges[1::2]):
        seg = X[k0:k1]
        out[k0:k1], _ = lfilter([1.0 - a], [1.0, -a], seg, axis=0, zi=a * seg[:1])
    return out[:, 0] if one_d else out


def filtered_derivative(x, x_f, tau=LP_TAU_S):
    """``d/dt x_f = (x - x_f) / tau`` (exact for the first-order filter)."""
    return (np.asarray(x, float) - np.asarray(x_f, float)) / tau


def airborne_mask(rec: FlightRecord, settle_s: float = 5.0):
    """Samples in flight (ground speed > 9 m/s, height > 8 m) after the filters settled."""
    gs = np.linalg.norm(rec.vel_ned_mps[:, :2], axis=1)
    ok = np.isfinite(gs) & (gs > 9.0) & np.isfinite(rec.height_m) & (rec.height_m > 8.0)
    ok &= rec.t_s >= settle_s
    return ok


_CACHE: dict = {}


def cached(rec: FlightRecord, key: str, fn):
    """Memoise a per-flight computation that depends only on the record (not on any model)."""
    k = (id(rec), rec.name, rec.start_ns, key)
    if k not in _CACHE:
        if len(_CACHE) > 2000:
            _CACHE.clear()
        _CACHE[k] = (rec, fn())  # keep rec alive so its id is not reused
    return _CACHE[k][1]


def flight_signals(rec: FlightRecord, tau=LP_TAU_S):
    """Cached :func:`_flight_signals`."""
    return cached(rec, f"signals{tau}", lambda: _flight_signals(rec, tau))


def _flight_signals(rec: FlightRecord, tau=LP_TAU_S):
    """The measured states, references and accelerations, raw and filtered.

    Returns a dict of arrays (K rows): ``x`` (V, phi, theta, p, q, r), ``x_f``,
    ``xdot_f`` (derivative of x_f), ``acc`` and ``acc_f`` (specific force FRD),
    ``ref`` (phi_cmd, theta_cmd, V_cmd), ``ref_f`` and ``climb_f`` (filtered
    climb rate from the GPS velocity).  Reads no logged output.
    """
    dt = 1.0 / rec.rate_hz
    x = np.column_stack([rec.airspeed_mps, rec.euler_rad[:, 0], rec.euler_rad[:, 1], rec.omega_radps])
    ref = np.column_stack([rec.euler_cmd_rad[:, 0], rec.euler_cmd_rad[:, 1], rec.airspeed_cmd_mps])
    x_f = lowpass(x, dt, tau)
    acc_f = lowpass(rec.accel_mps2, dt, tau)
    climb = -rec.vel_ned_mps[:, 2]
    return {"x": x, "x_f": x_f, "xdot_f": filtered_derivative(x, x_f, tau), "acc": rec.accel_mps2,
            "climb_f": lowpass(climb, dt, tau),
            "acc_f": acc_f, "ref": ref, "ref_f": lowpass(ref, dt, tau)}


def logged_commands_f(rec: FlightRecord):
    """Filtered logged servo outputs (K, 5) (identification only: reads rc-out)."""
    return cached(rec, "logged_commands_f", lambda: lowpass(rec.commands(), 1.0 / rec.rate_hz))
