"""The identification report artifact (``sysid.mcap`` of ``fwctl sysid --report``).

Topics (:mod:`fwctl.io.topics`): SYSID_FIT, one flat row per sample with, for every coefficient
group ``g`` (``C_L``, ``C_D``, ...), ``g_measured``, ``g_fitted`` and ``g_residual`` (-), then the
air data ``airspeed_m_s``, ``alpha_rad``, ``beta_rad``; SYSID_TABLE, one message whose ``json``
string holds the coefficient table and summary. Run metadata: ``aircraft`` (the identified
aircraft's name) and ``source_log``; the identified aircraft is attached as TOML.

Plain data in, no identification code here: :class:`SysidReport` is filled by the caller
(``sysid.report.report_data`` for a ``sysid`` result).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fwctl.aircraft import Aircraft, aircraft_to_toml
from fwctl.io import topics
from fwctl.io.mcap import ArtifactWriter, write_rows


@dataclass(frozen=True)
class GroupFitSeries:
    """One coefficient group over the samples: measured and fitted coefficient (n,) (-)."""

    measured: np.ndarray
    fitted: np.ndarray

    @property
    def residual(self) -> np.ndarray:
        """measured − fitted (n,) (-)."""
        return np.asarray(self.measured) - np.asarray(self.fitted)


@dataclass(frozen=True)
class SysidReport:
    """What the report holds. ``t_s`` (n,) s from log start (negative times are written at 0);
    ``fits``: group name -> :class:`GroupFitSeries` on ``t_s``, in column order; air data
    ``airspeed_m_s`` (n,) m/s, ``alpha_rad`` and ``beta_rad`` (n,); ``summary``: the JSON-ready
    coefficient table and summary; ``aircraft``: the identified aircraft; ``source_log``: the
    file(s) it was identified from."""

    aircraft: Aircraft
    source_log: str
    t_s: np.ndarray
    fits: Mapping[str, GroupFitSeries]
    airspeed_m_s: np.ndarray
    alpha_rad: np.ndarray
    beta_rad: np.ndarray
    summary: Mapping[str, Any]


def fit_fields(groups: list[str] | tuple[str, ...]) -> tuple[str, ...]:
    """The SYSID_FIT columns for coefficient groups ``groups`` (module docstring)."""
    out: list[str] = []
    for g in groups:
        out += [f"{g}_measured", f"{g}_fitted", f"{g}_residual"]
    return tuple(out) + ("airspeed_m_s", "alpha_rad", "beta_rad")


def write_sysid_report(path: str | Path, report: SysidReport) -> Path:
    """Write the sysid MCAP atomically (module docstring) and return its path."""
    groups = list(report.fits)
    fields = fit_fields(groups)
    cols = []
    for g in groups:
        fit = report.fits[g]
        cols += [fit.measured, fit.fitted, fit.residual]
    cols += [report.airspeed_m_s, report.alpha_rad, report.beta_rad]
    rows = np.column_stack(cols)
    t_s = np.asarray(report.t_s, dtype=float)
    with ArtifactWriter(str(path), kind="sysid", metadata={"aircraft": report.aircraft.name,
                                                           "source_log": report.source_log}) as w:
        write_rows(w, topics.SYSID_FIT, topics.SYSID_FIT_SCHEMA, fields, np.maximum(t_s, 0.0), rows)
        text = json.dumps(dict(report.summary), allow_nan=False, default=float)
        w.write_message(topics.SYSID_TABLE, topics.SYSID_TABLE_SCHEMA, {"json": text}, max(float(t_s[0]), 0.0),
                        schema={"type": "object", "properties": {"json": {"type": "string"}}})
        w.attach(topics.ATTACHMENT_AIRCRAFT, aircraft_to_toml(report.aircraft).encode(), "application/toml")
    return Path(path)
