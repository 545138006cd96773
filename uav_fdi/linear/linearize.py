"""Linearisation about a trim by central finite differences, and the linear model.

``A = dF/dX`` (9x9) and ``B = dF/dU`` (9x6) of the back-end's state
derivatives, with one step size per variable (:data:`STATE_STEPS`,
:data:`INPUT_STEPS`).  The result is a :class:`LinearModel` that holds the
arrays with names and units, converts to a python-control ``StateSpace`` and
round-trips through the readable JSON files committed in ``trim/``.

Example
-------
>>> from uav_fdi.dynamics.builtin import BuiltinBackend
>>> from uav_fdi.linear.trim import trim
>>> plant = BuiltinBackend("aerosonde")
>>> lm = linearize(plant, trim(plant, 25.0, 100.0))
>>> lm.A.shape, lm.B.shape
((9, 9), (9, 6))
"""

from __future__ import annotations

import json
import math
import shlex
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import uav_fdi
from uav_fdi.dynamics.interface import INPUT_NAMES, INPUT_UNITS, STATE_NAMES, STATE_UNITS
from uav_fdi.errors import UserInputError
from uav_fdi.linear.trim import TrimPoint

__all__ = [
    "STATE_STEPS",
    "INPUT_STEPS",
    "LinearModel",
    "linearize",
    "jacobians",
    "trim_and_linearize",
    "load_linear_model",
    "trim_file_name",
]

#: Central-difference step per state: angles 1e-5 rad, V 1e-4 m/s, rates 1e-5 rad/s, Z 1e-2 m.
STATE_STEPS = np.array([1e-5, 1e-5, 1e-4, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5, 1e-2])
#: Central-difference step per input: throttle 1e-5, surfaces 1e-5 rad.
INPUT_STEPS = np.array([1e-5, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5])


def jacobians(f, x0, u0, x_steps=STATE_STEPS, u_steps=INPUT_STEPS):
    """Central-difference Jacobians of ``f(x, u)`` (batched: rows of x and u).

    Parameters
    ----------
    f : callable
        ``f(X, U)`` of rows of states and inputs, returning rows of derivatives.
    x0 : array_like (n,)
        The state about which to differentiate.
    u0 : array_like (m,)
        The input about which to differentiate.
    x_steps : array_like (n,)
        Half-step of each state (default :data:`STATE_STEPS`).
    u_steps : array_like (m,)
        Half-step of each input (default :data:`INPUT_STEPS`).
    """
    n, m = len(x0), len(u0)
    X = np.tile(x0, (2 * (n + m), 1))
    U = np.tile(u0, (2 * (n + m), 1))
    for j in range(n):
        X[2 * j, j] += x_steps[j]
        X[2 * j + 1, j] -= x_steps[j]
    for j in range(m):
        k = 2 * (n + j)
        U[k, j] += u_steps[j]
        U[k + 1, j] -= u_steps[j]
    F = f(X, U)
    D = (F[0::2] - F[1::2]).T  # columns: one per perturbed variable
    steps = np.concatenate([x_steps, u_steps])
    J = D / (2.0 * steps)
    return J[:, :n], J[:, n:]


@dataclass
class LinearModel:
    """A, B about a trim, with names and units; C = I (all states measured).

    Parameters
    ----------
    trim : TrimPoint
        The trim the model is about.
    A : ndarray (9, 9)
        State matrix (SI).
    B : ndarray (9, m)
        Input matrix (SI): one column per actuator (six for the package's own aircraft format, m for an
        aircraft that declares m actuators).
    state_names, input_names : tuple of str
        Names of the states and of B's columns (the actuators).
    state_units, input_units : tuple of str
        Their units.
    version : str
        The package version that wrote the model.
    """

    trim: TrimPoint
    A: np.ndarray
    B: np.ndarray
    state_names: tuple = STATE_NAMES
    input_names: tuple = INPUT_NAMES
    state_units: tuple = STATE_UNITS
    input_units: tuple = INPUT_UNITS
    version: str = uav_fdi.__version__

    @property
    def x0(self) -> np.ndarray:
        return self.trim.x

    @property
    def u0(self) -> np.ndarray:
        return self.trim.u

    def to_statespace(self, C=None) -> "control.StateSpace":  # noqa: F821 - imported here: ~2 s, design time only
        """python-control StateSpace with state, input and output names."""
        import control

        C = np.eye(9) if C is None else np.asarray(C)
        outputs = list(self.state_names) if C.shape[0] == 9 and np.allclose(C, np.eye(9)) else None
        return control.ss(
            self.A, self.B, C, np.zeros((C.shape[0], self.B.shape[1])),
            states=list(self.state_names), inputs=list(self.input_names), outputs=outputs,
        )

    def to_dict(self) -> dict:
        t = self.trim
        return {
            "aircraft": t.aircraft,
            "backend": t.backend,
            "package_version": self.version,
            "flight_condition": {
                "airspeed_mps": t.airspeed_mps,
                "altitude_m": t.altitude_m,
                "bank_deg": math.degrees(t.bank_rad),
                "turn_rate_rad_s": t.psi_dot_rad_s,
            },
            "trim_method": t.method,
            "state_names": list(self.state_names),
            "state_units": list(self.state_units),
            "input_names": list(self.input_names),
            "input_units": list(self.input_units),
            "x": t.x.tolist(),
            "u": t.u.tolist(),
            "residual": t.residual,
            "A": self.A.tolist(),
            "B": self.B.tolist(),
        }

    def save(self, path) -> Path:
        """Write the readable JSON (one row of A or B per line)."""
        Path(path).write_text(readable_json(self.to_dict()) + "\n")
        return Path(path)

    @classmethod
    def from_dict(cls, d: dict, source="trim JSON") -> "LinearModel":
        try:
            fc = d["flight_condition"]
            tp = TrimPoint(
                aircraft=d["aircraft"], backend=d["backend"], airspeed_mps=float(fc["airspeed_mps"]),
                altitude_m=float(fc["altitude_m"]), bank_rad=math.radians(float(fc.get("bank_deg", 0.0))),
                x=np.array(d["x"], float), u=np.array(d["u"], float),
                psi_dot_rad_s=float(fc.get("turn_rate_rad_s", 0.0)), residual=dict(d.get("residual", {})),
                method=d.get("trim_method", "unknown"),
            )
            A, B = np.array(d["A"], float), np.array(d["B"], float)
            names = tuple(str(n) for n in d.get("input_names", INPUT_NAMES))
            units = tuple(str(n) for n in d.get("input_units", INPUT_UNITS if len(names) == 6 else ("",) * len(names)))
        except (KeyError, TypeError, ValueError) as exc:
            raise UserInputError(f"{source}: not a trim file ({exc!r} missing or malformed); write one with `uav-fdi trim --out`") from None
        m = len(names)
        if A.shape != (9, 9) or B.ndim != 2 or B.shape != (9, m) or m < 1 or len(units) != m or len(set(names)) != m:
            raise UserInputError(f"{source}: A must be 9x9 and B 9 x m with m distinct input_names (and m "
                                 f"input_units), got A {A.shape}, B {B.shape}, {m} names, {len(units)} units")
        for name, v in (("A", A), ("B", B), ("x", tp.x), ("u", tp.u)):
            if not np.all(np.isfinite(v)) or np.any(np.abs(v) > 1e6):
                raise UserInputError(f"{source}: {name} holds non-finite or implausibly large entries (|.| > 1e6); "
                                     "write the file again with `uav-fdi trim --out`")
        if tp.x.shape != (9,) or tp.u.shape != (m,):
            raise UserInputError(f"{source}: x must have 9 entries and u {m} (one per input name), got {tp.x.shape} "
                                 f"and {tp.u.shape}")
        return cls(trim=tp, A=A, B=B, input_names=names, input_units=units,
                   version=d.get("package_version", "unknown"))


def readable_json(d: dict) -> str:
    """JSON with one key per line and each vector or matrix row on one line."""

    def enc(v, indent):
        pad = " " * indent
        if isinstance(v, dict):
            items = [f'{pad}  {json.dumps(k)}: {enc(x, indent + 2)}' for k, x in v.items()]
            return "{\n" + ",\n".join(items) + "\n" + pad + "}"
        if isinstance(v, list) and v and isinstance(v[0], list):
            rows = [f"{pad}  {json.dumps(r)}" for r in v]
            return "[\n" + ",\n".join(rows) + "\n" + pad + "]"
        return json.dumps(v)

    return enc(d, 0)


def load_linear_model(path) -> LinearModel:
    """Read a trim JSON written by :meth:`LinearModel.save`.

    Parameters
    ----------
    path : str or Path
        The JSON file.
    """
    from uav_fdi.validation import read_text

    p = Path(path)
    if not p.exists():
        raise UserInputError(f"trim file {p}: does not exist; write one with `uav-fdi trim --airspeed-mps 25 "
                             f"--altitude-m 100 --out {shlex.quote(str(p))}`")
    text = read_text(p, f"trim file {p}", what="trim JSON file")
    try:
        d = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UserInputError(f"trim file {p}: malformed JSON ({exc})") from None
    if not isinstance(d, dict):
        raise UserInputError(f"trim file {p}: not a trim file (a JSON {type(d).__name__}, not an object); write one "
                             "with `uav-fdi trim --out`")
    return LinearModel.from_dict(d, source=f"trim file {p}")


def linearize(backend, tp: TrimPoint) -> LinearModel:
    """A, B of ``backend`` about the trim ``tp`` by central differences.

    Parameters
    ----------
    backend : Backend
        The dynamics back-end (:func:`~uav_fdi.linear.trim.make_backend`).
    tp : TrimPoint
        The trim to linearise about (:func:`~uav_fdi.linear.trim.trim`).
    """
    if getattr(backend, "n", None) is not None:  # the built-in model evaluates a batch at once
        f = backend.derivatives
    else:
        def f(X, U):
            return np.array([backend.derivatives(x, u) for x, u in zip(X, U)])
    A, B = jacobians(f, tp.x, tp.u)
    return LinearModel(trim=tp, A=A, B=B)


def trim_file_name(backend: str, airspeed_mps: float, altitude_m: float, bank_deg: float = 0.0) -> str:
    """Canonical name of a committed trim file, e.g. ``builtin_25mps_100m.json``.

    Parameters
    ----------
    backend : str
        ``"builtin"`` or ``"jsbsim"``.
    airspeed_mps : float
        True airspeed, m/s.
    altitude_m : float
        Altitude, m.
    bank_deg : float
        Bank angle, deg (0: straight; otherwise part of the name).
    """
    base = f"{backend}_{airspeed_mps:g}mps_{altitude_m:g}m"
    return base + (f"_bank{bank_deg:g}deg.json" if bank_deg else ".json")


def trim_and_linearize(backend="builtin", airspeed_mps=25.0, altitude_m=100.0, bank_rad=0.0,
                       aircraft="aerosonde") -> LinearModel:
    """Build a back-end by name, trim it and linearise it.

    Parameters
    ----------
    backend : str
        ``"builtin"`` or ``"jsbsim"``.
    airspeed_mps : float
        True airspeed, m/s.
    altitude_m : float
        Altitude, m.
    bank_rad : float
        Bank angle of a steady level turn, rad (0: straight).
    aircraft : str
        Aircraft name or folder.
    """
    from uav_fdi.linear.trim import make_backend, trim

    plant = make_backend(backend, aircraft) if isinstance(backend, str) else backend
    if plant.name == "jsbsim":
        from uav_fdi.linear.jsbsim_trim import trim_jsbsim

        x, u, info = trim_jsbsim(plant, airspeed_mps, altitude_m, bank_rad)
        tp = TrimPoint(aircraft=plant.ac.name, backend="jsbsim", airspeed_mps=float(airspeed_mps),
                       altitude_m=float(altitude_m), bank_rad=float(bank_rad), x=x, u=u,
                       psi_dot_rad_s=float(info["psi_dot_rad_s"]), residual=info["residual"],
                       method=info["method"])
    else:
        tp = trim(plant, airspeed_mps, altitude_m, bank_rad)
    return linearize(plant, tp)
