"""The diagnosis as the runtime loop sees it: one object stepped once per sample.

Per sample: the nominal servo model turns the last command into the expected
actuator positions; the residual generator (two UIDFOs + H filters) gives the
estimated positions and residuals -- the throttle's from the accelerometer
parity equation (:mod:`uav_fdi.diagnosis.throttle_parity`) when the
configuration's ``throttle_channel`` is ``"accelerometer"``; the isolation logic updates the logic
states, detection and isolation; after an isolation (if enabled) the other
observer is corrected with the isolated actuator's estimate.

Batches: ``reset(u0, n=N)`` runs N flights on one design (the observers, H
filters and signatures are designed once); :meth:`Diagnosis.step` then takes
``y`` (N, 9) and ``u_bar_prev`` (N, 6), and ``correction`` may differ per
flight.  :meth:`Diagnosis.flight` gives one flight's diagnosis as if it had
run alone.

Example
-------
>>> from uav_fdi.aircraft.params import load_aircraft
>>> from uav_fdi.linear.linearize import trim_and_linearize
>>> lm = trim_and_linearize("builtin", 25.0, 100.0)
>>> diag = Diagnosis(lm, load_aircraft(), rate_hz=100.0)
>>> diag.reset()
>>> from uav_fdi.dynamics.builtin import BuiltinBackend
>>> plant = BuiltinBackend()
>>> plant.reset(lm.x0, lm.u0)
>>> u_hat, r, mu = diag.step(0.0, lm.x0, None, f_x=plant.specific_force()[0])
>>> mu.tolist()
[0, 0, 0, 0, 0, 0]
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np

from uav_fdi.batching import per_flight
from uav_fdi.diagnosis.config import DiagnosisConfig, load_fdi_defaults
from uav_fdi.diagnosis.incidence import PAPER_TABLE_I, dc_signatures, derive_table
from uav_fdi.diagnosis.hypothesis import HypothesisBank, HypothesisLogic
from uav_fdi.diagnosis.logic import IsolationLogic
from uav_fdi.diagnosis.residuals import ResidualGenerator
from uav_fdi.diagnosis.sensor_monitor import SensorMonitor
from uav_fdi.diagnosis.throttle_parity import ThrottleParity
from uav_fdi.dynamics.actuators import ServoModel
from uav_fdi.errors import UserInputError

__all__ = ["Diagnosis"]


class Diagnosis:
    """Residuals, logic and correction for one flight, or a batch (see module docstring)."""

    corrected_at_s = per_flight("corrected_at_s", "time the correction was switched on (None: not)", settable=True)
    _single = True
    parity = None  # ThrottleParity when the throttle channel is the accelerometer

    def __init__(self, lm, ac, rate_hz=100.0, config: DiagnosisConfig | None = None, generator=None,
                 signatures=dc_signatures):
        """``generator`` replaces the two-UIDFO residual generator (e.g. the SMO bank of
        :func:`uav_fdi.diagnosis.smo_residuals.smo_diagnosis`); ``signatures(generator)`` gives its DC
        signature matrix G."""
        self.config = config or load_fdi_defaults(ac.folder)
        c = self.config
        self.lm = lm
        self.dt = 1.0 / float(rate_hz)
        self.gen = generator if generator is not None else ResidualGenerator(
            lm, rate_hz, bandwidths_rad_s=c.bandwidths_rad_s, free_pole_rad_s=c.free_pole_rad_s,
            gust_decoupling=c.gust_decoupling, gust_bandwidth_rad_s=c.gust_bandwidth_rad_s,
            residual_lowpass_rad_s=c.residual_lowpass_rad_s)
        self.servo = ServoModel(ac, self.dt)
        self.G = signatures(self.gen)
        if c.throttle_channel == "accelerometer":
            self.parity = ThrottleParity(ac, self.dt, lowpass_rad_s=c.bandwidths_rad_s[0])
            self.G[0] = self.parity.signature_row(lm.x0, lm.u0)
        self.derived_table = derive_table(self.G, c.thresholds, c.delta_ref)
        self.table = PAPER_TABLE_I if c.table == "paper" else self.derived_table
        if c.method == "hypothesis":
            self.logic = self._hypothesis_logic(c)
        else:
            self.logic = IsolationLogic(self.table, c.thresholds, self.dt, persist_s=c.persist_s,
                                        isolate_hold_s=c.isolate_hold_s, kappa=c.kappa, tau_s=c.rms_window_s,
                                        arm_after_s=c.arm_after_s,
                                        G=None if c.table == "paper" else self.G)
        self.corrected_at_s = None
        self.correction, self._corrected = np.array([c.correction]), np.zeros(1, dtype=bool)
        if c.sensor_monitor and c.sensors is None:
            raise UserInputError(f"{c.source}: sensor_monitor = true needs the [sensors] table of fdi.toml (the "
                                 "monitor's thresholds); add it (benchmarks/sensor_faults.py --calibrate measures "
                                 "them) or set [diagnosis] sensor_monitor = false")
        self.sensors = SensorMonitor(ac, self.dt, settings=c.sensors) if c.sensor_monitor else None

    def _hypothesis_logic(self, c):
        if c.noise_model is None:
            raise UserInputError(f"{c.source}: method \"hypothesis\" needs a residual noise model "
                                 "(residual_noise.json beside fdi.toml); run `uav-fdi calibrate`, or set "
                                 "[diagnosis] method = \"thresholds\"")
        if not hasattr(self.gen, "observers") or not hasattr(self.gen.observers[0], "U0"):
            raise UserInputError("method \"hypothesis\" works with the UIDFO estimator; set [diagnosis] "
                                 "method = \"thresholds\" for this estimator")
        backend = self.lm.trim.backend
        if backend not in c.noise_model:
            raise UserInputError(f"{c.source}: the residual noise model has no back-end {backend!r} "
                                 f"(it has {', '.join(sorted(c.noise_model))}); run `uav-fdi calibrate --backends "
                                 f"{backend}`, or set [diagnosis] method = \"thresholds\"")
        noise = c.noise_model[backend]
        h = c.hypothesis
        bank = HypothesisBank.from_generator(self.gen, self.parity)
        scale = c.threshold_scale ** 2  # thresholds scale like residual amplitudes: chi-squared like their squares
        return HypothesisLogic(bank, noise.at(self.lm.trim.airspeed_mps), self.dt, window_s=h.window_s,
                               detect_chi2=noise.detect_chi2 * scale, consistent_chi2=h.consistent_chi2,
                               margin=h.margin, isolate_hold_s=h.isolate_hold_s, persist_s=c.persist_s,
                               rms_window_s=c.rms_window_s, arm_after_s=c.arm_after_s, beta=h.beta)

    def reset(self, u0=None, n=None, correction=None, sensor_noise=True):
        """Initial state (actuators at ``u0``); ``n``: a batch of n flights, ``correction`` (n,) per flight.

        ``sensor_noise`` (per flight in a batch): whether the sensors are noisy (the sensor monitor's
        frozen-output test needs noise)."""
        if n is None:
            self.gen.reset()
        else:
            self.gen.reset(n=n)
        self.logic.reset(n=n)
        u0 = self.lm.u0 if u0 is None else u0
        if self.parity is not None:
            self.parity.reset(u0, n=n)
        self.servo.reset(u0 if n is None else np.broadcast_to(u0, (n, 6)))
        self._single = n is None
        self._corrected_at_s = [None] * (1 if n is None else n)
        self.correction = np.broadcast_to(self.config.correction if correction is None else correction,
                                          (len(self._corrected_at_s),)).astype(bool)
        self._corrected = np.zeros(len(self._corrected_at_s), dtype=bool)
        lead = () if n is None else (n,)
        self._u_exp = np.array(np.broadcast_to(u0, lead + (6,)), float)
        self._u_hat = self._u_exp.copy()
        self.y_used = None
        if self.sensors is not None:
            self.sensors.reset(self.lm.x0, n=n)
            self.sensors.set_noise(sensor_noise)

    def flight(self, i: int) -> "Diagnosis":
        """Flight ``i`` of a batch as a one-flight diagnosis (its state copied)."""
        out = copy.copy(self)
        out._single = True
        out.logic = self.logic.flight(i)
        out._corrected_at_s = [self._corrected_at_s[i]]
        out.correction = self.correction[i:i + 1].copy()
        out._corrected = self._corrected[i:i + 1].copy()
        out.config = dataclasses.replace(self.config, correction=bool(self.correction[i]))
        out.servo = copy.copy(self.servo)
        out.servo.position = self.servo.position[i].copy()
        out.gen = self.gen.flight(i)
        if self.parity is not None:
            out.parity = self.parity.flight(i)
        if self.sensors is not None:
            out.sensors = self.sensors.flight(i)
        out._u_exp, out._u_hat = self._u_exp[i].copy(), self._u_hat[i].copy()
        return out

    def step(self, t, y, u_bar_prev, f_x=None, f=None, h_gps=None):
        """One sample at time ``t``: measurement, the command sent at the previous sample, body-x specific force.

        ``u_bar_prev`` is None at the first sample (the actuators sit at their
        reset positions).  ``f_x`` (m/s^2; (N,) in a batch) is the measured
        body-x specific force, needed when the throttle channel is the
        accelerometer.  ``f`` ((3,) or (N, 3)), the whole measured specific
        force, runs the sensor monitor first (when configured): the observers
        then see its reconstructed measurements, :attr:`y_used`, and the logic
        makes no isolation while a sensor alarm stands.  ``h_gps`` (m, up; (N,) in a batch), the GPS height,
        is the monitor's height reference for the barometer.  Returns ``(u_hat, r, mu)``.
        """
        if self.sensors is not None and f is not None:
            y = self.sensors.step(t, y, f, self._u_exp, self._u_hat, h_gps=h_gps)
            self.logic.inhibit(self.sensors.inhibit_mask(t))
            if f_x is not None:
                f_x = self.sensors.corrected_f_x(f_x)
        self.y_used = y
        u_exp = self.servo.position if u_bar_prev is None else self.servo.step(u_bar_prev)
        u_hat, r = self.gen.step(y, u_exp)
        shift = None
        if self.parity is not None:
            if f_x is None:
                raise ValueError("throttle_channel 'accelerometer' needs f_x, the measured body-x specific force")
            if self.logic.uses_parity_shift:  # each surface moved by its residual (its fault, through H, under its hypothesis)
                shift = self.parity.hypothesis_shift(y, u_exp, u_exp + r)
            # the accelerometer offset is learned while the logic is not armed (healthy by assumption)
            thr, r_thr = self.parity.step(t, y, f_x, u_exp, u_hat, learn=t < self.logic.arm_after_s)
            self.gen.replace_estimate(0, thr)
            u_hat, r = self.gen.u_hat, r.copy()
            r[..., 0] = r_thr
        mu = self.logic.step(t, r, shift)
        iso = np.atleast_1d(self.logic.isolated_index)
        for i in np.flatnonzero(self.correction & (iso >= 0) & ~self._corrected):
            flights = None if self._single else [i]
            self.gen.correct(int(iso[i]), flights)
            if self.parity is not None:
                self.parity.correct(int(iso[i]), flights)
            self._corrected[i] = True
            self._corrected_at_s[i] = float(t)
        if self.sensors is not None:
            self._u_exp, self._u_hat = np.array(u_exp, float), np.array(u_hat, float)
        return u_hat, r, mu

