"""PX4's airspeed setpoint adaptation (``FixedwingPositionControl::adapt_airspeed_setpoint`` of
``src/modules/fw_pos_control``, PX4 v1.14).

Before NPFG and TECS see it, the mission's airspeed (here the plan's) is limited to
[V_min, FW_AIRSPD_MAX], with the minimum adapted to the load factor n = 1/cos φ_sp of the roll
setpoint of the previous update (the stall speed grows with √n)::

    V_min = FW_AIRSPD_MIN √(1/cos φ_sp)

and slewed at 1 m/s² (PX4's ASPD_SP_SLEW_RATE); a slewed value that lies outside
[V_min, FW_AIRSPD_MAX] is reset to the new setpoint at once, so a rising minimum is followed
without delay and only the return to the mission's airspeed is slewed. Where V_min exceeds
FW_AIRSPD_MAX, V_min wins (PX4's ``constrain``). In a 36.5° bank the J-3 Cub (FW_AIRSPD_MIN
20.5 m/s) flies 22.9 m/s instead of a plan's 22 m/s; at FW_R_LIM = 45°, 24.4 m/s.

Not modelled: the weight ratio WEIGHT_GROSS/WEIGHT_BASE (off in PX4's defaults),
FW_WIND_ARSP_SC (0 by default) and the increase for the minimum ground speed that PX4 applies
only without a valid wind estimate (the estimate here is always valid).
"""

from __future__ import annotations

import math

from fwctl.control.px4.params import Px4Params

SLEW_RATE_M_S2 = 1.0
"""PX4's ASPD_SP_SLEW_RATE (m/s²), a constant of ``FixedwingPositionControl.hpp``."""


class AirspeedSetpoint:
    """The adapted airspeed setpoint (module docstring); ``step`` is one update."""

    def __init__(self, params: Px4Params):
        self.p = params
        self.state: float | None = None

    def minimum(self, roll_setpoint: float) -> float:
        """FW_AIRSPD_MIN raised by the square root of the load factor of ``roll_setpoint`` (rad)."""
        return self.p.FW_AIRSPD_MIN * math.sqrt(1.0 / math.cos(roll_setpoint))

    def step(self, dt: float, airspeed_sp: float, roll_setpoint: float) -> float:
        """The airspeed setpoint (m/s) for the mission's ``airspeed_sp`` (m/s; FW_AIRSPD_TRIM when
        not positive) and the previous ``roll_setpoint`` (rad), over ``dt`` (s)."""
        p = self.p
        if not (math.isfinite(airspeed_sp) and airspeed_sp > 0.0):
            airspeed_sp = p.FW_AIRSPD_TRIM
        v_min = self.minimum(roll_setpoint)
        sp = v_min if airspeed_sp < v_min else min(airspeed_sp, p.FW_AIRSPD_MAX)
        if self.state is None or self.state < v_min or self.state > p.FW_AIRSPD_MAX:
            self.state = sp
        elif dt > 0.0:
            step = SLEW_RATE_M_S2 * dt
            self.state = min(max(sp, self.state - step), self.state + step)
        return self.state
