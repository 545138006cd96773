"""Diagnosis settings: the aircraft's committed defaults and a scenario's ``[diagnosis]`` table.

Defaults live beside the aircraft in ``aircraft/<name>/fdi.toml`` (written by
``uav-fdi calibrate``): observer bandwidths and free pole, residual low-pass,
thresholds, persistence, and the reference fault size of the derived table.
A scenario may override a few switches::

    [diagnosis]
    enabled = true          # run the observers and the logic (default true)
    correction = true       # feed the isolated actuator's estimate to the other observer
    table = "derived"       # derived | paper (Table I)
    estimator = "uidfo"     # uidfo | smo (sliding mode, diagnosis.smo_residuals) | sosm (super-twisting, diagnosis.sosm_residuals)
    throttle_channel = "accelerometer"  # accelerometer (parity on the body-x force) | uidfo (the paper's)
    threshold_scale = 1.0   # multiply every threshold
    method = "hypothesis"   # hypothesis (whitened single-fault tests) | thresholds (per-channel, the paper's)
    method_after_reconfiguration = "hypothesis"  # the logic of the diagnosis redesigned after a reconfiguration

Example
-------
>>> cfg = load_fdi_defaults("aerosonde")
>>> len(cfg.sigma)
6
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from uav_fdi import defaults
from uav_fdi.diagnosis.active import ActiveSettings, parse_active_table
from uav_fdi.diagnosis.sensor_monitor import SensorMonitorSettings
from uav_fdi.dynamics.interface import SENSOR_USER_UNITS
from uav_fdi.aircraft.params import ACTUATOR_NAMES, aircraft_dir
from uav_fdi.errors import UserInputError
from uav_fdi.settings_schema import check
from uav_fdi.validation import known_keys, number, read_text

__all__ = ["DiagnosisConfig", "HypothesisSettings", "load_fdi_defaults", "parse_diagnosis_table", "TABLES",
           "THROTTLE_CHANNELS", "METHODS", "fdi_file", "noise_model_file", "NoiseModel", "load_noise_model",
           "write_fdi_toml", "fdi_document", "with_estimator_thresholds", "require_calibration", "DEFAULT_BANDWIDTHS_RAD_S", "DEFAULT_FREE_POLE_RAD_S",
           "DEFAULT_GUST_BANDWIDTH_RAD_S", "DEFAULT_RESIDUAL_LOWPASS_RAD_S"]

TABLES = ("derived", "paper")
#: Largest threshold_scale of a scenario's [diagnosis] table (beyond it detection could never fire).
MAX_THRESHOLD_SCALE = 1e3
_SWITCHES = {"enabled", "correction", "table", "threshold_scale", "estimator", "throttle_channel", "method",
             "sensor_monitor", "method_after_reconfiguration", "active_isolation", "active", "uncalibrated"}
ESTIMATORS = ("uidfo", "smo", "sosm")
#: Detection and isolation logic: uav_fdi.diagnosis.hypothesis or uav_fdi.diagnosis.logic.
METHODS = ("hypothesis", "thresholds")
#: Where the throttle residual comes from (uav_fdi.diagnosis.throttle_parity for "accelerometer").
THROTTLE_CHANNELS = ("accelerometer", "uidfo")


#: Package defaults of the observer design, for an aircraft without ``fdi.toml`` (the names this module has always
#: exported; the values live in :mod:`uav_fdi.defaults`, calibrated values in ``fdi.toml``).  Per actuator, input
#: order; rad/s.
DEFAULT_BANDWIDTHS_RAD_S = defaults.OBSERVER_BANDWIDTHS_RAD_S
#: Eigenvalue of the free x_b block of both observers, rad/s.
DEFAULT_FREE_POLE_RAD_S = defaults.FREE_POLE_RAD_S
#: Bandwidth of the gust-direction estimates, rad/s.
DEFAULT_GUST_BANDWIDTH_RAD_S = defaults.GUST_BANDWIDTH_RAD_S
#: First-order low-pass on each residual, rad/s (0: none).
DEFAULT_RESIDUAL_LOWPASS_RAD_S = defaults.RESIDUAL_LOWPASS_RAD_S


@dataclass(frozen=True)
class HypothesisSettings:
    """Settings of the hypothesis-testing logic (:mod:`uav_fdi.diagnosis.hypothesis`), fdi.toml ``[hypothesis]``.

    Attributes
    ----------
    window_s : float
        Time constant of the exponential window mean of the hypothesis residuals, s.
    consistent_chi2 : float
        A hypothesis is consistent while its statistic ``J_h`` is below this (dimensionless, chi-squared).
    margin : float
        The best hypothesis must beat every other by this (twice the log-likelihood ratio, dimensionless);
        the hypotheses within it of the best are the candidates.
    isolate_hold_s : float
        A unique consistent hypothesis held this long isolates its actuator, s.
    beta : float
        Relative model error of the leak filters (dimensionless; inflates each hypothesis' covariance).
    """

    window_s: float = defaults.HYPOTHESIS_WINDOW_S
    consistent_chi2: float = defaults.CONSISTENT_CHI2
    margin: float = defaults.HYPOTHESIS_MARGIN
    isolate_hold_s: float = defaults.HYPOTHESIS_ISOLATE_HOLD_S
    beta: float = defaults.HYPOTHESIS_BETA


@dataclass(frozen=True)
class NoiseModel:
    """Calm-air floor matrices of the hypothesis residuals' window means, per trim airspeed, for one back-end.

    ``floors[a]`` (7, 6, 6): hypothesis (healthy, then each actuator) by residual
    channel, SI (throttle fraction, rad), at ``airspeeds_mps[a]``; linear
    interpolation between airspeeds, the nearest one outside.  ``detect_chi2``:
    the detection threshold calibrated with these floors.

    Attributes
    ----------
    airspeeds_mps : tuple of float
        The trim airspeeds the floors were calibrated at, ascending, m/s.
    floors : numpy.ndarray
        (n_airspeeds, 7, 6, 6): per airspeed and hypothesis, the calm-air second-moment matrix of the six
        residual channels' window means, in products of SI residual units (throttle fraction, rad).
    detect_chi2 : float
        The detection threshold calibrated with these floors (dimensionless, chi-squared); default inf.
    source : str
        Where the model was read from (a file path); default empty.
    turbulence_prior : numpy.ndarray or None
        (7, 6, 6): the mean second moment of the window means in the calibration flights' turbulence, same
        units as one airspeed's ``floors``; None (default): no prior.
    prior_weight : float
        The prior's initial weight, as a fraction of a full learning window (dimensionless); default 0.
    """

    airspeeds_mps: tuple
    floors: np.ndarray = field(repr=False)
    detect_chi2: float = math.inf
    source: str = ""
    #: (7, 6, 6): the mean second moment of the window means in the calibration flights' turbulence (None: none)
    turbulence_prior: np.ndarray | None = field(default=None, repr=False)
    #: the prior's initial weight, as a fraction of a full learning window
    prior_weight: float = 0.0

    def at(self, airspeed_mps: float) -> np.ndarray:
        v = np.asarray(self.airspeeds_mps, float)
        if len(v) == 1:
            return self.floors[0].copy()
        x = float(np.clip(airspeed_mps, v[0], v[-1]))
        k = int(np.clip(np.searchsorted(v, x) - 1, 0, len(v) - 2))
        w = (x - v[k]) / (v[k + 1] - v[k])
        return (1.0 - w) * self.floors[k] + w * self.floors[k + 1]


@dataclass(frozen=True)
class DiagnosisConfig:
    """Everything the diagnosis needs (SI inside: thresholds in rad / throttle fraction).

    Per-actuator tuples have six entries in input order (throttle, aileron_right, aileron_left,
    elevator_right, elevator_left, rudder).

    Attributes
    ----------
    bandwidths_rad_s : tuple of float
        Observer bandwidth of each actuator's estimate, rad/s.
    free_pole_rad_s : float
        Eigenvalue of the free x_b block of both observers, rad/s (negative).
    gust_decoupling : bool
        Whether the estimates are decoupled from the gust directions.
    gust_bandwidth_rad_s : float
        Bandwidth of the gust-direction estimates, rad/s.
    residual_lowpass_rad_s : tuple of float
        Corner of the first-order low-pass on each residual, rad/s (0: none).
    sigma : tuple of float
        The thresholds' floors per residual channel, SI (throttle fraction, rad), before ``threshold_scale``.
    persist_s : float
        An alarm rises when a residual has stayed above its threshold this long (and falls likewise), s.
    isolate_hold_s : float
        One consistent signature held this long isolates its actuator (threshold logic), s.
    kappa : tuple of float
        Multiplier of the running RMS in each channel's adaptive threshold (dimensionless; 0: fixed).
    rms_window_s : float
        Time constant of the running RMS of the adaptive thresholds (and of the hypothesis tests' learned
        second moments), s.
    arm_after_s : float
        The diagnosis raises no alarm before this time, s.
    delta_ref : tuple of float
        Reference fault size of each actuator for the derived signature table, SI (throttle fraction, rad).
    enabled : bool
        Whether the observers and the logic run.
    correction : bool
        Whether the isolated actuator's estimate is fed to the other observer.
    table : str
        The signature table: ``"derived"`` (from the DC signatures) or ``"paper"`` (Table I).
    threshold_scale : float
        Multiplier of every threshold (dimensionless, > 0; the hypothesis tests' chi-squared thresholds scale
        with its square).
    estimator : str
        The residual generator: ``"uidfo"``, ``"smo"`` or ``"sosm"``.
    throttle_channel : str
        Where the throttle residual comes from: ``"uidfo"`` or ``"accelerometer"`` (the parity equation).
    method : str
        The detection and isolation logic: ``"thresholds"`` or ``"hypothesis"``.
    method_after_reconfiguration : str
        The logic of the diagnosis redesigned about a fault trim (``Diagnosis.hold``): ``"hypothesis"`` or
        ``"thresholds"``.
    hypothesis : HypothesisSettings
        Settings of the hypothesis tests (fdi.toml ``[hypothesis]``).
    sensors : SensorMonitorSettings or None
        The sensor monitor's settings (fdi.toml ``[sensors]``, SI); None: none.
    sensor_monitor : bool
        Whether the sensor monitor runs (needs ``sensors``).
    active_isolation : bool
        Whether a candidate set is probed with a designed excitation (:mod:`uav_fdi.diagnosis.active`).
    active : ActiveSettings
        Settings of active isolation.
    smo_sigma, smo_kappa : tuple of float or None
        Thresholds (SI: throttle fraction, rad) and kappa (dimensionless) of the SMO residuals, fdi.toml
        ``[smo]``; None: not calibrated.
    sosm_sigma, sosm_kappa : tuple of float or None
        The same for the super-twisting residuals, fdi.toml ``[sosm]``.
    noise_model : dict or None
        Back-end name -> :class:`NoiseModel` (``residual_noise.json``); None: none.
    calibrated : bool
        True when read from the aircraft's own ``fdi.toml``; False: the package's placeholders.
    calibration_problem : str or None
        Why an ``fdi.toml`` that exists does not count as this aircraft's calibration (None: it does, or
        there is none).
    uncalibrated : bool
        The user's explicit consent to fly the diagnosis on placeholders (``[diagnosis] uncalibrated``,
        ``--uncalibrated``).
    source : str
        Where the settings came from (a path, or ``"built-in defaults"``).
    notes : dict
        Notes of the calibration (``fdi.toml`` ``[calibration]``; not read by the diagnosis).
    """

    bandwidths_rad_s: tuple = DEFAULT_BANDWIDTHS_RAD_S
    free_pole_rad_s: float = DEFAULT_FREE_POLE_RAD_S
    gust_decoupling: bool = True
    gust_bandwidth_rad_s: float = DEFAULT_GUST_BANDWIDTH_RAD_S
    residual_lowpass_rad_s: tuple = DEFAULT_RESIDUAL_LOWPASS_RAD_S
    sigma: tuple = defaults.THRESHOLDS_SI
    persist_s: float = defaults.PERSIST_S
    isolate_hold_s: float = defaults.ISOLATE_HOLD_S
    kappa: tuple = (defaults.KAPPA,) * 6
    rms_window_s: float = defaults.RMS_WINDOW_S
    arm_after_s: float = defaults.ARM_AFTER_S
    delta_ref: tuple = defaults.REFERENCE_FAULT_SI
    enabled: bool = True
    correction: bool = True
    table: str = "derived"
    threshold_scale: float = 1.0
    estimator: str = "uidfo"
    throttle_channel: str = "uidfo"
    method: str = "thresholds"
    # the logic of the diagnosis redesigned about a fault trim (Diagnosis.hold): a wrong second isolation on an
    # aircraft already flying on five actuators costs more than an ambiguity (docs/ftc.md)
    method_after_reconfiguration: str = "hypothesis"
    hypothesis: HypothesisSettings = field(default_factory=HypothesisSettings)
    sensors: SensorMonitorSettings | None = None  # fdi.toml [sensors]: the sensor monitor's settings
    # run the sensor monitor (needs ``sensors``): on for an aircraft whose fdi.toml has [sensors], off with
    # [diagnosis] sensor_monitor = false
    sensor_monitor: bool = False
    # probe a candidate set with a designed excitation (uav_fdi.diagnosis.active; [diagnosis] active_isolation)
    active_isolation: bool = True
    active: ActiveSettings = field(default_factory=ActiveSettings)
    smo_sigma: tuple | None = None  # fdi.toml [smo]: thresholds and kappa of the SMO residuals (estimator "smo")
    smo_kappa: tuple | None = None
    sosm_sigma: tuple | None = None  # fdi.toml [sosm]: the same for the super-twisting residuals (estimator "sosm")
    sosm_kappa: tuple | None = None
    noise_model: dict | None = field(default=None, repr=False)  # back-end name -> NoiseModel
    # read from the aircraft's own fdi.toml (written by `uav-fdi calibrate`); False: the package's placeholders
    calibrated: bool = False
    # why an fdi.toml that exists does not count as this aircraft's calibration (None: it does, or there is none)
    calibration_problem: str | None = None
    # the user's explicit consent to fly the diagnosis on placeholders ([diagnosis] uncalibrated, --uncalibrated)
    uncalibrated: bool = False
    source: str = "built-in defaults"
    notes: dict = field(default_factory=dict)

    @property
    def thresholds(self) -> np.ndarray:
        return np.asarray(self.sigma, float) * self.threshold_scale


def fdi_file(aircraft: str = "aerosonde") -> Path:
    """``aircraft/<name>/fdi.toml``: the aircraft's diagnosis defaults (written by ``uav-fdi calibrate``).

    Parameters
    ----------
    aircraft : str or Path, optional
        The aircraft's name or folder; default ``"aerosonde"``.
    """
    return aircraft_dir(aircraft) / "fdi.toml"


def noise_model_file(aircraft: str = "aerosonde") -> Path:
    """``aircraft/<name>/residual_noise.json``, beside fdi.toml (written by ``uav-fdi calibrate``).

    Parameters
    ----------
    aircraft : str or Path, optional
        The aircraft's name or folder; default ``"aerosonde"``.
    """
    return aircraft_dir(aircraft) / "residual_noise.json"


def _not_a_folder(path: Path, what: str, fix: str) -> None:
    """A settings path that exists but is not a regular file is an error, not a file to skip."""
    if path.exists() and not path.is_file():
        raise UserInputError(f"{path}: exists but is not a regular file (a folder?), so it cannot be the {what}; "
                             f"{fix}")


def load_noise_model(path: Path) -> dict:
    """Read a residual noise model file: ``{back-end: NoiseModel}``; one clear line for a malformed one.

    Every key is checked against the schema (:mod:`uav_fdi.settings_schema`, ``docs/settings.md``).

    Parameters
    ----------
    path : str or Path
        The residual noise model file (JSON); a path that exists but is not a regular file is an error.
    """
    import json

    path = Path(path)
    _not_a_folder(path, "residual noise model", "remove it or rerun `uav-fdi calibrate`")
    text = read_text(path, str(path), what="residual noise model")
    try:
        doc = json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise UserInputError(f"{path}: cannot read the residual noise model ({str(exc)[:200]}); rerun "
                             "`uav-fdi calibrate`") from None
    model = check("residual_noise.json", doc, path)
    return {be: NoiseModel(airspeeds_mps=tuple(float(a) for a in m.airspeeds_mps),
                           floors=np.asarray(m.floors, float), detect_chi2=float(m.detect_chi2), source=str(path),
                           turbulence_prior=None if m.turbulence_prior is None else np.asarray(m.turbulence_prior,
                                                                                               float),
                           prior_weight=float(m.prior_weight))
            for be, m in model.backends.items()}


#: fdi.toml [sensors] keys in user units -> (SensorMonitorSettings field, user-to-SI factor)
_SENSOR_KEYS = {
    "kinematic_rad_s": ("kinematic_rad_s", 1.0), "gyro_bias_threshold_deg_s": ("gyro_bias_threshold_rad_s", math.pi / 180),
    "force_lowpass_rad_s": ("force_lowpass_rad_s", 1.0), "lift_threshold_N": ("lift_threshold_N", 1.0),
    "side_threshold_N": ("side_threshold_N", 1.0), "climb_rad_s": ("climb_rad_s", 1.0),
    "climb_threshold_mps": ("climb_threshold_mps", 1.0), "noise_window_s": ("noise_window_s", 1.0),
    "frozen_s": ("frozen_s", 1.0), "persist_s": ("persist_s", 1.0), "isolate_hold_s": ("isolate_hold_s", 1.0),
    "pre_alarm": ("pre_alarm", 1.0), "settle_s": ("settle_s", 1.0),
    "angle_window_s": ("angle_window_s", 1.0), "angle_ramp_deg_s": ("angle_ramp_rad_s", math.pi / 180),
    "angle_threshold_deg": ("angle_threshold_rad", math.pi / 180), "thrust_rad_s": ("thrust_rad_s", 1.0),
    "thrust_threshold_mps2": ("thrust_threshold_mps2", 1.0), "baro_gps_lowpass_s": ("baro_gps_lowpass_s", 1.0),
    "baro_gps_threshold_m": ("baro_gps_threshold_m", 1.0),
}


def _sensor_settings(doc: dict, path, arm_after_s: float) -> SensorMonitorSettings | None:
    """fdi.toml ``[sensors]`` (user units) as :class:`SensorMonitorSettings`; None without the table."""
    if "sensors" not in doc:
        return None
    return _sensors_from(check("fdi.toml", doc["sensors"], path, at=("sensors",)), arm_after_s)


def _sensors_from(tab, arm_after_s: float) -> SensorMonitorSettings:
    """The validated ``[sensors]`` table in SI; a noise level of "off" is an infinite threshold (no test)."""
    kw = {name: getattr(tab, key) * scale for key, (name, scale) in _SENSOR_KEYS.items()}
    kw["noise_threshold"] = tuple((getattr(tab.noise_rms, n) / abs(u[0])) ** 2 for n, u in SENSOR_USER_UNITS.items())
    return SensorMonitorSettings(arm_after_s=arm_after_s, **kw)


def _vec6(table, deg: bool) -> tuple:
    """Six validated values per actuator in SI: throttle from percent, surfaces from degrees (``deg``)."""
    out = []
    for a in ACTUATOR_NAMES:
        v = getattr(table, a)
        out.append(float(v) / 100.0 if (deg and a == "throttle") else (math.radians(v) if deg else float(v)))
    return tuple(out)


def _choice(v, allowed, where: str) -> str:
    if v not in allowed:
        raise UserInputError(f"{where}: {v!r} is not one of {', '.join(allowed)}")
    return v


def load_fdi_defaults(aircraft: str = "aerosonde") -> DiagnosisConfig:
    """Read ``aircraft/<name>/fdi.toml``; built-in defaults if the file does not exist.

    Every key is checked against the schema (:mod:`uav_fdi.settings_schema`, ``docs/settings.md``) before
    anything is used; a path that exists but is not a regular file is an error.

    Parameters
    ----------
    aircraft : str or Path, optional
        The aircraft's name or folder; default ``"aerosonde"``.
    """
    from uav_fdi.aircraft.params import load_aircraft

    ac = load_aircraft(aircraft)  # an aircraft the diagnosis cannot run on is said so first (an imported model)
    path = fdi_file(aircraft)
    if not (path.exists() or path.is_symlink()):
        return DiagnosisConfig()
    _not_a_folder(path, "diagnosis defaults", "remove it to use the package defaults, or rerun `uav-fdi calibrate`")
    try:
        doc = tomllib.loads(read_text(path, "fdi.toml", what="fdi.toml"))
    except tomllib.TOMLDecodeError as exc:
        raise UserInputError(f"{path}: malformed TOML ({exc}); rerun `uav-fdi calibrate` or fix the line") from None
    m = check("fdi.toml", doc, path)  # every key's type, unit and range: uav_fdi.settings_schema
    obs, logic, h = m.observers, m.logic, m.hypothesis
    cfg = DiagnosisConfig(
        bandwidths_rad_s=_vec6(obs.bandwidth_rad_s, deg=False),
        free_pole_rad_s=obs.free_pole_rad_s,
        gust_decoupling=obs.gust_decoupling,
        gust_bandwidth_rad_s=obs.gust_bandwidth_rad_s,
        residual_lowpass_rad_s=_vec6(obs.residual_lowpass_rad_s, deg=False),
        sigma=_vec6(logic.threshold, deg=True),
        persist_s=logic.persist_s,
        isolate_hold_s=logic.isolate_hold_s,
        kappa=_vec6(logic.kappa, deg=False),
        rms_window_s=logic.rms_window_s,
        arm_after_s=logic.arm_after_s,
        delta_ref=_vec6(m.table.reference_fault, deg=True),
        throttle_channel=obs.throttle_channel,
        method=logic.method,
        method_after_reconfiguration=logic.method_after_reconfiguration,
        hypothesis=HypothesisSettings(window_s=h.window_s, consistent_chi2=h.consistent_chi2, margin=h.margin,
                                      isolate_hold_s=h.isolate_hold_s, beta=h.beta),
        sensors=_sensors_from(m.sensors, logic.arm_after_s) if m.sensors is not None else None,
        # on wherever the aircraft is calibrated for it: an air-data fault is not to be called an engine failure
        sensor_monitor=m.sensors is not None,
        smo_sigma=_vec6(m.smo.threshold, deg=True) if m.smo is not None else None,
        smo_kappa=_vec6(m.smo.kappa, deg=False) if m.smo is not None else None,
        sosm_sigma=_vec6(m.sosm.threshold, deg=True) if m.sosm is not None else None,
        sosm_kappa=_vec6(m.sosm.kappa, deg=False) if m.sosm is not None else None,
        source=str(path),
        notes=dict(doc.get("calibration", {})),
        calibrated=True,
    )
    recorded = cfg.notes.get("aircraft_digest")
    if recorded is not None:  # a file from before the fingerprint counts as the aircraft's own
        now = ac.digest
        if recorded != now:
            cfg = replace(cfg, calibrated=False, calibration_problem=(
                f"{path} was calibrated on other aircraft data (aircraft_digest {recorded}, this aircraft.toml "
                f"{now}: edited since, or copied from another aircraft)"))
    noise = noise_model_file(aircraft)
    if noise.exists() or noise.is_symlink():
        cfg = replace(cfg, noise_model=load_noise_model(noise))
    elif cfg.method == "hypothesis":
        raise UserInputError(f"{path}: logic.method = \"hypothesis\" needs the residual noise model {noise}; "
                             "rerun `uav-fdi calibrate`, or set method = \"thresholds\"")
    return cfg


_HEADER = ("Diagnosis defaults for this aircraft, written by `uav-fdi calibrate` (see docs/diagnosis.md).",
           "Thresholds and reference faults: throttle in percent, surfaces in degrees.")
_COMMENTS = {("sensors",): "uav_fdi.diagnosis.sensor_monitor: sensor faults told from actuator faults; thresholds "
                          "measured by benchmarks/sensor_faults.py --calibrate (docs/sensors.md)",
             ("logic", "method"): "hypothesis (whitened single-fault tests) | thresholds (per channel, the paper's)",
             ("logic", "method_after_reconfiguration"): "the logic after a reconfiguration (docs/ftc.md)",
             ("hypothesis",): "uav_fdi.diagnosis.hypothesis; floors and detect_chi2 per back-end in residual_noise.json",
             ("smo",): "thresholds of the sliding mode observers' residuals ([diagnosis] estimator = \"smo\"): "
                       "calibrate_smo, docs/smo-vs-uidfo.md",
             ("sosm",): "thresholds of the super-twisting observers' residuals ([diagnosis] estimator = \"sosm\"): "
                        "calibrate_smo(estimator=\"sosm\"), docs/estimators.md"}


#: What of a calibration's notes fdi.toml keeps (the rest, e.g. every flight's record, is the report's).
_CALIBRATION_NOTES = ("aircraft_digest", "margin", "kappa_margin", "duration_s", "backends", "airspeeds_mps",
                      "turbulence", "seeds", "kappa_needed", "wall_time_s")
_DESIGN_NOTES = ("surface_bandwidth_rad_s", "free_pole_rad_s", "min_margin", "min_pair")


def _shown(v):
    """A number as the file shows it: six significant digits, whole numbers without a decimal point."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return v
    v = float(f"{float(v):.6g}")
    return int(v) if v.is_integer() and abs(v) < 1e15 else v


def _user(values, scale) -> dict:
    """Six values by actuator name, in user units (what the file shows)."""
    return {a: _shown(v * u) for a, v, u in zip(ACTUATOR_NAMES, values, scale)}


def fdi_document(cfg: DiagnosisConfig) -> dict:
    """The content of ``fdi.toml`` for ``cfg`` as plain tables (user units): what :func:`load_fdi_defaults` reads.

    Parameters
    ----------
    cfg : DiagnosisConfig
        The settings (SI); the document shows thresholds and reference faults in user units (throttle
        percent, surfaces deg).
    """
    one, user = (1.0,) * 6, (100.0,) + (180.0 / math.pi,) * 5
    h, notes = cfg.hypothesis, dict(cfg.notes)
    doc = {
        "observers": {"bandwidth_rad_s": _user(cfg.bandwidths_rad_s, one), "free_pole_rad_s": cfg.free_pole_rad_s,
                      "gust_decoupling": cfg.gust_decoupling, "gust_bandwidth_rad_s": cfg.gust_bandwidth_rad_s,
                      "residual_lowpass_rad_s": _user(cfg.residual_lowpass_rad_s, one),
                      "throttle_channel": cfg.throttle_channel},
        "logic": {"threshold": _user(cfg.sigma, user), "kappa": _user(cfg.kappa, one), "rms_window_s": cfg.rms_window_s,
                  "arm_after_s": cfg.arm_after_s, "persist_s": cfg.persist_s, "isolate_hold_s": cfg.isolate_hold_s,
                  "method": cfg.method, "method_after_reconfiguration": cfg.method_after_reconfiguration},
        "hypothesis": {"window_s": h.window_s, "consistent_chi2": h.consistent_chi2, "margin": h.margin,
                       "isolate_hold_s": h.isolate_hold_s, "beta": h.beta},
        "table": {"reference_fault": _user(cfg.delta_ref, user)},
    }
    if cfg.sensors is not None:
        st = cfg.sensors
        doc["sensors"] = {key: getattr(st, name) / scale for key, (name, scale) in _SENSOR_KEYS.items()}
        doc["sensors"]["noise_rms"] = {n: math.sqrt(v) * abs(u[0]) if math.isfinite(v) else "off"
                                       for (n, u), v in zip(SENSOR_USER_UNITS.items(), st.noise_threshold)}
    if cfg.smo_sigma is not None:
        doc["smo"] = {"threshold": _user(cfg.smo_sigma, user), "kappa": _user(cfg.smo_kappa, one)}
    if cfg.sosm_sigma is not None:
        doc["sosm"] = {"threshold": _user(cfg.sosm_sigma, user), "kappa": _user(cfg.sosm_kappa, one)}
    cal = {k: notes[k] for k in _CALIBRATION_NOTES if k in notes}
    if isinstance(notes.get("design_choice"), dict):
        cal["design_choice"] = {k: notes["design_choice"][k] for k in _DESIGN_NOTES if k in notes["design_choice"]}
    if cal:
        doc["calibration"] = cal
    return doc


def _merge(table, values: dict, path=()) -> None:
    """Write ``values`` into a tomlkit table: keys kept in place with their comments, new ones appended."""
    import tomlkit

    for key, value in values.items():
        here = path + (key,)
        one_line = len(path) >= 1 and set(value if isinstance(value, dict) else ()) in (set(ACTUATOR_NAMES),
                                                                                     set(SENSOR_USER_UNITS))
        if isinstance(value, dict) and not one_line:
            if key not in table:
                table[key] = tomlkit.table()
                if here in _COMMENTS:
                    table[key].comment(_COMMENTS[here])
            _merge(table[key], value, here)
            continue
        if isinstance(value, dict):  # one value per actuator: an inline table on one line
            new = tomlkit.inline_table()
            new.update(value)
        else:
            new = tomlkit.item([_shown(v) for v in value] if isinstance(value, (list, tuple)) else _shown(value))
        old = table.get(key)
        comment = _COMMENTS.get(here)
        if old is not None and getattr(old, "trivia", None) is not None and old.trivia.comment:
            comment = old.trivia.comment.lstrip("# ").rstrip()
        table[key] = new
        if comment:
            table[key].comment(comment)


def write_fdi_toml(cfg: DiagnosisConfig, path) -> Path:
    """Write ``cfg`` as ``fdi.toml`` (atomically); an existing file keeps its comments and layout.

    An existing file that is not valid TOML is left as it is: :class:`~uav_fdi.errors.UserInputError`.

    What is written is what :func:`load_fdi_defaults` reads back (to the six
    significant digits the file shows).  The residual noise model is a file
    of its own (:func:`~uav_fdi.diagnosis.noise_model.write_noise_model`).

    Parameters
    ----------
    cfg : DiagnosisConfig
        The settings to write (SI; written in user units, throttle percent and surfaces deg).
    path : str or Path
        The file to write (replaced atomically; an existing one keeps its comments and layout).

    Example
    -------
    >>> import tempfile
    >>> p = Path(tempfile.mkdtemp()) / "fdi.toml"
    >>> _ = write_fdi_toml(DiagnosisConfig(), p)
    >>> tomllib.loads(p.read_text())["logic"]["method"]
    'thresholds'
    """
    import tomlkit

    path = Path(path)
    values = fdi_document(cfg)
    check("fdi.toml", values, path)  # a file that would not load back is not written
    try:
        doc = tomlkit.parse(path.read_text()) if path.is_file() else None
    except tomlkit.exceptions.ParseError as exc:  # the user's file stays as it is: nothing written is lost
        raise UserInputError(f"{path}: not valid TOML ({exc}); nothing was written and the file is unchanged: "
                             "repair it, or move it away to write a new one") from None
    if doc is None:
        doc = tomlkit.document()
        for line in _HEADER:
            doc.add(tomlkit.comment(line))
        doc.add(tomlkit.nl())
    _merge(doc, values)
    tmp = Path(str(path) + ".tmp")
    tmp.write_text(tomlkit.dumps(doc))
    tmp.replace(path)  # atomic: a half-written defaults file is never left behind
    return path


def parse_diagnosis_table(value, where: str = "[diagnosis]") -> dict:
    """Validate a scenario's ``[diagnosis]`` table (switches only).

    Parameters
    ----------
    value : dict
        The table as read from the scenario file: ``enabled``, ``correction``, ``sensor_monitor``,
        ``active_isolation``, ``uncalibrated`` (booleans), ``table``, ``estimator``, ``throttle_channel``,
        ``method``, ``method_after_reconfiguration`` (choices), ``threshold_scale`` (a positive number,
        dimensionless) and the ``active`` sub-table (:func:`~uav_fdi.diagnosis.active.parse_active_table`).
    where : str, optional
        The table's name in error messages; default ``"[diagnosis]"``.
    """
    known_keys(value, sorted(_SWITCHES), where.strip("[]"))
    out = {}
    for key in ("enabled", "correction", "sensor_monitor", "active_isolation", "uncalibrated"):
        if key in value:
            if not isinstance(value[key], bool):
                raise UserInputError(f"{where}.{key}: expected true or false, got {value[key]!r}")
            out[key] = value[key]
    for key, allowed in (("table", TABLES), ("estimator", ESTIMATORS), ("throttle_channel", THROTTLE_CHANNELS),
                         ("method", METHODS), ("method_after_reconfiguration", METHODS)):
        if key in value:
            out[key] = _choice(value[key], allowed, f"{where}.{key}")
    if "threshold_scale" in value:
        v = value["threshold_scale"]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
            raise UserInputError(f"{where}.threshold_scale: expected a positive number, got {v!r}")
        out["threshold_scale"] = number(v, f"{where}.threshold_scale", lo=0.0, lo_open=True, hi=MAX_THRESHOLD_SCALE,
                                        fix="an infinite or huge scale means detection can never fire")
    if "active" in value:
        out["active"] = parse_active_table(value["active"], f"{where[:-1]}.active]" if where.endswith("]")
                                           else f"{where}.active")
    return out


def with_overrides(cfg: DiagnosisConfig, overrides: dict) -> DiagnosisConfig:
    """``cfg`` with a scenario's ``[diagnosis]`` switches (``active``: fields of :class:`ActiveSettings`)."""
    overrides = dict(overrides)
    if "active" in overrides:
        overrides["active"] = replace(cfg.active, **overrides["active"])
    return replace(cfg, **overrides)


def require_calibration(cfg: DiagnosisConfig, aircraft) -> DiagnosisConfig:
    """``cfg`` itself, or :class:`~uav_fdi.errors.UserInputError` when it would diagnose on placeholders.

    A diagnosis from the package's placeholder thresholds on an aircraft that
    was never calibrated gives wrong answers without a word (false isolations,
    a correction applied to the wrong surface).  It runs only with the user's
    consent: ``[diagnosis] uncalibrated = true`` in the scenario, or
    ``--uncalibrated`` on the command line; every output then says so.

    Parameters
    ----------
    cfg : DiagnosisConfig
        The aircraft's diagnosis settings with the scenario's switches applied.
    aircraft : str or Path
        The aircraft's name or folder (named in the message).

    Examples
    --------
    >>> require_calibration(load_fdi_defaults("aerosonde"), "aerosonde").calibrated
    True
    >>> require_calibration(DiagnosisConfig(uncalibrated=True), "x").calibrated
    False
    """
    if cfg.enabled and not cfg.calibrated and not cfg.uncalibrated:
        name = Path(str(aircraft)).name
        why = f" ({cfg.calibration_problem})" if cfg.calibration_problem else ""
        raise UserInputError(f"aircraft {name} is not calibrated{why}: run uav-fdi calibrate --aircraft {aircraft} "
                             f"(it writes {fdi_file(aircraft)}); to fly the diagnosis on the package's placeholder "
                             "thresholds anyway, pass --uncalibrated (scenario: [diagnosis] uncalibrated = true), "
                             "and every output says so")
    return cfg


def with_estimator_thresholds(cfg: DiagnosisConfig, estimator: str, measured_by: str) -> DiagnosisConfig:
    """``cfg`` with the calibrated floors and kappa of ``estimator`` (``fdi.toml`` ``[smo]`` or ``[sosm]``).

    With ``throttle_channel = "accelerometer"`` the throttle residual is the
    parity equation's: its floor and kappa stay those of ``cfg``.  The
    method becomes ``"thresholds"``: the hypothesis tests need the UIDFOs'
    known-input paths.  ``measured_by`` is the command that calibrates them
    (named in the error when the table is missing).

    Parameters
    ----------
    cfg : DiagnosisConfig
        The settings to start from; must carry ``<estimator>_sigma`` and ``<estimator>_kappa``.
    estimator : str
        ``"smo"`` or ``"sosm"``.
    measured_by : str
        The command that calibrates the table, named in the error when it is missing.

    Example
    -------
    >>> c = with_estimator_thresholds(load_fdi_defaults("aerosonde"), "sosm", "")
    >>> c.method, c.kappa[1] == load_fdi_defaults("aerosonde").sosm_kappa[1]
    ('thresholds', True)
    """
    sigma, kappa = getattr(cfg, f"{estimator}_sigma"), getattr(cfg, f"{estimator}_kappa")
    if sigma is None or kappa is None:
        raise UserInputError(f"{cfg.source}: no [{estimator}] thresholds for estimator = \"{estimator}\"; add the "
                             f"[{estimator}] table (threshold and kappa per actuator; `{measured_by}` measures them) "
                             "or use estimator = \"uidfo\"")
    sigma, kappa = list(sigma), list(kappa)
    if cfg.throttle_channel == "accelerometer":
        sigma[0], kappa[0] = cfg.sigma[0], cfg.kappa[0]
    return replace(cfg, sigma=tuple(sigma), kappa=tuple(kappa), method="thresholds",
                   source=f"{cfg.source} + {estimator.upper()} floors and kappa")
