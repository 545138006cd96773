"""Longitudinal autopilot: PI on airspeed and height by eigenstructure assignment.

Plant states ``[V, alpha, theta, q, Z]`` and inputs ``[throttle,
elevator_right, elevator_left]`` are cut out of the nine-state linear model;
two integrators ``xi_V = int(V_ref - V)`` and ``xi_Z = int(Z_ref - Z)`` are
appended (:func:`~uav_fdi.control.eigenstructure.augment_with_integrators`)
and the seven closed-loop eigenvalues and eigenvectors are assigned on the
augmented pair (the paper's Fig. 2).

Decoupling.  The desired eigenvectors put a zero on the ``Z`` entry of the
two airspeed modes and a zero on the ``V`` entry of the three height modes
(for a real eigenvalue ``lam`` the integrator entry follows as
``xi = -y / lam``, so those zeros carry over to the integrators).  The
short-period pair is asked for ``V = 0`` with ``alpha = 1`` (its ``Z``
entry, ``25 (alpha - theta) / lam``, is left free: the two-dimensional
allowable subspaces cannot also zero it).  Every allowable subspace has
dimension two (the effective inputs), so two masked entries per vector are
met exactly and the reported angles are zero.

Total energy (opt-in, ``airspeed_loop="energy"``; scenario key ``[controller]
airspeed_loop``).  The two airspeed modes are asked for the energy balance
instead of ``Z = 0``: ``Z = -V0 / g`` per unit of ``V`` (``D = -g Z - V0 V =
0``, TECS: the throttle changes the total energy, the elevator keeps the
balance); the height modes keep ``V = 0``.  Its eigenvalues
(:data:`ENERGY_EIGENVALUES`) are faster, and the autopilot pairs it with a
faster airspeed estimate (``autopilot.ENERGY_FILTER_GAINS_RAD_S``).  The
default ``"throttle"`` design is unchanged.

Split surfaces.  In the longitudinal subsystem the right and left elevator
columns of ``B`` are equal: the differential elevator moves no longitudinal
state.  The design is therefore made on the effective input directions
(right singular vectors of ``B`` above a relative threshold of 1e-6) and
mapped back, so the gain has no component along the differential elevator
(equal rows for the two halves) instead of a huge, noise-driven one.

Example
-------
>>> from uav_fdi.linear.linearize import load_linear_model
>>> from uav_fdi.linear.trim import trim  # doctest: +SKIP
>>> d = design_longitudinal(load_linear_model("trim/builtin_25mps_100m.json"))  # doctest: +SKIP
>>> d.K.shape, d.Ki.shape  # doctest: +SKIP
((3, 5), (3, 2))
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uav_fdi.control.eigenstructure import (
    EigenstructureResult,
    assign_eigenstructure,
    augment_with_integrators,
    split_augmented_gain,
)
from uav_fdi.errors import DesignError

__all__ = [
    "LoopDesign",
    "design_pi_loop",
    "design_longitudinal",
    "LON_STATES",
    "LON_STATE_INDEX",
    "LON_INPUTS",
    "LON_INPUT_INDEX",
    "LON_EIGENVALUES",
    "AIRSPEED_LOOPS",
    "ENERGY_EIGENVALUES",
    "ENERGY_SPLIT",
    "GRAVITY",
    "effective_input_basis",
]

LON_STATES = ("V", "alpha", "theta", "q", "Z")
#: Positions of LON_STATES in the nine-state X.
LON_STATE_INDEX = (2, 3, 1, 6, 8)
LON_INPUTS = ("throttle", "elevator_right", "elevator_left")
#: Positions of LON_INPUTS in the six-input U.
LON_INPUT_INDEX = (0, 3, 4)

#: Default closed-loop eigenvalues (rad/s) of the augmented longitudinal loop.  Chosen for sensor
#: noise: the short period at -5 +/- 5j (open loop about -4.7 +/- 9.7j) and height poles at
#: -1.3, -1.6, -2.0 give, at 25 m/s, 0.125 rad/m of elevator per metre of Z and 3.3 per rad of alpha
#: (0.36 and 4.5 with -7 +/- 7j and -1.5, -2, -2.5); slower height poles (-0.6 .. -1.2) were quieter
#: still but let moderate turbulence move the height by more than 3 m (measured 4.1-4.4 m).
LON_EIGENVALUES = {
    "short_period": (-5.0 + 5.0j, -5.0 - 5.0j),
    "airspeed": (-0.5, -0.8),
    "height": (-1.3, -1.6, -2.0),
}

#: The longitudinal designs: ``"throttle"`` (airspeed modes on the throttle, decoupled from the height; the
#: default) and ``"energy"`` (total-energy structure, :func:`design_longitudinal`).
AIRSPEED_LOOPS = ("throttle", "energy")
#: Default closed-loop eigenvalues (rad/s) of the ``"energy"`` design: "airspeed" names the two total-energy
#: modes.  Measured on JSBSim, 26 m/s, moderate turbulence (docs/ftc.md, "The airspeed loop in rough air"):
#: total-energy poles faster than (-1, -1.5) were no better (the throttle sits at zero a third of the time),
#: and height poles (-1.5, -1.8, -2.2) instead of (-1.3, -1.6, -2.0) took back the height that the faster
#: airspeed loop had cost on the built-in model.
ENERGY_EIGENVALUES = {
    "short_period": (-5.0 + 5.0j, -5.0 - 5.0j),
    "airspeed": (-1.0, -1.5),
    "height": (-1.5, -1.8, -2.2),
}
#: ``c`` of the ``"energy"`` eigenvectors: the total-energy modes ask for ``Z = -c V0 / g`` with ``V = 1``;
#: 1 keeps the energy balance (TECS), 0 gives the decoupled ``"throttle"`` vectors (:func:`design_longitudinal`).
ENERGY_SPLIT = 1.0
GRAVITY = 9.80665

#: Relative singular-value threshold below which an input direction counts as absent.
INPUT_RANK_RTOL = 1e-6


def effective_input_basis(B, rtol=INPUT_RANK_RTOL):
    """Orthonormal basis (m x r) of the input directions that ``B`` feels.

    Right singular vectors of ``B`` with singular value above ``rtol`` times
    the largest.  For the split surfaces of a decoupled loop (equal or
    opposite columns) it drops the left/right split direction.

    Parameters
    ----------
    B : array_like (n, m)
        The loop's input matrix.
    rtol : float
        Singular values below this fraction of the largest are dropped.
    """
    B = np.asarray(B, dtype=float)
    _, s, Vh = np.linalg.svd(B)
    r = int(np.sum(s > rtol * s[0]))
    if r == 0:
        raise DesignError("B is zero: the loop's inputs move none of its states; check the linear model.")
    return Vh[:r].T


@dataclass
class LoopDesign:
    """A PI state-feedback loop designed by eigenstructure assignment.

    The control law (deviations from the design trim, SI, radians) is::

        u_loop = u0_loop - K (x_loop - x0_loop) - Ki xi,   d xi/dt = r - C x_loop

    Attributes
    ----------
    name : str
        "longitudinal" or "lateral".
    states, inputs, tracked : tuple of str
        Loop states, loop inputs, tracked outputs (one integrator each).
    state_index, input_index, tracked_index : tuple of int
        Positions in X (nine states), U (six inputs) and in ``states``.
    K : ndarray (m, n)
        State gain.
    Ki : ndarray (m, p)
        Integral gain (``xi = int(r - y)``).
    A_aug, B_aug : ndarray
        Augmented plant the assignment was made on.
    result : EigenstructureResult
        Eigenvalues, eigenvectors and angles (desired vs achieved).
    mode_names : tuple of str
        A name per assigned eigenvalue.
    airspeed_mps : float
        Airspeed of the design trim.
    x0, u0 : ndarray (9,), (6,)
        Design trim.
    input_basis : ndarray (m, r)
        Effective input directions the design used.
    """

    name: str
    states: tuple
    inputs: tuple
    tracked: tuple
    state_index: tuple
    input_index: tuple
    tracked_index: tuple
    K: np.ndarray
    Ki: np.ndarray
    A_aug: np.ndarray
    B_aug: np.ndarray
    result: EigenstructureResult = field(repr=False)
    mode_names: tuple
    airspeed_mps: float
    x0: np.ndarray
    u0: np.ndarray
    input_basis: np.ndarray = field(repr=False)

    @property
    def K_aug(self) -> np.ndarray:
        return np.hstack([self.K, self.Ki])

    @property
    def eigenvalues(self) -> np.ndarray:
        return self.result.eigenvalues

    @property
    def closed_loop_matrix(self) -> np.ndarray:
        return self.A_aug - self.B_aug @ self.K_aug

    def table(self) -> list[dict]:
        """Per eigenvalue: mode name, assigned, achieved, eigenvector angle (deg)."""
        r = self.result
        return [
            {
                "mode": self.mode_names[i],
                "assigned": complex(r.eigenvalues[i]),
                "achieved": complex(r.closed_loop_eigenvalues[i]),
                "angle_deg": float(r.angles_deg[i]),
            }
            for i in range(len(r.eigenvalues))
        ]

    def summary(self) -> str:
        lines = [f"{self.name} loop at {self.airspeed_mps:g} m/s: states {list(self.states)}, "
                 f"integrators on {list(self.tracked)}, inputs {list(self.inputs)}"]
        for row in self.table():
            lam = row["assigned"]
            lines.append(f"  {row['mode']:>14}: {lam.real:+8.3f}{lam.imag:+8.3f}j   eigenvector angle "
                         f"{row['angle_deg']:6.2f} deg")
        with np.printoptions(precision=4, suppress=True, linewidth=140):
            lines.append("  K  =\n" + str(self.K))
            lines.append("  Ki =\n" + str(self.Ki))
        return "\n".join(lines)


def design_pi_loop(name, A, B, states, inputs, tracked, state_index, input_index, eigenvalues, vectors,
                   masks, mode_names, airspeed_mps, x0, u0) -> LoopDesign:
    """Cut a loop out of (A 9x9, B 9x6), augment it with integrators, assign.

    ``eigenvalues``, ``vectors`` and ``masks`` refer to the augmented state
    (loop states followed by one integrator per tracked output).

    Parameters
    ----------
    name : str
        The loop's name (``"lon"``, ``"lat"``).
    A, B : array_like
        The full linear model (9x9, 9x6).
    states, inputs : sequence of str
        Names of the loop's states and inputs.
    tracked : sequence of str
        The loop states that get an integrator.
    state_index, input_index : sequence of int
        Their rows and columns in ``A`` and ``B``.
    eigenvalues : sequence of complex
        The eigenvalues to assign (augmented state).
    vectors : sequence of array_like
        The desired eigenvectors, one per eigenvalue.
    masks : sequence of array_like
        Which entries of each desired eigenvector are specified.
    mode_names : sequence of str
        A name per eigenvalue, for the report.
    airspeed_mps : float
        The trim airspeed, m/s.
    x0 : ndarray (9,)
        The trimmed state.
    u0 : ndarray (6,)
        The trimmed input.
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    si, ui = list(state_index), list(input_index)
    Al, Bl = A[np.ix_(si, si)], B[np.ix_(si, ui)]
    ti = tuple(states.index(t) for t in tracked)
    C = np.zeros((len(tracked), len(states)))
    for k, j in enumerate(ti):
        C[k, j] = 1.0
    T = effective_input_basis(Bl)
    A_aug, B_aug = augment_with_integrators(Al, Bl @ T, C)
    res = assign_eigenstructure(A_aug, B_aug, eigenvalues, vectors, masks)
    K_aug = T @ res.K
    K, Ki = split_augmented_gain(K_aug, len(states))
    return LoopDesign(
        name=name, states=tuple(states), inputs=tuple(inputs), tracked=tuple(tracked),
        state_index=tuple(state_index), input_index=tuple(input_index), tracked_index=ti,
        K=K, Ki=Ki, A_aug=A_aug, B_aug=np.vstack([Bl, np.zeros((len(tracked), len(ui)))]),
        result=res, mode_names=tuple(mode_names), airspeed_mps=float(airspeed_mps),
        x0=np.asarray(x0, float).copy(), u0=np.asarray(u0, float).copy(), input_basis=T,
    )


def _eigs(spec, default):
    spec = dict(default if spec is None else spec)
    unknown = set(spec) - set(default)
    if unknown:
        raise DesignError(f"eigenvalues: unknown mode(s) {sorted(unknown)}; use {sorted(default)}")
    return {k: tuple(complex(v) for v in spec.get(k, default[k])) for k in default}


def design_longitudinal(lm, eigenvalues=None, airspeed_loop="throttle", energy_split=None) -> LoopDesign:
    """Longitudinal PI loop (airspeed and height) for a linear model.

    Parameters
    ----------
    lm : LinearModel
        Nine-state model about a trim (``lm.A``, ``lm.B``, ``lm.trim``).
    eigenvalues : dict, optional
        ``{"short_period": (pair), "airspeed": (2 values), "height": (3
        values)}`` in rad/s; defaults :data:`LON_EIGENVALUES` (``"throttle"``)
        or :data:`ENERGY_EIGENVALUES` (``"energy"``).
    airspeed_loop : {"throttle", "energy"}
        ``"throttle"`` (default): the two airspeed modes have ``Z = 0`` and
        the three height modes ``V = 0`` (airspeed on the throttle alone).
        ``"energy"``: the airspeed modes become total-energy modes.  With the
        specific energy ``E = V0 V - g Z`` and the energy balance ``D = -g Z
        - V0 V`` (``V0`` the trim airspeed, ``Z`` down), they ask for ``V = 1,
        Z = -c V0 / g`` (``c`` = ``energy_split``, default
        :data:`ENERGY_SPLIT` = 1: ``D = 0``, the throttle changes the total
        energy while the elevator keeps the balance, as in TECS).  The
        height modes keep ``V = 0``: asking them for ``E = 0`` as well (the
        full TECS split) was measured worse in turbulence, because the
        height errors of the vertical gusts then turn into airspeed errors
        (docs/ftc.md).  Eigenvalues default to :data:`ENERGY_EIGENVALUES`
        (faster total-energy and height modes).  Still two masked entries
        per vector, met exactly.
    energy_split : float, optional
        ``c`` above (``"energy"`` only).

    Returns
    -------
    LoopDesign
        Gains for states ``[V, alpha, theta, q, Z]``, integrators on ``V``
        and ``Z``, inputs ``[throttle, elevator_right, elevator_left]``.
    """
    if airspeed_loop not in AIRSPEED_LOOPS:
        raise DesignError(f"airspeed_loop: unknown value {airspeed_loop!r}; choose one of "
                          f"{', '.join(repr(a) for a in AIRSPEED_LOOPS)}")
    energy = airspeed_loop == "energy"
    if energy_split is not None and not energy:
        raise DesignError("energy_split: only with airspeed_loop = 'energy'")
    ev = _eigs(eigenvalues, ENERGY_EIGENVALUES if energy else LON_EIGENVALUES)
    if len(ev["short_period"]) != 2 or len(ev["airspeed"]) != 2 or len(ev["height"]) != 3:
        raise DesignError("eigenvalues: give 2 short_period (a pair), 2 airspeed and 3 height values")
    nan = np.nan
    if energy:
        c = ENERGY_SPLIT if energy_split is None else float(energy_split)
        V0 = float(lm.trim.airspeed_mps)
        z_energy = -c * V0 / GRAVITY
        mode_v = "total_energy"
    else:
        z_energy = 0
        mode_v = "airspeed"
    # augmented state: V, alpha, theta, q, Z, xi_V, xi_Z
    lams, vecs, masks, names = [], [], [], []
    for lam in ev["short_period"]:
        lams.append(lam)
        vecs.append(np.array([0, 1, nan, nan, 0, nan, nan], dtype=complex))
        masks.append(np.array([1, 1, 0, 0, 0, 0, 0], bool))
        names.append("short_period")
    for lam in ev["airspeed"]:
        lams.append(lam)
        vecs.append(np.array([1, nan, nan, nan, z_energy, nan, nan], dtype=complex))
        masks.append(np.array([1, 0, 0, 0, 1, 0, 0], bool))
        names.append(mode_v)
    for lam in ev["height"]:
        lams.append(lam)
        vecs.append(np.array([0, nan, nan, nan, 1, nan, nan], dtype=complex))
        masks.append(np.array([1, 0, 0, 0, 1, 0, 0], bool))
        names.append("height")
    return design_pi_loop(
        "longitudinal", lm.A, lm.B, LON_STATES, LON_INPUTS, ("V", "Z"), LON_STATE_INDEX, LON_INPUT_INDEX,
        lams, vecs, masks, names, lm.trim.airspeed_mps, lm.trim.x, lm.trim.u,
    )
