"""The isolation table: faulted nonlinear flights on both back-ends.

Every flight: trim 25 m/s at 100 m, sensor noise, light turbulence (moderate
for the fault-free campaign), diagnosis with the committed defaults of
``aircraft/aerosonde/fdi.toml`` and the derived (magnitude-scaled) table,
fault onset at ``ONSET`` s.  The table is the paper's scheme: per-channel
thresholds matched against the incidence table (``method = "thresholds"``),
without active isolation; the default method (hypothesis tests with active
isolation) has its own tests in ``tests/test_active_isolation.py``.

The flights are flown once per module (two worker processes: the built-in
flights as one ``fly_batch``, which gives what ``fly`` gives, the JSBSim
flights one by one) and cached; the tests only read the cached results.  ``benchmarks/diagnosis_report.py``
imports this module to fly the same cases and write ``docs/diagnosis-results.md``.
"""

from __future__ import annotations

import copy
import math
import multiprocessing
import os

import numpy as np
import pytest

from uav_fdi.aircraft.params import ACTUATOR_NAMES
from uav_fdi.diagnosis.logic import consistent_columns, scaled_table
from uav_fdi.runtime.batch import batch_groups, fly_batch
from uav_fdi.runtime.loop import fly
from uav_fdi.runtime.scenario import parse_scenario


def _jsbsim_available():
    try:
        from uav_fdi.dynamics.jsbsim_backend import JSBSimBackend  # noqa: F401
        from uav_fdi.linear.jsbsim_trim import trim_jsbsim  # noqa: F401
    except Exception:
        return False
    return True


HAVE_JSBSIM = _jsbsim_available()
BACKENDS = ("builtin", "jsbsim") if HAVE_JSBSIM else ("builtin",)
ONSET = 12.0
DURATION = 17.0
SEED = 5  # calibration used seed 11
SURFACES = ACTUATOR_NAMES[1:]
FAULT_TYPES = ("stuck_at", "float", "hardover", "stuck")
_USER = np.array([100.0] + [180.0 / math.pi] * 5)  # throttle %, surfaces deg
#: The paper's incidence-matrix logic, passive (the table this module checks).
PAPER_SCHEME = {"method": "thresholds", "active_isolation": False}
_UNIT = ["%"] + ["deg"] * 5


# ------------------------------------------------------------------ scenarios


def scenario_dict(name, faults=(), commands=(), duration=DURATION, seed=SEED, turbulence="light", diagnosis=None):
    d = {"name": name, "duration_s": float(duration), "seed": int(seed),
         "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
         "environment": {"turbulence": turbulence, "sensor_noise": True}}
    if faults:
        d["fault"] = [dict(f) for f in faults]
    if commands:
        d["command"] = [dict(c) for c in commands]
    d["diagnosis"] = {**PAPER_SCHEME, **(diagnosis or {})}
    return d


def manoeuvre(actuator, t_s):
    """A reference change that moves ``actuator`` away from its trim position."""
    if actuator == "throttle":
        return [{"t_s": t_s, "airspeed_mps": 28.0}]
    if actuator.startswith("elevator"):
        return [{"t_s": t_s, "altitude_m": 110.0}]
    if actuator == "rudder":
        # a 20 deg bank moves the rudder by ~1 deg only; a slower, steeper turn needs 2-3 deg
        return [{"t_s": t_s, "bank_deg": 30.0, "airspeed_mps": 20.0}]
    return [{"t_s": t_s, "bank_deg": 20.0}]


def isolation_case(actuator, ftype):
    """(faults, commands) of one cell of the isolation table.

    ``stuck`` is followed by a manoeuvre at onset + 0.5 s (a stuck actuator
    only departs when the controller moves the others).  A surface floating
    to 0 deg only departs if its position is not already near 0: the
    elevators trim at -7..-10 deg, but the ailerons (+-0.3..1.3 deg) and the
    rudder (~0 deg) need the bank manoeuvre too.
    """
    f = {"actuator": actuator, "type": ftype, "t_s": ONSET}
    if ftype == "stuck_at":
        f["value_pct" if actuator == "throttle" else "value_deg"] = 0.0 if actuator == "throttle" else 8.0
    elif ftype == "hardover":
        f["side"] = "max"
    needs_move = ftype == "stuck" or (ftype == "float" and (actuator.startswith("aileron") or actuator == "rudder"))
    return [f], (manoeuvre(actuator, ONSET + 0.5) if needs_move else [])


# ------------------------------------------------------------------ flying (cached, 2 processes)


def replay_logic(diag, t, residual):
    """Re-run the flight's isolation logic (a fresh copy of it) on the recorded residuals.

    Returns the threshold history, the index of the isolation sample and the replayed logic.
    """
    lg = copy.deepcopy(diag.logic)
    lg.reset()
    sig = np.zeros_like(residual)
    k_iso = None
    for k in range(len(t)):
        lg.step(t[k], residual[k])
        sig[k] = lg.sigma
        if k_iso is None and lg.isolated is not None:
            k_iso = k
    return sig, k_iso, lg


def summarise(key, backend, d, res):
    """A picklable summary of what the tests need from the flight ``res`` of spec ``(key, backend, d)``."""
    diag = res.diagnosis
    sig, k_iso, lg = replay_logic(diag, res.t, res.residual)
    onset = min((f["t_s"] for f in d.get("fault", [])), default=None)
    after = res.t >= onset if onset is not None else np.ones(res.t.shape, bool)
    before = ~after if onset is not None else np.ones(res.t.shape, bool)
    ratio = np.abs(res.residual) / sig
    out = {
        "key": key, "backend": backend, "scenario": d, "summary": res.summary,
        "t": res.t, "u_pos": res.u_pos, "u_expected": res.u_expected, "u_hat": res.u_hat, "residual": res.residual,
        "mu": res.mu, "sigma": sig, "G": diag.G, "table": np.asarray(diag.table), "config_table": diag.config.table,
        "k_iso": k_iso, "replay": (lg.isolated, lg.isolation_time_s, lg.detection_time_s),
        "misfit": getattr(lg, "misfit", None),
        "max_dev_after": np.abs(res.u_pos - res.u_expected)[after].max(axis=0) if after.any() else np.zeros(6),
        "peak_ratio_after": ratio[after].max(axis=0) if after.any() else np.zeros(6),
        "peak_ratio_before": ratio[before & (res.t >= diag.config.arm_after_s)].max(axis=0)
        if (before & (res.t >= diag.config.arm_after_s)).any() else np.zeros(6),
    }
    return out


def run_flight(spec):
    """Fly one spec ``(key, backend, scenario dict)`` with ``fly``; its :func:`summarise`."""
    key, backend, d = spec
    return [summarise(key, backend, d, fly(parse_scenario(d), backend, write_log=False))]


def run_batch(specs):
    """Fly built-in specs together with ``fly_batch`` (the results ``fly`` gives, tests/test_batch.py)."""
    results = fly_batch([parse_scenario(d) for _, _, d in specs])
    return [summarise(key, backend, d, res) for (key, backend, d), res in zip(specs, results)]


def _run(task):
    kind, arg = task
    return run_batch(arg) if kind == "batch" else run_flight(arg)


_CACHE: dict = {}


def flights(specs):
    """Results for ``specs`` (cached by key): the built-in ones as one batch, the JSBSim ones one by one,
    in two worker processes."""
    todo = [s for s in specs if s[0] not in _CACHE]
    builtin = [s for s in todo if s[1] == "builtin"]
    groups = batch_groups([parse_scenario(d) for _, _, d in builtin]) if builtin else []
    # the batches first (the longest tasks) for a balanced pool; what fly_batch would fly alone goes alone
    tasks = [("batch", [builtin[i] for i in g]) for g in groups if len(g) > 1]
    singles = [builtin[g[0]] for g in groups if len(g) == 1] + [s for s in todo if s[1] != "builtin"]
    tasks += [("one", s) for s in sorted(singles, key=lambda s: -(s[2]["duration_s"] * (5 if s[1] == "builtin" else 1)))]
    if tasks:
        n = min(2, os.cpu_count() or 1, len(tasks))
        if n > 1 and "forkserver" in multiprocessing.get_all_start_methods():
            # forkserver, not fork: earlier tests in the same session leave threads (Dask, tqdm, solvers)
            # whose locks a forked child can inherit held -- the whole-suite run hung that way
            with multiprocessing.get_context("forkserver").Pool(n) as pool:
                for rs in pool.imap_unordered(_run, tasks):
                    _CACHE.update((r["key"], r) for r in rs)
        else:
            for task in tasks:
                _CACHE.update((r["key"], r) for r in _run(task))
    return {s[0]: _CACHE[s[0]] for s in specs}


def isolation_specs():
    out = []
    for b in BACKENDS:
        for a in ACTUATOR_NAMES:
            for ft in FAULT_TYPES:
                faults, cmds = isolation_case(a, ft)
                out.append(((b, a, ft), b, scenario_dict(f"iso-{a}-{ft}", faults, cmds)))
    return out


# ------------------------------------------------------------------ the other campaigns

#: Correction (paper Figs. 5/6): right elevator locks at 0 deg during an airspeed change.
CORRECTION_DURATION = 22.0
CORRECTION_OTHERS = ("aileron_left", "elevator_left", "rudder")


def correction_specs():
    out = []
    for b in BACKENDS:
        for corr in (True, False):
            d = scenario_dict(f"correction-{corr}",
                              [{"actuator": "elevator_right", "type": "stuck_at", "t_s": ONSET, "value_deg": 0.0}],
                              [{"t_s": 6.0, "airspeed_mps": 27.0}, {"t_s": 14.0, "airspeed_mps": 25.0}],
                              duration=CORRECTION_DURATION, diagnosis={"correction": corr})
            out.append((("correction", b, corr), b, d))
        # the same flight without the fault: the observers' own accuracy, which a correction can restore at best
        d = scenario_dict("correction-fault-free", [], [{"t_s": 6.0, "airspeed_mps": 27.0}, {"t_s": 14.0, "airspeed_mps": 25.0}],
                          duration=CORRECTION_DURATION)
        out.append((("correction", b, None), b, d))
    return out


#: Fault-free campaign: one-minute flights, moderate turbulence, seeds != 11 (calibration).
FAULT_FREE_SEEDS = tuple(range(21, 31))


def fault_free_commands(seed):
    k = seed % 3
    if k == 0:
        return []
    if k == 1:
        return [{"t_s": 20.0, "bank_deg": 20.0}, {"t_s": 35.0, "bank_deg": 0.0}, {"t_s": 45.0, "airspeed_mps": 27.0}]
    return [{"t_s": 15.0, "altitude_m": 110.0}, {"t_s": 30.0, "bank_deg": -25.0}, {"t_s": 45.0, "bank_deg": 0.0}]


def fault_free_specs():
    return [(("fault-free", b, s), b, scenario_dict(f"fault-free-{s}", (), fault_free_commands(s), duration=60.0,
                                                   seed=s, turbulence="moderate"))
            for b in BACKENDS for s in FAULT_FREE_SEEDS]


#: Incipient and partial faults: reported, not required.
SOFT_ACTUATORS = ("throttle", "aileron_right", "elevator_right", "rudder")
SOFT_DURATION = 20.0


def soft_case(actuator, ftype):
    f = {"actuator": actuator, "type": ftype, "t_s": ONSET}
    if ftype == "loss_of_effectiveness":
        f["effectiveness"] = 0.5
    else:
        f["value_pct" if actuator == "throttle" else "value_deg"] = -20.0 if actuator == "throttle" else 8.0
        f["rate_per_s"] = 0.5
    return [f], manoeuvre(actuator, ONSET + 0.5)


def soft_specs():
    out = []
    for b in BACKENDS:
        for a in SOFT_ACTUATORS:
            for ft in ("loss_of_effectiveness", "drift"):
                faults, cmds = soft_case(a, ft)
                out.append(((b, a, ft), b, scenario_dict(f"soft-{a}-{ft}", faults, cmds, duration=SOFT_DURATION)))
    return out


#: A 10 % throttle fault (the requirement: isolated within 2 s, or an honest statement of why not).
def throttle10_specs():
    return [(("throttle10", b), b, scenario_dict("throttle-10pct",
                                                 [{"actuator": "throttle", "type": "bias", "t_s": ONSET,
                                                   "value_pct": -10.0}]))
            for b in BACKENDS]


def all_specs():
    return isolation_specs() + correction_specs() + fault_free_specs() + soft_specs() + throttle10_specs()


# ------------------------------------------------------------------ measured figures


def figures(r):
    """The figures of one flight (user units), for reasons and the report."""
    s = r["summary"]
    dep, det, iso = s["departure_time_s"], s["detection_time_s"], s["isolation_time_s"]
    return {
        "departure_time_s": dep, "detection_time_s": det, "isolation_time_s": iso, "isolated": s["isolated"],
        "detection_delay_s": None if (dep is None or det is None) else max(0.0, det - dep),
        "isolation_delay_s": None if (dep is None or iso is None) else iso - dep,
        "false_alarms": s["false_alarms"], "first_flag": s["first_flag"],
    }


def why_not_isolated(r, faulty):
    """Measured reason an isolation failed: the mu patterns after onset and the faulty column's levels."""
    j = ACTUATOR_NAMES.index(faulty)
    t, mu, res, sig, G = r["t"], r["mu"].astype(int), r["residual"], r["sigma"], r["G"]
    onset = r["scenario"]["fault"][0]["t_s"]
    k = np.flatnonzero((t >= onset) & (mu[:, j] == 1))
    if k.size == 0:
        pk = r["peak_ratio_after"]
        return f"mu_{faulty} never raised: peak |r|/sigma after onset {pk[j]:.2f} (sigma {sig[-1, j] * _USER[j]:.3g} " \
               f"{_UNIT[j]}, true deviation up to {r['max_dev_after'][j] * _USER[j]:.3g} {_UNIT[j]})"
    pats = {}
    for i in k:
        tab = scaled_table(G, res[i], sig[i])
        cols = tuple(ACTUATOR_NAMES[c] for c in consistent_columns(tab, mu[i]) if mu[i, c])
        pats.setdefault((tuple(np.flatnonzero(mu[i])), cols), []).append(i)
    (raised, cols), idx = max(pats.items(), key=lambda kv: len(kv[1]))
    i = idx[len(idx) // 2]
    lv = np.abs(G[:, j] * res[i, j] / G[j, j]) / sig[i]
    names = "+".join(ACTUATOR_NAMES[c] for c in raised)
    alt = [c for c in cols if c != faulty]
    lv_txt = ", ".join(f"{ACTUATOR_NAMES[c]} {lv[c]:.2f}" for c in range(6) if c != j and lv[c] > 0.05)
    return (f"mu raised {{{names}}} ({len(idx)} of {k.size} flagged samples); consistent columns "
            f"{list(cols) or 'none'}{' -> ambiguous with ' + ', '.join(alt) if alt else ''}; the {faulty} column "
            f"predicts leak levels |G_ij Delta|/sigma of {lv_txt or 'none > 0.05'} at t = {t[i]:.2f} s "
            f"(1 needs > 2, 0 needs < 0.5)"
            + (f"; least-squares misfits {_fmt_misfit(r['misfit'])}" if r.get("misfit") else ""))


def _fmt_misfit(m):
    return "{" + ", ".join(f"{k} {v:.3g}" for k, v in m.items()) + "}"


# ------------------------------------------------------------------ expected failures (measured)

# Measured on the committed fdi.toml and the logic with the least-squares tie-break (see
# docs/diagnosis-results.md for every figure); strict: a case that starts passing must be un-marked.
_XF_DETECT = {
    ("builtin", "elevator_left", "stuck"): "built-in, light turbulence, stuck + climb to 110 m: departure 12.84 s, "
                                           "detected 1.93 s later (> 1.0 s), isolated 2.23 s after departure: the "
                                           "deviation grows slowly and must clear the adaptive threshold (kappa 7.6 x "
                                           "running RMS, 3.5 deg mean after onset, above the 2 deg departure)",
    ("jsbsim", "aileron_right", "float"): "JSBSim, light turbulence, 20 deg bank: mu_aileron_right never raised: "
                                          "peak |r|/sigma 0.72 with sigma 11.4 deg (JSBSim's rotational gusts act "
                                          "like aileron moments) for a true deviation of up to 5.1 deg",
    ("jsbsim", "aileron_left", "float"): "JSBSim, light turbulence, 20 deg bank: mu_aileron_left never raised: "
                                         "peak |r|/sigma 0.68 with sigma 12.0 deg for a true deviation of up to 5.1 deg",
    ("jsbsim", "aileron_right", "stuck"): "JSBSim, light turbulence, stuck + 20 deg bank: departure 13.08 s, detected "
                                          "2.58 s later (> 1.0 s): the 2-5 deg deviation sits below the "
                                          "turbulence-raised aileron threshold (6.8 deg mean) until the bank is held",
    ("jsbsim", "aileron_left", "stuck"): "JSBSim, light turbulence, stuck + 20 deg bank: departure 13.08 s, detected "
                                         "2.57 s later (> 1.0 s), as for the right aileron (threshold 7.0 deg mean)",
}
_LR = ("left/right ambiguity: mu raised {{elevator_right, elevator_left}} only; both columns consistent (the "
       "separating leak to {leak} is {lv} sigma, between the 0.5 and 2 cut-offs) and the least-squares "
       "misfits {mf} differ by < chi2_margin 9")
_XF_ISO = dict(_XF_DETECT)
_XF_ISO.update({
    ("jsbsim", "elevator_right", "stuck"): _LR.format(leak="aileron_left", lv=0.22,
                                                      mf="{elevator_right 5.5, elevator_left 11.3}"),
    ("jsbsim", "elevator_left", "stuck"): _LR.format(leak="aileron_right", lv=0.17,
                                                     mf="{elevator_right 2.3, elevator_left 5.56}"),
})
for _k in (("builtin", "elevator_left", "stuck"), ("jsbsim", "aileron_right", "stuck"),
           ("jsbsim", "aileron_left", "stuck")):
    del _XF_ISO[_k]  # isolated (late): only the delay requirement fails


def _iso_param(b, a, ft):
    marks = []
    if b == "jsbsim" and not HAVE_JSBSIM:
        marks.append(pytest.mark.skip(reason="JSBSim back-end not available"))
    return pytest.param(b, a, ft, id=f"{b}-{a}-{ft}", marks=marks)


ISO_PARAMS = [(b, a, ft) for b in ("builtin", "jsbsim") for a in ACTUATOR_NAMES for ft in FAULT_TYPES]


def _with(marks_by_key):
    out = []
    for b, a, ft in ISO_PARAMS:
        p = _iso_param(b, a, ft)
        reason = marks_by_key.get((b, a, ft))
        if reason:
            p = pytest.param(b, a, ft, id=p.id, marks=list(p.marks) + [pytest.mark.xfail(strict=True, reason=reason)])
        out.append(p)
    return out


@pytest.fixture(scope="module")
def results():
    return flights(all_specs())


def _iso(results, b, a, ft):
    if b not in BACKENDS:
        pytest.skip("JSBSim back-end not available")
    return results[(b, a, ft)]


# ------------------------------------------------------------------ the isolation table


@pytest.mark.parametrize("backend,actuator,ftype", _with({}))
def test_no_flag_before_onset(results, backend, actuator, ftype):
    r = _iso(results, backend, actuator, ftype)
    s = r["summary"]
    assert s["false_alarms"] == 0, f"flags before onset: {s['false_alarm_flags']}"
    assert s["aborted"] is None
    # and the logic replayed on the recorded residuals reproduces the flight's decisions
    assert r["replay"][0] == s["isolated"] and r["replay"][2] == s["detection_time_s"]


@pytest.mark.parametrize("backend,actuator,ftype", _with(_XF_DETECT))
def test_departs_and_detected(results, backend, actuator, ftype):
    r = _iso(results, backend, actuator, ftype)
    f = figures(r)
    i = ACTUATOR_NAMES.index(actuator)
    assert f["departure_time_s"] is not None, \
        f"case designed to depart, but the largest deviation is {r['max_dev_after'][i] * _USER[i]:.2f} {_UNIT[i]}"
    assert f["departure_time_s"] >= ONSET
    assert r["summary"]["detected"], why_not_isolated(r, actuator)
    if actuator == "throttle":
        # the requirement for an engine cut (and for every throttle case here): isolated within 1.0 s
        assert f["isolation_delay_s"] is not None and f["isolation_delay_s"] < 1.0, f
    else:
        assert f["detection_delay_s"] < 1.0, f


@pytest.mark.parametrize("backend,actuator,ftype", _with(_XF_ISO))
def test_isolated_with_matching_signature(results, backend, actuator, ftype):
    r = _iso(results, backend, actuator, ftype)
    s = r["summary"]
    assert s["isolated"] == actuator, f"isolated {s['isolated']!r}: " + why_not_isolated(r, actuator)
    k = r["k_iso"]
    j = ACTUATOR_NAMES.index(actuator)
    mu = r["mu"][k].astype(int)
    assert [s["signature"][a] for a in ACTUATOR_NAMES] == mu.tolist()
    assert mu[j] == 1
    table = r["table"] if r["config_table"] == "paper" else scaled_table(r["G"], r["residual"][k], r["sigma"][k])
    # the signature matches the faulty actuator's column (don't-care entries ignored)
    assert j in consistent_columns(table, mu), (mu, table[:, j])


def test_hardover_cells_sit_at_the_limit(results):
    # sanity of the table's hardover cells: the faulty actuator sits at its max limit after onset
    for b in BACKENDS:
        for a in ACTUATOR_NAMES:
            r = results[(b, a, "hardover")]
            i = ACTUATOR_NAMES.index(a)
            late = r["t"] >= ONSET + 2.0
            assert np.allclose(r["u_pos"][late, i], r["u_pos"][late, i].max(), atol=1e-6)


# ------------------------------------------------------------------ throttle: a 10 % fault


@pytest.mark.parametrize("backend", BACKENDS)
def test_throttle_10pct_within_2s(results, backend):
    r = results[("throttle10", backend)]
    f = figures(r)
    assert r["summary"]["false_alarms"] == 0
    assert f["isolated"] == "throttle" and f["isolation_delay_s"] < 2.0, (f, why_not_isolated(r, "throttle"))


# ------------------------------------------------------------------ correction (paper Figs. 5 and 6)


def correction_rms(r):
    """RMS (deg) of estimate minus true position per actuator, from isolation + 1 s."""
    t0 = r["summary"]["isolation_time_s"] + 1.0
    m = r["t"] >= t0
    err = (r["u_hat"] - r["u_pos"])[m] * _USER
    return {a: float(np.sqrt(np.mean(err[:, i] ** 2))) for i, a in enumerate(ACTUATOR_NAMES)}, int(m.sum())


_XF_CORR = {
    "builtin": "with correction elevator_left RMS 1.01 deg > 0.5 (aileron_left 0.19, rudder 0.18); without: "
               "elevator_left 15.1 deg.  The same flight without a fault gives elevator_left 0.9 deg: sensor noise "
               "(alpha vane 0.5 deg) and light turbulence put the 5 rad/s observers' own error above 0.5 deg",
    "jsbsim": "with correction aileron_left 1.56, elevator_left 1.21 deg RMS > 0.5; without: elevator_left 14.9 deg. "
              "JSBSim's rotational turbulence acts like surface moments: the fault-free flight's own estimates are "
              "1.5 deg RMS on the ailerons and elevators",
}


def fault_free_rms(results, backend):
    r = results[("correction", backend, None)]
    m = r["t"] >= results[("correction", backend, True)]["summary"]["isolation_time_s"] + 1.0
    err = (r["u_hat"] - r["u_pos"])[m] * _USER
    return {a: float(np.sqrt(np.mean(err[:, i] ** 2))) for i, a in enumerate(ACTUATOR_NAMES)}


@pytest.mark.parametrize("backend", BACKENDS)
def test_correction_restores_fault_free_accuracy(results, backend):
    """After the correction the other observer is as accurate as in the same flight without a fault
    (25 % + 0.1 deg); without it, its elevator is off by several degrees (the paper's Fig. 5 effect)."""
    ff = fault_free_rms(results, backend)
    assert results[("correction", backend, None)]["summary"]["false_alarms"] == 0
    rms_on, _ = correction_rms(results[("correction", backend, True)])
    rms_off, _ = correction_rms(results[("correction", backend, False)])
    for a in CORRECTION_OTHERS:
        assert rms_on[a] <= 1.25 * ff[a] + 0.1, (a, rms_on, ff)
    assert rms_off["elevator_left"] > 5.0 * ff["elevator_left"] + 2.0, (rms_off, ff)


@pytest.mark.parametrize("backend", [pytest.param(b, marks=[pytest.mark.xfail(strict=True, reason=_XF_CORR[b])]
                                                  if b in _XF_CORR else []) for b in BACKENDS])
def test_correction_restores_other_observer(results, backend):
    on, off = results[("correction", backend, True)], results[("correction", backend, False)]
    for r in (on, off):
        assert r["summary"]["false_alarms"] == 0
        assert r["summary"]["isolated"] == "elevator_right"
        assert r["summary"]["isolation_time_s"] + 2.0 <= CORRECTION_DURATION
    assert on["summary"]["corrected_at_s"] == on["summary"]["isolation_time_s"]
    assert off["summary"]["corrected_at_s"] is None
    rms_on, _ = correction_rms(on)
    rms_off, _ = correction_rms(off)
    for a in CORRECTION_OTHERS:
        assert rms_on[a] < 0.5, (a, rms_on, rms_off)
    assert rms_off["elevator_left"] > 2.0, (rms_on, rms_off)
    # the stuck elevator itself is estimated well either way (its own observer is decoupled from it)
    assert rms_on["elevator_right"] < 1.0 and rms_off["elevator_right"] < 1.0


# ------------------------------------------------------------------ fault-free campaign


_XF_FF = {}


@pytest.mark.parametrize("backend,seed", [pytest.param(b, s, marks=[pytest.mark.xfail(strict=True, reason=_XF_FF[(b, s)])]
                                                       if (b, s) in _XF_FF else []) for b in BACKENDS
                                          for s in FAULT_FREE_SEEDS])
def test_fault_free_no_alarm(results, backend, seed):
    r = results[("fault-free", backend, seed)]
    s = r["summary"]
    assert s["aborted"] is None and s["duration_s"] == pytest.approx(60.0)
    assert s["false_alarms"] == 0, (s["false_alarm_flags"], np.round(r["peak_ratio_before"], 2))
    assert s["isolated"] is None and not s["detected"]


def test_fault_free_campaign_size(results):
    n = sum(1 for k in results if k[0] == "fault-free")
    assert n >= 20
    assert sum(results[k]["summary"]["duration_s"] for k in results if k[0] == "fault-free") >= 20 * 60.0


# ------------------------------------------------------------------ loss of effectiveness and drift


@pytest.mark.parametrize("backend,actuator,ftype", [(b, a, ft) for b in BACKENDS for a in SOFT_ACTUATORS
                                                    for ft in ("loss_of_effectiveness", "drift")])
def test_soft_faults_invariants(results, backend, actuator, ftype):
    r = results[(backend, actuator, ftype)]
    s = r["summary"]
    assert s["false_alarms"] == 0
    assert s["isolated"] in (None, actuator), why_not_isolated(r, actuator)
