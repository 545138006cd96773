"""``uav-fdi design --method smo-robust``: the chapter 6 robust reconstruction observer.

Designs the robust L2 fault reconstruction observer of Tan's thesis chapter 6
(:func:`~uav_fdi.observers.sliding_mode.robust_reconstruction.design_smo_robust`, cvxpy + Clarabel,
every LMI re-checked in numpy) for a user's system JSON, for actuator faults
(``M``) or sensor faults (``F``, by the single-observer augmentation
:func:`~uav_fdi.observers.sliding_mode.sensor.design_sensor_smo_robust`, (6.63)).

The JSON format is :data:`~uav_fdi.cli.system_file.ROBUST_FORMAT`; every key is checked at the
boundary (unknown keys, shapes, numeric non-boolean finite entries, gamma0,
D1, A_f) and every problem is a :class:`~uav_fdi.errors.UserInputError`, so
the CLI prints one line ``error: ...`` and exits with code 2.

Example
-------
>>> from uav_fdi.cli.system_file import ALLOWED_KEYS
>>> sorted(ALLOWED_KEYS)[:4]
['A', 'A_f', 'B', 'C']
"""

from __future__ import annotations

import json

import numpy as np

from uav_fdi.errors import UserInputError
from uav_fdi.cli.system_file import load_robust_system

__all__ = ["run_robust", "fmt_eigs"]


def fmt_eigs(z):
    """Eigenvalues as a short text list (real ones without an imaginary part).

    Parameters
    ----------
    z : array_like
        The eigenvalues (real or complex), rad/s for a continuous-time matrix.

    Returns
    -------
    str
        ``"[a, b+cj, ...]"``, six significant digits.

    Example
    -------
    >>> fmt_eigs([-1.0, -2 + 3j])
    '[-1, -2+3j]'
    """
    z = np.asarray(z, dtype=complex)
    return "[" + ", ".join(f"{v.real:.6g}" if abs(v.imag) < 1e-12 else f"{v.real:.6g}{v.imag:+.6g}j"
                           for v in z) + "]"


# options of the other methods, refused with --method smo-robust (dest -> option)
_REFUSED = {"trim": "--trim", "backend": "--backend", "airspeed_mps": "--airspeed-mps",
            "altitude_m": "--altitude-m", "unknown_inputs": "--unknown-inputs",
            "G_columns": "--G-columns", "measured_states": "--measured-states",
            "bandwidth_rad_s": "--bandwidth-rad-s", "free_poles": "--free-poles",
            "tuning": "--tuning", "bode": "--bode", "smo_W": "--smo-W", "smo_V": "--smo-V",
            "modified": "--modified", "sliding_region": "--sliding-region",
            "error_region": "--error-region", "actuators_only": "--actuators-only"}

def _design(model, margin):
    from uav_fdi.observers.sliding_mode.robust_reconstruction import design_smo_robust
    from uav_fdi.observers.sliding_mode.sensor import design_sensor_smo_robust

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
      f"{fmt_eigs(cf.invariant_zeros)}\n")
    solver = "-" if d.solver_time is None else f"{d.solver_time * 1e3:.1f} ms"
    w(f"  LMI design ch6: status {d.status}, gamma = {d.objective:.6g} (gamma0 = {rec['gamma0']:g}), "
      f"wall {d.solve_time * 1e3:.1f} ms (Clarabel {solver}), strictness margin {d.margin:.3g}\n")
    w("  LMI largest eigenvalues (re-checked in numpy): "
      + ", ".join(f"{k} {v:.3g}" for k, v in d.lmi_max_eig.items()) + "\n")
    c = d.checks()
    w(f"  checks: min eig P {c['min_eig_P']:.3g}, max eig P A0 + A0^T P {c['max_eig_lyapunov']:.3g}, "
      f"|P G_n - C^T| {c['P_Gn_minus_CT']:.2e}\n")
    w(f"  eig(A0 = A - G_l C): {fmt_eigs(d.error_poles)}\n")
    w(f"  sliding poles: {fmt_eigs(d.sliding_poles)}\n")
    with np.printoptions(precision=4, suppress=True, linewidth=150):
        for name in ("W_sc", "G_l", "G_n", "P0"):
            w(f"  {name} =\n" + "\n".join("    " + ln for ln in str(getattr(d, name)).splitlines())
              + "\n")


def run_robust(args, stream):
    """Run ``design --method smo-robust`` (parsed arguments); returns 0.

    ``--json`` prints ``{"method": "smo-robust", "observers": [record],
    "state_names", "input_names"}`` where the record is
    :meth:`~uav_fdi.observers.sliding_mode.design.SMODesign.to_dict` plus ``gamma``,
    ``gamma0``, ``D1``, ``Q``, ``fault``, ``reconstructed`` and, for sensor
    faults, ``augmented``.

    Parameters
    ----------
    args : argparse.Namespace
        The options parsed by the ``design`` sub-command's parser: ``system``
        (the ``--system`` JSON file), ``lmi_margin``, ``json``, ...; the other
        methods' options must be unset.
    stream : file-like
        Where the report is written.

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
