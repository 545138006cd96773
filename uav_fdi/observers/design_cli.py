"""The ``uav-fdi design`` subcommand: design UIDFOs and report them.

Sources of the linear model (one of):

* ``--trim FILE``: a trim JSON (keys ``state_names``, ``input_names``, ``A``,
  ``B``; C = I unless ``--measured-states``); designs the paper's two
  observers (``--unknown-inputs`` designs one observer instead);
* ``--backend B --airspeed-mps V --altitude-m H``: trims and linearises on
  the fly through :func:`uav_fdi.linear.trim.trim_and_linearize`;
* ``--system FILE.json``: a user's linear system with ``A``, ``B``,
  optional ``C`` (default I) and either ``G`` (then all of B is known) or the
  unknown inputs from ``--unknown-inputs NAMES`` / ``--G-columns I,J``.

Invalid input raises :class:`uav_fdi.errors.UserInputError`; the main CLI
prints it and exits with code 2.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from uav_fdi.errors import UserInputError

__all__ = ["register", "run", "load_system"]


def _csv_floats(name, text):
    try:
        vals = [float(v) for v in str(text).split(",") if v.strip()]
    except ValueError:
        raise UserInputError(f"{name}: expected a number or comma-separated numbers, "
                             f"got {text!r}") from None
    if not vals:
        raise UserInputError(f"{name}: give at least one value")
    return vals


def _csv_names(text):
    return [v.strip() for v in str(text).split(",") if v.strip()]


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
        "design", help="design UIDFO unknown-input observers (SCB, appendix steps 1-8)",
        description="Design the UIDFOs of the UAV paper (two observers for an aircraft trim) "
                    "or one UIDFO for a user's linear system, and report them.")
    src = p.add_argument_group("linear model (choose one source)")
    src.add_argument("--trim", metavar="FILE", help="trim JSON with A, B, state_names, input_names")
    src.add_argument("--backend", metavar="B", help="trim on the fly with this aircraft backend")
    src.add_argument("--airspeed-mps", type=float, metavar="V", help="trim airspeed (m/s)")
    src.add_argument("--altitude-m", type=float, metavar="H", default=None,
                     help="trim altitude (m), default 100")
    src.add_argument("--system", metavar="FILE.json",
                     help="own linear system: JSON with A, B, optional C, G, input_names")
    src.add_argument("--unknown-inputs", metavar="NAMES",
                     help="comma-separated input names to estimate (the rest is known)")
    src.add_argument("--G-columns", dest="G_columns", metavar="I,J,...",
                     help="comma-separated 0-based columns of B to estimate")
    src.add_argument("--measured-states", metavar="NAMES",
                     help="comma-separated measured states (rows of C = I), default all")
    d = p.add_argument_group("design")
    d.add_argument("--bandwidth-rad-s", default="1000", metavar="W | W1,W2,W3",
                   help="observer bandwidth |lambda| per estimated input (rad/s), default 1000 "
                        "(the paper's anchor; under sensor noise about 10 for surfaces and 1 "
                        "for the throttle)")
    d.add_argument("--free-poles", default=None, metavar="P | P1,P2,...",
                   help="eigenvalues of the free x_b block (negative, rad/s), default -5")
    d.add_argument("--tuning", choices=("closed-form", "fmincon"), default="closed-form",
                   help="F_d/P_d tuning: exact closed form (default) or the paper's "
                        "optimisation of cost (10)")
    o = p.add_argument_group("output")
    o.add_argument("--json", action="store_true", help="print the designs as JSON")
    o.add_argument("--bode", metavar="FILE.png", help="draw |H(jw)| (Bode magnitude) to FILE.png")
    p.set_defaults(func=run)
    return p


def _read_json(option, path):
    path = Path(path)
    if not path.is_file():
        raise UserInputError(f"{option}: file {str(path)!r} not found; give an existing JSON file")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise UserInputError(f"{option}: {str(path)!r} is not valid JSON ({exc})") from None


def _matrix(option, data, key, required=True):
    if key not in data:
        if required:
            raise UserInputError(f"{option}: JSON has no key {key!r}; add the {key} matrix "
                                 "as a list of rows")
        return None
    try:
        M = np.array(data[key], dtype=float)
    except (TypeError, ValueError):
        raise UserInputError(f"{option}: {key!r} must be a numeric matrix (list of rows)") from None
    if M.ndim == 1:
        M = M.reshape(-1, 1)
    if M.ndim != 2 or not np.all(np.isfinite(M)):
        raise UserInputError(f"{option}: {key!r} must be a finite 2-D matrix, got shape {M.shape}")
    return M


def load_system(args):
    """Build the linear model and the observer requests from parsed arguments.

    Returns
    -------
    dict
        ``A, B, C, state_names, input_names, mode`` (``"two"`` or ``"one"``),
        and for one observer ``G, B_known, estimated, known``.
    """
    sources = [s for s in ("trim", "backend", "system") if getattr(args, s, None)]
    if len(sources) != 1:
        raise UserInputError(
            "design: give exactly one model source: --trim FILE, --backend B --airspeed-mps V "
            f"[--altitude-m H], or --system FILE.json (got {len(sources)})")
    if args.unknown_inputs and args.G_columns:
        raise UserInputError("design: give --unknown-inputs or --G-columns, not both")
    G = None
    if args.system:
        data = _read_json("--system", args.system)
        A = _matrix("--system", data, "A")
        B = _matrix("--system", data, "B", required=False)
        C = _matrix("--system", data, "C", required=False)
        G = _matrix("--system", data, "G", required=False)
        n = A.shape[0]
        if B is None:
            B = np.zeros((n, 0))
        input_names = list(data.get("input_names", [f"u{i}" for i in range(B.shape[1])]))
        state_names = list(data.get("state_names", [f"x{i}" for i in range(n)]))
        if G is None and not (args.unknown_inputs or args.G_columns):
            raise UserInputError(
                "--system: the JSON has no 'G'; add G or choose unknown inputs with "
                "--unknown-inputs NAMES or --G-columns I,J")
        if G is not None and (args.unknown_inputs or args.G_columns):
            raise UserInputError("--system: the JSON gives G; drop --unknown-inputs/--G-columns "
                                 "or remove G from the file")
    elif args.trim:
        data = _read_json("--trim", args.trim)
        A = _matrix("--trim", data, "A")
        B = _matrix("--trim", data, "B")
        C = None
        input_names = list(data.get("input_names", []))
        state_names = list(data.get("state_names", []))
    else:
        if args.airspeed_mps is None:
            raise UserInputError("--backend needs --airspeed-mps V (and optionally --altitude-m H)")
        from uav_fdi.linear.linearize import trim_and_linearize

        res = trim_and_linearize(backend=args.backend, airspeed_mps=args.airspeed_mps,
                                 altitude_m=100.0 if args.altitude_m is None else args.altitude_m)
        A, B, C = res.A, res.B, None
        input_names, state_names = list(res.input_names), list(res.state_names)
    n = A.shape[0]
    if A.shape != (n, n):
        raise UserInputError(f"A must be square, got shape {A.shape}")
    if B.shape[0] != n:
        raise UserInputError(f"B must have {n} rows like A, got shape {B.shape}")
    if not input_names:
        input_names = [f"u{i}" for i in range(B.shape[1])]
    if not state_names:
        state_names = [f"x{i}" for i in range(n)]
    if len(input_names) != B.shape[1]:
        raise UserInputError(f"input_names has {len(input_names)} names for {B.shape[1]} "
                             "columns of B")
    if len(state_names) != n:
        raise UserInputError(f"state_names has {len(state_names)} names for {n} states")
    if args.measured_states:
        if C is not None:
            raise UserInputError("--measured-states: the system JSON already gives C; "
                                 "drop one of them")
        from uav_fdi.observers.two_observer import sensor_matrix

        C = sensor_matrix(_csv_names(args.measured_states), state_names)
    if C is None:
        C = np.eye(n)
    if C.shape[1] != n:
        raise UserInputError(f"C must have {n} columns like A, got shape {C.shape}")
    out = {"A": A, "B": B, "C": C, "state_names": state_names, "input_names": input_names}
    if G is not None:
        if G.shape[0] != n:
            raise UserInputError(f"G must have {n} rows like A, got shape {G.shape}")
        out.update(mode="one", G=G, B_known=B, estimated=[f"d{i}" for i in range(G.shape[1])],
                   known=input_names)
        return out
    if args.unknown_inputs or args.G_columns:
        from uav_fdi.observers.two_observer import resolve_inputs

        if args.unknown_inputs:
            cols = resolve_inputs(_csv_names(args.unknown_inputs), input_names)
        else:
            try:
                cols = resolve_inputs([int(c) for c in _csv_names(args.G_columns)], input_names)
            except ValueError:
                raise UserInputError(f"--G-columns: expected integers like 0,1,3, got "
                                     f"{args.G_columns!r}") from None
        known = [i for i in range(B.shape[1]) if i not in cols]
        out.update(mode="one", G=B[:, cols], B_known=B[:, known],
                   estimated=[input_names[i] for i in cols],
                   known=[input_names[i] for i in known])
        return out
    if B.shape[1] != 6:
        raise UserInputError(
            f"the two-observer configuration needs the 6 aircraft inputs, B has {B.shape[1]} "
            "columns; choose the estimated inputs with --unknown-inputs")
    out["mode"] = "two"
    return out


def _design_kwargs(args):
    kw = {"bandwidth_rad_s": _csv_floats("--bandwidth-rad-s", args.bandwidth_rad_s),
          "tuning": args.tuning}
    if len(kw["bandwidth_rad_s"]) == 1:
        kw["bandwidth_rad_s"] = kw["bandwidth_rad_s"][0]
    if args.free_poles is not None:
        fp = _csv_floats("--free-poles", args.free_poles)
        kw["free_poles"] = fp[0] if len(fp) == 1 else fp
    return kw


def _designs(model, kw):
    from uav_fdi.observers.two_observer import design_two_observers
    from uav_fdi.observers.uidfo import design_uidfo

    if model["mode"] == "one":
        return [design_uidfo(model["A"], model["G"], model["C"], model["B_known"],
                             estimated_names=model["estimated"], known_names=model["known"],
                             **kw)]
    names = model["input_names"]
    from uav_fdi.observers.two_observer import DEFAULT_GROUPS, INPUT_NAMES

    groups = DEFAULT_GROUPS if all(g in names for grp in DEFAULT_GROUPS for g in grp) else \
        tuple(tuple(names[INPUT_NAMES.index(g)] for g in grp) for grp in DEFAULT_GROUPS)
    two = design_two_observers(model["A"], model["B"], model["C"], groups=groups,
                               input_names=names, state_names=model["state_names"], **kw)
    return list(two.observers)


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


def run(args, stdout=None):
    """Run ``design`` with parsed arguments; returns the exit code (0).

    Raises
    ------
    UserInputError
        Bad options or files, or an infeasible design (DesignError).

    Example
    -------
    >>> # see tests/test_observer_cli.py for complete invocations
    """
    stream = sys.stdout if stdout is None else stdout
    model = load_system(args)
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
