"""The opt-in total-energy longitudinal design: ``[controller] airspeed_loop = "energy"``."""

import numpy as np
import pytest

from uav_fdi.control.autopilot import ENERGY_FILTER_GAINS_RAD_S, TRIM_DIR
from uav_fdi.control.longitudinal import (ENERGY_EIGENVALUES, GRAVITY, LON_EIGENVALUES, LON_STATES,
                                          design_longitudinal)
from uav_fdi.errors import DesignError, UserInputError
from uav_fdi.linear.linearize import load_linear_model, trim_file_name
from uav_fdi.runtime.scenario import parse_scenario
from models import committed_trim_params

IV, IZ = LON_STATES.index("V"), LON_STATES.index("Z")


@pytest.fixture(scope="module", params=committed_trim_params())
def energy(request):
    lm = load_linear_model(request.param)
    return lm, design_longitudinal(lm, airspeed_loop="energy")


def test_assigned_eigenvalues_stable(energy):
    _, d = energy
    cl = np.linalg.eigvals(d.closed_loop_matrix)
    assigned = [lam for mode in ("short_period", "airspeed", "height") for lam in ENERGY_EIGENVALUES[mode]]
    assert np.allclose(sorted(d.eigenvalues, key=lambda z: (z.real, z.imag)),
                       sorted(assigned, key=lambda z: (z.real, z.imag)))
    for lam in d.eigenvalues:
        assert np.min(np.abs(cl - lam)) < 1e-6
    assert cl.real.max() < 0
    assert d.mode_names.count("total_energy") == 2 and d.mode_names.count("height") == 3


def test_energy_balance_and_airspeed_neutral_height_modes(energy):
    """Total-energy modes keep the balance D = -g Z - V0 V = 0; height modes do not move V; exact."""
    lm, d = energy
    V0 = lm.trim.airspeed_mps
    A = d.closed_loop_matrix
    assert np.nanmax(d.result.angles_deg) < 1e-6
    for i, (lam, name) in enumerate(zip(d.eigenvalues, d.mode_names)):
        v = d.result.eigenvectors[:, i]
        assert np.linalg.norm(A @ v - lam * v) < 1e-6 * np.linalg.norm(v)  # an eigenvector of the closed loop
        if name == "total_energy":
            assert abs(GRAVITY * v[IZ] + V0 * v[IV]) < 1e-8 * abs(V0 * v[IV])
        elif name == "height":
            assert abs(v[IV]) < 1e-8 * abs(v[IZ])
    # the split elevator halves still get equal rows (no differential elevator)
    assert np.allclose(d.K[1], d.K[2], atol=1e-9 * np.abs(d.K).max())


def test_default_is_the_throttle_design_and_bad_values():
    lm = load_linear_model(TRIM_DIR / trim_file_name("builtin", 25, 100))
    a, b = design_longitudinal(lm), design_longitudinal(lm, airspeed_loop="throttle")
    assert np.array_equal(a.K_aug, b.K_aug) and a.mode_names == b.mode_names
    assert sorted(a.eigenvalues.real) == sorted(
        lam.real for m in ("short_period", "airspeed", "height") for lam in LON_EIGENVALUES[m])
    # energy_split = 0 gives the throttle design's eigenvectors (at the energy design's eigenvalues)
    z = design_longitudinal(lm, eigenvalues=LON_EIGENVALUES, airspeed_loop="energy", energy_split=0.0)
    assert np.allclose(z.K_aug, a.K_aug, rtol=1e-9, atol=1e-12)
    with pytest.raises(DesignError, match="airspeed_loop"):
        design_longitudinal(lm, airspeed_loop="tecs")
    with pytest.raises(DesignError, match="energy_split"):
        design_longitudinal(lm, energy_split=1.0)


def _doc(**controller):
    d = {"name": "x", "duration_s": 5.0, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}}
    if controller:
        d["controller"] = controller
    return d


def test_scenario_key():
    assert parse_scenario(_doc()).airspeed_loop == "throttle"
    assert parse_scenario(_doc(airspeed_loop="energy")).airspeed_loop == "energy"
    assert parse_scenario(_doc(airspeed_loop="throttle", schedule="backend")).airspeed_loop == "throttle"
    with pytest.raises(UserInputError, match=r"controller\.airspeed_loop: unknown value 'tecs'; choose one of "
                                             r"'throttle', 'energy'"):
        parse_scenario(_doc(airspeed_loop="tecs"))
    with pytest.raises(UserInputError, match=r"controller\.airspeed_loop: must be a string"):
        parse_scenario(_doc(airspeed_loop=1))
    with pytest.raises(UserInputError, match="controller.airspeed_loop"):
        parse_scenario(_doc(airspeed_loop="Energy"))


def test_threaded_to_the_autopilot_and_the_batches():
    from uav_fdi.runtime.batch import batch_groups
    from uav_fdi.runtime.loop import build_autopilot, build_plant

    sc = parse_scenario(_doc(airspeed_loop="energy"))
    plant, _ = build_plant(sc, "builtin")
    ap, sched = build_autopilot(sc, plant)
    assert sched["airspeed_loop"] == "energy"
    assert all(p.lon.mode_names.count("total_energy") == 2 for p in ap.points)
    assert np.allclose(np.diag(ap.points[0].filter_model.L), ENERGY_FILTER_GAINS_RAD_S)
    ap0, sched0 = build_autopilot(parse_scenario(_doc()), plant)
    assert "airspeed_loop" not in sched0 and all("total_energy" not in p.lon.mode_names for p in ap0.points)
    scs = [parse_scenario(_doc()), parse_scenario(_doc(airspeed_loop="energy")), parse_scenario(_doc())]
    assert batch_groups(scs) == [[0, 2], [1]]


def test_lower_airspeed_error_in_moderate_turbulence():
    """20 s built-in, 26 m/s, moderate turbulence, sensor noise: "energy" holds the airspeed better, height within 3 m."""
    from uav_fdi.runtime.loop import fly

    out = {}
    for loop in ("throttle", "energy"):
        doc = {"name": "x", "duration_s": 20.0, "seed": 2, "trim": {"airspeed_mps": 26.0, "altitude_m": 100.0},
               "environment": {"turbulence": "moderate", "sensor_noise": True},
               "controller": {"airspeed_loop": loop}}
        r = fly(parse_scenario(doc), write_log=False)
        assert r.summary["aborted"] is None
        e = r.x_true[:, 2] - r.reference_filtered[:, 0]
        out[loop] = (np.sqrt(np.mean(e ** 2)), np.abs(-r.x_true[:, 8] - 100.0).max())
    assert out["energy"][0] < 0.9 * out["throttle"][0], out
    assert out["energy"][1] < 3.0, out


def test_scenario_and_design_list_the_same_airspeed_loops():
    """The scenario module keeps its own copy of the choices (it stays light to import): they must agree."""
    from uav_fdi.control.longitudinal import AIRSPEED_LOOPS as designs
    from uav_fdi.runtime.scenario import AIRSPEED_LOOPS as choices

    assert choices == designs
