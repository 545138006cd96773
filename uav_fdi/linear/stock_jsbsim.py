"""Trim and linearise an imported stock JSBSim model (m actuators) about straight and level flight.

The aircraft is one written by ``uav-fdi aircraft import-jsbsim``
(:mod:`uav_fdi.aircraft.jsbsim_import`); the model is flown as it is, on JSBSim's own planet (a rotating
WGS84 Earth) and atmosphere, with only the integrators set to third-order Adams-Bashforth (as
:class:`~uav_fdi.dynamics.jsbsim_backend.JSBSimBackend` does).

States and inputs
-----------------
X = [phi, theta, V, alpha, beta, p, q, r, Z] as the package defines them (SI, Z down = -altitude); the
derivatives are JSBSim's body accelerations (``accelerations/udot-ft_sec2`` ... ``rdot-rad_sec2``) through
the flat-earth kinematics of :meth:`JSBSimBackend.x_derivatives` (the Earth's rotation, 7.3e-5 rad/s, is
in JSBSim's accelerations but not in the kinematic rows).  U has one entry per ``[[actuator]]``: a surface's
position in rad (the mean of sign x position over its ganged group: the aileron's is (left - right) / 2),
an engine's throttle position 0..1.  The commands are JSBSim's ``-cmd-norm`` properties; each derivative
evaluation sets X and the commands as the initial condition and runs every model once at dt = 0 with the
FCS in trim mode (actuators pass their input: no lag, rate limit or hysteresis), then brings the engines
to their steady state for those inputs (``FGPropulsion::GetSteadyState``, as FGTrim does): the engine and
propeller speed are quasi-steady, not states.

Trim: JSBSim's FGTrim (``do_trim(FULL)``: straight and level, wings level by roll angle, zero sideslip),
which drives the throttles together, ``fcs/pitch-trim-cmd-norm``, ``fcs/aileron-cmd-norm`` and
``fcs/rudder-cmd-norm``; the pitch, roll and yaw trim commands are then folded into the elevator, aileron
and rudder commands (when the FCS sums them, which is checked: the positions must not move), and the point
is polished by Newton iterations on the package's own residuals (udot, vdot, wdot, pdot, qdot, rdot).

Linearisation: central differences of those derivatives (the package's own, not JSBSim's
FGLinearization, whose states differ): A with :data:`STATE_STEPS`, B by perturbing each command and
dividing by the change of that actuator's position U that JSBSim itself produced (so the command-to-position
map, gains, asymmetric ranges and biases included, need not be inverted).

Example
-------
>>> import tempfile, pathlib
>>> from uav_fdi.aircraft.jsbsim_import import import_jsbsim_model
>>> folder = pathlib.Path(tempfile.mkdtemp()) / "c172x"
>>> _ = import_jsbsim_model("c172x", folder)
>>> d = trim_and_linearize_stock(folder, 50.0, 100.0)
>>> len(d["input_names"]), len(d["B"]), len(d["B"][0])
(4, 9, 4)
"""

from __future__ import annotations

import math
import shutil
import tempfile
import weakref

import numpy as np

from uav_fdi import defaults
import uav_fdi
from uav_fdi.aircraft.jsbsim_import import ImportedAircraft, load_imported_aircraft
from uav_fdi.dynamics.interface import STATE_NAMES, STATE_UNITS
from uav_fdi.dynamics.jsbsim_backend import CapturingLogger, JSBSimBackend, JSBSimError, load_fdm
from uav_fdi.errors import TrimError, UserInputError
from uav_fdi.linear.trim import validate_condition

__all__ = ["STATE_STEPS", "StockJSBSim", "trim_stock", "linearize_stock", "trim_and_linearize_stock",
           "no_builtin_message"]

import jsbsim  # noqa: E402 - after the package imports (jsbsim_backend sets JSBSIM_DEBUG first)

FT = 0.3048
#: Central-difference half-steps of X: angles 1e-4 rad, V 1e-2 m/s, rates 1e-4 rad/s, Z 1 m (larger than
#: linearize.STATE_STEPS: the engine's steady state is solved to 1e-4 lbf of thrust at every evaluation).
STATE_STEPS = np.array([1e-4, 1e-4, 1e-2, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1.0])
#: Central-difference half-steps of the commands: surfaces 1e-3 (of -1..1), throttles 2e-3 (of 0..1).
_CMD_STEP = {"surface": 1e-3, "engine": 2e-3}
_TRIM_CMDS = {"elevator": "fcs/pitch-trim-cmd-norm", "aileron": "fcs/roll-trim-cmd-norm",
              "rudder": "fcs/yaw-trim-cmd-norm"}
_STATE_PROPS = ("attitude/phi-rad", "attitude/theta-rad", "velocities/vt-fps", "aero/alpha-rad", "aero/beta-rad",
                "velocities/p-rad_sec", "velocities/q-rad_sec", "velocities/r-rad_sec", "position/h-sl-ft")
_ACC = tuple(f"accelerations/{a}" for a in ("udot-ft_sec2", "vdot-ft_sec2", "wdot-ft_sec2", "pdot-rad_sec2",
                                           "qdot-rad_sec2", "rdot-rad_sec2"))
_ACC_SCALE = np.array([FT, FT, FT, 1.0, 1.0, 1.0])
_RESIDUAL_NAMES = ("udot_mps2", "vdot_mps2", "wdot_mps2", "pdot_rads2", "qdot_rads2", "rdot_rads2")


def no_builtin_message(name: str) -> str:
    """The error of ``--backend builtin`` for an imported aircraft.

    Parameters
    ----------
    name : str
        The aircraft's name.
    """
    return f"aircraft {name} has no built-in back-end (an imported JSBSim model): use --backend jsbsim"


class StockJSBSim:
    """An imported stock JSBSim model: initial conditions, commands, derivatives and stepping.

    Parameters
    ----------
    aircraft : str, Path or ImportedAircraft
        The imported aircraft's folder (or the loaded aircraft).
    rate_hz : float
        Integration rate of :meth:`step` (dt = 1 / rate_hz).
    gear_up : bool
        Retract the landing gear (``gear/gear-cmd-norm`` = 0; no effect on a fixed gear).
    """

    name = "jsbsim"

    def __init__(self, aircraft, rate_hz: float = defaults.RATE_HZ, gear_up: bool = True):
        self.ac = aircraft if isinstance(aircraft, ImportedAircraft) else load_imported_aircraft(aircraft)
        if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0):
            raise UserInputError(f"rate_hz: expected a positive number, got {rate_hz!r}")
        self.dt = 1.0 / float(rate_hz)
        self.gear_up = bool(gear_up)
        self.logger = CapturingLogger()
        self._tmp = tempfile.mkdtemp(prefix="uav_fdi_stock_")
        self._finalizer = weakref.finalize(self, shutil.rmtree, self._tmp, True)
        self.held: dict = {}  # background command properties (trims that could not be folded)
        self._load()

    # ------------------------------------------------------------- model

    def _load(self) -> None:
        jsbsim.set_logger(self.logger)
        fdm = load_fdm(self.ac.jsbsim_root, self.ac.model, self.ac.model_path, self._tmp, self.dt, self.logger)
        self.fdm = fdm
        pm = fdm.get_property_manager()
        missing = [p for a in self.ac.actuators for p in (a.command, *a.positions) if not pm.hasNode(p)]
        if missing:
            raise UserInputError(f"aircraft {self.ac.name}: the JSBSim model has no propert(ies) "
                                 f"{', '.join(missing)}; correct [[actuator]] command/positions in "
                                 f"{self.ac.folder / 'aircraft.toml'}")
        self._cmd = [pm.get_node(a.command) for a in self.ac.actuators]
        self._pos = [[pm.get_node(p) for p in a.positions] for a in self.ac.actuators]
        self._signs = [np.array(a.position_signs) for a in self.ac.actuators]
        self._state = [pm.get_node(p) for p in _STATE_PROPS]
        self._acc = [pm.get_node(p) for p in _ACC]
        self._start_engines()

    def _start_engines(self) -> None:
        fdm = self.fdm
        n = fdm.get_propulsion().get_num_engines()
        for i in range(n):
            fdm[f"fcs/mixture-cmd-norm[{i}]"] = 1.0
        if n:
            fdm["propulsion/set-running"] = -1
        if self.gear_up:
            fdm["gear/gear-cmd-norm"] = 0.0

    @property
    def m(self) -> int:
        """Number of actuators."""
        return len(self.ac.actuators)

    def set_commands(self, cmd) -> None:
        """Set the m JSBSim commands (``-cmd-norm``; the held background commands too).

        Parameters
        ----------
        cmd : array_like (m,)
            One command per actuator, in the order of ``[[actuator]]``.
        """
        cmd = np.asarray(cmd, float).reshape(self.m)
        if not np.all(np.isfinite(cmd)):
            raise UserInputError(f"commands must be finite, got {cmd}")
        for prop, v in self.held.items():
            self.fdm[prop] = v
        for node, v in zip(self._cmd, cmd.tolist()):
            node.set_double_value(v)

    def commands(self) -> np.ndarray:
        """The m commands now set."""
        return np.array([n.get_double_value() for n in self._cmd])

    def positions(self) -> np.ndarray:
        """U: each actuator's position (mean of sign x position over its group; rad or fraction)."""
        return np.array([float(np.mean(s * [n.get_double_value() for n in nodes]))
                         for s, nodes in zip(self._signs, self._pos)])

    def state(self) -> np.ndarray:
        """X = [phi, theta, V, alpha, beta, p, q, r, Z] (SI)."""
        s = [n.get_double_value() for n in self._state]
        return np.array([s[0], s[1], s[2] * FT, s[3], s[4], s[5], s[6], s[7], -s[8] * FT])

    def _run_ic(self) -> None:
        mark = self.logger.mark()
        try:
            ok = self.fdm.run_ic()
        except jsbsim.BaseError as exc:
            raise JSBSimError(f"JSBSim run_ic failed: {exc}", self.logger.text(mark)) from None
        if not ok:
            raise JSBSimError("JSBSim run_ic failed", self.logger.text(mark))

    def set_ic(self, x, cmd, steady_engines: bool = True) -> None:
        """Set X as the initial condition and the commands, run every model once (trim mode, dt = 0).

        Parameters
        ----------
        x : array_like (9,)
            The state.
        cmd : array_like (m,)
            The commands.
        steady_engines : bool
            Bring the engines to their steady state for these inputs, then run the models again.
        """
        jsbsim.set_logger(self.logger)
        x = np.asarray(x, float).reshape(9)
        if not np.all(np.isfinite(x)) or x[2] <= 0:
            raise UserInputError(f"x: state must be finite with positive airspeed, got {x}")
        phi, theta, V, alpha, beta, p, q, r, Z = map(float, x)
        fdm = self.fdm
        self.set_commands(cmd)
        fdm["ic/h-sl-ft"] = -Z / FT
        fdm["ic/vt-fps"] = V / FT
        fdm["ic/alpha-rad"] = alpha
        fdm["ic/beta-rad"] = beta
        fdm["ic/phi-rad"] = phi
        fdm["ic/theta-rad"] = theta
        fdm["ic/psi-true-rad"] = 0.0
        fdm["ic/p-rad_sec"] = p
        fdm["ic/q-rad_sec"] = q
        fdm["ic/r-rad_sec"] = r
        fdm.set_trim_status(True)
        try:
            self._run_ic()
            if steady_engines and fdm.get_propulsion().get_num_engines():
                fdm.get_propulsion().get_steady_state()
                self._run_ic()
        finally:
            fdm.set_trim_status(False)

    def evaluate(self, x, cmd) -> tuple[np.ndarray, np.ndarray]:
        """(dX/dt, U) at state X with commands ``cmd`` (actuators bypassed, engines steady).

        Parameters
        ----------
        x : array_like (9,)
            The state.
        cmd : array_like (m,)
            The commands.
        """
        acc = self.body_accelerations(x, cmd)
        return JSBSimBackend.x_derivatives(np.asarray(x, float), acc), self.positions()

    def body_accelerations(self, x, cmd) -> np.ndarray:
        """(udot, vdot, wdot, pdot, qdot, rdot), SI, at X with commands ``cmd``.

        Parameters
        ----------
        x : array_like (9,)
            The state.
        cmd : array_like (m,)
            The commands.
        """
        self.set_ic(x, cmd)
        return np.array([n.get_double_value() for n in self._acc]) * _ACC_SCALE

    def step(self, n: int = 1) -> None:
        """Advance ``n`` steps of ``dt``.

        Parameters
        ----------
        n : int
            Number of steps.
        """
        jsbsim.set_logger(self.logger)
        for _ in range(int(n)):
            try:
                ok = self.fdm.run()
            except jsbsim.BaseError as exc:
                raise JSBSimError(f"JSBSim run failed: {exc}", self.logger.text()) from None
            if not ok:
                raise JSBSimError("JSBSim run returned False", self.logger.text())

    def __getitem__(self, prop: str) -> float:
        """Read any JSBSim property."""
        return self.fdm[prop]


def _gamma_theta(alpha: float, phi: float) -> float:
    """Pitch angle of level flight (flight-path angle 0) at zero sideslip: tan(theta) = cos(phi) tan(alpha)."""
    return math.atan2(math.sin(alpha) * math.cos(phi), math.cos(alpha))


def trim_stock(model: StockJSBSim, airspeed_mps: float, altitude_m: float, polish: bool = True) -> dict:
    """Straight and level trim of an imported model with FGTrim, trims folded into the commands, polished.

    Parameters
    ----------
    model : StockJSBSim
        The model (left at the trim).
    airspeed_mps : float
        True airspeed, m/s.
    altitude_m : float
        Altitude above sea level, m.
    polish : bool
        Newton iterations on (udot, vdot, wdot, pdot, qdot, rdot) after FGTrim.

    Returns
    -------
    dict
        ``x`` (9,), ``cmd`` (m,) the commands, ``u`` (m,) the positions U, ``residual`` (dict, SI),
        ``max_residual``, ``fgtrim_residual`` (FGTrim's own point, dict), ``held`` (background properties),
        ``method``.

    Raises
    ------
    TrimError
        FGTrim failed (its message is quoted) or the trim needs a command beyond its limits.
    """
    validate_condition(airspeed_mps, altitude_m, 0.0)
    V, h = float(airspeed_mps), float(altitude_m)
    fdm = model.fdm
    acts = model.ac.actuators
    jsbsim.set_logger(model.logger)
    mark = model.logger.mark()
    fdm["ic/h-sl-ft"] = h / FT
    fdm["ic/vt-fps"] = V / FT
    fdm["ic/gamma-rad"] = 0.0
    fdm["ic/beta-rad"] = 0.0
    fdm["ic/psi-true-rad"] = 0.0
    model.set_commands([0.5 if a.kind == "engine" else 0.0 for a in acts])
    try:
        model._run_ic()
        model._start_engines()  # after the first run_ic: a piston engine started before it is not running
        model._run_ic()
        fdm.do_trim(1)  # FULL
    except (jsbsim.BaseError, JSBSimError) as exc:
        said = model.logger.text(mark).strip()
        raise TrimError(f"aircraft {model.ac.name}: JSBSim's FGTrim found no straight and level trim at "
                        f"{V:g} m/s, {h:g} m ({str(exc).strip() or type(exc).__name__}"
                        f"{'; JSBSim said: ' + said.splitlines()[-1] if said else ''}); try another "
                        "--airspeed-mps (the model's cruise range)") from None
    x = model.state()
    x[8] = -h
    cmd = model.commands()
    # fold the pitch/roll/yaw trims into the commands when the FCS sums them (the positions must not move)
    trims = {p: float(fdm[p]) for p in _TRIM_CMDS.values()}
    model.held = dict(trims)
    fg_res = model.body_accelerations(x, cmd)
    u_fg = model.positions()
    folded = cmd.copy()
    for j, a in enumerate(acts):
        tp = _TRIM_CMDS.get(a.name)
        if tp is not None and a.command == f"fcs/{a.name}-cmd-norm":
            folded[j] = cmd[j] + trims[tp]
    model.held = {p: 0.0 for p in trims}
    model.set_ic(x, folded)
    if np.all(np.abs(model.positions() - u_fg) < 1e-9):
        cmd = folded
    else:  # the FCS does not simply sum them: FGTrim's trim commands stay as background
        model.held = dict(trims)
    method = "fgtrim"
    if polish:
        x, cmd = _polish(model, x, cmd)
        method = "fgtrim+newton"
    acc = model.body_accelerations(x, cmd)
    u = model.positions()
    for j, a in enumerate(acts):
        if not a.min - 1e-9 <= u[j] <= a.max + 1e-9 or abs(cmd[j]) > 1.0 + 1e-9:
            raise TrimError(f"aircraft {model.ac.name}: the trim at {V:g} m/s needs {a.name} at "
                            f"{u[j]:.4g} (command {cmd[j]:.4g}), beyond its limits; try another --airspeed-mps")
    res = dict(zip(_RESIDUAL_NAMES, map(float, acc)))
    return {"x": x, "cmd": cmd, "u": u, "residual": res, "max_residual": float(np.max(np.abs(acc))),
            "fgtrim_residual": dict(zip(_RESIDUAL_NAMES, map(float, fg_res))),
            "held": {k: v for k, v in model.held.items() if v != 0.0}, "method": method}


def _polish(model: StockJSBSim, x, cmd, iterations: int = 6, tol: float = 1e-7):
    """Newton on z = (alpha, phi, throttles together, elevator, aileron, rudder commands): zero accelerations."""
    acts = model.ac.actuators
    eng = [j for j, a in enumerate(acts) if a.kind == "engine"]
    surf = {a.name: j for j, a in enumerate(acts) if a.kind == "surface"}
    cols = [surf[n] for n in ("elevator", "aileron", "rudder") if n in surf]
    V, Z = float(x[2]), float(x[8])

    def build(z):
        alpha, phi = z[0], z[1]
        xx = np.array([phi, _gamma_theta(alpha, phi), V, alpha, 0.0, 0.0, 0.0, 0.0, Z])
        c = np.array(cmd, float)
        k = 2
        if eng:
            c[eng] = np.asarray(cmd)[eng] + z[k]
            k += 1
        for j in cols:
            c[j] = z[k]
            k += 1
        return xx, c

    z = np.concatenate([[x[3], x[0]], [0.0] if eng else [], [cmd[j] for j in cols]])
    if len(z) != 6:  # not square (no engine, or a surface missing): FGTrim's point as it is
        return x, cmd
    steps = np.array([1e-5, 1e-5, 1e-4] + [1e-4] * len(cols))
    best = None
    for _ in range(iterations):
        xx, c = build(z)
        r = model.body_accelerations(xx, c)
        if best is None or np.max(np.abs(r)) < best[0]:
            best = (float(np.max(np.abs(r))), xx, c)
        if np.max(np.abs(r)) < tol:
            break
        J = np.empty((6, 6))
        for i in range(6):
            dz = np.zeros(6)
            dz[i] = steps[i]
            J[:, i] = (model.body_accelerations(*build(z + dz)) - model.body_accelerations(*build(z - dz))) / (2 * steps[i])
        try:
            z = z - np.linalg.solve(J, r)
        except np.linalg.LinAlgError:
            break
    xx, c = build(z)
    r = model.body_accelerations(xx, c)
    if np.max(np.abs(r)) < best[0]:
        best = (float(np.max(np.abs(r))), xx, c)
    return best[1], best[2]


def linearize_stock(model: StockJSBSim, x0, cmd0, x_steps=STATE_STEPS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A (9x9) and B (9xm) of an imported model about (x0, cmd0) by central differences.

    Parameters
    ----------
    model : StockJSBSim
        The model.
    x0 : array_like (9,)
        The trim state.
    cmd0 : array_like (m,)
        The trim commands.
    x_steps : array_like (9,)
        Half-steps of the states.

    Returns
    -------
    A : ndarray (9, 9)
    B : ndarray (9, m)
        Per unit of each actuator's position U (rad, or throttle fraction).
    u_per_cmd : ndarray (m,)
        dU/d(command) of each actuator at the trim, as JSBSim's FCS maps it.
    """
    x0, cmd0 = np.asarray(x0, float), np.asarray(cmd0, float)
    A = np.empty((9, 9))
    for j in range(9):
        dx = np.zeros(9)
        dx[j] = x_steps[j]
        fp, _ = model.evaluate(x0 + dx, cmd0)
        fm, _ = model.evaluate(x0 - dx, cmd0)
        A[:, j] = (fp - fm) / (2 * x_steps[j])
    m = model.m
    B = np.empty((9, m))
    slope = np.empty(m)
    for j, a in enumerate(model.ac.actuators):
        h = _CMD_STEP[a.kind]
        lo, hi = (-1.0, 1.0) if a.kind == "surface" else (0.0, 1.0)
        cp, cm = cmd0.copy(), cmd0.copy()
        cp[j] = min(cmd0[j] + h, hi)
        cm[j] = max(cmd0[j] - h, lo)
        fp, up = model.evaluate(x0, cp)
        fm, um = model.evaluate(x0, cm)
        du = up[j] - um[j]
        if abs(du) < 1e-12:
            raise UserInputError(f"aircraft {model.ac.name}: the {a.name} command {a.command} does not move its "
                                 f"positions ({', '.join(a.positions)}) at the trim (saturated or not connected); "
                                 "check [[actuator]] in aircraft.toml or trim at another airspeed")
        others = np.delete(up - um, j)
        if others.size and np.max(np.abs(others)) > 1e-6 * abs(du):
            raise UserInputError(f"aircraft {model.ac.name}: the {a.name} command also moves other actuators' "
                                 "positions; each [[actuator]] must own its positions")
        B[:, j] = (fp - fm) / du
        slope[j] = du / (cp[j] - cm[j])
    return A, B, slope


def trim_and_linearize_stock(aircraft, airspeed_mps: float, altitude_m: float = 100.0,
                             rate_hz: float = defaults.RATE_HZ) -> dict:
    """Trim and linearise an imported JSBSim model; the trim JSON's dict (m inputs, ``backend = "jsbsim"``).

    Parameters
    ----------
    aircraft : str, Path or ImportedAircraft
        The imported aircraft's folder.
    airspeed_mps : float
        True airspeed, m/s.
    altitude_m : float
        Altitude above sea level, m.
    rate_hz : float
        JSBSim's rate (it matters only for stepping the model later).

    Returns
    -------
    dict
        The keys of :meth:`uav_fdi.linear.linearize.LinearModel.to_dict` (``input_names`` the m actuators,
        ``u`` their positions, B 9 x m) plus ``aircraft_folder`` and ``actuator_commands`` (per actuator: the
        command property, its trim value ``cmd``, ``u_per_cmd`` dU/dcommand at the trim) and ``held``
        (background command properties, usually empty).
    """
    model = aircraft if isinstance(aircraft, StockJSBSim) else StockJSBSim(aircraft, rate_hz=rate_hz)
    t = trim_stock(model, airspeed_mps, altitude_m)
    A, B, slope = linearize_stock(model, t["x"], t["cmd"])
    model.set_ic(t["x"], t["cmd"])  # left at the trim
    acts = model.ac.actuators
    res = dict(t["residual"])
    res["zdot_mps"] = float(JSBSimBackend.x_derivatives(t["x"], [res[k] for k in _RESIDUAL_NAMES])[8])
    return {
        "aircraft": model.ac.name,
        "backend": "jsbsim",
        "package_version": uav_fdi.__version__,
        "flight_condition": {"airspeed_mps": float(airspeed_mps), "altitude_m": float(altitude_m), "bank_deg": 0.0,
                             "turn_rate_rad_s": 0.0},
        "trim_method": t["method"],
        "state_names": list(STATE_NAMES),
        "state_units": list(STATE_UNITS),
        "input_names": [a.name for a in acts],
        "input_units": ["1" if a.kind == "engine" else "rad" for a in acts],
        "x": t["x"].tolist(),
        "u": t["u"].tolist(),
        "residual": res,
        "A": A.tolist(),
        "B": B.tolist(),
        "aircraft_folder": str(model.ac.folder),
        "actuator_commands": [{"name": a.name, "command": a.command, "cmd": float(c), "u_per_cmd": float(s)}
                              for a, c, s in zip(acts, t["cmd"], slope)],
        "held": t["held"],
    }
