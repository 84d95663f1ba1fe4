"""``fwctl sweep``: fly a grid of winds × controllers (× sampling strategies) × directions × seeds →
sweep.json."""

from __future__ import annotations

import click

from fwctl.cli.common import aircraft_option, emit, format_option, progress_bar
from fwctl.plan.sampling import SAMPLINGS
from fwctl.sim.closed_loop import Scenario
from fwctl.sim.sweep import CONTROLLERS, run_sweep, sweep_cases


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
@click.option("--controller", "controllers", multiple=True, type=click.Choice(CONTROLLERS), default=("nmpc",),
              show_default=True,
              help="Controllers to fly (repeatable): the NMPC with each --sampling, and/or the PX4-style "
                   "baseline once per wind (its column: px4).")
@click.option("--directions", type=int, default=4, show_default=True,
              help="Wind directions (towards), evenly spaced from north.")
@click.option("--seeds", default="0", show_default=True, help="Seeds (turbulence, noise).")
@click.option("--duration", type=float, default=60.0, show_default=True, help="Flight time per case, s.")
@click.option("--turbulence", type=click.Choice(["light", "moderate"]), default=None)
@click.option("--config", "config_file", type=click.Path(dir_okay=False), default=None, help="NMPC config TOML.")
@click.option("--jobs", type=int, default=None, help="Parallel flights (default: the number of cores).")
@click.option("--outdir", "-o", default="sweep", show_default=True, help="Folder for the flights and sweep.json.")
@format_option
def sweep_command(plan_file, aircraft, winds, samplings, controllers, directions, seeds, duration, turbulence, config_file, jobs,
                  outdir, fmt) -> None:
    """Fly the seed's wind table: every wind speed × sampling strategy (× controller) × direction × seed.

    Then: fwctl score OUTDIR/sweep.json (rows = wind speed, columns = sampling strategy).
    """
    cases = sweep_cases(_floats(winds), samplings, directions, [int(v) for v in _floats(seeds)],
                        controllers=controllers)
    base = Scenario(duration_s=duration, turbulence=turbulence)
    with progress_bar(len(cases), "sweep") as bar:
        index = run_sweep(outdir, cases=cases, base=base, plan_file=plan_file, aircraft=aircraft,
                          config_file=config_file, jobs=jobs, progress=bar)
    emit({"index": str(index), "flights": len(cases)}, fmt,
         f"flew {len(cases)} flights; wrote {index}\nscore them with: fwctl score {index}")
