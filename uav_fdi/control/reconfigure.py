"""The reconfigured autopilot: the healthy loops' design, flown on the actuators left after a failure.

After an isolation the failed actuator is held at its *estimated* position and
the aircraft is re-trimmed about it (:mod:`uav_fdi.linear.fault_trim`).  The
healthy autopilot has two loops: longitudinal on the throttle and the symmetric
elevator, lateral on the differential aileron and the rudder.  After a failure
those combinations no longer exist (one elevator half is left, or one aileron),
so the loops are given **virtual inputs** instead: the throttle and the three
angular accelerations (roll, pitch, yaw).  A control allocation maps them to the
remaining surfaces:

    P = W (M W)^+,   M = the roll, pitch and yaw rows of B at the new trim, remaining surfaces
                     W = each surface's travel (a minimum-travel allocation)

so a pitch command moves the remaining elevator half *and* the collective
ailerons in the proportions that give pitch without roll or yaw, and a roll
command moves the remaining aileron *and* the differential elevators.  The
loops are then designed exactly as the healthy ones
(:func:`~uav_fdi.control.longitudinal.design_longitudinal`,
:func:`~uav_fdi.control.lateral.design_lateral`: the same eigenvalues, the same
eigenvectors, eigenstructure assignment) on the model whose B has the virtual
columns, and their gains are mapped back through ``P``.  A design on all five
surfaces at once puts large gains on the weak directions (the differential
elevator's roll is 6 % of an aileron's); the allocation gives each weak
surface only the share its effectiveness earns.

A second failure (after a first reconfiguration) is flown the same way with
both surfaces held: ``failed`` is then a pair of indices, the allocation spans
the four surfaces left, and the fault trim holds both.

A lost throttle leaves the longitudinal loop one virtual input (pitch), so it
tracks one output: the height where level flight still trims at the held
throttle (the airspeed is then the trim's), else the airspeed of the best glide
(the height state left out).

Example
-------
>>> import math
>>> from uav_fdi.dynamics.builtin import BuiltinBackend
>>> from uav_fdi.linear.fault_trim import trim_fixed
>>> from uav_fdi.linear.linearize import linearize
>>> b = BuiltinBackend("aerosonde")
>>> lm = linearize(b, trim_fixed(b, 25.0, 100.0, {1: math.radians(8.0)}))
>>> law = design_reconfigured(lm, failed=1)
>>> law.K.shape, bool(abs(law.K[1]).max() == 0.0)
((6, 9), True)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from uav_fdi.aircraft.params import ACTUATOR_NAMES
from uav_fdi.control.autopilot import rate_feedforward
from uav_fdi.control.lateral import (
    LAT_EIGENVALUES,
    LAT_INPUT_INDEX,
    LAT_STATE_INDEX,
    LAT_STATES,
    coordinated_turn_offsets,
    design_lateral,
)
from uav_fdi.control.longitudinal import (
    LON_EIGENVALUES,
    LON_STATE_INDEX,
    LON_STATES,
    LoopDesign,
    _eigs,
    design_longitudinal,
    design_pi_loop,
)
from uav_fdi.errors import DesignError, TrimError

__all__ = ["ReconfiguredLaw", "ReconfigurationPlan", "design_reconfigured", "plan_reconfiguration", "allocation_matrix",
           "level_airspeed_for_throttle", "held_indices", "RECONFIGURED_LAT_EIGENVALUES", "TRACKED_INDEX", "TRACKINGS", "RECONFIGURATION_AIRSPEEDS_MPS", "THROTTLE_SCAN_MPS"]

#: Position of each tracked output's integrator in the autopilot's ``xi = [xi_V, xi_Z, xi_phi]``.
TRACKED_INDEX = {"V": 0, "Z": 1, "phi": 2}
#: The trackings a reconfiguration may ask for: a failed surface; the throttle held (level, or a glide).
TRACKINGS = (("V", "Z", "phi"), ("Z", "phi"), ("V", "phi"))
#: Virtual input columns, placed where the healthy loops take their inputs: the longitudinal loop's
#: (0, 3, 4) are (throttle, pitch, unused), the lateral loop's (1, 2, 5) are (roll, unused, yaw).
_VIRTUAL = {"throttle": 0, "roll": 1, "pitch": 3, "yaw": 5}
_MOMENT_ROWS = (5, 6, 7)  # p, q, r in X
#: Below this fraction of the healthy yaw effectiveness (travel-weighted) the yaw input is dropped (a lost
#: rudder: the ailerons' adverse yaw is no yaw control) and the Dutch roll keeps its open-loop eigenvalues.
WEAK_YAW_FRACTION = 0.25
#: Weight of the ailerons (relative to their travel) in the pitch column of the allocation.
AILERON_PITCH_WEIGHT = 0.2
#: Lateral eigenvalues (rad/s) of a reconfigured law: the healthy loop's (:data:`LAT_EIGENVALUES`) with the bank
#: modes at -4, -6 instead of -2, -3.  JSBSim's roll gusts left 3.1-3.8 deg of bank error after settling in the
#: reconfigured flights with the healthy ones (25 m/s, light turbulence; rudder stuck at +8 deg: 3.8, 3.4 and
#: 2.8 deg with the bank modes at (-2, -3), (-3, -4.5) and (-4, -6); docs/ftc.md).
RECONFIGURED_LAT_EIGENVALUES = {**LAT_EIGENVALUES, "bank": (-4.0, -6.0)}
#: Below this fraction of the healthy pitch effectiveness (travel-weighted) no law is designed: with both
#: elevator halves held the collective ailerons keep about 20 % of it, and the one such flight measured
#: (built-in, 25 m/s, docs/ftc.md) departed, where the conservative mode on one held half had flown on.
WEAK_PITCH_FRACTION = 0.25


def held_indices(failed) -> tuple:
    """The held actuators' indices, sorted: ``failed`` is one index or a sequence of them.

    Parameters
    ----------
    failed : int or sequence of int
        One actuator index or several.

    Example
    -------
    >>> held_indices(3), held_indices([5, 1])
    ((3,), (1, 5))
    """
    out = (int(failed),) if np.ndim(failed) == 0 else tuple(sorted(int(j) for j in failed))
    if not out or len(set(out)) != len(out) or not all(0 <= j < 6 for j in out):
        raise DesignError(f"reconfiguration: failed actuators {failed!r} must be distinct indices in 0..5")
    return out


@dataclass
class ReconfiguredLaw:
    """A PI law about a trim with one actuator (or two) held, in the healthy autopilot's form.

    ``u = u0 + phi_c turn_du + ff_u rates - K (x_hat - x0) - Ki xi`` with
    ``x0 = trim x + phi_c turn_dx + ff_x rates`` (the tracked entries replaced
    by the references), ``rates = (V', Z')`` of the prefiltered references and
    ``phi_c`` the commanded bank.  ``failed`` holds the held actuators' indices
    (sorted); their rows of ``K``, ``Ki`` and the feed-forwards are zero and
    ``u0[failed]`` (``positions``) are the held positions.  ``allocation`` (6, 6)
    maps the virtual inputs to U.

    Parameters
    ----------
    failed : tuple of int
        The held actuators' indices, sorted.
    positions : tuple of float
        Their held positions (SI).
    tracked : tuple of str
        The references the law tracks with integral action (among ``V``, ``Z``, ``phi``).
    x0 : ndarray (9,)
        The trimmed state.
    u0 : ndarray (6,)
        The trimmed input (``u0[failed]`` the held positions).
    K, Ki : ndarray
        State and integral gains (rows of the held actuators zero).
    turn_dx, turn_du : ndarray
        State and input offsets per rad of commanded bank.
    ff_x, ff_u : ndarray
        State and input feed-forwards of the reference rates ``(V', Z')``.
    airspeed_mps : float
        The airspeed the law is designed at, m/s.
    allocation : ndarray (6, 6)
        Virtual inputs to U (:func:`allocation_matrix`).
    lon, lat : LoopDesign
        The longitudinal and lateral loop designs.
    """

    failed: tuple
    positions: tuple
    tracked: tuple
    x0: np.ndarray
    u0: np.ndarray
    K: np.ndarray
    Ki: np.ndarray
    turn_dx: np.ndarray
    turn_du: np.ndarray
    ff_x: np.ndarray
    ff_u: np.ndarray
    airspeed_mps: float
    allocation: np.ndarray
    lon: LoopDesign = field(repr=False)
    lat: LoopDesign = field(repr=False)

    @property
    def healthy(self) -> np.ndarray:
        """(6,) bool: the actuators the law moves."""
        return ~np.isin(np.arange(6), self.failed)

    @property
    def tracks(self) -> np.ndarray:
        """(3,) bool: which of ``xi = [xi_V, xi_Z, xi_phi]`` the law integrates."""
        return np.array([n in self.tracked for n in TRACKED_INDEX])

    def table(self) -> list[dict]:
        """Per eigenvalue of both loops: loop, mode, assigned, achieved, eigenvector angle (deg)."""
        return [dict(loop=d.name, **row) for d in (self.lon, self.lat) for row in d.table()]


def allocation_matrix(B, failed, travel) -> np.ndarray:
    """(6, 6) map from the virtual inputs (columns of :data:`_VIRTUAL`) to U, without the actuator(s) ``failed``.

    Each moment column is ``W_k (M W_k)^+ e_k`` over the remaining surfaces
    (``M``: the roll, pitch and yaw rows of ``B``; ``W_k``: their travels), so
    that ``M P = I`` where the remaining surfaces span the three moments.  The
    pitch column weighs the ailerons by :data:`AILERON_PITCH_WEIGHT`: pitch
    comes from the elevators first, and the ailerons keep their travel for roll
    (with the full weight, a saturating pitch demand after an elevator loss took
    the ailerons with it and the aircraft departed in roll, JSBSim, 22 m/s).
    Surfaces left with less than :data:`WEAK_PITCH_FRACTION` of the healthy
    pitch effectiveness raise a :class:`~uav_fdi.errors.DesignError`.

    Parameters
    ----------
    B : array_like (9, 6)
        The input matrix.
    failed : int or sequence of int
        The failed actuator(s).
    travel : array_like (6,)
        Each actuator's travel (the allocation's weights).
    """
    B = np.asarray(B, float)
    failed = held_indices(failed)
    surf = [j for j in range(1, 6) if j not in failed]
    travel = np.asarray(travel, float)
    M = B[np.ix_(_MOMENT_ROWS, surf)]
    w_all = travel[1:]
    pitch = np.linalg.norm(M[1] * travel[surf]) / np.linalg.norm(B[_MOMENT_ROWS[1], 1:] * w_all)
    if pitch < WEAK_PITCH_FRACTION:
        raise DesignError(f"reconfiguration: with {', '.join(ACTUATOR_NAMES[j] for j in failed)} held the "
                          f"surfaces left have {100 * pitch:.0f} % of the pitch authority (at least "
                          f"{100 * WEAK_PITCH_FRACTION:.0f} % needed)")
    yaw = np.linalg.norm(M[2] * travel[surf]) >= WEAK_YAW_FRACTION * np.linalg.norm(B[_MOMENT_ROWS[2], 1:] * w_all)
    axes = 3 if yaw else 2  # a lost rudder: roll and pitch only
    P = np.zeros((6, 6))
    if 0 not in failed:
        P[0, _VIRTUAL["throttle"]] = 1.0
    for k, axis in enumerate(("roll", "pitch", "yaw")[:axes]):
        w = travel[surf] * np.where((np.array(surf) <= 2) & (axis == "pitch"), AILERON_PITCH_WEIGHT, 1.0)
        W = np.diag(w)
        P[surf, _VIRTUAL[axis]] = (W @ np.linalg.pinv(M[:axes] @ W))[:, k]
    return P


def _throttle_loop(lm_v, tracked, eigenvalues):
    """The longitudinal loop on the pitch input alone, tracking one of V or Z."""
    ev = _eigs(eigenvalues, LON_EIGENVALUES)
    (t,) = [x for x in tracked if x in ("V", "Z")]
    states = LON_STATES if t == "Z" else LON_STATES[:4]
    index = LON_STATE_INDEX if t == "Z" else LON_STATE_INDEX[:4]
    if t == "Z":
        # the held thrust against the drag is all that moves the airspeed at a held height: its pole keeps
        # the drag's damping dV'/dV (asking the healthy -0.5 rad/s of the elevator alone costs gains of
        # 17 rad per m/s, and saturates at the first gust)
        speed = min(float(np.asarray(lm_v.A)[2, 2]), -0.02)
        lams = list(ev["short_period"]) + [speed] + list(ev["height"])
    else:
        lams = list(ev["short_period"]) + list(ev["airspeed"]) + list(ev["height"][:1])
    names = ["short_period"] * 2 + ["airspeed"] + (["height"] * 3 if t == "Z" else ["airspeed", "phugoid"])
    return design_pi_loop("longitudinal", lm_v.A, lm_v.B, states, ("throttle", "pitch", "unused"), (t,), index,
                          (0, 3, 4), lams, [None] * len(lams), None, names, lm_v.trim.airspeed_mps, lm_v.trim.x,
                          lm_v.trim.u)


def _roll_only_loop(lm_v, eigenvalues):
    """The lateral loop on the roll input alone; the Dutch roll keeps its open-loop eigenvalues."""
    ev = _eigs(eigenvalues, LAT_EIGENVALUES)
    A_lat = np.asarray(lm_v.A, float)[np.ix_(LAT_STATE_INDEX, LAT_STATE_INDEX)]
    ol = np.linalg.eigvals(A_lat)
    osc = ol[np.abs(ol.imag) > 1e-6]
    if osc.size < 2 or osc.real.max() >= 0.0:
        raise DesignError("reconfiguration: without yaw control the Dutch roll must be a stable open-loop pair "
                          f"(open-loop lateral eigenvalues {np.round(ol, 3).tolist()})")
    lam = osc[np.argmax(np.abs(osc.imag))]
    lams = list(ev["roll"]) + list(ev["bank"]) + [lam, np.conj(lam)]
    names = ["roll", "bank", "bank", "dutch_roll", "dutch_roll"]
    return design_pi_loop("lateral", lm_v.A, lm_v.B, LAT_STATES, ("roll", "unused", "yaw"), ("phi",),
                          LAT_STATE_INDEX, LAT_INPUT_INDEX, lams, [None] * 5, None, names, lm_v.trim.airspeed_mps,
                          lm_v.trim.x, lm_v.trim.u)


def _embed(d, rows=6, cols=9):
    K = np.zeros((rows, cols))
    K[np.ix_(d.input_index, d.state_index)] = d.K
    return K


def design_reconfigured(lm, failed, tracked=("V", "Z", "phi"), travel=None, lon_eigenvalues=None,
                        lat_eigenvalues=None) -> ReconfiguredLaw:
    """The healthy loops' design about ``lm`` (a trim with actuator ``failed`` held) on the others.

    Parameters
    ----------
    lm : LinearModel
        Nine-state model about the fault trim (:func:`~uav_fdi.linear.fault_trim.trim_fixed`).
    failed : int or sequence of int
        Index in U of the held actuator (or the indices of two held surfaces).
    tracked : tuple of str
        One of :data:`TRACKINGS`: ``("V", "Z", "phi")`` for a surface, ``("Z", "phi")`` or
        ``("V", "phi")`` for the throttle.
    travel : array_like (6,), optional
        Actuator travels (``u_max - u_min``) weighting the allocation; default ones.
    lon_eigenvalues, lat_eigenvalues : dict, optional
        As in the healthy loops; the lateral default is :data:`RECONFIGURED_LAT_EIGENVALUES`.

    Returns
    -------
    ReconfiguredLaw
    """
    tracked = tuple(tracked)
    lat_eigenvalues = RECONFIGURED_LAT_EIGENVALUES if lat_eigenvalues is None else lat_eigenvalues
    if tracked not in TRACKINGS:
        raise DesignError(f"reconfiguration: tracked outputs {tracked} not supported; use one of {TRACKINGS}")
    failed = held_indices(failed)
    throttle = 0 in failed
    if throttle and len(failed) > 1:
        raise DesignError("reconfiguration: a held throttle is flown with the five surfaces; two held actuators "
                          "must both be surfaces")
    if throttle == (tracked == TRACKINGS[0]):
        raise DesignError("reconfiguration: a held throttle tracks ('Z', 'phi') or ('V', 'phi'); a held surface "
                          "tracks ('V', 'Z', 'phi')")
    B = np.asarray(lm.B, float)
    P = allocation_matrix(B, failed, np.ones(6) if travel is None else travel)
    lm_v = replace(lm, B=B @ P)
    lon = design_longitudinal(lm_v, lon_eigenvalues) if not throttle else _throttle_loop(lm_v, tracked,
                                                                                         lon_eigenvalues)
    lat = design_lateral(lm_v, lat_eigenvalues) if P[:, _VIRTUAL["yaw"]].any() else _roll_only_loop(lm_v,
                                                                                                   lat_eigenvalues)
    K = P @ (_embed(lon) + _embed(lat))
    Ki_v = np.zeros((6, 3))
    for k, t in enumerate(lon.tracked):
        Ki_v[list(lon.input_index), TRACKED_INDEX[t]] = lon.Ki[:, k]
    Ki_v[list(lat.input_index), TRACKED_INDEX["phi"]] = lat.Ki[:, 0]
    Ki = P @ Ki_v
    turn_dx, turn_du_v = coordinated_turn_offsets(lm_v)
    ff_x, ff_u_v = np.zeros((9, 2)), np.zeros((6, 2))
    if not throttle:
        F = rate_feedforward(lm_v)  # [d alpha, d theta, d throttle, d pitch] per (V', Z')
        ff_x[3], ff_x[1] = F[0], F[1]
        ff_u_v[_VIRTUAL["throttle"]], ff_u_v[_VIRTUAL["pitch"]] = F[2], F[3]
    x0, u0 = np.array(lm.trim.x, float), np.array(lm.trim.u, float)
    return ReconfiguredLaw(failed=failed, positions=tuple(float(u0[j]) for j in failed), tracked=tracked, x0=x0,
                           u0=u0, K=K,
                           Ki=Ki, turn_dx=turn_dx, turn_du=P @ turn_du_v, ff_x=ff_x, ff_u=P @ ff_u_v,
                           airspeed_mps=float(lm.trim.airspeed_mps), allocation=P, lon=lon, lat=lat)


#: Airspeeds (m/s) a reconfiguration may move to when the current one does not trim, and the best glide's scan.
RECONFIGURATION_AIRSPEEDS_MPS = (20.0, 22.5, 25.0, 27.5, 30.0)


#: Airspeeds (m/s) of the healthy trims that tell at which airspeed a held throttle still flies level.
THROTTLE_SCAN_MPS = tuple(float(v) for v in range(18, 39))


def level_airspeed_for_throttle(backend, altitude_m, throttle, airspeed_mps, airspeeds_mps=THROTTLE_SCAN_MPS):
    """The airspeed nearest ``airspeed_mps`` whose healthy level trim needs exactly ``throttle``, or None.

    Interpolated in the healthy trims' throttle over ``airspeeds_mps``
    (the throttle a level trim needs is the drag curve: one airspeed on each of
    its sides at most).

    Parameters
    ----------
    backend : Backend
        The dynamics back-end.
    altitude_m : float
        Altitude, m.
    throttle : float
        The held throttle, 0..1.
    airspeed_mps : float
        The airspeed flown, m/s; the nearest solution is returned.
    airspeeds_mps : sequence of float
        The healthy trims' airspeeds to interpolate over.
    """
    from uav_fdi.linear.trim import trim

    pts = []
    for v in airspeeds_mps:
        try:
            pts.append((v, float(trim(backend, v, altitude_m, 0.0).u[0])))
        except TrimError:
            continue
    best = None
    for (v0, t0), (v1, t1) in zip(pts, pts[1:]):
        if min(t0, t1) <= throttle <= max(t0, t1) and t0 != t1:
            v = v0 + (throttle - t0) * (v1 - v0) / (t1 - t0)
            if best is None or abs(v - airspeed_mps) < abs(best - airspeed_mps):
                best = v
    return None if best is None else round(best, 2)


@dataclass
class ReconfigurationPlan:
    """What a reconfiguration decided: the law, the mode and why.

    ``mode`` is ``"reconfigured"`` (a surface held, or the throttle held where
    level flight still trims) or ``"glide"``; ``requested_airspeed_mps`` is the
    airspeed flown at the isolation, ``law.airspeed_mps`` the one chosen;
    ``not_trimmed`` lists the airspeeds tried first and why they failed;
    ``sink_rate_mps`` is the glide's (None in level flight).

    Parameters
    ----------
    law : ReconfiguredLaw
        The law to fly.
    mode : str
        ``"reconfigured"`` or ``"glide"``.
    requested_airspeed_mps : float
        The airspeed flown at the isolation, m/s.
    not_trimmed : list of str
        The airspeeds tried first and why they failed.
    sink_rate_mps : float or None
        The glide's sink rate, m/s (None in level flight).
    design_s : float
        Wall time of the re-trim and design, s.
    margin : float
        The authority the trim leaves (:meth:`margin_of`).
    trim : TrimPoint
        The trim the law is designed about.
    actuator : int
        The actuator whose failure this plan answers (the law may hold an earlier one too).
    """

    law: ReconfiguredLaw
    mode: str
    requested_airspeed_mps: float
    not_trimmed: list
    sink_rate_mps: float | None
    design_s: float = 0.0
    margin: float = 1.0
    trim: object = None  # the TrimPoint the law is designed about
    actuator: int = -1  # the actuator whose failure this plan answers (the law may hold an earlier one too)

    @property
    def position(self) -> float:
        """The held position of :attr:`actuator`."""
        return self.law.positions[self.law.failed.index(self.actuator)]

    @staticmethod
    def margin_of(u, failed, u_min, u_max) -> float:
        """The authority the trim ``u`` leaves: the smallest distance of a healthy surface to its limit, as a
        fraction of its half-travel (1: centred, 0: at a limit).  ``failed``: one index or several."""
        u, lo, hi = (np.asarray(v, float) for v in (u, u_min, u_max))
        held = held_indices(failed)
        surf = [j for j in range(1, 6) if j not in held]
        half, mid = (hi - lo)[surf] / 2.0, (hi + lo)[surf] / 2.0
        return float(np.min(1.0 - np.abs(u[surf] - mid) / half))

    def to_dict(self) -> dict:
        tp_x, tp_u = self.law.x0, self.law.u0
        return {"mode": self.mode, "failed_position": self.position,
                "held_positions": {ACTUATOR_NAMES[j]: v for j, v in zip(self.law.failed, self.law.positions)},
                "requested_airspeed_mps":
                self.requested_airspeed_mps, "airspeed_mps": self.law.airspeed_mps,
                "trim_bank_deg": math.degrees(tp_x[0]), "trim_sideslip_deg": math.degrees(tp_x[4]),
                "trim_alpha_deg": math.degrees(tp_x[3]), "trim_throttle": float(tp_u[0]),
                "trim_surfaces_deg": [math.degrees(v) for v in tp_u[1:]],
                "tracked": list(self.law.tracked), "not_trimmed": list(self.not_trimmed),
                "sink_rate_mps": self.sink_rate_mps, "design_s": self.design_s, "authority_margin": self.margin}


def plan_reconfiguration(backend, failed: int, position: float, airspeed_mps: float, altitude_m: float,
                         airspeeds_mps=RECONFIGURATION_AIRSPEEDS_MPS, held=None) -> ReconfigurationPlan:
    """Re-trim with actuator ``failed`` held at ``position`` (its estimate) and design the law about it.

    ``held``: ``{index: position}`` of actuators held by an earlier reconfiguration (a second failure;
    surfaces only), held too.

    A surface: the level trim at ``airspeed_mps``, else at the nearest of
    ``airspeeds_mps`` that trims.  The throttle: a level trim at the airspeed
    the held thrust sustains (:func:`level_airspeed_for_throttle`; the height
    and bank tracked), else the best glide over ``airspeeds_mps`` (the airspeed
    and bank tracked; mode ``"glide"``, or ``"reconfigured"`` when the held
    thrust climbs at every airspeed).

    Parameters
    ----------
    backend : Backend
        The dynamics back-end to re-trim.
    failed : int
        The failed actuator's index.
    position : float
        Its estimated position (SI), held in the trim.
    airspeed_mps : float
        The airspeed at the isolation, m/s.
    altitude_m : float
        Altitude, m.
    airspeeds_mps : sequence of float
        The airspeeds to fall back on.
    held : dict, optional
        ``{index: position}`` of actuators held by an earlier reconfiguration.

    Raises
    ------
    TrimError
        When nothing trims (the surface cannot be balanced at any airspeed tried).
    """
    from uav_fdi.linear.fault_trim import best_glide, nearest_fixed_trim, trim_fixed
    from uav_fdi.linear.linearize import linearize

    t0 = time.perf_counter()
    held = dict(held or {})
    if held and (0 in held or failed == 0):
        raise TrimError("no reconfiguration for a second failure with the throttle held: the law flies a held "
                        "throttle on all five surfaces")
    fixed = {**{int(j): float(v) for j, v in held.items()}, int(failed): float(position)}
    travel = np.asarray(backend.ac.u_max, float) - np.asarray(backend.ac.u_min, float)
    sink, mode, tracked = None, "reconfigured", ("V", "Z", "phi")
    if failed != 0:
        tp, tried = nearest_fixed_trim(backend, airspeed_mps, altitude_m, fixed, airspeeds_mps)
    else:
        tracked, tried = ("Z", "phi"), []
        v_level = level_airspeed_for_throttle(backend, altitude_m, position, airspeed_mps)
        tp = None
        if v_level is not None:
            try:
                tp = trim_fixed(backend, v_level, altitude_m, fixed)
            except TrimError as e:
                tried.append(str(e))
        else:
            tried.append(f"the throttle held at {100 * position:.0f} % trims no level flight between "
                         f"{THROTTLE_SCAN_MPS[0]:g} and {THROTTLE_SCAN_MPS[-1]:g} m/s")
        if tp is None:
            tp, sink = best_glide(backend, altitude_m, fixed, airspeeds_mps)
            mode, tracked = ("glide" if sink > 0 else "reconfigured"), ("V", "phi")
    law = design_reconfigured(linearize(backend, tp), tuple(fixed), tracked, travel=travel)
    return ReconfigurationPlan(law=law, mode=mode, requested_airspeed_mps=float(airspeed_mps), not_trimmed=tried,
                               sink_rate_mps=sink, design_s=round(time.perf_counter() - t0, 3),
                               margin=ReconfigurationPlan.margin_of(tp.u, tuple(fixed), backend.ac.u_min,
                                                                    backend.ac.u_max),
                               trim=tp, actuator=int(failed))
