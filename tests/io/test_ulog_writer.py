"""ULog writer: files open in pyulog and in fwctl's own reader with float32-exact values."""

from __future__ import annotations

import numpy as np
import pytest
from pyulog import ULog

from fwctl.errors import LogError
from fwctl.io.logs import read_log
from fwctl.io.ulog_writer import write_ulog

T0_US = 12_000_000  # µs since boot at the first sample


def _px4_topics(n: int = 200, seed: int = 3) -> dict[str, dict[str, np.ndarray]]:
    rng = np.random.default_rng(seed)
    t = T0_US + np.arange(n, dtype=np.uint64) * 10_000  # 100 Hz
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    servo = {f"control[{i}]": rng.uniform(-1, 1, n) for i in range(8)}
    slow = t[::20]
    return {
        "vehicle_attitude": {"timestamp": t, "q": q},
        "vehicle_angular_velocity": {"timestamp": t, "xyz": rng.normal(0, 0.5, (n, 3))},
        "vehicle_acceleration": {"timestamp": t, "xyz": rng.normal([0, 0, -9.81], 1.0, (n, 3))},
        "vehicle_local_position": {
            "timestamp": t, "x": np.linspace(0, 200, n), "y": rng.normal(0, 5, n),
            "z": np.full(n, -100.0), "vx": np.full(n, 20.0), "vy": rng.normal(0, 1, n),
            "vz": rng.normal(0, 0.2, n), "ref_lat": np.full(n, 47.397742),
            "ref_lon": np.full(n, 8.545594), "ref_alt": np.full(n, 488.0),
        },
        "airspeed_validated": {"timestamp": t, "true_airspeed_m_s": rng.uniform(15, 25, n),
                               "indicated_airspeed_m_s": rng.uniform(14, 24, n)},
        "wind": {"timestamp": slow, "windspeed_north": rng.normal(0, 3, len(slow)),
                 "windspeed_east": rng.normal(0, 3, len(slow))},
        "actuator_servos": {"timestamp": t, **servo},
        "actuator_motors": {"timestamp": t, "control": rng.uniform(0, 1, (n, 8))},
        "vehicle_status": {"timestamp": slow, "vehicle_type": np.full(len(slow), 2, np.uint8),
                           "is_vtol": np.zeros(len(slow), bool)},
        "vehicle_air_data": {"timestamp": slow, "rho": rng.uniform(1.1, 1.2, len(slow))},
    }


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    path = tmp_path_factory.mktemp("ulog") / "flight.ulg"
    topics = _px4_topics()
    write_ulog(path, topics, params={"FW_AIRSPD_TRIM": 18.5, "SYS_AUTOSTART": 2100},
               info={"sys_name": "fwctl", "ver_sw": "sim"})
    return path, topics


def test_pyulog_reads_every_field_exactly(written):
    path, topics = written
    ulog = ULog(str(path))
    assert not ulog.file_corruption
    assert ulog.start_timestamp == T0_US
    got = {d.name: d.data for d in ulog.data_list}
    assert set(got) == set(topics)
    np.testing.assert_array_equal(got["vehicle_attitude"]["timestamp"],
                                  topics["vehicle_attitude"]["timestamp"])
    for i in range(4):
        np.testing.assert_array_equal(got["vehicle_attitude"][f"q[{i}]"],
                                      topics["vehicle_attitude"]["q"][:, i].astype(np.float32))
    np.testing.assert_array_equal(got["actuator_servos"]["control[5]"],
                                  topics["actuator_servos"]["control[5]"].astype(np.float32))
    assert got["vehicle_status"]["vehicle_type"].dtype == np.uint8
    assert set(got["vehicle_status"]["vehicle_type"]) == {2}
    assert ulog.initial_parameters["SYS_AUTOSTART"] == 2100
    assert ulog.initial_parameters["FW_AIRSPD_TRIM"] == pytest.approx(18.5)
    assert ulog.msg_info_dict["sys_name"] == "fwctl"


def test_read_log_round_trip(written):
    path, topics = written
    log = read_log(path)
    assert log.format == "ulog"
    assert log.vehicle_type == "fixed_wing"
    assert log.warnings == []
    f32 = lambda a: np.asarray(a, dtype=np.float32).astype(float)  # noqa: E731
    t = (topics["vehicle_attitude"]["timestamp"].astype(np.int64) - T0_US) * 1e-6
    np.testing.assert_allclose(log.series["attitude"].t_s, t, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(log.series["attitude"].values, f32(topics["vehicle_attitude"]["q"]))
    np.testing.assert_array_equal(log.series["rates"].values,
                                  f32(topics["vehicle_angular_velocity"]["xyz"]))
    np.testing.assert_array_equal(log.series["specific_force"].values,
                                  f32(topics["vehicle_acceleration"]["xyz"]))
    lpos = topics["vehicle_local_position"]
    np.testing.assert_array_equal(log.series["position_ned"].values,
                                  f32(np.column_stack([lpos["x"], lpos["y"], lpos["z"]])))
    np.testing.assert_array_equal(log.series["velocity_ned"].values,
                                  f32(np.column_stack([lpos["vx"], lpos["vy"], lpos["vz"]])))
    asp = topics["airspeed_validated"]
    np.testing.assert_array_equal(log.series["airspeed"].column("true_m_s"),
                                  f32(asp["true_airspeed_m_s"]))
    np.testing.assert_array_equal(log.series["airspeed"].column("indicated_m_s"),
                                  f32(asp["indicated_airspeed_m_s"]))
    wind = log.series["wind"]
    np.testing.assert_array_equal(wind.column("wn_m_s"), f32(topics["wind"]["windspeed_north"]))
    np.testing.assert_array_equal(wind.column("we_m_s"), f32(topics["wind"]["windspeed_east"]))
    np.testing.assert_array_equal(wind.column("wd_m_s"), 0.0)
    servos = np.column_stack([topics["actuator_servos"][f"control[{i}]"] for i in range(8)])
    np.testing.assert_array_equal(log.series["servos"].values, f32(servos))
    np.testing.assert_array_equal(log.series["motors"].values,
                                  f32(topics["actuator_motors"]["control"]))
    np.testing.assert_array_equal(log.series["rho"].values[:, 0],
                                  f32(topics["vehicle_air_data"]["rho"]))
    assert log.origin == pytest.approx((47.397742, 8.545594, 488.0), abs=1e-5)
    assert log.fixed_wing_segments == [(0.0, pytest.approx(t[-1]))]
    assert log.params["FW_AIRSPD_TRIM"] == pytest.approx(18.5)


def test_atomic_overwrite_leaves_no_temp_files(tmp_path):
    path = tmp_path / "a.ulg"
    path.write_bytes(b"old content")
    topics = {"wind": {"timestamp": np.array([1, 2, 3], np.uint64),
                       "windspeed_north": np.array([1.0, 2.0, 3.0]),
                       "windspeed_east": np.zeros(3)}}
    write_ulog(path, topics)
    assert [p.name for p in tmp_path.iterdir()] == ["a.ulg"]
    assert path.read_bytes().startswith(b"ULog\x01\x12\x35\x01")
    np.testing.assert_array_equal(read_log(path).series["wind"].column("wn_m_s"), [1.0, 2.0, 3.0])


@pytest.mark.parametrize("topics, fragment", [
    ({"wind": {"windspeed_north": np.zeros(3)}}, "timestamp"),
    ({"wind": {"timestamp": np.arange(3), "windspeed_north": np.zeros(4)}}, "samples"),
    ({"wind": {"timestamp": np.arange(3), "q[0]": np.zeros(3), "q[2]": np.zeros(3)}}, "0..k-1"),
    ({"bad name": {"timestamp": np.arange(3)}}, "topic name"),
])
def test_invalid_input_raises_log_error(tmp_path, topics, fragment):
    path = tmp_path / "bad.ulg"
    with pytest.raises(LogError, match=fragment) as info:
        write_ulog(path, topics)
    assert str(path) in str(info.value)
    assert not path.exists()
