"""PUMA560 cross-check numbers (docs/robot-observers.md): the explicit AKB model against roboticstoolbox-python.

    python benchmarks/puma560_crosscheck.py

Needs the test extra (``pip install ".[test]"``).  Prints, over 200 random configurations
(joints 4-6 locked at 0), the largest difference relative to the largest reference value per
entry of M, C (random velocities in [-2, 2] rad/s) and G, for

* the published AKB 1986 constants vs the toolbox's RNE of Corke's AKB link data;
* the AKB formulas with constants fitted from each toolbox model (30 other configurations),

and the fitted constants beside the published ones.
"""

import numpy as np
import roboticstoolbox as rtb
from roboticstoolbox import DHRobot, RevoluteMDH

from uav_fdi.robots.puma560 import AKB_1986, CORKE_AKB_LINKS, Puma560, fit_akb_constants

PI = np.pi


def sample(robot, Q, QD, off):
    z = np.zeros(3)
    M = np.array([robot.inertia(np.r_[q + off, z])[:3, :3] for q in Q])
    G = np.array([robot.gravload(np.r_[q + off, z])[:3] for q in Q])
    C = np.array([robot.coriolis(np.r_[q + off, z], np.r_[qd, z])[:3, :3] for q, qd in zip(Q, QD)])
    return M, C, G


def rel(a, b):
    return np.abs(a - b).max(axis=0) / np.maximum(np.abs(b).max(axis=0), 1e-300)


def main():
    rng = np.random.default_rng(2013)
    Qfit = rng.uniform(-PI, PI, (30, 3))
    Q, QD = rng.uniform(-PI, PI, (200, 3)), rng.uniform(-2, 2, (200, 3))
    akb = DHRobot([RevoluteMDH(d=d, a=a, alpha=al, m=m, r=r, I=I, Jm=Jm, G=G)
                   for d, a, al, m, r, I, Jm, G in CORKE_AKB_LINKS], name="puma560akb")
    std = rtb.models.DH.Puma560()
    np.set_printoptions(precision=4, suppress=True)
    for label, robot, off in (("Corke AKB data (MDH)", akb, np.zeros(3)),
                              ("shipped Puma560 (standard DH, 8/95)", std, np.array([0, PI, PI]))):
        Mr, Cr, Gr = sample(robot, Q, QD, off)
        Mf, _, Gf = sample(robot, Qfit, np.zeros_like(Qfit), off)
        k, res = fit_akb_constants(Qfit, Mf, Gf, [L.G ** 2 * L.Jm for L in robot.links[:3]])
        for name, model in (("published AKB 1986", Puma560()), ("fitted", Puma560(k))):
            if name.startswith("published") and robot is std:
                continue
            Cm = model.coriolis(Q, QD)
            print(f"\n{label}, {name} constants")
            print(f"  largest over all entries: M {rel(model.mass(Q), Mr).max():.2e}, "
                  f"C {np.abs(Cm - Cr).max() / np.abs(Cr).max():.2e}, "
                  f"G {rel(model.gravity(Q)[:, 1:], Gr[:, 1:]).max():.2e}")
            print("  M rel. per entry\n", rel(model.mass(Q), Mr))
            print("  C rel. per entry (to max |C|)\n", np.abs(Cm - Cr).max(axis=0) / np.abs(Cr).max())
            print("  G2, G3 rel.", rel(model.gravity(Q)[:, 1:], Gr[:, 1:]))
        print(f"  fit residual {res:.1e}")
        print("  fitted vs published:", {n: (round(v, 5), getattr(AKB_1986, n)) for n, v in k.as_dict().items()
                                         if v != 0.0})


if __name__ == "__main__":
    main()
