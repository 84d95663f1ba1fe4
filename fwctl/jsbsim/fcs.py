"""The command → deflection map of a JSBSim aircraft's flight control system, measured.

Each surface command ``fcs/*-cmd-norm`` is swept over [−1, 1] and the surface position
``fcs/*-pos-rad`` read back (JSBSim's ``aerosurface_scale`` maps the command piecewise linearly
about 0, so a range such as −28°…+23° is asymmetric). The sign between JSBSim's position and
fwctl's internal deflection (Beard & McLain: +δe nose-down, +δa right-wing-down, +δr nose-left) is
found by a manoeuvre, never assumed: with the aircraft held in a flight condition the
aerodynamic moment about the CG is read for a positive and a negative deflection.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fwctl.aircraft import JSBSimActuatorMap
from fwctl.errors import AircraftFileError
from fwctl.jsbsim.flight import air_state, read_flight, set_flight

SURFACE_POSITIONS = {
    "elevator": ("fcs/elevator-pos-rad",),
    "aileron": ("fcs/left-aileron-pos-rad", "fcs/aileron-pos-rad", "fcs/right-aileron-pos-rad"),
    "rudder": ("fcs/rudder-pos-rad",),
}
"""Where each surface's position is looked for, first property that exists wins (the aileron's
is the left one when both exist, as JSBSim's bundled aerodynamics read it)."""

# The moment axis each surface acts on, and the sign of that moment for a positive internal
# deflection (Beard & McLain): elevator pitch −, aileron roll +, rudder yaw −.
_AXIS = {"elevator": (1, -1.0), "aileron": (0, 1.0), "rudder": (2, -1.0)}
_COMMAND_INDEX = {"elevator": 1, "aileron": 2, "rudder": 3}


@dataclass(frozen=True)
class SurfaceSweep:
    """One surface's sweep: commands, the positions they gave (rad) and the largest departure
    from the piecewise-linear map (deg); ``moment_per_rad`` is dM/dp about the surface's axis."""

    name: str
    position_property: str
    commands: tuple[float, ...]
    positions_rad: tuple[float, ...]
    nonlinearity_deg: float
    moment_per_rad: float


def _has(fdm, name: str) -> bool:
    return bool(fdm.get_property_manager().hasNode(name))


def measure_actuator_map(fdm, *, airspeed_m_s: float = 30.0, altitude_m: float = 300.0, path=None,
                         throttle: float = 0.5) -> tuple[JSBSimActuatorMap, dict[str, SurfaceSweep]]:
    """The :class:`~fwctl.aircraft.JSBSimActuatorMap` of ``fdm`` and the sweeps it came from.

    A surface without a position property is absent (its range 0). Raises
    :class:`AircraftFileError` (naming ``path``) when the elevator or aileron is missing or does
    not move its moment."""
    R, v, w = air_state(airspeed_m_s, math.radians(2.0), 0.0)
    base = [throttle, 0.0, 0.0, 0.0]
    fields: dict[str, float | str] = {}
    sweeps: dict[str, SurfaceSweep] = {}
    for name, candidates in SURFACE_POSITIONS.items():
        prop = next((p for p in candidates if _has(fdm, p)), None)
        if prop is None:
            if name != "rudder":
                raise AircraftFileError(f"the FCS has no {name} position (looked for {', '.join(candidates)})",
                                        path=path)
            continue
        k = _COMMAND_INDEX[name]
        cmds = (-1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0)
        pos, mom = [], []
        for c in cmds:
            u = list(base)
            u[k] = c
            set_flight(fdm, R_bn=R, v_ned_m_s=v, omega_body_rad_s=w, commands=u, altitude_m=altitude_m,
                       steady_engine=False, hold_down=True)
            pos.append(float(fdm[prop]))
            mom.append(read_flight(fdm).moment_aero_N_m[_AXIS[name][0]])
        at = dict(zip(cmds, pos))
        plus, minus = at[1.0], at[-1.0]
        predicted = [c * plus if c >= 0 else -c * minus for c in cmds]
        nonlin = math.degrees(max(abs(p - q) for p, q in zip(pos, predicted)))
        dp = plus - minus
        dm = mom[-1] - mom[0]
        if abs(dp) < 1e-9 or abs(dm) < 1e-9:
            if name == "rudder":
                continue
            raise AircraftFileError(f"the {name} command does not move {prop} or its moment", path=path)
        slope = dm / dp
        sign = math.copysign(1.0, slope) * _AXIS[name][1]
        fields[f"{name}_sign"] = sign
        fields[f"{name}_at_cmd_plus1_deg"] = math.degrees(plus)
        fields[f"{name}_at_cmd_minus1_deg"] = math.degrees(minus)
        fields[f"{name}_property"] = prop
        sweeps[name] = SurfaceSweep(name, prop, cmds, tuple(pos), nonlin, slope)
    return JSBSimActuatorMap(**fields), sweeps


def surface_limits_deg(m: JSBSimActuatorMap) -> dict[str, float]:
    """The symmetric internal limit of each surface: the smaller side of its JSBSim range (deg),
    so that every deflection fwctl commands is reachable in both directions."""
    return {s: min(abs(getattr(m, f"{s}_at_cmd_plus1_deg")), abs(getattr(m, f"{s}_at_cmd_minus1_deg")))
            for s in ("elevator", "aileron", "rudder")}


def positions_to_inputs(m: JSBSimActuatorMap, throttle: float, positions_rad) -> np.ndarray:
    """Internal (δt, δe, δa, δr) from a throttle and the three JSBSim surface positions (rad)."""
    return m.from_positions([throttle], np.asarray(positions_rad, dtype=float).reshape(1, 3))[0]
