"""The full PX4 ULog export: every topic and field of PX4's message definitions, typed as PX4
types them, parameters and version info, the home position, file mode; read back through pyulog
(and its PX4 helpers, as PX4 Flight Review does), through fwctl's own reader and by ``sysid``."""

import os
import stat

import numpy as np
import pytest
from pyulog import ULog
from pyulog.px4 import PX4ULog

from fwctl.io import px4_msgs, topics
from fwctl.io.flight_artifact import home_of
from fwctl.io.logs import read_log
from fwctl.io.mcap import read_artifact
from fwctl.io.px4_export import export_px4_ulog
from fwctl.model.geodesy import DEFAULT_HOME, geodetic_to_ned

NMPC_FLIGHT_HOME = (46.5, 7.25, 600.0)  # tests/conftest.py

_ULOG_TYPES = {"bool": "bool", "int8": "int8_t", "uint8": "uint8_t", "int16": "int16_t",
               "uint16": "uint16_t", "int32": "int32_t", "uint32": "uint32_t", "int64": "int64_t",
               "uint64": "uint64_t", "float32": "float", "float64": "double"}

# PX4 Flight Review (app/plot_app/configured_plots.py): each figure, the topic and fields of its
# first graph (the figure is dropped when they are missing), and the fields of its other graphs.
FLIGHT_REVIEW_FIGURES = {
    "Local position (2D) + map": [("vehicle_local_position", ("x", "y")),
                                  ("vehicle_local_position_setpoint", ("x", "y")),
                                  ("vehicle_local_position_groundtruth", ("x", "y")),
                                  ("vehicle_gps_position", ("fix_type", "latitude_deg", "longitude_deg"))],
    "Altitude Estimate": [("vehicle_gps_position", ("altitude_msl_m",)),
                          ("vehicle_air_data", ("baro_alt_meter",)),
                          ("vehicle_global_position", ("alt",))],
    "Roll/Pitch/Yaw Angle": [("vehicle_attitude", ("roll", "pitch", "yaw")),
                             ("vehicle_attitude_setpoint", ("roll_d", "pitch_d", "yaw_d")),
                             ("vehicle_attitude_groundtruth", ("roll", "pitch", "yaw"))],
    "Roll/Pitch/Yaw Angular Rate": [("vehicle_angular_velocity", ("xyz[0]", "xyz[1]", "xyz[2]")),
                                    ("vehicle_rates_setpoint", ("roll", "pitch", "yaw")),
                                    ("vehicle_angular_velocity_groundtruth", ("xyz[0]", "xyz[1]", "xyz[2]"))],
    "Local Position X/Y/Z": [("vehicle_local_position", ("x", "y", "z")),
                             ("vehicle_local_position_setpoint", ("x", "y", "z"))],
    "Velocity": [("vehicle_local_position", ("vx", "vy", "vz")),
                 ("vehicle_local_position_setpoint", ("vx", "vy", "vz"))],
    "Airspeed": [("vehicle_global_position", ("vel_n", "vel_e")), ("airspeed", ("true_airspeed_m_s",)),
                 ("airspeed_validated", ("airspeed_sensor_measurement_valid", "true_airspeed_m_s")),
                 ("vehicle_gps_position", ("vel_m_s",)), ("tecs_status", ("true_airspeed_sp",))],
    "TECS": [("tecs_status", ("height_rate", "height_rate_setpoint"))],
    "Actuator Controls (+ FFT)": [("vehicle_torque_setpoint", ("xyz[0]", "xyz[1]", "xyz[2]")),
                                  ("vehicle_thrust_setpoint", ("xyz[0]",))],
    "Servo Outputs": [("actuator_servos", ("control[0]", "control[1]", "control[2]"))],
    "Motor Outputs": [("actuator_motors", ("control[0]",))],
    "Raw Acceleration (+ PSD)": [("sensor_combined", ("accelerometer_m_s2[0]", "accelerometer_m_s2[1]",
                                                      "accelerometer_m_s2[2]"))],
    "Raw Angular Speed (Gyroscope)": [("sensor_combined", ("gyro_rad[0]", "gyro_rad[1]", "gyro_rad[2]"))],
    "Angular Velocity FFT / PSD": [("vehicle_angular_velocity", ("xyz[0]", "xyz[1]", "xyz[2]"))],
    "GPS Noise & Jamming": [("vehicle_gps_position", ("noise_per_ms", "jamming_indicator"))],
    "Failsafe Flags": [("vehicle_status", ("failsafe", "failsafe_and_user_took_over"))],
    "flight modes (background of every figure)": [("vehicle_status", ("nav_state",))],
}


def _export(mcap, aircraft, out):
    old = os.umask(0o022)
    try:
        export_px4_ulog(mcap, aircraft, out)
    finally:
        os.umask(old)
    return out


@pytest.fixture(scope="module")
def exported(nmpc_flight, tmp_path_factory):
    """An NMPC flight (references, commands, sensors, truth) exported as a ULog."""
    aircraft, path = nmpc_flight
    return path, _export(path, aircraft, tmp_path_factory.mktemp("ulog") / "f.ulg")


def test_every_px4_topic_and_field_is_present_with_px4_types(exported):
    _, out = exported
    ulog = ULog(str(out))
    by_name = {d.name: d for d in ulog.data_list}
    assert set(by_name) == set(px4_msgs.TOPIC_MESSAGES)
    for topic in px4_msgs.TOPIC_MESSAGES:
        d = by_name[topic]
        types = {f.field_name: f.type_str for f in d.field_data}
        for typ, name, count in px4_msgs.ulog_fields(topic):
            names = [f"{name}[{i}]" for i in range(count)] if count else [name]
            for key in names:
                assert key in d.data, f"{topic}.{key} missing"
                assert types[key] == _ULOG_TYPES[typ], f"{topic}.{key}: {types[key]} != {typ}"
        assert len(d.data["timestamp"]) > 0
    # the fields PX4 tools read most, by name
    lpos = by_name["vehicle_local_position"].data
    for key in ("ref_lat", "ref_lon", "ref_alt", "xy_valid", "z_valid", "v_xy_valid", "v_z_valid",
                "xy_global", "z_global"):
        assert key in lpos
    status = by_name["vehicle_status"].data
    assert np.all(status["nav_state"] == 14) and np.all(status["arming_state"] == 2)
    assert np.all(status["vehicle_type"] == 2) and not np.any(status["is_vtol"])


def test_parameters_version_info_and_file_mode(exported):
    _, out = exported
    ulog = ULog(str(out))
    assert ulog.initial_parameters["SYS_AUTOSTART"] == 2100
    assert ulog.initial_parameters["MAV_TYPE"] == 1
    # the outputs of fwctl.io.px4_outputs (the layout the tlog's servo PWM uses too): left and
    # right aileron, elevator, rudder as servos 1-4 on MAIN1-4, the motor on MAIN5
    p = ulog.initial_parameters
    assert [p[f"CA_SV_CS{i}_TYPE"] for i in range(4)] == [1, 2, 3, 4] and p["CA_SV_CS_COUNT"] == 4
    assert [p[f"PWM_MAIN_FUNC{n}"] for n in range(1, 6)] == [201, 202, 203, 204, 101]
    assert PX4ULog(ulog).get_mav_type() == "Fixed Wing"
    info = ulog.msg_info_dict
    assert info["sys_name"] == "fwctl" and info["ver_sw"].startswith("fwctl-")
    assert info["ver_data_format"] == 2
    assert ulog.get_version_info() is not None  # ver_sw_release decodes
    assert stat.S_IMODE(out.stat().st_mode) == 0o644


def test_home_and_geodetic_positions_are_consistent(exported):
    mcap, out = exported
    ulog = ULog(str(out))
    d = {x.name: x.data for x in ulog.data_list}
    home = home_of(read_artifact(mcap))
    assert home == NMPC_FLIGHT_HOME != DEFAULT_HOME
    lpos, gpos = d["vehicle_local_position"], d["vehicle_global_position"]
    assert lpos["ref_lat"][0] == home[0] and lpos["ref_lon"][0] == home[1]
    assert lpos["ref_alt"][0] == pytest.approx(home[2], abs=1e-3)
    assert d["home_position"]["lat"][0] == home[0] and d["home_position"]["valid_hpos"][0]
    ned = geodetic_to_ned(gpos["lat"], gpos["lon"], gpos["alt"].astype(float), home)
    local = np.column_stack([lpos["x"], lpos["y"], lpos["z"]]).astype(float)
    assert np.max(np.abs(ned - local)) < 0.05  # float32 local, float64 lat/lon, float32 alt
    gps = d["vehicle_gps_position"]
    # the recorded GNSS fixes: 3D, at the receiver's rate (10 Hz, the first one latency after the
    # start), each fix one latency older than its message
    assert np.all(gps["fix_type"] >= 3)
    assert np.median(np.diff(gps["timestamp"].astype(np.int64))) == 100_000
    gnss = read_artifact(mcap).table(topics.GNSS)
    assert len(gps["timestamp"]) == len(gnss["t_s"])
    lag = (gps["timestamp"].astype(np.int64) - gps["timestamp_sample"].astype(np.int64)) * 1e-6
    np.testing.assert_allclose(lag, gnss["t_s"] - gnss["sample_t_s"], atol=2e-6)
    assert np.all(lag > 0)
    # about the flight's home, where the estimate was when the fix was taken (GNSS error ~1-2 m)
    gps_ned = geodetic_to_ned(gps["latitude_deg"], gps["longitude_deg"], gps["altitude_msl_m"], home)
    t_l = lpos["timestamp"].astype(float)
    at_fix = np.column_stack([np.interp(gps["timestamp_sample"].astype(float), t_l, local[:, k]) for k in range(3)])
    assert np.median(np.linalg.norm(gps_ned - at_fix, axis=1)) < 5.0
    # the truth view differs from the noisy estimate but describes the same flight
    truth = d["vehicle_local_position_groundtruth"]
    assert np.max(np.abs(truth["x"] - lpos["x"])) < 20.0


def test_flight_review_figures_have_their_data(exported):
    _, out = exported
    ulog = ULog(str(out))
    PX4ULog(ulog).add_roll_pitch_yaw()  # what Flight Review does before plotting
    d = {x.name: x.data for x in ulog.data_list}
    assert ulog.msg_info_dict.get("ver_data_format", 0) >= 2  # Flight Review then reads latitude_deg
    for figure, graphs in FLIGHT_REVIEW_FIGURES.items():
        for topic, fields in graphs:
            assert topic in d, f"{figure}: topic {topic} missing"
            for f in fields:
                assert f in d[topic], f"{figure}: {topic}.{f} missing"
                values = np.asarray(d[topic][f], float)
                assert np.isfinite(values).all(), f"{figure}: {topic}.{f} has NaN"
    # the figures draw something: setpoints and estimates move, servos are not all NaN
    assert np.ptp(np.unwrap(d["vehicle_attitude_setpoint"]["yaw_d"])) > 0.5  # around the circle
    assert np.degrees(np.median(d["vehicle_attitude_setpoint"]["roll_d"])) > 10.0  # banked turn
    assert np.median(d["tecs_status"]["true_airspeed_sp"]) == pytest.approx(22.0, abs=0.5)
    assert np.ptp(d["vehicle_rates_setpoint"]["roll"]) > 0.0
    assert np.all(d["vehicle_gps_position"]["fix_type"] > 2)  # the map uses fixes > 2D only
    assert np.all(d["airspeed_validated"]["airspeed_sensor_measurement_valid"] == 1)


def test_fwctl_reader_reads_the_export(exported):
    _, out = exported
    log = read_log(out)
    assert log.vehicle_type == "fixed_wing" and not log.warnings
    assert log.origin == pytest.approx(NMPC_FLIGHT_HOME, abs=1e-4)
    for name in ("attitude", "rates", "specific_force", "position_ned", "velocity_ned", "airspeed", "wind",
                 "rho", "actuator_controls", "servos", "motors", "attitude_setpoint", "rates_setpoint",
                 "position_setpoint", "airspeed_setpoint"):
        assert name in log.series and len(log.series[name]) > 0, name


def test_sysid_reads_the_deflections_back_from_servos_and_motor(synthetic_flight, tmp_path):
    """An identification flight (no references: no setpoint topics) exported and read back: the
    servos (through CA_SV_CS*_TYPE) and the motor give the flown deflections; the home of a
    file without one is DEFAULT_HOME."""
    flown = synthetic_flight("aerosonde", 20.0, seed=3)
    out = _export(flown.path, flown.aircraft, tmp_path / "f.ulg")
    log = read_log(out)
    assert log.origin == pytest.approx(DEFAULT_HOME, abs=1e-4)
    assert "vehicle_attitude_setpoint" not in {d.name for d in ULog(str(out)).data_list}
    f = flown.flight
    u = np.column_stack([f.sensors[k] for k in topics.INPUT_FIELDS])
    from sysid.data import deflections_from_log

    t, defl, rudder = deflections_from_log(log, flown.aircraft, lambda msg: None)
    assert rudder
    assert log.series["servos"].t_s.size == f.t_s.size
    np.testing.assert_allclose(defl, u, atol=2e-6)
