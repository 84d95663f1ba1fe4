"""``fwctl sysid``: identify aerodynamic coefficients from a flight log → aircraft TOML."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import click

from fwctl.cli.common import check_output_dir, check_output_file, emit, format_option, warn_user, warnings_about
from fwctl.errors import FwctlError, LogError


STRICT_EXIT_CODE = 3
"""Exit code of ``--strict`` when the identification is not to be trusted or the identified
aircraft fails the physical checks."""


def _parse_fix(values) -> tuple[tuple[str, float], ...]:
    out = []
    for v in values:
        name, sep, num = v.partition("=")
        try:
            out.append((name.strip(), float(num)))
        except ValueError:
            raise click.BadParameter(f"{v!r}: expected NAME=VALUE, e.g. C_Y_p=0", param_hint="--fix") from None
        if not sep:
            raise click.BadParameter(f"{v!r}: expected NAME=VALUE, e.g. C_Y_p=0", param_hint="--fix")
    return tuple(out)


def _fmt(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{v:.5g}"


def table_text(result) -> str:
    """The result on stdout: the verdict when it is good news, then the coefficient table. An
    untrustworthy verdict is a warning and goes to stderr with the others (:func:`_say_verdict`),
    not here."""
    a = result.assessment
    lines = [a.headline] if a is not None and a.trustworthy else []
    lines += [f"{'coefficient':<14} {'prior':>10} {'estimate':>10} {'2σ interval':>25} {'data':>5}  verdict",
              "-" * 84]
    for r in result.table:
        ci = f"[{_fmt(r.low_2sigma)}, {_fmt(r.high_2sigma)}]" if math.isfinite(r.low_2sigma) else "(fixed)"
        note = r.verdict + (f": {r.verdict_reason}" if r.verdict_reason else "")
        if r.prior_contradicted:
            note += "; prior contradicted by the data"
        lines.append(f"{r.name:<14} {_fmt(r.base):>10} {_fmt(r.estimate):>10} {ci:>25} {100 * r.data_share:4.0f}%  "
                     f"{note}")
    lines.append("")
    lines.append("R²: " + ", ".join(f"{g} {f.r_squared:.3f}" for g, f in result.fits.items()))
    lines.append(f"domain: {result.info.get('domain')} ({result.info.get('domain_reason', '')})")
    lines.append(f"data: {len(result.data)} samples at {result.data.rate_hz:.1f} Hz in "
                 f"{len(result.data.segments_s)} segment(s); method: {result.aircraft.provenance.method}")
    return "\n".join(lines)


@click.command("sysid")
@click.argument("log", type=click.Path(dir_okay=False))
@click.option("--base", "base", required=True, help="Base aircraft (file stem of aircraft_params/ or a TOML path): "
              "mass, inertia, geometry and thrust model come from it.")
@click.option("--output", "-o", "output", type=click.Path(dir_okay=False), required=True,
              help="Identified aircraft TOML to write.")
@click.option("--report", "report", type=click.Path(dir_okay=False), default=None,
              help="Write fit residuals and the coefficient table to this MCAP.")
@click.option("--plot", "plot_dir", type=click.Path(file_okay=False), default=None,
              help="Write measured-vs-fitted PNG plots into this directory.")
@click.option("--from", "t_from", type=float, default=None, help="Start of the analysed window (s from log start).")
@click.option("--to", "t_to", type=float, default=None, help="End of the analysed window (s from log start).")
@click.option("--output-error", "output_error", is_flag=True, help="Refine the moment coefficients by output error.")
@click.option("--imu-lever-arm", "lever", nargs=3, type=float, default=(0.0, 0.0, 0.0), show_default=True,
              metavar="X Y Z", help="Accelerometer position relative to the CG, body FRD, m.")
@click.option("--domain", type=click.Choice(["auto", "time", "frequency"]), default="auto", show_default=True,
              help="Estimator: time-domain equation error (transient manoeuvres) or frequency domain at the "
                   "excitation's lines (periodic multisines); auto decides from the inputs' spectra and says why.")
@click.option("--highpass", "highpass_hz", type=float, default=0.3, show_default=True, metavar="HZ",
              help="Time domain: fit the slopes above this frequency (below it the turbulence the wind estimate "
                   "misses biases them); 0 = plain least squares.")
@click.option("--fix", "fix", multiple=True, metavar="NAME=VALUE",
              help="Hold a coefficient at a value instead of estimating it (repeatable), e.g. --fix C_Y_p=0.")
@click.option("--prior-scale", "prior_scale", type=float, default=0.5, show_default=True,
              help="σ of the base file's coefficients as priors, relative to their values.")
@click.option("--strict", is_flag=True,
              help="An untrustworthy identification (a primary derivative not 'trust', or a group's R² below "
                   "0.5) or an identified aircraft that fails the physical checks (a fit worse than a constant, "
                   "a wrong sign, no level trim at cruise, an unstable short period, roll or Dutch roll) is an "
                   "error: exit code 3, nothing written.")
@format_option
@click.pass_context
def sysid_command(ctx, log, base, output, report, plot_dir, t_from, t_to, output_error, lever, domain, highpass_hz,
                  fix, prior_scale, strict, fmt) -> None:
    """Identify aerodynamic coefficients from LOG (PX4 .ulg, MAVLink .tlog, DataFlash .bin or a
    fwctl sim .mcap) and write a new aircraft TOML.

    The log's wind estimate is used as the velocity of the air mass (NED, the direction it
    blows TOWARDS). Prints the coefficients with 2σ intervals next to the base values.
    """
    check_output_file(output, "--output")  # before the fit, which takes a while
    check_output_file(report, "--report")
    check_output_dir(plot_dir, "--plot")
    from fwctl.aircraft import aircraft_to_toml, load_aircraft
    from fwctl.io.atomic import write_atomically
    from sysid.identify import SysidOptions, identify

    base_ac = load_aircraft(base)
    fixed = _parse_fix(fix)
    caught: list[warnings.WarningMessage] = []

    def show_caught() -> None:  # the readers' warnings, after the verdict
        with warnings_about(log):  # a warning that does not name its file is about the log
            for w in caught:
                warnings.showwarning(w.message, w.category, w.filename, w.lineno)

    try:
        with warnings_about(log), warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = identify(log, base_ac, SysidOptions(t_from_s=t_from, t_to_s=t_to, imu_lever_arm_m=tuple(lever),
                                                         output_error=output_error, name=Path(output).stem,
                                                         domain=domain, highpass_hz=highpass_hz, fixed=fixed,
                                                         prior_scale=prior_scale))
    except FwctlError:
        show_caught()
        raise
    except (ValueError, IndexError, KeyError, OverflowError, FloatingPointError, RuntimeError) as exc:
        show_caught()
        raise LogError(f"cannot identify from this log ({type(exc).__name__}: {exc})", path=log) from None
    _say_verdict(ctx, result, log, output, strict, show_caught)
    text = aircraft_to_toml(result.aircraft, header=f"Identified by fwctl sysid from {log}")
    out = Path(output)
    write_atomically(out, text)  # a temporary name of its own: concurrent runs never share it
    if report:
        from fwctl.io.sysid_report import write_sysid_report
        from sysid.report import report_data

        write_sysid_report(report, report_data(result))
    if plot_dir:
        from sysid.report import write_plots

        write_plots(result, plot_dir)
    for w in result.warnings:  # the identification's caveats, as every warning: on stderr
        warn_user(f"{log}: {w}")
    summary = result.as_dict()
    summary["output"] = str(out)
    emit(summary, fmt, table_text(result) + f"\nwrote {out}")


def _say_verdict(ctx, result, log, output, strict: bool, show_caught) -> None:
    """The assessment first: an untrustworthy identification, or an identified aircraft that fails
    the physical checks, says so on the first line (a warning), or under ``--strict`` is an error
    with exit code 3 and nothing written."""
    a = result.assessment
    reasons = []  # (the file it is about, what is wrong)
    if result.problems:
        reasons.append((output, "the identified aircraft fails the physical checks: " + "; ".join(result.problems)))
    if a is not None and not a.trustworthy:
        reasons.append((log, a.headline))
    if not reasons:
        show_caught()
        return
    if strict:
        click.echo(f"fwctl: error: {log}: {'; '.join(r for _, r in reasons)} (--strict: {output} not written)",
                   err=True)
        show_caught()
        ctx.exit(STRICT_EXIT_CODE)
    for about, reason in reasons:
        warn_user(f"{about}: {reason} (written anyway; --strict refuses it)")
    show_caught()
