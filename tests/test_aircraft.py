"""Aircraft parameter file: loading, validation and the per-surface derivation."""

import shutil

import numpy as np
import pytest
from numpy.testing import assert_allclose

from uav_fdi.aircraft.params import ACTUATOR_NAMES, load_aircraft
from uav_fdi.aircraft.surfaces import control_derivatives
from uav_fdi.errors import UserInputError


@pytest.fixture(scope="module")
def ac():
    return load_aircraft("aerosonde")


def test_published_values_loaded(ac):
    assert ac.mass_kg == 11.0
    assert_allclose(ac.inertia_kgm2, [[0.8244, 0, -0.1204], [0, 1.135, 0], [-0.1204, 0, 1.759]])
    assert ac.aero["Cm_alpha"] == -2.74
    assert len(ac.actuators) == 6 and tuple(a.name for a in ac.actuators) == ACTUATOR_NAMES
    assert_allclose(ac.u_max[1:], np.radians(25.0))


def test_per_surface_model_reproduces_published_combined_derivatives(ac):
    t = control_derivatives(ac)
    pc = ac.published_controls
    i = {n: k for k, n in enumerate(ACTUATOR_NAMES)}
    # delta_a = (left - right) / 2: left = +1, right = -1 gives delta_a = 1
    ail = {k: t[k][i["aileron_left"]] - t[k][i["aileron_right"]] for k in t}
    assert ail["Cl"] == pytest.approx(pc["Cl_delta_a"])
    assert ail["Cn"] == pytest.approx(pc["Cn_delta_a"])
    assert ail["CY"] == pytest.approx(pc["CY_delta_a"])
    assert ail["CL"] == pytest.approx(0.0) and ail["Cm"] == pytest.approx(0.0)
    ele = {k: t[k][i["elevator_left"]] + t[k][i["elevator_right"]] for k in t}
    assert ele["CL"] == pytest.approx(pc["CL_delta_e"])
    assert ele["CD"] == pytest.approx(pc["CD_delta_e"])
    assert ele["Cm"] == pytest.approx(pc["Cm_delta_e"])
    assert ele["Cl"] == pytest.approx(0.0) and ele["Cn"] == pytest.approx(0.0)
    assert t["Cn"][i["rudder"]] == pc["Cn_delta_r"]


def test_left_and_right_halves_differ_in_antisymmetric_terms_only(ac):
    t = control_derivatives(ac)
    for r, l in ((1, 2), (3, 4)):
        for k in ("CL", "CD", "Cm"):
            assert t[k][r] == t[k][l] and t[k][r] != 0.0
        for k in ("Cl", "Cn"):
            assert t[k][r] == -t[k][l] and t[k][r] != 0.0


def _copy(tmp_path):
    dst = tmp_path / "myplane"
    shutil.copytree(load_aircraft().folder, dst, ignore=shutil.ignore_patterns("jsbsim"))
    return dst


def test_missing_folder():
    with pytest.raises(UserInputError, match="no aircraft folder 'nonexistent'"):
        load_aircraft("nonexistent")


def test_malformed_toml(tmp_path):
    d = _copy(tmp_path)
    (d / "aircraft.toml").write_text("name = 'x'\n[mass\n")
    with pytest.raises(UserInputError, match="malformed TOML"):
        load_aircraft(d)


@pytest.mark.parametrize(
    "old, new, match",
    [
        ("mass_kg = 11.0", "mass_kg = -1.0", r"mass.mass_kg: -1 is out of range; allowed: \(0, 10000\]"),
        ("mass_kg = 11.0", "mass_kg = 'heavy'", r"mass.mass_kg: expected a number"),
        ("Cm_alpha = -2.74", "Cm_alfa = -2.74", r"aero\.Cm_alfa: unknown key \(did you mean 'Cm_alpha'\?\); remove it"),
        ("y_centroid_m = 1.0859", "y_centroid_m = 2.0", r"outside the semispan"),
        ("min_deg = -25.0\nmax_deg = 25.0\nrate_limit_deg_s = 200.0\ntime_constant_s = 0.05\n[actuators.rudder]",
         "min_deg = 25.0\nmax_deg = 25.0\nrate_limit_deg_s = 200.0\ntime_constant_s = 0.05\n[actuators.rudder]",
         r"actuators.elevator_left\]: min must be below max"),
    ],
)
def test_bad_fields_are_named(tmp_path, old, new, match):
    d = _copy(tmp_path)
    text = (d / "aircraft.toml").read_text()
    assert old in text
    (d / "aircraft.toml").write_text(text.replace(old, new, 1))
    with pytest.raises(UserInputError, match=match):
        load_aircraft(d)
