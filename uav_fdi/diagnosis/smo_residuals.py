"""Residuals from two sliding mode observers (the SMO alternative to the UIDFO bank).

Same interface as :class:`uav_fdi.diagnosis.residuals.ResidualGenerator`
(``step(y, u_expected) -> (u_hat, r)``, ``reset``, ``correct``, ``groups``,
``corrected``) so that the isolation logic of :mod:`uav_fdi.diagnosis.monitor`
runs unchanged on it.

Two Edwards-Spurgeon observers (:class:`~uav_fdi.observers.sliding_mode.observer.DiscreteSMO`,
chapter 4 LMI design) in the paper's two-group configuration, in deviation
coordinates about the trim, with all nine states measured (C = I):

* observer 1 reconstructs throttle, aileron_right, elevator_right and takes
  the other group (expected positions) as known inputs; observer 2 the reverse;
* as for the UIDFO, the gust directions (unit rates of V, alpha, beta; alpha,
  beta only for the observer that reconstructs the throttle) are added to the
  unknown-input matrix M, so turbulence is reconstructed as a separate input
  rather than read as an actuator fault;
* residual ``r = LP(f_hat) - LP(L(u_expected - u0))``: the reconstructed
  deviation minus the expected deviation, both through the same per-actuator
  first-order low-pass LP (``lowpass_rad_s``), and the expected deviation
  also through ``L``, a first-order lag at the boundary-layer bandwidth (the
  reconstruction's own lag inside the layer).

Choice of rho and delta (documented in docs/smo-vs-uidfo.md)
-------------------------------------------------------------
With C = I the canonical form has no unmeasured part, ``G_n = P0^{-1}``, and
inside the boundary layer the injection is linear, ``G_n nu = -(rho/delta) e_y``:
the output error converges at ``rho/delta`` rad/s.  So

* ``rho = rho_margin * design.rho_bound(alpha)`` with ``alpha`` a bound on
  ``||d||`` of the unknown inputs in their units (default 1.0: throttle
  fraction, surface rad, gust rates), which guarantees sliding (3.81) for
  every fault the actuators can produce (surfaces within +-25 deg = 0.44 rad,
  throttle deviation within 0.75);
* ``delta = rho / boundary_bandwidth_rad_s`` (default 1000 rad/s): the
  gain inside the layer.  Inside the layer the SMO is a linear observer and
  its DC reconstruction is ``M^+ w (w I + G_l - A)^{-1} M`` (w the layer
  bandwidth), not ``I``: at 30 rad/s the aileron diagonal of G is 0.57, at
  100 rad/s 0.82, at 1000 rad/s 0.98 (``w h = 10``: the implicit injection
  then slides to the layer in about one step).  The residual low-pass
  (3 rad/s throttle, 5 rad/s surfaces, as the UIDFO bandwidths) sets the
  noise; the residual noise std under the sensor noise model is then
  15 % throttle, 0.13 deg ailerons, 0.42 deg elevators, 0.08 deg rudder.

Example
-------
>>> from uav_fdi.linear.linearize import load_linear_model
>>> lm = load_linear_model("trim/builtin_25mps_100m.json")
>>> gen = SMOResidualGenerator(lm)
>>> u_hat, r = gen.step(lm.x0, lm.u0)
>>> float(abs(r).max()) < 1e-12
True
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from uav_fdi import defaults
from uav_fdi.diagnosis.config import with_estimator_thresholds
from uav_fdi.diagnosis.residuals import resolve_groups, unknown_input_matrix
from uav_fdi.errors import ArgumentError
from uav_fdi.observers.sliding_mode.design import design_smo
from uav_fdi.observers.sliding_mode.observer import DiscreteSMO
from uav_fdi.observers.functional.two_observer import DEFAULT_GROUPS

__all__ = ["SMOResidualGenerator", "design_group_smos", "GroupSMO", "dc_signatures_smo", "smo_diagnosis", "smo_config",
           "SMO_CALIBRATION", "DEFAULT_SMO_LOWPASS_RAD_S"]

#: Residual low-pass per actuator (rad/s): :data:`uav_fdi.defaults.SLIDING_MODE_LOWPASS_RAD_S`.
DEFAULT_SMO_LOWPASS_RAD_S = defaults.SLIDING_MODE_LOWPASS_RAD_S


class SMOResidualGenerator:
    """Two discrete sliding mode observers with the same interface as ResidualGenerator.

    Parameters
    ----------
    lm : LinearModel
    rate_hz : float
    groups : pair
        Reconstructed inputs of observer 1 and observer 2 (names or indices).
    alpha : float
        Bound on the unknown inputs for the sliding condition (module docstring).
    rho_margin : float
        rho = rho_margin * rho_bound(alpha).
    boundary_bandwidth_rad_s : float
        delta = rho / boundary_bandwidth_rad_s.
    lowpass_rad_s : sequence of 6
        First-order low-pass on reconstruction and expected deviation (0: none).
    gust_decoupling : bool
        Add the gust directions to each observer's unknown inputs.
    correction_lowpass_rad_s : float
        First-order low-pass on the estimate fed to the other observer after a correction (0: none).
    """

    def __init__(self, lm, rate_hz=defaults.RATE_HZ, groups=DEFAULT_GROUPS, *, alpha=1.0, rho_margin=1.5,
                 boundary_bandwidth_rad_s=defaults.SMO_BOUNDARY_BANDWIDTH_RAD_S,
                 lowpass_rad_s=DEFAULT_SMO_LOWPASS_RAD_S,
                 gust_decoupling=True, correction_lowpass_rad_s=0.0, **design_kwargs):
        self.lm = lm
        self.rate_hz = float(rate_hz)
        self.h = h = 1.0 / self.rate_hz
        self.C = np.eye(9)
        names = list(lm.input_names)
        self.groups = resolve_groups(groups, names)
        self.gust_decoupling = bool(gust_decoupling)
        self.designs, self.observers, self.rho, self.delta = [], [], [], []
        for g in design_group_smos(lm.A, lm.B, names, self.groups, gust_decoupling, **design_kwargs):
            d = g.design
            rho = rho_margin * d.rho_bound(alpha)
            delta = rho / boundary_bandwidth_rad_s
            self.designs.append(d)
            self.rho.append(rho)
            self.delta.append(delta)
            self.observers.append(DiscreteSMO(d, rate_hz, rho=rho, delta=delta, x0=np.zeros(9)))
        self.boundary_bandwidth_rad_s = float(boundary_bandwidth_rad_s)
        self._bl_a = float(np.exp(-boundary_bandwidth_rad_s * h))
        lp = np.asarray(lowpass_rad_s, float)
        self._lp_a = np.where(lp > 0, np.exp(-lp * h), 0.0)
        self._c_a = float(np.exp(-correction_lowpass_rad_s * h)) if correction_lowpass_rad_s > 0 else 0.0
        self.corrected = np.zeros(6, dtype=bool)
        self.reset()

    def reset(self, n=None):
        """Initial state.  One flight only: ``n`` (a batch, see ResidualGenerator) is refused."""
        if n is not None:
            raise ArgumentError("the SMO estimator runs one flight at a time: fly it with fly(), not in a batch")
        for o in self.observers:
            o.reset()
        self.u_hat = self.lm.u0.copy()
        self.u_hat_lp = self.lm.u0.copy()
        self.r = np.zeros(6)
        self._f_lp = np.zeros(6)
        self._e_bl = np.zeros(6)
        self._e_lp = np.zeros(6)
        self._first = True
        self.corrected[:] = False

    def correct(self, actuator: int, flights=None) -> None:
        """From now on, feed the estimate of ``actuator`` to the observer that takes it as known.

        ``flights`` is the batch interface of ResidualGenerator; one flight only (None or [0]).
        """
        if flights is not None and list(flights) != [0]:
            raise ArgumentError(f"the SMO estimator runs one flight at a time; got flights {flights}")
        self.corrected[actuator] = True

    def replace_estimate(self, actuator: int, value) -> None:
        """Take this sample's estimate of ``actuator`` from another channel (the accelerometer throttle);
        :meth:`correct` then feeds it to the other observer."""
        self.u_hat[actuator] = value
        self.u_hat_lp[actuator] = value

    def step(self, y, u_expected):
        """One sample: measurement ``y`` and expected positions; returns ``(u_hat, r)`` (6,) each."""
        dy = np.asarray(y, float) - self.lm.x0
        du = np.asarray(u_expected, float) - self.lm.u0
        known = np.where(self.corrected, self.u_hat_lp - self.lm.u0, du)
        f = np.zeros(6)
        for k in range(2):
            est, kn = self.groups[k], self.groups[1 - k]
            f[est] = self.observers[k].step(dy, known[kn])[:len(est)]
        if self._first:  # the observers initialise on this sample: start the filters at steady state
            self._e_bl[:] = du
            self._e_lp[:] = du
            self._f_lp[:] = du
            f = du.copy()
            self._first = False
        a = self._lp_a
        self._e_bl = self._bl_a * self._e_bl + (1.0 - self._bl_a) * du
        self._e_lp = a * self._e_lp + (1.0 - a) * self._e_bl
        self._f_lp = a * self._f_lp + (1.0 - a) * f
        self.r = self._f_lp - self._e_lp
        self.u_hat = self.lm.u0 + self._f_lp
        self.u_hat_lp = self._c_a * self.u_hat_lp + (1.0 - self._c_a) * self.u_hat
        return self.u_hat.copy(), self.r.copy()


@dataclass(frozen=True)
class GroupSMO:
    """One observer of the two-group configuration (:func:`design_group_smos`).

    Attributes
    ----------
    design : SMODesign
    estimated, known : list of int
        Input indices reconstructed (the first columns of M) and known.
    unknown_names : list of str
        Names of the columns of M (actuators, then ``gust_V`` ...).
    """

    design: object
    estimated: list
    known: list
    unknown_names: list


def design_group_smos(A, B, input_names, groups=DEFAULT_GROUPS, gust_decoupling=True, C=None,
                      **design_kwargs):
    """The two chapter 4 SMO designs of the two-group configuration.

    Observer ``k`` reconstructs the actuators of ``groups[k]`` (and, with
    ``gust_decoupling``, the gust directions of
    :func:`~uav_fdi.diagnosis.residuals.gust_states`, appended as the last
    columns of M) and takes the other group as known inputs.  This is the
    design :class:`SMOResidualGenerator` flies and ``uav-fdi design --method
    smo`` reports.

    Parameters
    ----------
    A : (9, 9) array_like
    B : (9, 6) array_like
    input_names : sequence of 6 str
    groups : pair
        Names or indices, splitting the six actuators.
    gust_decoupling : bool
    C : (p, 9) array_like, optional
        Sensor matrix, default I (the flight's).
    **design_kwargs
        Passed to :func:`~uav_fdi.observers.sliding_mode.design.design_smo` (W, V, ...).

    Returns
    -------
    list of GroupSMO
        One per observer.

    Example
    -------
    >>> from uav_fdi.linear.linearize import load_linear_model
    >>> lm = load_linear_model("trim/builtin_25mps_100m.json")
    >>> [g.unknown_names for g in design_group_smos(lm.A, lm.B, lm.input_names)]
    ... # doctest: +NORMALIZE_WHITESPACE
    [['throttle', 'aileron_right', 'elevator_right', 'gust_alpha', 'gust_beta'],
     ['aileron_left', 'elevator_left', 'rudder', 'gust_V', 'gust_alpha', 'gust_beta']]
    """
    B = np.asarray(B, float)
    names = list(input_names)
    grp = resolve_groups(groups, names)
    C = np.eye(B.shape[0]) if C is None else np.asarray(C, float)
    out = []
    for k in range(2):
        est, known = grp[k], grp[1 - k]
        M, gust = unknown_input_matrix(B, est, names, gust_decoupling)
        out.append(GroupSMO(design=design_smo(A, M, C, B[:, known], **design_kwargs),
                            estimated=list(est), known=list(known),
                            unknown_names=[names[i] for i in est] + [f"gust_{g}" for g in gust]))
    return out


def _discrete_plant(lm, h):
    n, m = lm.B.shape
    Mx = np.zeros((n + m, n + m))
    Mx[:n, :n], Mx[:n, n:] = lm.A * h, lm.B * h
    E = scipy.linalg.expm(Mx)
    return E[:n, :n], E[:n, n:]


def dc_signatures_smo(gen, duration_s=6.0, amplitude=1e-3) -> np.ndarray:
    """G (6x6) by simulation: steady-state residual ``i`` per unit error on actuator ``j``.

    The linear model is driven by a constant input error ``amplitude`` on
    actuator ``j`` (true deviation ``amplitude e_j``, expected deviation 0),
    ``y = x`` sampled exactly (ZOH), a fresh copy of the bank runs for
    ``duration_s`` and the final residuals, divided by ``amplitude``, give
    column ``j``.  Everything is linear while the observers slide inside the
    boundary layer, so G is per unit; the small amplitude only keeps the
    (open-loop, partly unstable) linear aircraft near the trim.

    Parameters
    ----------
    gen : SMOResidualGenerator
        The SMO bank.
    duration_s : float
        How long each column's simulation runs, s.
    amplitude : float
        The constant input error (SI).
    """
    lm = gen.lm
    Phi, Gam = _discrete_plant(lm, gen.h)
    n_steps = int(round(duration_s / gen.h))
    G = np.zeros((6, 6))
    for j in range(6):
        g = copy.deepcopy(gen)
        g.reset()
        x = np.zeros(9)
        du = np.zeros(6)
        du[j] = amplitude
        r = np.zeros(6)
        for _ in range(n_steps):
            _, r = g.step(lm.x0 + x, lm.u0)
            x = Phi @ x + Gam @ du
        G[:, j] = r / amplitude
    return G


def smo_diagnosis(lm, ac, rate_hz=defaults.RATE_HZ, config=None, **gen_kwargs):
    """A :class:`~uav_fdi.diagnosis.monitor.Diagnosis` whose residuals come from the SMO bank.

    Same ``.step(t, y, u_bar_prev, f_x)``, ``.reset(u0)``, ``.servo``, ``.logic``,
    ``.config``, ``.corrected_at_s``, ``.G``, ``.gen`` as Diagnosis (one flight;
    batches are refused); G is :func:`dc_signatures_smo`.  With
    ``throttle_channel = "accelerometer"`` the throttle residual and its row
    of G come from the parity equation, as in Diagnosis.  ``config`` should
    carry the SMO thresholds (:func:`smo_config`), the UIDFO's are calibrated
    for other noise.

    Parameters
    ----------
    lm : LinearModel
        The linear model about the trim.
    ac : AircraftParams
        The aircraft (its servos).
    rate_hz : float
        Loop rate, Hz.
    config : DiagnosisConfig, optional
        The diagnosis settings; default the aircraft's committed ones (``fdi.toml``).
    **gen_kwargs
        Further arguments of :class:`SMOResidualGenerator`.
    """
    from uav_fdi.diagnosis.config import load_fdi_defaults
    from uav_fdi.diagnosis.monitor import Diagnosis

    c = config or load_fdi_defaults(ac.folder)
    gen = SMOResidualGenerator(lm, rate_hz, gust_decoupling=c.gust_decoupling, **gen_kwargs)
    return Diagnosis(lm, ac, rate_hz, c, generator=gen, signatures=dc_signatures_smo)


#: What :func:`~uav_fdi.studies.calibrate.calibrate_smo` measured with its defaults (built-in and JSBSim,
#: 30 one-minute flights): settings, calm-air peaks (``peak_by_backend`` before the right/left pairing,
#: throttle %, surfaces deg) and the kappa needed.  The thresholds and kappa that follow from them are in
#: the aircraft's ``fdi.toml`` ``[smo]`` (the one place the flights read them from).
#: ``python benchmarks/smo_comparison.py --calibrate`` reruns it; docs/smo-vs-uidfo.md shows it.
SMO_CALIBRATION = {
    "margin": 1.25, "kappa_margin": 1.5, "symmetric_pairs": True, "backends": ["builtin", "jsbsim"],
    "airspeeds_mps": [20.0, 25.0, 30.0], "turbulence": ["none", "light", "moderate"], "seeds": [11, 12, 13],
    "duration_s": 60.0, "persist_s": 0.05, "arm_after_s": 8.0,
    "peak": {"throttle": 22.094, "aileron_right": 1.09, "aileron_left": 1.09, "elevator_right": 1.647,
             "elevator_left": 1.647, "rudder": 0.297},
    "peak_by_backend": {
        "builtin": {"throttle": 21.907, "aileron_right": 0.913, "aileron_left": 0.972, "elevator_right": 1.598,
                    "elevator_left": 1.574, "rudder": 0.297},
        "jsbsim": {"throttle": 22.094, "aileron_right": 0.975, "aileron_left": 1.09, "elevator_right": 1.647,
                   "elevator_left": 1.613, "rudder": 0.291}},
    "kappa_needed": {"throttle": 3.906, "aileron_right": 4.413, "aileron_left": 4.413, "elevator_right": 5.513,
                     "elevator_left": 5.513, "rudder": 3.467},
}


def smo_config(cfg):
    """``cfg`` with the SMO's calibrated floors and kappa, ``fdi.toml`` ``[smo]`` (persistence, RMS window,
    arming, table kept).

    With ``throttle_channel = "accelerometer"`` the throttle residual is the
    parity equation's, not the SMO's: its floor and kappa stay those of ``cfg``.

    Parameters
    ----------
    cfg : DiagnosisConfig
        The settings to start from.

    Example
    -------
    >>> from uav_fdi.diagnosis.config import load_fdi_defaults
    >>> c = smo_config(load_fdi_defaults("aerosonde"))
    >>> round(c.sigma[5] * 180 / 3.141592653589793, 3), c.kappa[1]
    (0.371, 6.619)
    """
    return with_estimator_thresholds(cfg, "smo", "python benchmarks/smo_comparison.py --calibrate")
