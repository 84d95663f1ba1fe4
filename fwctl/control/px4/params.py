"""The PX4-style baseline's parameters, by PX4's names, with PX4's defaults (docs/px4_baseline.md).

:class:`Px4Params` holds every parameter the baseline reads, named exactly as PX4 names them
(``NPFG_PERIOD``, ``FW_T_ALT_TC``, ``FW_RR_P``, ...), with the defaults of PX4's parameter
definitions (``fw_path_navigation_params.c``, ``fw_att_control_params.c``,
``fw_rate_control_params.c``). Units are PX4's: degrees for angles and angular rates, m/s,
seconds, normalised actuator commands.

Where the values come from, in order (each step overrides the one before):

1. PX4's defaults (the field defaults below);
2. :func:`fwctl.control.px4.gains.fitted_params`: the vehicle-specific values a PX4 user sets up
   for an airframe (airspeeds, trims, rate-loop gains, climb and sink performance), derived
   from the aircraft model;
3. a ``[px4]`` table of a TOML file (:func:`load_toml_overrides`; an unknown key is an error);
4. a QGroundControl parameter file (:func:`read_qgc_params`; names the baseline does not use
   are skipped, since a vehicle's dump holds every parameter of the firmware).

Every value is checked against :data:`RANGES`, the ``@min`` / ``@max`` of PX4's parameter
metadata (:data:`PX4_SOURCE`), where it enters: a ``[px4]`` table or a ``.params`` file that sets
a value outside its range is a :class:`~fwctl.errors.ConfigError` naming the file, the
parameter, the value and the range. Where PX4 gives no bound, :data:`RANGES` has a physical one
of fwctl's (marked so, and said so in the error).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from fwctl.errors import ConfigError

INT_TYPES = {1, 2, 3, 4, 5, 6, 7, 8}
"""MAVLink MAV_PARAM_TYPE values of integer parameters (UINT8 .. INT64); 9 is REAL32, 10 REAL64."""
REAL_TYPES = {9, 10}


PX4_SOURCE = ("PX4-Autopilot v1.14.4 (tag v1.14.4, commit 1555f2bd2229544c43966ab5f94879c41d8e1e01): "
              "src/modules/fw_pos_control/fw_path_navigation_params.c, "
              "src/modules/fw_att_control/fw_att_control_params.c, "
              "src/modules/fw_rate_control/fw_rate_control_params.c, "
              "src/modules/commander/commander_params.c")
"""Where :data:`RANGES` and the defaults of :class:`Px4Params` come from: the ``@min`` / ``@max``
(``@boolean``: 0 or 1) and the default of each ``PARAM_DEFINE_*`` in these files. v1.14.4 is the
release whose parameter names and defaults :class:`Px4Params` has, all of them; v1.15 renamed
FW_T_THR_DAMP and FW_T_I_GAIN_THR (FW_T_THR_DAMPING, FW_T_THR_INTEG) and moved the airspeeds
and the performance parameters to ``src/lib/fw_performance_model``, with the same ranges."""


class Range(NamedTuple):
    """The values a parameter may take, ``min`` <= value <= ``max`` in ``unit``. ``fwctl`` names
    a bound PX4's metadata does not give, so that fwctl gives a physical one: "min", "max" or ""
    (both bounds PX4's)."""

    min: float
    max: float
    unit: str = ""
    fwctl: str = ""


_BOOL = Range(0, 1)  # PX4's @boolean

RANGES: dict[str, Range] = {
    # --- fw_path_navigation_params.c (FW NPFG Control, FW Path Control, FW TECS)
    "NPFG_PERIOD": Range(1.0, 100.0, "s"),
    "NPFG_DAMPING": Range(0.10, 1.00),
    "NPFG_LB_PERIOD": _BOOL,
    "NPFG_UB_PERIOD": _BOOL,
    "NPFG_TRACK_KEEP": _BOOL,
    "NPFG_EN_MIN_GSP": _BOOL,
    "NPFG_WIND_REG": _BOOL,
    "NPFG_GSP_MAX_TK": Range(0.0, 10.0, "m/s"),
    "NPFG_ROLL_TC": Range(0.0, 2.0, "s"),  # 0: no automatic period bounds
    "NPFG_PERIOD_SF": Range(1.0, 10.0),
    # PX4: @min 0 (0: no slew limit), no @max. fwctl's: 720 deg/s, the largest roll rate any PX4
    # fixed-wing parameter takes (FW_ACRO_X_MAX); the roll rate itself stops at FW_R_RMAX <= 180 deg/s
    "FW_PN_R_SLEW_MAX": Range(0.0, 720.0, "deg/s", "max"),
    "FW_R_LIM": Range(35.0, 65.0, "deg"),
    "FW_GND_SPD_MIN": Range(0.0, 40.0, "m/s"),
    "FW_T_CLMB_MAX": Range(1.0, 15.0, "m/s"),
    "FW_T_SINK_MIN": Range(1.0, 5.0, "m/s"),
    "FW_T_SINK_MAX": Range(1.0, 15.0, "m/s"),
    "FW_T_CLMB_R_SP": Range(0.5, 15.0, "m/s"),
    "FW_T_SINK_R_SP": Range(0.5, 15.0, "m/s"),
    # PX4: @min 2, no @max. fwctl's: 30 s (6 times PX4's 5 s): the demand is error / time constant,
    # so a huge one leaves the altitude (airspeed) error uncorrected; at 30 s a 10 m altitude error
    # still asks for 0.33 m/s
    "FW_T_ALT_TC": Range(2.0, 30.0, "s", "max"),
    "FW_T_HRATE_FF": Range(0.0, 1.0),
    "FW_T_TAS_TC": Range(2.0, 30.0, "s", "max"),  # as FW_T_ALT_TC
    "FW_T_THR_DAMP": Range(0.0, 2.0),
    "FW_T_I_GAIN_THR": Range(0.0, 2.0),
    "FW_T_I_GAIN_PIT": Range(0.0, 2.0),
    "FW_T_PTCH_DAMP": Range(0.0, 2.0),
    "FW_T_SPDWEIGHT": Range(0.0, 2.0),
    "FW_T_VERT_ACC": Range(1.0, 10.0, "m/s²"),
    "FW_T_RLL2THR": Range(0.0, 20.0),
    "FW_T_STE_R_TC": Range(0.0, 2.0, "s"),  # 0: no filter
    "FW_T_SEB_R_FF": Range(0.5, 3.0),
    "FW_T_SPD_STD": Range(0.01, 10.0, "m/s"),
    "FW_T_SPD_PRC_STD": Range(0.01, 10.0, "m/s²"),
    "FW_THR_TRIM": Range(0.0, 1.0),
    "FW_THR_ASPD_MIN": Range(0.0, 1.0),
    "FW_THR_ASPD_MAX": Range(0.0, 1.0),
    "FW_THR_MIN": Range(0.0, 1.0),
    "FW_THR_MAX": Range(0.0, 1.0),
    "FW_THR_SLEW_MAX": Range(0.0, 1.0, "1/s"),  # 0: off
    "FW_P_LIM_MIN": Range(-60.0, 0.0, "deg"),
    "FW_P_LIM_MAX": Range(0.0, 60.0, "deg"),
    # --- fw_rate_control_params.c (the airspeeds: PX4 @min 0.5 m/s, no @max). fwctl's: 100 m/s,
    # about Mach 0.3 at sea level, where the aircraft models' incompressible aerodynamics end
    "FW_AIRSPD_MIN": Range(0.5, 100.0, "m/s", "max"),
    "FW_AIRSPD_MAX": Range(0.5, 100.0, "m/s", "max"),
    "FW_AIRSPD_TRIM": Range(0.5, 100.0, "m/s", "max"),
    "FW_AIRSPD_STALL": Range(0.5, 100.0, "m/s", "max"),
    "FW_ARSP_SCALE_EN": _BOOL,
    # PX4: @min 0, no @max. fwctl's: 10, the bound of PX4's other feed-forward gains (FW_xR_FF)
    "FW_RLL_TO_YAW_FF": Range(0.0, 10.0, "", "max"),
    "FW_RR_P": Range(0.0, 10.0),
    "FW_RR_I": Range(0.0, 10.0),
    "FW_RR_D": Range(0.0, 10.0),
    "FW_RR_IMAX": Range(0.0, 1.0),
    "FW_RR_FF": Range(0.0, 10.0),
    "FW_PR_P": Range(0.0, 10.0),
    "FW_PR_I": Range(0.0, 10.0),
    "FW_PR_D": Range(0.0, 10.0),
    "FW_PR_IMAX": Range(0.0, 1.0),
    "FW_PR_FF": Range(0.0, 10.0),
    "FW_YR_P": Range(0.0, 10.0),
    "FW_YR_I": Range(0.0, 10.0),
    "FW_YR_D": Range(0.0, 10.0),
    "FW_YR_IMAX": Range(0.0, 1.0),
    "FW_YR_FF": Range(0.0, 10.0),
    "FW_DTRIM_R_VMIN": Range(-0.5, 0.5),
    "FW_DTRIM_P_VMIN": Range(-0.5, 0.5),
    "FW_DTRIM_Y_VMIN": Range(-0.5, 0.5),
    "FW_DTRIM_R_VMAX": Range(-0.5, 0.5),
    "FW_DTRIM_P_VMAX": Range(-0.5, 0.5),
    "FW_DTRIM_Y_VMAX": Range(-0.5, 0.5),
    # --- fw_att_control_params.c (FW Attitude Control); a rate limit of 0 holds that rate at 0, as in PX4
    "FW_PSP_OFF": Range(-90.0, 90.0, "deg"),
    "FW_R_TC": Range(0.2, 1.0, "s"),
    "FW_P_TC": Range(0.2, 1.0, "s"),
    "FW_R_RMAX": Range(0.0, 180.0, "deg/s"),
    "FW_P_RMAX_POS": Range(0.0, 180.0, "deg/s"),
    "FW_P_RMAX_NEG": Range(0.0, 180.0, "deg/s"),
    "FW_Y_RMAX": Range(0.0, 180.0, "deg/s"),
    # --- commander_params.c (Radio Calibration)
    "TRIM_ROLL": Range(-0.5, 0.5),
    "TRIM_PITCH": Range(-0.5, 0.5),
    "TRIM_YAW": Range(-0.5, 0.5),
}
"""PX4's range of every :class:`Px4Params` field (:data:`PX4_SOURCE`), with fwctl's physical
bound where PX4 gives none (``Range.fwctl``)."""


def range_error(name: str, value: float) -> str | None:
    """The one-line reason ``value`` is outside the range of PX4 parameter ``name``
    (:data:`RANGES`), or None when it is inside."""
    r = RANGES[name]
    if r.min <= value <= r.max:
        return None
    unit = f" {r.unit}" if r.unit else ""
    if not r.fwctl:
        return f"{name} = {value:g} is outside PX4's range [{r.min:g}, {r.max:g}]{unit}"
    whose = {"min": "PX4's maximum; the minimum", "max": "PX4's minimum; the maximum"}[r.fwctl]
    return (f"{name} = {value:g} is outside the range [{r.min:g}, {r.max:g}]{unit} ({whose} is fwctl's, "
            f"PX4 gives none: docs/px4_baseline.md)")


@dataclass(frozen=True)
class Px4Params:
    """PX4 parameters of the baseline (module docstring); defaults are PX4's."""

    # --- NPFG lateral guidance (FW NPFG Control) and path navigation
    NPFG_PERIOD: float = 10.0  # s, nominal guidance period
    NPFG_DAMPING: float = 0.7  # damping ratio
    NPFG_LB_PERIOD: int = 1  # automatic lower bound on the period (from NPFG_ROLL_TC)
    NPFG_UB_PERIOD: int = 1  # automatic upper bound (track keeping on curved paths in wind)
    NPFG_TRACK_KEEP: int = 1  # excess wind: raise the airspeed to return to the track
    NPFG_EN_MIN_GSP: int = 1  # excess wind: keep FW_GND_SPD_MIN forward ground speed
    NPFG_WIND_REG: int = 1  # excess wind regulation (off: the airspeed reference stays nominal)
    NPFG_GSP_MAX_TK: float = 5.0  # m/s, max track-keeping minimum ground speed
    NPFG_ROLL_TC: float = 0.5  # s, roll response time constant (period lower bound)
    NPFG_PERIOD_SF: float = 1.5  # period safety factor
    FW_PN_R_SLEW_MAX: float = 90.0  # deg/s, roll setpoint slew rate
    FW_R_LIM: float = 50.0  # deg, roll setpoint limit
    FW_GND_SPD_MIN: float = 5.0  # m/s, minimum ground speed
    # --- airspeeds (FW TECS / rate control)
    FW_AIRSPD_MIN: float = 10.0
    FW_AIRSPD_MAX: float = 20.0
    FW_AIRSPD_TRIM: float = 15.0
    FW_AIRSPD_STALL: float = 7.0
    FW_ARSP_SCALE_EN: int = 1  # airspeed scaling of the rate loops
    # --- TECS
    FW_T_CLMB_MAX: float = 5.0  # m/s, climb rate at FW_THR_MAX and trim airspeed
    FW_T_SINK_MIN: float = 2.0  # m/s, sink rate at FW_THR_MIN and trim airspeed
    FW_T_SINK_MAX: float = 5.0  # m/s, max sink rate the controller commands
    FW_T_CLMB_R_SP: float = 3.0  # m/s, default target climb rate
    FW_T_SINK_R_SP: float = 2.0  # m/s, default target sink rate
    FW_T_ALT_TC: float = 5.0  # s, altitude error time constant
    FW_T_HRATE_FF: float = 0.3  # height-rate feed-forward
    FW_T_TAS_TC: float = 5.0  # s, true airspeed error time constant
    FW_T_THR_DAMP: float = 0.1  # throttle damping
    FW_T_I_GAIN_THR: float = 0.05  # throttle integrator gain
    FW_T_I_GAIN_PIT: float = 0.1  # pitch integrator gain
    FW_T_PTCH_DAMP: float = 0.1  # pitch damping
    FW_T_SPDWEIGHT: float = 1.0  # speed <-> altitude priority (0 altitude, 2 speed)
    FW_T_VERT_ACC: float = 7.0  # m/s², max vertical acceleration
    FW_T_RLL2THR: float = 15.0  # roll -> throttle feed-forward
    FW_T_STE_R_TC: float = 0.4  # s, total energy rate filter time constant
    FW_T_SEB_R_FF: float = 1.0  # energy balance rate feed-forward
    FW_T_SPD_STD: float = 0.2  # m/s, airspeed measurement noise (airspeed filter)
    FW_T_SPD_PRC_STD: float = 0.2  # m/s², airspeed rate process noise (airspeed filter)
    FW_THR_TRIM: float = 0.6  # throttle at FW_AIRSPD_TRIM, level flight
    FW_THR_ASPD_MIN: float = 0.0  # throttle at FW_AIRSPD_MIN (0: no trim-throttle schedule below trim)
    FW_THR_ASPD_MAX: float = 0.0  # throttle at FW_AIRSPD_MAX (0: no schedule above trim)
    FW_THR_MIN: float = 0.0
    FW_THR_MAX: float = 1.0
    FW_THR_SLEW_MAX: float = 0.0  # 1/s, throttle slew rate (0: off)
    FW_P_LIM_MIN: float = -30.0  # deg
    FW_P_LIM_MAX: float = 30.0  # deg
    FW_PSP_OFF: float = 0.0  # deg, pitch setpoint offset (pitch at level flight)
    # --- attitude loops (FW Attitude Control)
    FW_R_TC: float = 0.4  # s
    FW_P_TC: float = 0.4  # s
    FW_R_RMAX: float = 70.0  # deg/s
    FW_P_RMAX_POS: float = 60.0  # deg/s
    FW_P_RMAX_NEG: float = 60.0  # deg/s
    FW_Y_RMAX: float = 50.0  # deg/s
    FW_RLL_TO_YAW_FF: float = 0.0
    # --- rate loops (FW Rate Control); outputs are normalised torques in [-1, 1]
    FW_RR_P: float = 0.05
    FW_RR_I: float = 0.1
    FW_RR_D: float = 0.0
    FW_RR_IMAX: float = 0.2
    FW_RR_FF: float = 0.5
    FW_PR_P: float = 0.08
    FW_PR_I: float = 0.1
    FW_PR_D: float = 0.0
    FW_PR_IMAX: float = 0.4
    FW_PR_FF: float = 0.5
    FW_YR_P: float = 0.05
    FW_YR_I: float = 0.1
    FW_YR_D: float = 0.0
    FW_YR_IMAX: float = 0.2
    FW_YR_FF: float = 0.3
    TRIM_ROLL: float = 0.0
    TRIM_PITCH: float = 0.0
    TRIM_YAW: float = 0.0
    FW_DTRIM_R_VMIN: float = 0.0
    FW_DTRIM_P_VMIN: float = 0.0
    FW_DTRIM_Y_VMIN: float = 0.0
    FW_DTRIM_R_VMAX: float = 0.0
    FW_DTRIM_P_VMAX: float = 0.0
    FW_DTRIM_Y_VMAX: float = 0.0

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"PX4 parameter {f.name} must be a finite number, got {v!r}")
            reason = range_error(f.name, v)
            if reason:
                raise ConfigError(reason)
        if not self.FW_AIRSPD_STALL <= self.FW_AIRSPD_MIN:
            raise ConfigError(f"need FW_AIRSPD_STALL <= FW_AIRSPD_MIN, got {self.FW_AIRSPD_STALL:g}, "
                              f"{self.FW_AIRSPD_MIN:g}")
        if not self.FW_AIRSPD_MIN <= self.FW_AIRSPD_TRIM <= self.FW_AIRSPD_MAX:
            raise ConfigError(f"need FW_AIRSPD_MIN <= FW_AIRSPD_TRIM <= FW_AIRSPD_MAX, got {self.FW_AIRSPD_MIN:g}, "
                              f"{self.FW_AIRSPD_TRIM:g}, {self.FW_AIRSPD_MAX:g}")
        if not self.FW_THR_MIN <= self.FW_THR_TRIM <= self.FW_THR_MAX:
            raise ConfigError(f"need FW_THR_MIN <= FW_THR_TRIM <= FW_THR_MAX, got {self.FW_THR_MIN:g}, "
                              f"{self.FW_THR_TRIM:g}, {self.FW_THR_MAX:g}")

    def as_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def replace(self, values: Mapping[str, float], *, source: str | Path | None = None) -> Px4Params:
        """A copy with ``values`` (PX4 name -> number) replaced; ConfigError naming ``source`` for an
        unknown name or a bad value. Integer parameters take integral values only."""
        known = {f.name: f for f in dataclasses.fields(self)}
        kw = {}
        for k, v in values.items():
            if k not in known:
                raise ConfigError(f"unknown PX4 parameter '{k}' (the baseline reads: {', '.join(sorted(known))})",
                                  path=source)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"PX4 parameter {k} must be a finite number, got {v!r}", path=source)
            if known[k].type in ("int", int):
                if float(v) != int(v):
                    raise ConfigError(f"PX4 parameter {k} is an integer, got {v!r}", path=source)
                v = int(v)
            else:
                v = float(v)
            kw[k] = v
        try:
            return dataclasses.replace(self, **kw)
        except ConfigError as exc:
            raise ConfigError(exc.message if hasattr(exc, "message") else str(exc), path=source) from None


def load_toml_overrides(path: str | Path) -> dict[str, float]:
    """The ``[px4]`` table of a TOML file as PX4 name -> value (empty without the table)."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError("no such config file", path=p) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"not valid TOML: {exc}", path=p) from None
    table = data.get("px4", {})
    if not isinstance(table, dict):
        raise ConfigError("'px4' must be a table of PX4 parameters", path=p)
    known = {f.name for f in dataclasses.fields(Px4Params)}
    for k in table:
        if k not in known:
            raise ConfigError(f"unknown key 'px4.{k}' (the baseline reads: {', '.join(sorted(known))})", path=p)
    return dict(table)


def parse_qgc_params(text: str, *, source: str | Path | None = None) -> dict[str, float]:
    """Parameters of a QGroundControl ``.params`` file: one per line, tab-separated
    ``vehicle-id  component-id  name  value  type`` (type: MAVLink MAV_PARAM_TYPE, 1..8 integers,
    9 REAL32, 10 REAL64); lines starting with ``#`` and blank lines are skipped. ConfigError
    naming ``source`` and the line for anything else."""
    out: dict[str, float] = {}
    for n, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        cols = line.split("\t") if "\t" in line else line.split()
        if len(cols) != 5:
            raise ConfigError(f"line {n}: expected 5 tab-separated columns (vehicle-id component-id name value "
                              f"type), got {len(cols)}", path=source)
        _, _, name, value, ptype = (c.strip() for c in cols)
        try:
            t = int(ptype)
        except ValueError:
            raise ConfigError(f"line {n}: parameter type {ptype!r} is not a MAV_PARAM_TYPE number", path=source) from None
        try:
            v = float(value)
        except ValueError:
            raise ConfigError(f"line {n}: value {value!r} of {name} is not a number", path=source) from None
        if t in INT_TYPES:
            if not v.is_integer():
                raise ConfigError(f"line {n}: {name} has integer type {t} but value {value!r}", path=source)
        elif t not in REAL_TYPES:
            raise ConfigError(f"line {n}: unknown MAV_PARAM_TYPE {t} for {name}", path=source)
        if not math.isfinite(v):
            raise ConfigError(f"line {n}: value of {name} is not finite", path=source)
        out[name] = v
    return out


def read_qgc_params(path: str | Path) -> dict[str, float]:
    """The parameters of a ``.params`` file (:func:`parse_qgc_params`) that the baseline reads
    (a vehicle's dump holds every firmware parameter; the others are skipped)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("no such PX4 parameter file", path=p) from None
    except UnicodeDecodeError:
        raise ConfigError("not a text file (expected a QGroundControl .params file)", path=p) from None
    known = {f.name for f in dataclasses.fields(Px4Params)}
    return {k: v for k, v in parse_qgc_params(text, source=p).items() if k in known}


def load_px4_params(aircraft_params: Px4Params, *, config_file: str | Path | None = None,
                    params_file: str | Path | None = None) -> Px4Params:
    """``aircraft_params`` (the fitted parameters) with the ``[px4]`` table of ``config_file``
    and then the parameters of the QGroundControl ``params_file`` applied (module docstring)."""
    out = aircraft_params
    if config_file is not None:
        out = out.replace(load_toml_overrides(config_file), source=config_file)
    if params_file is not None:
        out = out.replace(read_qgc_params(params_file), source=params_file)
    return out
