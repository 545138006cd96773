"""One settings source: every default of the diagnosis and the flight loop lives in ``uav_fdi/defaults.py``.

The scan parses every module under ``uav_fdi/`` and fails on a numeric literal default of a known setting
(a keyword default, a dataclass field default, an ``add_argument(default=...)``) outside the defaults module,
listing each one.  The other tests check that the configuration classes and the logics take their values
from the module, and that the copies the module names stay equal to what they copy.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

import uav_fdi
from uav_fdi import defaults

PACKAGE = Path(uav_fdi.__file__).resolve().parent

#: Parameter, field and option names of the settings the defaults module holds.
SETTING_NAMES = {
    "rate_hz", "dt", "bandwidth_rad_s", "bandwidths_rad_s", "free_pole_rad_s", "free_poles_rad_s", "free_poles",
    "gust_bandwidth_rad_s", "residual_lowpass_rad_s", "lowpass_rad_s", "boundary_bandwidth_rad_s",
    "throttle_bandwidth", "persist_s", "isolate_hold_s", "arm_after_s", "rms_window_s", "rms_delay_s", "tau_s",
    "window_s", "detect_chi2", "consistent_chi2", "kappa_margin", "hold_s",
}

#: Literal defaults in modules others are editing in parallel (not to be touched here), by
#: ``(path, name)``: to move onto :mod:`uav_fdi.defaults` (PERSIST_S, HYPOTHESIS_ISOLATE_HOLD_S -- or a
#: SENSOR_ISOLATE_HOLD_S of its own --, CALIBRATION_ARM_AFTER_S, RATE_HZ, the throttle
#: bandwidth).  Remove an entry once it is fixed:
#: a stale one fails too.
PENDING: set = set()  # (module, setting) still to move into uav_fdi/defaults.py


def _numeric(node) -> bool:
    """A number, a negated one, arithmetic on numbers, or a tuple of them (``(0.0,) * 6`` included)."""
    if isinstance(node, ast.Constant):
        return isinstance(node.value, (int, float)) and not isinstance(node.value, bool)
    if isinstance(node, ast.UnaryOp):
        return _numeric(node.operand)
    if isinstance(node, ast.BinOp):
        return _numeric(node.left) and _numeric(node.right)
    if isinstance(node, (ast.Tuple, ast.List)):
        return bool(node.elts) and all(_numeric(e) for e in node.elts)
    return False


def _option_name(call: ast.Call) -> str | None:
    dest = next((k.value.value for k in call.keywords if k.arg == "dest" and isinstance(k.value, ast.Constant)),
                None)
    if dest:
        return dest
    longs = [a.value for a in call.args if isinstance(a, ast.Constant) and str(a.value).startswith("--")]
    return longs[0][2:].replace("-", "_") if longs else None


def literal_defaults(path: Path):
    """``(name, line, source)`` of every numeric literal default of a known setting in one module."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            a = node.args
            pos = a.posonlyargs + a.args
            pairs = list(zip(pos[len(pos) - len(a.defaults):], a.defaults))
            pairs += [(k, d) for k, d in zip(a.kwonlyargs, a.kw_defaults) if d is not None]
            found += [(arg.arg, d.lineno, ast.unparse(d)) for arg, d in pairs
                      if arg.arg in SETTING_NAMES and _numeric(d)]
        elif isinstance(node, ast.ClassDef):
            for s in node.body:
                if (isinstance(s, ast.AnnAssign) and isinstance(s.target, ast.Name) and s.value is not None
                        and s.target.id in SETTING_NAMES and _numeric(s.value)):
                    found.append((f"{node.name}.{s.target.id}", s.lineno, ast.unparse(s.value)))
        elif isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "add_argument":
            name = _option_name(node)
            for k in node.keywords:
                if k.arg == "default" and name in SETTING_NAMES and _numeric(k.value):
                    found.append((name, node.lineno, ast.unparse(k.value)))
    return found


def _all_literal_defaults():
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel == "defaults.py":
            continue
        for name, line, src in literal_defaults(path):
            out.setdefault((rel, name), []).append(f"uav_fdi/{rel}:{line}: {name} = {src}")
    return out


def test_no_literal_default_of_a_setting_outside_the_defaults_module():
    found = _all_literal_defaults()
    bad = [line for key, lines in sorted(found.items()) if key not in PENDING for line in lines]
    assert not bad, ("numeric literal defaults of settings outside uav_fdi/defaults.py (read the module "
                     "instead):\n" + "\n".join(bad))
    stale = sorted(PENDING - set(found))
    assert not stale, f"fixed, remove from PENDING: {stale}"


def test_the_scan_finds_each_kind_of_literal_default(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("import argparse\nfrom dataclasses import dataclass\n\n"
                 "def f(x, rate_hz=100.0, *, free_poles=-5.0): pass\n\n"
                 "@dataclass\nclass C:\n    persist_s: float = 0.05\n    bandwidths_rad_s: tuple = (1.0,) * 6\n\n"
                 "p = argparse.ArgumentParser()\np.add_argument('--arm-after-s', type=float, default=8.0)\n"
                 "def g(rate_hz=RATE_HZ, margin=1.0): pass\n")
    assert sorted(n for n, _, _ in literal_defaults(f)) == ["C.bandwidths_rad_s", "C.persist_s", "arm_after_s",
                                                         "free_poles", "rate_hz"]


def test_diagnosis_config_and_hypothesis_settings_take_the_module_values():
    from uav_fdi.diagnosis.config import DiagnosisConfig, HypothesisSettings

    c, h = DiagnosisConfig(), HypothesisSettings()
    assert c.bandwidths_rad_s == defaults.OBSERVER_BANDWIDTHS_RAD_S
    assert c.free_pole_rad_s == defaults.FREE_POLE_RAD_S
    assert c.gust_bandwidth_rad_s == defaults.GUST_BANDWIDTH_RAD_S
    assert c.residual_lowpass_rad_s == defaults.RESIDUAL_LOWPASS_RAD_S
    assert c.sigma == defaults.THRESHOLDS_SI and c.delta_ref == defaults.REFERENCE_FAULT_SI
    assert c.kappa == (defaults.KAPPA,) * 6
    assert (c.persist_s, c.isolate_hold_s, c.rms_window_s, c.arm_after_s) == (
        defaults.PERSIST_S, defaults.ISOLATE_HOLD_S, defaults.RMS_WINDOW_S, defaults.ARM_AFTER_S)
    assert (h.window_s, h.consistent_chi2, h.margin, h.isolate_hold_s, h.beta) == (
        defaults.HYPOTHESIS_WINDOW_S, defaults.CONSISTENT_CHI2, defaults.HYPOTHESIS_MARGIN,
        defaults.HYPOTHESIS_ISOLATE_HOLD_S, defaults.HYPOTHESIS_BETA)
    # the values are the module's objects, not equal copies
    assert DiagnosisConfig.__dataclass_fields__["sigma"].default is defaults.THRESHOLDS_SI


def test_the_schema_defaults_of_fdi_toml_hypothesis_are_the_module_values():
    from uav_fdi.diagnosis.config import HypothesisSettings
    from uav_fdi.settings_schema import Hypothesis

    h = Hypothesis()
    assert {f.name: getattr(h, f.name) for f in dataclasses.fields(HypothesisSettings)} == dataclasses.asdict(
        HypothesisSettings())


def _kw_defaults(fn) -> dict:
    return {k: p.default for k, p in inspect.signature(fn).parameters.items()
            if p.default is not inspect.Parameter.empty}


def test_the_logics_take_the_module_values():
    from uav_fdi.diagnosis.hypothesis import HypothesisLogic
    from uav_fdi.diagnosis.logic import IsolationLogic

    iso, hyp = _kw_defaults(IsolationLogic), _kw_defaults(HypothesisLogic)
    assert {k: iso[k] for k in ("persist_s", "isolate_hold_s", "kappa", "rms_window_s", "arm_after_s",
                                "rms_delay_s")} == {
        "persist_s": defaults.PERSIST_S, "isolate_hold_s": defaults.ISOLATE_HOLD_S, "kappa": defaults.KAPPA,
        "rms_window_s": defaults.RMS_WINDOW_S, "arm_after_s": defaults.ARM_AFTER_S,
        "rms_delay_s": defaults.RMS_DELAY_S}
    assert {k: hyp[k] for k in ("window_s", "detect_chi2", "consistent_chi2", "margin", "isolate_hold_s",
                                "persist_s", "rms_window_s", "rms_delay_s", "arm_after_s", "beta")} == {
        "window_s": defaults.HYPOTHESIS_WINDOW_S, "detect_chi2": defaults.DETECT_CHI2,
        "consistent_chi2": defaults.CONSISTENT_CHI2, "margin": defaults.HYPOTHESIS_MARGIN,
        "isolate_hold_s": defaults.HYPOTHESIS_ISOLATE_HOLD_S, "persist_s": defaults.PERSIST_S,
        "rms_window_s": defaults.RMS_WINDOW_S, "rms_delay_s": defaults.RMS_DELAY_S,
        "arm_after_s": defaults.ARM_AFTER_S, "beta": defaults.HYPOTHESIS_BETA}


def test_the_loop_rate_and_the_observer_aliases_are_the_module_values():
    from uav_fdi.diagnosis import config
    from uav_fdi.observers.functional.uidfo import DEFAULT_FREE_POLE, design_uidfo
    from uav_fdi.runtime.scenario import DEFAULT_RATE_HZ, parse_scenario

    assert DEFAULT_RATE_HZ == defaults.RATE_HZ and defaults.DT_S == 1.0 / defaults.RATE_HZ
    s = parse_scenario({"name": "x", "duration_s": 1.0, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}})
    assert s.rate_hz == defaults.RATE_HZ
    assert DEFAULT_FREE_POLE == config.DEFAULT_FREE_POLE_RAD_S == defaults.FREE_POLE_RAD_S
    assert config.DEFAULT_BANDWIDTHS_RAD_S == defaults.OBSERVER_BANDWIDTHS_RAD_S
    assert _kw_defaults(design_uidfo)["bandwidth_rad_s"] == defaults.STANDALONE_UIDFO_BANDWIDTH_RAD_S


def test_the_sliding_mode_lowpass_is_the_aerosonde_uidfo_bandwidths():
    """The [smo] and [sosm] thresholds of the committed fdi.toml were calibrated with this low-pass."""
    from uav_fdi.diagnosis.config import load_fdi_defaults
    from uav_fdi.diagnosis.smo_residuals import DEFAULT_SMO_LOWPASS_RAD_S
    from uav_fdi.diagnosis.sosm_residuals import DEFAULT_SOSM_LOWPASS_RAD_S

    assert DEFAULT_SMO_LOWPASS_RAD_S == DEFAULT_SOSM_LOWPASS_RAD_S == defaults.SLIDING_MODE_LOWPASS_RAD_S
    assert defaults.SLIDING_MODE_LOWPASS_RAD_S == load_fdi_defaults("aerosonde").bandwidths_rad_s


def test_tau_s_is_a_deprecated_alias_of_rms_window_s():
    from uav_fdi.diagnosis.logic import IsolationLogic

    table = np.eye(6, dtype=int)
    new = IsolationLogic(table, [0.1] * 6, 0.01, rms_window_s=2.0)
    with pytest.warns(DeprecationWarning, match="rms_window_s"):
        old = IsolationLogic(table, [0.1] * 6, 0.01, tau_s=2.0)
    assert old._a == new._a == math.exp(-0.01 / 2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        IsolationLogic(table, [0.1] * 6, 0.01)


def test_every_constant_has_a_row_with_its_unit_and_readers():
    names = [n for n in defaults.__all__ if n not in ("Setting", "SETTINGS")]
    assert list(defaults.SETTINGS) == names
    for name, s in defaults.SETTINGS.items():
        assert s.value == getattr(defaults, name) and s.meaning and s.readers, name
        suffix = re.search(r"_(RAD_S|HZ|S|SI)$", name)
        assert bool(s.unit) == bool(suffix), name


def test_the_settings_page_lists_the_defaults():
    from uav_fdi.settings_schema import settings_markdown

    page = settings_markdown()
    assert "## Package defaults (`uav_fdi/defaults.py`)" in page
    for name in defaults.SETTINGS:
        assert f"| `{name}` |" in page
