"""International Standard Atmosphere (troposphere), vectorised.

Example
-------
>>> round(float(isa_density(0.0)), 4)
1.225
"""

from __future__ import annotations

import numpy as np

__all__ = ["G0", "isa_density", "isa_temperature"]

G0 = 9.80665  # standard gravity, m/s^2
_T0, _P0, _LAPSE, _R = 288.15, 101325.0, 0.0065, 287.05287


def isa_temperature(altitude_m):
    """Temperature in K at geopotential altitude (m), valid below 11 km.

    Parameters
    ----------
    altitude_m : float or ndarray
        Geopotential altitude, m.
    """
    return _T0 - _LAPSE * np.asarray(altitude_m, dtype=float)


def isa_density(altitude_m):
    """Air density in kg/m^3 at geopotential altitude (m), valid below 11 km.

    Parameters
    ----------
    altitude_m : float or ndarray
        Geopotential altitude, m.
    """
    t = isa_temperature(altitude_m)
    p = _P0 * (t / _T0) ** (G0 / (_LAPSE * _R))
    return p / (_R * t)
