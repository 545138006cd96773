"""The autopilot's intended commands, predicted from its references and the measured states.

The logged servo outputs (``mavros-rc-out``) and throttle (``vfr_hud``) are
taken after the fault injection, so they show the fault.  The evaluation of a
flight therefore reads neither: it predicts what ArduPlane *intended* with a
linear model of its control law, identified by least squares on other flights
(the fault-free ones), from the logged references (``nav_info`` commanded roll,
pitch, airspeed) and the measured states, all through the common causal
low-pass (:mod:`uav_fdi.alfa.signals`).

Regressors per actuator (ArduPlane 3.9 structure: PI on the attitude error with
rate damping, a yaw damper with turn coordination, TECS for the throttle; the
integrators are leaky, time constant :data:`INTEGRATOR_TAU_S`):

* aileron (one output, both servos equal): roll error, its integral, p, r, roll command
* elevator: pitch error, its integral, q, |roll| (turn compensation), pitch command, airspeed
* rudder: r, p, lateral specific force, roll error, roll
* throttle: airspeed error, its integral, pitch command, pitch, airspeed, pitch error, its integral

Example
-------
>>> import numpy as np
>>> leaky_integral(np.ones(3), 0.1, 1e9).round(6).tolist()
[0.1, 0.2, 0.3]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uav_fdi.alfa.identify import fault_free_mask, loo_least_squares
from uav_fdi.alfa.reader import ACTUATORS, FlightRecord
from uav_fdi.alfa.signals import cached, flight_signals, logged_commands_f, lowpass
from uav_fdi.errors import UserInputError

__all__ = ["CommandModel", "identify_commands", "command_regressors", "leaky_integral", "INTEGRATOR_TAU_S",
           "COMMAND_FEATURES"]

INTEGRATOR_TAU_S = 5.0

COMMAND_FEATURES = {
    "throttle": ["airspeed_err", "int_airspeed_err", "pitch_cmd", "pitch", "airspeed", "pitch_err",
                 "int_pitch_err", "1"],
    "aileron": ["roll_err", "int_roll_err", "p", "r", "roll_cmd", "1"],
    "elevator": ["pitch_err", "int_pitch_err", "q", "abs_roll", "pitch_cmd", "airspeed", "1"],
    "rudder": ["r", "p", "f_y", "roll_err", "roll", "1"],
}
_OUTPUT_INDEX = {"throttle": [0], "aileron": [1, 2], "elevator": [3], "rudder": [4]}


def leaky_integral(e, dt, tau=INTEGRATOR_TAU_S):
    """Causal leaky integral ``s_k = exp(-dt/tau) s_{k-1} + dt e_k`` (NaN samples add nothing).

    Parameters
    ----------
    e : array_like
        Samples to integrate (1-D, length K), in their own unit (the result is that unit times s); NaN counts
        as 0.
    dt : float
        Sample interval, s.
    tau : float
        Leak time constant, s (default :data:`INTEGRATOR_TAU_S`).
    """
    a = np.exp(-dt / tau)
    out = np.zeros(len(e))
    from scipy.signal import lfilter

    out[:] = lfilter([dt], [1.0, -a], np.nan_to_num(np.asarray(e, float)))
    return out


def command_regressors(rec: FlightRecord, S=None) -> dict:
    """Regressor matrices (K, n_j) per actuator group, from references and states only.

    Parameters
    ----------
    rec : FlightRecord
        The flight (its grid rate, measured states and references; no logged output is read).
    S : dict, optional
        Its :func:`~uav_fdi.alfa.signals.flight_signals` (computed if None).  The result is cached per record
        (:func:`~uav_fdi.alfa.signals.cached`), so ``S`` is only used on the first call for ``rec``.
    """
    return cached(rec, "command_regressors", lambda: _command_regressors(rec, S))


def _command_regressors(rec: FlightRecord, S=None) -> dict:
    S = S if S is not None else flight_signals(rec)
    dt = 1.0 / rec.rate_hz
    V, phi, th, p, q, r = S["x_f"].T
    phic, thc, Vc = S["ref_f"].T
    fy = S["acc_f"][:, 1]
    raw_err = S["ref"] - S["x"][:, [1, 2, 0]]
    i_phi, i_th, i_V = (lowpass(leaky_integral(raw_err[:, j], dt), dt) for j in range(3))
    f = {"airspeed_err": Vc - V, "int_airspeed_err": i_V, "pitch_cmd": thc, "pitch": th, "airspeed": V,
         "pitch_err": thc - th, "int_pitch_err": i_th, "roll_err": phic - phi, "int_roll_err": i_phi,
         "p": p, "q": q, "r": r, "roll_cmd": phic, "abs_roll": np.abs(phi), "f_y": fy, "roll": phi,
         "1": np.ones(len(V))}
    return {g: np.column_stack([f[n] for n in names]) for g, names in COMMAND_FEATURES.items()}


@dataclass
class CommandModel:
    """Linear model of the autopilot: filtered command = regressors @ coef, per actuator group.

    Attributes
    ----------
    coef : dict
        Actuator group (``throttle``, ``aileron``, ``elevator``, ``rudder``) -> coefficient vector (n_j,), one per
        regressor of :data:`COMMAND_FEATURES` in that order: normalised command (throttle 0..1, surfaces -1..1)
        per unit of the regressor (rad, rad s, rad/s, m/s, m s, m/s^2; the last, ``1``, is the constant term).
    sigma : dict
        Group -> standard deviation of the leave-one-flight-out prediction residual, normalised command.
    flights : list of str
        Names of the flights the model was identified on.
    """

    coef: dict
    sigma: dict
    flights: list

    def predict(self, rec: FlightRecord, S=None) -> np.ndarray:
        """Intended commands (K, 5), order :data:`ACTUATORS`, filtered as the states are."""
        R = command_regressors(rec, S)
        out = np.full((len(rec.t_s), len(ACTUATORS)), np.nan)
        for g, cols in _OUTPUT_INDEX.items():
            out[:, cols] = (R[g] @ np.asarray(self.coef[g]))[:, None]
        return out

    def to_dict(self):
        return {"features": COMMAND_FEATURES, "integrator_tau_s": INTEGRATOR_TAU_S,
                "coef": {g: np.asarray(c).tolist() for g, c in self.coef.items()},
                "sigma": {g: float(s) for g, s in self.sigma.items()}, "flights": self.flights}

    @classmethod
    def from_dict(cls, d):
        try:
            return cls(coef={g: np.array(d["coef"][g], dtype=float) for g in COMMAND_FEATURES},
                       sigma={g: float(d["sigma"][g]) for g in COMMAND_FEATURES}, flights=list(d["flights"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise UserInputError(f"alfa command model: bad or missing field ({exc})") from None


def _group_target(u_f, g):
    return u_f[:, _OUTPUT_INDEX[g]].mean(axis=1)


def identify_commands(records) -> CommandModel:
    """Fit the autopilot model on the fault-free samples of ``records`` (their logged outputs).

    Fault-free samples: whole fault-free flights and the part of a failure flight
    up to 1 s before its onset (:func:`~uav_fdi.alfa.identify.fault_free_mask`).

    The residual std ``sigma`` is that of leave-one-flight-out predictions.

    Parameters
    ----------
    records : iterable of FlightRecord
        At least 2 flights, read with their logged outputs (``outputs=True``: the fit targets are the filtered
        rc-out commands, :func:`~uav_fdi.alfa.signals.logged_commands_f`).

    Example
    -------
    >>> identify_commands([])
    Traceback (most recent call last):
    ...
    uav_fdi.errors.UserInputError: alfa: the command model needs at least 2 flights, got 0
    """
    records = list(records)
    if len(records) < 2:
        raise UserInputError(f"alfa: the command model needs at least 2 flights, got {len(records)}")
    per = []
    for rec in records:
        R = command_regressors(rec)
        u_f = logged_commands_f(rec)
        per.append((R, u_f, fault_free_mask(rec)))
    coef, sigma = {}, {}
    for g in COMMAND_FEATURES:
        Zs, ys = [], []
        for i, (R, u_f, m) in enumerate(per):
            y = _group_target(u_f, g)
            mm = m & np.all(np.isfinite(R[g]), 1) & np.isfinite(y)
            Zs.append(R[g][mm])
            ys.append(y[mm])
        theta, res = loo_least_squares([(Z, y[:, None]) for Z, y in zip(Zs, ys)])
        coef[g] = theta[:, 0]
        sigma[g] = float(np.vstack(res).std())
    return CommandModel(coef=coef, sigma=sigma, flights=[r.name for r in records])
