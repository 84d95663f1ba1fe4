"""``fwctl fly`` (the NMPC flies a PX4 vehicle over MAVLink) and ``fwctl sitl`` (a MAVLink test
vehicle made from fwctl's plant): glue over :mod:`fwctl.link`."""

from __future__ import annotations

import dataclasses
import json
import math
import shlex
import sys

import click

from fwctl.cli.common import aircraft_option, check_output_file, emit, format_option, wind_option
from fwctl.errors import ConfigError
from fwctl.link.defaults import LATENCY_COMPENSATION, SOLVE_BUDGET_SHARE
from fwctl.plan.choices import SAMPLINGS
from fwctl.sim.defaults import DEFAULT_AIRCRAFT

FLY_SYSTEM_ID, FLY_COMPONENT_ID = 255, 191  # a ground/companion system id; MAV_COMP_ID_ONBOARD_COMPUTER
SAFETY_STOP_EXIT = 4

signing_option = click.option(
    "--signing-key", "signing_key", default=None, envvar="FWCTL_SIGNING_KEY", show_envvar=True,
    help="MAVLink 2 signing: 64 hex digits (the 32-byte key) or a passphrase (its SHA-256 is the key). "
         "Outgoing messages are signed; unsigned or wrongly signed ones are refused. Prefer the "
         "environment variable: a command line is visible to every user of the machine.")


def _command_line() -> str:
    """The command line with any signing key replaced by ***."""
    args, out, hide = sys.argv[1:], [], False
    for a in args:
        if hide:
            out.append("***")
            hide = False
        elif a == "--signing-key":
            out.append(a)
            hide = True
        elif a.startswith("--signing-key="):
            out.append("--signing-key=***")
        else:
            out.append(a)
    return shlex.join(["fwctl"] + out)


@click.command("fly")
@click.option("--connect", "url", required=True,
              help="MAVLink connection as pymavlink takes it: udpin:0.0.0.0:14540 (PX4 SITL's offboard "
                   "port), udpout:HOST:PORT, tcp:HOST:PORT, or a serial device /dev/ttyUSB0,921600.")
@click.option("--plan", "plan_file", type=click.Path(dir_okay=False), default=None,
              help="plan.mcap from 'fwctl plan' (default: the built-in mission); positions are NED about "
                   "the vehicle's home (see --frame).")
@aircraft_option(default=None, help_extra=" The controller's model (default: the plan's aircraft).")
@click.option("--duration", type=float, default=None, help="Flight time, s (default: until Ctrl-C).")
@click.option("--takeover", is_flag=True,
              help="Take the vehicle over in OFFBOARD. Without it the NMPC only shadows the vehicle and "
                   "records what it would have commanded. fwctl never arms or takes off.")
@click.option("--max-deviation", type=float, default=50.0, show_default=True,
              help="Hand back when the aircraft is farther than this from the plan, m.")
@click.option("--stale-state", type=float, default=0.2, show_default=True,
              help="Hand back when the vehicle's state is older than this, s.")
@click.option("--max-fallbacks", type=int, default=5, show_default=True,
              help="Hand back after this many solver fallbacks in a row.")
@click.option("--frame", type=click.Choice(["home", "local"]), default="home", show_default=True,
              help="The plan's NED origin: the vehicle's home position, or PX4's local origin.")
@click.option("--rate", "rate_hz", type=float, default=100.0, show_default=True, help="Control rate, Hz.")
@click.option("--sampling", type=click.Choice(SAMPLINGS), default="wind-aware",
              show_default=True, help="Reference sampling (as fwctl sim).")
@click.option("--mode", type=click.Choice(["sqp", "rti"]), default=None, help="NMPC solve (as fwctl sim).")
@click.option("--config", "config_file", type=click.Path(dir_okay=False), default=None,
              help="NMPC weights/options TOML (as fwctl sim).")
@click.option("--max-solve-time", "max_solve_time_ms", type=float, default=None,
              help="Wall-time budget of one NMPC solve, ms: no SQP iteration starts after it and the latest "
                   "iterate is sent, so that a slow solve does not cost the period [default: the config's "
                   "max_solve_time_s, else 60 % of the control period].")
@click.option("--connect-timeout", type=float, default=10.0, show_default=True,
              help="Give up when no vehicle heartbeat arrives within this, s.")
@click.option("--busy-wait/--no-busy-wait", default=True, show_default=True,
              help="Spin between control periods (a real-time loop keeps its core; costs one core) or sleep.")
@click.option("--latency-compensation/--no-latency-compensation", default=LATENCY_COMPENSATION,
              show_default=True,
              help="Solve from the vehicle's state predicted over the link's dead time (state age + TIMESYNC "
                   "round trip + solve time) against the reference that far ahead (measured worse than without "
                   "it against fwctl sitl: docs/fly.md).")
@signing_option
@click.option("--output", "-o", "output", type=click.Path(dir_okay=False), default="flight.mcap", show_default=True,
              help="Output MCAP file (opens in fwctl score and Foxglove like a sim flight).")
@format_option
def fly_command(url, plan_file, aircraft, duration, takeover, max_deviation, stale_state, max_fallbacks, frame,
                rate_hz, sampling, mode, config_file, max_solve_time_ms, connect_timeout, busy_wait, latency_compensation, signing_key,
                output, fmt) -> None:
    """Fly a plan with the NMPC on a PX4 vehicle over MAVLink, in real time.

    Sends body-rate + thrust setpoints (SET_ATTITUDE_TARGET) in OFFBOARD at the control rate and
    hands the vehicle back (stops streaming, asks for its previous mode) on Ctrl-C or SIGTERM, a
    stale state, a departure from the plan's corridor or repeated solver fallbacks. The vehicle must
    already be flying: fwctl never arms or takes off.
    """
    check_output_file(output, "--output")  # before connecting: not after the vehicle answered
    from fwctl.control.config import load_config
    from fwctl.control.nmpc import NMPC
    from fwctl.io.flight_reader import load_flight
    from fwctl.link.fly import FlyConfig, OffboardFlight
    from fwctl.link.protocol import MavLink, parse_signing_key
    from fwctl.score.metrics import compute_metrics

    if not rate_hz > 0:
        raise ConfigError("--rate must be positive")
    cfg_nmpc = load_config(config_file)
    if mode is not None:
        cfg_nmpc = dataclasses.replace(cfg_nmpc, mode=mode)
    if max_solve_time_ms is not None:
        if not max_solve_time_ms > 0:
            raise ConfigError(f"--max-solve-time must be positive, got {max_solve_time_ms:g} ms")
        cfg_nmpc = dataclasses.replace(cfg_nmpc, max_solve_time_s=max_solve_time_ms / 1000.0)
    elif cfg_nmpc.max_solve_time_s == math.inf:
        cfg_nmpc = dataclasses.replace(cfg_nmpc, max_solve_time_s=SOLVE_BUDGET_SHARE / rate_hz)
    plan = _plan(plan_file, aircraft)
    cfg = FlyConfig(duration_s=duration, control_period_s=1.0 / rate_hz, takeover=takeover,
                    max_deviation_m=max_deviation, stale_state_s=stale_state, max_fallbacks=max_fallbacks,
                    frame=frame, sampling=sampling, busy_wait=busy_wait,
                    connect_timeout_s=connect_timeout, latency_compensation=latency_compensation)
    key = parse_signing_key(signing_key) if signing_key else None
    mpc = NMPC(plan.aircraft, cfg_nmpc, control_period_s=cfg.control_period_s)  # built before connecting
    link = MavLink(url, system=FLY_SYSTEM_ID, component=FLY_COMPONENT_ID, signing_key=key)
    try:
        flight = OffboardFlight(plan, cfg, link, mpc, cfg_nmpc, output, command_line=_command_line(),
                                on_event=lambda text: click.echo(f"fwctl fly: {text}", err=True))
        out = flight.run()
    finally:
        link.close()
    skip = min(10.0, out.stats.steps * cfg.control_period_s / 3)
    # a flight that ended within its first periods (e.g. a safety stop at once) has nothing to score:
    # its reason is what the user needs, not a scoring error
    metrics = compute_metrics(load_flight(out.path), skip_s=skip) if out.stats.steps >= 3 else {}
    result = {"output": str(out.path), "ended_by": out.ended_by, "message": out.message, "takeover": takeover,
              "duration_s": out.stats.steps * cfg.control_period_s, "handback": out.handback,
              "realtime": out.realtime, "solver": out.solver,
              "metrics": {k: m.value for k, m in metrics.items() if math.isfinite(m.value)}}
    emit(result, fmt, _fly_text(out, cfg, metrics, skip))
    if out.safety_stop:
        click.echo(f"fwctl: fly: stopped: {out.message}", err=True)
        raise click.exceptions.Exit(SAFETY_STOP_EXIT)
    if out.ended_by == "interrupted":
        raise click.exceptions.Exit(130)


def _fly_text(out, cfg, metrics, skip_s: float) -> str:
    rt, s = out.realtime, out.solver

    def g(d, key, fmt=".2f"):
        v = d.get(key)
        return "n/a" if v is None or not math.isfinite(v) else format(v, fmt)

    m = metrics.get("position_rmse_m")
    rmse = "n/a" if m is None or not math.isfinite(m.value) else f"{m.value:.2f} m"
    return "\n".join([
        f"flew {out.stats.steps * cfg.control_period_s:.1f} s "
        f"({'offboard' if cfg.takeover else 'shadow mode'}); ended: {out.ended_by}"
        + (f" - {out.message}" if out.message else ""),
        f"  position RMSE {rmse} (after the first {skip_s:.3g} s)",
        f"  periods {rt.get('periods', 0)}   missed deadlines {rt.get('missed_deadlines', 0)} "
        f"({g(rt, 'missed_pct')} %)   state-to-setpoint median {g(rt, 'state_to_setpoint_median_ms')} ms "
        f"p99 {g(rt, 'state_to_setpoint_p99_ms')} ms",
        f"  NMPC median {g(s, 'solve_time_median_ms', '.3f')} ms   p99 {g(s, 'solve_time_p99_ms', '.3f')} ms   "
        f"fallbacks {out.stats.fallbacks}",
        f"  wrote {out.path}",
    ])


@click.command("sitl")
@click.option("--listen", "url", required=True,
              help="MAVLink connection for the vehicle: udpin:127.0.0.1:14540 (fwctl fly --connect "
                   "udpout:127.0.0.1:14540), or udpout:127.0.0.1:14540 like PX4 SITL (fly --connect "
                   "udpin:0.0.0.0:14540).")
@aircraft_option(default=None, help_extra=" The simulated aircraft (default: the plan's); with --plan the plan "
                 "is re-inverted for it, without, the built-in mission is its own.")
@click.option("--plan", "plan_file", type=click.Path(dir_okay=False), default=None,
              help="plan.mcap: the vehicle starts trimmed at its start (default: the built-in mission).")
@wind_option("--wind", help_extra=" Default 0.")
@click.option("--plant", "plant", default="builtin", show_default=True, metavar="builtin|jsbsim:MODEL",
              help="The simulated aircraft: builtin (fwctl's plant at 1 kHz) or a JSBSim aircraft (jsbsim:c172p); "
                   "the rate loop and hold keep --aircraft's model.")
@click.option("--latency-ms", type=float, default=0.0, show_default=True, help="One-way link delay, each direction.")
@click.option("--jitter-ms", type=float, default=0.0, show_default=True, help="Uniform extra delay up to this.")
@click.option("--loss", type=float, default=0.0, show_default=True, help="Packet loss probability, each direction.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of jitter and loss.")
@click.option("--offboard-loss", type=float, default=1.0, show_default=True,
              help="Offboard-loss time, s (PX4's COM_OF_LOSS_T): then the failsafe switches to Hold.")
@click.option("--blackout", type=str, default=None, metavar="START,DURATION",
              help="A link outage (both directions) START s after the vehicle first enters OFFBOARD, for "
                   "DURATION s (failsafe tests).")
@click.option("--duration", type=float, default=None, help="Run time, s (default: until Ctrl-C or SIGTERM).")
@signing_option
@format_option
def sitl_command(url, aircraft, plan_file, wind, plant, latency_ms, jitter_ms, loss, seed, offboard_loss, blackout,
                 duration, signing_key, fmt) -> None:
    """A MAVLink TEST VEHICLE made from fwctl's plant, for testing 'fwctl fly' on one machine.

    It is NOT an autopilot: no estimator, arming, take-off, landing or mission. It starts airborne
    and trimmed at the plan's start in a PX4-like Hold (AUTO.LOITER), flies in wall-clock time
    with a PX4-like body-rate loop, and follows PX4's offboard rules: DO_SET_MODE to OFFBOARD only
    while body-rate setpoints stream, the offboard-loss failsafe to Hold, heartbeats with PX4's
    custom modes, SET_MESSAGE_INTERVAL. Events go to stderr; the summary to stdout at the end.
    """
    if duration is not None and not (duration > 0 and math.isfinite(duration)):
        raise ConfigError(f"--duration must be a positive number of seconds, got {duration:g}")
    from fwctl.link.protocol import LinkImpairment, MavLink, parse_signing_key
    from fwctl.link.sitl import HOME_LAT_LON_ALT, SitlConfig, SitlVehicle
    from fwctl.sim.jsbsim_plant import default_plant_dt_s, plant_from_spec

    plan = _plan(plan_file, aircraft)
    ac = plan.aircraft
    cfg = SitlConfig(wind_ned=tuple(wind), offboard_loss_s=offboard_loss, blackout=_pair(blackout),
                     plant_dt_s=min(default_plant_dt_s(plant), 0.01))
    plant_block = plant_from_spec(plant, cfg, home_lla=HOME_LAT_LON_ALT)
    key = parse_signing_key(signing_key) if signing_key else None
    imp = LinkImpairment(latency_s=latency_ms * 1e-3, jitter_s=jitter_ms * 1e-3, loss=loss, seed=seed)
    link = MavLink(url, system=cfg.system_id, component=cfg.component_id, signing_key=key, impairment=imp)
    try:
        vehicle = SitlVehicle(plan, ac, cfg, link, plant=plant_block,
                              on_event=lambda t, text: click.echo(f"fwctl sitl: t = {t:.2f} s: {text}", err=True))
        click.echo(f"fwctl sitl: {ac.name} in AUTO.LOITER at the plan's start on {url} (a test vehicle, not an "
                   "autopilot)", err=True)
        stats = vehicle.run(duration)
    finally:
        link.close()
    d = stats.as_dict()
    emit(d, fmt, json.dumps(d))


def _plan(plan_file: str | None, aircraft: str | None):
    """The plan to fly: ``--plan`` (re-inverted for ``--aircraft`` when given) or the built-in mission."""
    from fwctl.aircraft import load_aircraft
    from fwctl.io.plan_artifact import read_plan
    from fwctl.plan.planner import with_aircraft
    from fwctl.sim.runner import default_plan

    if plan_file is None:
        return default_plan(load_aircraft(aircraft or DEFAULT_AIRCRAFT))
    plan = read_plan(plan_file)
    return with_aircraft(plan, load_aircraft(aircraft)) if aircraft is not None else plan


def _pair(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    parts = text.replace(",", " ").split()
    try:
        a, b = (float(p) for p in parts)
    except ValueError:
        raise ConfigError(f"--blackout wants START,DURATION, got {text!r}") from None
    return a, b
