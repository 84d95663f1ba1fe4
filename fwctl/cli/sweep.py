"""``fwctl sweep``: fly a grid of winds × sampling strategies × directions × seeds → sweep.json."""

from __future__ import annotations

import click

from fwctl.cli.common import aircraft_option, emit, format_option, progress_bar
from fwctl.plan.sampling import SAMPLINGS
from fwctl.sim.closed_loop import Scenario
from fwctl.sim.jsbsim_plant import default_plant_dt_s
from fwctl.sim.sweep import run_sweep, sweep_cases


def _floats(text: str) -> list[float]:
    try:
        return [float(v) for v in text.replace(",", " ").split()]
    except ValueError:
        raise click.BadParameter(f"expected numbers, got {text!r}") from None


@click.command("sweep")
@click.option("--plan", "plan_file", type=click.Path(dir_okay=False), default=None,
              help="plan.mcap (default: the built-in mission of 'fwctl sim').")
@aircraft_option()
@click.option("--winds", default="2 4 6 8 10", show_default=True, help="Wind speeds, m/s.")
@click.option("--sampling", "samplings", multiple=True, type=click.Choice(SAMPLINGS),
              default=("time", "wind-aware", "wind-triangle"), show_default=True)
@click.option("--directions", type=int, default=4, show_default=True,
              help="Wind directions (towards), evenly spaced from north.")
@click.option("--seeds", default="0", show_default=True, help="Seeds (turbulence, noise).")
@click.option("--duration", type=float, default=60.0, show_default=True, help="Flight time per case, s.")
@click.option("--turbulence", type=click.Choice(["light", "moderate"]), default=None)
@click.option("--plant", "plant_spec", default=None, metavar="builtin|jsbsim:MODEL",
              help="The simulated (true) aircraft of every case: the built-in plant (default) or a JSBSim aircraft.")
@click.option("--plant-dt", type=float, default=None,
              help="Plant integration step, s (default: 0.001 built-in, 1/120 JSBSim).")
@click.option("--config", "config_file", type=click.Path(dir_okay=False), default=None, help="NMPC config TOML.")
@click.option("--jobs", type=int, default=None, help="Parallel flights (default: the number of cores).")
@click.option("--outdir", "-o", default="sweep", show_default=True, help="Folder for the flights and sweep.json.")
@format_option
def sweep_command(plan_file, aircraft, winds, samplings, directions, seeds, duration, turbulence, plant_spec,
                  plant_dt, config_file, jobs, outdir, fmt) -> None:
    """Fly the seed's wind table: every wind speed × sampling strategy × direction × seed.

    Then: fwctl score OUTDIR/sweep.json (rows = wind speed, columns = sampling strategy).
    """
    cases = sweep_cases(_floats(winds), samplings, directions, [int(v) for v in _floats(seeds)])
    base = Scenario(duration_s=duration, turbulence=turbulence,
                    plant_dt_s=plant_dt if plant_dt is not None else default_plant_dt_s(plant_spec))
    with progress_bar(len(cases), "sweep") as bar:
        index = run_sweep(outdir, cases=cases, base=base, plan_file=plan_file, aircraft=aircraft,
                          config_file=config_file, jobs=jobs, progress=bar, plant=plant_spec)
    emit({"index": str(index), "flights": len(cases)}, fmt,
         f"flew {len(cases)} flights; wrote {index}\nscore them with: fwctl score {index}")
