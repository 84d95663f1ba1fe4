"""Parameter sweeps of ``fwctl sim`` (the seed's wind table): many flights and one index file.

``run_sweep`` flies every combination of wind speed × sampling strategy × wind direction × seed
on one plan, in parallel worker processes, writes one MCAP per flight into a folder, and a
``sweep.json`` index (format: :mod:`fwctl.score.inputs`) whose labels let ``fwctl score``
render the seed's table (rows = wind speed, columns = sampling strategy).
"""

from __future__ import annotations

import itertools
import multiprocessing as mp
import os
from dataclasses import dataclass, replace
from pathlib import Path

from fwctl.errors import ConfigError
from fwctl.score.inputs import SweepEntry, write_sweep_index
from fwctl.sim.closed_loop import Scenario
from fwctl.sim.environment import wind_from_speed_direction


@dataclass(frozen=True)
class SweepCase:
    wind_m_s: float
    towards_deg: float
    sampling: str
    seed: int

    @property
    def name(self) -> str:
        return f"w{self.wind_m_s:g}_d{self.towards_deg:g}_{self.sampling}_s{self.seed}"

    def labels(self) -> dict:
        return {"wind_m_s": f"{self.wind_m_s:g}", "wind_towards_deg": f"{self.towards_deg:g}",
                "sampling": self.sampling, "seed": str(self.seed)}


def sweep_cases(winds, samplings, directions: int, seeds) -> list[SweepCase]:
    if directions < 1:
        raise ConfigError("need at least one wind direction")
    dirs = [360.0 * k / directions for k in range(directions)]
    return [SweepCase(float(w), d, s, int(seed)) for w, s, d, seed in itertools.product(winds, samplings, dirs, seeds)]


def _fly(job):
    plan_file, aircraft_path, base, case, out, cfg_path = job
    from fwctl.aircraft import load_aircraft
    from fwctl.control.config import load_config
    from fwctl.io.plan_artifact import read_plan
    from fwctl.sim.runner import default_plan, simulate

    plan = read_plan(plan_file) if plan_file else default_plan(load_aircraft(aircraft_path))
    w = wind_from_speed_direction(case.wind_m_s, case.towards_deg)
    scn = replace(base, wind_ned=tuple(float(v) for v in w), sampling=case.sampling, seed=case.seed)
    res = simulate(plan, scn, out, nmpc_config=load_config(cfg_path), labels=case.labels())
    return str(res.path), res.stats.fallbacks


def run_sweep(outdir: str | Path, *, cases: list[SweepCase], base: Scenario, plan_file: str | None = None,
              aircraft: str = "aerosonde", config_file: str | None = None, jobs: int | None = None,
              progress=None) -> Path:
    """Fly every case; returns the path of the written ``sweep.json``."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    todo = [(plan_file, aircraft, base, c, str(out / f"{c.name}.mcap"), config_file) for c in cases]
    jobs = max(1, min(jobs or (os.cpu_count() or 1), len(todo)))
    entries = []
    if jobs == 1:
        results = map(_fly, todo)
        for k, (path, _) in enumerate(results):
            entries.append(SweepEntry(Path(path), todo[k][3].labels(), todo[k][3].name))
            if progress:
                progress(k + 1, len(todo))
    else:
        ctx = mp.get_context("spawn")
        with ctx.Pool(jobs) as pool:
            for k, (path, _) in enumerate(pool.imap(_fly, todo)):
                entries.append(SweepEntry(Path(path), todo[k][3].labels(), todo[k][3].name))
                if progress:
                    progress(k + 1, len(todo))
    return write_sweep_index(out / "sweep.json", entries)

