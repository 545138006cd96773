"""The telemetry stream and the online monitor: replay reproduces the in-loop diagnosis; bad input never crashes it."""

from __future__ import annotations

import json
import os
import re
import socket
import threading
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from uav_fdi.cli import main
from uav_fdi.control.autopilot import TRIM_DIR
from uav_fdi.diagnosis.monitor import Diagnosis
from uav_fdi.linear.linearize import load_linear_model
from uav_fdi.mavlink.link import mavlink2
from uav_fdi.mavlink.monitor import TelemetryMonitor
from uav_fdi.mavlink.sources import run_udp
from uav_fdi.mavlink.warning_log import DROPPED_KINDS, WarningLog
from uav_fdi.mavlink.status import StatusStream
from uav_fdi.mavlink.telemetry import PARTS, TelemetryStream, decode_part, measurement
from uav_fdi.mavlink.tlog import TlogWriter, record, split_records
from uav_fdi.runtime.loop import fly
from uav_fdi.runtime.scenario import parse_scenario

TRIM = TRIM_DIR / "builtin_25mps_100m.json"
# seeded (derandomize) and short in CI; UAV_FDI_FUZZ_EXAMPLES=2000 for a long random search by hand
_N_FUZZ = int(os.environ.get("UAV_FDI_FUZZ_EXAMPLES", "0"))
FUZZ = settings(max_examples=_N_FUZZ or 40, deadline=None, derandomize=not _N_FUZZ,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """The 10 s faulted flight (right elevator stuck at 8 deg at 8.5 s) with telemetry at 100 and 50 Hz."""
    d = tmp_path_factory.mktemp("telemetry")
    doc = {"name": "mav-elevator", "backend": "builtin", "duration_s": 10.0, "seed": 3,
           "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
           "environment": {"turbulence": "light", "sensor_noise": True},
           "fault": [{"actuator": "elevator_right", "type": "stuck_at", "t_s": 8.5, "value_deg": 8.0}],
           # the monitor listens and cannot excite the aircraft: its replay is compared with a passive diagnosis
           "diagnosis": {"active_isolation": False}}
    hooks = [TelemetryStream(tlog=TlogWriter(d / "t100.tlog", epoch_s=1.7e9)),
             TelemetryStream(tlog=TlogWriter(d / "t50.tlog", epoch_s=1.7e9), rate_hz=50.0),
             StatusStream(tlog=TlogWriter(d / "status.tlog", epoch_s=1.7e9))]
    res = fly(parse_scenario(doc), write_log=False, hooks=hooks)
    assert res.summary["isolated"] == "elevator_right"
    return res, d


@pytest.fixture(scope="module")
def records(flight):
    return list(split_records((flight[1] / "t100.tlog").read_bytes()))


@pytest.fixture(scope="module")
def diag100():
    lm = load_linear_model(TRIM)
    from uav_fdi.aircraft.params import load_aircraft

    return Diagnosis(lm, load_aircraft(lm.trim.aircraft), 100.0)


def _tlog(recs) -> bytes:
    return b"".join(record(ts, m.get_msgbuf()) for ts, m in recs)


def _monitor(recs, **kw):
    kw.setdefault("warnings", WarningLog(stream=None))
    mon = TelemetryMonitor(load_linear_model(TRIM), **kw)
    mon.feed_tlog(_tlog(recs))
    return mon, mon.finish()


def _accounted(res):
    return res["messages_used"] + res["messages_other"] + sum(res["warnings"].get(k, 0) for k in DROPPED_KINDS)


def test_telemetry_decodes_to_the_loops_measurement_and_command(flight, records):
    res, _ = flight
    parts = {}
    for _, m in records:
        dec = decode_part(m)
        if dec is not None and dec[1] is not None:
            parts.setdefault(round(dec[1] * 100), {})[dec[0]] = dec[2]
            last_k = round(dec[1] * 100)
        elif dec is not None:  # VFR_HUD: the sample of the timed message before it
            parts[last_k][dec[0]] = dec[2]
    assert sorted(parts) == list(range(1000)) and all(set(p) == set(PARTS) for p in parts.values())
    y = np.array([measurement(parts[k]) for k in range(1000)])
    u = np.array([parts[k]["command"] for k in range(1000)])
    assert_allclose(y[:, :8], res.x_meas[:, :8], rtol=2e-7, atol=1e-9)   # float32
    assert np.max(np.abs(y[:, 8] - res.x_meas[:, 8])) <= 0.5e-3          # Z in mm
    assert_allclose(u, res.u_bar, rtol=2e-7, atol=1e-9)


@pytest.mark.parametrize("backend", ["builtin", "jsbsim"])
def test_publishing_telemetry_leaves_the_flight_unchanged(backend, tmp_path):
    doc = {"name": "same", "backend": backend, "duration_s": 1.0, "seed": 3,
           "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
           "environment": {"turbulence": "light", "sensor_noise": True}}
    a = fly(parse_scenario(doc), write_log=False)
    b = fly(parse_scenario(doc), write_log=False, hooks=[TelemetryStream(tlog=TlogWriter(tmp_path / "t.tlog")),
                                                         StatusStream(tlog=TlogWriter(tmp_path / "s.tlog"))])
    assert_array_equal(a.x_true, b.x_true)
    assert_array_equal(a.u_bar, b.u_bar)
    assert b.summary["mavlink_telemetry"]["sent"]["ATTITUDE"] == 100


def test_replay_reproduces_the_in_loop_diagnosis_at_the_loop_rate(flight, records, tmp_path, capsys):
    res, d = flight
    out = tmp_path / "monitor.tlog"
    assert main(["monitor", "--telemetry", str(d / "t100.tlog"), "--trim", str(TRIM), "--tlog", str(out),
                 "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["rate_hz"] == 100.0 and r["frames_processed"] == 1000 and r["warnings"] == {}
    assert r["isolated"] == res.summary["isolated"] == "elevator_right"
    assert abs(r["isolation_time_s"] - res.summary["isolation_time_s"]) <= 0.01 + 1e-9
    assert abs(r["detection_time_s"] - res.summary["detection_time_s"]) <= 0.01 + 1e-9
    # sample by sample: the residuals agree to float32 telemetry precision
    mon, _ = _monitor(records)
    thr = res.diagnosis.config.thresholds
    assert np.max(np.abs(np.array(mon.history["residual"]) - res.residual) / thr) < 1e-4
    assert_array_equal(np.array(mon.history["mu"]), res.mu)
    # the monitor's status stream says what the in-loop one said
    def texts(path):
        return [m.text for _, m in split_records(path.read_bytes()) if m.get_type() == "STATUSTEXT"]
    assert texts(out) == texts(d / "status.tlog")
    assert r["status"]["sent"] == res.summary["mavlink_status"]["sent"]


def test_replay_at_half_the_rate_within_one_telemetry_period(flight):
    res, d = flight
    mon = TelemetryMonitor(load_linear_model(TRIM), warnings=WarningLog(stream=None))
    mon.feed_tlog((d / "t50.tlog").read_bytes())
    r = mon.finish()
    assert r["rate_hz"] == 50.0 and r["frames_processed"] == 500 and r["warnings"] == {}
    assert r["isolated"] == "elevator_right"
    assert abs(r["isolation_time_s"] - res.summary["isolation_time_s"]) <= 0.02 + 1e-9
    assert abs(r["detection_time_s"] - res.summary["detection_time_s"]) <= 0.02 + 1e-9


def _t(ts):
    return ts * 1e-6 - 1.7e9


def _drop(recs, kind, a, b):
    return [(ts, m) for ts, m in recs if not ((kind is None or m.get_type() == kind) and a - 1e-6 <= _t(ts) < b - 1e-6)]


def test_sensor_dropout_is_held_then_suspends_and_resumes(records, capsys):
    recs = _drop(_drop(records, "AOA_SSA", 3.0, 3.2), "AOA_SSA", 1.0, 1.6)
    status = StatusStream()
    mon, r = _monitor(recs, status=status, warnings=WarningLog())
    # 1.00-1.24 held (hold 0.25 s), suspended from 1.25 until the data return at 1.60; 3.00-3.19 held
    assert r["held_parts"] == {"aoa_ssa": 25 + 20}
    assert r["suspensions_s"] == [[1.25, 1.6]] and r["frames_suspended"] == 35 and r["frames_processed"] == 965
    assert [e[2] for e in status.events[:2]] == ["FDI suspended t=1.25s: no aoa_ssa", "FDI resumed t=1.60s"]
    # resumed cleanly: re-armed 8 s after the resumption, then the fault is still found
    assert mon.diag.logic.arm_after_s == pytest.approx(9.6)
    assert r["isolated"] == "elevator_right" and r["detection_time_s"] >= 9.6
    assert np.all(np.isfinite(mon.history["residual"]))
    err = capsys.readouterr().err
    assert "diagnosis suspended" in err and "diagnosis resumed" in err
    assert err.count("last value held") < r["warnings"]["held"]  # rate-limited
    # a 0.1 s loss of the whole link: held, no suspension
    _, r = _monitor(_drop(records, None, 4.0, 4.1))
    assert r["warnings"] == {"gap": 10, "held": 10} and r["frames_processed"] == 1000
    assert r["isolated"] == "elevator_right"


def test_late_duplicated_and_reordered_messages(records):
    _, clean = _monitor(records)
    recs = list(records)
    # every ATTITUDE of 2.00-2.09 twice
    recs = [x for ts, m in recs for x in ([(ts, m)] * (2 if m.get_type() == "ATTITUDE" and 2.0 <= _t(ts) < 2.095
                                                          else 1))]
    # the samples at 3.00 and 3.01 swapped
    a = [i for i, (ts, _) in enumerate(recs) if abs(_t(ts) - 3.0) < 1e-6]
    b = [i for i, (ts, _) in enumerate(recs) if abs(_t(ts) - 3.01) < 1e-6]
    recs = recs[:a[0]] + [recs[i] for i in b] + [recs[i] for i in a] + recs[b[-1] + 1:]
    # the AOA_SSA of 5.00 arrives after 5.10 (beyond the 5-sample reorder window)
    i = next(i for i, (ts, m) in enumerate(recs) if m.get_type() == "AOA_SSA" and abs(_t(ts) - 5.0) < 1e-6)
    late = recs.pop(i)
    j = next(j for j, (ts, _) in enumerate(recs) if _t(ts) > 5.1)
    recs.insert(j, late)
    mon, r = _monitor(recs)
    # reordered: one per timed message of the swapped sample (ATTITUDE, AOA_SSA, GLOBAL_POSITION_INT,
    # HIGHRES_IMU, ACTUATOR_OUTPUT_STATUS)
    assert r["warnings"] == {"duplicate": 10, "reordered": 5, "late": 1, "held": 1}
    assert r["held_parts"] == {"aoa_ssa": 1}
    assert r["messages"] == _accounted(r) == len(recs)
    assert r["isolated"] == clean["isolated"] and r["isolation_time_s"] == clean["isolation_time_s"]
    assert abs(r["detection_time_s"] - clean["detection_time_s"]) <= 0.01 + 1e-9


def test_time_jump_outlier_dropped_and_restart_followed(records, diag100):
    head = [x for x in records if _t(x[0]) < 1.0]
    # one ATTITUDE stamped 1000 s later: dropped, nothing else disturbed
    ts, m = next(x for x in head[300:] if x[1].get_type() == "ATTITUDE")
    mav = mavlink2.MAVLink(None, 1, 1)
    bad = mav.attitude_encode(m.time_boot_ms + 1_000_000, m.roll, m.pitch, m.yaw, m.rollspeed, m.pitchspeed,
                              m.yawspeed).pack(mav)
    mon = TelemetryMonitor(diagnosis=diag100, warnings=WarningLog(stream=None))
    mon.feed_tlog(_tlog(head[:300]) + record(ts, bad) + _tlog(head[300:]))
    r = mon.finish()
    assert r["warnings"] == {"time_jump": 1} and r["frames_processed"] == 100
    # the first second again after it (a reboot): the diagnosis restarts, both passes processed
    mon = TelemetryMonitor(diagnosis=diag100, warnings=WarningLog(stream=None))
    mon.feed_tlog(_tlog([x for x in records if 5.0 <= _t(x[0]) < 5.5] + head))
    r = mon.finish()
    assert r["warnings"] == {"restart": 1} and r["frames_processed"] == 150
    assert r["first_t_s"] == 5.0 and r["last_t_s"] == pytest.approx(0.99)


def test_live_udp_input(records):
    head = [m for ts, m in records if _t(ts) < 2.0]
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()

    def send():
        time.sleep(0.3)
        out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for i, m in enumerate(head):
            out.sendto(m.get_msgbuf(), ("127.0.0.1", port))
            if i % 30 == 29:  # about 3000 datagrams/s: well within the receive buffer
                time.sleep(0.01)
        out.close()

    th = threading.Thread(target=send)
    th.start()
    mon = TelemetryMonitor(load_linear_model(TRIM), warnings=WarningLog(stream=None))
    r = run_udp(mon, "127.0.0.1", port, timeout_s=1.0)
    th.join()
    assert r["messages"] == len(head) and r["frames_processed"] == 200 and r["warnings"] == {}
    ref, _ = _monitor([x for x in records if _t(x[0]) < 2.0])
    assert_array_equal(np.array(mon.history["u_hat"]), np.array(ref.history["u_hat"]))


def test_monitor_cli_bad_options(flight, tmp_path, capsys):
    _, d = flight
    existing = tmp_path / "there.tlog"
    existing.write_bytes(b"keep")
    bad = [(["--telemetry", str(tmp_path / "missing.tlog")], r"--telemetry: .* is neither an existing \.tlog file"),
           (["--telemetry", "udpin:127.0.0.1:x"], r"--telemetry: port must be an integer"),
           (["--telemetry", str(d / "t100.tlog"), "--rate-hz", "0"], r"--rate-hz: expected a positive rate"),
           (["--telemetry", str(d / "t100.tlog"), "--hold-s", "-1"], r"--hold-s: expected a positive number"),
           (["--telemetry", str(d / "t100.tlog"), "--trim", str(tmp_path / "no.json")], r"trim file .* does not exist"),
           (["--telemetry", str(d / "t100.tlog"), "--tlog", str(existing)], r"--tlog: .* exists; give a new file"),
           (["--telemetry", str(d / "t100.tlog"), "--mavlink", "udpout:127.0.0.1"], r"--mavlink: expected udpout")]
    for args, msg in bad:
        assert main(["monitor", *args]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and re.search(msg, err[0]), err
    assert existing.read_bytes() == b"keep"


# ---- fuzzing ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def snippet(records):
    """The first 0.3 s of telemetry: its records and .tlog bytes."""
    head = [x for x in records if _t(x[0]) < 0.3]
    return head, _tlog(head)


@FUZZ
@given(data=st.binary(max_size=3000))
def test_fuzz_random_bytes(diag100, data):
    for feed in ("feed_tlog", "feed_datagram"):
        mon = TelemetryMonitor(diagnosis=diag100, warnings=WarningLog(stream=None))
        getattr(mon, feed)(data)
        r = mon.finish()
        s = mon.tlog_stats
        assert s.bytes_in_records + s.bytes_skipped == len(data)  # every byte accounted for
        assert (s.bytes_skipped > 0) == (r["warnings"].get("malformed", 0) + r["warnings"].get("truncated", 0) > 0)
        assert r["messages"] == _accounted(r)


@FUZZ
@given(st.data())
def test_fuzz_truncated_and_corrupted_tlog(diag100, snippet, data):
    head, raw = snippet
    cut = data.draw(st.integers(0, len(raw)), label="cut")
    flips = data.draw(st.lists(st.tuples(st.integers(0, max(cut - 1, 0)), st.integers(1, 255)), max_size=8),
                      label="flips")
    buf = bytearray(raw[:cut])
    for pos, x in flips:
        if pos < len(buf):
            buf[pos] ^= x
    mon = TelemetryMonitor(diagnosis=diag100, warnings=WarningLog(stream=None))
    mon.feed_tlog(bytes(buf))
    r = mon.finish()
    s = mon.tlog_stats
    assert s.bytes_in_records + s.bytes_skipped == len(buf)
    assert r["messages"] == _accounted(r) == s.records
    ends = np.cumsum([8 + len(m.get_msgbuf()) for _, m in head])
    complete = int(np.searchsorted(ends, cut, side="right"))
    if not flips:
        assert s.records == complete and s.truncated == int(cut not in set(ends) and cut > 0)
        assert s.malformed == 0
    else:
        assert s.records <= complete + 1


@FUZZ
@given(st.data())
def test_fuzz_shuffled_and_missing_messages(diag100, snippet, data):
    msgs = [m for _, m in snippet[0]]
    n = len(msgs)
    keep = data.draw(st.lists(st.booleans(), min_size=n, max_size=n), label="keep")
    shuffle = data.draw(st.booleans(), label="shuffle")
    order = data.draw(st.permutations(range(n)), label="order") if shuffle else range(n)
    mon = TelemetryMonitor(diagnosis=diag100, warnings=WarningLog(stream=None))
    for i in order:
        if keep[i]:
            mon.feed_datagram(msgs[i].get_msgbuf(), arrival_s=None)
    r = mon.finish()
    assert r["messages"] == sum(keep) == _accounted(r)
    if not shuffle:
        assert r["warnings"].get("reordered", 0) == 0
    assert r["frames_processed"] == len(mon.history["u_hat"])
    assert np.all(np.isfinite(np.reshape(mon.history["u_hat"], (-1, 6))))


@FUZZ
@given(st.data())
def test_fuzz_samples_displaced_within_the_reorder_window(diag100, snippet, data):
    """Whole samples arriving up to 4 samples out of place: the same diagnosis as in order."""
    groups = {}
    k = 0  # the HEARTBEAT before the first sample goes with it
    for _, m in snippet[0]:
        dec = decode_part(m)
        if dec is not None and dec[1] is not None:
            k = round(dec[1] * 100)
        groups.setdefault(k, []).append(m)
    keys = sorted(groups)
    offs = data.draw(st.lists(st.floats(0, 4.0), min_size=len(keys), max_size=len(keys)), label="offsets")
    order = [k for _, k in sorted(zip([k + o for k, o in zip(keys, offs)], keys))]

    def run(ks):
        mon = TelemetryMonitor(diagnosis=diag100, warnings=WarningLog(stream=None))
        for k in ks:
            for m in groups[k]:
                mon.feed_datagram(m.get_msgbuf())
        return mon, mon.finish()

    ref, r0 = run(keys)
    mon, r = run(order)
    assert r["frames_processed"] == r0["frames_processed"] == len(keys)
    assert set(r["warnings"]) <= {"reordered"} and r["messages_used"] == r0["messages_used"]
    assert_array_equal(np.array(mon.history["u_hat"]), np.array(ref.history["u_hat"]))
