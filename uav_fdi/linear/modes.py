"""Named flight modes of a linear model: short period, phugoid, roll, Dutch roll, spiral.

Each eigenvalue of A is assigned to the longitudinal or lateral set by the
weight of its (scaled) eigenvector on the longitudinal states (theta, V,
alpha, q) versus the lateral ones (phi, beta, p, r); the height state Z gives a
pure integrator that is reported as ``height``.  Within each set the modes are
named by the classic ordering: the faster complex pair of the longitudinal set
is the short period, the slower the phugoid; the lateral complex pair is the
Dutch roll, the fastest lateral real root the roll subsidence, the slowest the
spiral.

Example
-------
>>> import numpy as np
>>> from uav_fdi.dynamics.builtin import BuiltinBackend
>>> from uav_fdi.linear.trim import trim
>>> from uav_fdi.linear.linearize import linearize
>>> plant = BuiltinBackend("aerosonde")
>>> modes = named_modes(linearize(plant, trim(plant, 25.0, 100.0)).A)
>>> sorted(modes)
['dutch_roll', 'height', 'phugoid', 'roll', 'short_period', 'spiral']
"""

from __future__ import annotations

import numpy as np

from uav_fdi.errors import UserInputError

__all__ = ["named_modes", "mode_summary"]

_LON = [1, 2, 3, 6]  # theta, V, alpha, q
_LAT = [0, 4, 5, 7]  # phi, beta, p, r
# per-state scale that makes eigenvector entries comparable (rad ~ 0.1, V ~ 1 m/s)
_SCALE = np.array([0.1, 0.1, 1.0, 0.1, 0.1, 0.1, 0.1, 0.1, 1.0])


def mode_summary(eigs) -> dict:
    """Eigenvalue(s), natural frequency (rad/s) and damping ratio of one mode.

    Parameters
    ----------
    eigs : array_like
        The eigenvalue, or the complex pair, of one mode.
    """
    eigs = np.atleast_1d(eigs)
    lam = eigs[np.argmax(eigs.imag)] if np.iscomplexobj(eigs) else eigs[0]
    wn = float(abs(lam))
    zeta = float(-lam.real / wn) if wn > 0 else 1.0
    out = []
    for e in eigs:
        e = complex(e)
        out.append([e.real, e.imag])
    return {"eigenvalues": out, "natural_frequency_rad_s": wn, "damping": zeta,
            "time_constant_s": float(-1.0 / lam.real) if lam.real != 0 else float("inf")}


def named_modes(A) -> dict:
    """Classify the eigenvalues of the 9x9 A into the named modes.

    Parameters
    ----------
    A : array_like (9, 9)
        The state matrix.

    Raises
    ------
    UserInputError
        If A is not 9x9 or the modes cannot be identified (e.g. a real pair
        where an oscillatory short period is expected).
    """
    A = np.asarray(A, dtype=float)
    if A.shape != (9, 9):
        raise UserInputError(f"A: expected 9x9, got {A.shape}")
    w, V = np.linalg.eig(A)
    Vs = V / _SCALE[:, None]
    lon, lat, height = [], [], []
    for k in range(9):
        v = np.abs(Vs[:, k]) ** 2
        total = v.sum()
        if v[8] / total > 0.9:
            height.append(w[k])
        elif v[_LON].sum() >= v[_LAT].sum():
            lon.append(w[k])
        else:
            lat.append(w[k])
    lon_c = sorted([e for e in lon if e.imag > 1e-9], key=abs)
    lon_r = [e for e in lon if abs(e.imag) <= 1e-9]
    lat_c = [e for e in lat if e.imag > 1e-9]
    lat_r = sorted([e.real for e in lat if abs(e.imag) <= 1e-9], key=abs)
    modes = {}
    if len(lon_c) == 2:
        modes["phugoid"] = mode_summary([lon_c[0], np.conj(lon_c[0])])
        modes["short_period"] = mode_summary([lon_c[1], np.conj(lon_c[1])])
    elif len(lon_c) == 1 and len(lon_r) >= 2:
        # overdamped short period: two fast real roots
        r = sorted(lon_r, key=lambda e: abs(e))
        modes["phugoid"] = mode_summary([lon_c[0], np.conj(lon_c[0])])
        modes["short_period"] = mode_summary(np.array(r[-2:]))
    else:
        raise UserInputError(f"A: cannot identify the longitudinal modes from eigenvalues {np.round(lon, 4)}")
    if len(lat_c) != 1 or len(lat_r) < 2:
        raise UserInputError(f"A: cannot identify the lateral modes from eigenvalues {np.round(lat, 4)}")
    modes["dutch_roll"] = mode_summary([lat_c[0], np.conj(lat_c[0])])
    modes["spiral"] = mode_summary(np.array([lat_r[0]]))
    modes["roll"] = mode_summary(np.array([lat_r[-1]]))
    modes["height"] = mode_summary(np.array(height or [0.0]))
    return modes
