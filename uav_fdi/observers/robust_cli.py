"""``uav-fdi design --method smo-robust``: the chapter 6 robust reconstruction observer.

Designs the robust L2 fault reconstruction observer of Tan's thesis chapter 6
(:func:`~uav_fdi.observers.smo_design.design_smo_robust`, cvxpy + Clarabel,
every LMI re-checked in numpy) for a user's system JSON, for actuator faults
(``M``) or sensor faults (``F``, by the single-observer augmentation
:func:`~uav_fdi.observers.smo_sensor.design_sensor_smo_robust`, (6.63)).

The JSON format is :data:`ROBUST_FORMAT`; every key is checked at the
boundary (unknown keys, shapes, numeric non-boolean finite entries, gamma0,
D1, A_f) and every problem is a :class:`~uav_fdi.errors.UserInputError`, so
the CLI prints one line ``error: ...`` and exits with code 2.

Example
-------
>>> sorted(ALLOWED_KEYS)[:4]
['A', 'A_f', 'B', 'C']
"""

from __future__ import annotations

import json
import numbers

import numpy as np

from uav_fdi.errors import UserInputError
from uav_fdi.observers.design_cli import _fmt_eigs, _matrix, _read_json

__all__ = ["ROBUST_FORMAT", "ALLOWED_KEYS", "load_robust_system", "run_robust"]

#: The ``--system`` JSON of ``--method smo-robust``.
ROBUST_FORMAT = """\
--method smo-robust --system FILE.json: x' = A x + B u + M f_i + Q xi, y = C x + F f_o
  "A"        n x n (required)
  "B"        n x m known inputs, optional
  "C"        p x n, optional, default the identity
  "M"        n x q actuator fault distribution, or
  "F" (or "N")  p x h sensor fault distribution (one of M / F; h < p)
  "Q"        n x k uncertainty distribution (required)
  "D1"       p x p nonsingular tuning matrix of (6.42), default I
  "gamma0"   positive number, the fixed gain of (6.42), default 1
  "A_f"      sensor faults only: output filter z' = -A_f z + A_f y, a positive
             number (A_f I) or a p x p matrix with -A_f stable, default 10
  "input_names", "state_names"   optional lists of names
  Needs n > p > q (or h), rank(C M) = q and stable invariant zeros
  (for F: the modes of A with C v in range(F) stable).
Example: {"A": [[-1, 0, 0], [1, -2, 0], [0, 1, -3]], "C": [[0, 1, 0], [0, 0, 1]],
          "M": [[0], [0], [1]], "Q": [[1], [0], [0]], "gamma0": 1}"""

ALLOWED_KEYS = frozenset({"A", "B", "C", "M", "F", "N", "Q", "D1", "gamma0", "A_f",
                          "input_names", "state_names"})

# options of the other methods, refused with --method smo-robust (dest -> option)
_REFUSED = {"trim": "--trim", "backend": "--backend", "airspeed_mps": "--airspeed-mps",
            "altitude_m": "--altitude-m", "unknown_inputs": "--unknown-inputs",
            "G_columns": "--G-columns", "measured_states": "--measured-states",
            "bandwidth_rad_s": "--bandwidth-rad-s", "free_poles": "--free-poles",
            "tuning": "--tuning", "bode": "--bode", "smo_W": "--smo-W", "smo_V": "--smo-V",
            "modified": "--modified", "sliding_region": "--sliding-region",
            "error_region": "--error-region", "actuators_only": "--actuators-only"}

_OPT = "--system"


def _check_entries(key, value):
    """Every leaf must be a real number (not a boolean, not a string)."""
    stack = [value]
    while stack:
        v = stack.pop()
        if isinstance(v, list):
            stack.extend(v)
        elif isinstance(v, bool):
            raise UserInputError(f"{_OPT}: {key!r} has a boolean entry ({str(v).lower()}); give "
                                 "numbers")
        elif not isinstance(v, numbers.Real):
            raise UserInputError(f"{_OPT}: {key!r} has a non-numeric entry {v!r}; give a matrix "
                                 "of numbers as a list of rows")


def _mat(data, key, rows=None, cols=None, required=False):
    if key in data:
        _check_entries(key, data[key])
    M = _matrix(_OPT, data, key, required=required)
    if M is None:
        return None
    if M.size == 0:
        raise UserInputError(f"{_OPT}: {key!r} is empty; give a matrix with at least one entry")
    if rows is not None and M.shape[0] != rows:
        if M.shape == (1, rows) and key in ("M", "F", "N", "Q"):
            M = M.T                              # a single column written as one row
        else:
            raise UserInputError(f"{_OPT}: {key!r} must have {rows} rows, got shape {M.shape}")
    if cols is not None and M.shape[1] != cols:
        raise UserInputError(f"{_OPT}: {key!r} must have {cols} columns, got shape {M.shape}")
    return M


def _names(data, key, count, prefix, what):
    names = data.get(key)
    if names is None:
        return [f"{prefix}{i}" for i in range(count)]
    if not (isinstance(names, list) and all(isinstance(v, str) for v in names)):
        raise UserInputError(f"{_OPT}: {key!r} must be a list of strings")
    if len(names) != count:
        raise UserInputError(f"{_OPT}: {key!r} has {len(names)} names for {count} {what}s")
    return names


def load_robust_system(path):
    """Read and validate a ``--method smo-robust`` system JSON.

    Returns
    -------
    dict
        ``A, B, C, Q, D1, gamma0`` and either ``M`` (actuator faults) or
        ``F, A_f`` (sensor faults), plus ``fault`` (``"actuator"`` or
        ``"sensor"``), ``state_names``, ``input_names``.

    Raises
    ------
    UserInputError
        One line naming the key, the value and the fix.
    """
    data = _read_json(_OPT, path)
    unknown = sorted(set(data) - ALLOWED_KEYS)
    if unknown:
        raise UserInputError(f"{_OPT}: unknown key(s) {', '.join(map(repr, unknown))} for --method "
                             f"smo-robust; allowed keys: {', '.join(sorted(ALLOWED_KEYS))}")
    A = _mat(data, "A", required=True)
    n = A.shape[0]
    if A.shape != (n, n):
        raise UserInputError(f"{_OPT}: 'A' must be square, got shape {A.shape}")
    B = _mat(data, "B", rows=n)
    B = np.zeros((n, 0)) if B is None else B
    C = _mat(data, "C", cols=n)
    C = np.eye(n) if C is None else C
    p = C.shape[0]
    if "Q" not in data:
        raise UserInputError(f"{_OPT}: JSON has no key 'Q'; add the uncertainty distribution Q "
                             f"({n} x k, list of rows)")
    Q = _mat(data, "Q", rows=n)
    if "F" in data and "N" in data:
        raise UserInputError(f"{_OPT}: the JSON gives both 'F' and 'N' (the same sensor fault "
                             "matrix); keep one of them")
    f_key = "N" if "N" in data else "F"
    has_m, has_f = "M" in data, f_key in data
    if has_m == has_f:
        raise UserInputError(
            f"{_OPT}: give exactly one fault distribution: 'M' (n x q, actuator faults) or 'F' "
            f"(p x h, sensor faults); got {'both' if has_m else 'neither'}")
    out = {"A": A, "B": B, "C": C, "Q": Q}
    if has_m:
        if "A_f" in data:
            raise UserInputError(f"{_OPT}: 'A_f' (the sensor-fault output filter) is only used "
                                 "with 'F'; remove it for actuator faults ('M')")
        out.update(fault="actuator", M=_mat(data, "M", rows=n))
    else:
        out.update(fault="sensor", F=_mat(data, f_key, rows=p), f_key=f_key)
        Af = data.get("A_f", 10.0)
        if isinstance(Af, list):
            Af = _mat(data, "A_f", rows=p, cols=p)
            if np.linalg.eigvals(-Af).real.max() >= 0:
                raise UserInputError(f"{_OPT}: 'A_f' must have eigenvalues with positive real "
                                     "part (the filter -A_f stable)")
        elif isinstance(Af, bool) or not isinstance(Af, numbers.Real) or not (
                np.isfinite(Af) and Af > 0):
            raise UserInputError(f"{_OPT}: 'A_f' must be a positive number or a {p}x{p} matrix, "
                                 f"got {Af!r}")
        out["A_f"] = Af if isinstance(Af, np.ndarray) else float(Af)
    D1 = _mat(data, "D1", rows=p, cols=p)
    if D1 is not None and np.linalg.cond(D1) > 1e12:
        raise UserInputError(f"{_OPT}: 'D1' must be nonsingular (condition number "
                             f"{np.linalg.cond(D1):.3g}); omit it for the identity")
    out["D1"] = np.eye(p) if D1 is None else D1
    g0 = data.get("gamma0", 1.0)
    if isinstance(g0, bool) or not isinstance(g0, numbers.Real) or not (np.isfinite(g0) and g0 > 0):
        raise UserInputError(f"{_OPT}: 'gamma0' must be a positive number, got {g0!r}")
    out["gamma0"] = float(g0)
    out["state_names"] = _names(data, "state_names", n, "x", "state")
    out["input_names"] = _names(data, "input_names", B.shape[1], "u", "input")
    return out


def _design(model, margin):
    from uav_fdi.observers.smo_design import design_smo_robust
    from uav_fdi.observers.smo_sensor import design_sensor_smo_robust

    kw = {"D1": model["D1"], "gamma0": model["gamma0"], "margin": margin}
    if model["fault"] == "actuator":
        return None, design_smo_robust(model["A"], model["M"], model["C"], model["Q"], B=model["B"],
                                       **kw)
    return design_sensor_smo_robust(model["A"], model["C"], model["F"], model["Q"], B=model["B"],
                                    A_f3=model["A_f"], **kw)


def _record(model, aug, d):
    rec = d.to_dict()
    rec.update(gamma=float(d.objective), gamma0=model["gamma0"], D1=model["D1"].tolist(),
               Q=np.asarray(model["Q"]).tolist(), fault=model["fault"])
    if aug is None:
        rec["reconstructed"] = [f"f_i{i}" for i in range(d.M.shape[1])]
    else:
        rec["reconstructed"] = [f"f_o{i}" for i in range(aug.F.shape[1])]
        rec["augmented"] = {"method": aug.method, "A_f3": aug.filters["A_f3"].tolist(),
                            "F": aug.F.tolist(), "n_plant": aug.n_plant,
                            "note": "the observer runs on z' = -A_f3 z + A_f3 y; its states are "
                                    "[x; z] and its measurement z"}
    return rec


def _text(rec, d, stream):
    w = stream.write
    cf = d.canonical
    what = "sensor" if rec["fault"] == "sensor" else "actuator"
    w(f"robust {what} fault reconstruction (Tan ch. 6): reconstructs {', '.join(rec['reconstructed'])}\n")
    if "augmented" in rec:
        w(f"  single-observer augmentation (6.63): {cf.n} states [x; z], filter A_f3 on the "
          "outputs\n")
    w(f"  canonical form: n = {cf.n}, p = {cf.p}, q = {cf.q}, invariant zeros "
      f"{_fmt_eigs(cf.invariant_zeros)}\n")
    solver = "-" if d.solver_time is None else f"{d.solver_time * 1e3:.1f} ms"
    w(f"  LMI design ch6: status {d.status}, gamma = {d.objective:.6g} (gamma0 = {rec['gamma0']:g}), "
      f"wall {d.solve_time * 1e3:.1f} ms (Clarabel {solver}), strictness margin {d.margin:.3g}\n")
    w("  LMI largest eigenvalues (re-checked in numpy): "
      + ", ".join(f"{k} {v:.3g}" for k, v in d.lmi_max_eig.items()) + "\n")
    c = d.checks()
    w(f"  checks: min eig P {c['min_eig_P']:.3g}, max eig P A0 + A0^T P {c['max_eig_lyapunov']:.3g}, "
      f"|P G_n - C^T| {c['P_Gn_minus_CT']:.2e}\n")
    w(f"  eig(A0 = A - G_l C): {_fmt_eigs(d.error_poles)}\n")
    w(f"  sliding poles: {_fmt_eigs(d.sliding_poles)}\n")
    with np.printoptions(precision=4, suppress=True, linewidth=150):
        for name in ("W_sc", "G_l", "G_n", "P0"):
            w(f"  {name} =\n" + "\n".join("    " + ln for ln in str(getattr(d, name)).splitlines())
              + "\n")


def run_robust(args, stream):
    """Run ``design --method smo-robust`` (parsed arguments); returns 0.

    ``--json`` prints ``{"method": "smo-robust", "observers": [record],
    "state_names", "input_names"}`` where the record is
    :meth:`~uav_fdi.observers.smo_design.SMODesign.to_dict` plus ``gamma``,
    ``gamma0``, ``D1``, ``Q``, ``fault``, ``reconstructed`` and, for sensor
    faults, ``augmented``.

    Raises
    ------
    UserInputError
        Bad options or JSON, failed existence conditions, infeasible LMIs.
    """
    given = [opt for dest, opt in _REFUSED.items() if getattr(args, dest, None) not in (None, False)]
    if given:
        raise UserInputError(f"{', '.join(given)}: not used by --method smo-robust, which designs "
                             "for --system FILE.json only; drop them")
    if not getattr(args, "system", None):
        raise UserInputError("--method smo-robust needs --system FILE.json (A, C, M or F, Q, ...)")
    margin = 1e-8 if args.lmi_margin is None else args.lmi_margin
    if not (np.isfinite(margin) and margin > 0):
        raise UserInputError(f"--lmi-margin: must be a positive number, got {margin}")
    model = load_robust_system(args.system)
    aug, d = _design(model, float(margin))
    rec = _record(model, aug, d)
    if args.json:
        json.dump({"method": "smo-robust", "observers": [rec], "state_names": model["state_names"],
                   "input_names": model["input_names"]}, stream, indent=1)
        stream.write("\n")
    else:
        _text(rec, d, stream)
    return 0
