"""``fwctl plan``: flatness-based reference trajectory for one aircraft → plan.mcap."""

from __future__ import annotations

import math

import click

from fwctl.cli.common import aircraft_option, check_output_file, emit, format_option, output_option, wind_option
from fwctl.errors import InfeasibleError
from fwctl.plan.choices import SHAPES


def _fmt(x, unit="", digits=2):
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.{digits}f}{unit}"


@click.command("plan")
@aircraft_option()
@click.option("--shape", type=click.Choice(SHAPES), default=None, help="Pattern to fly (or use --waypoints).")
@click.option("--waypoints", "waypoints_file", type=click.Path(dir_okay=False), default=None,
              help="Waypoint file (.toml, .csv or QGroundControl .plan); the path passes every waypoint. "
                   "Per-waypoint speeds in the file are not used: the plan flies at --airspeed.")
@click.option("--closed/--open", "closed", default=None,
              help="Close the waypoint list into a loop (default: what the file says, else open).")
@click.option("--airspeed", type=float, default=None, help="Planned airspeed, m/s (default: the cruise airspeed).")
@click.option("--altitude", type=float, default=100.0, show_default=True,
              help="Altitude of the pattern above home, m (NED down = -altitude).")
@click.option("--radius", type=float, default=150.0, show_default=True,
              help="Turn radius, m (circle, spiral, figure8 lobes, racetrack/lawnmower turns; ellipse: tightest turn).")
@click.option("--length", type=float, default=None,
              help="Length, m: racetrack straights / lawnmower legs (default 400), figure8 lobe-centre distance "
                   "(default 4 radius), ellipse major axis (default 4.5 radius).")
@click.option("--width", type=float, default=None, help="Ellipse minor axis, m (default 3 radius).")
@click.option("--turns", type=float, default=3.0, show_default=True, help="Spiral turns.")
@click.option("--climb-rate", type=float, default=2.0, show_default=True,
              help="Spiral climb rate, m/s (+ up, - descending).")
@click.option("--legs", type=int, default=4, show_default=True, help="Lawnmower legs.")
@click.option("--spacing", type=float, default=None, help="Lawnmower leg spacing, m (default 2 radius).")
@click.option("--heading", "heading_deg", type=float, default=0.0, show_default=True,
              help="Heading of the pattern's long axis, deg from north towards east.")
@click.option("--counter-clockwise", "ccw", is_flag=True, help="Fly the pattern counter-clockwise (left turns).")
@click.option("--wind-max", type=float, default=0.0, show_default=True,
              help="Wind speed, m/s, the plan must stay feasible in, from any horizontal direction "
                   "(a tailwind raises the ground speed and the bank a turn needs).")
@wind_option("--wind", help_extra=" The nominal reference is inverted for this wind.")
@click.option("--jump", "jumps", type=float, nargs=4, multiple=True, metavar="S_M N E D",
              help="Inject a position discontinuity of (N, E, D) m at arc length S_M m (repeatable; the "
                   "'infeasible reference' robustness experiment).")
@click.option("--strict", is_flag=True, help="An infeasible plan is an error (exit code 2, no file written).")
@click.option("--no-replan", is_flag=True, help="Do not re-plan an infeasible waypoint path.")
@click.option("--ds", "spacing_m", type=float, default=2.0, show_default=True,
              help="Spacing of the dense reference along the path, m.")
@output_option
@format_option
def plan_command(aircraft, shape, waypoints_file, closed, airspeed, altitude, radius, length, width, turns,
                 climb_rate, legs, spacing, heading_deg, ccw, wind_max, wind, jumps, strict, no_replan, spacing_m,
                 output, fmt) -> None:
    """Plan a flatness-based reference (geometry, full reference state, nominal inputs) and
    check it against the aircraft's envelope.

    Frames: NED (north, east, down), m; wind is the velocity of the air mass (towards).
    Prints length, duration, max bank, max load factor, max alpha and feasibility; writes the
    MCAP artifact with -o.
    """
    from fwctl.aircraft import load_aircraft
    from fwctl.io.plan_artifact import write_plan
    from fwctl.plan.planner import make_plan
    from fwctl.plan.waypoints import read_waypoints

    if (shape is None) == (waypoints_file is None):
        raise click.UsageError("give exactly one of --shape or --waypoints")
    check_output_file(output, "--output")
    ac = load_aircraft(aircraft)
    kwargs = dict(airspeed_m_s=airspeed, wind_max_m_s=wind_max, wind_ned_m_s=wind,
                  jumps=[(j[0], j[1:]) for j in jumps], replan=not no_replan, spacing_m=spacing_m)
    if shape is not None:
        opts = {"radius_m": radius, "heading_deg": heading_deg, "clockwise": not ccw}
        if shape in ("ellipse", "figure8", "racetrack", "lawnmower") and length is not None:
            opts["length_m"] = length
        if shape == "ellipse" and width is not None:
            opts["width_m"] = width
        if shape == "spiral":
            opts.update(turns=turns, climb_rate_m_s=climb_rate)
            opts.pop("heading_deg")
        if shape == "lawnmower":
            opts["legs"] = legs
            if spacing is not None:
                opts["spacing_m"] = spacing
        if shape in ("circle",):
            opts.pop("heading_deg")
        if shape == "figure8":
            opts.pop("clockwise")
        plan = make_plan(ac, shape=shape, shape_options=opts, altitude_m=altitude, **kwargs)
    else:
        ws = read_waypoints(waypoints_file, closed=closed)
        plan = make_plan(ac, waypoints=ws.ned, closed=ws.closed, **kwargs)
        plan.source["file"] = str(waypoints_file)
    rep = plan.feasibility
    if strict and not rep.feasible:
        # the most severe physical limit first (the curvature ratio restates the bank limit)
        pool = [v for v in rep.violations if v.quantity != "curvature_ratio"] or list(rep.violations)
        worst = max(pool, key=lambda v: v.excess / max(abs(v.limit), 1e-9) if v.limit else v.excess)
        first = worst.describe()
        more = f" (and {len(rep.violations) - 1} more)" if len(rep.violations) > 1 else ""
        raise InfeasibleError(f"plan infeasible for {ac.name}: {first}{more}")
    if output is not None:
        write_plan(plan, output)
    summ = plan.summary()
    summ["output"] = output
    lines = [
        f"{ac.name} plan: {plan.source.get('shape', 'waypoints')}, {'closed' if plan.closed else 'open'}",
        f"  length      {plan.length_m:10.1f} m      duration {plan.duration_s:8.1f} s at {plan.airspeed_m_s:g} m/s",
        f"  max bank    {_fmt(summ['max_bank_deg'], ' deg'):>12}   max load factor {_fmt(summ['max_load_factor'])}"
        f"   max alpha {_fmt(summ['max_alpha_deg'], ' deg')}",
        f"  wind max    {rep.wind_max_m_s:10.1f} m/s ({rep.wind_directions} directions checked)"
        + (f", re-planned {rep.replans}x" if rep.replans else ""),
        "  feasible    " + ("yes" if rep.feasible else f"NO ({len(rep.violations)} violation(s))"),
    ]
    lines += [f"    - {v.describe()}" for v in rep.violations]
    if output is not None:
        lines.append(f"  wrote       {output}")
    emit(summ, fmt, "\n".join(lines))
