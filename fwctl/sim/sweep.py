"""Parameter sweeps of ``fwctl sim``: a grid of flights, run locally or on a Dask cluster, resumable.

A :class:`SweepGrid` spans aircraft × plant × controller × actuation × wind estimate × input
reference × start × turbulence × wind speed × sampling strategy × wind direction × seed (the
seed's wind table is its wind × sampling plane). Every
combination is a :class:`SweepCase`; :func:`run_sweep` flies them through an executor
(:mod:`fwctl.sim.sweep_executors`: a local process pool by default, a Dask cluster with
``scheduler``), writes one MCAP per flight into a folder, and keeps a ``sweep.json`` index
(format: :mod:`fwctl.io.sweep_index`) whose labels let ``fwctl score`` render the seed's table.

**Resumable.** The index is rewritten (atomically) after every finished case and records each
case's parameters, its key (a SHA-256 of everything that determines the flight: the case, the
base scenario, the plan file's bytes, the aircraft and NMPC config files' bytes, fwctl's version)
and the SHA-256 of its MCAP. Started again with the same arguments, a sweep skips every case whose
key is in the index with a file of that checksum, and flies the rest; a case that raised is
recorded with its error (and flown again on the next run) and never stops the sweep.

**Workers.** Each worker builds the NMPC once per aircraft and configuration and resets it before
every flight (:meth:`fwctl.control.nmpc.NMPC.reset`: a reset controller solves as a new one), so
a flight's result does not depend on the worker or on the order of the cases: the same seeds give
bit-identical flights locally and on a cluster. Workers that share no file system with the client
send each flight's MCAP back as bytes; with ``shared_dir`` they write it into the sweep folder.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import socket
import tempfile
import time
import tomllib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from fwctl import __version__
from fwctl.control.choices import U_REFS
from fwctl.control.config import NMPCConfig
from fwctl.errors import ConfigError, FwctlError
from fwctl.jsbsim.model_files import PLANT_PREFIX, resolve_model
from fwctl.io.atomic import write_atomically
from fwctl.io.sweep_index import read_sweep_record, write_sweep_index
from fwctl.sim.closed_loop import Scenario
from fwctl.sim.defaults import ACTUATIONS, CONTROLLERS, STARTS, TURBULENCE_LEVELS
from fwctl.sim.environment import wind_from_speed_direction
from fwctl.sim.jsbsim_plant import default_plant_dt_s, plant_from_spec
from fwctl.sim.sweep_executors import LostTask, dask_executor, local_executor

BUILTIN_PLANT = "builtin"
PERTURBED_PREFIX = "perturbed:"

SCENARIO_AXES = {"actuation": "actuations", "wind_estimate": "wind_estimates", "start": "starts"}
"""Case fields taken from the scenario (:class:`fwctl.sim.closed_loop.Scenario`) -> their grid axis.
With the axis empty (the default), every case has the base scenario's value; ``u_ref`` (axis
``u_refs``) likewise takes the NMPC configuration's. Their defaults are defined once, there."""


def _name_part(text: str) -> str:
    return "".join(ch if ch.isalnum() or ch in ".-" else "-" for ch in text).strip("-")


def check_plant(spec: str) -> str:
    """A plant of the grid: ``builtin`` (the controller's own model at a fine step),
    ``perturbed:SCALE`` (every main coefficient scaled by a seeded factor in [1 − SCALE,
    1 + SCALE], :func:`fwctl.sim.plant.perturbed_aircraft`) or ``jsbsim:MODEL`` (a JSBSim
    aircraft, :mod:`fwctl.sim.jsbsim_plant`; the model must be found here, on the client). Returns
    ``spec``; ConfigError (AircraftFileError for a JSBSim model) otherwise."""
    if spec == BUILTIN_PLANT:
        return spec
    if spec.startswith(PLANT_PREFIX):
        resolve_model(spec)
        return spec
    if spec.startswith(PERTURBED_PREFIX):
        try:
            scale = float(spec[len(PERTURBED_PREFIX):])
        except ValueError:
            scale = math.nan
        if 0.0 < scale < 1.0:
            return spec
        raise ConfigError(f"plant {spec!r}: the perturbation scale must be a number in (0, 1), e.g. perturbed:0.2")
    raise ConfigError(f"unknown plant {spec!r} (builtin, perturbed:SCALE or {PLANT_PREFIX}MODEL)")


@dataclass(frozen=True)
class SweepCase:
    """One flight of a sweep: wind speed (m/s) blowing towards ``towards_deg`` (deg from north,
    clockwise), a sampling strategy, a seed, and the turbulence level, aircraft (name or file;
    None: the sweep's), plant and controller of :class:`SweepGrid`, and its actuation, wind
    estimate, NMPC input reference (``u_ref``) and start (None: the base scenario's, and the
    NMPC config's ``u_ref``; :func:`plan_jobs` fills them in, so that every flown case names
    them). The PX4-style baseline has no actuation or ``u_ref`` (None)."""

    wind_m_s: float
    towards_deg: float
    sampling: str
    seed: int
    turbulence: str = "none"
    aircraft: str | None = None
    plant: str = BUILTIN_PLANT
    controller: str = "nmpc"
    actuation: str | None = None
    wind_estimate: str | None = None
    u_ref: str | None = None
    start: str | None = None

    @property
    def name(self) -> str:
        """File stem of the case's flight, e.g. ``w4_d90_wind-aware_s0`` (turbulence, aircraft,
        plant, controller, actuation, wind estimate, u_ref and start appear only when they are not
        the defaults, e.g. ``w4_d90_wind-aware_s0_rates_we-horizontal_uref-trim_start-trim-on-plan``)."""
        parts = [f"w{self.wind_m_s:g}", f"d{self.towards_deg:g}", self.sampling, f"s{self.seed}"]
        if self.turbulence != "none":
            parts.append(f"turb-{self.turbulence}")
        if self.aircraft is not None:
            parts.append(Path(self.aircraft).stem)
        if self.plant != BUILTIN_PLANT:
            parts.append(self.plant.replace(":", "-").replace("/", "-"))
        if self.controller not in ("nmpc", self.sampling):
            parts.append(self.controller)
        if self.actuation not in (None, Scenario.actuation):
            parts.append(self.actuation)
        if self.wind_estimate not in (None, Scenario.wind_estimate):
            parts.append("we-" + _name_part(self.wind_estimate))
        if self.u_ref not in (None, NMPCConfig.u_ref):
            parts.append("uref-" + self.u_ref)
        if self.start not in (None, Scenario.start):
            parts.append("start-" + self.start)
        return "_".join(parts)

    def labels(self) -> dict:
        """The sweep labels stored with the flight and in the index."""
        lab = {"wind_m_s": f"{self.wind_m_s:g}", "wind_towards_deg": f"{self.towards_deg:g}",
               "sampling": self.sampling, "seed": str(self.seed), "turbulence": self.turbulence,
               "plant": self.plant, "controller": self.controller}
        if self.aircraft is not None:
            lab["aircraft"] = Path(self.aircraft).stem
        for k in ("actuation", "wind_estimate", "u_ref", "start"):
            if getattr(self, k) is not None:
                lab[k] = getattr(self, k)
        return lab


MAX_SWEEP_CASES = 100_000
"""The most cases a grid may have (the case list is built in memory: a grid of 10⁹ directions
used gigabytes before failing)."""

_GRID_KEYS = {"winds_m_s", "samplings", "directions", "seeds", "turbulence", "aircraft", "plants", "controllers",
              "actuations", "wind_estimates", "u_refs", "starts"}


@dataclass(frozen=True)
class SweepGrid:
    """The axes of a sweep. ``directions`` wind directions are evenly spaced from north;
    ``aircraft`` empty means the sweep's one aircraft; ``actuations`` (surfaces, rates),
    ``wind_estimates`` (:meth:`fwctl.sim.environment.WindEstimator.parse` specs, e.g.
    ``horizontal``), ``starts`` (:data:`fwctl.sim.closed_loop.STARTS`) and ``u_refs``
    (reference, trim) empty mean the base scenario's (and NMPC config's) one value.
    :meth:`cases` nests the axes in the order aircraft, plant, controller, actuation, wind
    estimate, u_ref, start, turbulence, wind, sampling, direction, seed. The PX4-style baseline
    flies once per wind estimate and start (it has no sampling, actuation or u_ref axis)."""

    winds_m_s: tuple[float, ...]
    samplings: tuple[str, ...]
    directions: int = 4
    seeds: tuple[int, ...] = (0,)
    turbulence: tuple[str, ...] = ("none",)
    aircraft: tuple[str, ...] = ()
    plants: tuple[str, ...] = (BUILTIN_PLANT,)
    controllers: tuple[str, ...] = ("nmpc",)
    actuations: tuple[str, ...] = ()
    wind_estimates: tuple[str, ...] = ()
    u_refs: tuple[str, ...] = ()
    starts: tuple[str, ...] = ()

    def __post_init__(self):
        from fwctl.plan.sampling import SAMPLINGS
        from fwctl.sim.environment import WindEstimator

        if self.directions < 1:
            raise ConfigError("need at least one wind direction")
        n = math.prod(len(getattr(self, axis)) for axis in ("winds_m_s", "samplings", "seeds", "turbulence",
                                                            "plants", "controllers")) * self.directions
        n *= math.prod(max(1, len(getattr(self, axis))) for axis in ("aircraft", "actuations", "wind_estimates",
                                                                       "u_refs", "starts"))
        if n > MAX_SWEEP_CASES:
            raise ConfigError(f"the grid has {n:.3g} cases ({self.directions} wind directions x the other axes), "
                              f"more than the {MAX_SWEEP_CASES} a sweep can list: make it smaller")
        for axis in ("winds_m_s", "samplings", "seeds", "turbulence", "plants", "controllers"):
            if not getattr(self, axis):
                raise ConfigError(f"sweep axis {axis} is empty")
        if any(not (math.isfinite(w) and w >= 0) for w in self.winds_m_s):
            raise ConfigError(f"wind speeds must be finite and non-negative, got {list(self.winds_m_s)}")
        for s in self.samplings:
            if s not in SAMPLINGS:
                raise ConfigError(f"unknown sampling {s!r} (one of {', '.join(SAMPLINGS)})")
        for t in self.turbulence:
            if t not in TURBULENCE_LEVELS:
                raise ConfigError(f"unknown turbulence {t!r} (one of {', '.join(TURBULENCE_LEVELS)})")
        for c in self.controllers:
            if c not in CONTROLLERS:
                raise ConfigError(f"unknown controller {c!r} (one of {', '.join(CONTROLLERS)})")
        for p in self.plants:
            check_plant(p)
        for axis, known in (("actuations", ACTUATIONS), ("u_refs", U_REFS), ("starts", STARTS)):
            for v in getattr(self, axis):
                if v not in known:
                    raise ConfigError(f"unknown {axis[:-1].replace('_', '-')} {v!r} (one of {', '.join(known)})")
        for spec in self.wind_estimates:
            if not isinstance(spec, str):
                raise ConfigError(f"wind estimate {spec!r} is not text (e.g. truth, horizontal, lagged(2))")
            WindEstimator.parse(spec)  # ConfigError naming the bad spec
        for axis in ("actuations", "wind_estimates", "u_refs", "starts"):
            vals = getattr(self, axis)
            if len(set(vals)) != len(vals):
                raise ConfigError(f"sweep axis {axis} lists a value twice: {list(vals)}")
            if axis == "wind_estimates" and len({_name_part(v) for v in vals}) != len(vals):
                raise ConfigError(f"wind estimates {list(vals)} give the same flight name")

    @classmethod
    def from_toml(cls, path: str | Path, **overrides) -> SweepGrid:
        """A grid from the ``[grid]`` table of a sweep file (keys: the fields of this class;
        unknown keys are errors), with ``overrides`` (non-None) on top."""
        p = Path(path)
        try:
            doc = tomllib.loads(p.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise ConfigError("file not found", path=p) from None
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise ConfigError(f"not a readable TOML sweep file ({exc})", path=p) from exc
        unknown_top = sorted(set(doc) - {"grid", "scenario"})
        if unknown_top:
            raise ConfigError(f"unknown table(s) {', '.join(unknown_top)} (allowed: grid, scenario)", path=p)
        grid = doc.get("grid", {})
        unknown = sorted(set(grid) - _GRID_KEYS)
        if unknown:
            raise ConfigError(f"[grid] has unknown key(s) {', '.join(unknown)} (allowed: {', '.join(sorted(_GRID_KEYS))})",
                              path=p)
        values = {k: (tuple(v) if isinstance(v, list) else v) for k, v in grid.items()}
        values.update({k: v for k, v in overrides.items() if v is not None})
        if "winds_m_s" not in values or "samplings" not in values:
            raise ConfigError("[grid] needs winds_m_s and samplings", path=p)
        try:
            return cls(**values)
        except FwctlError as exc:
            raise ConfigError(exc.message, path=p) from None
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"[grid]: {exc}", path=p) from None

    def cases(self) -> list[SweepCase]:
        dirs = [360.0 * k / self.directions for k in range(self.directions)]
        aircraft = self.aircraft or (None,)
        acts, ests, urefs, starts = (getattr(self, k) or (None,) for k in ("actuations", "wind_estimates", "u_refs",
                                                                            "starts"))
        return [SweepCase(float(w), d, s if c == "nmpc" else c, int(seed), turbulence=t, aircraft=a, plant=p,
                          controller=c, actuation=act if c == "nmpc" else None, wind_estimate=est,
                          u_ref=u if c == "nmpc" else None, start=st)
                for a, p, c, act, est, u, st, t, w, s, d, seed in itertools.product(
                    aircraft, self.plants, self.controllers, acts, ests, urefs, starts, self.turbulence,
                    self.winds_m_s, self.samplings, dirs, self.seeds)
                # the baseline samples nothing and has its own loops: once per wind, estimate and start
                if c == "nmpc" or (s == self.samplings[0] and act == acts[0] and u == urefs[0])]

    def as_toml(self) -> str:
        """The grid as the ``[grid]`` table of a sweep file (:meth:`from_toml` reads it back)."""
        lines = ["[grid]"]
        for k in self.__dataclass_fields__:
            v = getattr(self, k)
            if isinstance(v, tuple) and not v:
                continue
            lines.append(f"{k} = {json.dumps(list(v) if isinstance(v, tuple) else v)}")
        return "\n".join(lines) + "\n"


def sweep_cases(winds, samplings, directions: int, seeds) -> list[SweepCase]:
    """Every combination of wind speed × sampling × ``directions`` evenly spaced wind directions
    (from north) × seed, in that nesting order (the seed's wind table)."""
    return SweepGrid(tuple(float(w) for w in winds), tuple(samplings), directions,
                     tuple(int(s) for s in seeds)).cases()


# --- what a worker flies ------------------------------------------------------------------------

@dataclass(frozen=True)
class SweepJob:
    """Everything a worker needs for one case, as plain data (it travels to another process or
    machine): the plan file's bytes (None: the built-in mission), the case's aircraft file (its
    file name and TOML text, resolved on the client), the base scenario, the case, the NMPC config
    TOML text (None: defaults), the plant's integration step (s; None: the plant's default,
    :func:`fwctl.sim.jsbsim_plant.default_plant_dt_s`), and where to write (``shared_path``: a
    path every worker reaches; None: send the MCAP back as bytes)."""

    plan_bytes: bytes | None
    aircraft_file: str
    aircraft_text: str
    base: Scenario
    case: SweepCase
    config_text: str | None
    plant_dt_s: float | None = None
    shared_path: str | None = None


@dataclass(frozen=True)
class CaseResult:
    """What a worker returns: the case, the MCAP bytes (None when written to ``shared_path``),
    its SHA-256, the NMPC's fallback count, the error (None if flown), which worker flew it, and
    whether that worker built its controller for this case (False: reused)."""

    case: SweepCase
    mcap: bytes | None
    sha256: str
    fallbacks: int
    error: str | None
    worker: str
    built_controller: bool
    wall_s: float


_WORKER_CONTROLLERS: dict = {}  # per worker process: (aircraft digest, config digest, period) -> NMPC


def _digest(data: bytes | str | None) -> str:
    if data is None:
        return "none"
    return hashlib.sha256(data.encode() if isinstance(data, str) else data).hexdigest()


def _worker_inputs(job: SweepJob, tmp: Path):
    """The job's aircraft, NMPC config and plan, read from copies in the worker's ``tmp``."""
    from fwctl.aircraft import load_aircraft
    from fwctl.control.config import load_config
    from fwctl.io.plan_artifact import read_plan
    from fwctl.sim.runner import default_plan

    ac_path = tmp / Path(job.aircraft_file).name
    ac_path.write_text(job.aircraft_text, encoding="utf-8")
    cfg = None
    if job.config_text is not None:
        (tmp / "nmpc.toml").write_text(job.config_text, encoding="utf-8")
        cfg = tmp / "nmpc.toml"
    if job.plan_bytes is not None:
        (tmp / "plan.mcap").write_bytes(job.plan_bytes)
        plan = read_plan(tmp / "plan.mcap")
    else:
        plan = default_plan(load_aircraft(ac_path))
    return plan, load_config(cfg)


def _stop_if_interrupted(res) -> None:
    """A flight cut short by Ctrl-C or SIGTERM (the closed loop keeps what flew) is not a finished
    case: the interrupt goes on to stop the sweep, and the case is flown again on resuming."""
    if res.stats.interrupted:
        raise KeyboardInterrupt


def fly_case(job: SweepJob) -> CaseResult:
    """Fly one case (in a worker process, local or on a cluster). Errors meant for the user and
    solver failures are returned as the result's ``error``, never raised: one case never stops
    a sweep."""
    t0 = time.perf_counter()
    case = job.case
    worker = f"{socket.gethostname()}:{os.getpid()}"
    built = False
    try:
        from fwctl.control.nmpc import NMPC
        from fwctl.sim.plant import perturbed_aircraft
        from fwctl.sim.runner import simulate

        with tempfile.TemporaryDirectory(prefix="fwctl-sweep-") as tmpdir:
            tmp = Path(tmpdir)
            plan, cfg = _worker_inputs(job, tmp)
            ac = plan.aircraft
            w = wind_from_speed_direction(case.wind_m_s, case.towards_deg)
            jsbsim = case.plant.startswith(PLANT_PREFIX)
            dt = job.plant_dt_s if job.plant_dt_s is not None else default_plant_dt_s(case.plant if jsbsim else None)
            scn = replace(job.base, wind_ned=tuple(float(v) for v in w), sampling=case.sampling, seed=case.seed,
                          turbulence=None if case.turbulence == "none" else case.turbulence, plant_dt_s=dt,
                          **{k: getattr(case, k) for k in SCENARIO_AXES if getattr(case, k) is not None})
            if case.u_ref is not None:
                cfg = replace(cfg, u_ref=case.u_ref)
            plant = plant_from_spec(case.plant, scn) if jsbsim else None
            plant_aircraft = None
            if case.plant.startswith(PERTURBED_PREFIX):
                plant_aircraft = perturbed_aircraft(ac, scale=float(case.plant[len(PERTURBED_PREFIX):]),
                                                    seed=case.seed)
            out = Path(job.shared_path) if job.shared_path else Path(tmp) / f"{case.name}.mcap"
            if case.controller == "px4":
                from fwctl.control.px4.gains import fitted_params
                from fwctl.control.px4.params import load_px4_params

                px4 = load_px4_params(fitted_params(ac), config_file=tmp / "nmpc.toml" if job.config_text else None)
                res = simulate(plan, scn, out, plant_aircraft=plant_aircraft, labels=case.labels(),
                               controller_kind="px4", px4_params=px4)
                _stop_if_interrupted(res)
                data = out.read_bytes()
                return CaseResult(case, None if job.shared_path else data, _digest(data), 0, None, worker, False,
                                  time.perf_counter() - t0)
            key = (ac.param_vector().tobytes(), ac.name, _digest(job.config_text), scn.control_period_s)
            mpc = _WORKER_CONTROLLERS.get(key)
            if mpc is None:
                mpc = _WORKER_CONTROLLERS[key] = NMPC(ac, cfg, control_period_s=scn.control_period_s)
                built = True
            mpc.reset()  # a reset controller solves as a new one: results independent of case order
            res = simulate(plan, scn, out, nmpc_config=cfg, plant_aircraft=plant_aircraft, controller=mpc,
                           labels=case.labels(), plant=plant)
            _stop_if_interrupted(res)
            data = out.read_bytes()
            return CaseResult(case, None if job.shared_path else data, _digest(data), res.stats.fallbacks, None,
                              worker, built, time.perf_counter() - t0)
    except (FwctlError, ArithmeticError, ValueError, RuntimeError, OSError) as exc:
        return CaseResult(case, None, "", 0, f"{type(exc).__name__}: {exc}" if not isinstance(exc, FwctlError)
                          else str(exc), worker, built, time.perf_counter() - t0)


# --- the client side ----------------------------------------------------------------------------

@dataclass
class SweepProgress:
    """Counts of a running sweep, handed to the progress callback after every case."""

    total: int
    done: int = 0
    failed: int = 0
    skipped: int = 0
    started: float = field(default_factory=time.monotonic)

    @property
    def left(self) -> int:
        return self.total - self.done - self.failed - self.skipped

    @property
    def eta_s(self) -> float | None:
        """Seconds left at the rate of the cases flown so far (None before the first)."""
        flown = self.done + self.failed
        if flown == 0:
            return None
        return (time.monotonic() - self.started) / flown * self.left


@dataclass(frozen=True)
class SweepOutcome:
    """What :func:`run_sweep` did: the index written, and the cases flown, skipped (already done
    with a matching file) and failed (with their errors, by case name)."""

    index: Path
    flown: int
    skipped: int
    failed: dict
    workers: tuple[str, ...]
    controllers_built: int


def case_key(job: SweepJob) -> str:
    """SHA-256 of everything that determines the job's flight (module docstring)."""
    doc = {"case": asdict(job.case), "scenario": job.base.as_dict(), "plan": _digest(job.plan_bytes),
           "aircraft": _digest(job.aircraft_text), "config": _digest(job.config_text), "plant_dt_s": job.plant_dt_s,
           "fwctl": __version__}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


def _read_text(path: str | Path | None, what: str) -> str | None:
    if path is None:
        return None
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{what} file not found", path=p) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read {what} file ({exc})", path=p) from exc


def resolved_case(case: SweepCase, base: Scenario, u_ref: str) -> SweepCase:
    """``case`` with the base scenario's actuation, wind estimate and start and the NMPC config's
    ``u_ref`` where it has none (an NMPC case; the PX4-style baseline has no actuation or u_ref)."""
    fill = {k: getattr(base, k) for k in SCENARIO_AXES if getattr(case, k) is None}
    if case.controller == "nmpc" and case.u_ref is None:
        fill["u_ref"] = u_ref
    if case.controller != "nmpc":
        fill.pop("actuation", None)
    return replace(case, **fill) if fill else case


def plan_jobs(cases: Sequence[SweepCase], *, base: Scenario, plan_file: str | None = None,
              aircraft: str = "aerosonde", config_file: str | None = None, plant_dt_s: float | None = None,
              outdir: Path | None = None) -> list[SweepJob]:
    """The jobs of ``cases``, every file read (and checked) once here on the client: the plan,
    each aircraft (the case's or ``aircraft``, resolved on the search path), the NMPC config.
    With ``outdir``, the workers write their MCAPs there."""
    from fwctl.aircraft import load_aircraft, resolve_aircraft_path
    from fwctl.control.config import load_config

    cfg = load_config(config_file)  # a bad config file fails here, once, not in every worker
    config_text = _read_text(config_file, "NMPC config")
    plan_bytes = None
    if plan_file is not None:
        try:
            plan_bytes = Path(plan_file).read_bytes()
        except OSError as exc:
            raise ConfigError(f"cannot read plan ({exc.strerror or exc})", path=plan_file) from None
        from fwctl.io.plan_artifact import read_plan

        read_plan(plan_file)  # a bad plan fails here, naming the user's file, not in every worker's copy
    files: dict[str, tuple[str, str]] = {}
    jobs = []
    for c in cases:
        c = resolved_case(c, base, cfg.u_ref)
        name = c.aircraft or aircraft
        if name not in files:
            path = resolve_aircraft_path(name)
            load_aircraft(path)  # a bad aircraft fails here
            files[name] = (path.name, _read_text(path, "aircraft"))
        fname, text = files[name]
        shared = str((outdir / f"{c.name}.mcap").resolve()) if outdir is not None else None
        jobs.append(SweepJob(plan_bytes, fname, text, base, c, config_text, plant_dt_s, shared))
    return jobs


def run_sweep(outdir: str | Path, *, cases: Sequence[SweepCase], base: Scenario, plan_file: str | None = None,
              aircraft: str = "aerosonde", config_file: str | None = None, jobs: int | None = None,
              scheduler: str | None = None, shared_dir: bool = False, plant_dt_s: float | None = None,
              progress: Callable[[SweepProgress], None] | None = None) -> SweepOutcome:
    """Fly every case not already done into ``outdir`` and keep its ``sweep.json`` (module
    docstring). ``scheduler``: a Dask scheduler address (``tcp://host:8786``); None flies in
    ``jobs`` local processes (default one per core). ``shared_dir``: the cluster's workers reach
    ``outdir`` (they write the MCAPs there; otherwise the MCAPs come back as bytes; local workers
    always write there). ``progress`` gets the counts after every case. KeyboardInterrupt stops
    the sweep; the index then holds every case that finished."""

    out = Path(outdir)
    if out.exists() and not out.is_dir():
        raise ConfigError("sweep output exists and is not a folder", path=out)
    all_jobs = plan_jobs(cases, base=base, plan_file=plan_file, aircraft=aircraft, config_file=config_file,
                         plant_dt_s=plant_dt_s, outdir=out if (shared_dir or scheduler is None) else None)
    out.mkdir(parents=True, exist_ok=True)  # after every input was checked: a refused sweep creates nothing
    index_path = out / "sweep.json"
    done = _done_cases(index_path, out)
    order = [case_key(j) for j in all_jobs]
    if len(set(order)) != len(order):
        raise ConfigError("the sweep lists the same case twice")
    names = [j.case.name for j in all_jobs]
    if len(set(names)) != len(names):
        raise ConfigError("two cases of the sweep have the same flight name: "
                          + ", ".join(sorted({n for n in names if names.count(n) > 1})))
    records = {k: done[k] for k in order if k in done}
    todo = [(k, j) for k, j in zip(order, all_jobs) if k not in done]
    state = SweepProgress(total=len(all_jobs), skipped=len(records))
    failed: dict[str, str] = {}
    workers: set[str] = set()
    built = 0
    if progress:
        progress(state)
    if todo:
        executor = dask_executor(scheduler) if scheduler else local_executor(
            max(1, min(jobs or (os.cpu_count() or 1), len(todo))))
        jobs_by_key = dict(todo)
        try:
            for key, result in executor(fly_case, todo):
                if isinstance(result, LostTask):
                    result = CaseResult(jobs_by_key[key].case, None, "", 0, result.why, "lost", False, 0.0)
                workers.add(result.worker)
                built += int(result.built_controller)
                path = out / f"{result.case.name}.mcap"
                rec = {"name": result.case.name, "labels": result.case.labels(), "case": asdict(result.case),
                       "key": key}
                if result.error is None:
                    if result.mcap is not None:
                        write_atomically(path, result.mcap)
                    rec.update(path=str(path), sha256=result.sha256)
                    state.done += 1
                else:
                    rec["error"] = result.error
                    failed[result.case.name] = result.error
                    state.failed += 1
                records[key] = rec
                _write_index(index_path, order, records)
                if progress:
                    progress(state)
        finally:
            _write_index(index_path, order, records)
    else:
        _write_index(index_path, order, records)
    return SweepOutcome(index_path, state.done, state.skipped, failed, tuple(sorted(workers)), built)


def _done_cases(index_path: Path, out: Path) -> dict[str, dict]:
    """Records of the index's cases that finished with a file of the recorded checksum, by key."""
    if not index_path.exists():
        return {}
    done = {}
    for rec in read_sweep_record(index_path):
        key, digest, path = rec.get("key"), rec.get("sha256"), rec.get("path")
        if not key or not digest or not path or rec.get("error"):
            continue
        p = Path(path) if Path(path).is_absolute() else out / path
        try:
            if _digest(p.read_bytes()) == digest:
                done[key] = {**rec, "path": str(p)}
        except OSError:
            continue
    return done


def _write_index(index_path: Path, order: Iterable[str], records: dict[str, dict]) -> None:
    recs = [records[k] for k in order if k in records]
    if recs:
        write_sweep_index(index_path, recs)


