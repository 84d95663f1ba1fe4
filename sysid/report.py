"""Identification reports: ``--report sysid.mcap`` (residual time series + tables as JSON) and
``--plot DIR`` (measured vs fitted coefficients, PNG with labelled axes and units)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fwctl.aircraft import aircraft_to_toml
from fwctl.io import topics
from fwctl.io.mcap import ArtifactWriter

FIT_TOPIC = "/sysid/fit"
FIT_SCHEMA = "fwctl.SysidFit"
TABLE_TOPIC = "/sysid/table"
TABLE_SCHEMA = "fwctl.SysidTable"


def fit_fields(groups) -> tuple[str, ...]:
    out = []
    for g in groups:
        out += [f"{g}_measured", f"{g}_fitted", f"{g}_residual"]
    return tuple(out) + ("airspeed_m_s", "alpha_rad", "beta_rad")


def write_report(result, path: str | Path) -> None:
    """Write the sysid MCAP: one fit row per sample (measured/fitted/residual per group, air
    data), the coefficient table and summary as one JSON message, and the new aircraft TOML."""
    fits = result.fits
    groups = list(fits)
    fields = fit_fields(groups)
    cols = []
    for g in groups:
        cols += [fits[g].measured, fits[g].fitted, fits[g].residual]
    d = result.data
    cols += [d.airspeed, d.alpha, d.beta]
    rows = np.column_stack(cols)
    with ArtifactWriter(str(path), kind="sysid", metadata={"aircraft": result.aircraft.name,
                                                           "source_log": str(d.source)}) as w:
        for t, row in zip(d.t_s.tolist(), rows):
            w.write_row(FIT_TOPIC, FIT_SCHEMA, fields, row, max(t, 0.0))
        summary = result.as_dict()
        w.write_message(TABLE_TOPIC, TABLE_SCHEMA, {"json": _json(summary)}, max(float(d.t_s[0]), 0.0),
                        schema={"type": "object", "properties": {"json": {"type": "string"}}})
        w.attach(topics.ATTACHMENT_AIRCRAFT, aircraft_to_toml(result.aircraft).encode(), "application/toml")


def _json(obj) -> str:
    import json

    return json.dumps(obj, allow_nan=False, default=float)


UNITS_LABEL = {"C_L": "lift coefficient C_L (-)", "C_D": "drag coefficient C_D (-)", "C_Y": "side-force C_Y (-)",
               "C_l": "rolling moment C_l (-)", "C_m": "pitching moment C_m (-)", "C_n": "yawing moment C_n (-)"}


def write_plots(result, directory: str | Path) -> list[Path]:
    """One PNG per group: measured and fitted vs time, and fitted vs measured (scatter)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(directory)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    t = result.data.t_s
    for g, fit in result.fits.items():
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [2.2, 1]})
        ax1.plot(t, fit.measured, lw=0.5, label="measured")
        ax1.plot(t, fit.fitted, lw=0.8, label="fitted")
        ax1.set_xlabel("time t (s)")
        ax1.set_ylabel(UNITS_LABEL[g])
        ax1.set_title(f"{g}: R² = {fit.r_squared:.3f}")
        ax1.legend(loc="upper right")
        ax2.plot(fit.measured, fit.fitted, ".", ms=1, alpha=0.3)
        lo, hi = np.percentile(fit.measured, [0.5, 99.5])
        ax2.plot([lo, hi], [lo, hi], "k--", lw=0.8)
        ax2.set_xlabel(f"measured {g} (-)")
        ax2.set_ylabel(f"fitted {g} (-)")
        fig.tight_layout()
        p = out_dir / f"sysid_{g}.png"
        fig.savefig(p, dpi=90)
        plt.close(fig)
        paths.append(p)
    return paths
