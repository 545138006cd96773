"""Linear models shared by several test files (importable: pytest puts tests/ on sys.path)."""

from pathlib import Path

import numpy as np

from uav_fdi.linear.linearize import load_linear_model

TRIM_DIR = Path(__file__).resolve().parents[1] / "trim"


def committed_model(backend="builtin", airspeed_mps=25):
    """The committed trim/ linear model of our aircraft (A, B)."""
    lm = load_linear_model(TRIM_DIR / f"{backend}_{airspeed_mps}mps_100m.json")
    return lm.A, lm.B


def committed_trim_params():
    """``pytest.param`` of every committed trim/ linear model of our aircraft (path, id ``backend-airspeed``)."""
    import pytest

    from uav_fdi.linear.linearize import trim_file_name

    out = []
    for b in ("builtin", "jsbsim"):
        for v in (20, 25, 30):
            p = TRIM_DIR / trim_file_name(b, v, 100)
            if p.is_file():
                out.append(pytest.param(p, id=f"{b}-{v}"))
    return out


def random_transformation(rng, k, spread=1.0):
    """Random nonsingular k x k matrix with condition number <= 10**spread."""
    Q1 = np.linalg.qr(rng.standard_normal((k, k)))[0]
    Q2 = np.linalg.qr(rng.standard_normal((k, k)))[0]
    return Q1 @ np.diag(10.0 ** rng.uniform(-spread / 2, spread / 2, size=k)) @ Q2


def hidden_system(rng, zm, z0, zp, n_b, p_b, q, observable_plus=False):
    """SCB-form system with chosen zeros, hidden by random nonsingular transformations."""
    zs = list(zm) + list(z0) + list(zp)
    n_a, n_am = len(zs), len(zm)
    n, p = n_a + n_b + q, q + p_b
    Ab = np.zeros((n, n))
    Ab[:n_a, :n_a] = np.diag(zs)
    Cb = rng.standard_normal((p_b, n_b))
    ia, ib, idd = slice(0, n_a), slice(n_a, n_a + n_b), slice(n_a + n_b, n)
    Ab[ia, ib] = rng.standard_normal((n_a, p_b)) @ Cb
    Ab[ia, idd] = rng.standard_normal((n_a, q))
    Ab[ib, ib] = rng.standard_normal((n_b, n_b))
    Ab[ib, idd] = rng.standard_normal((n_b, q))
    Ab[idd, :] = rng.standard_normal((q, n))
    if not observable_plus:
        Ab[idd, n_am:n_a] = 0.0
    Gb = np.zeros((n, q))
    Gb[idd] = np.eye(q)
    Cbar = np.zeros((p, n))
    Cbar[:q, idd] = np.eye(q)
    Cbar[q:, ib] = Cb
    T1, T2, T3 = (random_transformation(rng, k) for k in (n, p, q))
    T1i = np.linalg.inv(T1)
    return T1 @ Ab @ T1i, T1 @ Gb @ T3, T2 @ Cbar @ T1i
