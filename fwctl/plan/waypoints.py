"""Waypoint files (TOML, CSV, QGroundControl ``.plan``).

Local frame: NED (m) at a geodetic origin (lat_deg, lon_deg, altitude_m); lat/lon waypoints are
converted by :func:`fwctl.model.geodesy.geodetic_to_ned` (the WGS-84 local tangent plane at the
origin; a waypoint at constant altitude stays at constant down).

TOML::

    closed = false                  # optional
    [origin]                        # needed for lat/lon waypoints
    lat_deg = 47.397742
    lon_deg = 8.545594
    altitude_m = 488.0              # AMSL
    [[waypoint]]
    north_m = 0.0
    east_m = 0.0
    down_m = -100.0                 # or altitude_m = 100.0 (above the origin/home)
    speed_m_s = 18.0                # optional, all or none
    [[waypoint]]
    lat_deg = 47.3990
    lon_deg = 8.5470
    altitude_m = 588.0              # AMSL with lat/lon

CSV: a header row naming the same columns (``north_m,east_m,down_m[,speed_m_s]`` or
``lat_deg,lon_deg,altitude_m[,speed_m_s]``; an optional ``name`` column); lat/lon files take
the ``origin`` argument or else the first row as origin.

QGroundControl ``.plan``: mission items with command 16 (NAV_WAYPOINT) give
params[4..6] = lat, lon, alt (frames 3/6: altitude relative to home, frames 0/5: AMSL); the
origin is ``plannedHomePosition`` (AMSL). DO_CHANGE_SPEED (178) items set the speed (params[1],
m/s) of the following waypoints, starting from ``cruiseSpeed`` when present.
"""

from __future__ import annotations

import csv
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fwctl.errors import ConfigError
from fwctl.model.geodesy import geodetic_to_ned

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_DO_CHANGE_SPEED = 178
_REL_ALT_FRAMES = {3, 6}  # MAV_FRAME_GLOBAL_RELATIVE_ALT(_INT)
_AMSL_FRAMES = {0, 5}  # MAV_FRAME_GLOBAL(_INT)

_WP_KEYS = {"north_m", "east_m", "down_m", "altitude_m", "lat_deg", "lon_deg", "speed_m_s", "name"}
_ORIGIN_KEYS = {"lat_deg", "lon_deg", "altitude_m"}
_TOP_KEYS = {"closed", "origin", "waypoint"}


@dataclass(frozen=True)
class WaypointSet:
    """Waypoints in local NED (m) with optional per-waypoint speeds (m/s) and geodetic origin
    ``(lat_deg, lon_deg, altitude_m AMSL)``."""

    ned: np.ndarray
    speeds: np.ndarray | None
    origin: tuple[float, float, float] | None
    closed: bool
    source: str = ""

    def __len__(self) -> int:
        return int(self.ned.shape[0])


# --- reading ------------------------------------------------------------------------------------
def _num(value, path, where: str, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: {key} must be a number, got {value!r}", path=path)
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f"{where}: {key} is not finite ({value!r})", path=path)
    return v


def _rows_to_set(rows: list[dict], path, origin, closed: bool, origin_from_first: bool) -> WaypointSet:
    """rows: dicts of numbers with a 'where' label; returns a validated WaypointSet."""
    if len(rows) < 2:
        raise ConfigError(f"needs at least 2 waypoints, found {len(rows)}", path=path)
    geodetic = ["lat_deg" in r or "lon_deg" in r for r in rows]
    if any(geodetic) and origin is None:
        if not origin_from_first:
            raise ConfigError("lat/lon waypoints need an [origin] table", path=path)
        first = rows[0]
        if not all(k in first for k in ("lat_deg", "lon_deg", "altitude_m")):
            raise ConfigError(f"{first['where']}: first row must be geodetic to serve as origin", path=path)
        origin = (first["lat_deg"], first["lon_deg"], first["altitude_m"])
    ned = np.empty((len(rows), 3))
    speeds = []
    for i, r in enumerate(rows):
        where = r["where"]
        if geodetic[i]:
            for key in ("lat_deg", "lon_deg", "altitude_m"):
                if key not in r:
                    raise ConfigError(f"{where}: missing {key}", path=path)
            for key in ("north_m", "east_m", "down_m"):
                if key in r:
                    raise ConfigError(f"{where}: {key} cannot be mixed with lat_deg/lon_deg", path=path)
            if not (-90.0 <= r["lat_deg"] <= 90.0 and -180.0 <= r["lon_deg"] <= 360.0):
                raise ConfigError(f"{where}: latitude/longitude out of range", path=path)
            ned[i] = geodetic_to_ned(r["lat_deg"], r["lon_deg"], r["altitude_m"], origin)
        else:
            for key in ("north_m", "east_m"):
                if key not in r:
                    raise ConfigError(f"{where}: missing {key}", path=path)
            has_d, has_a = "down_m" in r, "altitude_m" in r
            if has_d == has_a:
                raise ConfigError(f"{where}: give exactly one of down_m or altitude_m", path=path)
            ned[i] = (r["north_m"], r["east_m"], r["down_m"] if has_d else -r["altitude_m"])
        sp = r.get("speed_m_s")
        if sp is not None and not sp > 0:
            raise ConfigError(f"{where}: speed_m_s must be positive, got {sp}", path=path)
        speeds.append(sp)
    have = [s is not None for s in speeds]
    if any(have) and not all(have):
        missing = rows[have.index(False)]["where"]
        raise ConfigError(f"{missing}: speed_m_s missing (give it for all waypoints or none)", path=path)
    if closed and len(rows) > 2 and np.linalg.norm(ned[-1] - ned[0]) < 1e-6:
        ned, speeds, rows = ned[:-1], speeds[:-1], rows[:-1]
    steps = np.linalg.norm(np.diff(ned, axis=0), axis=1)
    if np.any(steps < 1e-6):
        i = int(np.argmax(steps < 1e-6))
        raise ConfigError(f"{rows[i + 1]['where']}: duplicates the previous waypoint", path=path)
    if closed and len(rows) < 3:
        raise ConfigError("a closed path needs at least 3 distinct waypoints", path=path)
    return WaypointSet(ned=ned, speeds=np.array(speeds, float) if all(have) else None,
                       origin=None if origin is None else tuple(float(x) for x in origin),
                       closed=bool(closed), source=str(path))


def _read_toml(path: Path, closed) -> WaypointSet:
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML: {exc}", path=path) from exc
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise ConfigError(f"unknown key(s) {', '.join(sorted(unknown))}", path=path)
    file_closed = data.get("closed", False)
    if not isinstance(file_closed, bool):
        raise ConfigError("closed must be true or false", path=path)
    origin = None
    if "origin" in data:
        o = data["origin"]
        if not isinstance(o, dict):
            raise ConfigError("[origin] must be a table", path=path)
        bad = set(o) - _ORIGIN_KEYS
        if bad:
            raise ConfigError(f"[origin]: unknown key(s) {', '.join(sorted(bad))}", path=path)
        for key in _ORIGIN_KEYS:
            if key not in o:
                raise ConfigError(f"[origin]: missing {key}", path=path)
        origin = tuple(_num(o[k], path, "[origin]", k) for k in ("lat_deg", "lon_deg", "altitude_m"))
    wps = data.get("waypoint")
    if not isinstance(wps, list):
        raise ConfigError("no [[waypoint]] entries", path=path)
    rows = []
    for i, w in enumerate(wps):
        where = f"waypoint {i + 1}"
        if not isinstance(w, dict):
            raise ConfigError(f"{where}: must be a table", path=path)
        bad = set(w) - _WP_KEYS
        if bad:
            raise ConfigError(f"{where}: unknown key(s) {', '.join(sorted(bad))}", path=path)
        row = {k: _num(v, path, where, k) for k, v in w.items() if k != "name"}
        row["where"] = where
        rows.append(row)
    return _rows_to_set(rows, path, origin, file_closed if closed is None else bool(closed), False)


def _read_csv(path: Path, closed, origin) -> WaypointSet:
    text = path.read_text(encoding="utf-8")
    reader = csv.reader(line for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#"))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise ConfigError("empty CSV file", path=path) from None
    bad = set(header) - _WP_KEYS
    if bad:
        raise ConfigError(f"header: unknown column(s) {', '.join(sorted(bad))}", path=path)
    if len(set(header)) != len(header):
        raise ConfigError("header: repeated column name", path=path)
    rows = []
    for n, rec in enumerate(reader, start=2):
        where = f"row {n}"
        if len(rec) != len(header):
            raise ConfigError(f"{where}: {len(rec)} fields, header has {len(header)}", path=path)
        row = {"where": where}
        for key, cell in zip(header, rec):
            cell = cell.strip()
            if key == "name" or cell == "":
                continue
            try:
                row[key] = _num(float(cell), path, where, key)
            except ValueError:
                raise ConfigError(f"{where}: {key} is not a number ({cell!r})", path=path) from None
        rows.append(row)
    return _rows_to_set(rows, path, origin, bool(closed), True)


def _read_qgc(path: Path, closed) -> WaypointSet:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ConfigError(f"not valid JSON: {exc}", path=path) from exc
    if not isinstance(data, dict) or data.get("fileType") != "Plan" or "mission" not in data:
        raise ConfigError("not a QGroundControl plan (fileType 'Plan' with a mission)", path=path)
    mission = data["mission"]
    home = mission.get("plannedHomePosition")
    if not (isinstance(home, list) and len(home) == 3):
        raise ConfigError("mission.plannedHomePosition must be [lat, lon, alt]", path=path)
    origin = tuple(_num(v, path, "plannedHomePosition", k) for v, k in zip(home, ("lat", "lon", "alt")))
    items = mission.get("items")
    if not isinstance(items, list):
        raise ConfigError("mission.items missing", path=path)
    speed = mission.get("cruiseSpeed") if any(
        isinstance(it, dict) and it.get("command") == MAV_CMD_DO_CHANGE_SPEED for it in items) else None
    rows = []
    for i, it in enumerate(items):
        where = f"mission item {i + 1}"
        if not isinstance(it, dict):
            raise ConfigError(f"{where}: must be an object", path=path)
        if it.get("type") != "SimpleItem":
            raise ConfigError(f"{where}: item type {it.get('type')!r} is not supported", path=path)
        cmd = it.get("command")
        params = it.get("params")
        if cmd in (MAV_CMD_DO_CHANGE_SPEED, MAV_CMD_NAV_WAYPOINT) and not (
                isinstance(params, list) and len(params) == 7):
            raise ConfigError(f"{where}: params must be a list of 7 values", path=path)
        if cmd == MAV_CMD_DO_CHANGE_SPEED:
            speed = _num(params[1], path, where, "params[1] (speed)")
            continue
        if cmd != MAV_CMD_NAV_WAYPOINT:
            continue
        frame = it.get("frame")
        lat = _num(params[4], path, where, "params[4] (latitude)")
        lon = _num(params[5], path, where, "params[5] (longitude)")
        alt = _num(params[6], path, where, "params[6] (altitude)")
        if frame in _REL_ALT_FRAMES:
            alt = alt + origin[2]
        elif frame not in _AMSL_FRAMES:
            raise ConfigError(f"{where}: altitude frame {frame!r} is not supported", path=path)
        row = {"where": where, "lat_deg": lat, "lon_deg": lon, "altitude_m": alt}
        if speed is not None:
            row["speed_m_s"] = _num(speed, path, where, "speed")
        rows.append(row)
    return _rows_to_set(rows, path, origin, bool(closed), False)


def read_waypoints(path, *, closed: bool | None = None, origin=None) -> WaypointSet:
    """Read a waypoint file by extension: ``.toml``, ``.csv`` or ``.plan`` (QGroundControl).

    ``closed`` overrides the file's ``closed`` key (TOML) or sets it (CSV, .plan; default
    False). ``origin`` (lat_deg, lon_deg, altitude_m) is used by lat/lon CSV files. A closed
    list may repeat its first waypoint at the end (the repeat is dropped). Raises ConfigError
    naming the file and the offending row or key.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError("waypoint file not found", path=p)
    ext = p.suffix.lower()
    try:
        if ext == ".toml":
            return _read_toml(p, closed)
        if ext == ".csv":
            return _read_csv(p, False if closed is None else closed, origin)
        if ext == ".plan":
            return _read_qgc(p, False if closed is None else closed)
    except UnicodeDecodeError as exc:
        raise ConfigError(f"not a text file: byte {exc.start} is not UTF-8 (expected a {ext} waypoint file)",
                          path=p) from None
    raise ConfigError(f"unknown waypoint file type {ext!r} (use .toml, .csv or .plan)", path=p)
