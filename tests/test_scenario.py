"""Scenario files: strict validation with messages naming the key and the fix."""

import pytest

from uav_fdi.errors import UserInputError
from uav_fdi.runtime.scenario import load_scenario, parse_scenario, register_table

GOOD = """
name = "ok"
backend = "builtin"
duration_s = 30.0
seed = 2
[trim]
airspeed_mps = 25.0
altitude_m = 100.0
[environment]
turbulence = "light"
sensor_noise = true
[[command]]
t_s = 5.0
airspeed_mps = 27.0
[[command]]
t_s = 10.0
bank_deg = 20.0
"""


def _write(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def test_good_file(tmp_path):
    s = load_scenario(_write(tmp_path, GOOD))
    assert s.backend == "builtin" and s.seed == 2 and s.turbulence == "light" and s.sensor_noise
    assert [c.t_s for c in s.commands] == [5.0, 10.0]
    assert s.reference_at(12.0) == (27.0, 100.0, 20.0)


@pytest.mark.parametrize("old, new, match", [
    ("seed = 2", "seed = 2\nspeed = 3", r"speed: unknown key.*; remove it or use one of the keys allowed at the top level"),
    ("sensor_noise = true", "sensor_noise = true\nwind = 3", r"environment\.wind: unknown key.*allowed in \[environment\]"),
    ("duration_s = 30.0", 'duration_s = "30"', r"duration_s: must be a number \(s\), got str '30'.*without quotes"),
    ('backend = "builtin"', 'backend = "xplane"', r"backend: unknown value 'xplane'; choose one of 'builtin', 'jsbsim'"),
    ("t_s = 10.0", "t_s = 45.0", r"command\[2\]\.t_s: 45 s is beyond duration_s = 30 s; give a time within 0\.\.30"),
    ("airspeed_mps = 27.0", "airspeed_mps = -3.0", r"command\[1\]\.airspeed_mps: must be positive, got -3"),
    ("airspeed_mps = 25.0", "airspeed_mps = -25.0", r"trim\.airspeed_mps: must be positive"),
    ('turbulence = "light"', 'turbulence = "gale"', r"environment\.turbulence: unknown value 'gale'"),
    ("sensor_noise = true", 'sensor_noise = "yes"', r"environment\.sensor_noise: must be true or false"),
    ("seed = 2", "seed = 1.5", r"seed: must be a non-negative integer"),
    ("t_s = 10.0", "t_s = 1.0", r"command\[2\]\.t_s: .*earlier than the previous command"),
    ("bank_deg = 20.0", "bank_deg = 80.0", r"bank_deg: \|80\| deg exceeds"),
    ("bank_deg = 20.0", "bank = 20.0", r"command\[2\]\.bank: unknown key \(did you mean 'bank_deg'\?\)"),
])
def test_errors_name_key_and_fix(tmp_path, old, new, match):
    assert old in GOOD
    with pytest.raises(UserInputError, match=match):
        load_scenario(_write(tmp_path, GOOD.replace(old, new, 1)))


def test_missing_and_malformed(tmp_path):
    with pytest.raises(UserInputError, match="file not found"):
        load_scenario(tmp_path / "nope.toml")
    with pytest.raises(UserInputError, match="not valid TOML"):
        load_scenario(_write(tmp_path, "name = \n"))
    with pytest.raises(UserInputError, match=r"trim: missing table; add a \[trim\] section"):
        parse_scenario({"name": "x", "duration_s": 1.0})
    with pytest.raises(UserInputError, match=r"duration_s: missing"):
        parse_scenario({"name": "x", "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}})


def test_extension_tables():
    register_table("fault_demo", lambda v, where: [dict(x) for x in v], array=True)
    s = parse_scenario({"name": "x", "duration_s": 1.0, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
                        "fault_demo": [{"t_s": 0.5}]})
    assert s.extensions["fault_demo"] == [{"t_s": 0.5}]
    with pytest.raises(UserInputError, match="fault_demo: must be an array of tables"):
        parse_scenario({"name": "x", "duration_s": 1.0, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
                        "fault_demo": 3})
