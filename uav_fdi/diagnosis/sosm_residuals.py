"""Residuals from two super-twisting (second-order sliding mode) observers: the third estimator.

Same interface as :class:`uav_fdi.diagnosis.residuals.ResidualGenerator`
(``step(y, u_expected) -> (u_hat, r)``, ``reset(n)``, ``flight(i)``,
``correct``, ``replace_estimate``, ``groups``, ``corrected``), batches
included, so the isolation logic of :mod:`uav_fdi.diagnosis.monitor` and the
vectorised campaign loop run unchanged on it.  Select it with
``[diagnosis] estimator = "sosm"``.

The two-group structure and the gust directions are the UIDFO's and the SMO's:

* observer 1 reconstructs throttle, aileron_right, elevator_right and takes
  the other group (expected positions) as known inputs; observer 2 the reverse;
* the unknown-input matrix ``M_k`` of observer ``k`` holds its actuators'
  columns of B and the gust directions (unit rates of V, alpha, beta; alpha,
  beta only for the observer that reconstructs the throttle), so turbulence
  is reconstructed as its own input.

Each observer is :class:`~uav_fdi.observers.sliding_mode.super_twisting.DiscreteSuperTwisting`
(the implicit super-twisting observer) on the deviation state ``dy = y - x0``
(all nine states measured), written on the exact (zero-order-hold) discrete
model of the step: the known part over a step is
``f = ((Phi - I) dy_k + Gamma_known known) / h`` and the unknown directions are
``N_k = Gamma_{M_k} / h`` (``Phi = e^{A h}``, ``Gamma = int_0^h e^{A s} ds [B E]``),
so that on the linear plant the reconstruction is exact, not exact up to a
discretisation error.

The measured state, the known inputs and the expected deviation first pass
through one first-order low-pass ``P`` (``prefilter_rad_s``, 20 rad/s).  A scalar discrete filter commutes with the
discrete model (``P x_{k+1} = Phi P x_k + Gamma P u_k``), so the observers
reconstruct ``P d`` exactly; the filter keeps the measurement noise's second
difference inside the discrete sliding set.  Unfiltered, white sensor noise
kept the observer off the sliding set and switching as a relay, which
amplified a 1e-13 change of the measurements to 1e-4 rad in the estimates
(``tests/test_sosm_uav.py::test_rounding_is_not_amplified``).  The
equivalent injection gives ``d_hat = N_k^+ z``; the residual is

    r = LP(d_hat) - LP(P (u_expected - u0))

with ``LP`` a further low-pass per actuator (``lowpass_rad_s``: the UIDFO's
bandwidths, 3 rad/s on the throttle, 5 rad/s on the surfaces).  The
reconstruction differentiates the measured state, so the noise reaches it
through ``s P``: two first-order filters give the path ``s LP P`` a roll-off
above 20 rad/s, where one filter of 5 rad/s alone would pass white noise with
a gain of 5.  Unlike the UIDFO (its
``H(s)``) and the SMO (its boundary layer), the super-twisting reconstruction
has no lag of its own to match: in second-order sliding ``z`` is the
equivalent injection itself.

Gains: Levant's ``k1 = 1.5 sqrt(L)``, ``k2 = 1.1 L`` with ``L_i`` a bound on
``|d/dt (N d)_i|`` built from the actuators' rate limits and a bound on the
gust directions' rates of change, ``L = |N| rate_bounds + model_error_rate``,
and at least the noise floor: ``noise_margin`` standard deviations of the
prefiltered noise's second difference over ``1.1 h^2`` (``measurement_sigma``,
the flights' default sensor noise).  Sliding is then kept for every actuator
motion the servos can make and through the sensor noise.

DC signatures (:func:`dc_signatures_sosm`): in sliding the reconstruction is
exact, so a constant error ``delta`` on actuator ``j`` gives ``d_hat = N_k^+
Gamma_j delta / h``: the unit vector for the observer that estimates ``j``,
the projection of ``Gamma_j`` onto the other observer's directions (its leak)
for the other.  ``tests/test_sosm_uav.py`` checks that the simulated residuals
reach it.

Example
-------
>>> from uav_fdi.linear.linearize import load_linear_model
>>> lm = load_linear_model("trim/builtin_25mps_100m.json")
>>> gen = SOSMResidualGenerator(lm)
>>> u_hat, r = gen.step(lm.x0, lm.u0)
>>> float(abs(r).max()) < 1e-12
True
"""

from __future__ import annotations

import copy
import math

import numpy as np

from uav_fdi import defaults
from uav_fdi.diagnosis.config import with_estimator_thresholds
from uav_fdi.diagnosis.residuals import CorrectionInputs, resolve_groups, unknown_input_matrix
from uav_fdi.dynamics.interface import STATE_NAMES
from uav_fdi.observers.functional.discrete import hold_matrices
from uav_fdi.observers.sliding_mode.super_twisting import DiscreteSuperTwisting
from uav_fdi.observers.functional.two_observer import DEFAULT_GROUPS

__all__ = ["SOSMResidualGenerator", "dc_signatures_sosm", "sosm_diagnosis", "sosm_config",
           "DEFAULT_SOSM_LOWPASS_RAD_S", "DEFAULT_RATE_BOUNDS", "DEFAULT_MEASUREMENT_SIGMA", "SOSM_CALIBRATION"]

#: Residual low-pass per actuator (rad/s): :data:`uav_fdi.defaults.SLIDING_MODE_LOWPASS_RAD_S`.
DEFAULT_SOSM_LOWPASS_RAD_S = defaults.SLIDING_MODE_LOWPASS_RAD_S
#: White-noise standard deviation of the nine measured states (SI): the flights' default sensor noise,
#: ``uav_fdi.runtime.sensors.NOISE_SIGMA`` (the runtime layer sits above this one; a test keeps them equal).
DEFAULT_MEASUREMENT_SIGMA = tuple(math.radians(v) if k in (0, 1, 3, 4, 5, 6, 7) else v
                                  for k, v in enumerate((0.2, 0.2, 0.2, 0.5, 0.5, 0.13, 0.13, 0.13, 0.5)))
#: Bounds on the actuators' rates (throttle 1/s, surfaces rad/s): the aerosonde's servo rate limits.
DEFAULT_RATE_BOUNDS = (2.0,) + (math.radians(200.0),) * 5


class SOSMResidualGenerator(CorrectionInputs):
    """Two implicit super-twisting observers with the interface of ResidualGenerator (module docstring).

    Parameters
    ----------
    lm : LinearModel
    rate_hz : float
    groups : pair
        Reconstructed inputs of observer 1 and observer 2 (names or indices).
    rate_bounds : sequence of 6
        Bounds on each actuator's rate (throttle 1/s, surfaces rad/s).
    gust_rate_bound : float
        Bound on the rate of change of each gust direction (m/s^3 for V, rad/s^2 for alpha, beta).
    model_error_rate : float
        Added to every ``L_i``: the rate of the linear model's error in a manoeuvre.
    prefilter_rad_s : float
        First-order low-pass on the measured state and the known inputs before the observers (and on the
        expected deviation): the observers reconstruct the low-passed unknown inputs.
    measurement_sigma : sequence of 9
        White-noise standard deviation of each measured state (SI), for the gain floor.
    noise_margin : float
        ``L_i`` is at least ``noise_margin`` standard deviations of the prefiltered noise's second difference
        over ``1.1 h^2``: the noise then stays inside the discrete sliding set.
    lowpass_rad_s : sequence of 6
        Further first-order low-pass on reconstruction and expected deviation (0: none).
    gust_decoupling : bool
        Add the gust directions to each observer's unknown inputs.
    correction_lowpass_rad_s : float
        First-order low-pass on the estimate fed to the other observer after a correction (0: none).
    """

    def __init__(self, lm, rate_hz=defaults.RATE_HZ, groups=DEFAULT_GROUPS, *, rate_bounds=DEFAULT_RATE_BOUNDS,
                 gust_rate_bound=5.0, model_error_rate=1.0, prefilter_rad_s=20.0,
                 measurement_sigma=DEFAULT_MEASUREMENT_SIGMA, noise_margin=3.0,
                 lowpass_rad_s=DEFAULT_SOSM_LOWPASS_RAD_S, gust_decoupling=True, correction_lowpass_rad_s=0.0):
        self.lm = lm
        self.rate_hz = float(rate_hz)
        self.h = h = 1.0 / self.rate_hz
        self.C = np.eye(9)
        names = list(lm.input_names)
        self.groups = resolve_groups(groups, names)
        self.gust_decoupling = bool(gust_decoupling)
        rates = np.asarray(rate_bounds, float)
        B, n = lm.B, lm.B.shape[0]
        gust_all = np.eye(n)[:, [STATE_NAMES.index(g) for g in ("V", "alpha", "beta")]]
        Phi, Gam, _ = hold_matrices(lm.A, np.hstack([B, gust_all]), h)  # the zero-order hold: Phi, Gam
        self._Phi_minus_I = Phi - np.eye(n)
        self._index = [np.array(g, dtype=np.intp) for g in self.groups]
        self._pre_a = float(np.exp(-prefilter_rad_s * h)) if prefilter_rad_s > 0 else 0.0
        self.noise_floor = noise_margin * np.asarray(measurement_sigma, float) * _second_difference_gain(
            self._pre_a) / (1.1 * h * h)
        self.N, self.observers, self._Gam_known = [], [], []
        for k in range(2):
            est = self.groups[k]
            _, gust = unknown_input_matrix(B, est, names, gust_decoupling)
            cols = list(est) + [6 + ("V", "alpha", "beta").index(g) for g in gust]
            N = Gam[:, cols] / h
            bound = np.concatenate([rates[est], np.full(len(gust), float(gust_rate_bound))])
            self.N.append(N)
            L = np.maximum(np.abs(N) @ bound + float(model_error_rate), self.noise_floor)
            self.observers.append(DiscreteSuperTwisting(N, L, h))
            self._Gam_known.append(Gam[:, self._index[1 - k]] / h)
        self._Gam_B = Gam[:, :6] / h
        lp = np.asarray(lowpass_rad_s, float)
        self._lp_a = np.where(lp > 0, np.exp(-lp * h), 0.0)
        self._c_a = float(np.exp(-correction_lowpass_rad_s * h)) if correction_lowpass_rad_s > 0 else 0.0
        self.reset()

    def reset(self, n=None):
        """Initial state; ``n``: a batch of n flights (every state gets a leading axis)."""
        lead = () if n is None else (n,)
        for o in self.observers:
            o.reset(n=n)
        self.u_hat = np.broadcast_to(self.lm.u0, lead + (6,)).copy()
        self.u_hat_lp = self.u_hat.copy()
        self.r = np.zeros(lead + (6,))
        self._f_lp = np.zeros(lead + (6,))
        self._e_lp = np.zeros(lead + (6,))
        self._dy_prev = None
        self._known_f = None
        self._du_f = None
        self.corrected = np.zeros(lead + (6,), dtype=bool)

    def flight(self, i: int) -> "SOSMResidualGenerator":
        """Flight ``i`` of a batch as a one-flight generator (its state copied)."""
        out = copy.copy(self)
        out.observers = [o.flight(i) for o in self.observers]
        for k in ("u_hat", "u_hat_lp", "r", "_f_lp", "_e_lp", "corrected"):
            setattr(out, k, getattr(self, k)[i].copy())
        for k in ("_dy_prev", "_known_f", "_du_f"):
            v = getattr(self, k)
            setattr(out, k, None if v is None else v[i].copy())
        return out

    def step(self, y, u_expected):
        """One sample: measurement ``y`` and expected positions over the interval just ended.

        Returns ``(u_hat, r)``, (6,) each (or (N, 6)).
        """
        dy = np.asarray(y, float) - self.lm.x0
        du = np.asarray(u_expected, float) - self.lm.u0
        known = np.where(self.corrected, self.u_hat_lp - self.lm.u0, du) if self.corrected.any() else du
        first = self._dy_prev is None
        if first:  # the prefilters start in the steady state of this sample
            self._known_f, self._du_f, dy_f, drift = known.copy(), du.copy(), dy.copy(), None
        else:
            b = self._pre_a
            self._known_f = b * self._known_f + (1.0 - b) * known
            self._du_f = b * self._du_f + (1.0 - b) * du
            dy_f = b * self._dy_prev + (1.0 - b) * dy
            drift = self._dy_prev @ self._Phi_minus_I.T / self.h
        self._dy_prev = dy_f
        known, du = self._known_f, self._du_f
        d_hat = np.empty(du.shape)  # the two groups split the six actuators: every entry is written
        for k in range(2):
            est, obs = self._index[k], self.observers[k]
            if first:  # start in the steady state of the expected positions (z = N d)
                obs.reset(x0=dy_f, n=None if dy.ndim == 1 else dy.shape[0])
                obs.z = du[..., est] @ self.N[k][:, :len(est)].T
                d_hat[..., est] = du[..., est]
            else:
                f = drift + known[..., self._index[1 - k]] @ self._Gam_known[k].T
                d_hat[..., est] = obs.step(dy_f, f)[..., :len(est)]
        a = self._lp_a
        if first:
            self._f_lp = d_hat.copy()
            self._e_lp = du.copy()
        self._f_lp = a * self._f_lp + (1.0 - a) * d_hat
        self._e_lp = a * self._e_lp + (1.0 - a) * du
        self.r = self._f_lp - self._e_lp
        self.u_hat = self.lm.u0 + self._f_lp
        self.u_hat_lp = self._c_a * self.u_hat_lp + (1.0 - self._c_a) * self.u_hat
        return self.u_hat, self.r


def dc_signatures_sosm(gen) -> np.ndarray:
    """G (6x6): the steady residual ``i`` per unit constant error on actuator ``j`` (module docstring).

    Column ``j`` is ``N_k^+ Gamma_j / h`` restricted to the estimated actuators of
    each observer ``k``: exact in sliding, which the super-twisting observer
    reaches in finite time.

    Parameters
    ----------
    gen : SOSMResidualGenerator
        The super-twisting bank.

    Example
    -------
    >>> from uav_fdi.linear.linearize import load_linear_model
    >>> G = dc_signatures_sosm(SOSMResidualGenerator(load_linear_model("trim/builtin_25mps_100m.json")))
    >>> bool(np.allclose(np.diag(G), 1.0))
    True
    """
    G = np.zeros((6, 6))
    for k in range(2):
        est = gen._index[k]
        G[est] = (gen.observers[k].M_pinv @ gen._Gam_B)[:len(est)]
    return G


def _second_difference_gain(a, n_terms=2000):
    """Standard deviation of the second difference of white noise (unit variance) after ``(1-a)/(1-a z^-1)``."""
    k = np.arange(n_terms)
    g = (1.0 - a) * a ** k  # impulse response of the low-pass (a = 0: none)
    d2 = g - 2.0 * np.concatenate([[0.0], g[:-1]]) + np.concatenate([[0.0, 0.0], g[:-2]])
    return float(np.sqrt(np.sum(d2 * d2)))


def sosm_diagnosis(lm, ac, rate_hz=defaults.RATE_HZ, config=None, **gen_kwargs):
    """A :class:`~uav_fdi.diagnosis.monitor.Diagnosis` whose residuals come from the super-twisting bank.

    The actuators' rate bounds are the aircraft's servo rate limits.  With
    ``throttle_channel = "accelerometer"`` the throttle residual and its row
    of G come from the parity equation, as in Diagnosis.  ``config`` should
    carry the SOSM thresholds (:func:`sosm_config`).

    Parameters
    ----------
    lm : LinearModel
        The linear model about the trim.
    ac : AircraftParams
        The aircraft (its servos and rate limits).
    rate_hz : float
        Loop rate, Hz.
    config : DiagnosisConfig, optional
        The diagnosis settings; default the aircraft's committed ones (``fdi.toml``).
    **gen_kwargs
        Further arguments of :class:`SOSMResidualGenerator`.
    """
    from uav_fdi.diagnosis.config import load_fdi_defaults
    from uav_fdi.diagnosis.monitor import Diagnosis

    c = config or load_fdi_defaults(ac.folder)
    gen_kwargs.setdefault("rate_bounds", ac.rate_limits)
    gen = SOSMResidualGenerator(lm, rate_hz, gust_decoupling=c.gust_decoupling, **gen_kwargs)
    return Diagnosis(lm, ac, rate_hz, c, generator=gen, signatures=dc_signatures_sosm)


#: What :func:`~uav_fdi.studies.calibrate.calibrate_smo` measured with ``estimator="sosm"`` (built-in and
#: JSBSim): calm-air peaks (throttle %, surfaces deg) and the kappa needed.  The thresholds and kappa that
#: follow are in the aircraft's ``fdi.toml`` ``[sosm]``; ``python benchmarks/estimator_comparison.py
#: --calibrate`` reruns it (docs/estimators.md).
SOSM_CALIBRATION = {"estimator": "sosm", "margin": 1.25, "kappa_margin": 1.5, "symmetric_pairs": True, "backends":
    ["builtin", "jsbsim"], "airspeeds_mps": [20.0, 25.0, 30.0], "turbulence": ["none", "light", "moderate"],
    "seeds": [11, 12, 13], "duration_s": 60.0, "persist_s": 0.05, "arm_after_s": 8.0, "peak": {"throttle": 11.979,
    "aileron_right": 1.188, "aileron_left": 1.188, "elevator_right": 1.579, "elevator_left": 1.579, "rudder": 0.3},
    "peak_by_backend": {"builtin": {"throttle": 11.898, "aileron_right": 0.999, "aileron_left": 1.095,
    "elevator_right": 1.51, "elevator_left": 1.486, "rudder": 0.3}, "jsbsim": {"throttle": 11.979, "aileron_right":
    1.077, "aileron_left": 1.188, "elevator_right": 1.579, "elevator_left": 1.531, "rudder": 0.294}},
    "kappa_needed": {"throttle": 4.211, "aileron_right": 4.421, "aileron_left": 4.421, "elevator_right": 5.593,
    "elevator_left": 5.593, "rudder": 3.51}}


def sosm_config(cfg):
    """``cfg`` with the SOSM's calibrated floors and kappa, ``fdi.toml`` ``[sosm]`` (logic settings kept).

    With ``throttle_channel = "accelerometer"`` the throttle residual is the
    parity equation's: its floor and kappa stay those of ``cfg``.

    Parameters
    ----------
    cfg : DiagnosisConfig
        The settings to start from.
    """
    return with_estimator_thresholds(cfg, "sosm", "python benchmarks/estimator_comparison.py --calibrate")
