"""Property-based fuzzing of every reader of user files: the aircraft loader (TOML text
mutations), the waypoint readers (TOML, CSV, QGroundControl .plan) and the MCAP, ULog, tlog and
DataFlash readers (byte flips, truncations, inserted bytes).

The property: a reader either returns or raises one of fwctl's own errors
(:class:`fwctl.errors.FwctlError`) with a one-line message naming the file. Any other exception
(a traceback for the user) fails. The budget is fixed and the examples derandomised, so CI runs
the same cases every time (a few seconds per reader).
"""

from __future__ import annotations

import json
import math
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fwctl.errors import FwctlError, FwctlWarning

BUDGET = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                  suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
REPO = Path(__file__).resolve().parents[2]


# what a library's exception says about itself, not about the file (it must not reach the user)
LIBRARY_INTERNALS = ("unpack requires", "buffer of", "index out of range", "object has no attribute",
                     "NoneType", "not subscriptable", "codec can't decode", "Traceback", "struct.error",
                     "(error:", "KeyError", "IndexError", "TypeError", "AttributeError")


def _holds(read, path: Path) -> None:
    """``read(path)`` returns or raises a one-line FwctlError naming the file, in words of its
    own (not a library's internals); so are the warnings it gives the user (FwctlWarning)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            read(path)
        except FwctlError as exc:
            _one_line_of_its_own(str(exc), path)
    for w in caught:
        if isinstance(w.message, FwctlWarning):
            _one_line_of_its_own(str(w.message), path)


def _one_line_of_its_own(text: str, path: Path) -> None:
    assert "\n" not in text, text
    assert str(path) in text or path.name in text, text
    leaked = [w for w in LIBRARY_INTERNALS if w in text]
    assert not leaked, text


# --- byte mutations -------------------------------------------------------------------------

@st.composite
def damaged(draw, data: bytes) -> bytes:
    """``data`` cut short, with bytes flipped, zeroed, overwritten or inserted (1–4 edits)."""
    out = bytearray(data)
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["cut", "flip", "zero", "random", "insert"]))
        if not out:
            break
        pos = draw(st.integers(0, len(out) - 1))
        if kind == "cut":
            del out[pos:]
        elif kind == "flip":
            out[pos] ^= 1 << draw(st.integers(0, 7))
        elif kind == "zero":
            n = draw(st.integers(1, 64))
            out[pos:pos + n] = bytes(len(out[pos:pos + n]))
        elif kind == "random":
            chunk = draw(st.binary(min_size=1, max_size=16))
            out[pos:pos + len(chunk)] = chunk
        else:
            out[pos:pos] = draw(st.binary(min_size=1, max_size=16))
    return bytes(out)


def _fuzz_bytes(tmp_path: Path, name: str, seed: bytes, read, max_examples: int = 60) -> None:
    path = tmp_path / name

    @settings(BUDGET, max_examples=max_examples)
    @given(damaged(seed))
    def run(data: bytes) -> None:
        path.write_bytes(data)
        _holds(read, path)

    run()


# --- text mutations -------------------------------------------------------------------------

_VALUES = ["0", "-1", "1e300", "-1e300", "nan", "inf", "-inf", '"text"', "[]", "[1, 2]", "{}",
           "true", "1e-300", "0.0", '""', "[[1]]", "9" * 40]


@st.composite
def mutated_toml(draw, text: str) -> str:
    """``text`` with 1–3 lines deleted, duplicated, cut, or with a value replaced by another
    kind of value (number, non-finite, string, array, table, boolean)."""
    lines = text.splitlines()
    for _ in range(draw(st.integers(1, 3))):
        if not lines:
            break
        i = draw(st.integers(0, len(lines) - 1))
        kind = draw(st.sampled_from(["delete", "duplicate", "value", "value", "cut", "char"]))
        if kind == "delete":
            del lines[i]
        elif kind == "duplicate":
            lines.insert(i, lines[i])
        elif kind == "value" and "=" in lines[i]:
            key = lines[i].split("=", 1)[0]
            lines[i] = f"{key}= {draw(st.sampled_from(_VALUES))}"
        elif kind == "cut":
            lines[i] = lines[i][:draw(st.integers(0, len(lines[i])))]
        elif lines[i]:
            j = draw(st.integers(0, len(lines[i]) - 1))
            lines[i] = lines[i][:j] + draw(st.sampled_from(list("=[]\"'#.,\\x0 "))) + lines[i][j + 1:]
    return "\n".join(lines) + "\n"


def _fuzz_text(tmp_path: Path, name: str, seed: str, read, strategy=mutated_toml,
               max_examples: int = 60) -> None:
    path = tmp_path / name

    @settings(BUDGET, max_examples=max_examples)
    @given(strategy(seed))
    def run(text: str) -> None:
        path.write_text(text, encoding="utf-8")
        _holds(read, path)

    run()


# --- the aircraft loader --------------------------------------------------------------------

@pytest.mark.parametrize("name", ["aerosonde", "x8"])
def test_fuzz_aircraft_loader(tmp_path, name):
    from fwctl.aircraft import load_aircraft

    seed = (REPO / "aircraft_params" / f"{name}.toml").read_text(encoding="utf-8")
    _fuzz_text(tmp_path, f"{name}_fuzz.toml", seed, load_aircraft, max_examples=80)


# --- the waypoint readers -------------------------------------------------------------------

WAYPOINTS_TOML = """closed = false
[origin]
lat_deg = 47.397742
lon_deg = 8.545594
altitude_m = 488.0

[[waypoint]]
north_m = 0.0
east_m = 0.0
down_m = -100.0
speed_m_s = 18.0

[[waypoint]]
north_m = 400.0
east_m = 0.0
down_m = -100.0

[[waypoint]]
lat_deg = 47.4
lon_deg = 8.55
altitude_m = 600.0
"""

WAYPOINTS_CSV = "# survey\nnorth_m,east_m,down_m,name\n0,0,-50,a\n300,0,-50,b\n300,300,-60,\n"
WAYPOINTS_GEO_CSV = "lat_deg,lon_deg,altitude_m,speed_m_s\n47.397742,8.545594,588,20\n47.3990,8.5470,600,22\n"


def _qgc_plan() -> str:
    items = [{"type": "SimpleItem", "command": 16, "frame": 3, "autoContinue": True, "doJumpId": i + 1,
              "params": [0, 0, 0, None, 47.3977 + 0.002 * i, 8.5456 + 0.001 * (i % 2), 100.0],
              "AMSLAltAboveTerrain": None, "Altitude": 100.0, "AltitudeMode": 1} for i in range(3)]
    mission = {"items": items, "plannedHomePosition": [47.397742, 8.545594, 488.0], "version": 2,
               "firmwareType": 12, "cruiseSpeed": 18.0}
    return json.dumps({"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
                       "mission": mission, "geoFence": {}, "rallyPoints": {}}, indent=1)


_CSV_CELLS = ["", "x", "nan", "inf", "-1e300", "1e300", "0", ",", "\"", "1,2", "\t"]


@st.composite
def mutated_csv(draw, text: str) -> str:
    """CSV text with cells replaced, rows deleted or duplicated, or characters inserted."""
    rows = [r.split(",") for r in text.splitlines()]
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(rows) - 1))
        kind = draw(st.sampled_from(["cell", "cell", "delete", "duplicate", "extra"]))
        if kind == "cell" and rows[i]:
            rows[i][draw(st.integers(0, len(rows[i]) - 1))] = draw(st.sampled_from(_CSV_CELLS))
        elif kind == "delete" and len(rows) > 1:
            del rows[i]
        elif kind == "duplicate":
            rows.insert(i, list(rows[i]))
        else:
            rows[i].append(draw(st.sampled_from(_CSV_CELLS)))
    return "\n".join(",".join(r) for r in rows) + "\n"


_JSON_VALUES = [None, 0, -1, 1e300, "x", [], {}, [None], True, float("nan")]


@st.composite
def mutated_json(draw, text: str) -> str:
    """A JSON document with values replaced by values of another kind, keys deleted, or the
    text cut short."""
    doc = json.loads(text)
    for _ in range(draw(st.integers(1, 3))):
        # walk to a random container
        node, path = doc, []
        for _depth in range(draw(st.integers(0, 6))):
            children = (list(node.keys()) if isinstance(node, dict)
                        else list(range(len(node))) if isinstance(node, list) else [])
            children = [c for c in children if isinstance(node[c], (dict, list))]
            if not children:
                break
            key = draw(st.sampled_from(children))
            node, path = node[key], path + [key]
        keys = list(node.keys()) if isinstance(node, dict) else list(range(len(node)))
        if not keys:
            continue
        key = draw(st.sampled_from(keys))
        if draw(st.booleans()) and isinstance(node, dict):
            del node[key]
        else:
            node[key] = draw(st.sampled_from(_JSON_VALUES))
    out = json.dumps(doc)
    if draw(st.integers(0, 4)) == 0:
        out = out[:draw(st.integers(0, len(out)))]
    return out


@pytest.mark.parametrize("name, seed, strategy", [
    ("wp.toml", WAYPOINTS_TOML, mutated_toml),
    ("wp.csv", WAYPOINTS_CSV, mutated_csv),
    ("geo.csv", WAYPOINTS_GEO_CSV, mutated_csv),
    ("mission.plan", _qgc_plan(), mutated_json),
], ids=["toml", "csv", "geodetic-csv", "qgc-plan"])
def test_fuzz_waypoint_readers(tmp_path, name, seed, strategy):
    from fwctl.plan.waypoints import read_waypoints

    def read(path):
        return read_waypoints(path, origin=(47.397742, 8.545594, 488.0))

    _fuzz_text(tmp_path, name, seed, read, strategy=strategy)


# --- the log and artifact readers -----------------------------------------------------------

def _small_flight(path: Path) -> Path:
    """A 4 s sim flight in small chunks (state, reference, input, wind at 25 Hz)."""
    from fwctl.io import topics
    from fwctl.io.mcap import ArtifactWriter

    meta = {"alpha_stall_rad": repr(math.radians(15.0)), "labels": json.dumps({"seed": 1}),
            "input_lower": json.dumps([0.0, -0.4, -0.4, -0.4]),
            "input_upper": json.dumps([1.0, 0.4, 0.4, 0.4])}
    with ArtifactWriter(path, kind="sim", metadata=meta, chunk_size=4096) as w:
        for i in range(100):
            t = 0.04 * i
            state = dict.fromkeys(topics.STATE_FIELDS, 0.0)
            state.update(north_m=20.0 * t, down_m=-100.0, vn_m_s=20.0, qw=1.0, airspeed_m_s=20.0,
                         alpha_rad=0.05)
            w.write_row(topics.STATE, topics.STATE_SCHEMA, topics.STATE_FIELDS,
                        [state[f] for f in topics.STATE_FIELDS], t)
            ref = dict.fromkeys(topics.REFERENCE_FIELDS, 0.0)
            ref.update(s_m=20.0 * t, north_m=20.0 * t, down_m=-100.0, qw=1.0, airspeed_m_s=20.0)
            w.write_row(topics.REFERENCE, topics.REFERENCE_SCHEMA, topics.REFERENCE_FIELDS,
                        [ref[f] for f in topics.REFERENCE_FIELDS], t)
            w.write_row(topics.INPUT, topics.INPUT_SCHEMA, topics.INPUT_FIELDS, [0.5, 0.0, 0.0, 0.0], t)
            w.write_row(topics.WIND, topics.WIND_SCHEMA, topics.WIND_FIELDS, [0.0, 4.0, 0.0] * 2, t)
        w.attach(topics.ATTACHMENT_AIRCRAFT, b"name = 'x'\n", "application/toml")
    return path


def test_fuzz_mcap_flight_reader(tmp_path):
    """The reader ``score`` uses on a sim flight (read_artifact + flight_from_artifact)."""
    from fwctl.io.score_inputs import load_sim_flight

    seed = _small_flight(tmp_path / "seed.mcap").read_bytes()
    _fuzz_bytes(tmp_path, "flight.mcap", seed, load_sim_flight, max_examples=80)


def test_fuzz_mcap_plan_reader(tmp_path):
    """The reader ``sim --plan`` uses (read_plan: artifact, reference rows, plan)."""
    from fwctl.aircraft import load_aircraft
    from fwctl.io.plan_artifact import read_plan, write_plan
    from fwctl.plan.planner import make_plan

    plan = make_plan(load_aircraft("aerosonde"), shape="circle", shape_options={"radius_m": 150.0},
                     spacing_m=10.0)
    seed_path = tmp_path / "seed_plan.mcap"
    write_plan(plan, seed_path)
    _fuzz_bytes(tmp_path, "plan.mcap", seed_path.read_bytes(), read_plan, max_examples=15)


def _tlog_bytes() -> bytes:
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    out = bytearray()
    for k in range(30):
        boot_ms = 60_000 + 100 * k
        stamp = 1_700_000_000_000_000 + boot_ms * 1000
        msgs = [mavlink2.MAVLink_heartbeat_message(1, 3, 129, 10, 4, 3),
                mavlink2.MAVLink_attitude_message(boot_ms, 0.1, -0.05, 1.5, 0.01, 0.02, 0.03),
                mavlink2.MAVLink_vfr_hud_message(20.0, 21.0, 90, 50, 100.0, 0.0),
                mavlink2.MAVLink_wind_message(10.0, 4.0, 0.5),
                mavlink2.MAVLink_local_position_ned_message(boot_ms, 2.1 * k, 0.0, -100.0, 21.0, 0.0, 0.0)]
        for i, msg in enumerate(msgs):
            out += struct.pack(">Q", stamp + i) + msg.pack(mav)
    return bytes(out)


def _ulog_bytes(tmp_path: Path) -> bytes:
    from fwctl.io.ulog_writer import write_ulog

    n = 60
    t = 1_000_000 + np.arange(n, dtype=np.uint64) * 20_000
    path = tmp_path / "seed.ulg"
    write_ulog(path, {
        "vehicle_attitude": {"timestamp": t, "q": np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))},
        "vehicle_status": {"timestamp": t[:1], "vehicle_type": np.array([2], np.uint8),
                           "is_vtol": np.array([False])},
        "vehicle_local_position": {"timestamp": t, "x": np.linspace(0, 100, n), "y": np.zeros(n),
                                   "z": np.full(n, -100.0), "vx": np.full(n, 20.0),
                                   "vy": np.zeros(n), "vz": np.zeros(n)},
    })
    return path.read_bytes()


def _read_log(path):
    from fwctl.io.logs import read_log

    return read_log(path)


def test_fuzz_ulog_reader(tmp_path):
    _fuzz_bytes(tmp_path, "fuzz.ulg", _ulog_bytes(tmp_path), _read_log)


def test_fuzz_real_ulog_reader(tmp_path, fixture_log):
    """The committed real PX4 log (its first 64 kB: header, formats, the first data)."""
    seed = fixture_log("px4_fmuv4pro_quad_appended.ulg").read_bytes()[:65536]
    _fuzz_bytes(tmp_path, "real.ulg", seed, _read_log, max_examples=30)


def test_fuzz_tlog_reader(tmp_path):
    _fuzz_bytes(tmp_path, "fuzz.tlog", _tlog_bytes(), _read_log)


def _dataflash_bytes() -> bytes:
    """A small DataFlash log: the FMT table (FMT, ATT, MSG) and 40 attitude records of a plane."""
    def fmt(type_id: int, name: str, form: str, columns: str) -> bytes:
        length = 3 + struct.calcsize("<" + form.replace("Q", "Q").replace("Z", "64s").replace("N", "16s")
                                     .replace("n", "4s").replace("f", "f").replace("B", "B"))
        return (b"\xa3\x95\x80" + struct.pack("<BB4s16s64s", type_id, length, name.encode(),
                                              form.encode(), columns.encode()))

    out = bytearray(fmt(128, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns"))
    out += fmt(1, "ATT", "Qfff", "TimeUS,Roll,Pitch,Yaw")
    out += fmt(2, "MSG", "QZ", "TimeUS,Message")
    out += b"\xa3\x95\x02" + struct.pack("<Q64s", 1_000_000, b"ArduPlane V4.3.0")
    for k in range(40):
        out += b"\xa3\x95\x01" + struct.pack("<Qfff", 1_000_000 + 20_000 * k, 1.0, 2.0, 90.0)
    return bytes(out)


def test_fuzz_dataflash_reader(tmp_path, capfd):
    """pymavlink's DataFlash indexer prints from compiled code on every bad byte: none of it may
    reach the terminal (or a JSON result on stdout); it is a warning of the file."""
    from fwctl.io.logs import read_log

    seed = tmp_path / "seed.bin"
    seed.write_bytes(_dataflash_bytes())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert read_log(seed).format == "dataflash"
    _fuzz_bytes(tmp_path, "fuzz.bin", _dataflash_bytes(), _read_log)
    out, err = capfd.readouterr()
    assert out == "" and err == "", (out[-300:], err[-300:])
