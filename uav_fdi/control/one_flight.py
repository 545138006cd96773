"""The autopilot's step for one flight, in plain floats: what :meth:`Autopilot.update` and
:meth:`MeasurementFilter.step` compute when there is no batch axis.

Why.  For one flight every array in the autopilot's step holds 2 to 9
numbers, and each numpy call costs about 1-3 us, nearly all of it call
overhead: about a hundred of them made the update 106-144 us, a fifth of a
JSBSim flight step (``docs/speed.md``).  The same arithmetic on Python
floats, with the matrices kept as tuples of rows, costs a fraction of that.

The arithmetic follows the array code line by line and in the same order;
only the matrix-vector products may be summed in another order than numpy's
(BLAS), so the two agree to rounding, not bit for bit.
``tests/test_one_flight.py`` flies both side by side for thousands of steps.
:class:`~uav_fdi.control.autopilot.Autopilot` takes this path for one flight
on its gain schedule (no reconfigured law) with the measurement filter and the
vane's angle of attack fed back, the defaults; every other case keeps the
array code.

Example
-------
>>> rows = ((1.0, 2.0), (3.0, 4.0))
>>> mv(rows, [1.0, 1.0])
[3.0, 7.0]
"""

from __future__ import annotations

import math
from operator import mul

import numpy as np

from uav_fdi.control.measurement_filter import FilterModel, climb_terms, kinematic_terms

__all__ = ["mv", "rows_of", "filter_floats", "filter_step", "prefilter_step"]


def rows_of(M) -> tuple:
    """A matrix as a tuple of rows of Python floats (a vector as a tuple of floats)."""
    a = np.asarray(M, float)
    return tuple(map(tuple, a.tolist())) if a.ndim == 2 else tuple(a.tolist())


def mv(rows, v) -> list:
    """``M @ v`` on floats: ``rows`` from :func:`rows_of`, ``v`` a sequence of floats."""
    return [sum(map(mul, r, v)) for r in rows]


def filter_floats(model: FilterModel, dt: float) -> tuple:
    """The model's data as floats, made once per model and step:
    ``(x0, u0, f0, A_aero, B_z, A_zz, L, Phi, Gam)`` (``L`` the gains' diagonal)."""
    cache = model.__dict__.setdefault("_floats", {})
    out = cache.get(dt)
    if out is None:
        Phi, Gam = model.zoh(dt)
        out = cache[dt] = (rows_of(model.x0), rows_of(model.u0), rows_of(model.f0), rows_of(model.A_aero),
                           rows_of(model.B_z), rows_of(model.A_zz), tuple(np.diag(model.L).tolist()),
                           rows_of(Phi), rows_of(Gam))
    return out


def filter_step(flt, y: list, u: list, model: FilterModel) -> None:
    """:meth:`MeasurementFilter.step` for one flight: ``y`` (9 floats) at ``t_k``, ``u`` (6 floats) held.

    ``flt`` is the :class:`~uav_fdi.control.measurement_filter.MeasurementFilter`; its ``z`` and ``hz``
    are read and replaced by new arrays.
    """
    x0, u0, f0, A_aero, B_z, A_zz, L, Phi, Gam = filter_floats(model, flt.dt)
    z = flt.z.tolist()
    hz = flt.hz.tolist()
    x = y.copy()  # estimate(y): filtered attitude and air data, filtered height, measured rates
    x[0:5] = z
    x[8] = -hz[0]
    du = [a - b for a, b in zip(u, u0)]
    bu = mv(B_z, du)
    xdot = _derivative(x, x0, f0, A_aero, bu)
    # z' = xdot + L (y - z) = F z + w,  F = A_zz - L,  w = xdot - A_zz z + L y (held over the step)
    w = [a - b + c * d for a, b, c, d in zip(xdot, mv(A_zz, z), L, y)]
    xa = y.copy()  # raw air data, filtered attitude
    xa[0:2] = z[0:2]
    _, grad = climb_terms(*xa[:5], math)
    acc = sum(map(mul, grad, _derivative(xa, x0, f0, A_aero, bu)))
    h_m = -y[8]
    k1, k2, k3 = flt.k_h_floats
    drive = (k1 * h_m, k2 * h_m + acc, k3 * h_m)
    flt.hz = np.array([a + b for a, b in zip(mv(flt.Phi_h_rows, hz), mv(flt.Gam_h_rows, drive))])
    flt.z = np.array([a + b for a, b in zip(mv(Phi, z), mv(Gam, w))])


def _derivative(x, x0, f0, A_aero, bu) -> list:
    # FilterModel.derivative: kinematics(x) - f0 + A_aero (x - x0) + B_z (u - u0)
    dx = [a - b for a, b in zip(x, x0)]
    kin = kinematic_terms(*x[:8], math)
    return [k - f + a + b for k, f, a, b in zip(kin, f0, mv(A_aero, dx), bu)]


def prefilter_step(pf, targets: list) -> list:
    """:meth:`ReferenceFilter.step` for one flight; returns the new state as ``[[value, rate], ...]``."""
    out = []
    for (a, b), (s0, s1), t in zip(pf.floats, pf.state.tolist(), targets):
        out.append([a[0] * s0 + a[1] * s1 + b[0] * t, a[2] * s0 + a[3] * s1 + b[1] * t])
    pf.state = np.array(out)
    return out
