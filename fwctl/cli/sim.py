"""``fwctl sim``: fly a plan with the NMPC in wind → flight.mcap (and optionally a PX4 ULog)."""

from __future__ import annotations

import dataclasses
import math
import shlex
import sys
from typing import TYPE_CHECKING

import click

from fwctl.cli.common import (CALM, SAMPLING_HELP, TURBULENCE_HELP, FiniteFloat, aircraft_option, check_output_file,
                              emit, excitation_options, format_option, ned_text, progress_bar, warnings_about,
                              wind_option)
from fwctl.errors import ConfigError
from fwctl.io.live import DEFAULT_LIVE_PORT
from fwctl.plan.choices import PROGRESS_MODES, SAMPLINGS
from fwctl.control.choices import U_REFS
from fwctl.sim.defaults import (ACTUATIONS, CONTROLLERS, DEFAULT_ACTUATION, DEFAULT_AIRCRAFT, DEFAULT_DURATION_S,
                                DEFAULT_MISSION, DEFAULT_START, DEFAULT_WIND_ESTIMATE, DEFAULT_WIND_NED, STARTS,
                                TURBULENCE_LEVELS)

if TYPE_CHECKING:  # the library is imported inside the command: --help and completion stay light
    from fwctl.control.config import NMPCConfig
    from fwctl.plan.plan import Plan
    from fwctl.score.metrics import Metric
    from fwctl.sim.closed_loop import Scenario
    from fwctl.sim.runner import SimOutcome


MISSION_TEXT = (f"a {DEFAULT_MISSION['radius_m']:g} m {DEFAULT_MISSION['shape']} at "
                f"{DEFAULT_MISSION['airspeed_m_s']:g} m/s, wider for a faster aircraft")
"""The built-in mission in words, for the help (from :data:`fwctl.sim.defaults.DEFAULT_MISSION`)."""


@click.command("sim", help=f"""Fly a plan in closed loop with the NMPC and write flight.mcap.

    With no options: {DEFAULT_AIRCRAFT} on the built-in mission, {MISSION_TEXT}, in the wind
    {ned_text(DEFAULT_WIND_NED)} m/s, {DEFAULT_DURATION_S:g} s, the paper's wind-aware sampling. Wind is
    NED, the velocity of the air mass (towards).
    """)
@click.option("--plan", "plan_file", type=click.Path(dir_okay=False), default=None,
              help=f"plan.mcap from 'fwctl plan' (default: the built-in mission, {MISSION_TEXT}).")
@aircraft_option(default=None, help_extra=f" The controller's model (default {DEFAULT_AIRCRAFT}, or the plan's "
                 "aircraft); "
                 "with --plan it re-inverts the plan's geometry for this aircraft.")
@click.option("--plant-aircraft", default=None,
              help="Aircraft file of the simulated (true) aircraft, if it differs from the controller's model.")
@click.option("--plant", "plant_spec", default=None, metavar="builtin|jsbsim:MODEL",
              help="The simulated (true) aircraft: fwctl's own plant (default) or a JSBSim aircraft, bundled "
                   "(jsbsim:c172p) or a path (jsbsim:PATH/aircraft/NAME/NAME.xml); the NMPC keeps --aircraft.")
@click.option("--plant-dt", type=float, default=None,
              help="Plant integration step, s (default: 0.001 for the built-in plant, 1/120 for JSBSim).")
@click.option("--duration", type=float, default=None,
              help=f"Flight time, s (default: {DEFAULT_DURATION_S:g} s, or one pass of an open plan).")
@wind_option("--wind", default=None,
             help_extra=f"  [default: {ned_text(DEFAULT_WIND_NED)} for the built-in mission, {ned_text(CALM)} with "
                        "--plan or --excite]")
@click.option("--turbulence", type=click.Choice([t for t in TURBULENCE_LEVELS if t != "none"]), default=None,
              help=TURBULENCE_HELP + "; still air when not given.")
@click.option("--gust", "gusts", type=float, nargs=5, multiple=True, metavar="START DURATION N E D",
              help="A 1-cos gust (s, s, m/s NED); repeatable.")
@click.option("--sampling", type=click.Choice(SAMPLINGS), default="wind-aware", show_default=True,
              help="Reference sampling: " + SAMPLING_HELP + ".")
@click.option("--progress-mode", type=click.Choice(PROGRESS_MODES), default="integrate", show_default=True,
              help="How the reference advances: integrate the progress speed, or project the aircraft on the path.")
@click.option("--actuation", type=click.Choice(ACTUATIONS), default=DEFAULT_ACTUATION, show_default=True,
              help="Apply the NMPC's surfaces directly, or its body rates + thrust through a PX4-like rate loop.")
@click.option("--controller", "controller_kind", type=click.Choice(CONTROLLERS), default="nmpc", show_default=True,
              help="The NMPC, or the PX4-style baseline (NPFG, TECS, attitude and rate loops; docs/px4_baseline.md).")
@click.option("--px4-params", "px4_params_file", type=click.Path(dir_okay=False), default=None,
              help="QGroundControl .params file overriding the PX4-style baseline's parameters (after the "
                   "[px4] table of --config).")
@click.option("--mode", type=click.Choice(["sqp", "rti"]), default=None,
              help="NMPC solve: SQP to convergence (default) or real-time iteration.")
@click.option("--config", "config_file", type=click.Path(dir_okay=False), default=None,
              help="NMPC weights/options TOML (see fwctl.control.config for keys and defaults).")
@click.option("--u-ref", type=click.Choice(U_REFS), default=None,
              help="Input reference: the plan's nominal inputs, or level trim for all nodes (the paper).")
@click.option("--wind-estimate", default=DEFAULT_WIND_ESTIMATE, show_default=True,
              help="Wind estimate fed to the NMPC, e.g. truth, horizontal, lagged(2), noisy(0.5), horizontal+lagged(2).")
@click.option("--state-estimate", type=click.Choice(["truth", "noisy"]), default="truth", show_default=True,
              help="State fed to the controller: the plant's true state, or the truth plus white noise on "
                   "position, velocity, attitude and body rates (an EKF's typical errors, seeded by --seed).")
@click.option("--perturb", type=FiniteFloat(min=0.0), default=0.0, show_default=True,
              help="Perturbed plant: scale the main coefficients by random factors in [1-p, 1+p].")
@click.option("--initial-offset", type=float, nargs=3, default=(0.0, 0.0, 0.0), show_default=True, metavar="N E D",
              help="Initial position offset from the reference, m (NED).")
@click.option("--start", type=click.Choice(STARTS), default=DEFAULT_START, show_default=True,
              help="Initial state: the controller's own reference at s = 0 (its sampling's attitude), or "
                   "trim-on-plan: the plan's first point flown in the wind by the exact wind triangle, the same "
                   "for every sampling and controller.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of turbulence, noise and perturbation.")
@click.option("--label", "labels", multiple=True, metavar="KEY=VALUE", help="Label stored with the flight (sweeps).")
@excitation_options
@click.option("--home", default=None, metavar="LAT,LON,ALT",
              help="Geodetic origin of the flight's NED frame: latitude and longitude in degrees, altitude in m AMSL "
                   "(maps in Foxglove and PX4 tools). Default: PX4 SITL's home 47.397742,8.545594,488.")
@click.option("--live", is_flag=True, default=False,
              help="Stream the run to the Foxglove app while it flies (WebSocket, the same topics as the file; "
                   "needs pip install 'fwctl[live]'). In Foxglove: Open connection, ws://localhost:PORT.")
@click.option("--live-port", type=int, default=DEFAULT_LIVE_PORT, show_default=True,
              help="Port of the --live WebSocket server (0: any free port, printed on stderr).")
@click.option("--ulog", "ulog_file", type=click.Path(dir_okay=False), default=None,
              help="Also export the flight as a PX4 ULog.")
@click.option("--tlog", "tlog_file", type=click.Path(dir_okay=False), default=None,
              help="Also export the flight as a MAVLink 2 telemetry log (.tlog, as a PX4 fixed wing streams it).")
@click.option("--output", "-o", "output", type=click.Path(dir_okay=False), default="flight.mcap", show_default=True,
              help="Output MCAP file.")
@format_option
def sim_command(plan_file, aircraft, plant_aircraft, plant_spec, plant_dt, duration, wind, turbulence, gusts,
                sampling, progress_mode, actuation, controller_kind, px4_params_file, mode, config_file, u_ref,
                wind_estimate, state_estimate, perturb, initial_offset, start, seed, labels, excite, excite_amplitude,
                excite_airspeeds, home, live, live_port, ulog_file, tlog_file, output, fmt) -> None:
    """``fwctl sim`` (its help text is written above, from the defaults)."""
    from fwctl.aircraft import load_aircraft
    from fwctl.control.px4.gains import fitted_params
    from fwctl.control.px4.params import load_px4_params
    from fwctl.io.flight_reader import load_flight
    from fwctl.io.live import FoxgloveLive
    from fwctl.io.px4_export import export_px4_ulog
    from fwctl.io.tlog_export import export_tlog
    from fwctl.score.metrics import compute_metrics
    from fwctl.sim.closed_loop import Gust, Scenario
    from fwctl.sim.jsbsim_plant import default_plant_dt_s, is_jsbsim_spec, plant_from_spec
    from fwctl.sim.plant import perturbed_aircraft
    from fwctl.sim.runner import excitation_program, identification_plan, simulate, uses_identification_plan

    check_output_file(output, "--output")
    check_output_file(ulog_file, "--ulog")
    cfg = _nmpc_config(config_file, mode, u_ref)
    if plan_file is None and uses_identification_plan(excite, excite_airspeeds):
        plan = identification_plan(load_aircraft(aircraft or DEFAULT_AIRCRAFT), excite_airspeeds)
        wind = CALM if wind is None else wind
    else:
        plan, wind = _plan_and_wind(plan_file, aircraft, wind)
    flight_s = DEFAULT_DURATION_S if plan.closed else plan.duration_s
    program = excitation_program(excite, plan.aircraft, airspeeds_m_s=excite_airspeeds,
                                 amplitude_scale=excite_amplitude, duration_s=duration or flight_s)
    if duration is None:
        duration = program.end_s + 5.0 if program is not None and not program.spans_flight else flight_s
    lab = _parse_labels(labels)
    if is_jsbsim_spec(plant_spec) and (plant_aircraft or perturb > 0):
        raise ConfigError(f"--plant {plant_spec} is the true aircraft: it cannot be combined with "
                          + ("--plant-aircraft" if plant_aircraft else "--perturb") + " (the built-in plant's options)")
    scn = Scenario(duration_s=duration, wind_ned=tuple(wind), turbulence=turbulence,
                   plant_dt_s=plant_dt if plant_dt is not None else default_plant_dt_s(plant_spec),
                   gusts=tuple(Gust(g[0], g[1], tuple(g[2:])) for g in gusts), wind_estimate=wind_estimate,
                   state_estimate=state_estimate, sampling=sampling, progress=progress_mode, actuation=actuation,
                   initial_offset_ned=tuple(initial_offset), start=start, seed=seed)
    home_geo = _parse_home(home)
    plant = plant_from_spec(plant_spec, scn, home_lla=home_geo)
    truth = load_aircraft(plant_aircraft) if plant_aircraft else None
    if perturb > 0:
        truth = perturbed_aircraft(truth or plan.aircraft, scale=perturb, seed=seed)
    if program is not None:
        lab.setdefault("excitation", excite)
        if excite_airspeeds:
            lab.setdefault("excite_airspeeds_m_s", ",".join(f"{v:g}" for v in excite_airspeeds))
    px4 = (load_px4_params(fitted_params(plan.aircraft), config_file=config_file, params_file=px4_params_file)
           if controller_kind == "px4" else None)
    n_steps = int(round(duration / scn.control_period_s))
    view = FoxgloveLive(live_port) if live else None
    if view is not None:
        click.echo(f"fwctl: live view on ws://localhost:{view.port} (Foxglove: Open connection)", err=True)
    try:
        with progress_bar(n_steps, "flying") as bar:
            out = simulate(plan, scn, output, nmpc_config=cfg, plant_aircraft=truth, progress=bar, program=program,
                           labels=lab, command_line=shlex.join(["fwctl"] + sys.argv[1:]), plant=plant,
                           home=home_geo, live=view, controller_kind=controller_kind,
                           px4_params=px4)
    finally:
        if view is not None:
            view.close()
    skip = min(10.0, out.stats.steps * scn.control_period_s / 3)  # of what was flown (an interrupt may cut it)
    metrics = compute_metrics(load_flight(out.path), skip_s=skip)
    result = {"output": str(out.path), "aircraft": plan.aircraft.name,
              "plant": plant.description() if plant is not None else "builtin",
              "duration_s": out.stats.steps * scn.control_period_s,
              "interrupted": out.stats.interrupted, "build": out.build_info, "solver": out.solver,
              "metrics": {k: m.value for k, m in metrics.items()}}
    if ulog_file:
        export_px4_ulog(out.path, plan.aircraft, ulog_file)
        result["ulog"] = str(ulog_file)
    if tlog_file:
        export_tlog(out.path, plan.aircraft, tlog_file)
        result["tlog"] = str(tlog_file)
    if program is not None:
        result["excitation"] = {"windows": len(program.windows), "segments": [list(x) for x in program.segments]}
    written = " and ".join(str(f) for f in (ulog_file, tlog_file) if f) or None
    result["controller"] = controller_kind
    emit(result, fmt, _summary_text(out, plan.aircraft.name, scn, wind, metrics, skip, written,
                                    plant.model.spec if plant is not None else None, controller_kind))
    if out.stats.interrupted:
        raise click.exceptions.Exit(130)


def _nmpc_config(config_file: str | None, mode: str | None, u_ref: str | None) -> NMPCConfig:
    """The NMPC configuration file (or the defaults) with the command line's overrides."""
    from fwctl.control.config import load_config

    cfg = load_config(config_file)
    if mode is not None:
        cfg = dataclasses.replace(cfg, mode=mode)
    if u_ref is not None:
        cfg = dataclasses.replace(cfg, u_ref=u_ref)
    return cfg


def _plan_and_wind(plan_file: str | None, aircraft: str | None,
                   wind: tuple[float, float, float] | None) -> tuple[Plan, tuple[float, float, float]]:
    """The plan to fly (``--plan``, re-inverted for ``--aircraft`` when given, else the built-in
    mission) and the wind (NED towards, m/s): the built-in mission's wind unless ``--wind`` was
    given."""
    from fwctl.aircraft import load_aircraft
    from fwctl.io.plan_artifact import read_plan
    from fwctl.plan.planner import with_aircraft
    from fwctl.sim.runner import default_plan

    if plan_file is None:
        plan = default_plan(load_aircraft(aircraft or DEFAULT_AIRCRAFT))
        return plan, (DEFAULT_WIND_NED if wind is None else wind)
    with warnings_about(plan_file):
        plan = read_plan(plan_file)
        if aircraft is not None:
            plan = with_aircraft(plan, load_aircraft(aircraft))
    return plan, (CALM if wind is None else wind)


def _parse_home(text: str | None) -> tuple[float, float, float]:
    """``--home LAT,LON,ALT`` (deg, deg, m AMSL), default DEFAULT_HOME; ConfigError otherwise."""
    from fwctl.model.geodesy import DEFAULT_HOME

    if text is None:
        return DEFAULT_HOME
    try:
        lat, lon, alt = (float(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(f"--home wants LAT,LON,ALT (degrees, degrees, m AMSL), got {text!r}") from None
    if not (math.isfinite(lat + lon + alt) and abs(lat) <= 90 and abs(lon) <= 180):
        raise ConfigError(f"--home {text!r}: latitude must be within ±90 and longitude within ±180 degrees")
    return lat, lon, alt


def _parse_labels(items: tuple[str, ...]) -> dict[str, str]:
    """``--label KEY=VALUE`` options as a dict; ConfigError for an item without ``=``."""
    lab = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--label wants KEY=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        lab[k] = v
    return lab


def _summary_text(out: SimOutcome, aircraft_name: str, scn: Scenario, wind: tuple[float, float, float],
                  metrics: dict[str, Metric], skip_s: float, ulog_file: str | None,
                  plant: str | None = None, controller: str = "nmpc") -> str:
    """The human-readable summary of a flight in ``wind`` (NED towards, m/s): tracking metrics
    after ``skip_s`` and NMPC timing."""

    def g(name, unit="", d=2):
        m = metrics.get(name)
        return "n/a" if m is None or not math.isfinite(m.value) else f"{m.value:.{d}f}{unit}"

    s = out.solver
    how = "the PX4-style baseline" if controller == "px4" else f"{scn.sampling} sampling"
    solver_line = ("  PX4-style: NPFG + TECS + attitude and rate loops, no solver" if controller == "px4" else
        f"  NMPC  median {s.get('solve_time_median_ms', math.nan):.3f} ms   p99 {s.get('solve_time_p99_ms', math.nan):.3f} ms"
        f"   SQP iterations {s.get('sqp_iterations_mean', math.nan):.2f}   fallbacks {out.stats.fallbacks}"
        + (f"   not converged in {out.stats.not_converged} steps (iteration limit)" if out.stats.not_converged else ""))
    return "\n".join([
        f"flew {out.stats.steps * scn.control_period_s:.1f} s of {aircraft_name}"
        + (f" on the {plant} plant" if plant else "") + f": {how}, "
        f"wind {tuple(wind)} m/s" + (" (INTERRUPTED)" if out.stats.interrupted else ""),
        f"  position RMSE  {g('position_rmse_m', ' m')}   cross-track RMSE {g('cross_track_rmse_m', ' m')}"
        f"   (after the first {skip_s:.3g} s)",
        f"  airspeed error mean {g('airspeed_error_mean_m_s', ' m/s')}   max alpha {g('alpha_max_deg', ' deg')}",
        solver_line,
        f"  wrote {out.path}" + (f" and {ulog_file}" if ulog_file else ""),
    ])
