"""Identification of the Carbon-Z T-28 from its fault-free flights (thesis ch. 7 idea).

Two linear models, both by least squares on the causally filtered signals of
:mod:`uav_fdi.alfa.signals` (equation error ``(x - x_f)/tau = A x_f + B u_f + c``):

* the **aircraft**: states ``x = (V, phi, theta, p, q, r)`` (airspeed, roll,
  pitch, body rates), inputs ``u = (throttle, aileron_left, aileron_right,
  elevator, rudder)`` from the logged PWM, and the specific force
  ``f = (f_x, f_y, f_z) = C_f x + D_f u + c_f`` (the accelerometer).  In the
  fault-free flights the two aileron outputs are equal (the mixer), so only
  their sum is identifiable: the model is fitted with ``a = (a_l + a_r)/2`` and
  each aileron column is half of that column (a symmetric wing).
* the **autopilot** (:mod:`uav_fdi.alfa.command`): the intended commands.

Uncertainty: the residual covariance of each equation on held-out flights
(leave one flight out) and the parameter covariance ``s^2 (Z^T Z)^-1``.
Angle of attack and sideslip are not measured: they are not states of this
model, their effect is absorbed into the regression and its residual.

Example
-------
>>> import numpy as np
>>> Z = np.column_stack([np.arange(10.0), np.ones(10)])
>>> theta, cov, s = least_squares(Z, 2 * Z[:, 0] + 1)
>>> np.round(theta, 9).tolist()
[2.0, 1.0]
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uav_fdi.alfa.reader import ACTUATORS, FlightRecord
from uav_fdi.alfa.signals import LP_TAU_S, airborne_mask, fault_free_time, flight_signals, logged_commands_f
from uav_fdi.errors import UserInputError

__all__ = ["STATES", "PlantModel", "identify_plant", "ResponseModel", "identify_response", "response_fit",
           "response_regressors", "response_measured", "RESPONSE_OUTPUTS", "save_model", "load_model", "least_squares", "plant_regressors",
           "fault_free_mask", "model_path", "held_out_fit", "loo_least_squares"]

STATES = ("airspeed", "roll", "pitch", "p", "q", "r")
STATE_UNITS = ("m/s", "rad", "rad", "rad/s", "rad/s", "rad/s")
FORCES = ("f_x", "f_y", "f_z")
_IDENT_INPUTS = ("throttle", "aileron", "elevator", "rudder")  # aileron = (left + right) / 2


def model_path() -> Path:
    """``aircraft/carbonz-t28/model.json`` (repository or installed copy)."""
    from uav_fdi.aircraft.params import aircraft_root

    return aircraft_root() / "carbonz-t28" / "model.json"


def least_squares(Z, y):
    """Least squares ``y = Z theta``: estimate, parameter covariance, residual std.

    Parameters
    ----------
    Z : array_like
        Regressors (N, n), each column in its own unit.
    y : array_like
        Targets (N,) or (N, m); ``theta`` has the unit of ``y`` per unit of each regressor, the residual std the
        unit of ``y``.
    """
    Z = np.asarray(Z, float)
    y = np.asarray(y, float)
    theta, *_ = np.linalg.lstsq(Z, y, rcond=None)
    res = y - Z @ theta
    dof = max(Z.shape[0] - Z.shape[1], 1)
    s2 = (res ** 2).sum(axis=0) / dof
    ZtZ_inv = np.linalg.pinv(Z.T @ Z)
    cov = ZtZ_inv * (s2 if np.ndim(s2) == 0 else s2.mean())
    return theta, cov, np.sqrt(s2)


def loo_least_squares(blocks):
    """Least squares over stacked blocks ``[(Z_i, Y_i)]`` and its leave-one-block-out residuals.

    Uses the normal equations with per-block Gram matrices, so leaving one
    block out costs one small solve.  Returns ``(theta, residuals_per_block)``.

    Parameters
    ----------
    blocks : list of (ndarray, ndarray)
        One ``(Z_i, Y_i)`` per block (flight): regressors (N_i, n) and targets (N_i, m), each column in its
        own unit; the residuals have the unit of ``Y_i``.

    Example
    -------
    >>> import numpy as np
    >>> Z = np.column_stack([np.arange(6.0), np.ones(6)])
    >>> th, res = loo_least_squares([(Z[:3], 2 * Z[:3, :1]), (Z[3:], 2 * Z[3:, :1])])
    >>> np.round(th.ravel(), 9).tolist(), float(np.abs(np.vstack(res)).max()) < 1e-9
    ([2.0, 0.0], True)
    """
    grams = [(Z.T @ Z, Z.T @ Y) for Z, Y in blocks]
    G = sum(g for g, _ in grams)
    b = sum(v for _, v in grams)
    ridge = 1e-12 * np.trace(G) / G.shape[0] * np.eye(G.shape[0])  # guards a rank-deficient fold only
    theta = np.linalg.solve(G + ridge, b)
    res = []
    for (Z, Y), (g, v) in zip(blocks, grams):
        th = np.linalg.solve(G - g + ridge, b - v)
        res.append(Y - Z @ th)
    return theta, res


def fault_free_mask(rec: FlightRecord, margin_s: float = 1.0):
    """Airborne samples known to be fault free (before onset - margin, or all if no failure; never the
    mislabelled tail of :func:`~uav_fdi.alfa.reader.label_corrections`).

    Parameters
    ----------
    rec : FlightRecord
        The flight (its time ``t_s`` and ``onset_s``, s, or None for a fault-free flight).
    margin_s : float
        Samples from this long before the onset on are left out, s.
    """
    ok = airborne_mask(rec) & fault_free_time(rec)
    if rec.onset_s is not None:
        ok &= rec.t_s < rec.onset_s - margin_s
    return ok


def plant_regressors(S, u_f):
    """``[x_f, u_f (4: throttle, aileron mean, elevator, rudder), 1]`` from the signals and filtered inputs.

    Parameters
    ----------
    S : dict
        :func:`~uav_fdi.alfa.signals.flight_signals` of the flight (its ``x_f``: V, m/s, roll, pitch, rad,
        p, q, r, rad/s).
    u_f : ndarray
        Filtered normalised commands (K, 5), order :data:`~uav_fdi.alfa.reader.ACTUATORS` (throttle 0..1,
        surfaces -1..1).
    """
    u4 = np.column_stack([u_f[:, 0], 0.5 * (u_f[:, 1] + u_f[:, 2]), u_f[:, 3], u_f[:, 4]])
    return np.column_stack([S["x_f"], u4, np.ones(len(u4))])


def _stack(records, use_commands=True):
    Zs, Ys, G = [], [], []
    for i, rec in enumerate(records):
        S = flight_signals(rec)
        u_f = logged_commands_f(rec)
        Z = plant_regressors(S, u_f)
        Y = np.column_stack([S["xdot_f"], S["acc_f"]])
        m = fault_free_mask(rec) & np.all(np.isfinite(Z), 1) & np.all(np.isfinite(Y), 1)
        Zs.append(Z[m])
        Ys.append(Y[m])
        G.append(np.full(m.sum(), i))
    return np.vstack(Zs), np.vstack(Ys), np.concatenate(G)


@dataclass
class PlantModel:
    """Identified linear model ``x' = A x + B u + c``, ``f = C_f x + D_f u + c_f``.

    ``u`` has the five actuators of :data:`~uav_fdi.alfa.reader.ACTUATORS`
    (normalised PWM: throttle 0..1, surfaces -1..1).

    Attributes
    ----------
    A : ndarray
        State matrix (6, 6), states :data:`STATES` (m/s, rad, rad, rad/s, rad/s, rad/s): unit of the state
        derivative per unit of the state.
    B : ndarray
        Input matrix (6, 5): state derivative (m/s^2, rad/s, rad/s^2) per unit normalised command; the two
        aileron columns are each half of the identified aileron-mean column.
    c : ndarray
        Constant term of ``x'`` (6,), m/s^2, rad/s, rad/s^2.
    C_f : ndarray
        Specific force (FRD, m/s^2) per unit of each state (3, 6).
    D_f : ndarray
        Specific force (m/s^2) per unit normalised command (3, 5).
    c_f : ndarray
        Constant term of ``f`` (3,), m/s^2.
    sigma : ndarray
        Residual standard deviation (9,) of the six ``x'`` equations (their units) and the three ``f``
        equations (m/s^2), on held-out flights (leave one flight out).
    param_std : ndarray
        Standard deviation (9, 11) of each coefficient: rows the equations (``x'``, then ``f``), columns the
        regressors of :func:`plant_regressors` (6 states, throttle, aileron mean, elevator, rudder, 1).
    flights : list of str
        Names of the flights identified on.
    n_samples : int
        Number of samples in the fit.
    tau_s : float
        Time constant of the low-pass the signals were filtered with, s (default
        :data:`~uav_fdi.alfa.signals.LP_TAU_S`).
    """

    A: np.ndarray
    B: np.ndarray
    c: np.ndarray
    C_f: np.ndarray
    D_f: np.ndarray
    c_f: np.ndarray
    sigma: np.ndarray          # residual std of (x', f) equations, held-out flights
    param_std: np.ndarray      # std of each coefficient, rows (x', f), cols regressors
    flights: list
    n_samples: int
    tau_s: float = LP_TAU_S

    def predict(self, x_f, u_f):
        """Predicted ``(x_f', f_f)`` (K, 9) from filtered states and inputs (K, 5)."""
        xdot = x_f @ self.A.T + u_f @ self.B.T + self.c
        f = x_f @ self.C_f.T + u_f @ self.D_f.T + self.c_f
        return np.column_stack([xdot, f])

    def to_dict(self):
        return {"states": list(STATES), "state_units": list(STATE_UNITS), "inputs": list(ACTUATORS),
                "input_units": ["0..1 (PWM 1100..1700 us)"] + ["-1..1 (PWM 1100..1900 us)"] * 4,
                "forces": list(FORCES), "tau_s": self.tau_s,
                "A": self.A.tolist(), "B": self.B.tolist(), "c": self.c.tolist(),
                "C_f": self.C_f.tolist(), "D_f": self.D_f.tolist(), "c_f": self.c_f.tolist(),
                "sigma": self.sigma.tolist(), "param_std": self.param_std.tolist(),
                "flights": self.flights, "n_samples": self.n_samples}

    @classmethod
    def from_dict(cls, d):
        try:
            return cls(A=np.array(d["A"]), B=np.array(d["B"]), c=np.array(d["c"]), C_f=np.array(d["C_f"]),
                       D_f=np.array(d["D_f"]), c_f=np.array(d["c_f"]), sigma=np.array(d["sigma"]),
                       param_std=np.array(d["param_std"]), flights=list(d["flights"]),
                       n_samples=int(d["n_samples"]), tau_s=float(d["tau_s"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise UserInputError(f"alfa model: bad or missing field ({exc}); regenerate it with "
                                 "benchmarks/alfa_eval.py --identify") from None


def _expand_inputs(theta4):
    """4 identified input columns -> 5 actuator columns (each aileron half of the mean's column)."""
    thr, ail, elev, rud = theta4.T
    return np.column_stack([thr, 0.5 * ail, 0.5 * ail, elev, rud])


def identify_plant(records) -> PlantModel:
    """Fit :class:`PlantModel` on the fault-free samples of ``records`` (logged outputs needed).

    Parameters
    ----------
    records : iterable of FlightRecord
        At least 2 flights, read with their logged outputs (``outputs=True``).

    Example
    -------
    >>> identify_plant([])
    Traceback (most recent call last):
    ...
    uav_fdi.errors.UserInputError: alfa: identification needs at least 2 flights, got 0
    """
    records = list(records)
    if len(records) < 2:
        raise UserInputError(f"alfa: identification needs at least 2 flights, got {len(records)}")
    Z, Y, G = _stack(records)
    theta, cov, _ = least_squares(Z, Y)
    # held-out residual std: leave one flight out
    res = np.zeros_like(Y)
    for i in np.unique(G):
        th, _, _ = least_squares(Z[G != i], Y[G != i])
        res[G == i] = Y[G == i] - Z[G == i] @ th
    sigma = res.std(axis=0)
    par_std = np.sqrt(np.outer(np.diag(np.linalg.pinv(Z.T @ Z)), (res ** 2).mean(axis=0))).T
    th = theta.T  # rows: equations (6 x' then 3 f), cols: regressors (6 x, 4 u, 1)
    return PlantModel(A=th[:6, :6], B=_expand_inputs(th[:6, 6:10]), c=th[:6, 10], C_f=th[6:, :6],
                      D_f=_expand_inputs(th[6:, 6:10]), c_f=th[6:, 10], sigma=sigma, param_std=par_std,
                      flights=[r.name for r in records], n_samples=int(Z.shape[0]))


def held_out_fit(records, test_records):
    """Per-equation fit of a model identified on ``records`` on ``test_records``.

    Returns ``{equation: {"r2": ..., "rmse": ..., "std": ...}}`` over the fault-free
    samples of the test flights (R^2 = 1 - var(error) / var(measured)).

    Parameters
    ----------
    records : iterable of FlightRecord
        Flights the model is identified on (:func:`identify_plant`: at least 2, with logged outputs).
    test_records : list of FlightRecord
        Flights it is tested on, with logged outputs; ``rmse`` and ``std`` are in the unit of each equation
        (the state derivatives of :data:`STATES`, then m/s^2).
    """
    model = identify_plant(records)
    Zt, Yt, _ = _stack(test_records)
    x_f = Zt[:, :6]
    u4 = Zt[:, 6:10]
    u5 = np.column_stack([u4[:, 0], u4[:, 1], u4[:, 1], u4[:, 2], u4[:, 3]])
    err = Yt - model.predict(x_f, u5)
    names = [f"d{s}/dt" for s in STATES] + list(FORCES)
    return {n: {"r2": float(1 - err[:, j].var() / Yt[:, j].var()), "rmse": float(np.sqrt((err[:, j] ** 2).mean())),
                "std": float(Yt[:, j].std())} for j, n in enumerate(names)}


def save_model(payload: dict, path) -> Path:
    """Write the identified models (JSON) atomically.

    Parameters
    ----------
    payload : dict
        The JSON-able models (the ``payload`` of :func:`uav_fdi.alfa.model.build`).
    path : path
        Destination file; written through a ``.tmp`` sibling that then replaces it.
    """
    path = Path(path)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(payload, indent=1) + "\n")
    tmp.replace(path)
    return path


def load_model(path=None) -> dict:
    """Read the identified models written by :func:`save_model` (default :func:`model_path`).

    Parameters
    ----------
    path : path, optional
        The model file (default :func:`model_path`).
    """
    path = Path(path) if path else model_path()
    if not path.is_file():
        raise UserInputError(f"alfa: model file {path} does not exist; run benchmarks/alfa_eval.py --identify "
                             "or pass --model FILE")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise UserInputError(f"alfa: model file {path} is not valid JSON ({exc})") from None


#: Outputs of the response model: body rates and specific force.
RESPONSE_OUTPUTS = ("p", "q", "r", "f_x", "f_y", "f_z", "energy", "f_path")
RESPONSE_UNITS = ("rad/s", "rad/s", "rad/s", "m/s^2", "m/s^2", "m/s^2", "m/s^2", "m/s^2")
G0 = 9.80665


def response_regressors(S, u_f):
    """``[throttle, aileron_left, aileron_right, elevator, rudder, roll, |roll|, pitch, airspeed, 1]``.

    Parameters
    ----------
    S : dict
        :func:`~uav_fdi.alfa.signals.flight_signals` of the flight (its ``x_f``: airspeed, m/s, roll and
        pitch, rad).
    u_f : ndarray
        Filtered normalised commands (K, 5), order :data:`~uav_fdi.alfa.reader.ACTUATORS` (throttle 0..1,
        surfaces -1..1).
    """
    V, phi, th = S["x_f"][:, 0], S["x_f"][:, 1], S["x_f"][:, 2]
    return np.column_stack([u_f, phi, np.abs(phi), th, V, np.ones(len(V))])


def response_measured(S):
    """Measured (filtered) outputs of the response model (K, 8).

    The last two are two measurements of the thrust minus drag per unit mass,
    which a climb or a dive does not move: the specific energy rate over
    airspeed, ``V' + g h' / V`` (m/s^2, from the airspeed and the GPS climb
    rate), and the IMU's specific force along the air path
    (:func:`~uav_fdi.alfa.signals.path_specific_force`).

    Parameters
    ----------
    S : dict
        :func:`~uav_fdi.alfa.signals.flight_signals` of the flight (its ``x_f``, ``xdot_f``, ``acc_f``,
        m/s^2, ``climb_f``, m/s, and ``fpath_f``, m/s^2).
    """
    V = S["x_f"][:, 0]
    energy = S["xdot_f"][:, 0] + G0 * S["climb_f"] / np.where(V > 1.0, V, np.nan)
    return np.column_stack([S["x_f"][:, 3:6], S["acc_f"], energy, S["fpath_f"]])


@dataclass
class ResponseModel:
    """Quasi-steady response ``y = K u + E (roll, |roll|, pitch, airspeed) + e`` of rates, specific force
    and energy rate.

    At the logged rates (servo outputs 3 Hz, IMU 10 Hz) the rate dynamics (roll
    mode ~0.1-0.3 s) are not resolved, so the body rates and the accelerometer
    are modelled as the filtered steady response to the filtered commands.  In
    the fault-free flights the two aileron outputs are equal, so the fit uses
    their mean and each aileron gets half of its column.

    Attributes
    ----------
    K : ndarray
        Input gains (8, 5): rows :data:`RESPONSE_OUTPUTS` (rad/s for p, q, r; m/s^2 for the others), columns
        :data:`~uav_fdi.alfa.reader.ACTUATORS`; output unit per unit normalised command.
    E : ndarray
        State-term gains (8, 5): output unit per rad of roll, of ``|roll|``, per rad of pitch, per m/s of
        airspeed, and the constant term.
    sigma : ndarray
        Held-out (leave one flight out) residual standard deviation (8,) on the fault-free samples, rad/s and
        m/s^2.
    flights : list of str
        Names of the flights identified on.
    """

    K: np.ndarray        # (8, 5) input columns, order ACTUATORS
    E: np.ndarray        # (8, 5) roll, |roll|, pitch, airspeed, 1
    sigma: np.ndarray    # (8,) held-out residual std
    flights: list

    def predict(self, S, u_f):
        Z = response_regressors(S, u_f)
        return Z[:, :5] @ self.K.T + Z[:, 5:] @ self.E.T

    def to_dict(self):
        return {"outputs": list(RESPONSE_OUTPUTS), "units": list(RESPONSE_UNITS), "inputs": list(ACTUATORS),
                "state_terms": ["roll", "abs_roll", "pitch", "airspeed", "1"], "K": self.K.tolist(),
                "E": self.E.tolist(), "sigma": self.sigma.tolist(), "flights": self.flights}

    @classmethod
    def from_dict(cls, d):
        try:
            return cls(K=np.array(d["K"], dtype=float), E=np.array(d["E"], dtype=float),
                       sigma=np.array(d["sigma"], dtype=float), flights=list(d["flights"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise UserInputError(f"alfa response model: bad or missing field ({exc})") from None


#: Seconds after a failure onset whose logged outputs still enter the response identification.
POST_FAULT_S = 10.0


def response_mask(rec: FlightRecord, post_fault_s: float = POST_FAULT_S):
    """Airborne samples used to identify the response model.

    The logged outputs are what the servos received, also after an injected
    failure (a stuck surface reads its stuck PWM, a cut engine 1100 us), so
    input-output pairs stay valid after the onset: those samples, up to
    ``post_fault_s`` after it, are what separates the left from the right
    aileron and the rudder from the aileron (equal or proportional in fault-free
    flight).
    """
    ok = airborne_mask(rec) & fault_free_time(rec)  # the mislabelled tail: unknown input, left out
    if rec.onset_s is not None:
        ok &= rec.t_s < rec.onset_s + post_fault_s
    return ok


def _response_data(records, post_fault_s=POST_FAULT_S):
    Zs, Ys, G = [], [], []
    for i, rec in enumerate(records):
        S = flight_signals(rec)
        u_f = logged_commands_f(rec)
        Z = response_regressors(S, u_f)
        Y = response_measured(S)
        m = (fault_free_mask(rec) if post_fault_s is None else response_mask(rec, post_fault_s))
        m = m & np.all(np.isfinite(Z), 1) & np.all(np.isfinite(Y), 1)
        Zs.append(Z[m])
        Ys.append(Y[m])
        G.append(np.full(m.sum(), i))
    return np.vstack(Zs), np.vstack(Ys), np.concatenate(G)


def identify_response(records, post_fault_s=POST_FAULT_S) -> ResponseModel:
    """Fit :class:`ResponseModel` on ``records`` (logged outputs needed; see :func:`response_mask`).

    The residual std ``sigma`` is that of leave-one-flight-out predictions on
    the fault-free samples.

    Parameters
    ----------
    records : iterable of FlightRecord
        At least 2 flights, read with their logged outputs (``outputs=True``).
    post_fault_s : float
        Samples up to this long after a failure onset enter the fit, s (default :data:`POST_FAULT_S`).
    """
    records = list(records)
    if len(records) < 2:
        raise UserInputError(f"alfa: identification needs at least 2 flights, got {len(records)}")
    Z, Y, G = _response_data(records, post_fault_s)
    Zf, Yf, Gf = _response_data(records, None)  # fault-free samples only
    blocks = [(Z[G == i], Y[G == i]) for i in range(len(records))]
    theta, _ = loo_least_squares(blocks)
    G_all = sum(Zi.T @ Zi for Zi, _ in blocks)
    b_all = sum(Zi.T @ Yi for Zi, Yi in blocks)
    res = []
    for i, (Zi, Yi) in enumerate(blocks):  # held-out residual on the fault-free samples of flight i
        th = np.linalg.solve(G_all - Zi.T @ Zi + 1e-9 * np.eye(len(G_all)), b_all - Zi.T @ Yi)
        res.append(Yf[Gf == i] - Zf[Gf == i] @ th)
    res = np.vstack(res)
    th = theta.T
    return ResponseModel(K=th[:, :5], E=th[:, 5:], sigma=res.std(axis=0), flights=[r.name for r in records])


def response_fit(model: ResponseModel, test_records):
    """Per-output fit of ``model`` on the fault-free samples of ``test_records`` (with their logged outputs).

    Parameters
    ----------
    model : ResponseModel
        The model tested.
    test_records : list of FlightRecord
        Test flights, read with their logged outputs; ``rmse`` and ``std`` are in each output's unit (rad/s,
        m/s^2).
    """
    Z, Y, _ = _response_data(test_records, None)
    err = Y - (Z[:, :5] @ model.K.T + Z[:, 5:] @ model.E.T)
    return {n: {"r2": float(1 - err[:, j].var() / Y[:, j].var()), "rmse": float(np.sqrt((err[:, j] ** 2).mean())),
                "std": float(Y[:, j].std())} for j, n in enumerate(RESPONSE_OUTPUTS)}
