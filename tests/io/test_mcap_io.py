"""MCAP artifact layer: round trips, Foxglove schemas, atomic writes, damaged and foreign files."""

from __future__ import annotations

import json
import math
import re
import signal
import threading
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from fwctl import __version__
from fwctl.errors import ArtifactError
from fwctl.io import foxglove as fx
from fwctl.io import topics
from fwctl.io.mcap import (
    ROS2_PROFILE,
    ArtifactWriter,
    JsonDecoderFactory,
    TruncatedArtifactWarning,
    encode_json,
    flat_schema,
    header_profile,
    infer_schema,
    read_artifact,
)

RNG_SEED = 20240611


def _state_rows(n: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(RNG_SEED)
    values = rng.normal(scale=50.0, size=(n, len(topics.STATE_FIELDS)))
    t = np.arange(n) * 0.01 + 0.003
    return t, values


def _one_line_naming(err: pytest.ExceptionInfo, path: Path) -> str:
    text = str(err.value)
    assert "\n" not in text
    assert str(path) in text
    return text


# --- flat rows ----------------------------------------------------------------------------------


def test_flat_rows_round_trip_values_nan_and_times(tmp_path):
    path = tmp_path / "flight.mcap"
    t, values = _state_rows(200)
    values[3, 0] = np.nan
    values[4, 5] = np.inf
    values[5, 7] = -np.inf
    with ArtifactWriter(path, kind="sim") as w:
        for k in range(len(t)):
            w.write_row(topics.STATE, topics.STATE_SCHEMA, topics.STATE_FIELDS, values[k], t[k])
        # a python list of ints/bools is accepted too
        w.write_row(topics.SOLVER, topics.SOLVER_SCHEMA, topics.SOLVER_FIELDS,
                    [0.0021, 3, 17, 0, 12.5, 1e-9, 2e-7, False], 0.0)

    art = read_artifact(path)
    assert art.topics == {topics.STATE: topics.STATE_SCHEMA, topics.SOLVER: topics.SOLVER_SCHEMA}
    table = art.table(topics.STATE)
    assert set(table) == {"t_s", *topics.STATE_FIELDS}
    np.testing.assert_array_equal(table["t_s"], t)  # exact, also for non-round times
    for i, name in enumerate(topics.STATE_FIELDS):
        expected = np.where(np.isfinite(values[:, i]), values[:, i], np.nan)
        np.testing.assert_array_equal(table[name], expected)  # exact float64 round trip
    assert np.isnan(table["north_m"][3]) and np.isnan(table["vd_m_s"][4])
    assert np.isnan(table["qx"][5])
    assert np.count_nonzero(np.isnan(np.column_stack(list(table.values())))) == 3
    # log_time is the flight time in ns
    np.testing.assert_allclose(art.times(topics.STATE), t, rtol=0, atol=1e-9)

    solver = art.table(topics.SOLVER)
    assert solver["sqp_iterations"][0] == 3.0 and solver["fallback"][0] == 0.0
    assert solver["primal_residual"][0] == 1e-9


def test_non_finite_values_are_json_null_and_never_nan_tokens(tmp_path):
    path = tmp_path / "nan.mcap"
    with ArtifactWriter(path, kind="sim") as w:
        w.write_row(topics.INPUT, topics.INPUT_SCHEMA, topics.INPUT_FIELDS,
                    [np.nan, np.inf, -np.inf, 0.25], 1.5)
        w.write_message("/fwctl/extra", "fwctl.Extra", {"a": float("nan"), "b": [1.0, np.inf]},
                        1.5)
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[JsonDecoderFactory()])
        raw = {ch.topic: msg.data for _, ch, msg in reader.iter_messages()}
    for data in raw.values():
        for token in (b"NaN", b"Infinity", b"nan", b"inf"):
            assert token not in data
        json.loads(data)  # strict JSON
    row = json.loads(raw[topics.INPUT])
    assert row == {"t_s": 1.5, "delta_t": None, "delta_e_rad": None, "delta_a_rad": None,
                   "delta_r_rad": 0.25}
    assert json.loads(raw["/fwctl/extra"]) == {"a": None, "b": [1.0, None]}
    table = read_artifact(path).table(topics.INPUT)
    assert np.isnan(table["delta_t"][0]) and table["delta_r_rad"][0] == 0.25


def test_header_profile_library_zstd_chunks_and_decoder_factory(tmp_path):
    path = tmp_path / "h.mcap"
    t, values = _state_rows(50)
    with ArtifactWriter(path, kind="plan") as w:
        for k in range(len(t)):
            w.write_row(topics.STATE, topics.STATE_SCHEMA, topics.STATE_FIELDS, values[k], t[k])
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[JsonDecoderFactory()])
        header = reader.get_header()
        assert header.profile == ""
        assert header.library == f"fwctl {__version__}"
        summary = reader.get_summary()
        assert summary.chunk_indexes and all(c.compression == "zstd"
                                             for c in summary.chunk_indexes)
        assert sum(c.compressed_size for c in summary.chunk_indexes) < 0.8 * sum(
            c.uncompressed_size for c in summary.chunk_indexes)
        (schema,) = summary.schemas.values()
        assert schema.encoding == "jsonschema" and schema.name == topics.STATE_SCHEMA
        assert list(json.loads(schema.data)["properties"]) == ["t_s", *topics.STATE_FIELDS]
        decoded = [(m.log_time, d) for _, _, m, d in reader.iter_decoded_messages()]
    assert len(decoded) == 50
    assert decoded[7][0] == round(t[7] * 1e9)
    assert decoded[7][1]["roll_rad"] == values[7, topics.STATE_FIELDS.index("roll_rad")]
    assert JsonDecoderFactory().decoder_for("cbor", None) is None


def test_messages_come_back_in_time_order(tmp_path):
    path = tmp_path / "order.mcap"
    with ArtifactWriter(path, kind="sim") as w:
        for t in (2.0, 0.5, 1.0):
            w.write_message(topics.LOG, "foxglove.Log", fx.log_message(t, "info", f"t={t}"), t)
    msgs = read_artifact(path).messages(topics.LOG)
    assert [t for t, _ in msgs] == [0.5, 1.0, 2.0]
    assert [m["message"] for _, m in msgs] == ["t=0.5", "t=1.0", "t=2.0"]


def test_records_outside_chunks_read_as_in_chunks(tmp_path):
    """fwctl reads the MCAP records itself: messages, schemas, channels, metadata and attachments
    at the top level (an mcap writer without chunking puts them there) read as fwctl's chunked
    ones do; the header's profile is read from a file's first bytes."""
    path = tmp_path / "unchunked.mcap"
    t, values = _state_rows(5)
    with open(path, "wb") as f:
        w = Writer(f, use_chunking=False)
        w.start(profile="", library=f"fwctl {__version__}")
        sid = w.register_schema(topics.STATE_SCHEMA, "jsonschema",
                                json.dumps(flat_schema(topics.STATE_SCHEMA, topics.STATE_FIELDS)).encode())
        cid = w.register_channel(topics.STATE, "json", sid)
        for k in (0, 2, 1, 3, 4):  # out of time order
            row = {"t_s": t[k], **dict(zip(topics.STATE_FIELDS, values[k]))}
            w.add_message(cid, round(t[k] * 1e9), encode_json(row), round(t[k] * 1e9))
        w.add_metadata(topics.METADATA_RUN, {"kind": "sim", "aircraft": "x8"})
        w.add_attachment(0, 0, topics.ATTACHMENT_AIRCRAFT, "application/toml", b"name = 'x8'\n")
        w.finish()
    art = read_artifact(path)
    assert not art.truncated and art.kind == "sim" and art.metadata[topics.METADATA_RUN]["aircraft"] == "x8"
    assert art.attachments == {topics.ATTACHMENT_AIRCRAFT: b"name = 'x8'\n"}
    assert art.count(topics.STATE) == 5
    table = art.table(topics.STATE)
    np.testing.assert_array_equal(table["t_s"], t)
    np.testing.assert_array_equal(np.column_stack([table[f] for f in topics.STATE_FIELDS]), values)

    assert header_profile(path.read_bytes()[:64]) == ""
    ros2 = tmp_path / "ros2.mcap"
    with open(ros2, "wb") as f:
        w = Writer(f)
        w.start(profile=ROS2_PROFILE, library="rosbag2")
        w.finish()
    assert header_profile(ros2.read_bytes()[:64]) == ROS2_PROFILE
    assert header_profile(b"ULog\x01\x12\x35") is None and header_profile(path.read_bytes()[:12]) is None


def test_writer_rejects_inconsistent_use(tmp_path):
    w = ArtifactWriter(tmp_path / "bad.mcap", kind="sim")
    try:
        with pytest.raises(ValueError, match="values for"):
            w.write_row(topics.INPUT, topics.INPUT_SCHEMA, topics.INPUT_FIELDS, [1.0, 2.0], 0.0)
        with pytest.raises(ValueError, match="flight time"):
            w.write_row(topics.INPUT, topics.INPUT_SCHEMA, topics.INPUT_FIELDS, [0.0] * 4, -0.1)
        with pytest.raises(ValueError, match="flight time"):
            w.write_message(topics.LOG, "foxglove.Log", fx.log_message(0, 2, "x"), math.nan)
        w.write_row(topics.INPUT, topics.INPUT_SCHEMA, topics.INPUT_FIELDS, [0.0] * 4, 0.0)
        with pytest.raises(ValueError, match="fields"):
            w.write_row(topics.INPUT, topics.INPUT_SCHEMA, topics.COMMAND_FIELDS, [0.0] * 8, 0.1)
        with pytest.raises(ValueError, match="already carries schema"):
            w.write_row(topics.INPUT, topics.COMMAND_SCHEMA, topics.COMMAND_FIELDS, [0.0] * 8, 0.1)
        with pytest.raises(TypeError):
            w.add_metadata("x", {"n": 3})
        with pytest.raises(ValueError, match="t_s"):
            w.write_row("/x", "fwctl.X", ("t_s", "a"), [0.0, 1.0], 0.0)
    finally:
        w.close()
    with pytest.raises(RuntimeError, match="closed"):
        w.write_row(topics.INPUT, topics.INPUT_SCHEMA, topics.INPUT_FIELDS, [0.0] * 4, 0.2)
    assert read_artifact(tmp_path / "bad.mcap").count(topics.INPUT) == 1


# --- Foxglove schemas ---------------------------------------------------------------------------


def _foxglove_problems(schema, where="$"):
    """Independent walk of Foxglove's rules: objects have type+properties, no array of
    arrays, no "null" (or list) type anywhere."""
    problems = []
    if isinstance(schema, dict):
        kind = schema.get("type")
        if isinstance(kind, list) or kind == "null":
            problems.append(f"{where}: type {kind!r}")
        if kind == "object" or "properties" in schema:
            if kind != "object" or not isinstance(schema.get("properties"), dict):
                problems.append(f"{where}: object without type+properties")
        if kind == "array":
            items = schema.get("items")
            if not isinstance(items, dict) or items.get("type") in ("array", None) \
                    and "oneOf" not in items:
                problems.append(f"{where}: array items {items!r}")
        if "properties" in schema and isinstance(schema["properties"], dict):
            for name, sub in schema["properties"].items():
                if "type" not in sub and "oneOf" not in sub:
                    problems.append(f"{where}.{name}: field without a type")
        for key, sub in schema.items():
            if key in ("properties",):
                for name, s in sub.items():
                    problems += _foxglove_problems(s, f"{where}.{name}")
            elif key == "items":
                problems += _foxglove_problems(sub, f"{where}[]")
            elif key == "oneOf":
                for alt in sub:
                    if not isinstance(alt.get("const"), int):
                        problems.append(f"{where}: non-numeric enum")
    return problems


def _builder_messages():
    pts = np.column_stack([np.linspace(0, 100, 11), np.linspace(0, 20, 11), -np.ones(11) * 50])
    quats = np.tile([0.9, 0.1, -0.2, 0.3], (11, 1))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    return {
        "foxglove.FrameTransform": fx.frame_transform_world_ned(0.0),
        "foxglove.PoseInFrame": fx.pose_in_frame(1.25, [10.0, -3.0, -100.0], quats[0]),
        "foxglove.PosesInFrame": fx.poses_in_frame(0.0, pts, quats),
        "foxglove.SceneUpdate": fx.line_strip_scene(2.5, "horizon", pts, (0.1, 0.8, 0.2, 1.0)),
        "foxglove.LocationFix": fx.location_fix(3.0, 47.397742, 8.545594, 488.0),
        "foxglove.GeoJSON": fx.geojson_line([47.0, 47.001], [8.0, 8.001], [500.0, 510.0]),
        "foxglove.Log": fx.log_message(4.0, "warning", "solver fell back"),
    }


def test_foxglove_messages_validate_against_their_schemas_in_the_file(tmp_path):
    path = tmp_path / "fox.mcap"
    messages = _builder_messages()
    assert set(messages) == set(fx.FOXGLOVE_SCHEMA_NAMES)
    with ArtifactWriter(path, kind="sim") as w:
        for i, (name, msg) in enumerate(messages.items()):
            w.write_message(f"/t{i}", name, msg, float(i))
    art = read_artifact(path)
    for i, (name, msg) in enumerate(messages.items()):
        schema = art.schemas[name]
        assert schema == fx.foxglove_schema(name)
        assert schema["title"] == name
        jsonschema.Draft202012Validator.check_schema(schema)
        (_, stored), = art.messages(f"/t{i}")
        assert stored == json.loads(json.dumps(msg))
        jsonschema.Draft202012Validator(schema).validate(stored)
        jsonschema.Draft7Validator(schema).validate(stored)


def test_validation_catches_a_wrong_message():
    schema = fx.foxglove_schema("foxglove.PoseInFrame")
    bad = fx.pose_in_frame(0.0, [1.0, 2.0, 3.0], [1.0, 0.0, 0.0, 0.0])
    bad["pose"]["position"]["x"] = "north"
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.Draft202012Validator(schema).validate(bad)
    log = fx.log_message(0.0, "info", "x")
    log["level"] = 9
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.Draft202012Validator(fx.foxglove_schema("foxglove.Log")).validate(log)


def test_every_registered_schema_follows_foxglove_rules(tmp_path):
    path = tmp_path / "all.mcap"
    geometry = {"n_segments": 2, "name": "figure8", "closed": True,
                "control_points": [{"x": 0.0, "y": 1.0, "z": -50.0},
                                   {"x": 5.0, "y": 2.0, "z": -50}],
                "durations_s": [4.0, 5.5], "segment": {"order": 7, "kind": "bernstein"}}
    with ArtifactWriter(path, kind="plan") as w:
        for i, (name, msg) in enumerate(_builder_messages().items()):
            w.write_message(f"/t{i}", name, msg, 0.0)
        for topic, schema, fields in (
                (topics.STATE, topics.STATE_SCHEMA, topics.STATE_FIELDS),
                (topics.REFERENCE, topics.REFERENCE_SCHEMA, topics.REFERENCE_FIELDS),
                (topics.COMMAND, topics.COMMAND_SCHEMA, topics.COMMAND_FIELDS),
                (topics.WIND, topics.WIND_SCHEMA, topics.WIND_FIELDS),
                (topics.SOLVER, topics.SOLVER_SCHEMA, topics.SOLVER_FIELDS),
                (topics.SENSORS, topics.SENSORS_SCHEMA, topics.SENSORS_FIELDS)):
            w.write_row(topic, schema, fields, np.zeros(len(fields)), 0.0)
        w.write_message(topics.PLAN_GEOMETRY, "fwctl.PlanGeometry", geometry, 0.0)
    art = read_artifact(path)
    assert len(art.schemas) == len(fx.FOXGLOVE_SCHEMA_NAMES) + 6 + 1
    for name, schema in art.schemas.items():
        assert _foxglove_problems(schema) == [], name
        assert fx.foxglove_schema_problems(schema) == [], name
    # the inferred schema describes the message it came from
    (_, stored), = art.messages(topics.PLAN_GEOMETRY)
    jsonschema.Draft202012Validator(art.schemas["fwctl.PlanGeometry"]).validate(stored)
    items = art.schemas["fwctl.PlanGeometry"]["properties"]["control_points"]["items"]
    assert items["type"] == "object" and set(items["properties"]) == {"x", "y", "z"}


def test_rule_checker_and_writer_reject_schemas_foxglove_cannot_show(tmp_path):
    bad_schemas = {
        "array of arrays": {"type": "object", "properties": {
            "p": {"type": "array", "items": {"type": "array", "items": {"type": "number"}}}}},
        "null type": {"type": "object", "properties": {"a": {"type": "null"}}},
        "type list": {"type": "object", "properties": {"a": {"type": ["number", "null"]}}},
        "no properties": {"type": "object", "properties": {"o": {"type": "object"}}},
        "no object type": {"properties": {"a": {"type": "number"}}},
    }
    for label, schema in bad_schemas.items():
        assert fx.foxglove_schema_problems(schema), label
        assert _foxglove_problems(schema), label
    with ArtifactWriter(tmp_path / "r.mcap", kind="plan") as w:
        for i, schema in enumerate(bad_schemas.values()):
            with pytest.raises(ValueError, match="not usable by Foxglove"):
                w.write_message(f"/b{i}", f"fwctl.Bad{i}", {"a": 1.0}, 0.0, schema=schema)
        with pytest.raises(ValueError, match="arrays of arrays"):
            w.write_message("/pts", "fwctl.Points", {"p": [[0.0, 1.0], [2.0, 3.0]]}, 0.0)
        with pytest.raises(ValueError, match="arrays of arrays"):
            w.write_message("/pts", "fwctl.Points", {"p": np.zeros((3, 2))}, 0.0)
    with pytest.raises(ValueError, match="mixes"):
        infer_schema("fwctl.Mixed", {"a": [1.0, "x"]})


def test_world_ned_transform_maps_ned_axes_to_enu():
    msg = fx.frame_transform_world_ned(0.0)
    assert msg["parent_frame_id"] == "world" and msg["child_frame_id"] == "ned"
    r = msg["rotation"]
    assert (r["x"], r["y"], r["z"], r["w"]) == pytest.approx((math.sqrt(0.5), math.sqrt(0.5), 0, 0))
    x, y, z, w = r["x"], r["y"], r["z"], r["w"]
    rot = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    north, east, down = np.eye(3)
    enu_east, enu_north, enu_up = np.eye(3)
    np.testing.assert_allclose(rot @ north, enu_north, atol=1e-15)
    np.testing.assert_allclose(rot @ east, enu_east, atol=1e-15)
    np.testing.assert_allclose(rot @ down, -enu_up, atol=1e-15)


def test_builders_convert_quaternion_order_and_timestamps():
    pose = fx.pose_in_frame(12.000000001, [1.0, 2.0, 3.0], [0.5, 0.1, 0.2, 0.3])
    assert pose["frame_id"] == "ned"
    assert pose["timestamp"] == {"sec": 12, "nsec": 1}
    assert pose["pose"]["orientation"] == {"x": 0.1, "y": 0.2, "z": 0.3, "w": 0.5}
    assert pose["pose"]["position"] == {"x": 1.0, "y": 2.0, "z": 3.0}
    assert fx.foxglove_time(1.25) == {"sec": 1, "nsec": 250_000_000}
    with pytest.raises(ValueError):
        fx.foxglove_time(-1.0)

    p = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
    q = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    poses = fx.poses_in_frame(0.0, p, q)["poses"]
    assert [pp["position"]["y"] for pp in poses] == [2.0, 5.0]
    assert poses[0]["orientation"] == {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    assert poses[1]["orientation"] == {"x": 0.0, "y": 0.0, "z": 1.0, "w": 0.0}
    with pytest.raises(ValueError, match="shape"):
        fx.poses_in_frame(0.0, p, q[:1])

    a = fx.line_strip_scene(0.0, "horizon", p, (1, 0, 0, 1))
    b = fx.line_strip_scene(0.01, "horizon", p + 1.0, (1, 0, 0, 1))
    (ea,), (eb,) = a["entities"], b["entities"]
    assert ea["id"] == eb["id"] == "horizon"
    (line,) = eb["lines"]
    assert line["type"] == fx.LINE_TYPES["LINE_STRIP"] == 0
    assert line["points"][1] == {"x": 5.0, "y": 6.0, "z": 7.0}
    assert line["color"] == {"r": 1.0, "g": 0.0, "b": 0.0, "a": 1.0}
    assert all(eb[k] == [] for k in fx.SCENE_PRIMITIVE_LISTS if k != "lines")

    fix = fx.location_fix(0.0, 47.5, 8.5, 400.0)
    assert (fix["latitude"], fix["longitude"], fix["altitude"]) == (47.5, 8.5, 400.0)
    assert fix["position_covariance"] == [0.0] * 9
    assert fx.log_message(0.0, "error", "x")["level"] == 4
    assert fx.log_message(0.0, 1, "x")["level"] == 1
    with pytest.raises(ValueError):
        fx.log_message(0.0, "loud", "x")


# --- metadata and attachments -------------------------------------------------------------------


def test_metadata_and_attachments_round_trip(tmp_path):
    path = tmp_path / "meta.mcap"
    toml = b'name = "aerosonde"\nmass_kg = 13.5\n'
    blob = bytes(range(256)) * 3
    with ArtifactWriter(path, kind="sim", metadata={"aircraft": "aerosonde",
                                                    "command_line": "fwctl sim a.toml"}) as w:
        w.attach(topics.ATTACHMENT_AIRCRAFT, toml, "application/toml")
        w.attach("blob.bin", blob, "application/octet-stream")
        w.add_metadata("fwctl.scenario", {"wind": "dryden-light", "seed": "7"})
        w.add_metadata(topics.METADATA_RUN, {"status": "completed"})
        with pytest.raises(ValueError, match="already"):
            w.attach("blob.bin", b"", "application/octet-stream")
        w.write_row(topics.WIND, topics.WIND_SCHEMA, topics.WIND_FIELDS, np.ones(6), 0.0)
    art = read_artifact(path)
    assert art.attachments == {topics.ATTACHMENT_AIRCRAFT: toml, "blob.bin": blob}
    assert art.metadata["fwctl.scenario"] == {"wind": "dryden-light", "seed": "7"}
    run = art.metadata[topics.METADATA_RUN]
    assert run == {"command_line": "fwctl sim a.toml", "fwctl_version": __version__,
                   "kind": "sim", "aircraft": "aerosonde", "status": "completed"}
    assert art.kind == "sim"
    with pytest.raises(ValueError):
        ArtifactWriter(tmp_path / "k.mcap", kind="sim", metadata={"kind": "plan"})
    assert not (tmp_path / "k.mcap.partial").exists()


def test_default_command_line_comes_from_argv(tmp_path, monkeypatch):
    monkeypatch.setattr("sys.argv", ["fwctl", "plan", "my file.toml"])
    with ArtifactWriter(tmp_path / "c.mcap", kind="plan"):
        pass
    run = read_artifact(tmp_path / "c.mcap").metadata[topics.METADATA_RUN]
    assert run["command_line"] == "fwctl plan 'my file.toml'"


# --- atomic writes ------------------------------------------------------------------------------


def _write_inputs(w: ArtifactWriter, n: int) -> None:
    for k in range(n):
        w.write_row(topics.INPUT, topics.INPUT_SCHEMA, topics.INPUT_FIELDS,
                    [0.5, -0.01 * k, 0.0, 0.001 * k], 0.01 * k)


def test_nothing_at_path_until_close(tmp_path):
    path = tmp_path / "atomic.mcap"
    w = ArtifactWriter(str(path), kind="sim")
    _write_inputs(w, 10)
    assert not path.exists()
    assert (tmp_path / "atomic.mcap.partial").exists()
    assert w.close() == path
    assert w.close() == path  # idempotent
    assert path.exists() and not (tmp_path / "atomic.mcap.partial").exists()
    assert read_artifact(path).count(topics.INPUT) == 10


def test_abort_leaves_nothing(tmp_path):
    path = tmp_path / "aborted.mcap"
    w = ArtifactWriter(path, kind="sim")
    _write_inputs(w, 10)
    w.abort()
    assert list(tmp_path.iterdir()) == []
    assert w.close() is None and w.closed


def test_exception_inside_with_leaves_nothing_and_propagates(tmp_path):
    path = tmp_path / "failed.mcap"
    with pytest.raises(ZeroDivisionError):
        with ArtifactWriter(path, kind="sim") as w:
            _write_inputs(w, 10)
            _ = 1 / 0
    assert list(tmp_path.iterdir()) == []


def test_keyboard_interrupt_inside_with_leaves_valid_file(tmp_path):
    path = tmp_path / "interrupted.mcap"
    with pytest.raises(KeyboardInterrupt):
        with ArtifactWriter(path, kind="sim", chunk_size=4096) as w:
            _write_inputs(w, 500)
            raise KeyboardInterrupt
    assert sorted(p.name for p in tmp_path.iterdir()) == ["interrupted.mcap"]
    art = read_artifact(path)
    assert not art.truncated
    table = art.table(topics.INPUT)
    assert table["t_s"].size == 500
    np.testing.assert_allclose(table["delta_r_rad"], 0.001 * np.arange(500))


def test_close_from_keyboard_interrupt_handler(tmp_path):
    path = tmp_path / "handler.mcap"
    w = ArtifactWriter(path, kind="sim")
    try:
        _write_inputs(w, 20)
        raise KeyboardInterrupt
    except KeyboardInterrupt:
        w.close()
    assert read_artifact(path).count(topics.INPUT) == 20


@pytest.mark.skipif(threading.current_thread() is not threading.main_thread()
                    or signal.getsignal(signal.SIGINT) is not signal.default_int_handler,
                    reason="needs the default SIGINT handler in the main thread")
def test_sigint_during_a_write_is_held_until_the_record_is_complete(tmp_path):
    path = tmp_path / "sigint.mcap"
    w = ArtifactWriter(path, kind="sim")
    _write_inputs(w, 5)
    real_add = w._writer.add_message

    def add_with_interrupt(*args):
        signal.raise_signal(signal.SIGINT)  # arrives in the middle of writing the record
        return real_add(*args)

    w._writer.add_message = add_with_interrupt
    with pytest.raises(KeyboardInterrupt):
        w.write_row(topics.INPUT, topics.INPUT_SCHEMA, topics.INPUT_FIELDS, [1, 2, 3, 4], 0.05)
    w._writer.add_message = real_add
    w.close()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # handler restored
    table = read_artifact(path).table(topics.INPUT)
    assert table["t_s"].size == 6
    assert table["delta_r_rad"][-1] == 4.0


# --- damaged, foreign and missing files ---------------------------------------------------------


def _multi_chunk_file(path: Path, n: int = 3000) -> None:
    with ArtifactWriter(path, kind="sim", chunk_size=16384) as w:
        w.attach(topics.ATTACHMENT_AIRCRAFT, b"name='x'\n", "application/toml")
        _write_inputs(w, n)


def test_truncated_file_recovers_complete_chunks_with_warning(tmp_path):
    path = tmp_path / "cut.mcap"
    _multi_chunk_file(path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.warns(TruncatedArtifactWarning, match="cut.mcap"):
        art = read_artifact(path)
    assert art.truncated
    table = art.table(topics.INPUT)
    n = table["t_s"].size
    assert 100 < n < 3000
    np.testing.assert_allclose(table["t_s"], 0.01 * np.arange(n))  # a clean prefix
    np.testing.assert_allclose(table["delta_e_rad"], -0.01 * np.arange(n))
    assert art.attachments[topics.ATTACHMENT_AIRCRAFT] == b"name='x'\n"

    with pytest.raises(ArtifactError, match="truncated") as err:
        read_artifact(path, allow_truncated=False)
    _one_line_naming(err, path)


def test_flush_makes_the_partial_file_readable_up_to_the_flush(tmp_path):
    """What a killed writer leaves: the .partial holds every record written before the last
    flush, readable by read_artifact (with a warning), although the chunk is far from full."""
    path = tmp_path / "live.mcap"
    w = ArtifactWriter(path, kind="sim")  # 1 MiB chunks: 250 rows fill a fraction of one
    _write_inputs(w, 250)
    w.flush()
    _write_inputs(w, 10)  # after the flush: in memory only
    partial = Path(f"{path}.partial")
    with pytest.warns(TruncatedArtifactWarning, match="written up to t = 2.49 s") as caught:
        art = read_artifact(partial)
    assert art.table(topics.INPUT)["t_s"].size == 250
    assert "file ends before its MCAP footer" in str(caught[0].message)
    w.close()
    assert read_artifact(path).table(topics.INPUT)["t_s"].size == 260


@pytest.mark.parametrize("cut", [0.3, 0.5, 0.9, 0.99])
def test_damage_is_described_without_library_internals(tmp_path, cut):
    """A cut anywhere is described in words ("file ends inside a record"), never by the MCAP
    library's exception text ("unpack requires a buffer of 8 bytes")."""
    path = tmp_path / "cut.mcap"
    _multi_chunk_file(path)
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * cut)])
    with pytest.warns(TruncatedArtifactWarning) as caught:
        read_artifact(path)
    text = str(caught[0].message)
    assert "unpack" not in text and "error:" not in text and "Exceeded" not in text, text
    assert re.search(r"\((file ends (before its MCAP footer|inside a record, before its MCAP "
                     r"footer)|a record's length runs past the end of the file)\)", text), text


def test_truncated_without_any_complete_chunk_is_an_error(tmp_path):
    path = tmp_path / "stub.mcap"
    _multi_chunk_file(path)
    data = path.read_bytes()
    for cut in (12, 40, 400):  # inside the header, after the run metadata, in the first chunk
        path.write_bytes(data[:cut])
        with pytest.raises(ArtifactError) as err:
            read_artifact(path)
        _one_line_naming(err, path)


def test_corrupted_chunk_is_reported_not_a_traceback(tmp_path):
    path = tmp_path / "flipped.mcap"
    _multi_chunk_file(path)
    with open(path, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert len(chunks) > 3
    third = chunks[2]
    data = bytearray(path.read_bytes())
    mid = third.chunk_start_offset + third.chunk_length // 2  # inside its compressed data
    data[mid:mid + 64] = bytes(64)
    path.write_bytes(bytes(data))
    with pytest.raises(ArtifactError, match="damaged") as err:
        read_artifact(path, allow_truncated=False)
    _one_line_naming(err, path)
    with pytest.warns(TruncatedArtifactWarning):
        art = read_artifact(path)
    n = art.table(topics.INPUT)["t_s"].size
    assert 0 < n < 3000
    np.testing.assert_allclose(art.table(topics.INPUT)["t_s"], 0.01 * np.arange(n))
    assert art.table(topics.INPUT)["t_s"][-1] * 1e9 <= chunks[1].message_end_time + 1


@pytest.mark.parametrize("content", [
    b"",
    b"just some text\nnot an mcap\n",
    np.random.default_rng(1).bytes(5000),
    b"\x89MCAP0\r\n" + np.random.default_rng(2).bytes(300),
])
def test_foreign_bytes_give_artifact_error(tmp_path, content):
    path = tmp_path / "foreign.mcap"
    path.write_bytes(content)
    with pytest.raises(ArtifactError) as err:
        read_artifact(path)
    _one_line_naming(err, path)


def _raw_mcap(path: Path, library: str, encoding: str) -> None:
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="", library=library)
        try:
            sid = w.register_schema("x", "jsonschema", b'{"type":"object","properties":{}}')
            cid = w.register_channel("/x", encoding, sid)
            w.add_message(cid, 0, b"{}", 0)
        finally:
            w.finish()


def test_mcap_from_another_writer_or_encoding_is_foreign(tmp_path):
    other = tmp_path / "other.mcap"
    _raw_mcap(other, "python mcap 1.6", "json")
    with pytest.raises(ArtifactError, match="not written by fwctl") as err:
        read_artifact(other)
    _one_line_naming(err, other)
    cbor = tmp_path / "cbor.mcap"
    _raw_mcap(cbor, f"fwctl {__version__}", "cbor")
    with pytest.raises(ArtifactError, match="cbor") as err:
        read_artifact(cbor)
    _one_line_naming(err, cbor)


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(ArtifactError, match="no such file") as err:
        read_artifact(tmp_path / "absent.mcap")
    _one_line_naming(err, tmp_path / "absent.mcap")
    with pytest.raises(ArtifactError):
        read_artifact(tmp_path)


def test_require_names_the_file_and_missing_topics(tmp_path):
    path = tmp_path / "partial_topics.mcap"
    with ArtifactWriter(path, kind="sim") as w:
        _write_inputs(w, 3)
    art = read_artifact(path)
    assert art.has(topics.INPUT) and not art.has(topics.STATE)
    assert art.require(topics.INPUT) is art
    with pytest.raises(ArtifactError) as err:
        art.require(topics.INPUT, topics.STATE, topics.WIND)
    text = _one_line_naming(err, path)
    assert topics.STATE in text and topics.WIND in text
    assert "missing topics /fwctl/state, /fwctl/wind" in text
    with pytest.raises(ArtifactError, match=topics.STATE):
        art.table(topics.STATE)
    with pytest.raises(ArtifactError, match="not a flat"):
        with ArtifactWriter(tmp_path / "fx.mcap", kind="sim") as w:
            w.write_message(topics.TF, "foxglove.FrameTransform",
                            fx.frame_transform_world_ned(), 0.0)
        read_artifact(tmp_path / "fx.mcap").table(topics.TF)


# --- speed --------------------------------------------------------------------------------------


def test_100k_rows_round_trip(tmp_path):
    """A sim-sized table (100k rows) round-trips exactly (speed is measured in benchmarks/, not here)."""
    path = tmp_path / "big.mcap"
    n = 100_000
    rng = np.random.default_rng(RNG_SEED)
    values = rng.normal(size=(n, len(topics.COMMAND_FIELDS)))
    t = np.arange(n) * 0.01
    with ArtifactWriter(path, kind="sim") as w:
        for k in range(n):
            w.write_row(topics.COMMAND, topics.COMMAND_SCHEMA, topics.COMMAND_FIELDS,
                        values[k], t[k])
    table = read_artifact(path).table(topics.COMMAND)
    np.testing.assert_array_equal(table["thrust_sp"], values[:, -1])
    np.testing.assert_array_equal(table["t_s"], t)


def test_write_rows_gives_the_messages_of_write_row_one_by_one(tmp_path):
    """The block path of write_rows (what every flight record uses) writes the same messages,
    byte for byte and at the same log times, as write_row called row by row; non-finite values
    become null in both, and with log_time_s every row is logged then."""
    from fwctl.io.mcap import write_rows

    rng = np.random.default_rng(1)
    fields = ("a_m", "b_m_s", "c_rad")
    t = np.arange(2500) * 0.01
    v = rng.standard_normal((t.size, 3))
    v[7, 1] = np.nan
    v[1500, 0] = np.inf
    for log_time in (None, 30.0):
        paths = [tmp_path / f"one_{log_time}.mcap", tmp_path / f"block_{log_time}.mcap"]
        with ArtifactWriter(paths[0], kind="sim", metadata={"command_line": "x"}) as w:
            for tk, row in zip(t, v):
                w.write_row("/r", "fwctl.Test", fields, row, float(tk), log_time_s=log_time)
        with ArtifactWriter(paths[1], kind="sim", metadata={"command_line": "x"}) as w:
            write_rows(w, "/r", "fwctl.Test", fields, t, v, log_time_s=log_time)
        msgs = []
        for p in paths:
            with open(p, "rb") as f:
                msgs.append([(m.log_time, m.publish_time, m.data) for _, _, m in make_reader(f).iter_messages()])
        assert len(msgs[0]) == t.size and msgs[0] == msgs[1]
        assert json.loads(msgs[1][7][2])["b_m_s"] is None and json.loads(msgs[1][1500][2])["a_m"] is None


def test_an_lz4_compressed_mcap_reads_like_zstd(tmp_path):
    """MCAP's other chunk codec: an fwctl artifact whose chunks are lz4 (fwctl writes zstd; the
    reader before fwctl's own record reader read both) reads the same."""
    pytest.importorskip("lz4")
    from mcap.writer import CompressionType

    from fwctl.io.mcap import LIBRARY

    path = tmp_path / "lz4.mcap"
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.LZ4)
        w.start(library=LIBRARY)
        sid = w.register_schema("fwctl.T", "jsonschema", b'{"type":"object"}')
        cid = w.register_channel("/t", "json", sid)
        for k in range(50):
            w.add_message(cid, k * 10_000_000, json.dumps({"t_s": k * 0.01, "x_m": float(k)}).encode(), k * 10_000_000)
        w.finish()
    rows = read_artifact(path).messages("/t")
    assert [r["x_m"] for _, r in rows] == [float(k) for k in range(50)]
