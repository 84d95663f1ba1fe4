"""``fwctl sweep``: fly a grid of flights (winds × samplings × directions × seeds × turbulence ×
aircraft × plants × controllers × actuations × wind estimates × u_refs × starts) locally or on a
Dask cluster → sweep.json; resumable."""

from __future__ import annotations

import click

from fwctl.cli.common import SAMPLING_HELP, TURBULENCE_HELP, check_output_dir, emit, format_option, progress_bar
from fwctl.plan.choices import SAMPLINGS
from fwctl.control.choices import U_REFS
from fwctl.sim.defaults import (ACTUATIONS, CONTROLLERS, DEFAULT_ACTUATION, DEFAULT_AIRCRAFT, DEFAULT_DURATION_S,
                                DEFAULT_START, DEFAULT_WIND_ESTIMATE, STARTS, TURBULENCE_LEVELS)


def _floats(text: str | None) -> tuple[float, ...] | None:
    if text is None:
        return None
    try:
        return tuple(float(v) for v in text.replace(",", " ").split())
    except ValueError:
        raise click.BadParameter(f"expected numbers, got {text!r}") from None


def _ints(text: str | None) -> tuple[int, ...] | None:
    values = _floats(text)
    if values is None:
        return None
    if any(v != int(v) for v in values):
        raise click.BadParameter(f"expected integers, got {text!r}")
    return tuple(int(v) for v in values)


def _eta(seconds: float | None) -> str:
    if seconds is None:
        return "ETA --"
    m, s = divmod(int(round(seconds)), 60)
    return f"ETA {m}m{s:02d}s" if m else f"ETA {s}s"


GRID_DEFAULTS = {"winds_m_s": (2.0, 4.0, 6.0, 8.0, 10.0), "samplings": SAMPLINGS, "directions": 4, "seeds": (0,)}
"""The grid without options: the seed's wind table."""


def _default(key: str, sep: str = " ") -> str:
    """``  [default: ...]`` of a grid option, written from :data:`GRID_DEFAULTS`."""
    value = GRID_DEFAULTS[key]
    text = sep.join(f"{v:g}" if isinstance(v, float) else str(v) for v in value) if isinstance(value, tuple) else value
    return f"  [default: {text}]"


@click.command("sweep")
@click.option("--plan", "plan_file", type=click.Path(dir_okay=False), default=None,
              help="plan.mcap (default: the built-in mission of 'fwctl sim' for each aircraft).")
@click.option("--grid", "grid_file", type=click.Path(dir_okay=False), default=None,
              help="TOML sweep file with a [grid] table (keys: winds_m_s, samplings, directions, seeds, turbulence, "
                   "aircraft, plants, controllers, actuations, wind_estimates, u_refs, starts); options given here "
                   "override it.")
@click.option("--aircraft", "aircraft", multiple=True,
              help=f"Aircraft name or TOML file (repeat for an aircraft axis).  [default: {DEFAULT_AIRCRAFT}]")
@click.option("--winds", default=None, help="Wind speeds, m/s (commas or spaces)." + _default("winds_m_s"))
@click.option("--sampling", "samplings", multiple=True, type=click.Choice(SAMPLINGS),
              help="Reference sampling strategies, one case each (repeat for several): " + SAMPLING_HELP + "."
                   + _default("samplings", ", "))
@click.option("--directions", type=int, default=None, help="Wind directions (towards), evenly spaced from north."
                                                           + _default("directions"))
@click.option("--seeds", default=None, help="Seeds of turbulence, noise and perturbation." + _default("seeds"))
@click.option("--turbulence", "turbulence", multiple=True, type=click.Choice(TURBULENCE_LEVELS),
              help=TURBULENCE_HELP + " levels, one case each (repeat for several; none: still air).  "
                   "[default: none]")
@click.option("--plant", "plants", multiple=True,
              help="Plants (repeat): builtin, perturbed:SCALE (coefficients scaled by a seeded factor in "
                   "[1-SCALE, 1+SCALE]) or jsbsim:MODEL (a JSBSim aircraft).  [default: builtin]")
@click.option("--plant-dt", type=float, default=None,
              help="Plant integration step, s (default: 0.001 for the built-in plant, 1/120 for JSBSim).")
@click.option("--controller", "controllers", multiple=True, type=click.Choice(CONTROLLERS),
              help="Controllers (repeat): nmpc (one case per sampling) and px4, the PX4-style baseline "
                   "(one case per wind, its pivot column px4).  [default: nmpc]")
@click.option("--actuation", "actuations", multiple=True, type=click.Choice(ACTUATIONS),
              help="NMPC actuation (repeat for an axis): its surfaces directly, or body rates + thrust through a "
                   "PX4-like rate loop (as the paper deploys it).  [default: " + DEFAULT_ACTUATION + "]")
@click.option("--wind-estimate", "wind_estimates", multiple=True,
              help="Wind estimate fed to the controller (repeat for an axis), e.g. truth, horizontal (PX4's "
                   "horizontal-only estimate), lagged(2), noisy(0.5).  [default: " + DEFAULT_WIND_ESTIMATE + "]")
@click.option("--u-ref", "u_refs", multiple=True, type=click.Choice(U_REFS),
              help="NMPC input reference (repeat for an axis): the plan's nominal inputs, or level trim at every "
                   "node (the paper).  [default: the --config file's, else reference]")
@click.option("--start", "starts", multiple=True, type=click.Choice(STARTS),
              help="Initial state (repeat for an axis): each controller's own reference at s = 0, or "
                   "trim-on-plan: the plan's first point in the case's wind by the exact wind triangle, the same "
                   "for every strategy.  [default: " + DEFAULT_START + "]")
@click.option("--duration", type=float, default=DEFAULT_DURATION_S, show_default=True, help="Flight time per case, s.")
@click.option("--config", "config_file", type=click.Path(dir_okay=False), default=None, help="NMPC config TOML.")
@click.option("--workers", "--jobs", "workers", type=click.IntRange(min=1), default=None,
              help="Local worker processes (default: the number of cores).")
@click.option("--scheduler", default=None, metavar="tcp://HOST:PORT",
              help="Run the cases on this Dask scheduler's cluster instead of locally (pip install 'fwctl[cluster]').")
@click.option("--shared-dir", is_flag=True,
              help="The cluster's workers can write to OUTDIR (else each flight comes back to this machine).")
@click.option("--outdir", "-o", default="sweep", show_default=True, help="Folder for the flights and sweep.json.")
@format_option
def sweep_command(plan_file, grid_file, aircraft, winds, samplings, directions, seeds, turbulence, plants, plant_dt,
                  controllers, actuations, wind_estimates, u_refs, starts, duration, config_file, workers, scheduler, shared_dir, outdir, fmt) -> int:
    """Fly a grid of flights; rerun the same command to resume (finished cases are skipped).

    The seed's wind table is the default grid: every wind speed × sampling strategy × direction ×
    seed. Then: fwctl score OUTDIR/sweep.json (rows = wind speed, columns = sampling strategy).
    Exit code 1 when some cases failed (each is recorded in sweep.json with its error).
    To leave out the start of every flight: fwctl score OUTDIR/sweep.json --skip S.
    """
    from fwctl.sim.closed_loop import Scenario
    from fwctl.sim.sweep import SweepGrid, run_sweep

    check_output_dir(outdir, "--outdir")
    given = {"winds_m_s": _floats(winds), "samplings": tuple(samplings) or None, "directions": directions,
             "seeds": _ints(seeds), "turbulence": tuple(turbulence) or None,
             "aircraft": tuple(aircraft) if len(aircraft) > 1 else None, "plants": tuple(plants) or None,
             "controllers": tuple(controllers) or None, "actuations": tuple(actuations) or None,
             "wind_estimates": tuple(wind_estimates) or None, "u_refs": tuple(u_refs) or None,
             "starts": tuple(starts) or None}
    if grid_file:
        grid = SweepGrid.from_toml(grid_file, **given)
    else:
        grid = SweepGrid(**{**GRID_DEFAULTS, **{k: v for k, v in given.items() if v is not None}})
    cases = grid.cases()
    base = Scenario(duration_s=duration)
    with progress_bar(len(cases), "sweep") as bar:
        def progress(state):
            bar(state.done + state.failed + state.skipped, state.total,
                note=f"{state.done} done, {state.failed} failed, {state.skipped} skipped, {state.left} left, "
                     f"{_eta(state.eta_s)}")

        outcome = run_sweep(outdir, cases=cases, base=base, plan_file=plan_file,
                            aircraft=aircraft[0] if len(aircraft) == 1 else DEFAULT_AIRCRAFT, config_file=config_file,
                            jobs=workers, scheduler=scheduler, shared_dir=shared_dir, plant_dt_s=plant_dt,
                            progress=progress)
    index = outcome.index
    if outcome.flown == 0 and not outcome.failed:
        text = f"nothing to do: all {outcome.skipped} cases are already done ({index})"
    else:
        text = (f"flew {outcome.flown} flights, skipped {outcome.skipped} already done, {len(outcome.failed)} failed; "
                f"wrote {index}\nscore them with: fwctl score {index}")
        for name, error in sorted(outcome.failed.items()):
            text += f"\nfailed: {name}: {error}"
    emit({"index": str(index), "cases": len(cases), "flown": outcome.flown, "skipped": outcome.skipped,
          "failed": outcome.failed, "workers": list(outcome.workers), "controllers_built": outcome.controllers_built},
         fmt, text)
    return 1 if outcome.failed else 0
