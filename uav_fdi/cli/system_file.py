"""Linear systems from JSON files for observer design (``uav-fdi design --system`` / ``--trim``).

The format of :data:`SYSTEM_FORMAT` (UIDFO and SMO designs) and of
:data:`ROBUST_FORMAT` (the chapter 6 robust reconstruction observer), the
pole regions of the SMO LMIs (:func:`parse_region`), and the checks at the
boundary: unknown keys, shapes, finite numeric non-boolean entries, sizes.
Every problem is a :class:`~uav_fdi.errors.UserInputError` naming the key.

Example
-------
>>> parse_region("--sliding-region", "disc:-3,1.5")
Disc(center=-3.0, radius=1.5)
"""

from __future__ import annotations

import json
import numbers
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from uav_fdi.errors import UserInputError

__all__ = ["SYSTEM_FORMAT", "SYSTEM_KEYS", "ROBUST_FORMAT", "ALLOWED_KEYS", "MAX_DIM", "MAX_ENTRY", "parse_region",
           "REGION_FORMS", "read_json_object", "json_matrix", "csv_names", "load_system", "load_robust_system"]


#: Largest state, input or output dimension of a --system JSON (checked before any matrix is built).
MAX_DIM = 100
#: Largest magnitude of a matrix entry of a --system or --trim JSON.
MAX_ENTRY = 1e8
#: The keys a --system JSON may hold.
SYSTEM_KEYS = ("A", "B", "C", "G", "M", "input_names", "state_names", "W", "V", "W_coordinates")


def csv_names(text):
    """The non-empty, stripped items of a comma-separated list of names.

    Parameters
    ----------
    text : str
        The comma-separated names.
    """
    return [v.strip() for v in str(text).split(",") if v.strip()]


#: The ``--system`` JSON format (shown by ``uav-fdi design --help``).
SYSTEM_FORMAT = """\
--system FILE.json: one JSON object for x' = A x + B u + G d, y = C x
  "A"            n x n, list of rows (required)
  "B"            n x m known (or selectable) inputs, optional
  "C"            p x n, optional, default the identity (all states measured)
  "G" (or "M")   n x q unknown-input / fault distribution; without it choose
                 the unknown inputs among B's columns with --unknown-inputs or
                 --G-columns (the rest of B is known)
  "input_names", "state_names"   optional lists of names
  --method smo only (all optional):
  "W"            n x n symmetric positive definite LMI weight, default 0.08 I
  "V"            p x p symmetric positive definite LMI weight, default 0.2 I
  "W_coordinates"  "canonical" (default, as in Tan's thesis) or "original"
  The SMO needs rank(C G) = q and stable invariant zeros of (A, G, C).
Example: {"A": [[-1, 1, 0], [-1, 0, 0], [0, -1, -1]], "B": [[0], [1], [0]],
          "C": [[1, 0, 0], [0, 0, 1]], "M": [[-1], [0], [0]]}"""

REGION_FORMS = "strip:LO,HI (rad/s; -inf/inf allowed), disc:CENTER,RADIUS (rad/s) or sector:HALF_ANGLE_DEG"


def parse_region(option, text):
    """A pole region from ``strip:LO,HI``, ``disc:CENTER,RADIUS`` or ``sector:HALF_ANGLE_DEG``.

    Parameters
    ----------
    option : str
        The command-line option, for the error message.
    text : str
        The region, e.g. ``"strip:-inf,-2"``.

    Example
    -------
    >>> parse_region("--sliding-region", "strip:-inf,-2")
    Strip(lower=-inf, upper=-2.0)
    """
    from uav_fdi.observers.sliding_mode.lmi import Disc, Sector, Strip

    kind, _, rest = str(text).partition(":")
    kind = kind.strip().lower()
    n_vals = {"strip": 2, "disc": 2, "sector": 1}.get(kind)
    try:
        vals = [float(v) for v in rest.split(",")] if rest.strip() else []
    except ValueError:
        vals = None
    if n_vals is None or vals is None or len(vals) != n_vals or np.isnan(vals).any():
        raise UserInputError(f"{option}: expected {REGION_FORMS}, got {text!r}")
    if kind == "strip":
        if not vals[0] < vals[1]:
            raise UserInputError(f"{option}: strip needs LO < HI, got {text!r}")
        return Strip(vals[0], vals[1])
    if kind == "disc":
        if not (np.isfinite(vals).all() and vals[1] > 0):
            raise UserInputError(f"{option}: disc needs a finite centre and a positive radius, got {text!r}")
        return Disc(vals[0], vals[1])
    if not 0 < vals[0] < 90:
        raise UserInputError(f"{option}: sector half angle must be in (0, 90) deg, got {text!r}")
    return Sector(vals[0])


def read_json_object(option, path):
    """The JSON object in the file ``path`` given with ``option``; clear errors for a missing, unreadable or non-object file.

    Parameters
    ----------
    option : str
        The command-line option, for the error message.
    path : str or Path
        The JSON file.
    """
    from uav_fdi.validation import read_text

    path = Path(path)
    if not path.exists():
        raise UserInputError(f"{option}: file {str(path)!r} not found; give an existing JSON file")
    text = read_text(path, option, what="JSON file")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UserInputError(f"{option}: {str(path)!r} is not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise UserInputError(f"{option}: {str(path)!r} must hold one JSON object "
                             '({"A": [[...]], ...}), got a JSON ' + type(data).__name__)
    return data


def json_matrix(option, data, key, required=True):
    """``data[key]`` as a finite 2-D float matrix (at most ``MAX_DIM`` square, entries within ``MAX_ENTRY``); None if absent and not ``required``.

    Parameters
    ----------
    option : str
        The command-line option, for the error message.
    data : dict
        The JSON object.
    key : str
        The matrix's key.
    required : bool
        Whether an absent key is an error.
    """
    if key not in data:
        if required:
            raise UserInputError(f"{option}: JSON has no key {key!r}; add the {key} matrix "
                                 "as a list of rows")
        return None
    raw = data[key]
    rows = raw if isinstance(raw, list) else None
    if rows is None or len(rows) > MAX_DIM or any(isinstance(r, list) and len(r) > MAX_DIM for r in rows):
        raise UserInputError(f"{option}: {key!r} must be a matrix (a list of rows) of at most {MAX_DIM} x {MAX_DIM} "
                             "entries" + ("" if rows is None else f", got {len(rows)} rows"))
    for i, r in enumerate(rows):
        for j, v in enumerate(r if isinstance(r, list) else [r]):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise UserInputError(f"{option}: {key}[{i}][{j}] must be a number, got {type(v).__name__} {v!r}")
    try:
        M = np.array(rows, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise UserInputError(f"{option}: {key!r} must be a numeric matrix (list of rows of equal length)") from None
    if M.ndim == 1:
        M = M.reshape(-1, 1)
    if M.ndim != 2 or not np.all(np.isfinite(M)):
        raise UserInputError(f"{option}: {key!r} must be a finite 2-D matrix, got shape {M.shape}")
    if M.size and np.abs(M).max() > MAX_ENTRY:
        i, j = np.unravel_index(np.argmax(np.abs(M)), M.shape)
        raise UserInputError(f"{option}: {key}[{i}][{j}] = {M[i, j]:g} is out of range; allowed: |entry| <= "
                             f"{MAX_ENTRY:g} (rescale the model's units)")
    return M


def _smo_weights(data, n, p):
    """Optional SMO keys of a system JSON: W (n x n), V (p x p), W_coordinates."""
    out = {}
    for key, size in (("W", n), ("V", p)):
        Wt = json_matrix("--system", data, key, required=False)
        if Wt is None:
            continue
        if Wt.shape != (size, size):
            raise UserInputError(f"--system: {key!r} must be a {size}x{size} matrix, got shape {Wt.shape}")
        if not np.allclose(Wt, Wt.T):
            raise UserInputError(f"--system: {key!r} must be symmetric, but {key}[i][j] != {key}[j][i] "
                                 f"(largest difference {np.abs(Wt - Wt.T).max():.3g}); give a symmetric matrix")
        if np.linalg.eigvalsh(Wt).min() <= 0:
            raise UserInputError(f"--system: {key!r} must be positive definite (all eigenvalues > 0)")
        out[key] = Wt
    wc = data.get("W_coordinates", "canonical")
    if wc not in ("canonical", "original"):
        raise UserInputError(f"--system: 'W_coordinates' must be \"canonical\" or \"original\", got {wc!r}")
    out["w_coordinates"] = wc
    return out


def load_system(*, trim=None, backend=None, system=None, airspeed_mps=None, altitude_m=None, unknown_inputs=None,
                G_columns=None, measured_states=None, method="uidfo"):
    """Build the linear model and the observer requests from one model source.

    Parameters
    ----------
    trim : path, optional
        A trim JSON (``state_names``, ``input_names``, ``A``, ``B``).
    backend : {"builtin", "jsbsim"}, optional
        Trim and linearise on this back-end at ``airspeed_mps`` and ``altitude_m`` (default 100 m).
    system : path, optional
        A system JSON in the :data:`SYSTEM_FORMAT`.
    airspeed_mps, altitude_m : float, optional
        The flight condition of ``backend``.
    unknown_inputs, G_columns : str, optional
        Comma-separated names, or column indices, of B's inputs to estimate (one observer).
    measured_states : str, optional
        Comma-separated names of the measured states (C = I otherwise).
    method : {"uidfo", "smo"}
        With ``"smo"`` a system JSON may also give the LMI weights.

    Returns
    -------
    dict
        ``A, B, C, state_names, input_names, mode`` (``"two"`` or ``"one"``),
        and for one observer ``G, B_known, estimated, known``.

    Example
    -------
    >>> m = load_system(backend="builtin", airspeed_mps=25.0)
    >>> m["mode"], m["A"].shape
    ('two', (9, 9))
    """
    args = SimpleNamespace(trim=trim, backend=backend, system=system, airspeed_mps=airspeed_mps, altitude_m=altitude_m,
                           unknown_inputs=unknown_inputs, G_columns=G_columns, measured_states=measured_states,
                           method=method)
    # 1. exactly one model source
    _check_model_source(args)
    # 2. the model: A, B (C, G) and the names from the source
    data, G, g_key = None, None, "G"
    if args.system:
        data, A, B, C, G, g_key, input_names, state_names = _read_system_json(args)
    elif args.trim:
        A, B, C, input_names, state_names = _read_trim_json(args.trim)
    else:
        A, B, C, input_names, state_names = _trim_on_backend(args)
    # 3. shapes and names checked, default names; the measured outputs C
    n = A.shape[0]
    input_names, state_names = _check_shapes_and_names(A, B, input_names, state_names)
    C = _output_matrix(args, C, state_names, n)
    out = {"A": A, "B": B, "C": C, "state_names": state_names, "input_names": input_names}
    if args.system and getattr(args, "method", "uidfo") == "smo":
        out.update(_smo_weights(data, n, C.shape[0]))
    # 4. the observers asked for: one (G given, or chosen among B's columns) or the two of the paper
    if G is not None:
        if G.shape[0] != n:
            raise UserInputError(f"--system: {g_key!r} must have {n} rows like A, got shape {G.shape}")
        out.update(mode="one", G=G, B_known=B, estimated=[f"d{i}" for i in range(G.shape[1])],
                   known=input_names)
        return out
    if args.unknown_inputs or args.G_columns:
        out.update(_one_observer_from_columns(args, B, input_names))
        return out
    if B.shape[1] != 6:
        raise UserInputError(
            f"the two-observer configuration needs the 6 aircraft inputs, B has {B.shape[1]} "
            "columns; choose the estimated inputs with --unknown-inputs")
    out["mode"] = "two"
    return out


def _check_model_source(args):
    """Step 1: exactly one of --trim, --backend and --system, and not both ways of choosing the unknown inputs."""
    sources = [s for s in ("trim", "backend", "system") if getattr(args, s, None)]
    if len(sources) != 1:
        raise UserInputError(
            "design: give exactly one model source: --trim FILE, --backend B --airspeed-mps V "
            f"[--altitude-m H], or --system FILE.json (got {len(sources)})")
    if args.unknown_inputs and args.G_columns:
        raise UserInputError("design: give --unknown-inputs or --G-columns, not both")


def _read_system_json(args):
    """Step 2, --system: the checked keys, names and matrices of a system JSON (``G`` or ``M`` optional)."""
    data = read_json_object("--system", args.system)
    extra = sorted(set(data) - set(SYSTEM_KEYS))
    if extra:
        raise UserInputError(f"--system: unknown key(s) {', '.join(map(repr, extra))}; allowed: "
                             f"{', '.join(SYSTEM_KEYS)} (see `uav-fdi design --help`)")
    for k in ("input_names", "state_names"):
        v = data.get(k)
        if v is not None and not (isinstance(v, list) and all(isinstance(x, str) for x in v)
                                  and len(v) <= MAX_DIM):
            raise UserInputError(f"--system: {k!r} must be a list of at most {MAX_DIM} strings, got {v!r}"[:300])
    A = json_matrix("--system", data, "A")
    B = json_matrix("--system", data, "B", required=False)
    C = json_matrix("--system", data, "C", required=False)
    if "G" in data and "M" in data:
        raise UserInputError("--system: the JSON gives both 'G' and 'M' (the same unknown-input "
                             "matrix); keep one of them")
    g_key = "M" if "M" in data else "G"
    G = json_matrix("--system", data, g_key, required=False)
    n = A.shape[0]
    if B is None:
        B = np.zeros((n, 0))
    input_names = list(data.get("input_names", [f"u{i}" for i in range(B.shape[1])]))
    state_names = list(data.get("state_names", [f"x{i}" for i in range(n)]))
    if G is None and not (args.unknown_inputs or args.G_columns):
        raise UserInputError(
            "--system: the JSON has no 'G' (or 'M'); add G or choose unknown inputs with "
            "--unknown-inputs NAMES or --G-columns I,J")
    if G is not None and (args.unknown_inputs or args.G_columns):
        raise UserInputError("--system: the JSON gives G; drop --unknown-inputs/--G-columns "
                             "or remove G from the file")
    return data, A, B, C, G, g_key, input_names, state_names


def _read_trim_json(path):
    """Step 2, --trim: A, B and the names of a trim JSON."""
    data = read_json_object("--trim", path)
    A = json_matrix("--trim", data, "A")
    B = json_matrix("--trim", data, "B")
    return A, B, None, list(data.get("input_names", [])), list(data.get("state_names", []))


def _trim_on_backend(args):
    """Step 2, --backend: trim and linearise on the back-end at the flight condition."""
    if args.airspeed_mps is None:
        raise UserInputError("--backend needs --airspeed-mps V (and optionally --altitude-m H)")
    from uav_fdi.linear.linearize import trim_and_linearize

    res = trim_and_linearize(backend=args.backend, airspeed_mps=args.airspeed_mps,
                             altitude_m=100.0 if args.altitude_m is None else args.altitude_m)
    return res.A, res.B, None, list(res.input_names), list(res.state_names)


def _check_shapes_and_names(A, B, input_names, state_names):
    """Step 3: A square, B with A's rows, one name per input and state (default names if none)."""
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
    return input_names, state_names


def _output_matrix(args, C, state_names, n):
    """Step 3: C from the JSON, from --measured-states, or the identity."""
    if args.measured_states:
        if C is not None:
            raise UserInputError("--measured-states: the system JSON already gives C; "
                                 "drop one of them")
        from uav_fdi.observers.functional.two_observer import sensor_matrix

        C = sensor_matrix(csv_names(args.measured_states), state_names)
    if C is None:
        C = np.eye(n)
    if C.shape[1] != n:
        raise UserInputError(f"C must have {n} columns like A, got shape {C.shape}")
    return C


def _one_observer_from_columns(args, B, input_names):
    """Step 4: one observer whose unknown inputs are B's columns named by --unknown-inputs or --G-columns."""
    from uav_fdi.observers.functional.two_observer import resolve_inputs

    if args.unknown_inputs:
        cols = resolve_inputs(csv_names(args.unknown_inputs), input_names)
    else:
        try:
            cols = resolve_inputs([int(c) for c in csv_names(args.G_columns)], input_names)
        except ValueError:
            raise UserInputError(f"--G-columns: expected integers like 0,1,3, got "
                                 f"{args.G_columns!r}") from None
    known = [i for i in range(B.shape[1]) if i not in cols]
    return dict(mode="one", G=B[:, cols], B_known=B[:, known],
                estimated=[input_names[i] for i in cols],
                known=[input_names[i] for i in known])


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
    M = json_matrix(_OPT, data, key, required=required)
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

    Parameters
    ----------
    path : str or Path
        The JSON file.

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
    data = read_json_object(_OPT, path)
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
