"""JSBSim back-end: the generated aircraft model flown by JSBSim.

Loads ``aircraft/<name>/jsbsim/`` (written by :mod:`uav_fdi.aircraft.jsbsim_xml`)
with its own root folder; nothing is written into the jsbsim package folder
(output goes to a private temporary directory and is disabled).

Silent by default: a thread-local :class:`jsbsim.FGLogger` subclass captures
every JSBSim message; errors become :class:`JSBSimError` carrying the captured
text (``.jsbsim_log``).

Differences from the flat-earth built-in model (see also jsbsim_xml):

* the planet is a non-rotating sphere of radius 1e9 m, GM = g0 R^2: no
  Coriolis or centrifugal terms; gravity is g0 (R / (R + h))^2 (2e-7 below g0
  at 100 m); the local level frame turns by V / R (2.5e-8 rad/s at 25 m/s);
* JSBSim's 1976 standard atmosphere (sea-level pressure set to 101325 Pa, but
  its own gas constant, and altitude taken as geometric and converted to
  geopotential) rather than :func:`uav_fdi.dynamics.atmosphere.isa_density`:
  density 2.9e-6 higher at 100 m, 6.5e-5 at 2000 m;
* JSBSim integrates with third-order Adams-Bashforth (set here for all four
  integrators; its defaults use rectangular Euler for the body rates) rather
  than RK4, and its actuator lag is discretised with Tustin's rule;
* with turbulence, V, alpha, beta and the aerodynamic rates are relative to the
  moving air mass.

Example
-------
>>> import numpy as np
>>> b = JSBSimBackend("aerosonde")
>>> x = np.array([0, 0.05, 25.0, 0.05, 0, 0, 0, 0, -100.0])
>>> b.reset(x, np.array([0.3, 0, 0, 0, 0, 0]))
>>> round(float(b.state()[2]), 6)
25.0
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import weakref

import numpy as np

os.environ.setdefault("JSBSIM_DEBUG", "0")  # before the first FGFDMExec: no banner

import jsbsim  # noqa: E402

from uav_fdi import defaults
from uav_fdi.aircraft.jsbsim_xml import (  # noqa: E402
    FT,
    PLANET_RADIUS_M,
    check_generated,
    jsbsim_root,
    surface_property_base,
)
from uav_fdi.aircraft.params import ACTUATOR_NAMES, load_aircraft  # noqa: E402
from uav_fdi.errors import UserInputError  # noqa: E402

__all__ = ["JSBSimBackend", "JSBSimError", "TURBULENCE_LEVELS", "FAULT_KINDS", "CapturingLogger", "load_fdm"]

#: turbulence name -> (Milspec severity, wind speed at 20 ft AGL in ft/s), MIL-F-8785C
TURBULENCE_LEVELS = {"none": (0, 0.0), "light": (3, 25.0), "moderate": (4, 50.0), "severe": (6, 75.0)}
FAULT_KINDS = ("stuck", "hardover", "zero", "effectiveness", "bias")

_ACC = tuple(
    f"accelerations/{a}" for a in ("udot-ft_sec2", "vdot-ft_sec2", "wdot-ft_sec2", "pdot-rad_sec2",
                                   "qdot-rad_sec2", "rdot-rad_sec2")
)
_ACC_SCALE = np.array([FT, FT, FT, 1.0, 1.0, 1.0])
#: Aerodynamic and propulsive body forces (lbf): the specific force without gravity.
_FORCES = tuple(f"forces/fb{a}-{src}-lbs" for src in ("aero", "prop") for a in "xyz")
LBF = 4.4482216152605  # N
_STANDARD_CMDS = (
    "fcs/aileron-cmd-norm", "fcs/elevator-cmd-norm", "fcs/rudder-cmd-norm",
    "fcs/roll-trim-cmd-norm", "fcs/pitch-trim-cmd-norm", "fcs/yaw-trim-cmd-norm",
)



def load_fdm(root, model: str, shown, output_dir, dt: float, logger) -> "jsbsim.FGFDMExec":
    """A fresh FGFDMExec of ``model`` under the JSBSim root ``root``, output off, at ``dt``.

    JSBSim's defaults integrate the body rates with rectangular Euler, which at 100 Hz puts 6 % errors on a pitch
    doublet; third-order Adams-Bashforth for all four integrators brings JSBSim within 1 % of the RK4 built-in
    model (stable for |lambda| dt < 0.54: the 21 rad/s roll mode down to 40 Hz).

    Parameters
    ----------
    root : str or Path
        The JSBSim root (``aircraft/``, ``engine/``, ``systems/``).
    model : str
        The model's name (``aircraft/<model>/<model>.xml``).
    shown : str or Path
        The model as the error message names it.
    output_dir : str or Path
        JSBSim's output path (a private temporary folder: nothing is written there with output off).
    dt : float
        The integration step, s.
    logger : CapturingLogger
        JSBSim's messages, quoted in the error.

    Raises
    ------
    JSBSimError
        JSBSim could not load the model.
    """
    mark = logger.mark()
    try:
        fdm = jsbsim.FGFDMExec(str(root))
        fdm.set_debug_level(0)
        fdm.set_output_path(str(output_dir))
        ok = fdm.load_model(model)
    except jsbsim.BaseError as exc:
        raise JSBSimError(f"JSBSim could not load {shown}: {exc}", logger.text(mark)) from None
    if not ok:
        raise JSBSimError(f"JSBSim could not load {shown}", logger.text(mark))
    fdm.disable_output()
    fdm.set_dt(dt)
    for prop in _INTEGRATORS:
        fdm[prop] = _ADAMS_BASHFORTH_3
    return fdm


def _generate_hint(aircraft, ac) -> str:
    """The command that regenerates ``ac``'s JSBSim files (works when copied)."""
    import shlex

    from uav_fdi.aircraft.params import aircraft_root

    name = str(aircraft)
    arg = name if (aircraft_root() / name).resolve() == ac.folder.resolve() else str(ac.folder)
    return f"uav-fdi aircraft generate --aircraft {shlex.quote(arg)}"

class JSBSimError(RuntimeError):
    """A JSBSim failure; ``jsbsim_log`` holds JSBSim's captured messages.

    Parameters
    ----------
    message : str
        What failed.
    jsbsim_log : str
        JSBSim's captured messages.
    """

    def __init__(self, message: str, jsbsim_log: str = ""):
        full = message if not jsbsim_log.strip() else f"{message}\nJSBSim said:\n{jsbsim_log.strip()}"
        super().__init__(full)
        self.jsbsim_log = jsbsim_log


class CapturingLogger(jsbsim.FGLogger):
    """JSBSim logger that keeps the last messages instead of printing them.

    Parameters
    ----------
    keep : int
        How many of the last messages to keep.
    """

    def __init__(self, keep: int = 200):
        super().__init__()
        self.records: list[tuple[int, str]] = []
        self._keep = keep
        self._level = 0
        self._parts: list[str] = []

    def set_level(self, level):
        self._level = int(level)
        self._parts = []

    def file_location(self, filename, line):
        self._parts.append(f"{filename}:{line}: ")

    def message(self, message):
        self._parts.append(str(message))

    def format(self, format):  # noqa: A002 - JSBSim's name
        pass

    def flush(self):
        text = "".join(self._parts).strip()
        self._parts = []
        if text:
            self.records.append((self._level, text))
            del self.records[: -self._keep]

    def text(self, since: int = 0, min_level: int = 0) -> str:
        return "\n".join(t for lvl, t in self.records[since:] if lvl >= min_level)

    def mark(self) -> int:
        return len(self.records)


_INTEGRATORS = (
    "simulation/integrator/rate/rotational",
    "simulation/integrator/rate/translational",
    "simulation/integrator/position/rotational",
    "simulation/integrator/position/translational",
)
_ADAMS_BASHFORTH_3 = 4


class JSBSimBackend:
    """The generated aircraft flown by JSBSim, behind the :class:`~uav_fdi.dynamics.interface.Backend` interface.

    Parameters
    ----------
    aircraft : str or Path
        Aircraft folder name under ``aircraft/`` or a path.
    rate_hz : float
        Integration rate (dt = 1 / rate_hz).
    turbulence : {"none", "light", "moderate", "severe"}
        Milspec (Dryden) turbulence, MIL-F-8785C probability-of-exceedance levels.
    seed : int
        Seed of JSBSim's random generator (``simulation/randomseed``), set at
        construction and at every :meth:`reset`.

    Properties
    ----------
    Commands ``fcs/throttle-cmd-norm`` and ``fcs/<s>-cmd-rad``; positions
    ``fcs/throttle-pos-norm`` and ``fcs/<s>-pos-rad``; faults
    ``fcs/<a>-actuator/malfunction/fail_stuck|fail_hardover|fail_zero``,
    ``fcs/<a>-effectiveness`` and ``fcs/<s>-bias-rad`` (``fcs/throttle-bias``),
    with ``<s>`` one of aileron-right, aileron-left, elevator-right,
    elevator-left, rudder.
    """

    name = "jsbsim"

    def __init__(self, aircraft="aerosonde", rate_hz: float = defaults.RATE_HZ, turbulence: str = "none",
                 seed: int = 0):
        if isinstance(rate_hz, bool) or not isinstance(rate_hz, (int, float)) or not math.isfinite(rate_hz) \
                or rate_hz <= 0:
            raise UserInputError(f"rate_hz: expected a positive number, got {rate_hz!r}")
        if turbulence not in TURBULENCE_LEVELS:
            raise UserInputError(
                f"turbulence: unknown level {turbulence!r}; choose one of {', '.join(TURBULENCE_LEVELS)}"
            )
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise UserInputError(f"seed: expected an integer, got {seed!r}")
        self.ac = load_aircraft(aircraft)
        self.dt = 1.0 / float(rate_hz)
        self.turbulence = turbulence
        self.seed = int(seed)
        self.logger = CapturingLogger()
        root = jsbsim_root(self.ac)
        model = root / "aircraft" / self.ac.name / f"{self.ac.name}.xml"
        if not model.is_file():
            raise UserInputError(
                f"aircraft {self.ac.name!r}: no JSBSim model at {model}; generate it with "
                f"`{_generate_hint(aircraft, self.ac)}`"
            )
        stale = check_generated(self.ac)
        if stale:
            raise UserInputError(
                f"aircraft {self.ac.name!r}: the JSBSim model under {root} is out of date with aircraft.toml "
                f"({', '.join(str(p.relative_to(root)) for p in stale)}); regenerate it with "
                f"`{_generate_hint(aircraft, self.ac)}`"
            )
        self._tmp = tempfile.mkdtemp(prefix="uav_fdi_jsbsim_")
        self._finalizer = weakref.finalize(self, shutil.rmtree, self._tmp, True)
        self._root, self._model = root, model
        self.messages_seen = 0
        x0 = np.array([0.0, 0.0, 25.0, 0.0, 0.0, 0.0, 0.0, 0.0, -100.0])
        self.reset(x0, np.zeros(6))

    # ------------------------------------------------------------- internals

    def _load(self) -> None:
        """Create and configure a fresh FGFDMExec (also on every reset: see :meth:`reset`)."""
        self._quiet()
        fdm = load_fdm(self._root, self.ac.name, self._model, self._tmp, self.dt, self.logger)
        fdm["simulation/gravity-model"] = 0  # spherical GM / r^2 (J2 = 0 anyway)
        # ISA sea-level pressure (JSBSim's default 2116.22 psf is 0.54 Pa high)
        fdm.get_atmosphere().set_pressure_SL(jsbsim.ePressure.ePascals, 101325.0)
        self.fdm = fdm
        pm = fdm.get_property_manager()
        self._cmd_nodes = [pm.get_node("fcs/throttle-cmd-norm")] + [
            pm.get_node(surface_property_base(n) + "-cmd-rad") for n in ACTUATOR_NAMES[1:]
        ]
        self._pos_nodes = [pm.get_node("fcs/throttle-pos-norm")] + [
            pm.get_node(surface_property_base(n) + "-pos-rad") for n in ACTUATOR_NAMES[1:]
        ]
        self._state_nodes = [
            pm.get_node(p)
            for p in ("attitude/phi-rad", "attitude/theta-rad", "velocities/vt-fps", "aero/alpha-rad",
                      "aero/beta-rad", "velocities/p-rad_sec", "velocities/q-rad_sec", "velocities/r-rad_sec",
                      "position/h-sl-ft", "attitude/psi-rad", "position/lat-gc-rad", "position/long-gc-rad")
        ]
        self._acc_nodes = [pm.get_node(p) for p in _ACC]
        self._force_nodes = [pm.get_node(p) for p in _FORCES]

    def _quiet(self) -> None:
        """(Re-)install the capturing logger for the calling thread."""
        jsbsim.set_logger(self.logger)

    def _set_turbulence(self) -> None:
        severity, wind_fps = TURBULENCE_LEVELS[self.turbulence]
        fdm = self.fdm
        fdm["simulation/randomseed"] = self.seed
        fdm["atmosphere/turb-type"] = 3 if severity else 0
        fdm["atmosphere/turbulence/milspec/severity"] = severity
        fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = wind_fps

    def _write_commands(self, u) -> None:
        u = np.asarray(u, dtype=float).reshape(6)
        values = u.tolist()
        if not all(map(math.isfinite, values)):
            raise UserInputError(f"u: actuator commands must be finite, got {u}")
        for node, v in zip(self._cmd_nodes, values):
            node.set_double_value(v)

    def _init_state(self, x, u, psi: float = 0.0) -> None:
        """Set the IC to X, psi and the actuators to u, and run the models once."""
        x = np.asarray(x, dtype=float).reshape(9)
        if not np.all(np.isfinite(x)) or x[2] <= 0:
            raise UserInputError(f"x: state must be finite with positive airspeed, got {x}")
        phi, theta, V, alpha, beta, p, q, r, Z = map(float, x)
        fdm = self.fdm
        for prop in _STANDARD_CMDS:
            fdm[prop] = 0.0
        self._write_commands(u)
        fdm["ic/lat-geod-rad"] = 0.0
        fdm["ic/long-gc-rad"] = 0.0
        fdm["ic/h-sl-ft"] = -Z / FT
        # speed and aerodynamic angles first; Euler angles keep the body velocity
        fdm["ic/vt-fps"] = V / FT
        fdm["ic/alpha-rad"] = alpha
        fdm["ic/beta-rad"] = beta
        fdm["ic/phi-rad"] = phi
        fdm["ic/theta-rad"] = theta
        fdm["ic/psi-true-rad"] = float(psi)
        fdm["ic/p-rad_sec"] = p
        fdm["ic/q-rad_sec"] = q
        fdm["ic/r-rad_sec"] = r
        fdm.set_trim_status(True)  # actuators pass their input straight through
        try:
            self._run_ic()
        finally:
            fdm.set_trim_status(False)

    def _run_ic(self) -> None:
        mark = self.logger.mark()
        try:
            ok = self.fdm.run_ic()
        except jsbsim.BaseError as exc:
            raise JSBSimError(f"JSBSim run_ic failed: {exc}", self.logger.text(mark)) from None
        if not ok:
            raise JSBSimError("JSBSim run_ic failed", self.logger.text(mark))

    # ------------------------------------------------------------- interface

    def reset(self, x, u, psi: float = 0.0) -> None:
        """Set X, heading, and actuator positions = commands = u (engine running).

        The FGFDMExec is rebuilt (a few ms): re-seeding ``simulation/randomseed``
        alone left JSBSim's turbulence depending on what ran before the reset
        (FGTrim, derivative evaluations), so two flights from the same trim and
        seed differed.  After a reset the flight depends only on X, u and the seed;
        actuator faults set with :meth:`set_actuator_fault` are cleared.
        """
        self._load()
        self._quiet()
        self._set_turbulence()
        self.fdm["propulsion/set-running"] = -1
        self._init_state(x, u, psi)

    def set_commands(self, u) -> None:
        """Set the six actuator commands (throttle 0..1, surfaces rad)."""
        self._write_commands(u)

    def step(self, n: int = 1) -> None:
        """Advance ``n`` steps of ``dt``."""
        self._quiet()
        run = self.fdm.run
        for _ in range(int(n)):
            try:
                ok = run()
            except jsbsim.BaseError as exc:
                raise JSBSimError(f"JSBSim run failed: {exc}", self.logger.text()) from None
            if not ok:
                raise JSBSimError("JSBSim run returned False", self.logger.text())

    @property
    def time_s(self) -> float:
        return float(self.fdm.get_sim_time())

    def _raw(self) -> np.ndarray:
        return np.array([n.get_double_value() for n in self._state_nodes])

    def state(self) -> np.ndarray:
        """X = [phi, theta, V, alpha, beta, p, q, r, Z] (SI)."""
        s = [n.get_double_value() for n in self._state_nodes[:9]]
        return np.array([s[0], s[1], s[2] * FT, s[3], s[4], s[5], s[6], s[7], -s[8] * FT])

    def full_state(self) -> np.ndarray:
        """X, psi, north, east (north/east in m from lat = lon = 0 on the 1e9 m sphere)."""
        s = self._raw()
        north = s[10] * PLANET_RADIUS_M
        east = s[11] * PLANET_RADIUS_M * math.cos(s[10])
        return np.concatenate([self.state(), [s[9], north, east]])

    def actuator_positions(self) -> np.ndarray:
        """True actuator positions (after effectiveness, bias, lag, rate and position limits)."""
        return np.array([n.get_double_value() for n in self._pos_nodes])

    def specific_force(self) -> np.ndarray:
        """Body-axis specific force (m/s^2): JSBSim's aerodynamic plus propulsive forces over the mass.

        JSBSim computes the forces at the start of its last step, so this lags
        :meth:`state` by one step (0.01 m/s^2 at 100 Hz in the manoeuvres of the tests).
        """
        f = [n.get_double_value() for n in self._force_nodes]
        m = self.ac.mass_kg
        return np.array([(f[0] * LBF + f[3] * LBF) / m, (f[1] * LBF + f[4] * LBF) / m, (f[2] * LBF + f[5] * LBF) / m])

    def body_accelerations(self, x, u) -> np.ndarray:
        """(u-dot, v-dot, w-dot, p-dot, q-dot, r-dot) in SI at X with actuator positions u.

        Like :meth:`derivatives`, this re-initialises the simulation at (x, u).
        """
        self._quiet()
        fdm = self.fdm
        turb = fdm["atmosphere/turb-type"]
        fdm["atmosphere/turb-type"] = 0  # the model, without turbulence
        try:
            self._init_state(x, u)
        finally:
            fdm["atmosphere/turb-type"] = turb
        return np.array([n.get_double_value() for n in self._acc_nodes]) * _ACC_SCALE

    def derivatives(self, x, u) -> np.ndarray:
        """dX/dt at X with actuator positions u (actuators bypassed, no turbulence).

        The body accelerations come from one JSBSim model evaluation
        (``set_trim_status(True)`` + ``run_ic``: the IC is set to X, every model
        runs once at dt = 0); the kinematic rows (phi, theta, V, alpha, beta, Z)
        are the flat-earth relations applied to them.  The simulation is left
        at (x, u); call :meth:`reset` before stepping on.
        """
        x = np.asarray(x, dtype=float).reshape(9)
        acc = self.body_accelerations(x, u)
        return self.x_derivatives(x, acc)

    @staticmethod
    def x_derivatives(x, acc) -> np.ndarray:
        """dX/dt from X and the body accelerations (flat-earth kinematics)."""
        phi, theta, V, alpha, beta, p, q, r, Z = x
        du, dv, dw, dp, dq, dr = acc
        u = V * math.cos(alpha) * math.cos(beta)
        v = V * math.sin(beta)
        w = V * math.sin(alpha) * math.cos(beta)
        sph, cph, sth, cth = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
        dV = (u * du + v * dv + w * dw) / V
        dalpha = (u * dw - w * du) / (u * u + w * w)
        dbeta = (dv * V - v * dV) / (V * V * math.cos(beta))
        dphi = p + (q * sph + r * cph) * sth / cth
        dtheta = q * cph - r * sph
        dZ = -sth * u + sph * cth * v + cph * cth * w
        return np.array([dphi, dtheta, dV, dalpha, dbeta, dp, dq, dr, dZ])

    # ------------------------------------------------------------- faults

    def _actuator_base(self, name: str) -> str:
        if name not in ACTUATOR_NAMES:
            raise UserInputError(f"actuator: unknown actuator {name!r}; choose one of {', '.join(ACTUATOR_NAMES)}")
        return surface_property_base(name)

    def fault_properties(self, name: str) -> dict[str, str]:
        """JSBSim property of each fault kind of one actuator."""
        base = self._actuator_base(name)
        mal = f"{base}-actuator/malfunction/"
        return {
            "stuck": mal + "fail_stuck",
            "hardover": mal + "fail_hardover",
            "zero": mal + "fail_zero",
            "effectiveness": f"{base}-effectiveness",
            "bias": f"{base}-bias" + ("" if name == "throttle" else "-rad"),
        }

    def set_actuator_fault(self, name: str, kind: str, value: float | None = None) -> None:
        """Inject a fault on one actuator.

        kinds: ``stuck`` (freeze at the current position), ``hardover`` (to the
        position limit on the side of the command's sign, JSBSim's rule),
        ``zero`` (position 0; on the throttle an engine cut), ``effectiveness``
        (command gain ``value``, 1 = healthy), ``bias`` (command offset
        ``value``, rad or throttle fraction).  Faults combine; clear them with
        :meth:`clear_actuator_fault`.
        """
        props = self.fault_properties(name)
        if kind not in props:
            raise UserInputError(f"fault kind: unknown {kind!r}; choose one of {', '.join(FAULT_KINDS)}")
        if kind in ("effectiveness", "bias"):
            if value is None or not math.isfinite(float(value)):
                raise UserInputError(f"fault {kind}: needs a finite value, got {value!r}")
            self.fdm[props[kind]] = float(value)
        else:
            self.fdm[props[kind]] = 1.0

    def clear_actuator_fault(self, name: str) -> None:
        """Remove every fault of one actuator (switches off, effectiveness 1, bias 0)."""
        props = self.fault_properties(name)
        for kind in ("stuck", "hardover", "zero", "bias"):
            self.fdm[props[kind]] = 0.0
        self.fdm[props["effectiveness"]] = 1.0

    def __getitem__(self, prop: str) -> float:
        """Read any JSBSim property (for diagnostics)."""
        return self.fdm[prop]
