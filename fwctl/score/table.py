"""Score tables: several flights side by side, sweep pivots in the seed's layout, thresholds.

A *row* is ``(name, labels, metrics)``: the flight's name, its labels (sweep parameters such as
``wind_m_s``, ``sampling``, ``wind_dir_deg``, ``seed``; str -> str) and its metrics
(metric name -> :class:`~fwctl.score.metrics.Metric`, or a plain float whose unit is then taken
from :data:`~fwctl.score.metrics.METRIC_INFO`).

Formats: ``text`` (aligned, one line per metric, one column per flight, units in the row
headers), ``markdown`` (the same layout as a pipe table), ``csv`` (one line per flight; metric
names carry their unit) and ``json`` (a list of flights, non-finite values as null).
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from fwctl.errors import ConfigError
from fwctl.score.choices import FORMATS, THRESHOLD_OPTIONS, ThresholdOption  # noqa: F401
from fwctl.score.metrics import METRIC_INFO, METRIC_ORDER, Metric

MetricValue = Metric | float | None
"""A metric in a row: a :class:`Metric`, a plain float (unit from :data:`METRIC_INFO`) or None."""

Row = tuple[str, Mapping[str, str], Mapping[str, MetricValue]]

_UNIT_SUFFIXES = {"m/s": "_m_s", "deg": "_deg", "ms": "_ms", "m": "_m", "s": "_s"}


# --- values -------------------------------------------------------------------------------------

def _unit(name: str, metric: MetricValue) -> str:
    if isinstance(metric, Metric):
        return metric.unit
    return METRIC_INFO.get(name, ("", ""))[0]


def _value(metric: MetricValue) -> float | None:
    if metric is None:
        return None
    v = metric.value if isinstance(metric, Metric) else metric
    v = float(v)
    return v if math.isfinite(v) else None


def _fmt_number(v: float | None, unit: str, missing: str = "-") -> str:
    if v is None:
        return missing
    if unit == "-" and float(v).is_integer():
        return str(int(v))
    return f"{v:.3f}"


def display_name(name: str, unit: str) -> str:
    """Human header of a metric: the name without its unit suffix, then ``[unit]``
    (``airspeed_error_mean_m_s`` -> ``airspeed_error_mean [m/s]``)."""
    suffix = _UNIT_SUFFIXES.get(unit)
    base = name[: -len(suffix)] if suffix and name.endswith(suffix) else name
    return f"{base} [{unit}]" if unit and unit != "-" else base


def _columns(rows: Sequence[Row], columns: Sequence[str] | None) -> list[str]:
    present: list[str] = []
    for _, _, metrics in rows:
        for key in metrics:
            if key not in present:
                present.append(key)
    if columns is None:
        known = [k for k in METRIC_ORDER if k in present]
        return known + sorted(k for k in present if k not in METRIC_ORDER)
    unknown = [c for c in columns if c not in present and c not in METRIC_INFO]
    if unknown:
        raise ConfigError(f"unknown metric column(s): {', '.join(unknown)} "
                          f"(known: {', '.join(METRIC_ORDER)})")
    return list(columns)


def _units(rows: Sequence[Row], columns: Sequence[str]) -> dict[str, str]:
    units = {c: METRIC_INFO.get(c, ("", ""))[0] for c in columns}
    for _, _, metrics in rows:
        for c in columns:
            if c in metrics:
                units[c] = _unit(c, metrics[c])
    return units


def _label_keys(rows: Sequence[Row]) -> list[str]:
    keys: list[str] = []
    for _, labels, _ in rows:
        for k in labels:
            if k not in keys:
                keys.append(k)
    return keys


def _aligned(table: list[list[str]], left_cols: int = 1) -> str:
    widths = [max(len(r[i]) for r in table) for i in range(len(table[0]))]
    lines = []
    for j, r in enumerate(table):
        cells = [c.ljust(w) if i < left_cols else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths))]
        lines.append("  ".join(cells).rstrip())
        if j == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _markdown(table: list[list[str]], left_cols: int = 1) -> str:
    def esc(c: str) -> str:
        return c.replace("|", "\\|")

    head = "| " + " | ".join(esc(c) for c in table[0]) + " |"
    sep = "|" + "|".join(":---" if i < left_cols else "---:" for i in range(len(table[0]))) + "|"
    body = ["| " + " | ".join(esc(c) for c in r) + " |" for r in table[1:]]
    return "\n".join([head, sep, *body])


# --- per-flight tables --------------------------------------------------------------------------

def format_scores(rows: Sequence[Row], fmt: str = "text", columns: Sequence[str] | None = None) -> str:
    """Format the metrics of one or more flights.

    ``columns`` selects and orders metrics (default: every metric present, in
    :data:`METRIC_ORDER`). Text and markdown put the flights side by side (one column each,
    label rows first); csv has one line per flight; json is a list of
    ``{"name", "labels", "metrics": {name: {"value", "unit", "description"}}}``.
    """
    if fmt not in FORMATS:
        raise ConfigError(f"unknown table format {fmt!r} (use one of {', '.join(FORMATS)})")
    rows = list(rows)
    cols = _columns(rows, columns)
    units = _units(rows, cols)
    label_keys = _label_keys(rows)

    if fmt == "json":
        out = []
        for name, labels, metrics in rows:
            entry = {}
            for c in cols:
                if c in metrics:
                    m = metrics[c]
                    desc = m.description if isinstance(m, Metric) else METRIC_INFO.get(c, ("", ""))[1]
                    entry[c] = {"value": _value(m), "unit": units[c], "description": desc}
            out.append({"name": name, "labels": dict(labels), "metrics": entry})
        return json.dumps(out, indent=2, allow_nan=False)

    if fmt == "csv":
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(["name", *label_keys, *cols])
        for name, labels, metrics in rows:
            vals = [_value(metrics.get(c)) for c in cols]
            writer.writerow([name, *(labels.get(k, "") for k in label_keys),
                             *("" if v is None else repr(v) for v in vals)])
        return buf.getvalue()

    table = [["metric", *(name for name, _, _ in rows)]]
    for k in label_keys:
        table.append([k, *(labels.get(k, "-") for _, labels, _ in rows)])
    for c in cols:
        table.append([display_name(c, units[c]),
                      *(_fmt_number(_value(m.get(c)), units[c]) for _, _, m in rows)])
    return _aligned(table) if fmt == "text" else _markdown(table)


# --- sweeps -------------------------------------------------------------------------------------

def _sort_key(values: Sequence[str]):
    try:
        [float(v) for v in values]
    except ValueError:
        return None
    return float


@dataclass(frozen=True)
class SweepPivot:
    """A sweep summarised as the seed's table: one row per ``row_key`` value, one column group
    per ``col_key`` value, each group holding ``metrics``; cells are means over the flights that
    share the two labels (other labels such as wind direction or seed are averaged over).

    ``mean[(row, col, metric)]`` is the cell mean (None when no flight has the metric) and
    ``count[(row, col, metric)]`` the number of flights averaged.
    """

    row_key: str
    col_key: str
    rows: tuple[str, ...]
    cols: tuple[str, ...]
    metrics: tuple[str, ...]
    units: dict[str, str]
    mean: dict[tuple[str, str, str], float | None]
    count: dict[tuple[str, str, str], int]

    def _table(self, flat_header: bool) -> list[list[str]]:
        heads = [display_name(m, self.units[m]) for m in self.metrics]
        header = [self.row_key]
        for c in self.cols:
            header += [f"{c}: {h}" if flat_header else h for h in heads]
        table = [header]
        for r in self.rows:
            line = [r]
            for c in self.cols:
                line += [_fmt_number(self.mean[(r, c, m)], self.units[m]) for m in self.metrics]
            table.append(line)
        return table

    def _note(self) -> str:
        counts = sorted({n for n in self.count.values() if n})
        if len(counts) == 1:
            return f"each cell: mean over {counts[0]} flight{'s' if counts[0] != 1 else ''}"
        return "cells are means over " + ", ".join(str(n) for n in counts) + " flights (unequal)"

    def format(self, fmt: str = "text") -> str:
        """``text`` (two-level header: strategy over metrics), ``markdown``, ``csv`` or ``json``."""
        if fmt == "markdown":
            return _markdown(self._table(flat_header=True)) + f"\n\n{self._note()}\n"
        if fmt == "csv":
            buf = io.StringIO()
            writer = csv.writer(buf, lineterminator="\n")
            for line in self._table(flat_header=True):
                writer.writerow(line)
            return buf.getvalue()
        if fmt == "json":
            return json.dumps({
                "row_key": self.row_key, "col_key": self.col_key, "metrics": list(self.metrics),
                "units": self.units,
                "cells": [{self.row_key: r, self.col_key: c, "metric": m,
                           "mean": self.mean[(r, c, m)], "count": self.count[(r, c, m)]}
                          for r in self.rows for c in self.cols for m in self.metrics],
            }, indent=2, allow_nan=False)
        if fmt != "text":
            raise ConfigError(f"unknown table format {fmt!r} (use one of {', '.join(FORMATS)})")
        table = self._table(flat_header=False)
        widths = [max(len(r[i]) for r in table) for i in range(len(table[0]))]
        k = len(self.metrics)
        group_line = [" " * widths[0]]
        for j, c in enumerate(self.cols):
            span = sum(widths[1 + j * k: 1 + (j + 1) * k]) + 2 * (k - 1)
            group_line.append(c.center(span))
        body = _aligned(table)
        return "  ".join(group_line).rstrip() + "\n" + body + f"\n{self._note()}\n"


def pivot_sweep(
    rows: Sequence[Row],
    row_key: str = "wind_m_s",
    col_key: str = "sampling",
    metrics: Sequence[str] = ("airspeed_error_mean_m_s", "alpha_max_deg"),
    col_order: Sequence[str] | None = None,
) -> SweepPivot:
    """Pivot a sweep into the seed table layout (rows = ``row_key``, columns = ``col_key``).

    Row values sort numerically when they all parse as numbers; column values keep the order in
    which they first appear, except that those named in ``col_order`` come first, in that order
    (e.g. ``("wind-aware", "time")`` for the seed's "with | without sampling"). Raises ConfigError naming a flight that lacks either label.
    """
    rows = list(rows)
    if not rows:
        raise ConfigError("no flights to pivot")
    row_vals: list[str] = []
    col_vals: list[str] = []
    groups: dict[tuple[str, str], list[Mapping[str, MetricValue]]] = {}
    for name, labels, m in rows:
        missing = [k for k in (row_key, col_key) if k not in labels]
        if missing:
            raise ConfigError(f"flight {name!r} has no label {', '.join(missing)} "
                              f"(its labels: {', '.join(sorted(labels)) or 'none'})")
        r, c = str(labels[row_key]), str(labels[col_key])
        if r not in row_vals:
            row_vals.append(r)
        if c not in col_vals:
            col_vals.append(c)
        groups.setdefault((r, c), []).append(m)
    if _sort_key(row_vals) is float:
        row_vals.sort(key=float)
    if col_order:
        first = [c for c in col_order if c in col_vals]
        col_vals = first + [c for c in col_vals if c not in first]
    metric_names = tuple(metrics)
    units = _units(rows, metric_names)
    mean: dict[tuple[str, str, str], float | None] = {}
    count: dict[tuple[str, str, str], int] = {}
    for r in row_vals:
        for c in col_vals:
            for name in metric_names:
                vals = [v for v in (_value(m.get(name)) for m in groups.get((r, c), [])) if v is not None]
                mean[(r, c, name)] = sum(vals) / len(vals) if vals else None
                count[(r, c, name)] = len(vals)
    return SweepPivot(row_key, col_key, tuple(row_vals), tuple(col_vals), metric_names,
                      units, mean, count)


# --- thresholds ---------------------------------------------------------------------------------

def thresholds_from_options(options: Mapping[str, float | None]) -> dict[str, float]:
    """Map CLI threshold options (names of :data:`THRESHOLD_OPTIONS`, with or without ``--``,
    ``_`` or ``-``) to ``{metric name: max value}``; options set to None are left out."""
    out: dict[str, float] = {}
    for key, val in options.items():
        if val is None:
            continue
        opt = key.lstrip("-").replace("_", "-")
        if opt not in THRESHOLD_OPTIONS:
            raise ConfigError(f"unknown threshold option --{opt} (known: "
                              f"{', '.join('--' + k for k in THRESHOLD_OPTIONS)})")
        limit = float(val)
        if not math.isfinite(limit):
            raise ConfigError(f"--{opt} must be a finite number, got {val}")
        out[THRESHOLD_OPTIONS[opt].metric] = limit
    return out


def check_thresholds(metrics: Mapping[str, MetricValue], thresholds: Mapping[str, float]) -> list[str]:
    """One line per failed threshold (``metric name -> maximum allowed value``); empty = pass.

    A threshold on a metric this flight could not compute (no reference, no solver statistics)
    fails too: a check that cannot be made must not pass silently. A threshold on a name that
    is no metric at all is a ConfigError.
    """
    failures: list[str] = []
    for name, limit in thresholds.items():
        if name not in metrics and name not in METRIC_INFO:
            raise ConfigError(f"threshold on unknown metric {name!r} (known: {', '.join(METRIC_ORDER)})")
        unit = _unit(name, metrics.get(name))
        shown = "" if unit in ("", "-") else f" {unit}"
        if name not in metrics:
            failures.append(f"{name}: not available for this flight (threshold {limit:g}{shown})")
            continue
        v = _value(metrics[name])
        if v is None:
            failures.append(f"{name}: not finite (threshold {limit:g}{shown})")
        elif v > float(limit):
            failures.append(f"{name} = {v:.3f}{shown} exceeds {float(limit):g}{shown}")
    return failures
