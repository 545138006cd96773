"""The ``uav-fdi design`` subcommand: design UIDFOs or sliding mode observers and report them.

``--method uidfo`` (default) designs UIDFOs (appendix steps 1-8 of the UAV
paper); ``--method smo`` designs Edwards-Spurgeon sliding mode observers with
the chapter 4 LMIs of Tan's thesis (:func:`uav_fdi.observers.sliding_mode.design.design_smo`).

Sources of the linear model (one of):

* ``--trim FILE``: a trim JSON (keys ``state_names``, ``input_names``, ``A``,
  ``B``; C = I unless ``--measured-states``); designs the paper's two
  observers (``--unknown-inputs`` designs one observer instead);
* ``--backend B --airspeed-mps V --altitude-m H [--aircraft NAME|DIR]``: trims and linearises on
  the fly through :func:`uav_fdi.linear.linearize.trim_and_linearize` (the aircraft: a folder name
  under ``aircraft/`` or a path, default aerosonde); with ``--trim FILE``, ``--aircraft`` checks that
  the file was made for that aircraft;
* ``--system FILE.json``: a user's linear system with ``A``, ``B``,
  optional ``C`` (default I) and either ``G`` (then all of B is known) or the
  unknown inputs from ``--unknown-inputs NAMES`` / ``--G-columns I,J``.
  ``M`` is accepted for ``G`` (the SMO's name); for ``--method smo`` the
  JSON may also give the LMI weights ``W`` (n x n) and ``V`` (p x p) and
  ``W_coordinates`` (``"canonical"``, the thesis' convention, or
  ``"original"``).  The format is in :data:`SYSTEM_FORMAT` (printed by
  ``uav-fdi design --help``) and ``docs/smo-design.md``.

With ``--trim`` / ``--backend`` and no unknown inputs chosen, the SMO path
designs the two observers of the flight's estimator
(:func:`uav_fdi.diagnosis.smo_residuals.design_group_smos`: each group of
three actuators plus the gust directions; ``--actuators-only`` drops the
gusts).

Invalid input raises :class:`uav_fdi.errors.UserInputError`; the main CLI
prints it and exits with code 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from uav_fdi import defaults
from uav_fdi.cli.design_robust import fmt_eigs, run_robust
from uav_fdi.errors import UserInputError
from uav_fdi.cli.system_file import (MAX_DIM, REGION_FORMS, ROBUST_FORMAT, SYSTEM_FORMAT, load_system,
                                           parse_region)

__all__ = ["register", "run"]


#: Allowed observer bandwidths and free-pole magnitudes, rad/s.
MIN_RAD_S, MAX_RAD_S = 1e-3, 1e6


def _csv_floats(name, text, lo=None, hi=None, sign=1.0):
    try:
        vals = [float(v) for v in str(text).split(",") if v.strip()]
    except ValueError:
        raise UserInputError(f"{name}: expected a number or comma-separated numbers, "
                             f"got {text!r}") from None
    if not vals:
        raise UserInputError(f"{name}: give at least one value")
    if len(vals) > MAX_DIM:
        raise UserInputError(f"{name}: {len(vals)} values, more than the {MAX_DIM} allowed")
    if lo is not None:
        for v in vals:
            m = sign * v
            if not (np.isfinite(v) and lo <= m <= hi):
                rng = f"[{lo:g}, {hi:g}]" if sign > 0 else f"[{-hi:g}, {-lo:g}]"
                raise UserInputError(f"{name}: {v:g} is out of range; allowed: {rng} rad/s")
    return vals


def register(subparsers):
    """Add the ``design`` subcommand to an argparse subparsers object.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        From ``parser.add_subparsers()``.

    Returns
    -------
    argparse.ArgumentParser
        The ``design`` parser (its ``func`` default is :func:`run`).

    Example
    -------
    >>> p = argparse.ArgumentParser(prog="uav-fdi")
    >>> sp = p.add_subparsers(dest="command")
    >>> _ = register(sp)
    >>> p.parse_args(["design", "--system", "s.json", "--G-columns", "0"]).func is run
    True
    """
    p = subparsers.add_parser(
        "design", help="design UIDFOs (default) or sliding mode observers (--method smo)",
        description="Design the UIDFOs of the UAV paper (two observers for an aircraft trim)\n"
                    "or one UIDFO for a user's linear system, and report them.\n"
                    "--method smo: Edwards-Spurgeon sliding mode observers by the LMIs of Tan's\n"
                    "thesis (chapter 4; cvxpy + Clarabel, every LMI re-checked numerically):\n"
                    "canonical form, gains G_l, G_n, Lyapunov matrix P, eig(A - G_l C), sliding\n"
                    "poles, LMI eigenvalues, solver status and time.  For an aircraft trim it\n"
                    "designs the two observers of the flight's SMO estimator.",
        epilog=SYSTEM_FORMAT + "\n\n" + ROBUST_FORMAT, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--method", choices=("uidfo", "smo", "smo-robust"), default="uidfo",
                   help="observer family: uidfo (default), smo (sliding mode observer) or "
                        "smo-robust (Tan ch. 6 robust reconstruction of actuator or sensor "
                        "faults, --system only; JSON keys in docs/smo-robust.md)")
    src = p.add_argument_group("linear model (choose one source)")
    src.add_argument("--trim", metavar="FILE", help="trim JSON with A, B, state_names, input_names")
    src.add_argument("--backend", metavar="B", help="trim on the fly with this aircraft backend")
    src.add_argument("--aircraft", metavar="NAME|DIR", default=None,
                     help="with --backend: the aircraft to trim (folder name under aircraft/ or path; default "
                          "aerosonde); with --trim: check the file was made for it")
    src.add_argument("--airspeed-mps", type=float, metavar="V", help="trim airspeed (m/s)")
    src.add_argument("--altitude-m", type=float, metavar="H", default=None,
                     help="trim altitude (m), default 100")
    src.add_argument("--system", metavar="FILE.json",
                     help="own linear system: JSON with A, B, optional C, G (or M), input_names; "
                          "format below")
    src.add_argument("--unknown-inputs", metavar="NAMES",
                     help="comma-separated input names to estimate (the rest is known)")
    src.add_argument("--G-columns", dest="G_columns", metavar="I,J,...",
                     help="comma-separated 0-based columns of B to estimate")
    src.add_argument("--measured-states", metavar="NAMES",
                     help="comma-separated measured states (rows of C = I), default all")
    d = p.add_argument_group("UIDFO design (--method uidfo)")
    d.add_argument("--bandwidth-rad-s", default=None, metavar="W | W1,W2,W3",
                   help="observer bandwidth |lambda| per estimated input (rad/s), default "
                        f"{defaults.STANDALONE_UIDFO_BANDWIDTH_RAD_S:g} "
                        "(the paper's anchor; under sensor noise about 10 for surfaces and 1 "
                        "for the throttle)")
    d.add_argument("--free-poles", default=None, metavar="P | P1,P2,...",
                   help="eigenvalues of the free x_b block (negative, rad/s), default "
                        f"{defaults.FREE_POLE_RAD_S:g}")
    d.add_argument("--tuning", choices=("closed-form", "fmincon"), default=None,
                   help="F_d/P_d tuning: exact closed form (default) or the paper's "
                        "optimisation of cost (10)")
    m = p.add_argument_group("sliding mode observer design (--method smo)")
    m.add_argument("--smo-W", dest="smo_W", type=float, default=None, metavar="W",
                   help="LMI weight W = W I (canonical coordinates), default 0.08; or give 'W' "
                        "in the system JSON")
    m.add_argument("--smo-V", dest="smo_V", type=float, default=None, metavar="V",
                   help="LMI weight V = V I on the outputs, default 0.2; or give 'V' in the JSON")
    m.add_argument("--modified", action="store_true", default=None,
                   help="the thesis' section 4.8 modification (Y = P G_l free); needed by "
                        "--error-region")
    m.add_argument("--sliding-region", action="append", default=None, metavar="SPEC",
                   help="pole region for the sliding motion: " + REGION_FORMS + "; repeatable")
    m.add_argument("--error-region", action="append", default=None, metavar="SPEC",
                   help="pole region for eig(A - G_l C), with --modified; same forms, repeatable")
    m.add_argument("--lmi-margin", type=float, default=None, metavar="EPS",
                   help="strictness margin of the LMIs (<= -EPS I), default 1e-7")
    m.add_argument("--actuators-only", action="store_true", default=None,
                   help="two-group aircraft design without the gust directions that the "
                        "flight's SMO estimator also reconstructs")
    o = p.add_argument_group("output")
    o.add_argument("--json", action="store_true", help="print the designs as JSON")
    o.add_argument("--bode", metavar="FILE.png",
                   help="draw |H(jw)| (Bode magnitude) to FILE.png (UIDFO only)")
    p.set_defaults(func=run)
    return p


_UIDFO_ONLY = {"bandwidth_rad_s": "--bandwidth-rad-s", "free_poles": "--free-poles",
               "tuning": "--tuning", "bode": "--bode"}
_SMO_ONLY = {"smo_W": "--smo-W", "smo_V": "--smo-V", "modified": "--modified",
             "sliding_region": "--sliding-region", "error_region": "--error-region",
             "lmi_margin": "--lmi-margin", "actuators_only": "--actuators-only"}


def _check_method_options(args):
    method = getattr(args, "method", "uidfo")
    other, fam = (_UIDFO_ONLY, "UIDFO") if method == "smo" else (_SMO_ONLY, "sliding mode observer")
    given = [opt for dest, opt in other.items() if getattr(args, dest, None) is not None]
    if given:
        raise UserInputError(f"{', '.join(given)}: {fam} option(s), not used by --method {method}; "
                             f"drop them or choose the other --method")


def _design_kwargs(args):
    kw = {"bandwidth_rad_s": _csv_floats(
              "--bandwidth-rad-s", f"{defaults.STANDALONE_UIDFO_BANDWIDTH_RAD_S!r}" if args.bandwidth_rad_s is None
              else args.bandwidth_rad_s,
              MIN_RAD_S, MAX_RAD_S),
          "tuning": "closed-form" if args.tuning is None else args.tuning}
    if len(kw["bandwidth_rad_s"]) == 1:
        kw["bandwidth_rad_s"] = kw["bandwidth_rad_s"][0]
    if args.free_poles is not None:
        fp = _csv_floats("--free-poles", args.free_poles, MIN_RAD_S, MAX_RAD_S, sign=-1.0)
        kw["free_poles"] = fp[0] if len(fp) == 1 else fp
    return kw


def _groups(names):
    """The paper's two groups, by name if the model uses the standard input names."""
    from uav_fdi.observers.functional.two_observer import DEFAULT_GROUPS, INPUT_NAMES

    if all(g in names for grp in DEFAULT_GROUPS for g in grp):
        return DEFAULT_GROUPS
    return tuple(tuple(names[INPUT_NAMES.index(g)] for g in grp) for grp in DEFAULT_GROUPS)


def _designs(model, kw):
    from uav_fdi.observers.functional.two_observer import design_two_observers
    from uav_fdi.observers.functional.uidfo import design_uidfo

    if model["mode"] == "one":
        return [design_uidfo(model["A"], model["G"], model["C"], model["B_known"],
                             estimated_names=model["estimated"], known_names=model["known"],
                             **kw)]
    names = model["input_names"]
    two = design_two_observers(model["A"], model["B"], model["C"], groups=_groups(names),
                               input_names=names, state_names=model["state_names"], **kw)
    return list(two.observers)


def _positive_option(option, value, default, hi=1e6):
    if value is None:
        return default
    if not (np.isfinite(value) and value > 0):
        raise UserInputError(f"{option}: must be a positive number, got {value}")
    if value > hi:
        raise UserInputError(f"{option}: {value:g} is out of range; allowed: (0, {hi:g}]")
    return float(value)


def _smo_kwargs(args, model):
    """Keyword arguments of :func:`design_smo` from the options and the system JSON."""
    n, p = model["A"].shape[0], model["C"].shape[0]
    kw = {"margin": _positive_option("--lmi-margin", args.lmi_margin, 1e-7),
          "modified": bool(args.modified),
          "sliding_regions": [parse_region("--sliding-region", r) for r in args.sliding_region or ()],
          "error_regions": [parse_region("--error-region", r) for r in args.error_region or ()],
          "w_coordinates": model.get("w_coordinates", "canonical")}
    if kw["error_regions"] and not kw["modified"]:
        raise UserInputError("--error-region: pole regions for eig(A - G_l C) need the modified "
                             "design; add --modified")
    for key, opt, size, default in (("W", "--smo-W", n, 0.08), ("V", "--smo-V", p, 0.2)):
        scalar = getattr(args, f"smo_{key}")
        if key in model and scalar is not None:
            raise UserInputError(f"{opt}: the system JSON already gives {key!r}; drop one of them")
        kw[key] = model[key] if key in model else _positive_option(opt, scalar, default) * np.eye(size)
    return kw


def _smo_designs(model, args):
    """[(SMODesign, reconstructed names, known names)] for the model."""
    from uav_fdi.observers.sliding_mode.design import design_smo

    kw = _smo_kwargs(args, model)
    if model["mode"] == "one":
        d = design_smo(model["A"], model["G"], model["C"], model["B_known"], **kw)
        return [(d, list(model["estimated"]), list(model["known"]))]
    from uav_fdi.diagnosis.smo_residuals import design_group_smos
    from uav_fdi.observers.functional.two_observer import STATE_NAMES

    gusts = not args.actuators_only
    if gusts and tuple(model["state_names"]) != STATE_NAMES:
        raise UserInputError(
            f"the gust directions need the aircraft states {', '.join(STATE_NAMES)}; this model has "
            f"{', '.join(model['state_names'])}. Add --actuators-only or choose --unknown-inputs")
    names = model["input_names"]
    out = []
    for g in design_group_smos(model["A"], model["B"], names, _groups(names), gusts,
                               C=model["C"], **kw):
        out.append((g.design, g.unknown_names, [names[i] for i in g.known]))
    return out


def _bode(designs, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    w = np.logspace(-1, 5, 300)
    fig, axes = plt.subplots(1, len(designs), figsize=(6 * len(designs), 4.5), squeeze=False)
    for k, d in enumerate(designs):
        ax = axes[0, k]
        H = d.H(1j * w)
        q = H.shape[1]
        for i in range(q):
            for j in range(q):
                mag = 20 * np.log10(np.maximum(np.abs(H[:, i, j]), 1e-16))
                style = "-" if i == j else ":"
                ax.semilogx(w, mag, style, label=f"{d.estimated_names[i]} <- {d.estimated_names[j]}")
        ax.set_ylim(-120, 10)
        ax.set_xlabel("frequency (rad/s)")
        ax.set_ylabel("|H(jw)| (dB)")
        ax.set_title(f"observer {k + 1}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=6)
    fig.tight_layout()
    try:
        fig.savefig(path, dpi=100)
    except OSError as exc:
        raise UserInputError(f"--bode: cannot write {str(path)!r} ({exc})") from None
    finally:
        plt.close(fig)


def _text_report(designs, stream):
    for k, d in enumerate(designs):
        print(f"observer {k + 1}: estimates {', '.join(d.estimated_names)}; known: "
              f"{', '.join(d.known_names) or '-'}", file=stream)
        print(f"  SCB blocks {d.scb.dims}; invariant zeros "
              f"{np.round(d.scb.invariant_zeros, 6).tolist()}", file=stream)
        print(f"  tuning {d.tuning.method}: desired {d.tuning.desired.tolist()}, obtained "
              f"{np.round(d.tuning.eigenvalues, 3).tolist()}", file=stream)
        print(f"  H(0) diagonal {np.round(np.diag(d.H0), 6).tolist()}, "
              f"||H(0)-I||_F = {np.linalg.norm(d.H0 - np.eye(d.H0.shape[0])):.3g}, "
              f"J = {d.J:.4g}", file=stream)
        print(f"  error eigenvalues {np.round(d.error_eigenvalues, 3).tolist()}", file=stream)
        r = d.residuals
        print(f"  residuals |FT-TA+LC|/|A| = {r['FT-TA+LC']:.2e}, |NT-WC|/|N| = "
              f"{r['NT-WC']:.2e}, min eig P = {r['min_eig_P']:.3g}, min eig Q = "
              f"{r['min_eig_Q']:.3g}, rank TG = {r['rank_TG']}", file=stream)


def _smo_text_report(designs, stream):
    for k, (d, est, known) in enumerate(designs):
        cf = d.canonical
        w = stream.write
        w(f"sliding mode observer {k + 1}: reconstructs {', '.join(est)}; known: "
          f"{', '.join(known) or '-'}\n")
        w(f"  canonical form: n = {cf.n}, p = {cf.p}, q = {cf.q}, invariant zeros "
          f"{fmt_eigs(cf.invariant_zeros)} (ab08nd {fmt_eigs(cf.zeros_ab08nd)})\n")
        solver = "-" if d.solver_time is None else f"{d.solver_time * 1e3:.1f} ms"
        w(f"  LMI design {d.method}: status {d.status}, trace(X) = {d.objective:.6g}, wall "
          f"{d.solve_time * 1e3:.1f} ms (Clarabel {solver}), strictness margin {d.margin:.3g}\n")
        w("  LMI largest eigenvalues (re-checked in numpy): "
          + ", ".join(f"{name} {v:.3g}" for name, v in d.lmi_max_eig.items()) + "\n")
        c = d.checks()
        w(f"  checks: min eig P {c['min_eig_P']:.3g}, max eig P A0 + A0^T P {c['max_eig_lyapunov']:.3g}, "
          f"|P G_n - C^T| {c['P_Gn_minus_CT']:.2e}, rho bound (|d| <= 1) {d.rho_bound(1.0):.4g}\n")
        w(f"  eig(A0 = A - G_l C): {fmt_eigs(d.error_poles)}\n")
        w("  sliding poles: " + (fmt_eigs(d.sliding_poles) if d.sliding_poles.size
                                  else "none (p = n: every state is an output)") + "\n")
        with np.printoptions(precision=4, suppress=True, linewidth=150):
            for name in ("G_l", "G_n", "P0"):
                w(f"  {name} =\n" + "\n".join("    " + ln for ln in str(getattr(d, name)).splitlines())
                  + "\n")


def _model(args, tmp_dir):
    """The linear model of the options (:func:`load_system`), with ``--aircraft`` applied."""
    keys = ("trim", "backend", "system", "airspeed_mps", "altitude_m", "unknown_inputs", "G_columns",
            "measured_states")
    kw = {k: getattr(args, k, None) for k in keys}
    aircraft = getattr(args, "aircraft", None)
    sources = [s for s in ("trim", "backend", "system") if kw[s]]
    if aircraft is not None and len(sources) == 1:
        if kw["system"]:
            raise UserInputError("--aircraft: only applies with --backend B (the aircraft to trim) or --trim FILE "
                                 "(checked against it), not with --system; drop --aircraft")
        from uav_fdi.cli.trim import check_trim_aircraft

        if kw["trim"]:
            check_trim_aircraft(kw["trim"], aircraft)
        else:
            from uav_fdi.aircraft.params import resolve_aircraft
            from uav_fdi.linear.linearize import trim_and_linearize

            if kw["airspeed_mps"] is None:
                raise UserInputError("--backend needs --airspeed-mps V (and optionally --altitude-m H)")
            lm = trim_and_linearize(backend=kw["backend"], airspeed_mps=kw["airspeed_mps"],
                                    altitude_m=100.0 if kw["altitude_m"] is None else kw["altitude_m"],
                                    aircraft=resolve_aircraft(aircraft, "--aircraft"))
            # load_system reads a model from a trim file: this aircraft's, written where nothing else looks
            kw.update(trim=lm.save(Path(tmp_dir) / "trim.json"), backend=None, airspeed_mps=None, altitude_m=None)
    return load_system(**kw, method=getattr(args, "method", "uidfo") or "uidfo")


def run(args, stdout=None):
    """Run ``design`` with parsed arguments; returns the exit code (0).

    ``--method smo --json`` prints ``{"method": "smo", "observers": [...],
    "state_names", "input_names"}``, one record per observer as
    :meth:`~uav_fdi.observers.sliding_mode.design.SMODesign.to_dict` plus
    ``reconstructed_inputs`` and ``known_inputs``.

    Parameters
    ----------
    args : argparse.Namespace
        The options parsed by the ``design`` sub-command's parser
        (``--method`` and its options).
    stdout : file-like or None, optional
        Where the report is written; None (default): ``sys.stdout``.

    Raises
    ------
    UserInputError
        Bad options or files, or an infeasible design (DesignError).

    Example
    -------
    >>> # see tests/test_observer_cli.py for complete invocations
    """
    stream = sys.stdout if stdout is None else stdout
    if getattr(args, "method", "uidfo") == "smo-robust":
        if getattr(args, "aircraft", None) is not None:
            raise UserInputError("--aircraft: not used by --method smo-robust (a --system model); drop --aircraft")
        return run_robust(args, stream)
    _check_method_options(args)
    if getattr(args, "bode", None):
        from uav_fdi.validation import output_path

        output_path(args.bode, "--bode", overwrite=True)  # before the design
    with tempfile.TemporaryDirectory(prefix="uav-fdi-design-") as tmp:
        model = _model(args, tmp)
    if getattr(args, "method", "uidfo") == "smo":
        designs = _smo_designs(model, args)
        if args.json:
            obs = []
            for d, est, known in designs:
                rec = d.to_dict()
                rec.update(reconstructed_inputs=est, known_inputs=known)
                obs.append(rec)
            json.dump({"method": "smo", "observers": obs, "state_names": model["state_names"],
                       "input_names": model["input_names"]}, stream, indent=1)
            stream.write("\n")
        else:
            _smo_text_report(designs, stream)
        return 0
    kw = _design_kwargs(args)
    designs = _designs(model, kw)
    if args.bode:
        _bode(designs, args.bode)
    if args.json:
        payload = {"observers": [d.to_dict() for d in designs],
                   "state_names": model["state_names"], "input_names": model["input_names"],
                   "C": np.asarray(model["C"]).tolist()}
        json.dump(payload, stream, indent=1)
        stream.write("\n")
    else:
        _text_report(designs, stream)
    return 0
