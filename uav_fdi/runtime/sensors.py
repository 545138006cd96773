"""Sensor model: the nine-state X measured with white noise, biases, sample-and-hold.

``y = x + bias + sigma * n``, ``n ~ N(0, I)`` drawn from a seeded
:class:`numpy.random.Generator` at the sensor sample rate and held between
samples.  Standard deviations (SI; the table in ``docs/sensors.md``):

=========  ==========  =================================================
state      sigma       source
=========  ==========  =================================================
phi        0.2 deg     attitude estimate of a MEMS AHRS / EKF (e.g. ArduPilot
theta      0.2 deg     EKF, VectorNav VN-100 class: 0.1-0.5 deg RMS pitch/roll);
                       white-noise part, taken mid-range
V          0.2 m/s     pitot-static differential pressure: Beard & McLain's
                       sigma = 2 Pa gives 2 / (rho V) = 0.07 m/s at 25 m/s; 0.2
                       allows for the MS4525DO-class sensor and installation
alpha      0.5 deg     air-data vanes / multi-hole probes on small UAVs
beta       0.5 deg     (potentiometer vane resolution and flow noise; assumed)
p, q, r    0.13 deg/s  MEMS rate gyro, Beard & McLain, *Small Unmanned
                       Aircraft* (2012), sec. 7.5 (sigma_gyro = 0.13 deg/s)
Z          0.5 m       barometric height: Beard & McLain sigma = 10 Pa is
                       0.85 m; MS5611 datasheet 0.012 mbar RMS is 0.1 m;
                       0.5 m taken between the two
=========  ==========  =================================================

Biases are optional (zero by default): give them per state, or draw them
once per flight from ``N(0, bias_sigma^2)``.

Batches: with ``seed`` a sequence of ``N`` seeds or Generators, one
:class:`Sensors` measures ``N`` flights (``x`` of shape (N, 9)); ``noise`` may
then be one flag per flight and ``bias`` one row per flight.  Each flight
draws from its own generator exactly what a one-flight :class:`Sensors` with
that generator draws (:class:`~uav_fdi.batching.NormalStreams`).  The sample
rate is common to the batch.

Example
-------
>>> s = Sensors(noise=True, rate_hz=100.0, dt=0.01, seed=1)
>>> s.measure(np.zeros(9), 0.0).shape
(9,)
"""

from __future__ import annotations

import math

import numpy as np

from uav_fdi import defaults
from uav_fdi.batching import NormalStreams
from uav_fdi.dynamics.interface import STATE_NAMES
from uav_fdi.errors import UserInputError

__all__ = ["Sensors", "Accelerometer", "GpsAltimeter", "NOISE_SIGMA", "NOISE_SIGMA_USER", "ACCEL_SIGMA_MPS2",
           "GPS_RATE_HZ", "GPS_HEIGHT_SIGMA_M", "GPS_HEIGHT_WANDER_M", "GPS_HEIGHT_WANDER_S", "noise_table"]

_D = math.pi / 180.0
#: Default white-noise standard deviations of X, SI (rad, m/s, rad/s, m).
NOISE_SIGMA = np.array([0.2 * _D, 0.2 * _D, 0.2, 0.5 * _D, 0.5 * _D, 0.13 * _D, 0.13 * _D, 0.13 * _D, 0.5])
#: GPS height: sample rate (Hz), white noise (m), and a slowly wandering error, a first-order Gauss-Markov process of
#: this standard deviation (m) and time constant (s).  A u-blox M8/M9-class receiver: about 2.5 m CEP horizontal,
#: vertical about twice that, most of it slow (satellite geometry, ionosphere); Beard & McLain (2012, sec. 7.5)
#: model the GPS error as Gauss-Markov with a time constant of 1100 s; assumed values.
GPS_RATE_HZ = 5.0
GPS_HEIGHT_SIGMA_M = 0.7
GPS_HEIGHT_WANDER_M = 2.0
GPS_HEIGHT_WANDER_S = 100.0
#: White-noise standard deviation of a MEMS accelerometer axis, m/s^2 (Beard & McLain 2012, sec. 7.2: 0.0025 g).
ACCEL_SIGMA_MPS2 = 0.0025 * 9.80665
#: Same in user units (deg, m/s, deg/s, m), for documentation and reports.
NOISE_SIGMA_USER = {
    "phi_deg": 0.2, "theta_deg": 0.2, "V_mps": 0.2, "alpha_deg": 0.5, "beta_deg": 0.5,
    "p_deg_s": 0.13, "q_deg_s": 0.13, "r_deg_s": 0.13, "Z_m": 0.5,
}
_SOURCES = {
    "phi": "MEMS AHRS/EKF attitude estimate, 0.1-0.5 deg RMS class",
    "theta": "MEMS AHRS/EKF attitude estimate, 0.1-0.5 deg RMS class",
    "V": "pitot-static: Beard & McLain sigma 2 Pa (0.07 m/s at 25 m/s), raised for MS4525DO-class sensor",
    "alpha": "vane/probe, assumed",
    "beta": "vane/probe, assumed",
    "p": "Beard & McLain (2012) sec. 7.5 gyro sigma 0.13 deg/s",
    "q": "Beard & McLain (2012) sec. 7.5 gyro sigma 0.13 deg/s",
    "r": "Beard & McLain (2012) sec. 7.5 gyro sigma 0.13 deg/s",
    "Z": "baro: Beard & McLain 10 Pa (0.85 m), MS5611 0.012 mbar (0.1 m)",
}


def noise_table() -> list[dict]:
    """Rows (state, sigma in user units, unit, source) of the default noise."""
    units = ("deg", "deg", "m/s", "deg", "deg", "deg/s", "deg/s", "deg/s", "m")
    vals = list(NOISE_SIGMA_USER.values())
    return [{"state": n, "sigma": v, "unit": u, "source": _SOURCES[n]} for n, v, u in zip(STATE_NAMES, vals, units)]


class Sensors:
    """Measured X from true X: noise, biases, sample rate.

    Parameters
    ----------
    noise : bool
        Add white noise with standard deviations ``sigma``.
    rate_hz : float
        Sensor sample rate; between samples the last sample is held.  Must
        not exceed the loop rate ``1 / dt``.
    dt : float
        Loop period, s.
    seed : int or Generator, or a sequence of N of them
        One flight, or a batch of N flights with one generator each.
    sigma : array_like (9,), optional
        Standard deviations (SI), default :data:`NOISE_SIGMA`.
    bias : array_like (9,) or (N, 9), optional
        Fixed biases (SI), default zero.
    bias_sigma : array_like (9,), optional
        If given, a random bias ``N(0, bias_sigma^2)`` is drawn once and added.
    block : int
        In a batch, normals drawn from each generator at a time (speed only).
    """

    def __init__(self, noise=True, rate_hz=defaults.RATE_HZ, dt=defaults.DT_S, seed=0, sigma=None, bias=None,
                 bias_sigma=None,
                 block=1024):
        if isinstance(rate_hz, bool) or not isinstance(rate_hz, (int, float)) or not rate_hz > 0:
            raise UserInputError(f"sensor rate_hz: must be a positive number, got {rate_hz!r}")
        if rate_hz * dt > 1.0 + 1e-9:
            raise UserInputError(
                f"sensor rate_hz: {rate_hz:g} Hz is faster than the loop rate {1.0 / dt:g} Hz; "
                "give a sensor rate at or below the loop rate"
            )
        self.rate_hz = float(rate_hz)
        self.dt = float(dt)
        if isinstance(seed, (list, tuple)):
            self.n = len(seed)
            self.rng = [s if isinstance(s, np.random.Generator) else np.random.default_rng(s) for s in seed]
            self.noise = np.broadcast_to(np.asarray(noise, bool), (self.n,)).copy()
            self._noisy = np.flatnonzero(self.noise)
        else:
            self.n = None
            self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
            self.noise = bool(noise)
        self.width = 9 if sigma is None else np.asarray(sigma, float).reshape(-1).shape[0]
        self.sigma = NOISE_SIGMA.copy() if sigma is None else self._vec(sigma, "sigma")
        self.bias = np.zeros(self.width) if bias is None else self._vec(bias, "bias", self.n)
        if bias_sigma is not None:
            w = self.width
            draw = self.rng.standard_normal(w) if self.n is None else np.array([g.standard_normal(w) for g in self.rng])
            self.bias = self.bias + self._vec(bias_sigma, "bias_sigma") * draw
        if self.n is not None:  # only the noisy flights draw again: their streams advance together
            self._streams = NormalStreams([self.rng[i] for i in self._noisy], block)
        self._period = 1.0 / self.rate_hz
        self._next_t = -np.inf
        self._held = None

    def _vec(self, v, name, n=None):
        a, w = np.asarray(v, float), self.width
        if (a.shape != (w,) and (n is None or a.shape != (n, w))) or not np.all(np.isfinite(a)):
            raise UserInputError(f"sensor {name}: expected {w} finite values (one per measured quantity), got {v!r}")
        return a


    def measure(self, x, t: float) -> np.ndarray:
        """Measurement at time ``t`` of the true nine-state ``x`` (N, 9 in a batch)."""
        if self._held is None or t >= self._next_t - 1e-9:
            y = np.asarray(x, float) + self.bias
            if self.n is None:
                if self.noise:
                    y = y + self.sigma * self.rng.standard_normal(self.width)
            elif self._noisy.size == self.n:
                y = y + self.sigma * self._streams.take(self.width)
            elif self._noisy.size:
                y[self._noisy] = y[self._noisy] + self.sigma * self._streams.take(self.width)
            self._held = y
            self._next_t = (t if not np.isfinite(self._next_t) else self._next_t) + self._period
            if self._next_t <= t:
                self._next_t = t + self._period
        return self._held.copy()


class Accelerometer(Sensors):
    """A three-axis accelerometer at the centre of gravity: the body specific force (m/s^2) measured.

    The sensor model of :class:`Sensors` (white noise ``sigma_mps2`` per axis,
    a fixed ``bias`` (3,) or (N, 3), sample-and-hold), on its own generator(s).

    Parameters
    ----------
    noise : bool or sequence of bool, optional
        Add white noise (default True); in a batch, one flag per flight.
    rate_hz : float, optional
        Sample rate, Hz (default ``defaults.RATE_HZ``, the loop rate); at most
        ``1 / dt``.  Between samples the last sample is held.
    dt : float, optional
        Loop period, s (default ``defaults.DT_S``).
    seed : int or Generator, or a sequence of N of them, optional
        One flight, or a batch of N flights with one generator each (default 0).
    bias : array_like (3,) or (N, 3), optional
        Fixed biases of the three body axes, m/s^2; default zero.
    sigma_mps2 : float, optional
        White-noise standard deviation per axis, m/s^2; default
        :data:`ACCEL_SIGMA_MPS2` (0.0025 g).
    block : int, optional
        In a batch, normals drawn from each generator at a time (speed only;
        default 1024).

    Example
    -------
    >>> acc = Accelerometer(noise=False)
    >>> acc.measure(np.array([0.5, 0.0, -9.8]), 0.0).tolist()
    [0.5, 0.0, -9.8]
    """

    def __init__(self, noise=True, rate_hz=defaults.RATE_HZ, dt=defaults.DT_S, seed=0, bias=None,
                 sigma_mps2=ACCEL_SIGMA_MPS2,
                 block=1024):
        super().__init__(noise=noise, rate_hz=rate_hz, dt=dt, seed=seed, sigma=np.full(3, float(sigma_mps2)),
                         bias=bias, block=block)


class GpsAltimeter:
    """GPS height (m, up): the true height, a Gauss-Markov wander and white noise, at :data:`GPS_RATE_HZ`.

    The height reference that the barometer can be checked against
    (:mod:`uav_fdi.diagnosis.sensor_monitor`).  It is sampled on its own
    generator(s) (a batch: one per flight, as :class:`Sensors`), and held
    between samples.  Without noise it reads the true height.

    Parameters
    ----------
    noise : bool or sequence of bool, optional
        Add the white noise and the wander (default True); in a batch, one
        flag per flight.
    dt : float, optional
        Loop period, s (default ``defaults.DT_S``).
    seed : int or Generator, or a sequence of N of them, optional
        One flight, or a batch of N flights with one generator each (default 0).
    rate_hz : float, optional
        Sample rate, Hz (default :data:`GPS_RATE_HZ`, 5 Hz); capped at the loop
        rate ``1 / dt``.
    sigma_m : float, optional
        White-noise standard deviation of the height, m (default
        :data:`GPS_HEIGHT_SIGMA_M`).
    wander_m : float, optional
        Stationary standard deviation of the first-order Gauss-Markov wander,
        m (default :data:`GPS_HEIGHT_WANDER_M`).
    wander_s : float, optional
        Time constant of the wander, s (default :data:`GPS_HEIGHT_WANDER_S`).

    Example
    -------
    >>> g = GpsAltimeter(noise=False)
    >>> float(g.measure(np.array([0, 0, 25, 0, 0, 0, 0, 0, -100.0]), 0.0))
    100.0
    """

    def __init__(self, noise=True, dt=defaults.DT_S, seed=0, rate_hz=GPS_RATE_HZ, sigma_m=GPS_HEIGHT_SIGMA_M,
                 wander_m=GPS_HEIGHT_WANDER_M, wander_s=GPS_HEIGHT_WANDER_S):
        self._s = Sensors(noise=noise, rate_hz=min(float(rate_hz), 1.0 / dt), dt=dt, seed=seed,
                          sigma=[float(sigma_m), 1.0])
        self._a = math.exp(-1.0 / (self._s.rate_hz * float(wander_s)))
        self._b = float(wander_m) * math.sqrt(1.0 - self._a * self._a)
        self._wander_m = float(wander_m)
        self._gm = None
        self._sample_t = None

    def measure(self, x, t: float):
        """The GPS height at ``t`` of the true nine-state ``x`` (a float, or (N,) in a batch)."""
        x = np.asarray(x, float)
        before = self._s._next_t
        n = self._s.measure(np.zeros(x.shape[:-1] + (2,)), t)
        if self._s._next_t != before:  # a new sample: the wander advances (it starts stationary)
            self._gm = self._wander_m * n[..., 1] if self._gm is None else self._a * self._gm + self._b * n[..., 1]
        return -x[..., 8] + self._gm + n[..., 0]
