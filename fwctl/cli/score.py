"""``fwctl score``: metrics of one or more flights, side by side, with thresholds and plots.

Thin glue: :func:`fwctl.io.score_inputs.resolve_inputs` loads the flights,
:func:`fwctl.score.metrics.score_row` scores them, :mod:`fwctl.score.table` formats them and
checks thresholds, :mod:`fwctl.report.plots` draws them. Results go to stdout; reader warnings
("fwctl: warning: ...") and threshold failures ("fwctl: threshold: ...") go to stderr.
Exit codes: 0 all good, 2 an input could not be scored, 3 a threshold failed.
"""

from __future__ import annotations

import json
from pathlib import Path

import click

from fwctl.cli.common import check_output_dir, say, warn_user
from fwctl.errors import ConfigError
from fwctl.io.choices import ALIGN_TIME, ALIGNMENTS
from fwctl.score.choices import FORMATS, THRESHOLD_OPTIONS

THRESHOLD_EXIT_CODE = 3
DEFAULT_PIVOT = ("wind_m_s", "sampling")
PIVOT_METRICS = ("airspeed_error_mean_m_s", "alpha_max_deg")
PIVOT_COL_ORDER = ("wind-aware", "wind-triangle", "time", "px4")
"""Sampling strategies first in this order: the seed's "with | without sampling", then the
PX4-style baseline."""


def _threshold_options(fn):
    for opt, spec in reversed(list(THRESHOLD_OPTIONS.items())):
        fn = click.option(f"--{opt}", opt.replace("-", "_"), type=float, default=None,
                          metavar=spec.unit.upper() if spec.unit not in ("", "-") else "X",
                          help=spec.help + "; exit code 3 on failure.")(fn)
    return fn


@click.command("score")
@click.argument("flights", nargs=-1, required=True, metavar="FLIGHT [FLIGHT...]")
@click.option("--plan", "plan", type=click.Path(dir_okay=False), default=None,
              help="plan.mcap to score real flight logs against (its /plan/reference); without "
                   "it a log is scored against the setpoints it recorded.")
@click.option("--align", "alignment", type=click.Choice(ALIGNMENTS), default=ALIGN_TIME,
              show_default=True,
              help="How a log is paired with --plan: by time since the start of fixed-wing "
                   "flight, or each sample with the nearest plan point.")
@click.option("--from", "t_from", type=float, default=None, metavar="S",
              help="Score from this flight time (s).")
@click.option("--to", "t_to", type=float, default=None, metavar="S",
              help="Score up to this flight time (s).")
@click.option("--skip", "skip_s", type=float, default=0.0, show_default=True, metavar="S",
              help="Drop this many seconds after the window start (initial transient).")
@click.option("--stall-margin-deg", type=float, default=3.0, show_default=True,
              help="Alpha counts as near stall within this margin of alpha_stall (deg).")
@click.option("--format", "fmt", type=click.Choice(FORMATS), default="text", show_default=True,
              help="Output on stdout. csv/markdown: the flight table, then (with a pivot) a blank "
                   "line and the pivot table; json: one object {flights, pivot?, thresholds}.")
@click.option("--plot", "plot_dir", type=click.Path(file_okay=False), default=None, metavar="DIR",
              help="Write PNG figures here (one sub-folder per flight when several, plus "
                   "airspeed_comparison.png).")
@click.option("--pivot", nargs=2, default=None, metavar="ROW_KEY COL_KEY",
              help="Also print the seed table layout: rows = ROW_KEY label, column groups = "
                   "COL_KEY label, cells = mean airspeed error and max alpha (default for a sweep "
                   "index: wind_m_s sampling).")
@click.option("--pivot-metric", "pivot_metrics", multiple=True, metavar="METRIC",
              help="A metric of the pivot's cells (repeatable; default: airspeed_error_mean_m_s and "
                   "alpha_max_deg), e.g. cross_track_rmse_m.")
@_threshold_options
@click.pass_context
def score_command(ctx, flights, plan, alignment, t_from, t_to, skip_s, stall_margin_deg, fmt,
                  plot_dir, pivot, pivot_metrics, **threshold_values) -> None:
    """Score flights: sim MCAPs, real logs (.ulg/.tlog/.bin, with --plan or against their own
    setpoints) or a sweep index (sweep.json); several flights are shown side by side.

    \b
    Examples:
      fwctl score flight.mcap
      fwctl score with.mcap without.mcap --max-airspeed-error 1.0 --max-alpha-deg 10
      fwctl score log.ulg --plan plan.mcap --align nearest-path-point
      fwctl score sweep.json --format markdown --plot plots/
    """
    from fwctl.io.score_inputs import resolve_inputs
    from fwctl.score.metrics import METRIC_INFO, score_row
    from fwctl.score.table import check_thresholds, format_scores, pivot_sweep, thresholds_from_options

    thresholds = thresholds_from_options(threshold_values)
    check_output_dir(plot_dir, "--plot")
    unknown = [m for m in pivot_metrics if m not in METRIC_INFO]
    if unknown:
        raise ConfigError(f"unknown --pivot-metric {', '.join(unknown)} (known: {', '.join(METRIC_INFO)})")
    notes: list[str] = []
    try:
        resolved = resolve_inputs(flights, plan=plan, alignment=alignment, warnings=notes)
    finally:
        for line in notes:
            warn_user(line)

    rows = [score_row(f, t_from=t_from, t_to=t_to, skip_s=skip_s,
                      stall_margin_deg=stall_margin_deg) for f in resolved.flights]

    pivot_table = None
    pivot_keys = tuple(pivot) if pivot else (DEFAULT_PIVOT if resolved.from_sweep else None)
    if pivot_keys is not None:
        try:
            pivot_table = pivot_sweep(rows, *pivot_keys, metrics=tuple(pivot_metrics) or PIVOT_METRICS,
                                      col_order=PIVOT_COL_ORDER)
        except ConfigError as exc:
            if pivot:
                raise
            warn_user(f"no sweep pivot: {exc}")

    failures = [(name, line) for name, _, metrics in rows
                for line in check_thresholds(metrics, thresholds)]

    if fmt == "json":
        doc = {"flights": json.loads(format_scores(rows, "json")),
               "thresholds": {"limits": thresholds,
                              "failures": [{"flight": n, "failure": x} for n, x in failures],
                              "passed": not failures}}
        if pivot_table is not None:
            doc["pivot"] = json.loads(pivot_table.format("json"))
        click.echo(json.dumps(doc, indent=2, allow_nan=False))
    else:
        out = format_scores(rows, fmt).rstrip("\n")
        if pivot_table is not None:
            out += "\n\n" + pivot_table.format(fmt).rstrip("\n")
        click.echo(out)

    if plot_dir is not None:  # the figures show the scored window
        from fwctl.report.plots import write_score_plots

        windowed = [f.window(t_from, t_to, skip_s) for f in resolved.flights]
        written = write_score_plots(windowed, Path(plot_dir), stall_margin_deg=stall_margin_deg)
        say(f"wrote {len(written)} figure{'s' if len(written) != 1 else ''} to {plot_dir}")

    for name, line in failures:
        click.echo(f"fwctl: threshold: {name}: {line}", err=True)
    if failures:
        ctx.exit(THRESHOLD_EXIT_CODE)
