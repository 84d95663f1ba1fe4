"""Parameter sweeps of ``fwctl sim`` (the seed's wind table): many flights and one index file.

``run_sweep`` flies every combination of wind speed × controller (× sampling strategy, for the
NMPC) × wind direction × seed on one plan, in parallel worker processes, writes one MCAP per flight into a folder, and a
``sweep.json`` index (format: :mod:`fwctl.io.sweep_index`) whose labels let ``fwctl score``
render the seed's table (rows = wind speed, columns = sampling strategy; the PX4-style
baseline, which samples no reference, is the column "px4").
"""

from __future__ import annotations

import itertools
import multiprocessing as mp
import os
from collections.abc import Iterable
from dataclasses import dataclass, replace
from pathlib import Path

from fwctl.errors import ConfigError
from fwctl.io.sweep_index import SweepEntry, write_sweep_index
from fwctl.sim.closed_loop import Scenario
from fwctl.sim.environment import wind_from_speed_direction


@dataclass(frozen=True)
class SweepCase:
    """One flight of a sweep: wind speed (m/s) blowing towards ``towards_deg`` (deg from north,
    clockwise), a sampling strategy ("px4" for the PX4-style baseline), a seed and the
    controller ("nmpc" or "px4")."""

    wind_m_s: float
    towards_deg: float
    sampling: str
    seed: int
    controller: str = "nmpc"

    @property
    def name(self) -> str:
        """File stem of the case's flight, e.g. ``w4_d90_wind-aware_s0`` (``w4_d90_px4_s0``)."""
        return f"w{self.wind_m_s:g}_d{self.towards_deg:g}_{self.sampling}_s{self.seed}"

    def labels(self) -> dict:
        """The sweep labels stored with the flight and in the index."""
        return {"wind_m_s": f"{self.wind_m_s:g}", "wind_towards_deg": f"{self.towards_deg:g}",
                "controller": self.controller, "sampling": self.sampling, "seed": str(self.seed)}


CONTROLLERS = ("nmpc", "px4")


def sweep_cases(winds, samplings, directions: int, seeds, controllers=("nmpc",)) -> list[SweepCase]:
    """Every combination of wind speed × (the NMPC with each sampling, then the PX4-style baseline
    once) × ``directions`` evenly spaced wind directions (from north) × seed, in that nesting
    order."""
    if directions < 1:
        raise ConfigError("need at least one wind direction")
    unknown = [c for c in controllers if c not in CONTROLLERS]
    if unknown or not controllers:
        raise ConfigError(f"unknown controller {', '.join(map(repr, unknown)) or '(none given)'} "
                          f"(known: {', '.join(CONTROLLERS)})")
    strategies = ([("nmpc", s) for s in samplings] if "nmpc" in controllers else []) + \
        ([("px4", "px4")] if "px4" in controllers else [])
    dirs = [360.0 * k / directions for k in range(directions)]
    return [SweepCase(float(w), d, s, int(seed), c)
            for w, (c, s), d, seed in itertools.product(winds, strategies, dirs, seeds)]


def _fly(job: tuple[str | None, str, Scenario, SweepCase, str, str | None]) -> tuple[str, int]:
    """Fly one case in a worker: (plan file or None, aircraft, base scenario, case, output MCAP,
    NMPC config file or None) -> (path written, number of fallbacks)."""
    plan_file, aircraft_path, base, case, out, cfg_path = job
    from fwctl.aircraft import load_aircraft
    from fwctl.control.config import load_config
    from fwctl.io.plan_artifact import read_plan
    from fwctl.control.px4.gains import fitted_params
    from fwctl.control.px4.params import load_px4_params
    from fwctl.sim.runner import default_plan, simulate

    plan = read_plan(plan_file) if plan_file else default_plan(load_aircraft(aircraft_path))
    w = wind_from_speed_direction(case.wind_m_s, case.towards_deg)
    w = tuple(float(v) for v in w)
    if case.controller == "px4":
        scn = replace(base, wind_ned=w, seed=case.seed)
        px4 = load_px4_params(fitted_params(plan.aircraft), config_file=cfg_path)
        res = simulate(plan, scn, out, labels=case.labels(), controller_kind="px4", px4_params=px4)
        return str(res.path), 0
    scn = replace(base, wind_ned=w, sampling=case.sampling, seed=case.seed)
    res = simulate(plan, scn, out, nmpc_config=load_config(cfg_path), labels=case.labels())
    return str(res.path), res.stats.fallbacks


def run_sweep(outdir: str | Path, *, cases: list[SweepCase], base: Scenario, plan_file: str | None = None,
              aircraft: str = "aerosonde", config_file: str | None = None, jobs: int | None = None,
              progress=None) -> Path:
    """Fly every case (``jobs`` worker processes, default one per core) into ``outdir`` and
    write its ``sweep.json``; returns the index's path. ``progress(done, total)`` after each
    flight."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    todo = [(plan_file, aircraft, base, c, str(out / f"{c.name}.mcap"), config_file) for c in cases]
    jobs = max(1, min(jobs or (os.cpu_count() or 1), len(todo)))
    if jobs == 1:
        entries = _entries(map(_fly, todo), cases, progress)
    else:
        with mp.get_context("spawn").Pool(jobs) as pool:
            entries = _entries(pool.imap(_fly, todo), cases, progress)
    return write_sweep_index(out / "sweep.json", entries)


def _entries(results: Iterable[tuple[str, int]], cases: list[SweepCase], progress) -> list[SweepEntry]:
    """Index entries of the flown cases, in case order, reporting progress as they finish."""
    entries = []
    for k, (path, _) in enumerate(results):
        entries.append(SweepEntry(Path(path), cases[k].labels(), cases[k].name))
        if progress:
            progress(k + 1, len(cases))
    return entries
