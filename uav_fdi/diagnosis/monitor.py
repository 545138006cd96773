"""The diagnosis as the runtime loop sees it: one object stepped once per sample.

Per sample: the nominal servo model turns the last command into the expected
actuator positions; the residual generator (two UIDFOs + H filters) gives the
estimated positions and residuals -- the throttle's from the accelerometer
parity equation (:mod:`uav_fdi.diagnosis.throttle_parity`) when the
configuration's ``throttle_channel`` is ``"accelerometer"``; the isolation logic updates the logic
states, detection and isolation; after an isolation (if enabled) the other
observer is corrected with the isolated actuator's estimate.

A second fault (after a fault-tolerant reconfiguration): :meth:`Diagnosis.hold`
makes the isolated actuator a **known constant input** at its held (estimated)
position: both observers are fed that position (its own observer's residual
then checks that it stays there; the other observer's correction ends), and
``rearm_after_s`` later, when the observers have settled on it, the logic is
re-armed (:meth:`~uav_fdi.diagnosis.events.FaultEvents.rearm`): a second fault
is detected and isolated with the same signatures as a first, and a held
actuator that moves again is isolated as itself.  The observers' matrices are
not redesigned: with the held position known, the unknown-input decoupling of
every other actuator is unchanged, and keeping the held actuator's channel
watches the stuck surface.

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
import math

import numpy as np

from uav_fdi import defaults
from uav_fdi.aircraft.params import ACTUATOR_NAMES
from uav_fdi.batching import per_flight
from uav_fdi.diagnosis.active import ActiveIsolation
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
    """Residuals, logic and correction for one flight, or a batch (see module docstring).

    Parameters
    ----------
    lm : LinearModel
        The linear model about the trim the observers are designed on.
    ac : AircraftParams
        The aircraft (servo model, limits; its folder names the default settings).
    rate_hz : float, optional
        Loop rate, Hz (the sample period is ``1 / rate_hz`` s).
    config : DiagnosisConfig, optional
        The diagnosis settings; default the aircraft's committed ones (:func:`load_fdi_defaults`).
    generator : optional
        A residual generator that replaces the two-UIDFO one (e.g. the SMO bank of
        :func:`uav_fdi.diagnosis.smo_residuals.smo_diagnosis`); None (default): the two UIDFOs.
    signatures : callable, optional
        ``signatures(generator)`` gives the generator's DC signature matrix G (6, 6); default
        :func:`~uav_fdi.diagnosis.incidence.dc_signatures`.
    """

    corrected_at_s = per_flight("corrected_at_s", "time the correction was switched on (None: not)", settable=True)
    _single = True
    parity = None  # ThrottleParity when the throttle channel is the accelerometer

    def __init__(self, lm, ac, rate_hz=defaults.RATE_HZ, config: DiagnosisConfig | None = None, generator=None,
                 signatures=dc_signatures):
        """``generator`` replaces the two-UIDFO residual generator (e.g. the SMO bank of
        :func:`uav_fdi.diagnosis.smo_residuals.smo_diagnosis`); ``signatures(generator)`` gives its DC
        signature matrix G."""
        self.config = config or load_fdi_defaults(ac.folder)
        c = self.config
        self.ac = ac
        self.dt = 1.0 / float(rate_hz)
        self.servo = ServoModel(ac, self.dt)
        if c.throttle_channel == "accelerometer":
            self.parity = ThrottleParity(ac, self.dt, lowpass_rad_s=c.bandwidths_rad_s[0])
        # the accelerometer offset is learned while the first design is not armed (healthy by assumption)
        self._learn_until_s = c.arm_after_s
        self._signatures = signatures
        self.redesigned_at_s = None
        self._design(lm, generator)
        self.corrected_at_s = None
        self.correction, self._corrected = np.array([c.correction]), np.zeros((1, 6), dtype=bool)
        self._held, self._held_value, self._rearm_at = np.zeros((1, 6), dtype=bool), np.zeros((1, 6)), [None]
        self.rearmed_at_s = [[]]  # per flight: when the logic arms again after each hold
        if c.sensor_monitor and c.sensors is None:
            raise UserInputError(f"{c.source}: sensor_monitor = true needs the [sensors] table of fdi.toml (the "
                                 "monitor's thresholds); add it (benchmarks/sensor_faults.py --calibrate measures "
                                 "them) or set [diagnosis] sensor_monitor = false")
        self.sensors = SensorMonitor(ac, self.dt, settings=c.sensors) if c.sensor_monitor else None

    def _design(self, lm, generator=None, arm_after_s=None):
        """Observers (unless ``generator`` is given), signatures, table and logic about ``lm``."""
        c = self.config
        self.lm = lm
        self.gen = generator if generator is not None else ResidualGenerator(
            lm, 1.0 / self.dt, bandwidths_rad_s=c.bandwidths_rad_s, free_pole_rad_s=c.free_pole_rad_s,
            gust_decoupling=c.gust_decoupling, gust_bandwidth_rad_s=c.gust_bandwidth_rad_s,
            residual_lowpass_rad_s=c.residual_lowpass_rad_s)
        self.G = self._signatures(self.gen)
        if self.parity is not None:
            self.G[0] = self.parity.signature_row(lm.x0, lm.u0)
        self.derived_table = derive_table(self.G, c.thresholds, c.delta_ref)
        self.table = PAPER_TABLE_I if c.table == "paper" else self.derived_table
        arm = c.arm_after_s if arm_after_s is None else float(arm_after_s)
        method = c.method
        if arm_after_s is not None:  # a redesign: the hypothesis tests where their noise model covers the back-end
            covered = c.noise_model is not None and lm.trim.backend in c.noise_model
            method = c.method_after_reconfiguration if covered else c.method
        if method == "hypothesis":
            self.logic = self._hypothesis_logic(c, arm)
        else:
            self.logic = IsolationLogic(self.table, c.thresholds, self.dt, persist_s=c.persist_s,
                                        isolate_hold_s=c.isolate_hold_s, kappa=c.kappa, rms_window_s=c.rms_window_s,
                                        arm_after_s=arm, G=None if c.table == "paper" else self.G)
        self.active = None
        if c.active_isolation and c.active.enabled and isinstance(self.gen, ResidualGenerator):
            self.active = ActiveIsolation(lm, self.gen, self.ac, self.dt, c.active)

    @property
    def redesignable(self) -> bool:
        """Whether :meth:`hold` can redesign the observers about a new trim (the two-UIDFO generator)."""
        return isinstance(self.gen, ResidualGenerator)

    def _hypothesis_logic(self, c, arm_after_s):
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
                               rms_window_s=c.rms_window_s, arm_after_s=arm_after_s, beta=h.beta,
                               prior=noise.turbulence_prior, prior_weight=noise.prior_weight)

    def reset(self, u0=None, n=None, correction=None, sensor_noise=True):
        """Initial state (actuators at ``u0``); ``n``: a batch of n flights, ``correction`` (n,) per flight.

        ``sensor_noise`` (per flight in a batch): whether the sensors are noisy (the sensor monitor's
        frozen-output test needs noise)."""
        if n is None:
            self.gen.reset()
        else:
            self.gen.reset(n=n)
        self.logic.reset(n=n)
        if self.active is not None:
            self.active.reset(n=n)
        self._candidates_t = np.full(1 if n is None else n, np.nan)  # when candidates were first reported
        self._candidates_waiting = True
        u0 = self.lm.u0 if u0 is None else u0
        if self.parity is not None:
            self.parity.reset(u0, n=n)
        self.servo.reset(u0 if n is None else np.broadcast_to(u0, (n, 6)))
        self._single = n is None
        self._corrected_at_s = [None] * (1 if n is None else n)
        self.correction = np.broadcast_to(self.config.correction if correction is None else correction,
                                          (len(self._corrected_at_s),)).astype(bool)
        N = len(self._corrected_at_s)
        self._corrected = np.zeros((N, 6), dtype=bool)
        self._held, self._held_value, self._rearm_at = np.zeros((N, 6), dtype=bool), np.zeros((N, 6)), [None] * N
        self.rearmed_at_s = [[] for _ in range(N)]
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
        if self.active is not None:
            out.active = self.active.flight(i)
        out._candidates_t = self._candidates_t[i:i + 1].copy()
        out._candidates_waiting = bool(np.isnan(out._candidates_t[0]))
        out._corrected_at_s = [self._corrected_at_s[i]]
        out.correction = self.correction[i:i + 1].copy()
        out._corrected = self._corrected[i:i + 1].copy()
        out._held, out._held_value = self._held[i:i + 1].copy(), self._held_value[i:i + 1].copy()
        out._rearm_at, out.rearmed_at_s = [self._rearm_at[i]], [list(self.rearmed_at_s[i])]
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

    @property
    def held(self):
        """Names of the actuators held at a known position (:meth:`hold`); one tuple per flight in a batch."""
        names = [self.held_of(i) for i in range(len(self._held))]
        return names[0] if self._single else names

    def held_of(self, i: int = 0) -> tuple:
        """Flight ``i``'s held actuators (a batch or one flight)."""
        return tuple(a for a, h in zip(ACTUATOR_NAMES, self._held[i]) if h)

    def hold(self, actuator: int, value: float, t: float, lm=None, rearm_after_s: float = 3.0, flights=None) -> None:
        """From ``t`` on, actuator ``actuator`` is a known input held at ``value`` (SI); see the module docstring.

        ``lm``: the linear model about the trim flown with it held (its ``u0`` holds ``value``).  The
        observers, signatures and logic are then redesigned about it, and the new logic arms after the
        configuration's ``arm_after_s`` (its noise statistics warm up as at the start of a flight); the
        earlier events are kept in its ``past_events``.  Without ``lm`` (or with an estimator that cannot
        be redesigned) the design is kept and the logic re-arms ``rearm_after_s`` later.
        ``flights``: indices in a batch (None: all; a redesign is for one flight).
        """
        rows = np.arange(len(self._rearm_at)) if flights is None else np.atleast_1d(flights)
        self._held[rows, actuator] = True
        self._held_value[rows, actuator] = float(value)
        if self.parity is not None:
            self.parity.corrected[Ellipsis if self._single else rows, actuator] = False
        if lm is not None and self.redesignable:
            if not self._single:
                raise ValueError("Diagnosis.hold: a redesign is for a one-flight diagnosis")
            self._redesign(lm, float(t))
            return
        self.gen.corrected[Ellipsis if self._single else rows, actuator] = False
        for i in rows:
            self._rearm_at[i] = float(t) + float(rearm_after_s)
            self.rearmed_at_s[i].append(self._rearm_at[i])
        self.logic.freeze_statistics(float(t) + float(rearm_after_s) + self.logic.rms_delay_s,
                                     None if self._single else rows)

    def _redesign(self, lm, t: float) -> None:
        old, old_active = self.logic, self.active
        old.rearm()  # files the isolation that led here
        # the new observers start at the new trim; their transient has decayed when the new logic arms
        self._design(lm, arm_after_s=t + self.config.arm_after_s)
        if self.active is not None:
            self.active.reset()
            if old_active is not None:
                self.active.probes, self.active.retractions = old_active.probes, old_active.retractions
        self.logic.carry_history(old.past_events, old.flag_times)
        self.redesigned_at_s = t
        self.rearmed_at_s[0].append(t + self.config.arm_after_s)

    def _rearm_due(self, t) -> None:
        due = [i for i, ta in enumerate(self._rearm_at) if ta is not None and t >= ta - 1e-9]
        for i in due:
            self.logic.rearm(None if self._single else [i])
            self._rearm_at[i] = None

    def _correct_isolated(self, t, iso) -> None:
        """Feed each newly isolated actuator's estimate to the other observer (flights with correction on)."""
        rows = np.arange(len(iso))
        j = np.maximum(iso, 0)
        for i in np.flatnonzero(self.correction & (iso >= 0) & ~self._corrected[rows, j] & ~self._held[rows, j]):
            flights = None if self._single else [i]
            self.gen.correct(int(iso[i]), flights)
            if self.parity is not None:
                self.parity.correct(int(iso[i]), flights)
            self._corrected[i, iso[i]] = True
            if self._corrected_at_s[i] is None:
                self._corrected_at_s[i] = float(t)

    @property
    def candidates_time_s(self) -> list:
        """Per flight, when its logic first reported candidates (an ambiguity set or one actuator; None: never)."""
        return [None if math.isnan(v) else v for v in self._candidates_t.tolist()]

    def _note_candidates(self, t) -> None:
        has = np.asarray(self.logic._cands_mask).any(axis=1) | (np.asarray(self.logic._isolated_index) >= 0)
        waiting = np.isnan(self._candidates_t)
        self._candidates_t[has & waiting] = t
        self._candidates_waiting = bool((waiting & ~has).any())

    def excite(self, u_bar):
        """The command to send: ``u_bar``, plus active isolation's excitation while a probe runs (clipped at the
        travel limits); ``u_bar`` itself when none runs."""
        return u_bar if self.active is None else self.active.excite(u_bar)

    @property
    def probing(self) -> bool:
        """Whether a probe is running (one flight)."""
        return self.active is not None and bool(np.asarray(self.active._probing).any())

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
        if self._held.any():
            u_exp = np.where(self._held[0] if self._single else self._held, self._held_value[0] if self._single
                             else self._held_value, u_exp)
        u_hat, r = self.gen.step(y, u_exp)
        shift = None
        if self.parity is not None:
            if f_x is None:
                raise ValueError("throttle_channel 'accelerometer' needs f_x, the measured body-x specific force")
            if self.logic.uses_parity_shift:  # each surface moved by its residual (its fault, through H, under its hypothesis)
                shift = self.parity.hypothesis_shift(y, u_exp, u_exp + r)
            # the accelerometer offset is learned while the logic is not armed (healthy by assumption)
            thr, r_thr = self.parity.step(t, y, f_x, u_exp, u_hat, learn=t < self._learn_until_s)
            self.gen.replace_estimate(0, thr)
            u_hat, r = self.gen.u_hat, r.copy()
            r[..., 0] = r_thr
        if self._rearm_at.count(None) != len(self._rearm_at):  # a re-arm pending (list.count: no Python loop)
            self._rearm_due(t)
        mu = self.logic.step(t, r, shift)
        if self.active is not None:
            self.active.step(t, r, u_exp, self.logic, self.servo.position if u_bar_prev is None else u_bar_prev)
        if self._candidates_waiting:  # most steps of a flight with its candidates noted skip this
            self._note_candidates(t)
        if self.logic._isolated_index.max() >= 0:  # most samples isolate nothing: nothing to correct
            self._correct_isolated(t, np.atleast_1d(self.logic.isolated_index))
        if self.sensors is not None:
            self._u_exp, self._u_hat = np.array(u_exp, float), np.array(u_hat, float)
        return u_hat, r, mu

