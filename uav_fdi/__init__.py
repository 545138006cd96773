"""uav_fdi: actuator fault detection, isolation and estimation for fixed-wing UAVs.

The names a library user needs are importable from the package itself, and
each one loads its module on first use (PEP 562), so ``import uav_fdi`` does
not load JSBSim, cvxpy, python-control or ``scipy.signal``:

============================  ================================================================
flights                       :class:`Scenario`, :func:`load_scenario`, :func:`parse_scenario`,
                              :func:`fly`, :func:`fly_batch`, :class:`FlightResult`,
                              :func:`flight_summary`, :func:`fly_with_mavlink`
campaigns                     :func:`load_campaign`, :func:`parse_campaign`,
                              :func:`run_campaign`, :func:`campaign_summary`,
                              :func:`format_summary`, :class:`CampaignSpec`, :class:`CampaignRun`
diagnosis                     :class:`DiagnosisConfig`, :class:`HypothesisSettings`,
                              :func:`load_fdi_defaults`, :class:`Diagnosis`
trim and linear models        :func:`trim`, :func:`linearize`, :func:`trim_and_linearize`,
                              :func:`load_linear_model`, :class:`TrimPoint`, :class:`LinearModel`
observer design               :func:`design_uidfo`, :class:`UIDFODesign`,
                              :func:`design_two_observers`, :class:`DiscreteUIDFO`,
                              :func:`design_smo`
aircraft                      :func:`load_aircraft`, :class:`AircraftParams`
errors                        :class:`UserInputError`, :class:`TrimError`, :class:`DesignError`,
                              :class:`ArgumentError`
============================  ================================================================

The data flow, one package per layer::

    aircraft/ (TOML)  -> uav_fdi.aircraft   (parameters, per-surface derivatives, JSBSim XML)
                      -> uav_fdi.dynamics   (built-in 6-DOF, JSBSim back-end)
                      -> uav_fdi.linear     (trim, linearisation, modes, isolability)
                      -> uav_fdi.control    (eigenstructure assignment, autopilot)
                      -> uav_fdi.observers  (UIDFO, sliding mode and robot observers)
                      -> uav_fdi.diagnosis  (residuals, isolation logic, estimates)
                      -> uav_fdi.runtime    (scenarios, the closed-loop flight)
                      -> uav_fdi.campaign, .studies, .mavlink, .alfa, .reproduce
                      -> uav_fdi.cli        (the ``uav-fdi`` command)

Example
-------
>>> import uav_fdi
>>> uav_fdi.load_scenario.__module__
'uav_fdi.runtime.scenario'
"""

import importlib

__version__ = "0.1.0"

#: Where each public name lives; its module is imported at the first access of the name.
_SOURCES = {
    "Scenario": "uav_fdi.runtime.scenario",
    "load_scenario": "uav_fdi.runtime.scenario",
    "parse_scenario": "uav_fdi.runtime.scenario",
    "fly": "uav_fdi.runtime.loop",
    "FlightResult": "uav_fdi.runtime.loop",
    "flight_summary": "uav_fdi.runtime.loop",
    "fly_batch": "uav_fdi.runtime.batch",
    "fly_with_mavlink": "uav_fdi.mavlink.flight",
    "CampaignSpec": "uav_fdi.campaign.spec",
    "load_campaign": "uav_fdi.campaign.spec",
    "parse_campaign": "uav_fdi.campaign.spec",
    "CampaignRun": "uav_fdi.campaign.runner",
    "run_campaign": "uav_fdi.campaign.runner",
    "campaign_summary": "uav_fdi.campaign.summary",
    "format_summary": "uav_fdi.campaign.summary",
    "DiagnosisConfig": "uav_fdi.diagnosis.config",
    "HypothesisSettings": "uav_fdi.diagnosis.config",
    "load_fdi_defaults": "uav_fdi.diagnosis.config",
    "Diagnosis": "uav_fdi.diagnosis.monitor",
    "TrimPoint": "uav_fdi.linear.trim",
    "trim": "uav_fdi.linear.trim",
    "LinearModel": "uav_fdi.linear.linearize",
    "linearize": "uav_fdi.linear.linearize",
    "trim_and_linearize": "uav_fdi.linear.linearize",
    "load_linear_model": "uav_fdi.linear.linearize",
    "UIDFODesign": "uav_fdi.observers.functional.uidfo",
    "design_uidfo": "uav_fdi.observers.functional.uidfo",
    "design_two_observers": "uav_fdi.observers.functional.two_observer",
    "DiscreteUIDFO": "uav_fdi.observers.functional.discrete",
    "design_smo": "uav_fdi.observers.sliding_mode.design",
    "AircraftParams": "uav_fdi.aircraft.params",
    "load_aircraft": "uav_fdi.aircraft.params",
    "UserInputError": "uav_fdi.errors",
    "TrimError": "uav_fdi.errors",
    "DesignError": "uav_fdi.errors",
    "ArgumentError": "uav_fdi.errors",
}

__all__ = ["__version__", *_SOURCES]


# uav_fdi.lazy.lazy_names does this for the sub-packages; the package root writes it out, so that `import uav_fdi`
# loads no module of its own (tests/test_public_api.py)
def __getattr__(name):
    if name in _SOURCES:
        value = getattr(importlib.import_module(_SOURCES[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'uav_fdi' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_SOURCES))
