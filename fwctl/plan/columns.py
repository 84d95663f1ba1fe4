"""The columns of a reference table: what a plan produces and every reference table holds.

:data:`REFERENCE_FIELDS` are the named columns of the plan's dense reference and of the
reference a flight records (units in the names; NED positions and velocities, quaternion
body(FRD)-to-NED w-first, body rates FRD, inputs in the input layout). The MCAP topics that
carry them (:mod:`fwctl.io.topics`) use this list.
"""

from __future__ import annotations

import numpy as np

from fwctl.model.layout import INPUT

REFERENCE_FIELDS = (
    "s_m",
    "north_m", "east_m", "down_m",
    "vn_m_s", "ve_m_s", "vd_m_s",
    "qw", "qx", "qy", "qz",
    "p_rad_s", "q_rad_s", "r_rad_s",
    "airspeed_m_s", "alpha_rad", "beta_rad", "bank_rad",
    "delta_t", "delta_e_rad", "delta_a_rad", "delta_r_rad",
)
"""Columns of a reference table: arc length (m), NED position (m) and velocity (m/s),
attitude quaternion w-first, body rates (rad/s), airspeed (m/s), α, β, wind-axis bank (rad),
nominal inputs (throttle, deflections in rad)."""


def reference_columns(s, p, v, quat, omega, airspeed, alpha, beta, bank, u, *, copy: bool = True) -> dict:
    """The :data:`REFERENCE_FIELDS` columns from arrays over n points: s (n,) m, p and v (n, 3)
    NED m and m/s, quat (n, 4) w-first, omega (n, 3) rad/s, airspeed, alpha, beta, bank (n,),
    u (n, 4) in the input layout. ``copy=False`` returns views (for per-step callers)."""
    cols = {
        "s_m": s, "north_m": p[:, 0], "east_m": p[:, 1], "down_m": p[:, 2],
        "vn_m_s": v[:, 0], "ve_m_s": v[:, 1], "vd_m_s": v[:, 2],
        "qw": quat[:, 0], "qx": quat[:, 1], "qy": quat[:, 2], "qz": quat[:, 3],
        "p_rad_s": omega[:, 0], "q_rad_s": omega[:, 1], "r_rad_s": omega[:, 2],
        "airspeed_m_s": airspeed, "alpha_rad": alpha, "beta_rad": beta, "bank_rad": bank,
        "delta_t": u[:, INPUT.index("delta_t")], "delta_e_rad": u[:, INPUT.index("delta_e")],
        "delta_a_rad": u[:, INPUT.index("delta_a")], "delta_r_rad": u[:, INPUT.index("delta_r")],
    }
    as_array = np.array if copy else np.asarray
    return {k: as_array(cols[k], dtype=float) for k in REFERENCE_FIELDS}
