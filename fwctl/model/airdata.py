"""Air data from kinematics: airspeed, angle of attack α and sideslip β (docs/model.md).

The air-relative velocity is v_a = v − w (NED, m/s; w the velocity of the air mass, "towards"),
its body(FRD) components (u_r, v_r, w_r) = Rᵀ v_a with R body-to-NED, and

    V_a = |v_a|,   α = atan2(w_r, u_r),   β = asin(v_r / V_a).

:func:`air_data_expr` is the model's symbolic form (CasADi), with V_a clipped from below at
:data:`V_A_MIN` so that α, β and the rate normalisation of the aerodynamics stay finite;
:func:`air_data_from_kinematics` is the same definition on measured or simulated arrays
(NumPy, no clip: β is NaN where V_a = 0).
"""

from __future__ import annotations

import numpy as np

V_A_MIN = 1.0  # m/s, lower clip of the airspeed used in the aerodynamics


def air_data_expr(R, v, wind):
    """(V_a clipped at :data:`V_A_MIN`, α, β, v_a body) from R (3x3 SX), v and wind (NED)."""
    import casadi as ca  # here, not at the top: reading and scoring flights need only the NumPy form

    va_b = ca.mtimes(R.T, v - wind)
    ur, vr, wr = va_b[0], va_b[1], va_b[2]
    va_raw = ca.sqrt(ur**2 + vr**2 + wr**2)
    Va = ca.fmax(va_raw, V_A_MIN)
    alpha = ca.atan2(wr, ur)
    beta = ca.asin(ca.fmin(ca.fmax(vr / Va, -1.0), 1.0))
    return Va, alpha, beta, va_b


def air_data_from_kinematics(velocity_ned: np.ndarray, wind_ned: np.ndarray,
                             R: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(V_a m/s, α rad, β rad), each (n,), from ground velocity (n, 3) and wind (n, 3), NED
    m/s, and body-to-NED attitudes R (n, 3, 3). β is NaN where V_a is zero."""
    va_ned = np.asarray(velocity_ned, float) - np.asarray(wind_ned, float)
    va_body = np.einsum("nji,nj->ni", np.asarray(R, float), va_ned)  # Rᵀ v_a
    speed = np.linalg.norm(va_body, axis=1)
    alpha = np.arctan2(va_body[:, 2], va_body[:, 0])
    with np.errstate(invalid="ignore", divide="ignore"):
        beta = np.arcsin(np.clip(va_body[:, 1] / speed, -1.0, 1.0))
    beta[~(speed > 0)] = np.nan
    return speed, alpha, beta
