"""fdi.toml written with tomlkit: what is written loads back, and a user's comments and layout survive a rewrite."""

from __future__ import annotations

import dataclasses
import math
import shutil
import tomllib

import numpy as np
import pytest

from uav_fdi.aircraft.params import aircraft_dir
from uav_fdi.diagnosis.config import DiagnosisConfig, fdi_document, load_fdi_defaults, write_fdi_toml
from uav_fdi.errors import UserInputError


@pytest.fixture
def aircraft(tmp_path):
    """A sandbox copy of the aerosonde folder (its fdi.toml and noise model)."""
    src = aircraft_dir("aerosonde")
    dst = tmp_path / "aerosonde"
    dst.mkdir()
    for name in ("aircraft.toml", "fdi.toml", "residual_noise.json"):
        shutil.copy(src / name, dst / name)
    return dst


def _fields(cfg):
    return {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg) if f.name not in ("source", "noise_model")}


def _assert_same(a, b):
    fa, fb = _fields(a), _fields(b)
    assert fa.keys() == fb.keys()
    for k in fa:
        if isinstance(fa[k], (tuple, float)):
            np.testing.assert_allclose(fa[k], fb[k], rtol=5e-6, atol=1e-12, err_msg=k)
        else:
            assert fa[k] == fb[k], k


def test_what_is_written_loads_back(aircraft):
    cfg = load_fdi_defaults(aircraft)
    changed = dataclasses.replace(cfg, sigma=tuple(np.array(cfg.sigma) * 1.1), free_pole_rad_s=-2.5, method="hypothesis",
                                  kappa=(4.0, 6.1, 6.2, 7.3, 7.4, 5.5))
    (aircraft / "fdi.toml").unlink()
    write_fdi_toml(changed, aircraft / "fdi.toml")  # a new file
    _assert_same(load_fdi_defaults(aircraft), changed)
    write_fdi_toml(cfg, aircraft / "fdi.toml")  # rewritten in place
    _assert_same(load_fdi_defaults(aircraft), cfg)
    doc = tomllib.loads((aircraft / "fdi.toml").read_text())
    assert doc == fdi_document(cfg)
    assert doc["logic"]["threshold"]["aileron_right"] == pytest.approx(math.degrees(cfg.sigma[1]), rel=1e-5)


def test_a_rewrite_keeps_the_users_comments_and_layout(aircraft):
    path = aircraft / "fdi.toml"
    text = path.read_text().replace("[logic]\n", "[logic]\n# tuned by hand after the 2026 flight tests\n")
    text = text.replace("persist_s = 0.05", "persist_s = 0.05  # 5 samples at 100 Hz")
    path.write_text(text)
    cfg = load_fdi_defaults(aircraft)
    write_fdi_toml(dataclasses.replace(cfg, persist_s=0.07), path)
    out = path.read_text()
    assert "# tuned by hand after the 2026 flight tests\n" in out
    assert "persist_s = 0.07 # 5 samples at 100 Hz" in out or "persist_s = 0.07  # 5 samples at 100 Hz" in out
    assert out.index("[observers]") < out.index("[logic]") < out.index("[hypothesis]") < out.index("[table]")
    assert load_fdi_defaults(aircraft).persist_s == 0.07
    assert not list(aircraft.glob("*.tmp"))


def test_an_unparseable_file_is_left_as_it_is(aircraft):
    path = aircraft / "fdi.toml"
    text = path.read_text() + "\n[logic\npersist_s = 0.05  # a hand edit gone wrong\n"
    path.write_text(text)
    cfg = DiagnosisConfig()
    with pytest.raises(UserInputError, match=r"fdi\.toml: not valid TOML .*file is unchanged"):
        write_fdi_toml(cfg, path)
    assert path.read_text() == text
    assert not list(aircraft.glob("*.tmp"))
