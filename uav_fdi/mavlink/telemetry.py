"""What the simulated aircraft's autopilot publishes, and how the monitor reads it back.

Component ``MAV_COMP_ID_AUTOPILOT1`` (1) of system ``sysid``, MAVLink 2.  Per
telemetry sample (default: every loop step, 100 Hz), in this order:

=========================  ==============================================================
ATTITUDE                   roll, pitch (measured phi, theta, rad), yaw (true heading),
                           rollspeed, pitchspeed, yawspeed (measured p, q, r, rad/s)
VFR_HUD                    airspeed (measured V, m/s); groundspeed, heading, climb from
                           the true state (air-relative); throttle %; alt (measured, m)
AOA_SSA                    AOA, SSA: measured alpha, beta in degrees (ardupilotmega)
GLOBAL_POSITION_INT        alt = relative_alt: measured height -Z in mm; lat/lon from the
                           true north/east offsets from :data:`HOME_DEG`; vx vy vz cm/s
SCALED_IMU                 gyros: measured p, q, r (mrad/s); accelerometers: the measured
                           specific force (mG); no magnetometer (0)
HIGHRES_IMU                xacc, yacc, zacc: the measured specific force (m/s^2, float;
                           the throttle's parity channel), gyros as SCALED_IMU (rad/s)
ACTUATOR_OUTPUT_STATUS     actuator[0:6]: the saturated command u_bar (throttle 0..1,
                           surfaces rad) as floats, no PWM quantisation; active = 0x3f
=========================  ==============================================================

and SERVO_OUTPUT_RAW (PWM of the same commands, for ground-station display:
throttle 1000-2000 us, surfaces 1500 +- 500 us over each surface's largest
deflection) at 10 Hz, HEARTBEAT (MAV_TYPE_FIXED_WING, MAV_AUTOPILOT_GENERIC)
at 1 Hz.  Timestamps (``time_boot_ms``, ``time_usec``) are the simulated
time; VFR_HUD has none: it belongs to the sample of the timed message sent
just before it (ATTITUDE).

:func:`decode_part` and :func:`measurement` turn the messages back into the
loop's measurement vector ``y = [phi, theta, V, alpha, beta, p, q, r, Z]``
and command ``u_bar`` -- to float32 precision, and 1 mm in Z.

Example
-------
>>> from uav_fdi.mavlink.link import mavlink2
>>> mav = mavlink2.MAVLink(None, 1, 1)
>>> part, t, v = decode_part(mav.aoa_ssa_encode(1_500_000, 4.0, -1.0))
>>> part, t, [round(float(a), 5) for a in v]
('aoa_ssa', 1.5, [0.06981, -0.01745])
"""

from __future__ import annotations

import math

import numpy as np

from uav_fdi.mavlink.link import Channel, Every, check_rate, mavlink2, time_boot_ms, time_usec

__all__ = ["TelemetryStream", "decode_part", "measurement", "PARTS", "HOME_DEG", "TELEMETRY_COMPONENT",
           "pwm"]

#: Default home (lat, lon) in degrees for GLOBAL_POSITION_INT; the simulated flight starts there at 0 m MSL.
HOME_DEG = (47.0, 8.0)
TELEMETRY_COMPONENT = mavlink2.MAV_COMP_ID_AUTOPILOT1
#: The parts of one telemetry sample the monitor needs (the first four make y, the last is u_bar).
PARTS = ("attitude", "airspeed", "aoa_ssa", "position", "command", "accel")
_EARTH_RADIUS_M = 6378137.0
_G = 9.80665


def _body_to_ned(phi, theta, psi) -> np.ndarray:
    cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                              math.cos(psi), math.sin(psi))
    return np.array([[ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
                     [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
                     [-st, sf * ct, cf * ct]])


def pwm(u, u_min, u_max) -> list[int]:
    """PWM (us) of a command: throttle 1000..2000, surfaces 1500 +- 500 over the largest deflection.

    Parameters
    ----------
    u : array_like (6,)
        The command (throttle fraction, surfaces rad).
    u_min, u_max : array_like (6,)
        The actuators' limits.
    """
    u, lo, hi = (np.asarray(a, float) for a in (u, u_min, u_max))
    span = np.maximum(np.abs(lo), np.abs(hi))
    out = 1500.0 + 500.0 * u / span
    out[0] = 1000.0 + 1000.0 * u[0]
    return [int(v) for v in np.clip(np.round(out), 800, 2200)]


def _i16(v) -> int:
    return int(np.clip(round(v), -32767, 32767))


class TelemetryStream:
    """Flight hook publishing the simulated autopilot's telemetry (see module docstring).

    Parameters
    ----------
    output : UdpOutput or None
        Where to send; None: only the ``.tlog``.
    tlog : TlogWriter or None
        ``.tlog`` of the stream (the monitor replays it).
    sysid : int
        MAVLink system id (component 1, the autopilot).
    rate_hz : float or None
        Rate of the messages the monitor needs; None: every loop step.
    servo_rate_hz, heartbeat_hz : float
        Rates of SERVO_OUTPUT_RAW and HEARTBEAT.
    home_deg : (float, float)
        Latitude and longitude of the start point.
    """

    def __init__(self, output=None, tlog=None, sysid: int = 1, rate_hz: float | None = None,
                 servo_rate_hz: float = 10.0, heartbeat_hz: float = 1.0, home_deg=HOME_DEG):
        self.rate_hz = None if rate_hz is None else check_rate(rate_hz, "telemetry rate_hz")
        self.servo_rate_hz = check_rate(servo_rate_hz, "servo_rate_hz")
        self.heartbeat_hz = check_rate(heartbeat_hz, "heartbeat_hz")
        self.channel = Channel(sysid, TELEMETRY_COMPONENT, output, tlog)
        self.home_deg = (float(home_deg[0]), float(home_deg[1]))
        self._plant = None

    def on_start(self, flight) -> None:
        loop = 1.0 / flight.dt
        self.rate_hz = loop if self.rate_hz is None else check_rate(self.rate_hz, "telemetry rate_hz", loop)
        check_rate(self.servo_rate_hz, "servo_rate_hz", loop)
        self._every, self._servo, self._hb = Every(self.rate_hz), Every(self.servo_rate_hz), Every(self.heartbeat_hz)
        self._plant = flight.plant
        self._u_min, self._u_max = flight.plant.ac.u_min, flight.plant.ac.u_max

    def on_step(self, s) -> None:
        t, mav, send = s.t, self.channel.mav, self.channel.send
        if self._hb.due(t):
            send(mav.heartbeat_encode(mavlink2.MAV_TYPE_FIXED_WING, mavlink2.MAV_AUTOPILOT_GENERIC,
                                      mavlink2.MAV_MODE_FLAG_SAFETY_ARMED | mavlink2.MAV_MODE_FLAG_AUTO_ENABLED,
                                      0, mavlink2.MAV_STATE_ACTIVE), t)
        servo = self._servo.due(t)
        if not self._every.due(t):
            if servo:
                self._send_servo(t, s.u_bar)
            return
        ms, us = time_boot_ms(t), time_usec(t)
        y, u = s.x_meas, s.u_bar
        full = np.asarray(self._plant.full_state(), float)
        phi, theta, V, alpha, beta = full[:5]
        psi, north, east = full[9:12]
        v_body = V * np.array([math.cos(alpha) * math.cos(beta), math.sin(beta), math.sin(alpha) * math.cos(beta)])
        v_ned = _body_to_ned(phi, theta, psi) @ v_body
        heading_deg = math.degrees(psi) % 360.0
        h = -float(y[8])
        send(mav.attitude_encode(ms, float(y[0]), float(y[1]), math.remainder(psi, 2 * math.pi),
                                 float(y[5]), float(y[6]), float(y[7])), t)
        send(mav.vfr_hud_encode(float(y[2]), float(math.hypot(v_ned[0], v_ned[1])), int(heading_deg) % 360,
                                int(round(100 * float(u[0]))), h, float(-v_ned[2])), t)
        send(mav.aoa_ssa_encode(us, math.degrees(y[3]), math.degrees(y[4])), t)
        lat = self.home_deg[0] + math.degrees(north / _EARTH_RADIUS_M)
        lon = self.home_deg[1] + math.degrees(east / (_EARTH_RADIUS_M * math.cos(math.radians(self.home_deg[0]))))
        alt_mm = int(round(h * 1000.0))
        send(mav.global_position_int_encode(ms, int(round(lat * 1e7)), int(round(lon * 1e7)), alt_mm, alt_mm,
                                            _i16(100 * v_ned[0]), _i16(100 * v_ned[1]), _i16(100 * v_ned[2]),
                                            int(round(heading_deg * 100)) % 36000), t)
        acc = np.asarray(s.accel_meas, float)
        f = acc / _G * 1000.0
        send(mav.scaled_imu_encode(ms, _i16(f[0]), _i16(f[1]), _i16(f[2]), _i16(1000 * y[5]), _i16(1000 * y[6]),
                                   _i16(1000 * y[7]), 0, 0, 0), t)
        send(mav.highres_imu_encode(us, float(acc[0]), float(acc[1]), float(acc[2]), float(y[5]), float(y[6]),
                                    float(y[7]), 0.0, 0.0, 0.0, 0.0, 0.0, h, 0.0, 0b111111), t)
        send(mav.actuator_output_status_encode(us, 0x3F, [float(v) for v in u] + [0.0] * 26), t)
        if servo:
            self._send_servo(t, u)

    def _send_servo(self, t, u) -> None:
        mav = self.channel.mav
        self.channel.send(mav.servo_output_raw_encode(time_usec(t) % (1 << 32), 0,
                                                      *pwm(u, self._u_min, self._u_max), 0, 0), t)

    def on_finish(self, res) -> None:
        self.close()
        res.summary["mavlink_telemetry"] = self.report()

    def close(self) -> None:
        self.channel.close()

    def report(self) -> dict:
        out = self.channel.report()
        out["rate_hz"] = self.rate_hz
        return out


def decode_part(msg):
    """``(part, t_s or None, values)`` of a telemetry message, None for other messages.

    ``values`` in SI (rad, rad/s, m/s, m; commands as sent).  VFR_HUD has no
    timestamp (``t_s`` None).

    Parameters
    ----------
    msg : MAVLink message
        A decoded message.
    """
    kind = msg.get_type()
    if kind == "ATTITUDE":
        return "attitude", msg.time_boot_ms * 1e-3, np.array([msg.roll, msg.pitch, msg.rollspeed, msg.pitchspeed,
                                                               msg.yawspeed])
    if kind == "VFR_HUD":
        return "airspeed", None, np.array([msg.airspeed])
    if kind == "AOA_SSA":
        return "aoa_ssa", msg.time_usec * 1e-6, np.radians([msg.AOA, msg.SSA])
    if kind == "GLOBAL_POSITION_INT":
        return "position", msg.time_boot_ms * 1e-3, np.array([-msg.alt * 1e-3])
    if kind == "ACTUATOR_OUTPUT_STATUS":
        return "command", msg.time_usec * 1e-6, np.array(msg.actuator[:6], float)
    if kind == "HIGHRES_IMU":
        return "accel", msg.time_usec * 1e-6, np.array([msg.xacc, msg.yacc, msg.zacc], float)
    return None


def measurement(parts: dict) -> np.ndarray:
    """The loop's measurement vector ``[phi, theta, V, alpha, beta, p, q, r, Z]`` from decoded parts.

    Parameters
    ----------
    parts : dict
        The latest decoded parts, by part name (:func:`decode_part`).
    """
    a, v, ab, z = parts["attitude"], parts["airspeed"], parts["aoa_ssa"], parts["position"]
    return np.array([a[0], a[1], v[0], ab[0], ab[1], a[2], a[3], a[4], z[0]], float)
