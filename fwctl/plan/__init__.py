"""The planner: flat-output paths, their inversion into a full reference, and feasibility.

One concept per module (docs/planner.md):

==============================  =================================================================
module                          holds
==============================  =================================================================
:mod:`~fwctl.plan.bernstein`    the Bernstein basis (derivatives, Gram matrices)
:mod:`~fwctl.plan.path`         :class:`BernsteinPath`, the piecewise path evaluated in arc length
:mod:`~fwctl.plan.qp`           :func:`plan_geometry`, the minimum-derivative QP through waypoints
:mod:`~fwctl.plan.corridor`     :class:`Corridor` bounds of that QP
:mod:`~fwctl.plan.time_law`     :class:`TimeLaw`, arc length as a function of time
:mod:`~fwctl.plan.shapes`       named patterns, :func:`shape_path`, :data:`SHAPES`
:mod:`~fwctl.plan.waypoints`    waypoint files and geodesy
:mod:`~fwctl.plan.sampling`     :data:`SAMPLINGS`, the speed along the path per strategy
:mod:`~fwctl.plan.jets`         :func:`path_jets`, time derivatives of the flat output
:mod:`~fwctl.plan.flatness`     :class:`FlatInversion`, the dynamic inversion at nodes
:mod:`~fwctl.plan.dense`        :func:`invert_dense`, the inversion along a whole grid
:mod:`~fwctl.plan.columns`      :data:`REFERENCE_FIELDS`, the columns of a reference table
:mod:`~fwctl.plan.reference`    :func:`reference_along`, the reference at isolated arc lengths
:mod:`~fwctl.plan.plan`         :class:`Plan` and :func:`reference_at` (its reference_along)
:mod:`~fwctl.plan.feasibility`  limits and the :class:`FeasibilityReport`
:mod:`~fwctl.plan.assess`       a plan's report in the nominal and worst-case winds
:mod:`~fwctl.plan.replan`       re-planning a waypoint path that violates a limit
:mod:`~fwctl.plan.planner`      :func:`make_plan`, :func:`with_aircraft`
==============================  =================================================================

The public names below are importable from ``fwctl.plan`` directly; each submodule is imported
on first use (so that e.g. the reference columns do not pull in CasADi). Plan artifacts (MCAP)
are read and written by :mod:`fwctl.io.plan_artifact`.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "BernsteinBasis": "bernstein",
    "BernsteinPath": "path",
    "plan_geometry": "qp",
    "Corridor": "corridor",
    "TimeLaw": "time_law",
    "SHAPES": "shapes",
    "shape_path": "shapes",
    "SAMPLINGS": "sampling",
    "check_sampling": "sampling",
    "path_jets": "jets",
    "FlatInversion": "flatness",
    "ReferenceSample": "flatness",
    "invert_dense": "dense",
    "REFERENCE_FIELDS": "columns",
    "reference_columns": "columns",
    "reference_at": "plan",
    "reference_along": "reference",
    "Plan": "plan",
    "DEFAULT_SPACING_M": "plan",
    "FeasibilityReport": "feasibility",
    "Violation": "feasibility",
    "make_plan": "planner",
    "with_aircraft": "planner",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
