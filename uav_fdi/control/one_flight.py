"""The autopilot's step for one flight: what :meth:`Autopilot.update` and :meth:`MeasurementFilter.step`
compute when there is no batch axis, with a few products instead of about a hundred numpy calls.

Why.  For one flight every array in the autopilot's step holds 2 to 9
numbers, and each numpy call costs about 1-3 us, nearly all of it call
overhead: about a hundred of them made the update 106-144 us, a fifth of a
JSBSim flight step (``docs/speed.md``).  Here the linear parts are each one
matrix product, made once per scheduled model (the law:
:meth:`Autopilot._law_at`; the filter: :func:`filter_matrix`), and the rest
(the kinematics, the climb-rate gradient, the saturation and the anti-windup
flags) is Python floats with :mod:`math`.

The products sum the same terms in another order, so the float step agrees
with the array code to rounding, not bit for bit: ``tests/test_one_flight.py``
flies both side by side for thousands of steps.
:class:`~uav_fdi.control.autopilot.Autopilot` takes this path for one flight
on its gain schedule (no reconfigured law) with the measurement filter and the
vane's angle of attack fed back, the defaults; every other case, and every
batch, runs the array code.

Example
-------
>>> from uav_fdi.control.measurement_filter import MeasurementFilter
>>> from uav_fdi.control.autopilot import Autopilot
>>> ap = Autopilot.from_trim_files("builtin")
>>> filter_matrix(ap.points[1].filter_model, ap.dt, MeasurementFilter(ap.dt)).shape
(13, 29)
"""

from __future__ import annotations

import math
from operator import mul

import numpy as np

from uav_fdi.control.measurement_filter import FilterModel, climb_terms, kinematic_terms

__all__ = ["filter_matrix", "filter_step", "prefilter_step"]


# the filter step's linear part as one product of the vector
# q = [z (5), y (9), hz (3), u (6), kinematics(x) (5), 1]
_Q_Z, _Q_Y, _Q_H, _Q_U, _Q_K, _Q_1 = 0, 5, 14, 17, 23, 28
_Q_LEN = 29


def filter_matrix(model: FilterModel, dt: float, flt) -> np.ndarray:
    """The linear part of :meth:`MeasurementFilter.step` as one (13, 29) matrix, made once per model, step
    and height filter.

    Rows: the next ``z`` (5); the next ``hz`` without the acceleration term (3); the model derivative at
    the raw air data without its kinematics, ``A_aero (xa - x0) + B_z (u - u0) - f0`` (5).  Columns: ``q``.

    Parameters
    ----------
    model : FilterModel
        The filter's linear data at the trim.
    dt : float
        Step, s.
    flt : MeasurementFilter
        The filter (its height filter's gains).
    """
    return _filter_data(model, dt, flt)[0]


def _filter_data(model: FilterModel, dt: float, flt) -> tuple:
    """(:func:`filter_matrix`, the height filter's acceleration column as floats), cached on the model."""
    cache = model.__dict__.setdefault("_one_flight", {})
    key = (float(dt), flt.height_rad_s)
    data = cache.get(key)
    if data is not None:
        return data
    Phi, Gam = model.zoh(dt)
    n = _Q_LEN

    def sel(cols):  # selection matrix: row i picks q[cols[i]]
        S = np.zeros((len(cols), n))
        S[np.arange(len(cols)), list(cols)] = 1.0
        return S

    one = np.zeros(n)
    one[_Q_1] = 1.0
    S_z = sel(range(_Q_Z, _Q_Z + 5))
    S_x = sel([*range(_Q_Z, _Q_Z + 5), _Q_Y + 5, _Q_Y + 6, _Q_Y + 7, _Q_H])  # the estimate: x8 = -h
    S_x[8] = -S_x[8]
    S_xa = sel([_Q_Z, _Q_Z + 1, *range(_Q_Y + 2, _Q_Y + 9)])  # filtered attitude, raw air data and height
    S_u = sel(range(_Q_U, _Q_U + 6))
    S_k = sel(range(_Q_K, _Q_K + 5))
    S_yz = sel(range(_Q_Y, _Q_Y + 5))
    S_h = sel(range(_Q_H, _Q_H + 3))
    inputs = model.B_z @ (S_u - np.outer(model.u0, one)) - np.outer(model.f0, one)
    xdot = S_k + model.A_aero @ (S_x - np.outer(model.x0, one)) + inputs
    w = xdot - model.A_zz @ S_z + model.L @ S_yz
    M_z = Phi @ S_z + Gam @ w
    h_m = np.zeros(n)
    h_m[_Q_Y + 8] = -1.0  # the baro height
    M_h = flt._Phi_h @ S_h + flt._Gam_h @ np.outer(flt.k_h, h_m)
    D = model.A_aero @ (S_xa - np.outer(model.x0, one)) + inputs
    data = cache[key] = (np.vstack([M_z, M_h, D]), tuple(flt._Gam_h[:, 1].tolist()))
    return data


def filter_step(flt, y: list, u: list, model: FilterModel) -> None:
    """:meth:`MeasurementFilter.step` for one flight: ``y`` (9 floats) at ``t_k``, ``u`` (6 floats) held.

    ``flt`` is the :class:`~uav_fdi.control.measurement_filter.MeasurementFilter`; its ``z`` and ``hz``
    are read and replaced by new arrays.  The linear part is one product (:func:`filter_matrix`); the
    kinematics, the climb-rate gradient and the acceleration they give are computed on floats.

    Parameters
    ----------
    flt : MeasurementFilter
        The filter, stepped in place.
    y : list of float
        The nine measurements at ``t_k``.
    u : list of float
        The six inputs held over the step.
    model : FilterModel
        The filter's linear data at the trim.
    """
    M, g1 = _filter_data(model, flt.dt, flt)
    z, hz = flt.z.tolist(), flt.hz.tolist()
    kin = kinematic_terms(*z, y[5], y[6], y[7], math)  # at the estimate: filtered attitude and air data
    o = (M @ np.array(z + y + hz + u + kin + [1.0])).tolist()
    # height: inertial vertical acceleration = d/dt of the kinematic climb rate along the model derivative at
    # the raw air data and the filtered attitude (in a gust the wind terms cancel)
    xa = [z[0], z[1], *y[2:8]]
    _, grad = climb_terms(*xa[:5], math)
    acc = sum(map(mul, grad, [a + b for a, b in zip(kinematic_terms(*xa, math), o[8:13])]))
    flt.z = np.array(o[0:5])
    flt.hz = np.array([o[5] + g1[0] * acc, o[6] + g1[1] * acc, o[7] + g1[2] * acc])


def prefilter_step(pf, targets: list) -> list:
    """:meth:`ReferenceFilter.step` for one flight; returns the new state as ``[[value, rate], ...]``.

    Parameters
    ----------
    pf : ReferenceFilter
        The prefilter, stepped in place.
    targets : list of float
        The references of its channels.
    """
    out = []
    for (a, b), (s0, s1), t in zip(pf.floats, pf.state.tolist(), targets):
        out.append([a[0] * s0 + a[1] * s1 + b[0] * t, a[2] * s0 + a[3] * s1 + b[1] * t])
    pf.state = np.array(out)
    return out
