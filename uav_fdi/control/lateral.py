"""Lateral autopilot: PI on bank angle by eigenstructure assignment.

Plant states ``[phi, beta, p, r]`` and inputs ``[aileron_right,
aileron_left, rudder]``; one integrator ``xi_phi = int(phi_ref - phi)``.
The desired eigenstructure decouples roll from sideslip: the roll
subsidence and the two bank modes are asked for zero ``beta``, the Dutch
roll pair for zero ``phi`` and ``p``.

Split surfaces: in the lateral subsystem the right and left aileron columns
of ``B`` are opposite (the symmetric aileron moves only longitudinal
states), so the design uses the effective input directions (see
:func:`uav_fdi.control.longitudinal.effective_input_basis`) and the gains
of the two halves come out equal and opposite.

Turn feed-forward: :func:`coordinated_turn_offsets` solves the linear model
for the steady coordinated turn (``beta = 0``) per radian of bank, so the
autopilot can schedule ``x0``/``u0`` on the bank reference and leave the
integrator only the model error.
"""

from __future__ import annotations

import numpy as np

from uav_fdi.control.longitudinal import LoopDesign, _eigs, design_pi_loop, effective_input_basis
from uav_fdi.errors import DesignError

__all__ = ["design_lateral", "coordinated_turn_offsets", "LAT_STATES", "LAT_STATE_INDEX", "LAT_INPUTS",
           "LAT_INPUT_INDEX", "LAT_EIGENVALUES"]

LAT_STATES = ("phi", "beta", "p", "r")
LAT_STATE_INDEX = (0, 4, 5, 7)
LAT_INPUTS = ("aileron_right", "aileron_left", "rudder")
LAT_INPUT_INDEX = (1, 2, 5)

#: Default closed-loop eigenvalues (rad/s) of the augmented lateral loop.
LAT_EIGENVALUES = {
    "roll": (-12.0,),
    "bank": (-2.0, -3.0),
    "dutch_roll": (-2.5 + 3.0j, -2.5 - 3.0j),
}


def design_lateral(lm, eigenvalues=None) -> LoopDesign:
    """Lateral PI loop (bank angle) for a linear model.

    Parameters
    ----------
    lm : LinearModel
        Nine-state model about a trim.
    eigenvalues : dict, optional
        ``{"roll": (1 value), "bank": (2 values), "dutch_roll": (pair)}``
        in rad/s; defaults :data:`LAT_EIGENVALUES`.
    """
    ev = _eigs(eigenvalues, LAT_EIGENVALUES)
    if len(ev["roll"]) != 1 or len(ev["bank"]) != 2 or len(ev["dutch_roll"]) != 2:
        raise DesignError("eigenvalues: give 1 roll, 2 bank and 2 dutch_roll (a pair) values")
    nan = np.nan
    # augmented state: phi, beta, p, r, xi_phi
    lams, vecs, masks, names = [], [], [], []
    for lam in ev["roll"]:
        lams.append(lam)
        vecs.append(np.array([nan, 0, 1, nan, nan], dtype=complex))
        masks.append(np.array([0, 1, 1, 0, 0], bool))
        names.append("roll")
    for lam in ev["bank"]:
        lams.append(lam)
        vecs.append(np.array([1, 0, nan, nan, nan], dtype=complex))
        masks.append(np.array([1, 1, 0, 0, 0], bool))
        names.append("bank")
    for lam in ev["dutch_roll"]:
        lams.append(lam)
        vecs.append(np.array([0, 1, 0, nan, nan], dtype=complex))
        masks.append(np.array([1, 1, 1, 0, 0], bool))
        names.append("dutch_roll")
    return design_pi_loop(
        "lateral", lm.A, lm.B, LAT_STATES, LAT_INPUTS, ("phi",), LAT_STATE_INDEX, LAT_INPUT_INDEX,
        lams, vecs, masks, names, lm.trim.airspeed_mps, lm.trim.x, lm.trim.u,
    )


def coordinated_turn_offsets(lm):
    """Steady coordinated turn of the linear lateral model, per radian of bank.

    Solves ``A_lat dx + B_lat du = 0`` with ``d phi = 1``, ``d beta = 0`` for
    ``(d p, d r)`` and the effective lateral inputs (minimum-norm over the
    split ailerons).

    Parameters
    ----------
    lm : LinearModel
        The linear model about the trim.

    Returns
    -------
    dx : ndarray (9,)
        State offset per rad of bank (entries phi = 1, p, r).
    du : ndarray (6,)
        Input offset per rad of bank (ailerons, rudder).
    """
    si, ui = list(LAT_STATE_INDEX), list(LAT_INPUT_INDEX)
    A, B = np.asarray(lm.A, float), np.asarray(lm.B, float)
    Al, Bl = A[np.ix_(si, si)], B[np.ix_(si, ui)]
    T = effective_input_basis(Bl)
    # unknowns: p, r, effective inputs
    M = np.hstack([Al[:, [2, 3]], Bl @ T])
    rhs = -Al[:, 0]
    sol, *_ = np.linalg.lstsq(M, rhs, rcond=None)
    dx = np.zeros(9)
    dx[0] = 1.0
    dx[5], dx[7] = sol[0], sol[1]
    du = np.zeros(6)
    du[ui] = T @ sol[2:]
    return dx, du
