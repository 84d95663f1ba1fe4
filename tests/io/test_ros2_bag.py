"""ROS 2 bags of PX4's uXRCE-DDS topics (px4_msgs in CDR, ros2msg schemas) read by ``score``
and ``sysid`` through the ULog alias table: a bag written here from the same flight as a ULog
gives the same metrics and the same identified coefficients (to 1e-6)."""

import json

import numpy as np
import pytest
from mcap_ros2.writer import Writer as Ros2Writer

from fwctl.io import px4_msgs
from fwctl.io.logs import read_log, sniff_format
from fwctl.io.mcap import read_artifact
from fwctl.io.px4_export import export_px4_ulog, px4_ulog_topics
from fwctl.io.ros2bag import is_ros2_bag
from fwctl.io.score_inputs import INPUT_LOG, input_kind


def write_px4_bag(mcap_path, aircraft, out, namespace=""):
    """A ros2 bag of the flight: every exported topic as /fmu/out/<topic> (vehicle_status as PX4
    ≥ 1.16 names it, vehicle_status_v1), ros2msg schemas of px4_msgs, CDR messages, log time =
    the message's timestamp."""
    tables = px4_ulog_topics(read_artifact(mcap_path), aircraft)
    messages = []
    schemas = {}
    with open(out, "wb") as fh:
        w = Ros2Writer(fh)
        for topic, data in tables.items():
            msg = px4_msgs.message_of(topic)
            if msg.name not in schemas:
                schemas[msg.name] = w.register_msgdef(msg.ros2_type, msg.ros2msg())
            name = f"{namespace}/fmu/out/{topic}" + ("_v1" if topic == "vehicle_status" else "")
            for k in range(len(data["timestamp"])):
                row = {}
                for typ, field, count in msg.fields:
                    v = data[field][k]
                    row[field] = [x.item() for x in v] if count else v.item()
                messages.append((int(data["timestamp"][k]), name, schemas[msg.name], row))
        messages.sort(key=lambda m: m[0])
        for t_us, name, schema, row in messages:
            w.write_message(name, schema, row, log_time=t_us * 1000, publish_time=t_us * 1000)
        w.finish()
    return out


@pytest.fixture(scope="module")
def nmpc_pair(nmpc_flight, tmp_path_factory):
    aircraft, path = nmpc_flight
    d = tmp_path_factory.mktemp("ros2")
    export_px4_ulog(path, aircraft, d / "f.ulg")
    return d / "f.ulg", write_px4_bag(path, aircraft, d / "f_bag.mcap", namespace="/px4_1")


def test_bag_is_detected_and_read_like_the_ulog(nmpc_pair):
    ulg, bag = nmpc_pair
    assert is_ros2_bag(bag) and not is_ros2_bag(ulg)
    assert sniff_format(bag) == "ros2" and input_kind(bag) == INPUT_LOG
    a, b = read_log(ulg), read_log(bag)
    assert b.vehicle_type == a.vehicle_type == "fixed_wing" and not b.warnings
    assert b.origin == a.origin
    assert set(b.series) == set(a.series)
    for name in a.series:
        np.testing.assert_array_equal(b.series[name].t_s, a.series[name].t_s, err_msg=name)
        np.testing.assert_array_equal(b.series[name].values, a.series[name].values, err_msg=name)


def test_score_gives_the_same_metrics_for_bag_and_ulog(nmpc_pair, fwctl_cli):
    ulg, bag = nmpc_pair
    results = []
    for path in (ulg, bag):
        code, out, err = fwctl_cli("score", path, "--format", "json")
        assert code == 0, err
        results.append(json.loads(out))
    (ma,), (mb,) = (r["flights"] if "flights" in r else [r] for r in results)
    va, vb = ma["metrics"], mb["metrics"]
    assert set(va) == set(vb) and len(va) >= 5
    finite = 0
    for key in va:
        a, b = va[key]["value"] if isinstance(va[key], dict) else va[key], \
            vb[key]["value"] if isinstance(vb[key], dict) else vb[key]
        if a is None or b is None:
            assert a is b, key
            continue
        assert b == pytest.approx(a, abs=1e-6, rel=1e-6), key
        finite += 1
    assert finite >= 5


def test_sysid_gives_the_same_coefficients_for_bag_and_ulog(synthetic_flight, fwctl_cli, tmp_path):
    flown = synthetic_flight("aerosonde", 20.0, seed=3)
    ulg = tmp_path / "id.ulg"
    export_px4_ulog(flown.path, flown.aircraft, ulg)
    bag = write_px4_bag(flown.path, flown.aircraft, tmp_path / "id_bag.mcap")
    coeffs = []
    for path in (ulg, bag):
        code, out, err = fwctl_cli("sysid", path, "--base", "aerosonde", "-o", tmp_path / f"{path.stem}.toml",
                                   "--format", "json")
        assert code == 0, err
        summary = json.loads(out[out.index("{"):])
        coeffs.append({c["name"]: c for c in summary["coefficients"]})
    a, b = coeffs
    assert set(a) == set(b) and len(a) > 10
    compared = 0
    for name in a:
        if a[name].get("estimate") is None:
            assert b[name].get("estimate") is None, name
            continue
        assert b[name]["estimate"] == pytest.approx(a[name]["estimate"], abs=1e-6, rel=1e-6), name
        compared += 1
    assert compared >= 10
