"""How far an identification can be trusted: a verdict per coefficient and one for the whole.

Per coefficient (:func:`coefficient_verdict`):

* ``fixed``: not estimated (``--fix``, or a surface the log does not drive);
* ``prior-dominated``: the data carry less than half of the information on it (its estimate is
  mostly the base file's value, :func:`sysid.regression.fuse_with_prior`), or it was not excited;
* ``trust``: the data carry at least :data:`TRUST_DATA_SHARE` of the information, its 2σ interval
  is within ± :data:`TRUST_REL_2SIGMA` of the estimate, and its group fits (R² ≥
  :data:`TRUST_R2`);
* ``coarse``: everything in between.

The whole (:func:`assessment`) is untrustworthy when a primary derivative (:data:`PRIMARY`) is
not ``trust`` or a group's R² is below :data:`LOW_R2`; ``fwctl sysid`` says so on its first line
and ``--strict`` turns it into exit code 3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

PRIMARY = ("C_L_0", "C_L_alpha", "C_L_delta_e", "C_D_0", "C_Y_beta", "C_l_beta", "C_l_p", "C_l_r", "C_l_delta_a",
           "C_m_0", "C_m_alpha", "C_m_q", "C_m_delta_e", "C_n_beta", "C_n_r", "C_n_delta_a", "C_n_delta_r")
"""The primary derivatives of a fixed-wing model (issue 13's list)."""
TRUST_DATA_SHARE = 0.9
TRUST_REL_2SIGMA = 0.25
TRUST_R2 = 0.8
LOW_R2 = 0.5
VERDICTS = ("trust", "coarse", "prior-dominated", "fixed")


def coefficient_verdict(*, in_fit: bool, std: float, data_share: float, estimate: float, group_r2: float,
                        fixed_by_user: bool = False) -> tuple[str, str]:
    """(verdict, why) of one coefficient (module docstring)."""
    if fixed_by_user or (not in_fit and std == 0):
        return "fixed", "not estimated"
    if not in_fit or data_share < 0.5:
        return "prior-dominated", f"the data carry {100 * data_share:.0f} % of the information"
    why = []
    if data_share < TRUST_DATA_SHARE:
        why.append(f"data share {100 * data_share:.0f} % < {100 * TRUST_DATA_SHARE:.0f} %")
    rel = 2 * std / abs(estimate) if estimate != 0 else math.inf
    if not rel <= TRUST_REL_2SIGMA:
        why.append(f"2σ ± {100 * rel:.0f} % of the estimate")
    if not (math.isfinite(group_r2) and group_r2 >= TRUST_R2):
        why.append(f"group R² {group_r2:.2f} < {TRUST_R2:g}")
    return ("coarse", "; ".join(why)) if why else ("trust", "")


@dataclass(frozen=True)
class Assessment:
    """The identification as a whole: ``trustworthy``, the first line the user sees (``headline``)
    and the reasons (untrustworthy primaries with their verdicts, groups with low R²)."""

    trustworthy: bool
    headline: str
    untrusted_primaries: tuple[tuple[str, str], ...]
    low_r2_groups: tuple[tuple[str, float], ...]


def assessment(rows, r_squared: dict[str, float]) -> Assessment:
    """From the coefficient table (rows with ``name``, ``verdict``) and R² per group."""
    by_name = {r.name: r for r in rows}
    bad = tuple((n, by_name[n].verdict) for n in PRIMARY if n in by_name and by_name[n].verdict not in
                ("trust", "fixed"))
    low = tuple((g, r2) for g, r2 in r_squared.items() if not (math.isfinite(r2) and r2 >= LOW_R2))
    n_primary = sum(1 for n in PRIMARY if n in by_name)
    if not bad and not low:
        return Assessment(True, f"sysid: trustworthy: all {n_primary} primary derivatives are determined by the "
                          "data within ±25 % (2σ) and every group fits", bad, low)
    parts = []
    if bad:
        shown = ", ".join(f"{n} {v}" for n, v in bad[:6]) + (", ..." if len(bad) > 6 else "")
        parts.append(f"{len(bad)} of {n_primary} primary derivatives are not trustworthy ({shown})")
    if low:
        parts.append("low R²: " + ", ".join(f"{g} {r2:.2f}" for g, r2 in low))
    return Assessment(False, "sysid: UNTRUSTWORTHY: " + "; ".join(parts), bad, low)
