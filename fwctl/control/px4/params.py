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
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from fwctl.errors import ConfigError

INT_TYPES = {1, 2, 3, 4, 5, 6, 7, 8}
"""MAVLink MAV_PARAM_TYPE values of integer parameters (UINT8 .. INT64); 9 is REAL32, 10 REAL64."""
REAL_TYPES = {9, 10}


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
        positive = ("NPFG_PERIOD", "NPFG_DAMPING", "FW_T_ALT_TC", "FW_T_TAS_TC", "FW_R_TC", "FW_P_TC",
                    "FW_AIRSPD_TRIM", "FW_AIRSPD_MAX", "FW_AIRSPD_MIN", "FW_AIRSPD_STALL", "FW_T_CLMB_MAX",
                    "FW_T_SINK_MIN", "FW_T_SINK_MAX", "FW_T_VERT_ACC")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ConfigError(f"PX4 parameter {name} must be positive, got {getattr(self, name)!r}")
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
