"""Every Foxglove message fwctl writes validates against Foxglove's OFFICIAL JSON schemas
(vendored from github.com/foxglove/foxglove-sdk ``schemas/jsonschema`` into
``tests/data/foxglove_schemas`` with its MIT licence), not against fwctl's own copy; flights carry
a map (LocationFix about the home, the plan as GeoJSON), a timeline equal to the flight and a
non-zero data CRC."""

import json
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.records import DataEnd
from mcap.stream_reader import StreamReader

from fwctl.io import foxglove as fx
from fwctl.io import topics
from fwctl.io.mcap import read_artifact
from fwctl.io.plan_artifact import write_plan
from fwctl.model.geodesy import geodetic_to_ned

OFFICIAL = Path(__file__).resolve().parents[1] / "data" / "foxglove_schemas"
NMPC_FLIGHT_HOME = (46.5, 7.25, 600.0)  # tests/conftest.py


def _official(name: str) -> dict:
    return json.loads((OFFICIAL / f"{name}.json").read_text())


def _validate_file(path: Path) -> dict[str, int]:
    """Validate every message whose schema is a foxglove.* schema; counts per schema name."""
    counts: dict[str, int] = {}
    validators = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        for schema, channel, message in reader.iter_messages():
            if schema is None or not schema.name.startswith("foxglove."):
                continue
            if schema.name not in validators:
                validators[schema.name] = jsonschema.Draft202012Validator(_official(schema.name))
            validators[schema.name].validate(json.loads(message.data))
            counts[schema.name] = counts.get(schema.name, 0) + 1
    return counts


def test_vendored_schemas_and_licence_are_there():
    assert "MIT License" in (OFFICIAL / "LICENSE").read_text()
    for name in fx.FOXGLOVE_SCHEMA_NAMES:
        schema = _official(name)
        assert schema["title"] == name
        jsonschema.Draft202012Validator.check_schema(schema)


def test_builder_messages_validate_against_the_official_schemas():
    pts = np.column_stack([np.linspace(0, 100, 11), np.linspace(0, 20, 11), -np.ones(11) * 50])
    q = np.tile([0.9, 0.1, -0.2, 0.3], (11, 1)) / np.linalg.norm([0.9, 0.1, -0.2, 0.3])
    messages = {
        "foxglove.FrameTransform": fx.frame_transform_world_ned(0.0),
        "foxglove.PoseInFrame": fx.pose_in_frame(1.25, pts[0], q[0]),
        "foxglove.PosesInFrame": fx.poses_in_frame(0.0, pts, q),
        "foxglove.SceneUpdate": fx.line_strip_scene(2.5, "horizon", pts, (0.1, 0.8, 0.2, 1.0)),
        "foxglove.LocationFix": fx.location_fix(3.0, 47.397742, 8.545594, 488.0),
        "foxglove.GeoJSON": fx.geojson_line([47.0, 47.001], [8.0, 8.001], [500.0, 510.0]),
        "foxglove.Log": fx.log_message(4.0, "warning", "solver fell back"),
    }
    assert set(messages) == set(fx.FOXGLOVE_SCHEMA_NAMES)
    for name, msg in messages.items():
        jsonschema.Draft202012Validator(_official(name)).validate(json.loads(json.dumps(msg)))
    bad = fx.location_fix(0.0, 1.0, 2.0, 3.0)
    bad["position_covariance"] = [0.0] * 8
    with pytest.raises(jsonschema.ValidationError):  # the official schema is strict enough to fail
        jsonschema.Draft202012Validator(_official("foxglove.LocationFix")).validate(bad)


def test_flight_and_plan_messages_validate_against_the_official_schemas(nmpc_flight, default_plan, tmp_path):
    _, flight = nmpc_flight
    counts = _validate_file(flight)
    for name in ("foxglove.FrameTransform", "foxglove.PoseInFrame", "foxglove.PosesInFrame",
                 "foxglove.SceneUpdate", "foxglove.LocationFix", "foxglove.GeoJSON"):
        assert counts.get(name, 0) > 0, name
    assert counts["foxglove.LocationFix"] == counts["foxglove.PoseInFrame"]
    plan = write_plan(default_plan, tmp_path / "plan.mcap")
    assert _validate_file(plan).get("foxglove.PosesInFrame", 0) > 0


def test_flight_is_on_the_map_about_its_home(nmpc_flight):
    _, flight = nmpc_flight
    art = read_artifact(flight)
    fixes = art.messages(topics.LOCATION)
    poses = art.messages(topics.AIRCRAFT_POSE)
    assert len(fixes) == len(poses) > 10
    lat = np.array([m["latitude"] for _, m in fixes])
    lon = np.array([m["longitude"] for _, m in fixes])
    alt = np.array([m["altitude"] for _, m in fixes])
    ned = geodetic_to_ned(lat, lon, alt, NMPC_FLIGHT_HOME)
    p = np.array([[m["pose"]["position"][k] for k in "xyz"] for _, m in poses])
    assert np.max(np.abs(ned - p)) < 1e-3
    (_, gj), = art.messages(topics.REFERENCE_GEOJSON)
    line = json.loads(gj["geojson"])["features"][0]["geometry"]
    assert line["type"] == "LineString" and len(line["coordinates"]) > 100
    lon0, lat0, _ = line["coordinates"][0]
    assert abs(lat0 - NMPC_FLIGHT_HOME[0]) < 0.01 and abs(lon0 - NMPC_FLIGHT_HOME[1]) < 0.01


def test_timeline_equals_the_flight_and_data_crc_is_set(nmpc_flight):
    _, flight = nmpc_flight
    art = read_artifact(flight)
    plan_rows = art.table(topics.PLAN_REFERENCE)
    assert plan_rows["t_s"].max() > 30.0  # the plan is longer than the 8 s flight ...
    with open(flight, "rb") as fh:
        stats = make_reader(fh).get_summary().statistics
    duration_s = (stats.message_end_time - stats.message_start_time) / 1e9
    assert stats.message_start_time == 0
    assert duration_s == pytest.approx(art.times(topics.STATE)[-1], abs=0.011)  # ... not the timeline
    assert duration_s < 8.01
    with open(flight, "rb") as fh:
        data_end = [r for r in StreamReader(fh).records if isinstance(r, DataEnd)]
    assert len(data_end) == 1 and data_end[0].data_section_crc != 0
