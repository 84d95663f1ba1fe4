"""``fwctl aircraft list|show|trim|modes``: find and inspect aircraft files."""

from __future__ import annotations

import dataclasses
import math

import click

from fwctl.cli.common import FiniteFloat, aircraft_option, emit, format_option


@click.group("aircraft")
def aircraft_group() -> None:
    """List, show, trim and convert aircraft files."""


@aircraft_group.command("list")
@format_option
def list_command(fmt: str) -> None:
    """List the aircraft files on the search path and where each comes from.

    \b
    Search path, first match wins:
      $FWCTL_AIRCRAFT_PATH   directories separated by ':' (env)
      ~/.config/fwctl/aircraft   or $XDG_CONFIG_HOME/fwctl/aircraft (user)
      the files shipped with fwctl (shipped)
    A file shadowed by one of the same name earlier on the path is marked.
    """
    from fwctl.aircraft import aircraft_files, aircraft_search_path

    files = aircraft_files()
    search = aircraft_search_path()
    result = {
        "aircraft": [{"name": a.name, "origin": a.origin, "path": str(a.path), "used": a.shadowed_by is None,
                      "shadowed_by": None if a.shadowed_by is None else str(a.shadowed_by)} for a in files],
        "search_path": [{"origin": d.origin, "path": str(d.path), "exists": d.path.is_dir()} for d in search],
    }
    width = max([len(a.name) for a in files] + [4])
    lines = [f"{'name':<{width}}  origin   path"]
    for a in files:
        mark = "" if a.shadowed_by is None else f"  (shadowed by {a.shadowed_by})"
        lines.append(f"{a.name:<{width}}  {a.origin:<7}  {a.path}{mark}")
    lines += ["", "search path (first match wins):"]
    lines += [f"  {d.origin:<7}  {d.path}" + ("" if d.path.is_dir() else "  (does not exist)") for d in search]
    emit(result, fmt, "\n".join(lines))


@aircraft_group.command("show")
@aircraft_option()
@format_option
def show_command(aircraft: str, fmt: str) -> None:
    """Print the validated contents of an aircraft file."""
    from fwctl.aircraft import load_aircraft

    ac = load_aircraft(aircraft)
    d = dataclasses.asdict(ac)
    lines = [f"{ac.name}: {ac.description}", f"  file: {ac.path}", f"  source: {ac.provenance.source}"]
    for sec in ("mass", "geometry", "environment", "propulsion", "actuators", "envelope"):
        lines.append(f"  [{sec}]")
        lines += [f"    {k} = {v}" for k, v in d[sec].items()]
    lines.append("  [aero] (non-zero terms)")
    lines += [f"    {k} = {v}" for k, v in d["aero"].items() if v != 0.0]
    lines.append(f"  [stall] enabled = {ac.stall.enabled}")
    emit(d, fmt, "\n".join(lines))


def _trim_options(fn):
    fn = click.option("--airspeed", type=FiniteFloat(), default=None,
                      help="Airspeed, m/s (default: the file's cruise airspeed).")(fn)
    fn = click.option("--radius", type=float, default=None,
                      help="Turn radius in the air mass, m (+ right turn); omit for straight flight.")(fn)
    fn = click.option("--climb-rate", type=FiniteFloat(), default=0.0, show_default=True,
                      help="Climb rate, m/s (+ up, - descent).")(fn)
    return fn


def _airspeed(ac, airspeed):
    return airspeed if airspeed is not None else (ac.envelope.cruise_airspeed_m_s or
                                                   0.5 * (ac.envelope.airspeed_min_m_s + ac.envelope.airspeed_max_m_s))


@aircraft_group.command("trim")
@aircraft_option()
@_trim_options
@format_option
def trim_command(aircraft: str, airspeed, radius, climb_rate, fmt) -> None:
    """Steady level, climbing or coordinated-turn trim; exit code 2 if it is infeasible."""
    from fwctl.aircraft import load_aircraft
    from fwctl.model.trim import trim

    ac = load_aircraft(aircraft)
    va = _airspeed(ac, airspeed)
    tr = trim(ac, va, climb_rate_m_s=climb_rate, turn_radius_m=radius)
    d = tr.as_dict()
    d["aircraft"] = ac.name
    what = "straight" if radius is None else f"turn radius {radius:g} m"
    text = "\n".join([
        f"{ac.name} trim at {va:g} m/s, climb {climb_rate:g} m/s, {what}",
        f"  alpha      {d['alpha_deg']:9.4f} deg    beta  {d['beta_deg']:9.4f} deg",
        f"  bank (mu)  {d['bank_mu_deg']:9.4f} deg    pitch {d['pitch_deg']:9.4f} deg   roll {d['roll_deg']:9.4f} deg",
        f"  throttle   {d['delta_t']:9.4f}",
        f"  elevator   {d['delta_e_deg']:9.4f} deg    aileron {d['delta_a_deg']:9.4f} deg   rudder {d['delta_r_deg']:9.4f} deg",
        f"  residuals  force {d['force_residual_N']:.2e} N   moment {d['moment_residual_N_m']:.2e} N m  "
        f"({d['iterations']} Newton iterations)",
        "  feasible   " + ("yes" if tr.feasible else "NO: " + "; ".join(tr.violations)),
    ])
    emit(d, fmt, text)
    if not tr.feasible:
        raise click.exceptions.Exit(2)


@aircraft_group.command("modes")
@aircraft_option()
@click.option("--airspeed", type=FiniteFloat(), default=None, help="Airspeed, m/s (default: cruise).")
@format_option
def modes_command(aircraft: str, airspeed, fmt) -> None:
    """Classical linear modes about straight level trim (minimal coordinates)."""
    from fwctl.aircraft import load_aircraft
    from fwctl.model.trim import modes, trim

    ac = load_aircraft(aircraft)
    va = _airspeed(ac, airspeed)
    tr = trim(ac, va)
    ms = modes(ac, tr)
    lines = [f"{ac.name} linear modes at {va:g} m/s level trim (minimal coordinates u v w p q r roll pitch)",
             f"  {'mode':<13} {'eigenvalue (1/s)':>24} {'omega_n rad/s':>14} {'zeta':>7} {'T or tau s':>11}  status"]
    for m in ms:
        lam = m.eigenvalue
        ev = f"{lam.real:.4f}" + (f" ± {abs(lam.imag):.4f}j" if abs(lam.imag) > 0 else "")
        if m.time_constant_s is None:
            t = 2 * math.pi / abs(lam.imag)
        else:
            t = m.time_constant_s
        status = "stable" if m.stable else ("slowly divergent" if abs(lam.real) < 0.5 else "UNSTABLE")
        if not m.stable and m.time_constant_s is not None:
            status += f" (doubles in {math.log(2) / lam.real:.1f} s)"
        lines.append(f"  {m.name:<13} {ev:>24} {m.natural_frequency_rad_s:14.4f} {m.damping_ratio:7.3f} {t:11.3f}  {status}")
    emit({"aircraft": ac.name, "airspeed_m_s": va, "modes": [m.as_dict() for m in ms]}, fmt, "\n".join(lines))


@aircraft_group.command("from-jsbsim")
@click.argument("model")
@click.option("--output", "-o", "output", type=click.Path(dir_okay=False), required=True,
              help="The aircraft TOML to write (written atomically; an existing file is replaced, as fwctl sysid does).")
@click.option("--airspeed", type=FiniteFloat(), default=None,
              help="Conversion airspeed, m/s (default: level flight at JSBSim trim throttle 0.7).")
@click.option("--altitude", type=float, default=None, help="Conversion altitude above sea level, m (default 300).")
@click.option("--name", default=None, help="Aircraft name in the file (default: the file's stem).")
@format_option
def from_jsbsim_command(model: str, output: str, airspeed, altitude, name, fmt) -> None:
    """Convert the JSBSim aircraft MODEL (a bundled name such as c172p or J3Cub, or a path to
    .../aircraft/NAME/NAME.xml) into an fwctl aircraft file, linearised about JSBSim's own trim
    (docs/jsbsim.md)."""
    from pathlib import Path

    from fwctl.io.atomic import write_atomically
    from fwctl.jsbsim.convert import convert
    from fwctl.jsbsim.trim import DEFAULT_ALTITUDE_M
    from fwctl.model.trim import trim

    out = Path(output)
    conv = convert(model, airspeed_m_s=airspeed, altitude_m=DEFAULT_ALTITUDE_M if altitude is None else altitude,
                   name=name or out.stem)
    write_atomically(out, conv.toml)  # a temporary name of its own: concurrent runs never share it
    ac, tr = conv.aircraft, conv.trim
    fw = trim(ac, ac.envelope.cruise_airspeed_m_s)
    rep = dict(conv.report, output=str(out),
               fwctl_trim={"alpha_deg": math.degrees(fw.alpha), "delta_e_deg": math.degrees(fw.u[1]),
                           "delta_t": float(fw.u[0])})
    lines = [f"{ac.name}: from JSBSim {conv.report['model']} (JSBSim {conv.report['jsbsim_version']}) -> {out}",
             f"  mass {ac.mass.mass_kg:.1f} kg, span {ac.geometry.span_m:.2f} m, wing {ac.geometry.wing_area_m2:.2f} m2",
             f"  cruise {ac.envelope.cruise_airspeed_m_s:.2f} m/s (range {ac.envelope.airspeed_min_m_s:.1f}.."
             f"{ac.envelope.airspeed_max_m_s:.1f}), stall alpha {ac.envelope.alpha_stall_deg:.1f} deg",
             f"  trim     JSBSim: alpha {math.degrees(tr.alpha):7.3f} deg  elevator {math.degrees(tr.u[1]):7.3f} deg  "
             f"throttle {tr.u[0]:.4f}",
             f"           fwctl:  alpha {math.degrees(fw.alpha):7.3f} deg  elevator {math.degrees(fw.u[1]):7.3f} deg  "
             f"throttle {fw.u[0]:.4f}",
             f"  thrust fit RMS {conv.report['thrust_fit']['rms_N']:.1f} N over the envelope",
             "  not expressed by the TOML (sizes at the conversion point):"]
    lines += [f"    - {s['text']}" for s in conv.report["unexpressed"]]
    emit(rep, fmt, "\n".join(lines))
