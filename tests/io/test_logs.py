"""Flight-log reader: format detection, bad input, MAVLink conventions, real third-party logs."""

from __future__ import annotations

import math
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest

from fwctl.errors import LogError
from fwctl.io.log_types import FlightLog, LogWarning, Series
from fwctl.io.logs import read_log
from fwctl.io.ulog_writer import write_ulog
from fwctl.model.rotation import euler_to_quat


def _ulog_topics(n: int = 500):
    t = 1_000_000 + np.arange(n, dtype=np.uint64) * 4_000
    return {
        "vehicle_attitude": {"timestamp": t, "q": np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))},
        "vehicle_angular_velocity": {"timestamp": t, "xyz": np.column_stack(
            [np.sin(np.arange(n) * 0.01), np.zeros(n), np.zeros(n)])},
        "vehicle_status": {"timestamp": t[:1], "vehicle_type": np.array([2], np.uint8),
                           "is_vtol": np.array([True])},
    }


# --- bad input -----------------------------------------------------------------------------------
def test_missing_file(tmp_path):
    path = tmp_path / "nope.ulg"
    with pytest.raises(LogError, match="not found") as info:
        read_log(path)
    assert str(path) in str(info.value)


def test_empty_file(tmp_path):
    path = tmp_path / "empty.tlog"
    path.write_bytes(b"")
    with pytest.raises(LogError, match="empty") as info:
        read_log(path)
    assert info.value.path == str(path)


def test_random_bytes_are_unknown_format(tmp_path):
    path = tmp_path / "noise.bin"
    path.write_bytes(np.random.default_rng(0).integers(0, 256, 20_000, dtype=np.uint8).tobytes())
    with pytest.raises(LogError, match="unknown log format"):
        read_log(path)


def test_directory_is_refused(tmp_path):
    with pytest.raises(LogError, match="not a regular file"):
        read_log(tmp_path)


def test_format_detected_from_content_not_extension(tmp_path):
    path = tmp_path / "misnamed.tlog"
    write_ulog(path, _ulog_topics())
    log = read_log(path)
    assert log.format == "ulog"
    assert log.vehicle_type == "vtol"


def test_truncated_ulog_yields_partial_data_with_warning(tmp_path):
    full = tmp_path / "full.ulg"
    write_ulog(full, _ulog_topics())
    whole = read_log(full)
    data = full.read_bytes()
    cut = tmp_path / "cut.ulg"
    cut.write_bytes(data[: int(len(data) * 0.6) + 3])  # ends inside a message
    with pytest.warns(LogWarning, match="truncated"):
        part = read_log(cut)
    assert any("truncated" in w for w in part.warnings)
    n_full, n_part = len(whole.series["attitude"]), len(part.series["attitude"])
    assert 0.3 * n_full < n_part < 0.8 * n_full
    np.testing.assert_array_equal(part.series["rates"].values,
                                  whole.series["rates"].values[: len(part.series["rates"])])


def test_ulog_with_header_only_is_refused(tmp_path):
    full = tmp_path / "full.ulg"
    write_ulog(full, _ulog_topics())
    stub = tmp_path / "stub.ulg"
    stub.write_bytes(full.read_bytes()[:40])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        with pytest.raises(LogError, match="no flight data") as info:
            read_log(stub)
    assert str(stub) in str(info.value)


# --- FlightLog.require and Series --------------------------------------------------------------
def test_require_names_every_missing_series_and_what_is_present():
    log = FlightLog(path="/x/flight.ulg", format="ulog", vehicle_type="multicopter",
                    series={"attitude": Series(np.arange(3.0), np.ones((3, 4)),
                                               ("qw", "qx", "qy", "qz"))})
    log.require("attitude")  # present: no error
    with pytest.raises(LogError) as info:
        log.require("attitude", "airspeed", "servos")
    msg = str(info.value)
    assert msg.startswith("/x/flight.ulg:")
    assert "airspeed (airspeed_validated, airspeed)" in msg
    assert "servos (actuator_servos)" in msg
    assert "it has: attitude" in msg
    assert "\n" not in msg


def test_non_monotonic_timestamps_are_dropped_with_warning(tmp_path):
    topics = _ulog_topics(50)
    t = topics["vehicle_attitude"]["timestamp"].copy()
    t[20] = t[10]  # a step back in time
    topics["vehicle_attitude"]["timestamp"] = t
    path = tmp_path / "jumpy.ulg"
    write_ulog(path, topics)
    with pytest.warns(LogWarning, match="not increasing"):
        log = read_log(path)
    s = log.series["attitude"]
    assert len(s) == 49
    assert np.all(np.diff(s.t_s) > 0)


# --- MAVLink: a synthetic tlog ---------------------------------------------------------------------
def _write_tlog(path: Path, *, wind_from_deg: float, wind_speed: float, garbage: bool = False,
                aspd_error_cm_s: float | None = None, press_hpa: float | None = None):
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    t_unix_us = 1_700_000_000_000_000
    out = bytearray()
    for k in range(40):  # 10 Hz, 4 s
        boot_ms = 60_000 + 100 * k
        stamp = t_unix_us + boot_ms * 1000 + 250_000  # 0.25 s link delay
        msgs = [
            mavlink2.MAVLink_heartbeat_message(1, 3, 129, 10, 4, 3),  # fixed wing, ArduPilot, AUTO
            mavlink2.MAVLink_attitude_message(boot_ms, 0.1, -0.05, math.pi / 2, 0.01, 0.02, 0.03),
            mavlink2.MAVLink_vfr_hud_message(20.0, 21.0, 90, 50, 100.0, 0.0),
            mavlink2.MAVLink_wind_message(wind_from_deg, wind_speed, 0.5),
        ]
        if aspd_error_cm_s is not None:  # ArduPlane's target − measured, cm/s
            msgs.append(mavlink2.MAVLink_nav_controller_output_message(0.0, 0.0, 90, 90, 100, 0.0,
                                                                       aspd_error_cm_s, 0.0))
            msgs.append(mavlink2.MAVLink_local_position_ned_message(boot_ms, 0.0, 2.1 * k, -100.0, 0.0, 21.0, 0.0))
        if press_hpa is not None:
            msgs.append(mavlink2.MAVLink_scaled_pressure_message(boot_ms, press_hpa, 0.0, 2000))
        for i, msg in enumerate(msgs):
            out += struct.pack(">Q", stamp + i) + msg.pack(mav)
        if garbage and k == 20:
            out += struct.pack(">Q", stamp + 10) + b"\xfd\x09\x00\x00" + b"\x55" * 40
    path.write_bytes(bytes(out))


def test_mavlink_wind_direction_is_converted_to_ned_towards(tmp_path):
    path = tmp_path / "wind.tlog"
    _write_tlog(path, wind_from_deg=0.0, wind_speed=5.0)  # wind FROM north at 5 m/s
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        log = read_log(path)
    assert log.format == "tlog"
    assert log.vehicle_type == "fixed_wing"
    wind = log.series["wind"]
    np.testing.assert_allclose(wind.column("wn_m_s"), -5.0, atol=1e-6)
    np.testing.assert_allclose(wind.column("we_m_s"), 0.0, atol=1e-6)
    np.testing.assert_allclose(wind.column("wd_m_s"), 0.5, atol=1e-6)


def test_mavlink_wind_from_east_blows_west(tmp_path):
    path = tmp_path / "wind_e.tlog"
    _write_tlog(path, wind_from_deg=90.0, wind_speed=4.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        wind = read_log(path).series["wind"]
    np.testing.assert_allclose(wind.column("wn_m_s"), 0.0, atol=1e-6)
    np.testing.assert_allclose(wind.column("we_m_s"), -4.0, atol=1e-6)


def test_tlog_times_follow_the_vehicle_clock_and_survive_garbage(tmp_path):
    path = tmp_path / "garbage.tlog"
    _write_tlog(path, wind_from_deg=0.0, wind_speed=5.0, garbage=True)
    with pytest.warns(LogWarning, match="corrupt MAVLink data"):
        log = read_log(path)
    att = log.series["attitude"]
    assert len(att) == 40
    np.testing.assert_allclose(np.diff(att.t_s), 0.1, atol=1e-9)  # from time_boot_ms
    np.testing.assert_allclose(att.values[0], euler_to_quat(np.array([0.1]), np.array([-0.05]),
                                                            np.array([math.pi / 2]))[0], atol=1e-6)
    np.testing.assert_allclose(log.series["rates"].values[0], [0.01, 0.02, 0.03], atol=1e-7)
    asp = log.series["airspeed"]
    np.testing.assert_allclose(asp.column("indicated_m_s"), 20.0)
    np.testing.assert_allclose(asp.column("true_m_s"), 20.0)  # no pressure: TAS = CAS, warned
    assert any("true airspeed unknown" in w for w in log.warnings)
    assert log.fixed_wing_segments == [(0.0, pytest.approx(log.duration_s))]


def test_ardupilot_airspeed_setpoint_from_the_navigation_error(tmp_path):
    """NAV_CONTROLLER_OUTPUT.aspd_error (ArduPlane: cm/s of equivalent airspeed) becomes a true
    airspeed target with the log's own TAS/CAS ratio; `fwctl score` scores against it."""
    from fwctl.io.log_types import isa_density_from_pressure, RHO0_KG_M3
    from fwctl.io.log_flight import flight_from_log
    from fwctl.score.metrics import compute_metrics

    path = tmp_path / "sp.tlog"
    _write_tlog(path, wind_from_deg=0.0, wind_speed=0.0, aspd_error_cm_s=150.0, press_hpa=900.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        log = read_log(path)
    ratio = math.sqrt(RHO0_KG_M3 / isa_density_from_pressure(np.array([90000.0]))[0])
    sp = log.series["airspeed_setpoint"].column("true_m_s")
    np.testing.assert_allclose(sp, (20.0 + 1.5) * ratio, rtol=1e-6)  # VFR_HUD CAS 20 m/s
    np.testing.assert_allclose(log.series["airspeed"].column("true_m_s"), 20.0 * ratio, rtol=1e-6)
    assert compute_metrics(flight_from_log(log))["airspeed_error_mean_m_s"].value == pytest.approx(1.5 * ratio, rel=1e-5)


def test_px4_tecs_true_airspeed_setpoint(tmp_path):
    topics = _ulog_topics(100)
    t = topics["vehicle_attitude"]["timestamp"]
    topics["tecs_status"] = {"timestamp": t, "true_airspeed_sp": np.linspace(15.0, 18.0, t.size)}
    write_ulog(tmp_path / "tecs.ulg", topics)
    sp = read_log(tmp_path / "tecs.ulg").series["airspeed_setpoint"]
    np.testing.assert_allclose(sp.column("true_m_s"), np.linspace(15.0, 18.0, t.size), rtol=1e-6)


# --- real third-party logs (shared/data/logs, skipped when absent) -------------------------------
REAL_LOGS = ["px4_vtol_ground_small.ulg", "px4_sitl_events.ulg", "px4_quad_corrupt_msgid.ulg",
             "ap_copter_apm2013.tlog", "fw_quadplane_sitl_ap310.tlog", "ap_copter41_matek.bin"]


@pytest.fixture(scope="module")
def quadplane(shared_log):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        return read_log(shared_log("fw_quadplane_sitl_ap310.tlog"))


@pytest.mark.parametrize("name", REAL_LOGS)
def test_real_logs_open(name, shared_log):
    path = shared_log(name)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        log = read_log(path)
    assert log.format == {"ulg": "ulog", "tlog": "tlog", "bin": "dataflash"}[path.suffix[1:]]
    assert {"attitude", "rates", "specific_force"} <= set(log.series)
    for s in log.series.values():
        assert np.all(np.diff(s.t_s) > 0)
        assert s.t_s[0] >= 0
    assert log.duration_s > 5
    issued = [str(w.message) for w in caught if issubclass(w.category, LogWarning)]
    assert len(issued) == len(log.warnings)
    if name == "px4_quad_corrupt_msgid.ulg":
        assert "file corruption detected; unreadable messages were skipped" in log.warnings


def test_quadplane_tlog(quadplane):
    log = quadplane
    assert log.vehicle_type == "vtol"
    quadplane_params = ("Q_ENABLE", "ARSPD_FBW_MIN", "SERVO1_FUNCTION")
    assert all(k in log.params for k in quadplane_params)
    log.require("attitude", "airspeed", "servo_pwm", "wind", "truth_attitude")
    fw_time = sum(t1 - t0 for t0, t1 in log.fixed_wing_segments)
    assert fw_time == pytest.approx(82.5, abs=0.5)  # one segment, 41.3 s to 123.8 s of the log
    asp = log.series["airspeed"]
    for t0, t1 in log.fixed_wing_segments:
        inside = asp.window(t0, t1)
        assert len(inside) > 100
        assert np.all((inside.column("true_m_s") > 10.0) & (inside.column("true_m_s") < 30.0))
        assert 12.0 < np.median(inside.column("indicated_m_s")) < 26.0
    outside = asp.values[asp.t_s < log.fixed_wing_segments[0][0], 1]
    assert np.median(outside) < 5.0  # hovering before the transition
    pwm = log.series["servo_pwm"].values[:, :8]
    assert np.all((pwm >= 900) & (pwm <= 2100))
    wind = log.series["wind"].values
    assert np.all(np.abs(wind) < 1.0)  # SIM_WIND_SPD = 0 in this simulation
    # estimator attitude agrees with simulator truth (both unit quaternions)
    att, truth = log.series["attitude"], log.series["truth_attitude"]
    np.testing.assert_allclose(np.linalg.norm(att.values, axis=1), 1.0, atol=1e-6)
    dot = np.abs(np.sum(att.values[: len(truth)] * truth.values[: len(att)], axis=1))
    assert np.median(dot) > 0.999
    lat0, lon0, alt0 = log.origin
    assert -35.37 < lat0 < -35.35 and 149.16 < lon0 < 149.17 and 500 < alt0 < 700
    # the airspeed target in fixed-wing flight lies in the aircraft's configured range
    sp = log.series["airspeed_setpoint"]
    for t0, t1 in log.fixed_wing_segments:
        target = sp.window(t0, t1).column("true_m_s")
        assert log.params["ARSPD_FBW_MIN"] - 1 < np.median(target) < log.params["ARSPD_FBW_MAX"] + 2


def test_px4_sitl_events_is_multicopter(shared_log):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        log = read_log(shared_log("px4_sitl_events.ulg"))
    assert log.vehicle_type == "multicopter"
    assert log.fixed_wing_segments == []
    with pytest.raises(LogError, match=r"airspeed \(airspeed_validated, airspeed\)") as info:
        log.require("airspeed", "attitude")
    assert "attitude (" not in str(info.value)  # present: not listed as missing
    assert log.origin == pytest.approx((47.39774, 8.54559, 487.957), abs=1e-3)  # PX4 SITL's Zurich home
    spec = log.series["specific_force"]
    assert -10.5 < np.median(spec.column("az_m_s2")) < -9.0  # gravity reaction, FRD


def test_px4_vtol_ground_gives_airspeed_and_controls(shared_log):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        log = read_log(shared_log("px4_vtol_ground_small.ulg"))
    assert log.vehicle_type == "vtol"
    log.require("airspeed", "actuator_controls", "wind", "rho")
    asp = log.series["airspeed"]
    assert np.all(np.abs(asp.values) < 5.0)  # on the ground
    ctl = log.series["actuator_controls"]
    assert ctl.fields == ("roll", "pitch", "yaw", "throttle")
    assert len(ctl) > 1000
    assert np.all(np.abs(ctl.values[np.isfinite(ctl.values)]) <= 1.0 + 1e-6)
    assert 1.0 < np.median(log.series["rho"].values) < 1.3
    assert log.fixed_wing_segments == []  # never left multicopter mode


# --- real log committed in tests/data (always runs) ------------------------------------------------

def test_committed_px4_log_reads_as_a_real_quadrotor(fixture_log):
    """PX4 2017 on a PX4FMU v4 Pro, 9.8 s on the ground, written with appended data sections."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", LogWarning)  # a clean log: no warning at all
        log = read_log(fixture_log("px4_fmuv4pro_quad_appended.ulg"))
    assert log.format == "ulog" and log.vehicle_type == "multicopter"
    assert log.fixed_wing_segments == [] and log.origin is None  # no GPS fix on the bench
    assert log.duration_s == pytest.approx(9.849, abs=1e-3)
    assert {"attitude", "rates", "specific_force", "position_ned", "velocity_ned", "wind",
            "actuator_controls", "attitude_setpoint", "rates_setpoint"} <= set(log.series)
    # rates as logged: sensor_combined ~250 Hz, attitude ~32 Hz
    rates = log.series["rates"]
    assert len(rates) / (rates.t_s[-1] - rates.t_s[0]) == pytest.approx(250.0, rel=0.05)
    for s in log.series.values():
        assert np.all(np.diff(s.t_s) > 0) and s.t_s[0] > 0.2
    att = log.series["attitude"].values
    np.testing.assert_allclose(np.linalg.norm(att, axis=1), 1.0, atol=1e-6)  # w-first unit quaternions
    # standing still: the accelerometer reads the reaction to gravity, up in FRD (-z), ~1 g
    f = np.median(log.series["specific_force"].values, axis=0)
    assert f[2] == pytest.approx(-9.92, abs=0.05) and np.hypot(f[0], f[1]) < 1.0
    with pytest.raises(LogError, match=r"airspeed \(airspeed_validated, airspeed\)"):
        log.require("airspeed")
