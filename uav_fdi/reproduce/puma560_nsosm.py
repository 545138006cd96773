"""Reproduction of the robot fault-diagnosis paper's PUMA560 simulation (Section 5, Figs. 3-9).

The closed loop: the three-joint PUMA560 (:mod:`uav_fdi.robots.puma560`) under
computed-torque control follows a desired trajectory; friction is the modelling
uncertainty eta; a fault ``gamma(t - T_f) phi`` enters at ``T_f = 10 s``.  The detection
observer (8)-(10) raises the alarm; its time is ``T_k``, from which the NN observer and the
NSOSM's network are switched on.  The SOSM and NSOSM run throughout.

Integration: fixed step ``dt = 1e-4 s`` (the paper's "sampling time"); the plant by explicit
Euler (Simulink's fixed-step ``ode1``) with the torque held over the step; the controller and
the observers run at the same 10 kHz, the observers as described in
:mod:`uav_fdi.observers.robot.fault_observers`.
Nothing is random except the network's initial hidden weights, drawn from a fixed seed.
Several cases (fault-free, phi1, phi2) run together along a leading batch axis.

Example
-------
>>> s = Settings(t_end_s=0.01)
>>> r = simulate(["phi1"], s)
>>> r.time_s.shape, r.estimate["sosm"].shape
((10,), (10, 1, 3))
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import math

import numpy as np

from uav_fdi.observers.robot.fault_observers import (DetectionObserver, NNObserver, NSOSMObserver,
                                               SuperTwistingObserver, sosm_max_rate)
from uav_fdi.robots.puma560 import FAULTS, Friction, Puma560, computed_torque, desired_trajectory

__all__ = ["Settings", "SimResult", "simulate", "metrics", "OBSERVERS", "MAX_STEPS", "step_count"]

#: Most integration steps one simulation may take (as a flight's, ``uav_fdi.runtime.scenario.MAX_STEPS``): the
#: step count is bounded before anything is allocated or run.
MAX_STEPS = 1_000_000

OBSERVERS = ("nn", "sosm", "nsosm")


@dataclass(frozen=True)
class Settings:
    """The simulation's settings: the paper's where it gives them (§4.6), ours where they are lost.

    Parameters
    ----------
    dt_s : float
        Integration step, s (paper: 1e-4).
    t_end_s : float
        Length of the simulation, s.
    t_fault_s : float
        The fault's onset, s (paper: 10).
    lam : float
        The observers' ``lambda`` (paper: ``A = diag(-10, -10, -10)``).
    k1, k2 : float
        Super-twisting gains (paper: 4, 4).
    omega : float
        The NSOSM's switching error (paper: 0.1).
    n_hidden : int
        Hidden neurons (paper: 30).
    alpha, rho : tuple of float
        Learning rates and e-modification gains (paper: 5, 5 and 0.02, 0.02).
    v0_scale : float
        ``V_hat(0)`` uniform in ``[-v0_scale, v0_scale]``.
    seed : int
        Seed of ``V_hat(0)``.
    friction_scale : float
        Fraction of Corke's link friction (``docs/robot-observers.md``).
    eta_bar : tuple of float
        The known bound of ``|eta_i|``, rad/s^2.
    record_every : int
        Keep every this-many-th sample in the result.
    converged_after_s : float
        The RMS errors are taken over ``[T_f + converged_after_s, t_end]``, s.
    nsosm_latch : bool
        The NSOSM's ``s_t`` stays 1 once sliding has broken (eq. 51 read as a latch; False: literal).
    """

    dt_s: float = 1e-4              # paper: sampling time 1e-4
    t_end_s: float = 20.0           # ours (the span of the paper's figures is not recoverable)
    t_fault_s: float = 10.0         # paper
    lam: float = 10.0               # paper: A = diag(-10, -10, -10)
    k1: float = 4.0                 # paper
    k2: float = 4.0                 # paper
    omega: float = 0.1              # paper
    n_hidden: int = 30              # paper
    alpha: tuple = (5.0, 5.0)       # paper
    rho: tuple = (0.02, 0.02)       # paper
    v0_scale: float = 0.1           # ours: V_hat(0) uniform in [-0.1, 0.1]
    seed: int = 17                  # ours: seed of V_hat(0)
    friction_scale: float = 0.1     # ours: 10 % of Corke's link friction (docs/robot-observers.md)
    eta_bar: tuple = (1.0, 0.4, 1.0)  # ours: the known bound of |eta_i|, rad/s^2 (max |eta| 0.85, 0.26, 0.74)
    record_every: int = 10          # keep every 10th sample (1 kHz) in the result
    converged_after_s: float = 5.0  # RMS over [T_f + this, t_end]
    nsosm_latch: bool = True        # ours: s_t stays 1 once sliding has broken (eq. 51 read as a latch; False: literal)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class SimResult:
    """Recorded signals, each (K, N, ...) at the recorded samples, N the cases.

    Parameters
    ----------
    faults : list
        The fault of each case (None, ``"phi1"`` or ``"phi2"``).
    settings : Settings
        The settings flown.
    time_s : ndarray (K,)
        The recorded times, s.
    q, q_d : ndarray (K, N, 3)
        Joint angles and their desired values, rad.
    fault : ndarray (K, N, 3)
        The fault ``gamma phi``, rad/s^2.
    eta : ndarray (K, N, 3)
        The uncertainty, rad/s^2.
    estimate : dict
        Observer name -> its fault estimate (K, N, 3).
    residual : ndarray (K, N, 3)
        The detection residual ``x_tilde``.
    threshold : ndarray (K, 3)
        The detection threshold ``x_bar(t)``.
    switch : ndarray (K, N, 3)
        The NSOSM's ``s_t``.
    detection_time_s : ndarray (N,)
        Time of the alarm, s (nan: none).
    nsosm_switched : ndarray (N,)
        Whether ``s_t`` was ever 1.
    max_rate : ndarray (N, 3)
        Largest ``|d/dt (eta + gamma phi)|``, rad/s^3.
    """

    faults: list
    settings: Settings
    time_s: np.ndarray
    q: np.ndarray
    q_d: np.ndarray
    fault: np.ndarray               # gamma phi, rad/s^2
    eta: np.ndarray                 # the uncertainty, rad/s^2
    estimate: dict                  # observer -> (K, N, 3)
    residual: np.ndarray            # detection residual x_tilde
    threshold: np.ndarray           # x_bar(t), (K, 3)
    switch: np.ndarray              # NSOSM s_t, (K, N, 3)
    detection_time_s: np.ndarray    # (N,), nan if no alarm
    nsosm_switched: np.ndarray      # (N,) whether s_t was ever 1
    max_rate: np.ndarray = field(default=None)  # (N, 3) max |d/dt (eta + gamma phi)|, rad/s^3


def step_count(dt_s: float, t_end_s: float) -> int:
    """The number of steps of a simulation, checked finite, positive and at most :data:`MAX_STEPS`.

    Parameters
    ----------
    dt_s : float
        Integration step, s.
    t_end_s : float
        Length of the simulation, s.

    Raises
    ------
    UserInputError
        A step or a span that is not a positive finite number, or more steps than :data:`MAX_STEPS`.

    Example
    -------
    >>> step_count(1e-4, 20.0)
    200000
    >>> step_count(1e-300, 20.0)
    Traceback (most recent call last):
    ...
    uav_fdi.errors.UserInputError: --dt-s, --t-end-s: 20 s at 1e-300 s is 2e+301 steps, more than the 1,000,000 \
allowed; give --dt-s >= 2e-05 s or --t-end-s <= 1e-294 s
    """
    from uav_fdi.errors import UserInputError

    for v, name in ((dt_s, "--dt-s"), (t_end_s, "--t-end-s")):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
            raise UserInputError(f"{name}: expected a positive finite number of seconds, got {v!r}")
    n = t_end_s / dt_s
    if not n <= MAX_STEPS:  # also an overflow to inf
        raise UserInputError(f"--dt-s, --t-end-s: {t_end_s:g} s at {dt_s:g} s is {n:.3g} steps, more than the "
                             f"{MAX_STEPS:,} allowed; give --dt-s >= {t_end_s / MAX_STEPS:.3g} s or --t-end-s <= "
                             f"{dt_s * MAX_STEPS:.3g} s")
    return int(round(n))


def simulate(faults, settings: Settings | None = None, model: Puma560 | None = None) -> SimResult:
    """Fly the closed loop for each entry of ``faults`` (``None``, ``"phi1"`` or ``"phi2"``) together.

    Parameters
    ----------
    faults : list
        One entry per case.
    settings : Settings
    model : Puma560
        The robot (default: AKB 1986 constants).
    """
    s = settings or Settings()
    model = model or Puma560()
    friction = Friction(scale=s.friction_scale)
    for f in faults:
        if f is not None and f not in FAULTS:
            raise ValueError(f"unknown fault {f!r}; choose one of {sorted(FAULTS)}")
    N, dt = len(faults), s.dt_s
    steps = step_count(dt, s.t_end_s)
    masks = {name: np.array([f == name for f in faults])[:, None] for name in FAULTS}

    present = [(name, fn, rate, masks[name]) for name, (fn, rate) in FAULTS.items() if masks[name].any()]

    def fault_accel(t, q, qd, tau):
        out = np.zeros_like(q)
        for _, fn, rate, mask in present:
            # eq. (3) (robots.puma560.fault_profile), scalar: the same profile for every joint
            g = 0.0 if t < s.t_fault_s else (1.0 if math.isinf(rate) else -math.expm1(-rate * (t - s.t_fault_s)))
            if g:
                out = out + (g * mask) * fn(q, qd, tau)
        return out

    q_d0, qd_d0, _ = desired_trajectory(np.zeros(N))
    q, qd = q_d0.copy(), qd_d0.copy()        # start on the trajectory
    det = DetectionObserver(qd, s.lam, s.eta_bar, dt)
    nn = NNObserver(qd, s.lam, dt, n_inputs=9, n_hidden=s.n_hidden, alpha=s.alpha, rho=s.rho,
                    v0_scale=s.v0_scale, seed=s.seed)
    sosm = SuperTwistingObserver(qd, s.k1, s.k2, dt)
    nsosm = NSOSMObserver(qd, s.k1, s.k2, dt, lam=s.lam, n_inputs=9, omega=s.omega, n_hidden=s.n_hidden,
                          alpha=s.alpha, rho=s.rho, v0_scale=s.v0_scale, seed=s.seed, latch=s.nsosm_latch)

    K = steps // s.record_every
    rec = {k: np.zeros((K, N, 3)) for k in ("q", "q_d", "fault", "eta", "residual", "nn", "sosm", "nsosm")}
    rec_switch = np.zeros((K, N, 3), dtype=bool)
    t_rec = np.zeros(K)
    max_rate = np.zeros((N, 3))
    prev_unknown = None
    for k in range(steps):
        t = k * dt
        q_d, qd_d, qdd_d = desired_trajectory(np.full(N, t))
        M, Cqd, G = model.terms(q, qd)
        tau = computed_torque(model, q, qd, q_d, qd_d, qdd_d, M=M, Cqd=Cqd, G=G)  # eq. (5)
        sol = np.linalg.solve(M, np.stack([tau - Cqd - G, -friction.torque(qd)], axis=-1))
        f, eta = sol[..., 0], sol[..., 1]          # nominal f of eq. (7); the uncertainty eta = -M^-1 F
        gphi = fault_accel(t, q, qd, tau)
        unknown = eta + gphi
        if prev_unknown is not None:
            max_rate = np.maximum(max_rate, np.abs(unknown - prev_unknown) / dt)
        prev_unknown = unknown
        xbar = np.concatenate([q, qd, tau], axis=-1)

        det.update(qd, f)
        nn.enable(det.detected)
        nsosm.enable(det.detected)
        e_nn = nn.update(qd, f, xbar)
        e_sosm = sosm.update(qd, f)
        e_nsosm = nsosm.update(qd, f, xbar)

        if k % s.record_every == 0 and k // s.record_every < K:
            i = k // s.record_every
            t_rec[i] = t
            for name, val in (("q", q), ("q_d", q_d), ("fault", gphi), ("eta", eta), ("residual", det.residual),
                              ("nn", e_nn), ("sosm", e_sosm), ("nsosm", e_nsosm)):
                rec[name][i] = val
            rec_switch[i] = nsosm.switch

        # plant: explicit Euler at dt (Simulink's fixed-step ode1), the torque held over the step
        q = q + dt * qd
        qd = qd + dt * (f + eta + gphi)

    thr = det.threshold(t_rec)
    return SimResult(faults=list(faults), settings=s, time_s=t_rec, q=rec["q"], q_d=rec["q_d"], fault=rec["fault"],
                     eta=rec["eta"], estimate={o: rec[o] for o in OBSERVERS}, residual=rec["residual"],
                     threshold=thr, switch=rec_switch, detection_time_s=det.detection_time,
                     nsosm_switched=nsosm.ever_switched, max_rate=max_rate)


def metrics(r: SimResult, case: int) -> dict:
    """Per joint: RMS of ``estimate - gamma phi`` over ``[T_f + converged_after_s, t_end]`` and its peak over ``[T_f, t_end]``.

    Parameters
    ----------
    r : SimResult
        The simulation.
    case : int
        The case's index.
    """
    s = r.settings
    conv = r.time_s >= s.t_fault_s + s.converged_after_s
    after = r.time_s >= s.t_fault_s
    joints = []
    for j in range(3):
        rms, peak = {}, {}
        for o in OBSERVERS:
            err = r.estimate[o][:, case, j] - r.fault[:, case, j]
            rms[o] = float(np.sqrt(np.mean(err[conv] ** 2))) if conv.any() else float("nan")
            peak[o] = float(np.abs(err[after]).max()) if after.any() else float("nan")
        joints.append({"joint": j + 1, "rms_error": rms, "peak_error": peak})
    dt = r.detection_time_s[case]
    return {
        "fault": r.faults[case],
        "detection_time_s": None if np.isnan(dt) else float(dt),
        "detection_delay_s": None if np.isnan(dt) else float(dt - s.t_fault_s),
        "false_alarm": bool(not np.isnan(dt) and dt < s.t_fault_s),
        "nsosm_switched": bool(r.nsosm_switched[case]),
        "max_rate_rad_s3": [float(v) for v in r.max_rate[case]],
        "sosm_admissible_rate_rad_s3": float(sosm_max_rate(s.k1, s.k2)),
        "max_abs_eta_rad_s2": [float(v) for v in np.abs(r.eta[:, case]).max(axis=0)],
        "eta_bar_rad_s2": list(s.eta_bar),
        "joints": joints,
    }
