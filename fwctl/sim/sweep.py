"""Parameter sweeps of ``fwctl sim`` (the seed's wind table): many flights and one index file.

``run_sweep`` flies every combination of wind speed × sampling strategy × wind direction × seed
on one plan, in parallel worker processes, writes one MCAP per flight into a folder, and a
``sweep.json`` index (format: :mod:`fwctl.io.sweep_index`) whose labels let ``fwctl score``
render the seed's table (rows = wind speed, columns = sampling strategy).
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
from fwctl.sim.jsbsim_plant import plant_from_spec


@dataclass(frozen=True)
class SweepCase:
    """One flight of a sweep: wind speed (m/s) blowing towards ``towards_deg`` (deg from north,
    clockwise), a sampling strategy and a seed."""

    wind_m_s: float
    towards_deg: float
    sampling: str
    seed: int

    @property
    def name(self) -> str:
        """File stem of the case's flight, e.g. ``w4_d90_wind-aware_s0``."""
        return f"w{self.wind_m_s:g}_d{self.towards_deg:g}_{self.sampling}_s{self.seed}"

    def labels(self) -> dict:
        """The sweep labels stored with the flight and in the index."""
        return {"wind_m_s": f"{self.wind_m_s:g}", "wind_towards_deg": f"{self.towards_deg:g}",
                "sampling": self.sampling, "seed": str(self.seed)}


def sweep_cases(winds, samplings, directions: int, seeds) -> list[SweepCase]:
    """Every combination of wind speed × sampling × ``directions`` evenly spaced wind directions
    (from north) × seed, in that nesting order."""
    if directions < 1:
        raise ConfigError("need at least one wind direction")
    dirs = [360.0 * k / directions for k in range(directions)]
    return [SweepCase(float(w), d, s, int(seed)) for w, s, d, seed in itertools.product(winds, samplings, dirs, seeds)]


def _fly(job: tuple[str | None, str, Scenario, SweepCase, str, str | None, str | None]) -> tuple[str, int]:
    """Fly one case in a worker: (plan file or None, aircraft, base scenario, case, output MCAP,
    NMPC config file or None, plant specification or None) -> (path written, number of fallbacks)."""
    plan_file, aircraft_path, base, case, out, cfg_path, plant_spec = job
    from fwctl.aircraft import load_aircraft
    from fwctl.control.config import load_config
    from fwctl.io.plan_artifact import read_plan
    from fwctl.sim.runner import default_plan, simulate

    plan = read_plan(plan_file) if plan_file else default_plan(load_aircraft(aircraft_path))
    w = wind_from_speed_direction(case.wind_m_s, case.towards_deg)
    scn = replace(base, wind_ned=tuple(float(v) for v in w), sampling=case.sampling, seed=case.seed)
    res = simulate(plan, scn, out, nmpc_config=load_config(cfg_path), labels=case.labels(),
                   plant=plant_from_spec(plant_spec, scn))
    return str(res.path), res.stats.fallbacks


def run_sweep(outdir: str | Path, *, cases: list[SweepCase], base: Scenario, plan_file: str | None = None,
              aircraft: str = "aerosonde", config_file: str | None = None, jobs: int | None = None,
              progress=None, plant: str | None = None) -> Path:
    """Fly every case (``jobs`` worker processes, default one per core) into ``outdir`` and
    write its ``sweep.json``; returns the index's path. ``progress(done, total)`` after each
    flight. ``plant``: a ``--plant`` specification (``jsbsim:MODEL``; default the built-in
    plant) flown by every case, at the base scenario's ``plant_dt_s``; it is resolved and loaded
    once here, so a bad model is one error before anything is flown."""
    plant_from_spec(plant, base)  # a missing or broken model fails here, before any flight or folder
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    todo = [(plan_file, aircraft, base, c, str(out / f"{c.name}.mcap"), config_file, plant) for c in cases]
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
