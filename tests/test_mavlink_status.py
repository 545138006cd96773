"""The MAVLink status stream of a flight: a real pymavlink udpin receiver, the .tlog, unreachable ports, the CLI."""

from __future__ import annotations

import collections
import json
import re
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pymavlink import mavutil

from uav_fdi.aircraft.params import ACTUATOR_NAMES
from uav_fdi.cli import main
from uav_fdi.mavlink.flight import fly_with_mavlink
from uav_fdi.mavlink.link import mavlink2
from uav_fdi.mavlink.pacing import RealtimePacer
from uav_fdi.mavlink.status import MASK_DETECTED, MASK_ISOLATED_SHIFT, MASK_NAME, RESIDUAL_NAMES, fault_mask
from uav_fdi.runtime.loop import fly
from uav_fdi.runtime.scenario import parse_scenario

SYSID = 7
STATUS_HZ, HEARTBEAT_HZ = 20.0, 2.0
DURATION_S = 10.0


def faulted_doc(duration_s=DURATION_S):
    """10 s, light turbulence, sensor noise; the right elevator sticks at 8 deg at 8.5 s (the logic arms at 8 s)."""
    return {"name": "mav-elevator", "backend": "builtin", "duration_s": duration_s, "seed": 3,
            "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0},
            "environment": {"turbulence": "light", "sensor_noise": True},
            "fault": [{"actuator": "elevator_right", "type": "stuck_at", "t_s": 8.5, "value_deg": 8.0}]}


class Receiver:
    """A pymavlink udpin listener on a free loopback port, reading in a thread."""

    def __init__(self):
        self.conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", dialect="ardupilotmega")
        self.conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)  # room for bursts under load
        self.port = self.conn.port.getsockname()[1]
        self.msgs = []
        self._stop = threading.Event()
        self._last = time.monotonic()
        self._th = threading.Thread(target=self._run, daemon=True)
        self._th.start()

    def _run(self):
        while not self._stop.is_set():
            m = self.conn.recv_match(blocking=True, timeout=0.1)
            if m is not None:
                self.msgs.append(m)
                self._last = time.monotonic()

    def stop(self, quiet_s=0.5, max_s=10.0):
        t0 = time.monotonic()
        while time.monotonic() - self._last < quiet_s and time.monotonic() - t0 < max_s:
            time.sleep(0.05)
        self._stop.set()
        self._th.join()
        self.conn.close()


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    rx = Receiver()
    log_dir = tmp_path_factory.mktemp("status")
    res = fly_with_mavlink(parse_scenario(faulted_doc()), log_dir=log_dir, mavlink=f"udpout:127.0.0.1:{rx.port}",
                           sysid=SYSID, status_rate_hz=STATUS_HZ, heartbeat_hz=HEARTBEAT_HZ, epoch_s=1.7e9)
    rx.stop()
    return res, rx


def _counts(msgs):
    c = collections.Counter(m.get_type() for m in msgs)
    c.update(f"NVF:{m.name}" for m in msgs if m.get_type() == "NAMED_VALUE_FLOAT")
    return c


def test_receiver_gets_every_message_type_at_its_rate(live):
    res, rx = live
    assert res.summary["isolated"] == "elevator_right"
    c = _counts(rx.msgs)
    expected_hz = {"HEARTBEAT": HEARTBEAT_HZ, "ACTUATOR_OUTPUT_STATUS": STATUS_HZ, "NAMED_VALUE_INT": STATUS_HZ,
                   **{f"NVF:{n}": STATUS_HZ for n in RESIDUAL_NAMES.values()}}
    for kind, hz in expected_hz.items():
        assert abs(c[kind] / DURATION_S - hz) <= 0.1 * hz, (kind, c[kind])
    # rates also from the message timestamps (simulated time)
    for kind in ("ACTUATOR_OUTPUT_STATUS", "NAMED_VALUE_INT"):
        ts = np.array([m.time_usec * 1e-6 if kind == "ACTUATOR_OUTPUT_STATUS" else m.time_boot_ms * 1e-3
                       for m in rx.msgs if m.get_type() == kind])
        assert_allclose(np.diff(ts), 1.0 / STATUS_HZ, atol=1e-6)
        assert ts[0] == 0.0
    # no malformed frames, nothing lost on loopback: one component, consecutive sequence numbers
    assert rx.conn.mav.total_receive_errors == 0 and c["BAD_DATA"] == 0
    assert {(m.get_srcSystem(), m.get_srcComponent()) for m in rx.msgs} == {(SYSID, 191)}
    seq = np.array([m.get_seq() for m in rx.msgs])
    assert np.all(np.diff(seq) % 256 == 1)
    assert len(rx.msgs) == res.summary["mavlink_status"]["messages"] == res.summary["mavlink_status"]["datagrams_sent"]
    hb = [m for m in rx.msgs if m.get_type() == "HEARTBEAT"]
    assert {m.type for m in hb} == {mavlink2.MAV_TYPE_ONBOARD_CONTROLLER}
    assert {m.autopilot for m in hb} == {mavlink2.MAV_AUTOPILOT_INVALID}
    assert hb[-1].system_status == mavlink2.MAV_STATE_CRITICAL and hb[0].system_status == mavlink2.MAV_STATE_ACTIVE


def test_statustext_names_the_isolated_actuator(live):
    """A mirrored-pair fault seen by a real listener: no STATUSTEXT names a wrong single actuator."""
    res, rx = live
    texts = [(m.severity, m.text) for m in rx.msgs if m.get_type() == "STATUSTEXT"]
    t_det, t_iso = res.summary["detection_time_s"], res.summary["isolation_time_s"]
    probes = res.summary["probes"]
    assert len(texts) == 2 + 2 * len(probes)
    # the isolation, whether a probe named it or the passive tests did first (the probe then ends "ended" after it)
    assert (mavlink2.MAV_SEVERITY_CRITICAL, f"FDI elevator_right fault isolated t={t_iso:.2f}s") in texts
    det = [t for sev, t in texts if t.startswith("FDI fault detected")]
    assert det == [t for t in det if t.startswith(f"FDI fault detected t={t_det:.2f}s")] and len(det) == 1
    for p in probes:  # each probe announced at its start and at its verdict
        assert any(t.startswith(f"FDI probe t={p['start_s']:.2f}s elev_r|elev_l") for _, t in texts)
        assert p["verdict"] in ("elevator_right", "ended")  # never the other half
        assert any(t == f"FDI probe verdict t={p['end_s']:.2f}s {p['verdict']}" for _, t in texts)
    others = [n for n in ACTUATOR_NAMES if n != "elevator_right"]
    assert not any(n in t for _, t in texts for n in others), texts
    assert all(len(t) <= 50 for _, t in texts)


def test_stream_carries_the_flights_estimates_residuals_and_mask(live):
    res, rx = live
    k_of = {round(t * 1e6): k for k, t in enumerate(res.t)}
    aos = [m for m in rx.msgs if m.get_type() == "ACTUATOR_OUTPUT_STATUS"]
    ks = [k_of[m.time_usec] for m in aos]
    assert_allclose([m.actuator[:6] for m in aos], res.u_hat[ks], rtol=1e-6, atol=1e-7)  # float32
    for a, name in RESIDUAL_NAMES.items():
        nv = [m for m in rx.msgs if m.get_type() == "NAMED_VALUE_FLOAT" and m.name == name]
        kk = [k_of[m.time_boot_ms * 1000] for m in nv]
        assert_allclose([m.value for m in nv], res.residual[kk, ACTUATOR_NAMES.index(a)], rtol=1e-6, atol=1e-9)
    masks = [(m.time_boot_ms * 1e-3, m.value) for m in rx.msgs if m.get_type() == "NAMED_VALUE_INT"]
    assert {m.name for m in rx.msgs if m.get_type() == "NAMED_VALUE_INT"} == {MASK_NAME}
    iso_bit = 1 << (MASK_ISOLATED_SHIFT + ACTUATOR_NAMES.index("elevator_right"))
    for t, v in masks:
        k = k_of[round(t * 1e6)]
        assert v & 0x3F == sum(1 << i for i in range(6) if res.mu[k, i])
        assert bool(v & MASK_DETECTED) == (t >= res.summary["detection_time_s"] - 1e-9)
        assert bool(v & iso_bit) == (t >= res.summary["isolation_time_s"] - 1e-9)


def test_tlog_rereads_with_the_same_counts(live):
    res, rx = live
    path = res.summary["tlog"]
    assert path == str(res.log_path.with_suffix(".tlog"))  # beside the .npz, same stem
    log = mavutil.mavlink_connection(path, dialect="ardupilotmega")
    msgs = []
    while (m := log.recv_match()) is not None:
        msgs.append(m)
    log.close()
    assert _counts(msgs) == _counts(rx.msgs)
    assert log.mav.total_receive_errors == 0
    # record stamps: epoch + simulated time
    for m in msgs:
        if m.get_type() == "NAMED_VALUE_INT":
            assert abs(m._timestamp - 1.7e9 - m.time_boot_ms * 1e-3) < 1e-5
    out = subprocess.run([sys.executable, "-m", "pymavlink.tools.mavlogdump", "--types", "STATUSTEXT", path],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0
    assert "FDI elevator_right fault isolated" in out.stdout
    assert out.stdout.count("STATUSTEXT") == 2 + 2 * len(res.summary["probes"])
    # the JSON summary written with the log holds the stream's counts
    written = json.loads(res.summary_path.read_text())
    assert written["mavlink_status"]["sent"] == dict(collections.Counter(m.get_type() for m in msgs))


def _closed_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def test_unreachable_port_never_blocks_the_flight_and_drops_are_counted(tmp_path):
    doc = faulted_doc(2.0)
    doc["fault"] = []
    res = fly_with_mavlink(parse_scenario(doc), log_dir=tmp_path, mavlink=f"udpout:127.0.0.1:{_closed_port()}",
                           telemetry=f"udpout:127.0.0.1:{_closed_port()}")
    assert res.summary["aborted"] is None and len(res.t) == 200
    for key in ("mavlink_status", "mavlink_telemetry"):
        r = res.summary[key]
        assert r["datagrams_sent"] + r["datagrams_dropped"] == r["messages"]
        assert r["datagrams_dropped"] > 0 and set(r["drop_reasons"]) == {"ECONNREFUSED"}
        assert r["tlog_records"] == r["messages"]  # the .tlog keeps everything
    log = mavutil.mavlink_connection(res.summary["tlog"])
    n = 0
    while log.recv_match() is not None:
        n += 1
    log.close()
    assert n == res.summary["mavlink_status"]["messages"]


def test_fly_cli_mavlink_options(tmp_path, capsys):
    sc = tmp_path / "s.toml"
    sc.write_text('name = "cli"\nduration_s = 1.0\n[trim]\nairspeed_mps = 25.0\naltitude_m = 100.0\n')
    logs = tmp_path / "logs"
    assert main(["fly", str(sc), "--log-dir", str(logs), "--mavlink", "none", "--telemetry", "none",
                 "--telemetry-rate-hz", "50", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    stem = s["log"][:-4]
    assert s["tlog"] == stem + ".tlog" and s["telemetry_tlog"] == stem + "-telemetry.tlog"
    assert s["mavlink_telemetry"]["sent"]["ATTITUDE"] == 50 and s["mavlink_status"]["sent"]["HEARTBEAT"] == 1
    assert sorted(p.name for p in logs.iterdir()) == sorted(
        p.split("/")[-1] for p in (s["log"], s["summary_file"], s["tlog"], s["telemetry_tlog"]))
    bad = [(["--mavlink", "udpout:127.0.0.1"], r"--mavlink: expected udpout:HOST:PORT"),
           (["--mavlink", "tcp:127.0.0.1:5760"], r"--mavlink: expected udpout:HOST:PORT"),
           (["--telemetry", "udpout:127.0.0.1:99999"], r"--telemetry: port must be an integer 1\.\.65535"),
           (["--mavlink", "none", "--status-rate-hz", "500"], r"--status-rate-hz: 500 Hz is above the flight's loop"),
           (["--mavlink", "none", "--heartbeat-hz", "0"], r"--heartbeat-hz: expected a positive rate"),
           (["--mavlink", "none", "--sysid", "300"], r"--sysid: must be 1\.\.255"),
           (["--realtime", "--speed", "-1"], r"--speed: expected a positive number")]
    before = sorted(logs.iterdir())
    for extra, msg in bad:
        assert main(["fly", str(sc), "--log-dir", str(logs), *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: ")
        assert re.search(msg, err[0]), err[0]
    assert sorted(logs.iterdir()) == before  # nothing written, nothing lost


def test_realtime_pacer_holds_the_wall_clock():
    p = RealtimePacer(speed=2.0)
    w0 = time.perf_counter()
    res = fly(parse_scenario({"name": "rt", "duration_s": 1.0, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}}),
              write_log=False, hooks=[p])
    assert time.perf_counter() - w0 >= (1.0 - 0.01) / 2.0
    assert res.summary["realtime"]["speed"] == 2.0
    with pytest.raises(ValueError, match="speed must be a positive number"):
        RealtimePacer(0.0)


def test_mask_and_names_fit_mavlink():
    assert all(len(n) <= 10 for n in RESIDUAL_NAMES.values()) and len(MASK_NAME) <= 10
    assert len(set(RESIDUAL_NAMES.values())) == 6 and set(RESIDUAL_NAMES) == set(ACTUATOR_NAMES)
    m = fault_mask([1, 0, 0, 1, 0, 0], "rudder", True, suspended=True)
    assert m == 0b1001 | (1 << (MASK_ISOLATED_SHIFT + 5)) | MASK_DETECTED | (1 << 17)
    assert fault_mask(None, None, False) == 0


def test_a_held_ambiguity_set_is_reported_once_in_short_names():
    from uav_fdi.mavlink.status import StatusStream

    s = StatusStream(ambiguity_hold_s=0.5)
    pair = ("elevator_right", "elevator_left")
    z, mu = np.zeros(6), np.zeros(6, int)
    for k in range(100):  # a 0.3 s ambiguity (the way to most isolations) is not reported
        t = k * 0.01
        cands = pair if 20 <= k < 50 else ()
        s.update(t, z, z, mu, 0.2 if k >= 20 else None, None, None, candidates=cands)
    for k in range(100, 300):  # held from t = 1.00 s: one WARNING at 1.50 s, not repeated
        s.update(k * 0.01, z, z, mu, 0.2, None, None, candidates=pair)
    for k in range(300, 320):  # then isolated: the set of one is no ambiguity
        s.update(k * 0.01, z, z, mu, 0.2, "elevator_left", 3.0, candidates=("elevator_left",))
    texts = [(round(t, 2), sev, txt) for t, sev, txt in s.events]
    # the detection names the candidate set, never one actuator before it is isolated
    assert texts == [(0.2, mavlink2.MAV_SEVERITY_WARNING, "FDI fault detected t=0.20s elev_r|elev_l"),
                     (1.5, mavlink2.MAV_SEVERITY_WARNING, "FDI ambiguous t=1.00s elev_r|elev_l"),
                     (3.0, mavlink2.MAV_SEVERITY_CRITICAL, "FDI elevator_left fault isolated t=3.00s")]
    from uav_fdi.mavlink.status import _ambiguity_text

    assert _ambiguity_text(1000.0, ACTUATOR_NAMES) == "FDI ambiguous t=1000.00s thr|ail_r|ail_l|elev_r+2"
