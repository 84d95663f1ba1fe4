"""Identification reports: ``--report sysid.mcap`` (residual time series + tables as JSON; the
artifact is written by :func:`fwctl.io.sysid_report.write_sysid_report` from
:func:`report_data`) and ``--plot DIR`` (measured vs fitted coefficients, PNG with labelled axes
and units)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fwctl.io.sysid_report import GroupFitSeries, SysidReport
from sysid.identify import SysidResult


def report_data(result: SysidResult) -> SysidReport:
    """The plain data of the sysid report artifact: per-group measured/fitted coefficients and
    the air data on the identification samples, the coefficient table and summary
    (:meth:`SysidResult.as_dict`) and the identified aircraft."""
    d = result.data
    return SysidReport(
        aircraft=result.aircraft, source_log=str(d.source), t_s=d.t_s,
        fits={g: GroupFitSeries(measured=f.measured, fitted=f.fitted) for g, f in result.fits.items()},
        airspeed_m_s=d.airspeed, alpha_rad=d.alpha, beta_rad=d.beta, summary=result.as_dict())


UNITS_LABEL = {"C_L": "lift coefficient C_L [-]", "C_D": "drag coefficient C_D [-]", "C_Y": "side-force C_Y [-]",
               "C_l": "rolling moment C_l [-]", "C_m": "pitching moment C_m [-]", "C_n": "yawing moment C_n [-]"}


def write_plots(result: SysidResult, directory: str | Path) -> list[Path]:
    """One PNG per group: measured and fitted vs time, and fitted vs measured (scatter). Drawn on
    an Agg canvas without pyplot (no global figure state, no change of the user's backend)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    out_dir = Path(directory)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    t = result.data.t_s
    for g, fit in result.fits.items():
        fig = Figure(figsize=(11, 4))
        FigureCanvasAgg(fig)
        ax1, ax2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [2.2, 1]})
        ax1.plot(t, fit.measured, lw=0.5, label="measured")
        ax1.plot(t, fit.fitted, lw=0.8, label="fitted")
        ax1.set_xlabel("time t [s]")
        ax1.set_ylabel(UNITS_LABEL[g])
        ax1.set_title(f"{g}: R² = {fit.r_squared:.3f}")
        ax1.legend(loc="upper right")
        ax2.plot(fit.measured, fit.fitted, ".", ms=1, alpha=0.3)
        lo, hi = np.percentile(fit.measured, [0.5, 99.5])
        ax2.plot([lo, hi], [lo, hi], "k--", lw=0.8)
        ax2.set_xlabel(f"measured {g} [-]")
        ax2.set_ylabel(f"fitted {g} [-]")
        fig.tight_layout()
        p = out_dir / f"sysid_{g}.png"
        fig.savefig(p, dpi=90)
        paths.append(p)
    return paths
