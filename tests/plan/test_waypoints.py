"""Waypoint readers (TOML, CSV, QGroundControl .plan)."""

import json

import numpy as np
import pytest

from fwctl.errors import ConfigError
from fwctl.model.geodesy import geodetic_to_ned
from fwctl.plan.waypoints import read_waypoints

ORIGIN = (47.397742, 8.545594, 488.0)


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_toml_local_and_geodetic(tmp_path):
    p = write(tmp_path, "wp.toml", """
closed = true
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
north_m = 200.0
east_m = 0.0
altitude_m = 120.0
speed_m_s = 20.0

[[waypoint]]
name = "tower"
lat_deg = 47.3990
lon_deg = 8.5470
altitude_m = 598.0
speed_m_s = 19.5
""")
    ws = read_waypoints(p)
    assert ws.closed and len(ws) == 3
    np.testing.assert_allclose(ws.ned[:2], [[0, 0, -100], [200, 0, -120]])
    np.testing.assert_allclose(ws.ned[2], geodetic_to_ned(47.3990, 8.5470, 598.0, ORIGIN))
    assert ws.ned[2, 2] == pytest.approx(-110.0)
    np.testing.assert_allclose(ws.speeds, [18.0, 20.0, 19.5])
    assert ws.origin == ORIGIN
    assert not read_waypoints(p, closed=False).closed


def test_csv_local_and_geodetic(tmp_path):
    p = write(tmp_path, "wp.csv", "# survey\nnorth_m,east_m,down_m,name\n0,0,-50,a\n100,0,-50,b\n100,100,-60,\n")
    ws = read_waypoints(p)
    np.testing.assert_allclose(ws.ned, [[0, 0, -50], [100, 0, -50], [100, 100, -60]])
    assert ws.speeds is None and ws.origin is None and not ws.closed
    g = write(tmp_path, "geo.csv", "lat_deg,lon_deg,altitude_m,speed_m_s\n47.397742,8.545594,588,20\n47.3990,8.5470,600,22\n")
    ws = read_waypoints(g)  # origin = first row
    np.testing.assert_allclose(ws.ned[0], 0.0, atol=1e-9)
    assert ws.origin == (47.397742, 8.545594, 588.0)
    np.testing.assert_allclose(ws.speeds, [20.0, 22.0])
    ws2 = read_waypoints(g, origin=ORIGIN)
    assert ws2.ned[0, 2] == pytest.approx(-100.0)


def qgc_plan(items, home=(47.397742, 8.545594, 488.0), cruise=None):
    mission = {"items": items, "plannedHomePosition": list(home), "version": 2, "firmwareType": 12}
    if cruise is not None:
        mission["cruiseSpeed"] = cruise
    return json.dumps({"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
                       "mission": mission, "geoFence": {}, "rallyPoints": {}})


def wp_item(lat, lon, alt, frame=3, seq=1):
    return {"type": "SimpleItem", "command": 16, "frame": frame, "autoContinue": True, "doJumpId": seq,
            "params": [0, 0, 0, None, lat, lon, alt], "AMSLAltAboveTerrain": None, "Altitude": alt,
            "AltitudeMode": 1}


def test_qgc_plan(tmp_path):
    items = [
        {"type": "SimpleItem", "command": 22, "frame": 3, "params": [15, 0, 0, None, 47.3978, 8.5456, 50]},
        wp_item(47.3985, 8.5460, 100.0),
        {"type": "SimpleItem", "command": 178, "frame": 2, "params": [0, 22.0, -1, 0, 0, 0, 0]},
        wp_item(47.3990, 8.5470, 600.0, frame=0),
        wp_item(47.3995, 8.5480, 120.0),
    ]
    p = write(tmp_path, "m.plan", qgc_plan(items, cruise=18.0))
    ws = read_waypoints(p)
    assert len(ws) == 3 and ws.origin == ORIGIN
    np.testing.assert_allclose(ws.ned[:, 2], [-100.0, -112.0, -120.0])
    np.testing.assert_allclose(ws.ned[0], geodetic_to_ned(47.3985, 8.5460, 588.0, ORIGIN))
    np.testing.assert_allclose(ws.speeds, [18.0, 22.0, 22.0])
    no_speed = write(tmp_path, "n.plan", qgc_plan(items[:2] + items[3:]))
    assert read_waypoints(no_speed).speeds is None


BAD_TOML = {
    "unknown_top": ("colour = 1\n[[waypoint]]\nnorth_m=0\neast_m=0\ndown_m=0\n", "colour"),
    "unknown_wp_key": ("[[waypoint]]\nnorth_m=0\neast_m=0\ndown_m=0\nheading=3\n"
                       "[[waypoint]]\nnorth_m=1\neast_m=0\ndown_m=0\n", "waypoint 1: unknown key(s) heading"),
    "missing_east": ("[[waypoint]]\nnorth_m=0\ndown_m=0\n[[waypoint]]\nnorth_m=1\neast_m=0\ndown_m=0\n",
                     "waypoint 1: missing east_m"),
    "both_down_alt": ("[[waypoint]]\nnorth_m=0\neast_m=0\ndown_m=0\naltitude_m=3\n"
                      "[[waypoint]]\nnorth_m=1\neast_m=0\ndown_m=0\n", "waypoint 1: give exactly one"),
    "one_waypoint": ("[[waypoint]]\nnorth_m=0\neast_m=0\ndown_m=0\n", "at least 2"),
    "duplicate": ("[[waypoint]]\nnorth_m=0\neast_m=0\ndown_m=0\n[[waypoint]]\nnorth_m=0\neast_m=0\ndown_m=0\n",
                  "waypoint 2: duplicates"),
    "nan": ("[[waypoint]]\nnorth_m=nan\neast_m=0\ndown_m=0\n[[waypoint]]\nnorth_m=1\neast_m=0\ndown_m=0\n",
            "waypoint 1: north_m is not finite"),
    "string": ("[[waypoint]]\nnorth_m='a'\neast_m=0\ndown_m=0\n[[waypoint]]\nnorth_m=1\neast_m=0\ndown_m=0\n",
               "must be a number"),
    "geo_without_origin": ("[[waypoint]]\nlat_deg=47\nlon_deg=8\naltitude_m=5\n"
                           "[[waypoint]]\nlat_deg=47.1\nlon_deg=8\naltitude_m=5\n", "[origin]"),
    "partial_speeds": ("[[waypoint]]\nnorth_m=0\neast_m=0\ndown_m=0\nspeed_m_s=20\n"
                       "[[waypoint]]\nnorth_m=1\neast_m=0\ndown_m=0\n", "waypoint 2: speed_m_s missing"),
    "origin_key": ("[origin]\nlat_deg=1\nlon_deg=2\nalt=3\n", "[origin]: unknown key(s) alt"),
    "syntax": ("[[waypoint]\n", "not valid TOML"),
}


@pytest.mark.parametrize("case", sorted(BAD_TOML))
def test_bad_toml(tmp_path, case):
    text, fragment = BAD_TOML[case]
    p = write(tmp_path, f"{case}.toml", text)
    with pytest.raises(ConfigError) as err:
        read_waypoints(p)
    assert str(p) in str(err.value) and fragment in str(err.value)


@pytest.mark.parametrize("text,fragment", [
    ("north_m,east_m,depth\n0,0,0\n1,0,0\n", "unknown column(s) depth"),
    ("north_m,east_m,down_m\n0,0,0\n1,0\n", "row 3: 2 fields"),
    ("north_m,east_m,down_m\n0,0,0\n1,x,0\n", "row 3: east_m is not a number"),
    ("north_m,east_m,down_m\n0,0,0\n0,0,0\n5,0,0\n", "row 3: duplicates"),
    ("north_m,east_m,down_m\n0,0,inf\n1,0,0\n", "row 2: down_m is not finite"),
    ("north_m,east_m,down_m\n0,0,0\n", "at least 2"),
    ("north_m,east_m\n0,0\n1,0\n", "row 2: give exactly one of down_m or altitude_m"),
])
def test_bad_csv(tmp_path, text, fragment):
    p = write(tmp_path, "bad.csv", text)
    with pytest.raises(ConfigError) as err:
        read_waypoints(p)
    assert str(p) in str(err.value) and fragment in str(err.value)


def test_bad_qgc_and_files(tmp_path):
    cases = [
        (json.dumps({"fileType": "Mission"}), "not a QGroundControl plan"),
        (qgc_plan([wp_item(47.3985, 8.546, 100.0)]), "at least 2"),
        (qgc_plan([wp_item(47.3985, 8.546, 100.0), {"type": "ComplexItem", "complexItemType": "survey"}]),
         "mission item 2: item type 'ComplexItem'"),
        (qgc_plan([wp_item(47.3985, 8.546, 100.0), wp_item(47.399, 8.547, 100.0, frame=10)]),
         "mission item 2: altitude frame 10"),
        (qgc_plan([wp_item(47.3985, 8.546, 100.0), wp_item(47.3985, 8.546, 100.0)]), "mission item 2: duplicates"),
        (qgc_plan([wp_item(47.3985, 8.546, 100.0), wp_item(None, 8.546, 100.0)]), "mission item 2: params[4]"),
        ("{not json", "not valid JSON"),
    ]
    for i, (text, fragment) in enumerate(cases):
        p = write(tmp_path, f"bad{i}.plan", text)
        with pytest.raises(ConfigError) as err:
            read_waypoints(p)
        assert str(p) in str(err.value) and fragment in str(err.value), (i, str(err.value))
    with pytest.raises(ConfigError, match="not found"):
        read_waypoints(tmp_path / "missing.toml")
    with pytest.raises(ConfigError, match="unknown waypoint file type"):
        read_waypoints(write(tmp_path, "wp.txt", "0 0 0"))


def test_closed_list_may_repeat_first_point(tmp_path):
    p = write(tmp_path, "loop.csv", "north_m,east_m,down_m\n0,0,-50\n100,0,-50\n100,100,-50\n0,0,-50\n")
    ws = read_waypoints(p, closed=True)
    assert len(ws) == 3 and ws.closed
    with pytest.raises(ConfigError, match="row 5: duplicates"):
        read_waypoints(write(tmp_path, "dup.csv", "north_m,east_m,down_m\n0,0,0\n1,0,0\n2,0,0\n2,0,0\n"))
