"""Named flight modes of a linear model: short period, phugoid, roll, Dutch roll, spiral.

Each eigenvalue of A is assigned to the longitudinal or lateral set by the
weight of its (scaled) eigenvector on the longitudinal states (theta, V,
alpha, q) versus the lateral ones (phi, beta, p, r); the height state Z gives a
pure integrator that is reported as ``height`` (a real root; an oscillatory root whose eigenvector is mostly
height, the phugoid of a fast airframe, stays longitudinal).  Within each set the modes are
named by the classic ordering: the faster complex pair of the longitudinal set
is the short period, the slower the phugoid; the lateral complex pair is the
Dutch roll, the fastest lateral real root the roll subsidence, the slowest the
spiral.

:func:`named_modes` raises when a set does not have that pattern (a directionally unstable airframe's
Dutch roll splits into real roots, ...); :func:`try_named_modes` names what it can and says what it could
not (``uav-fdi trim`` reports it and still writes its trim file).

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

__all__ = ["named_modes", "try_named_modes", "mode_summary"]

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


def _check_A(A) -> np.ndarray:
    A = np.asarray(A, dtype=float)
    if A.shape != (9, 9):
        raise UserInputError(f"A: expected 9x9, got {A.shape}")
    if not np.all(np.isfinite(A)):
        raise UserInputError("A: holds non-finite entries; linearise about a converged trim")
    return A


def _fmt(eigs) -> str:
    return "[" + ", ".join(f"{e.real:.4g}{e.imag:+.4g}j" if abs(e.imag) > 1e-9 else f"{e.real:.4g}"
                           for e in sorted(eigs, key=lambda e: (e.real, e.imag))) + "]"


def try_named_modes(A) -> tuple[dict, list]:
    """Name the modes of the 9x9 A that can be named; say which could not.

    Parameters
    ----------
    A : array_like (9, 9)
        The state matrix.

    Returns
    -------
    modes : dict
        As :func:`named_modes`, with only the modes that could be named (``height`` always).
    unnamed : list of str
        One sentence per set of modes that could not be named, with its eigenvalues, e.g.
        ``"could not name the lateral modes (eigenvalues [-12.1, -0.8, 0.05, 0.3])"``; empty when all were.

    Raises
    ------
    UserInputError
        If A is not 9x9 or not finite.

    Example
    -------
    >>> A = -np.eye(9)  # no oscillation anywhere: neither set has its pattern
    >>> modes, unnamed = try_named_modes(A)
    >>> sorted(modes), len(unnamed)
    (['height'], 2)
    """
    A = _check_A(A)
    w, V = np.linalg.eig(A)
    Vs = V / _SCALE[:, None]
    lon, lat, height = [], [], []
    for k in range(9):
        v = np.abs(Vs[:, k]) ** 2
        total = v.sum()
        if v[8] / total > 0.9 and abs(w[k].imag) <= 1e-9:
            height.append(w[k])
        elif v[_LON].sum() >= v[_LAT].sum():
            lon.append(w[k])
        else:
            lat.append(w[k])
    lon_c = sorted([e for e in lon if e.imag > 1e-9], key=abs)
    lon_r = [e for e in lon if abs(e.imag) <= 1e-9]
    lat_c = [e for e in lat if e.imag > 1e-9]
    lat_r = sorted([e.real for e in lat if abs(e.imag) <= 1e-9], key=abs)
    modes, unnamed = {}, []
    if len(lon_c) == 2:
        modes["phugoid"] = mode_summary([lon_c[0], np.conj(lon_c[0])])
        modes["short_period"] = mode_summary([lon_c[1], np.conj(lon_c[1])])
    elif len(lon_c) == 1 and len(lon_r) >= 2:
        # overdamped short period: two fast real roots
        r = sorted(lon_r, key=lambda e: abs(e))
        modes["phugoid"] = mode_summary([lon_c[0], np.conj(lon_c[0])])
        modes["short_period"] = mode_summary(np.array(r[-2:]))
    else:
        unnamed.append(f"could not name the longitudinal modes (eigenvalues {_fmt(lon)})")
    if len(lat_c) == 1 and len(lat_r) >= 2:
        modes["dutch_roll"] = mode_summary([lat_c[0], np.conj(lat_c[0])])
        modes["spiral"] = mode_summary(np.array([lat_r[0]]))
        modes["roll"] = mode_summary(np.array([lat_r[-1]]))
    else:
        unnamed.append(f"could not name the lateral modes (eigenvalues {_fmt(lat)})")
    modes["height"] = mode_summary(np.array(height or [0.0]))
    return modes, unnamed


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
        where an oscillatory Dutch roll is expected); :func:`try_named_modes` does not raise for that.
    """
    modes, unnamed = try_named_modes(A)
    if unnamed:
        raise UserInputError("A: " + "; ".join(t.replace("could not name", "cannot identify") for t in unnamed))
    return modes
