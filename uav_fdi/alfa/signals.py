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

from uav_fdi.alfa.reader import FlightRecord, air_velocity

__all__ = ["LP_TAU_S", "lowpass", "cached", "logged_commands_f", "filtered_derivative", "flight_signals", "airborne_mask",
           "path_specific_force", "ned_to_body", "fault_free_time"]

#: Time constant of the common low-pass, s (the servo outputs are logged at 3 Hz).
LP_TAU_S = 0.5


def lowpass(x, dt, tau=LP_TAU_S):
    """Causal first-order low-pass of the columns of x (restarts after NaN rows).

    Parameters
    ----------
    x : array_like
        Samples, (K,) or (K, m), any unit (kept).  A row with a NaN is NaN in the output, and the filter
        restarts at the next finite row from that row's value.
    dt : float
        Sample interval, s.
    tau : float
        Time constant, s (default :data:`LP_TAU_S`).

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
    """``d/dt x_f = (x - x_f) / tau`` (exact for the first-order filter).

    Parameters
    ----------
    x : array_like
        The raw signal, any unit (the result is that unit per second).
    x_f : array_like
        Its low-pass (:func:`lowpass` with the same ``tau``), same shape and unit.
    tau : float
        The filter's time constant, s (default :data:`LP_TAU_S`).
    """
    return (np.asarray(x, float) - np.asarray(x_f, float)) / tau


def airborne_mask(rec: FlightRecord, settle_s: float = 5.0):
    """Samples in flight (ground speed > 9 m/s, height > 8 m) after the filters settled.

    Parameters
    ----------
    rec : FlightRecord
        The flight (its NED ground velocity, m/s, height above home, m, and time ``t_s``).
    settle_s : float
        Samples before this time from the record start are left out, s.
    """
    gs = np.linalg.norm(rec.vel_ned_mps[:, :2], axis=1)
    ok = np.isfinite(gs) & (gs > 9.0) & np.isfinite(rec.height_m) & (rec.height_m > 8.0)
    ok &= rec.t_s >= settle_s
    return ok


def fault_free_time(rec: FlightRecord):
    """Samples not known to be faulty: all, minus the tail of a mislabelled flight (``rec.unlabelled_from_s``).

    Parameters
    ----------
    rec : FlightRecord
        The flight (its time ``t_s`` and ``unlabelled_from_s``, s from the record start, or None).
    """
    if rec.unlabelled_from_s is None:
        return np.ones(len(rec.t_s), dtype=bool)
    return rec.t_s < rec.unlabelled_from_s


def ned_to_body(v_ned, euler):
    """Rotate NED vectors (K, 3) into body FRD axes with the roll, pitch, yaw angles (K, 3), rad.

    Parameters
    ----------
    v_ned : array_like
        Vectors in NED axes (K, 3), any unit (kept).
    euler : array_like
        Roll, pitch and yaw (K, 3) of the body axes (yaw-pitch-roll sequence), rad.

    Example
    -------
    >>> ned_to_body(np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 0.0, np.pi / 2]])).round(12).tolist()
    [[0.0, -1.0, 0.0]]
    """
    phi, th, psi = np.asarray(euler, float).T
    n, e, d = np.asarray(v_ned, float).T
    x1, y1 = np.cos(psi) * n + np.sin(psi) * e, -np.sin(psi) * n + np.cos(psi) * e
    x2, z2 = np.cos(th) * x1 - np.sin(th) * d, np.sin(th) * x1 + np.cos(th) * d
    y3, z3 = np.cos(phi) * y1 + np.sin(phi) * z2, -np.sin(phi) * y1 + np.cos(phi) * z2
    return np.column_stack([x2, y3, z3])


def path_specific_force(rec: FlightRecord):
    """The IMU's specific force along the air path, m/s^2: ``f . v_air / |v_air|`` in body axes.

    The air velocity is the GPS ground velocity plus the wind estimate
    (:func:`~uav_fdi.alfa.reader.air_velocity`), rotated into body axes with the
    measured attitude.  Kinematically ``f . u = V' + g sin(gamma)``: thrust minus
    drag per unit mass, ``(T - D)/m``, measured by the accelerometer instead of
    the GPS and airspeed (so it does not return to zero in a steady glide, as
    the body-x specific force does).

    Parameters
    ----------
    rec : FlightRecord
        The flight (its NED ground velocity and wind, m/s, attitude, rad, and accelerometer, m/s^2).
    """
    va = ned_to_body(air_velocity(rec.vel_ned_mps, rec.wind_ned_mps), rec.euler_rad)
    speed = np.linalg.norm(va, axis=1)
    u = va / np.where(speed > 1.0, speed, np.nan)[:, None]
    return np.sum(rec.accel_mps2 * u, axis=1)


_CACHE: dict = {}


def cached(rec: FlightRecord, key: str, fn):
    """Memoise a per-flight computation that depends only on the record (not on any model).

    Parameters
    ----------
    rec : FlightRecord
        The flight; the cache is keyed on its identity, ``name`` and ``start_ns``.
    key : str
        Name of the computation (distinct per computation and per setting it depends on).
    fn : callable
        Computes the value, no arguments; called only when ``(rec, key)`` is not cached yet.
    """
    k = (id(rec), rec.name, rec.start_ns, key)
    if k not in _CACHE:
        if len(_CACHE) > 2000:
            _CACHE.clear()
        _CACHE[k] = (rec, fn())  # keep rec alive so its id is not reused
    return _CACHE[k][1]


def flight_signals(rec: FlightRecord, tau=LP_TAU_S):
    """Cached :func:`_flight_signals`.

    Parameters
    ----------
    rec : FlightRecord
        The flight (its measured states, references, velocity and accelerometer; no logged output).
    tau : float
        Time constant of the low-pass, s (default :data:`LP_TAU_S`).
    """
    return cached(rec, f"signals{tau}", lambda: _flight_signals(rec, tau))


def _flight_signals(rec: FlightRecord, tau=LP_TAU_S):
    """The measured states, references and accelerations, raw and filtered.

    Returns a dict of arrays (K rows): ``x`` (V, phi, theta, p, q, r), ``x_f``,
    ``xdot_f`` (derivative of x_f), ``acc`` and ``acc_f`` (specific force FRD),
    ``ref`` (phi_cmd, theta_cmd, V_cmd), ``ref_f``, ``climb_f`` (filtered
    climb rate from the GPS velocity) and ``fpath_f`` (filtered
    :func:`path_specific_force`).  Reads no logged output.
    """
    dt = 1.0 / rec.rate_hz
    x = np.column_stack([rec.airspeed_mps, rec.euler_rad[:, 0], rec.euler_rad[:, 1], rec.omega_radps])
    ref = np.column_stack([rec.euler_cmd_rad[:, 0], rec.euler_cmd_rad[:, 1], rec.airspeed_cmd_mps])
    x_f = lowpass(x, dt, tau)
    acc_f = lowpass(rec.accel_mps2, dt, tau)
    climb = -rec.vel_ned_mps[:, 2]
    return {"x": x, "x_f": x_f, "xdot_f": filtered_derivative(x, x_f, tau), "acc": rec.accel_mps2,
            "climb_f": lowpass(climb, dt, tau), "fpath_f": lowpass(path_specific_force(rec), dt, tau),
            "acc_f": acc_f, "ref": ref, "ref_f": lowpass(ref, dt, tau)}


def logged_commands_f(rec: FlightRecord):
    """Filtered logged servo outputs (K, 5) (identification only: reads rc-out).

    Parameters
    ----------
    rec : FlightRecord
        The flight, read with its outputs (``pwm_us``, µs; normalised by
        :func:`~uav_fdi.alfa.reader.pwm_to_unit`, throttle 0..1, surfaces -1..1).
    """
    return cached(rec, "logged_commands_f", lambda: lowpass(rec.commands(), 1.0 / rec.rate_hz))
