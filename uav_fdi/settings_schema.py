"""One declared schema for the settings files: every key's type, unit, valid range and meaning.

Each settings file is a :class:`SettingsFile` in :data:`SETTINGS_FILES`: its
name, a pydantic model of its content and the fix a bad value calls for.
:func:`check` validates a parsed document (TOML or JSON) against it before
any number reaches the numerics; the first bad value becomes one
:class:`~uav_fdi.errors.UserInputError` line that names the file, the key,
the value and the allowed range.  :func:`settings_markdown` writes the same
schema as the reference page ``docs/settings.md``
(``python -m uav_fdi.settings_schema`` rewrites it, ``--check`` compares).

The files:

* ``aircraft/<name>/fdi.toml`` -- the diagnosis defaults (:class:`FdiToml`),
  in user units: thresholds and reference faults with the throttle in
  percent and the surfaces in degrees;
* ``aircraft/<name>/residual_noise.json`` -- the hypothesis tests' calm-air
  noise floors and detection thresholds per back-end
  (:class:`ResidualNoiseJson`), SI units.

The ranges keep every test able to fire and the numerics well posed: time
constants and windows are positive and bounded, thresholds are finite,
positive and inside the actuator's range, noise levels are positive (or
explicitly ``"off"``), floor matrices are symmetric positive definite and
well conditioned.  To add a file, declare its model from :class:`Table`
with :func:`number` fields and register it in :data:`SETTINGS_FILES`; to
add a key, add a field to its table.

Example
-------
>>> check("fdi.toml", {"window_s": 0.0}, "fdi.toml", at=("hypothesis",))
Traceback (most recent call last):
...
uav_fdi.errors.UserInputError: fdi.toml: hypothesis.window_s: expected a positive finite number in [0.01, 10] s, \
got 0.0; rerun `uav-fdi calibrate` or fix the value
"""

from __future__ import annotations

import argparse
import difflib
import math
import re
import sys
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError, create_model, field_validator
from pydantic import AfterValidator
from pydantic.fields import FieldInfo

from uav_fdi import defaults
from uav_fdi.errors import UserInputError

__all__ = ["Range", "number", "Table", "FdiToml", "ResidualNoiseJson", "SettingsFile", "SETTINGS_FILES", "check",
           "settings_markdown", "ACTUATORS", "SENSORS", "BACKEND_NAMES", "MAX_AIRSPEED_MPS", "main"]

#: The six actuators, input order (the same as ``uav_fdi.aircraft.params.ACTUATOR_NAMES``; this module sits
#: below the aircraft layer, so it names them itself and the test suite checks the two agree).
ACTUATORS = ("throttle", "aileron_right", "aileron_left", "elevator_right", "elevator_left", "rudder")
#: The monitored sensors and the user unit of each (``uav_fdi.dynamics.interface.SENSOR_USER_UNITS``).
SENSORS = {"phi": "deg", "theta": "deg", "V": "m/s", "alpha": "deg", "beta": "deg", "p": "deg/s", "q": "deg/s",
           "r": "deg/s", "Z": "m", "accel_x": "m/s^2"}
#: The flight back-ends a noise model can be calibrated for (``uav_fdi.runtime.scenario.BACKENDS``).
BACKEND_NAMES = ("builtin", "jsbsim")
#: Highest trim airspeed, m/s (``uav_fdi.validation.MAX_AIRSPEED_MPS``).
MAX_AIRSPEED_MPS = 100.0
_OFF = "off"
_MAX_INPUT_SHOWN = 60


# ---- declaring a number ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Range:
    """An interval ``lo .. hi`` (closed unless ``lo_open`` / ``hi_open``), with an optional "off" value.

    ``off`` is the one value outside the interval that switches the feature
    off (``0.0`` for a low-pass, the string ``"off"`` for a noise test).

    Attributes
    ----------
    lo, hi : float
        The lower and upper end of the interval, in the unit of the key it
        bounds (the unit is given separately, see :func:`number`).
    lo_open, hi_open : bool
        Exclude that end from the interval (default False: closed).
    off : float, str or None
        The value outside the interval that switches the feature off; None
        (default): no such value.

    Example
    -------
    >>> Range(0.0, 1000.0, lo_open=True, off=0.0).text("rad/s")
    '0 (off) or (0, 1000] rad/s'
    """

    lo: float
    hi: float
    lo_open: bool = False
    hi_open: bool = False
    off: Any = None

    def __contains__(self, v) -> bool:
        return ((v > self.lo if self.lo_open else v >= self.lo)
                and (v < self.hi if self.hi_open else v <= self.hi))

    def interval(self, unit: str = "") -> str:
        """The interval, e.g. ``[0.01, 10] s``."""
        r = f"{'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}{')' if self.hi_open else ']'}"
        return r + (f" {unit}" if unit else "")

    @property
    def off_text(self) -> str:
        """How the "off" value is written (``""`` without one)."""
        if self.off is None:
            return ""
        return f'"{self.off}"' if isinstance(self.off, str) else f"{self.off:g}"

    def text(self, unit: str = "") -> str:
        """The valid values as the reference page shows them, e.g. ``0 (off) or [0.01, 1000] rad/s``."""
        return (f"{self.off_text} (off) or " if self.off is not None else "") + self.interval(unit)

    @property
    def positive(self) -> bool:
        return self.lo > 0 or (self.lo == 0 and self.lo_open)


def _strict_number(v):
    """Reject what is not a real number before pydantic sees it (bools, strings, ints beyond the float range)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError("not a number")
    try:
        return float(v)
    except OverflowError:
        return math.inf if v > 0 else -math.inf


def _finite(v: float) -> float:
    if not math.isfinite(v):
        raise ValueError("not finite")
    return v


def _off_checker(rng: Range):
    def check(v):
        if rng.off is not None and (v == rng.off if not isinstance(rng.off, str) else v == math.inf):
            return v
        if not math.isfinite(v) or v not in rng:
            raise ValueError("out of range")
        return v
    return check


def number(rng: Range, unit: str, doc: str, default: Any = ...) -> Any:
    """The type of a numeric key: a finite float in ``rng`` (``unit``; ``doc`` says what it is).

    Returns an ``Annotated`` type to use as a field's annotation of a :class:`Table`.

    Parameters
    ----------
    rng : Range
        The valid values (and the "off" value, if any), in ``unit``.  An
        ``off`` string stands for an infinite value (no test).
    unit : str
        The unit of the value as the file holds it (e.g. ``"s"``, ``"deg"``;
        ``""``: dimensionless); shown on the reference page.
    doc : str
        What the key is: the field's description, the "meaning" column of the
        reference page.
    default : object, optional
        The key's default; ``...`` (default) makes the key required.

    Returns
    -------
    typing.Annotated
        ``float`` with the validators and the pydantic ``Field``.
    """
    extra = {"unit": unit, "range": rng}
    if rng.off is None:
        bounds = {("gt" if rng.lo_open else "ge"): rng.lo, ("lt" if rng.hi_open else "le"): rng.hi}
        return typing.Annotated[float, BeforeValidator(_strict_number),
                                Field(default, allow_inf_nan=False, description=doc, json_schema_extra=extra,
                                      **bounds)]
    before = [BeforeValidator(_strict_number)]
    if isinstance(rng.off, str):  # the word "off" stands for an infinite threshold (no test); inf itself is refused
        before = [BeforeValidator(lambda v: math.inf if isinstance(v, str) and v == rng.off else
                                  _finite(_strict_number(v)))]
    return typing.Annotated[float, *before, AfterValidator(_off_checker(rng)),
                            Field(default, description=doc, json_schema_extra=extra)]


def _choice(options, doc: str, default: Any = ...) -> Any:
    return typing.Annotated[Literal[tuple(options)], Field(default, description=doc)]


class Table(BaseModel):
    """A table of a settings file: strict types (no strings for numbers, no 0/1 for booleans), no unknown keys."""

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)


def _per(name: str, doc: str, throttle, surfaces=None, *, names=ACTUATORS, scalar_ok: bool = False) -> Any:
    """A table with one value per actuator (``throttle`` and ``surfaces`` types) or per sensor."""
    fields = {a: ((throttle if a == "throttle" or surfaces is None else surfaces), ...) for a in names}
    model = create_model(name, __base__=Table, __doc__=doc, **fields)
    if not scalar_ok:
        return typing.Annotated[model, Field(description=doc)]

    def spread(v):  # one number for every actuator
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            return {a: v for a in names}
        return v
    return typing.Annotated[model, BeforeValidator(spread), Field(description=doc)]


# ---- fdi.toml -------------------------------------------------------------------------------------------------------
_RATE = Range(0.01, 1000.0)
_SURFACE_DEG = Range(0.001, 90.0)
_THROTTLE_PCT = Range(0.001, 100.0)
_KAPPA = Range(0.0, 100.0)
_HOLD = Range(0.0, 60.0)
_METHODS = ("hypothesis", "thresholds")

_Threshold = _per("Threshold", "detection threshold per actuator (throttle in %, surfaces in deg)",
                  number(_THROTTLE_PCT, "%", "throttle threshold"), number(_SURFACE_DEG, "deg", "surface threshold"))
_Kappa = _per("Kappa", "adaptive threshold gain per actuator: the threshold grows by kappa times the residual's "
                       "running RMS (one number: the same for all)",
              number(_KAPPA, "", "kappa"), scalar_ok=True)


class Observers(Table):
    """``[observers]``: the two UIDFOs' design."""

    bandwidth_rad_s: _per("Bandwidth", "observer bandwidth per actuator",
                          number(_RATE, "rad/s", "bandwidth of the actuator's estimate"))
    free_pole_rad_s: number(Range(-1000.0, -0.01), "rad/s", "eigenvalue of the free block of both observers")
    gust_decoupling: bool = Field(description="decouple the estimates from the gust directions")
    gust_bandwidth_rad_s: number(_RATE, "rad/s", "bandwidth of the gust-direction estimates")
    residual_lowpass_rad_s: _per("Lowpass", "first-order low-pass on each residual (0: none)",
                                 number(Range(0.01, 1000.0, off=0.0), "rad/s", "residual low-pass"))
    throttle_channel: _choice(("accelerometer", "uidfo"), "where the throttle residual comes from: the parity "
                              "equation on the body-x force, or the UIDFO", "uidfo")


class Logic(Table):
    """``[logic]``: per-channel thresholds, persistence and isolation hold."""

    threshold: _Threshold
    kappa: _Kappa
    rms_window_s: number(Range(0.01, 3600.0), "s", "running-RMS window of the adaptive thresholds")
    arm_after_s: number(Range(0.0, 3600.0), "s", "the diagnosis raises no alarm before this time")
    persist_s: number(_HOLD, "s", "an alarm rises when a residual has stayed above its threshold this long")
    isolate_hold_s: number(_HOLD, "s", "one consistent signature held this long isolates its actuator")
    method: _choice(_METHODS, "hypothesis (whitened single-fault tests, needs residual_noise.json) | thresholds "
                    "(per channel, the paper's)", "thresholds")
    method_after_reconfiguration: _choice(_METHODS, "the logic of the diagnosis redesigned after a "
                                          "reconfiguration", "hypothesis")


class Hypothesis(Table):
    """``[hypothesis]``: the single-fault hypothesis tests (floors and detect_chi2 in residual_noise.json)."""

    window_s: number(Range(0.01, 10.0), "s", "window of the residuals' means", defaults.HYPOTHESIS_WINDOW_S)
    consistent_chi2: number(Range(1.0, 1e4), "", "a hypothesis is consistent while its statistic is below this",
                            defaults.CONSISTENT_CHI2)
    margin: number(Range(0.01, 1e4), "", "the best hypothesis must beat every other by this (twice the "
                   "log-likelihood ratio)", defaults.HYPOTHESIS_MARGIN)
    isolate_hold_s: number(Range(0.0, 60.0, lo_open=True), "s", "a unique consistent hypothesis held this long "
                           "isolates", defaults.HYPOTHESIS_ISOLATE_HOLD_S)
    beta: number(Range(0.0, 10.0), "", "relative model error of the leak filters (inflates each hypothesis' "
                 "covariance)", defaults.HYPOTHESIS_BETA)


class EstimatorThresholds(Table):
    """``[smo]`` / ``[sosm]``: thresholds and kappa of another estimator's residuals."""

    threshold: _Threshold
    kappa: _Kappa


_NOISE_RMS_DOC = ("per sensor, the RMS of the second difference of successive samples above which the channel is "
                  "noisier than its sensor, in the sensor's unit (deg, m/s, deg/s, m, m/s^2); \"off\": no noise test")


def _noise_rms_model():
    fields = {n: (number(Range(0.001, 1e4, off=_OFF), u, f"noise level of {n}"), ...) for n, u in SENSORS.items()}
    return typing.Annotated[create_model("NoiseRms", __base__=Table, **fields), Field(description=_NOISE_RMS_DOC)]


class Sensors(Table):
    """``[sensors]``: the sensor monitor (sensor faults told from actuator faults), user units."""

    kinematic_rad_s: number(Range(0.001, 1000.0), "rad/s", "bandwidth of the kinematic (gyro) residuals")
    gyro_bias_threshold_deg_s: number(Range(0.001, 1000.0), "deg/s", "gyro bias threshold")
    force_lowpass_rad_s: number(Range(0.001, 1000.0), "rad/s", "low-pass of the force residuals")
    lift_threshold_N: number(Range(0.001, 1e5), "N", "lift residual threshold")
    side_threshold_N: number(Range(0.001, 1e5), "N", "side-force residual threshold")
    climb_rad_s: number(Range(0.001, 1000.0), "rad/s", "bandwidth of the climb-rate residual")
    climb_threshold_mps: number(Range(0.001, 1000.0), "m/s", "climb-rate residual threshold")
    angle_window_s: number(Range(0.01, 3600.0), "s", "window of the attitude drift test")
    angle_ramp_deg_s: number(Range(0.001, 1000.0), "deg/s", "largest slope of a steady attitude offset")
    angle_threshold_deg: number(Range(0.001, 90.0), "deg", "attitude offset threshold")
    thrust_rad_s: number(Range(0.001, 1000.0), "rad/s", "bandwidth of the thrust residual")
    thrust_threshold_mps2: number(Range(0.001, 1000.0), "m/s^2", "thrust residual threshold")
    baro_gps_lowpass_s: number(Range(0.01, 3600.0), "s", "time constant of the barometer-GPS height comparison")
    baro_gps_threshold_m: number(Range(0.001, 1e4), "m", "barometer-GPS height threshold")
    noise_window_s: number(Range(0.01, 3600.0), "s", "window of the noise test")
    frozen_s: number(Range(0.01, 60.0), "s", "a noisy channel unchanged this long is frozen")
    persist_s: number(_HOLD, "s", "a sensor alarm rises after this long above threshold")
    isolate_hold_s: number(_HOLD, "s", "one sensor candidate held this long isolates it")
    pre_alarm: number(Range(0.01, 1.0), "", "fraction of a threshold above which the actuator logic waits")
    settle_s: number(Range(0.0, 3600.0), "s", "no actuator isolation this long after a sensor isolation")
    noise_rms: _noise_rms_model()


class SignatureTable(Table):
    """``[table]``: the derived signature table."""

    reference_fault: _per("ReferenceFault", "fault size per actuator for the derived table (throttle in %, "
                                            "surfaces in deg)",
                          number(Range(0.1, 100.0), "%", "reference throttle fault"),
                          number(Range(0.01, 90.0), "deg", "reference surface fault"))


class FdiToml(Table):
    """``aircraft/<name>/fdi.toml``: the aircraft's diagnosis defaults, written by ``uav-fdi calibrate``.

    Parameters
    ----------
    observers : Observers
        ``[observers]``: the residual generators' settings.
    logic : Logic
        ``[logic]``: the decision logic's settings.
    hypothesis : Hypothesis, optional
        ``[hypothesis]``: the hypothesis tests' settings; the defaults when
        absent.
    table : SignatureTable
        ``[table]``: the derived signature table.
    smo, sosm : EstimatorThresholds or None, optional
        The thresholds of the ``smo`` / ``sosm`` estimator, needed when
        ``[diagnosis] estimator`` names it; None (default): absent.
    sensors : Sensors or None, optional
        The sensor monitor's settings; with them it runs by default.  None
        (default): no sensor monitor.
    calibration : dict, optional
        Notes of the calibration that wrote the file (not read by the
        diagnosis); default empty.
    """

    observers: Observers
    logic: Logic
    hypothesis: Hypothesis = Field(default_factory=Hypothesis, description="defaults when absent")
    table: SignatureTable
    smo: EstimatorThresholds | None = Field(None, description="needed by [diagnosis] estimator = \"smo\"")
    sosm: EstimatorThresholds | None = Field(None, description="needed by [diagnosis] estimator = \"sosm\"")
    sensors: Sensors | None = Field(None, description="the sensor monitor's settings; with them it runs by default ([diagnosis] sensor_monitor = false turns it off)")
    calibration: dict = Field(default_factory=dict, description="notes of the calibration that wrote the file "
                                                                 "(not read by the diagnosis)")


# ---- residual_noise.json --------------------------------------------------------------------------------------------
#: Bounds on the eigenvalues of a floor matrix (throttle fraction, rad, squared) and on its condition number: a
#: floor below 1e-12 (a residual standard deviation of 1e-6) would make the tests' covariances singular.
FLOOR_EIGENVALUES = Range(1e-12, 1.0)
MAX_FLOOR_CONDITION = 1e10


class NoiseBackend(Table):
    """One back-end's noise model: floors per trim airspeed and the detection threshold."""

    airspeeds_mps: typing.Annotated[list[number(Range(0.0, MAX_AIRSPEED_MPS, lo_open=True), "m/s", "airspeed")],
                                    Field(min_length=1, max_length=100,
                                          description="trim airspeeds of the floors, increasing",
                                          json_schema_extra={"unit": "m/s", "item_range":
                                                             Range(0.0, MAX_AIRSPEED_MPS, lo_open=True)})]
    detect_chi2: number(Range(1.0, 1e4), "", "detection threshold of the whitened statistic")
    floors: typing.Annotated[list, Field(description="per airspeed, per hypothesis (healthy, then each actuator), "
                                                     "the 6x6 calm-air floor matrix of the window means; symmetric "
                                                     "positive definite, eigenvalues in "
                                                     f"{FLOOR_EIGENVALUES.text()}, condition number at most "
                                                     f"{MAX_FLOOR_CONDITION:g}",
                                         json_schema_extra={"unit": "SI^2"})]

    turbulence_prior: typing.Annotated[list | None, Field(
        None, description="per hypothesis, the 6x6 mean second moment of the window means in the calibration "
                          "flights' turbulence: where the learned statistics start (symmetric, eigenvalues in "
                          f"[0, {FLOOR_EIGENVALUES.hi:g}])", json_schema_extra={"unit": "SI^2"})] = None
    prior_weight: number(Range(0.0, 1.0), "", "initial weight of the turbulence prior, a fraction of a full "
                                              "learning window") = 0.0

    @field_validator("turbulence_prior")
    @classmethod
    def _prior(cls, v):
        if v is None:
            return v
        P = _float_array(v, depth=3)
        if P is None or P.shape != (7, 6, 6) or not np.all(np.isfinite(P)):
            raise ValueError("expected (7, 6, 6) finite matrices, got "
                             + ("not an array of numbers" if P is None else f"shape {P.shape}"))
        if np.max(np.abs(P - np.swapaxes(P, -1, -2))) > 1e-9 * max(np.max(np.abs(P)), 1e-300):
            raise ValueError("every prior matrix must be symmetric")
        w = np.linalg.eigvalsh(0.5 * (P + np.swapaxes(P, -1, -2)))
        if w.min() < -1e-12 * max(w.max(), 1e-300) or w.max() > FLOOR_EIGENVALUES.hi:
            raise ValueError(f"every prior matrix must be positive semi-definite with eigenvalues at most "
                             f"{FLOOR_EIGENVALUES.hi:g}; got {w.min():g} .. {w.max():g}")
        return P.tolist()

    @field_validator("airspeeds_mps")
    @classmethod
    def _increasing(cls, v):
        if any(b <= a for a, b in zip(v, v[1:])):
            raise ValueError(f"expected strictly increasing airspeeds, got {v!r}")
        return v

    @field_validator("floors")
    @classmethod
    def _floors(cls, v, info):
        n = len(info.data.get("airspeeds_mps") or ())
        F = _float_array(v)
        if F is None or F.shape != (n, 7, 6, 6) or not np.all(np.isfinite(F)):
            shape = "not an array of numbers" if F is None else f"shape {F.shape}"
            raise ValueError(f"expected ({n}, 7, 6, 6) finite matrices for increasing airspeeds, got {shape}")
        sym = 0.5 * (F + np.swapaxes(F, -1, -2))
        if np.max(np.abs(F - sym)) > 1e-9 * max(np.max(np.abs(F)), 1e-300):
            raise ValueError("every floor matrix must be symmetric positive definite; this one is not symmetric")
        w = np.linalg.eigvalsh(sym)
        lo, hi = float(w.min()), float(w.max())
        if lo <= 0:
            raise ValueError(f"every floor matrix must be symmetric positive definite; smallest eigenvalue {lo:g}")
        cond = float(np.max(w[..., -1] / w[..., 0]))
        if lo not in FLOOR_EIGENVALUES or hi not in FLOOR_EIGENVALUES or cond > MAX_FLOOR_CONDITION:
            raise ValueError(f"every floor matrix must be symmetric positive definite with eigenvalues in "
                             f"{FLOOR_EIGENVALUES.text()} and a condition number at most {MAX_FLOOR_CONDITION:g}; "
                             f"got eigenvalues {lo:g} .. {hi:g}, condition number {cond:g}")
        return F.tolist()


_HYPOTHESES = ("healthy", *ACTUATORS)


def _float_array(v, depth: int = 4):
    """``v`` as a float array if it is ``depth`` levels of lists around real numbers (no bools or strings), else
    None (checked level by level, without recursion: a hostile file may nest deeply)."""
    level = [v]
    for _ in range(depth):
        if not all(isinstance(x, list) for x in level):
            return None
        level = [y for x in level for y in x]
    if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in level):
        return None
    try:
        return np.asarray(v, dtype=float)
    except (ValueError, OverflowError):  # ragged lists, ints beyond the float range
        return None


class ResidualNoiseJson(Table):
    """``aircraft/<name>/residual_noise.json``: the hypothesis tests' noise model, written by ``uav-fdi calibrate``.

    Parameters
    ----------
    what : str, optional
        What the file holds (free text; default empty).
    units : str, optional
        The units of the floors (free text; default empty).
    hypotheses : list of str, optional
        The hypotheses' order; must be ``healthy`` then the six actuators in
        input order (the default).
    backends : dict of str to NoiseBackend
        The noise model of each flight back-end (``builtin``, ``jsbsim``); at
        least one.
    notes : dict, optional
        Notes of the calibration (not read by the diagnosis); default empty.
    """

    what: str = Field("", description="what the file holds (free text)")
    units: str = Field("", description="the units of the floors (free text)")
    hypotheses: list[Literal[_HYPOTHESES]] = Field(list(_HYPOTHESES),
                                                   description="the hypotheses' order: " + ", ".join(_HYPOTHESES))
    backends: typing.Annotated[dict[Literal[BACKEND_NAMES], NoiseBackend],
                               Field(min_length=1, description="the noise model of each back-end: "
                                                               + ", ".join(BACKEND_NAMES))]
    notes: dict = Field(default_factory=dict, description="notes of the calibration (not read by the diagnosis)")

    @field_validator("hypotheses")
    @classmethod
    def _order(cls, v):
        if tuple(v) != _HYPOTHESES:
            raise ValueError(f"expected {', '.join(_HYPOTHESES)} in this order")
        return v


# ---- the registry ---------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SettingsFile:
    """A settings file: its name, the model of its content, what it is, and the fix a bad value calls for.

    Attributes
    ----------
    name : str
        The file name, e.g. ``"fdi.toml"``.
    model : type
        The :class:`Table` subclass that checks the file's content.
    summary : str
        What the file is, a Markdown phrase (it starts the file's section of
        the reference page).
    fix : str
        The advice an error message on a bad value ends with.
    """

    name: str
    model: type
    summary: str
    fix: str


#: Every settings file with a declared schema, by name.
SETTINGS_FILES = {
    "fdi.toml": SettingsFile("fdi.toml", FdiToml, "`aircraft/<name>/fdi.toml`: the diagnosis defaults of an aircraft "
                             "(`uav-fdi calibrate` writes it; without it the package defaults apply)",
                             "rerun `uav-fdi calibrate` or fix the value"),
    "residual_noise.json": SettingsFile("residual_noise.json", ResidualNoiseJson,
                                        "`aircraft/<name>/residual_noise.json`: the noise model of the hypothesis "
                                        "tests (`uav-fdi calibrate` writes it; `[logic] method = \"hypothesis\"` "
                                        "needs it)", "rerun `uav-fdi calibrate`"),
}


# ---- one line per bad file ------------------------------------------------------------------------------------------
def _models_in(annotation) -> list:
    out = []
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    for a in typing.get_args(annotation):
        out += _models_in(a)
    return out


def _locate(model, loc):
    """(dotted key, the FieldInfo of the last field on the way, the table's model) of an error location."""
    cur, info, table, parts = model, None, model, []
    for el in loc:
        if isinstance(el, int):
            parts.append(f"[{el}]")
            continue
        table = cur
        if cur is not None and el in cur.model_fields:
            info = cur.model_fields[el]
            parts.append(("." if parts else "") + el)
            inner = _models_in(info.annotation)
            cur = inner[0] if inner else None
        elif cur is None or "[" in el or el in ("float", "none", "dict", "int", "str"):
            continue  # a union member or a validator's tag, not a key
        else:  # a table's own key (e.g. a back-end name) or an unknown one: quoted unless plain
            parts.append(("." if parts else "") + _key_text(el))
    return "".join(parts), info, table


def _key_text(key) -> str:
    """A key as a message shows it: as it is if plain, else quoted (a newline or a huge key stays on one line)."""
    key = str(key)
    if re.fullmatch(r"[A-Za-z0-9_+-]{1,64}", key):
        return key
    return _shown(key)


def _extra(info: FieldInfo | None) -> dict:
    e = info.json_schema_extra if info is not None else None
    return e if isinstance(e, dict) else {}


def _shown(v) -> str:
    s = repr(v)
    return s if len(s) <= _MAX_INPUT_SHOWN else f"{s[:_MAX_INPUT_SHOWN]}... ({len(s)} characters)"


def _message(err: dict, model) -> str:
    loc = err["loc"]
    key, info, table = _locate(model, loc)
    kind, value = err["type"], err.get("input")
    extra = _extra(info)
    if kind == "missing":
        return f"{key}: missing; add it"
    if kind == "extra_forbidden":
        parent, name = _locate(model, loc[:-1])[0], str(loc[-1])
        key = f"{parent}.{_key_text(name)}" if parent else _key_text(name)
        allowed = list(table.model_fields) if table is not None else []
        close = difflib.get_close_matches(name, allowed, n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        where = f"in [{parent}]" if parent else "at the top level"
        return f"{key}: unknown key{hint}; remove it or use one of the keys allowed {where}: {', '.join(allowed)}"
    rng = extra.get("item_range") if loc and isinstance(loc[-1], int) else extra.get("range")
    if isinstance(rng, Range) and kind not in ("list_type", "too_short", "too_long"):
        what = "a positive finite number" if rng.positive else "a finite number"
        off = f"{rng.off_text} (off) or " if rng.off is not None else ""
        return f"{key}: expected {off}{what} in {rng.interval(extra.get('unit', ''))}, got {_shown(value)}"
    if kind == "literal_error":
        expected = err["ctx"]["expected"].replace("' or '", ", ").replace("', '", ", ").strip("'")
        return f"{key}: {_shown(value)} is not one of {expected}"
    if kind == "bool_type":
        return f"{key}: expected true or false, got {_shown(value)}"
    if kind in ("model_type", "dict_type", "model_attributes_type"):
        return f"{key}: expected a table, got {type(value).__name__} {_shown(value)}"
    if kind == "list_type":
        return f"{key}: expected a list, got {type(value).__name__} {_shown(value)}"
    if kind == "string_type":
        return f"{key}: expected a string, got {type(value).__name__} {_shown(value)}"
    if kind in ("too_short", "too_long"):
        c = err.get("ctx", {})
        n = c.get("actual_length")
        lim = c.get("min_length") if kind == "too_short" else c.get("max_length")
        return f"{key}: {n} entries, {'fewer' if kind == 'too_short' else 'more'} than the {lim} allowed"
    if kind == "value_error":
        return f"{key}: {err['ctx']['error']}"
    return f"{key}: {err['msg']}, got {_shown(value)}"


def _model_at(model, at: tuple):
    for key in at:
        model = _models_in(model.model_fields[key].annotation)[0]
    return model


def check(name: str, doc, source, *, at: tuple = ()):
    """``doc`` (a parsed settings file) validated against the schema of ``name``; returns the model instance.

    Parameters
    ----------
    name : str
        A key of :data:`SETTINGS_FILES` (e.g. ``"fdi.toml"``).
    doc : dict
        The parsed file.
    source : str or Path
        The file, named in the message.
    at : tuple of str, optional
        The keys of a table of the file: ``doc`` is that table (e.g. ``("sensors",)``).

    Raises
    ------
    UserInputError
        One line: the file, the key, the value, the allowed range and the fix.
    """
    spec = SETTINGS_FILES[name]
    model = _model_at(spec.model, at)
    if not isinstance(doc, dict):
        raise UserInputError(f"{source}: expected a table of settings at the top level, got {type(doc).__name__}; "
                             f"{spec.fix}")
    try:
        return model.model_validate(doc)
    except ValidationError as exc:
        errs = exc.errors(include_url=False)
        # within a union, prefer the member that says what is wrong with the value
        first = next((e for e in errs if e["type"] not in ("none_required", "is_instance_of")), errs[0])
        more = len({e["loc"][:2] for e in errs}) - 1
        tail = f" (and {more} more)" if more > 0 else ""
        where = "".join(f"{k}." for k in at)
        raise UserInputError(f"{source}: {where}{_message(first, model)}; {spec.fix}{tail}") from None


# ---- the reference page ---------------------------------------------------------------------------------------------
def _type_name(info: FieldInfo) -> str:
    a = info.annotation
    if a is bool:
        return "boolean"
    if typing.get_origin(a) is Literal:
        return " \\| ".join(f"`\"{x}\"`" for x in typing.get_args(a))
    if a is float:
        return "number"
    if a is str:
        return "string"
    if a is dict:
        return "table (free)"
    return "list" if typing.get_origin(a) is list or a is list else "table"


def _default(info: FieldInfo) -> str:
    if info.is_required():
        return "required"
    if info.default_factory is not None:
        return "see below" if _models_in(info.annotation) else "empty"
    d = info.default
    if d is None:
        return "absent"
    return f"`{d!r}`".replace("'", '"') if isinstance(d, str) else f"`{d:g}`" if isinstance(d, float) else f"`{d}`"


def _rows(model, prefix: str, rows: list, tables: list) -> None:
    for key, info in model.model_fields.items():
        inner = _models_in(info.annotation)
        extra = _extra(info)
        full = f"{prefix}{key}"
        if inner and typing.get_origin(info.annotation) is not dict:
            sub = inner[0]
            sub_fields = list(sub.model_fields.values())
            first = _extra(sub_fields[0]) if sub_fields else {}
            same = [f for f in sub_fields if _extra(f).get("range") == first.get("range")]
            if set(sub.model_fields) <= set(ACTUATORS) | set(SENSORS) and sub_fields:
                # one value per actuator or sensor: one row, the ranges per kind
                kinds, units = {}, []
                for n, f in sub.model_fields.items():
                    e = _extra(f)
                    kinds.setdefault(e["range"].text(), []).append(n)
                    if e.get("unit") and e["unit"] not in units:
                        units.append(e["unit"])
                rng = "; ".join((f"{'surfaces' if ns == list(ACTUATORS[1:]) else ', '.join(ns)}: "
                                 if len(kinds) > 1 else "") + r for r, ns in kinds.items())
                scalar = " (or one number)" if any(isinstance(m, BeforeValidator) for m in info.metadata) else ""
                rows.append((full, f"one per {'sensor' if set(sub.model_fields) <= set(SENSORS) else 'actuator'}"
                             f"{scalar}: " + ", ".join(sub.model_fields), ", ".join(units) if len(units) > 1 or
                             len(same) == len(sub_fields) else ", ".join(units), rng, _default(info),
                             info.description or ""))
            else:
                tables.append((full, sub, info))
            continue
        if typing.get_origin(info.annotation) is dict and inner:
            tables.append((f"{full}.<{'|'.join(BACKEND_NAMES)}>", inner[0], info))
            continue
        rng = extra.get("range") or extra.get("item_range")
        rows.append((full, _type_name(info), extra.get("unit", ""), rng.text() if isinstance(rng, Range) else "",
                     _default(info), info.description or ""))


def _table_md(title: str, model, info: FieldInfo | None) -> str:
    rows, tables = [], []
    _rows(model, "", rows, tables)
    lines = [f"### `{title}`" if title else "### top level", ""]
    doc = (model.__doc__ or "").strip().splitlines()[0] if model.__doc__ else ""
    if info is not None and info.description:
        doc = f"{doc} ({info.description})" if doc else info.description
    if doc and title:
        lines += [doc.replace("``", "`"), ""]
    if rows:
        lines += ["| key | type | unit | valid range | default | meaning |", "|---|---|---|---|---|---|"]
        lines += [f"| `{k}` | {t} | {u} | {r} | {d} | {m.replace('|', chr(92) + '|')} |" for k, t, u, r, d, m in rows]
        lines.append("")
    out = ["\n".join(lines)]
    for sub_title, sub, sub_info in tables:
        out.append(_table_md(f"{title}.{sub_title}" if title else sub_title, sub, sub_info))
    return "\n".join(out)


def settings_markdown() -> str:
    """``docs/settings.md``: every settings file's keys with type, unit, valid range, default and meaning."""
    parts = ["# Settings files", "",
             "Generated from the schema in `uav_fdi/settings_schema.py` by `python -m uav_fdi.settings_schema`; "
             "do not edit by hand (the test suite checks the two agree).", "",
             "Every file is checked when it is read, before any flight: a missing or unknown key, a value of the "
             "wrong type (a number in quotes, 0 or 1 for a boolean), NaN, infinity or a value outside its range "
             "stops the command with one line naming the file, the key, the value and the range (exit code 2).  "
             "A path that exists but is not a regular file (a folder) is an error too.  The ranges keep every test "
             "able to fire and the numerics well posed: windows and time constants are positive and bounded, "
             "thresholds are positive and inside the actuator's range, noise levels are positive or `\"off\"`.",
             ""]
    for spec in SETTINGS_FILES.values():
        parts += [f"## {spec.name}", "", spec.summary[0].upper() + spec.summary[1:] + ".", ""]
        parts.append(_table_md("", spec.model, None))
    parts += _defaults_md()
    return "\n".join(parts).rstrip() + "\n"


def _value_md(v) -> str:
    if isinstance(v, tuple):
        return "(" + ", ".join(f"{x:.6g}" for x in v) + ")"
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def _defaults_md() -> list:
    """The section of the package defaults (:data:`uav_fdi.defaults.SETTINGS`): setting, unit, default, readers."""
    lines = ["## Package defaults (`uav_fdi/defaults.py`)", "",
             "The one source of every default of the diagnosis and the flight loop: each keyword default, dataclass "
             "field default and command-line default of these settings reads this module (`tests/test_defaults.py` "
             "checks it).  They are what an aircraft without its own calibration gets, and what a building block "
             "gets when built by hand; a calibrated aircraft's `fdi.toml` overrides the diagnosis settings for its "
             "flights.  Per actuator: throttle, aileron_right, aileron_left, elevator_right, elevator_left, rudder; "
             "SI: throttle as a fraction, surfaces in rad.", "",
             "| setting | unit | default | what it is | who reads it |", "|---|---|---|---|---|"]
    esc = lambda t: t.replace("``", "`").replace("|", chr(92) + "|")  # noqa: E731
    lines += [f"| `{s.name}` | {s.unit} | `{_value_md(s.value)}` | {esc(s.meaning)} | {esc(s.readers)} |"
              for s in defaults.SETTINGS.values()]
    return lines + [""]


def main(argv=None) -> int:
    """``python -m uav_fdi.settings_schema [--check] [PATH]``: write (or compare) the reference page.

    Parameters
    ----------
    argv : list of str, optional
        The command line (default ``sys.argv[1:]``): ``PATH`` (default ``docs/settings.md``) and ``--check``.

    Returns
    -------
    int
        The exit code: 0, or 1 when ``--check`` finds the page differs from the schema.
    """
    ap = argparse.ArgumentParser(prog="python -m uav_fdi.settings_schema",
                                 description=main.__doc__.split("\n\n")[0])
    ap.add_argument("path", nargs="?", default=str(Path(__file__).resolve().parents[1] / "docs" / "settings.md"))
    ap.add_argument("--check", action="store_true", help="exit 1 if the page differs from the schema")
    args = ap.parse_args(argv)
    text, path = settings_markdown(), Path(args.path)
    if args.check:
        same = path.is_file() and path.read_text() == text
        print(f"{path}: {'up to date' if same else 'differs from the schema; rerun python -m uav_fdi.settings_schema'}")
        return 0 if same else 1
    path.write_text(text)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
