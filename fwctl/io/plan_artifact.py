"""Plan artifacts: writing a :class:`~fwctl.plan.plan.Plan` as MCAP and reading it back.

A plan MCAP holds ``/plan/geometry`` (one message: the path's control points, airspeed, nominal
wind and spacing, enough to re-evaluate the plan exactly), ``/plan/feasibility`` (the report),
``/plan/reference`` (dense reference rows), ``/reference/path`` and ``/tf`` for Foxglove, run
metadata and the aircraft TOML as an attachment (docs/mcap.md). :func:`read_plan_artifact` is
the one reader: the simulator takes the evaluable plan from it, scoring the reference rows.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fwctl.aircraft import aircraft_from_dict, load_aircraft
from fwctl.errors import ArtifactError
from fwctl.io import foxglove, topics
from fwctl.io.mcap import Artifact, ArtifactWriter, read_artifact, write_rows
from fwctl.plan.feasibility import FeasibilityReport
from fwctl.plan.path import BernsteinPath
from fwctl.plan.plan import DEFAULT_SPACING_M, Plan

PLAN_GEOMETRY_SCHEMA = "fwctl.PlanGeometry"
PLAN_FEASIBILITY_SCHEMA = "fwctl.Feasibility"
_PLAN_FORMAT = "fwctl.plan"
_PLAN_FORMAT_VERSION = 1
_PATH_POSES_MAX = 2000  # poses of the Foxglove path (decimated beyond)


def _geometry_message(plan: Plan) -> dict:
    w = plan.wind_ned_m_s
    return {
        "format": _PLAN_FORMAT, "version": _PLAN_FORMAT_VERSION, "aircraft": plan.aircraft.name,
        "airspeed_m_s": plan.airspeed_m_s,
        "time_law": {"kind": "constant_speed", "speed_m_s": plan.airspeed_m_s, "s0_m": 0.0},
        "sampling": "time", "wind_n_m_s": float(w[0]), "wind_e_m_s": float(w[1]), "wind_d_m_s": float(w[2]),
        "spacing_m": plan.spacing_m, "length_m": plan.length_m, "duration_s": plan.duration_s,
        "source": {k: v for k, v in plan.source.items()},
        "path": plan.path.to_dict(),
    }

def write_plan(plan: Plan, path, *, command_line: str | None = None) -> Path:
    """Write ``plan`` as an MCAP artifact (see docs/mcap.md): ``/plan/geometry`` (one message,
    enough to re-evaluate the plan exactly), ``/plan/reference`` (dense REFERENCE_FIELDS rows
    every :attr:`Plan.spacing_m` of arc length), ``/reference/path`` (foxglove.PosesInFrame),
    ``/tf`` (static world→ned), ``/plan/feasibility`` (one message), run metadata and the
    aircraft TOML attachment. Returns the path written."""
    table = plan.sample()
    meta = {"aircraft": plan.aircraft.name}
    if command_line is not None:
        meta["command_line"] = command_line
    with ArtifactWriter(str(path), kind="plan", metadata=meta) as wr:
        wr.write_message(topics.TF, "foxglove.FrameTransform", foxglove.frame_transform_world_ned(0.0), 0.0)
        wr.write_message(topics.PLAN_GEOMETRY, PLAN_GEOMETRY_SCHEMA, _geometry_message(plan), 0.0)
        rep = plan.feasibility.to_dict() if plan.feasibility is not None else {"feasible": True, "violations": []}
        wr.write_message(topics.PLAN_FEASIBILITY, PLAN_FEASIBILITY_SCHEMA, _feasibility_message(rep), 0.0)
        step = max(1, int(math.ceil(table["t_s"].size / _PATH_POSES_MAX)))
        pos = np.column_stack([table["north_m"], table["east_m"], table["down_m"]])[::step]
        quat = np.column_stack([table["qw"], table["qx"], table["qy"], table["qz"]])[::step]
        wr.write_message(topics.REFERENCE_PATH, "foxglove.PosesInFrame", foxglove.poses_in_frame(0.0, pos, quat), 0.0)
        values = np.column_stack([table[f] for f in topics.REFERENCE_FIELDS])
        write_rows(wr, topics.PLAN_REFERENCE, topics.REFERENCE_SCHEMA, topics.REFERENCE_FIELDS, table["t_s"], values)
        if plan.aircraft.path is not None and Path(plan.aircraft.path).is_file():
            wr.attach(topics.ATTACHMENT_AIRCRAFT, Path(plan.aircraft.path).read_bytes(), "application/toml")
    return Path(path)

def _feasibility_message(rep: dict) -> dict:
    out = dict(rep)
    out["describe"] = [v.describe() for v in FeasibilityReport.from_dict(rep).violations]
    return out

@dataclass(frozen=True)
class PlanArtifact:
    """A plan MCAP as read from ``path``: the :class:`~fwctl.io.mcap.Artifact` (topics,
    metadata, attachments), the checked reference table and the evaluable :class:`Plan`."""

    path: Path
    artifact: Artifact

    def reference(self) -> dict[str, np.ndarray]:
        """The ``/plan/reference`` table (``t_s`` and REFERENCE_FIELDS columns). Raises
        ArtifactError when the topic is missing, lacks positions or has fewer than 2 rows."""
        art, p = self.artifact, self.path
        if not art.has(topics.PLAN_REFERENCE):
            have = ", ".join(sorted(art.topics)) or "none"
            raise ArtifactError(f"not a plan: no {topics.PLAN_REFERENCE} topic (kind {art.kind!r}; "
                                f"topics: {have})", path=p)
        table = art.table(topics.PLAN_REFERENCE)
        missing = [f for f in ("north_m", "east_m", "down_m") if f not in table]
        if missing:
            raise ArtifactError(f"{topics.PLAN_REFERENCE} lacks fields {', '.join(missing)}", path=p)
        if len(table["t_s"]) < 2:
            raise ArtifactError(f"{topics.PLAN_REFERENCE} has fewer than 2 rows", path=p)
        return table

    def plan(self) -> Plan:
        """The evaluable :class:`Plan` from ``/plan/geometry``. The aircraft comes from the
        attached ``aircraft.toml`` (so the plan re-evaluates with the exact file it was made
        with). Raises ArtifactError if the file is not a plan written by :func:`write_plan`."""
        art, path = self.artifact, self.path
        if art.kind != "plan" or not art.has(topics.PLAN_GEOMETRY):
            raise ArtifactError(f"not an fwctl plan (kind {art.kind!r}; needs topic {topics.PLAN_GEOMETRY})",
                                path=path)
        (_, geo), = art.messages(topics.PLAN_GEOMETRY)[:1]
        if geo.get("format") != _PLAN_FORMAT or geo.get("version") != _PLAN_FORMAT_VERSION:
            raise ArtifactError(f"{topics.PLAN_GEOMETRY} is not a {_PLAN_FORMAT} v{_PLAN_FORMAT_VERSION} message",
                                path=path)
        try:
            bp = BernsteinPath.from_dict(geo["path"])
        except ArtifactError as exc:
            raise ArtifactError(exc.message, path=path) from None
        text = art.attachments.get(topics.ATTACHMENT_AIRCRAFT)
        if text is None:
            aircraft = load_aircraft(geo["aircraft"])
        else:
            try:
                aircraft = aircraft_from_dict(tomllib.loads(text.decode("utf-8")),
                                              path=f"{path}:{topics.ATTACHMENT_AIRCRAFT}", default_name=geo["aircraft"])
            except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
                raise ArtifactError(f"attached aircraft.toml is not valid TOML ({exc})", path=path) from None
        feas = None
        if art.has(topics.PLAN_FEASIBILITY):
            (_, fd), = art.messages(topics.PLAN_FEASIBILITY)[:1]
            try:
                feas = FeasibilityReport.from_dict(fd)
            except (KeyError, TypeError, ValueError) as exc:
                raise ArtifactError(f"malformed {topics.PLAN_FEASIBILITY} message ({exc})", path=path) from None
        try:
            wind = (float(geo["wind_n_m_s"]), float(geo["wind_e_m_s"]), float(geo["wind_d_m_s"]))
            return Plan(bp, aircraft, float(geo["airspeed_m_s"]), wind_ned_m_s=wind, feasibility=feas,
                        source=dict(geo.get("source", {})), spacing_m=float(geo.get("spacing_m", DEFAULT_SPACING_M)))
        except (KeyError, TypeError, ValueError) as exc:
            raise ArtifactError(f"malformed {topics.PLAN_GEOMETRY} message ({exc})", path=path) from None


def read_plan_artifact(path: str | os.PathLike[str], *, allow_truncated: bool = True) -> PlanArtifact:
    """Read a plan MCAP (the one reader of plan artifacts; see :class:`PlanArtifact` for what it
    holds). Raises ArtifactError for a missing, foreign or damaged file (a truncated one only
    with ``allow_truncated``)."""
    return PlanArtifact(Path(path), read_artifact(path, allow_truncated=allow_truncated))


def read_plan(path: str | os.PathLike[str]) -> Plan:
    """Read a plan artifact written by :func:`write_plan` back into an evaluable :class:`Plan`."""
    return read_plan_artifact(path).plan()
