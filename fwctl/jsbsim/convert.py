"""Any JSBSim aircraft as an fwctl aircraft: ``fwctl aircraft from-jsbsim`` (docs/jsbsim.md).

:func:`convert` reads the mass properties and the reference geometry from the loaded FDM,
measures the FCS's command map (:mod:`fwctl.jsbsim.fcs`), trims the aircraft on JSBSim's own
physics (:mod:`fwctl.jsbsim.trim`) at the conversion airspeed, and linearises JSBSim's
aerodynamic outputs about that trim by central differences, with the accelerations held at zero so
that JSBSim's α̇/β̇ terms stay out (measured separately and reported). The constant terms are
taken from the trim itself, propeller moments included, so that fwctl's trim of the result
reproduces JSBSim's. The thrust is a polynomial fitted to JSBSim's engine and propeller at steady
speed over a throttle × airspeed grid. What the TOML's structure cannot express is measured at the
conversion point and listed, with its size, in ``[provenance] notes``.

Library code: returns a :class:`Conversion` (the Aircraft, its TOML text and a report); it never
prints. Errors are :mod:`fwctl.errors` one-liners naming the JSBSim file.
"""

from __future__ import annotations

import math
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np

from fwctl.aircraft import (POLYNOMIAL_THRUST_KEYS, Actuators, ActuatorMaps, Aero, Aircraft, Envelope, Environment,
                            Geometry, JSBSimActuatorMap, MassProperties, Propulsion, Provenance, Stall,
                            aircraft_from_dict, aircraft_to_toml)
from fwctl.errors import AircraftFileError, FwctlError, InfeasibleError, SolverError
from fwctl.jsbsim.fcs import measure_actuator_map, surface_limits_deg
from fwctl.jsbsim.fdm import FT_M, LBF_N, SLUG_KG, SLUGFT2_KGM2, SLUGFT3_KGM3, open_fdm, quiet
from fwctl.jsbsim.flight import DEFAULT_LATITUDE_DEG, FlightReading, air_state, read_flight, set_commands, set_flight
from fwctl.jsbsim.model_files import JSBSimModel, resolve_model
from fwctl.jsbsim.trim import DEFAULT_ALTITUDE_M, JSBSimTrim, trim_jsbsim

CRUISE_THROTTLE = 0.7
"""The default conversion airspeed is the level-flight airspeed at this throttle (a typical
65–75 % power cruise)."""
MAX_THROTTLE_FOR_VMAX = 0.95
"""``airspeed_max_m_s`` is the level-flight airspeed at this throttle (a margin to accelerate)."""
MIN_SPEED_OVER_STALL = 1.3
LOAD_FACTOR_LIMIT = 3.8  # normal-category limit load factor, used when the wing could pull more
BANK_MAX_DEG = 45.0
BODY_RATE_MAX_RAD_S = 1.5
RATE_MARGIN = 0.8  # climb and sink limits: this fraction of what the thrust model gives at cruise
DEFAULT_SURFACE_TAU_S = 0.02
DEFAULT_SURFACE_RATE_DEG_S = 300.0

_D_ANGLE = math.radians(1.0)
_D_RATE = 0.01  # of the non-dimensional rates p̂, q̂, r̂


@dataclass(frozen=True)
class Conversion:
    """The result of :func:`convert`: ``aircraft`` (validated), ``toml`` (its file text, read back
    to an equal aircraft), ``trim`` (JSBSim's trim at the conversion airspeed) and ``report``
    (every measured number, JSON-ready)."""

    aircraft: Aircraft
    toml: str
    trim: JSBSimTrim
    report: dict = field(default_factory=dict)


@dataclass(frozen=True)
class _Point:
    """The conversion point: the trimmed FDM state and how to perturb it."""

    trim: JSBSimTrim
    altitude_m: float
    latitude_deg: float
    span_m: float
    chord_m: float
    wing_area_m2: float
    amap: JSBSimActuatorMap


def _coefficients(rd: FlightReading, pt: _Point, *, with_prop_moment: bool = False) -> np.ndarray:
    """(C_L, C_D, C_Y, C_l, C_m, C_n) of a reading in fwctl's build-up: lift and drag resolved
    through α in the body x-z plane, side force and moments in body axes about the CG."""
    qS = 0.5 * rd.rho_kg_m3 * rd.airspeed_m_s**2 * pt.wing_area_m2
    f, m = rd.force_aero_N, rd.moment_aero_N_m + (rd.moment_prop_N_m if with_prop_moment else 0.0)
    ca_, sa = math.cos(rd.alpha), math.sin(rd.alpha)
    return np.array([(f[0] * sa - f[2] * ca_) / qS, -(f[0] * ca_ + f[2] * sa) / qS, f[1] / qS,
                     m[0] / (qS * pt.span_m), m[1] / (qS * pt.chord_m), m[2] / (qS * pt.span_m)])


def _evaluate(fdm, pt: _Point, *, dalpha=0.0, dbeta=0.0, rates_hat=(0.0, 0.0, 0.0), du=(0.0, 0.0, 0.0, 0.0),
              airspeed=None, alpha=None, steady_engine=False, hold_down=True, altitude_m=None) -> FlightReading:
    """Evaluate the FDM about the trim with perturbations (angles rad, non-dimensional rates,
    internal inputs) and return the reading. The engines keep their trim state unless
    ``steady_engine``."""
    tr = pt.trim
    V = tr.airspeed_m_s if airspeed is None else airspeed
    a = (tr.alpha if alpha is None else alpha) + dalpha
    extra = (2 * V / pt.span_m * rates_hat[0], 2 * V / pt.chord_m * rates_hat[1], 2 * V / pt.span_m * rates_hat[2])
    R, v, w = air_state(V, a, tr.beta + dbeta, bank_mu=tr.bank_mu, flight_path_rad=tr.flight_path_rad,
                        omega_extra_body=extra)
    u = tr.u + np.asarray(du, dtype=float)
    cmds = pt.amap.to_commands(u)[0]
    set_flight(fdm, R_bn=R, v_ned_m_s=v, omega_body_rad_s=w, commands=cmds,
               altitude_m=pt.altitude_m if altitude_m is None else altitude_m, latitude_deg=pt.latitude_deg,
               steady_engine=steady_engine, hold_down=hold_down)
    return read_flight(fdm, pt.amap.position_properties)


def _central(fdm, pt: _Point, **kw) -> np.ndarray:
    """Central difference of the six coefficients for one perturbation given as name=step."""
    (name, h), = kw.items()
    if name in ("dalpha", "dbeta"):
        plus, minus = {name: h}, {name: -h}
    elif name.startswith("rate"):
        k = int(name[-1])
        r = [0.0, 0.0, 0.0]
        r[k] = h
        plus, minus = {"rates_hat": tuple(r)}, {"rates_hat": tuple(-x for x in r)}
    else:  # du<k>
        k = int(name[-1])
        d = [0.0, 0.0, 0.0, 0.0]
        d[k] = h
        plus, minus = {"du": tuple(d)}, {"du": tuple(-x for x in d)}
    cp = _coefficients(_evaluate(fdm, pt, **plus), pt)
    cm = _coefficients(_evaluate(fdm, pt, **minus), pt)
    return (cp - cm) / (2 * h)


def _lift_curve(fdm, pt: _Point, alphas) -> np.ndarray:
    return np.array([_coefficients(_evaluate(fdm, pt, alpha=a), pt) for a in alphas])


def _thrust_grid(fdm, pt: _Point, throttles, speeds) -> np.ndarray:
    """JSBSim's steady-state thrust (N, body x) over a throttle × airspeed grid at the trim α."""
    T = np.zeros((len(throttles), len(speeds)))
    for i, t in enumerate(throttles):
        for j, V in enumerate(speeds):
            du = (t - pt.trim.u[0], 0.0, 0.0, 0.0)
            T[i, j] = _evaluate(fdm, pt, airspeed=V, du=du, steady_engine=True).force_prop_N[0]
    return T


def _poly_design(t, V) -> np.ndarray:
    t, V = np.asarray(t, dtype=float).ravel(), np.asarray(V, dtype=float).ravel()
    return np.column_stack([t**i * V**j for j in range(3) for i in range(3)])


def _fcs_dynamics(model: JSBSimModel) -> tuple[float | None, float | None, str]:
    """The slowest surface lag (s) and the smallest surface rate limit (deg/s) in the FCS
    (``<actuator>``, ``<lag_filter>`` of the elevator/aileron/rudder channels), or None."""
    docs = []
    try:
        root = ET.parse(model.xml).getroot()
    except ET.ParseError as exc:
        raise AircraftFileError(f"not valid XML: {exc}", path=model.xml) from None
    docs.extend(root.findall("flight_control"))
    for sys_el in root.findall("system"):
        name = sys_el.get("file")
        if not name:
            docs.append(sys_el)
            continue
        for d in (model.xml.parent / "Systems", model.systems_dir):
            p = d / (name if name.endswith(".xml") else name + ".xml")
            if p.is_file():
                with _suppress_parse():
                    docs.append(ET.parse(p).getroot())
                break
    lags, rates, where = [], [], []
    for doc in docs:
        for comp in doc.iter():
            if comp.tag not in ("actuator", "lag_filter"):
                continue
            text = ET.tostring(comp, encoding="unicode").lower()
            if not any(s in text for s in ("elevator", "aileron", "rudder")):
                continue
            if comp.tag == "lag_filter" and comp.find("c1") is not None:
                lags.append(1.0 / float(comp.find("c1").text))
                where.append(f"lag_filter {comp.get('name')}")
            if comp.tag == "actuator":
                if comp.find("lag") is not None:
                    lags.append(1.0 / float(comp.find("lag").text))
                    where.append(f"actuator {comp.get('name')} lag")
                rl = comp.find("rate_limit")
                if rl is not None and rl.text and rl.text.strip().replace(".", "", 1).isdigit():
                    rates.append(math.degrees(float(rl.text)))
                    where.append(f"actuator {comp.get('name')} rate_limit")
    return (max(lags) if lags else None, min(rates) if rates else None, ", ".join(where))


class _suppress_parse:
    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        return exc_type is ET.ParseError


def _throttle_time_constant(fdm, pt: _Point) -> float:
    """Time (s) for the thrust to cover 63 % of a throttle step of +0.1 from the trim, with the
    aircraft held in the trim condition (engine and propeller dynamics only)."""
    tr = pt.trim
    _evaluate(fdm, pt, steady_engine=True)
    t0 = fdm["forces/fbx-prop-lbs"]
    step = min(0.1, 1.0 - tr.u[0]) or -0.1
    target = _evaluate(fdm, pt, du=(step, 0, 0, 0), steady_engine=True).force_prop_N[0] / LBF_N
    _evaluate(fdm, pt, steady_engine=True)
    cmds = pt.amap.to_commands(tr.u + np.array([step, 0, 0, 0]))[0]
    set_commands(fdm, cmds)
    dt = fdm.get_delta_t()
    with quiet():
        for n in range(1, int(10.0 / dt)):
            fdm.run()
            if (fdm["forces/fbx-prop-lbs"] - t0) / (target - t0) >= 1 - math.exp(-1):
                return n * dt
    return 10.0


def _level_speed_at_throttle(fdm, amap, throttle: float, lo: float, hi: float, altitude_m: float,
                             latitude_deg: float) -> float:
    """The level-flight airspeed (m/s) in [lo, hi] where JSBSim's trim throttle equals ``throttle``
    (bisection; above the minimum-power speed the throttle rises with speed)."""

    def thr(V):
        try:
            return trim_jsbsim(fdm, V, altitude_m=altitude_m, latitude_deg=latitude_deg, actuator_map=amap).throttle
        except (InfeasibleError, SolverError):  # beyond the speed range that trims: too fast
            return 2.0

    t_lo = thr(lo)
    if t_lo > throttle:
        raise InfeasibleError(f"JSBSim {fdm.get_model_name()}: level flight at {lo:.1f} m/s already needs throttle "
                              f"{t_lo:.2f} > {throttle}")
    while thr(hi) < throttle and hi < 400:
        hi *= 1.3
    for _ in range(14):
        mid = 0.5 * (lo + hi)
        if thr(mid) < throttle:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def convert(spec, *, airspeed_m_s: float | None = None, altitude_m: float = DEFAULT_ALTITUDE_M,
            latitude_deg: float = DEFAULT_LATITUDE_DEG, name: str | None = None) -> Conversion:
    """Convert the JSBSim aircraft ``spec`` (bundled name or path, :func:`resolve_model`) into an
    fwctl aircraft linearised about level trim at ``airspeed_m_s`` (default: the level-flight
    airspeed at throttle :data:`CRUISE_THROTTLE`) at ``altitude_m`` above sea level."""
    import jsbsim

    model = resolve_model(spec)
    fdm = open_fdm(model)
    with quiet():
        fdm["propulsion/set-running"] = -1
    try:
        return _convert(fdm, model, airspeed_m_s, altitude_m, latitude_deg, name or model.name.lower(),
                        jsbsim.__version__)
    except FwctlError as exc:
        if getattr(exc, "path", None) is None and str(model.xml) not in str(exc):
            raise AircraftFileError(str(exc), path=model.xml) from None
        raise


def _convert(fdm, model: JSBSimModel, airspeed, altitude_m, latitude_deg, name, version) -> Conversion:
    amap, sweeps = measure_actuator_map(fdm, altitude_m=altitude_m, path=model.xml)
    limits = surface_limits_deg(amap)
    # reference geometry and mass properties (read after an evaluation so every model is set up)
    S = fdm["metrics/Sw-sqft"] * FT_M**2
    b = fdm["metrics/bw-ft"] * FT_M
    c = fdm["metrics/cbarw-ft"] * FT_M
    mass = fdm["inertia/mass-slugs"] * SLUG_KG
    Jx, Jy, Jz = (fdm[f"inertia/i{a}{a}-slugs_ft2"] * SLUGFT2_KGM2 for a in "xyz")
    # JSBSim's inertia/ixz-slugs_ft2 is the tensor element J(1,3) = -∫xz dm (FGMassBalance.h:
    # GetIxz returns mJ(1,3)); fwctl's Jxz is +∫xz dm with J(1,3) = -Jxz.
    Jxz = -fdm["inertia/ixz-slugs_ft2"] * SLUGFT2_KGM2
    Jxy, Jyz = (fdm[f"inertia/i{p}-slugs_ft2"] * SLUGFT2_KGM2 for p in ("xy", "yz"))
    cg_in = [fdm[f"inertia/cg-{a}-in"] for a in "xyz"]
    rp_in = [fdm[f"metrics/aero-rp-{a}-in"] for a in "xyz"]

    # --- stall and the speeds -----------------------------------------------------------------
    # a first trim at a safe speed gives the atmosphere and gravity there; the lift curve follows
    V_probe = 1.6 * math.sqrt(2 * mass * 9.81 / (1.2 * S * 1.4))
    tr0 = trim_jsbsim(fdm, V_probe, altitude_m=altitude_m, latitude_deg=latitude_deg, actuator_map=amap)
    g = fdm["accelerations/gravity-ft_sec2"] * FT_M
    rho = fdm["atmosphere/rho-slugs_ft3"] * SLUGFT3_KGM3
    weight_N = mass * g
    pt0 = _Point(tr0, altitude_m, latitude_deg, b, c, S, amap)
    alphas = np.radians(np.arange(-4.0, 30.01, 0.5))
    curve = _lift_curve(fdm, pt0, alphas)
    k_max = int(np.argmax(curve[:, 0]))
    if k_max == len(alphas) - 1:
        raise AircraftFileError("no lift peak below 30 deg alpha: cannot place the stall", path=model.xml)
    alpha_stall = float(alphas[k_max])
    CL_max = float(curve[k_max, 0])
    V_stall = math.sqrt(2 * weight_N / (rho * S * CL_max))
    V_min = MIN_SPEED_OVER_STALL * V_stall
    if airspeed is None:
        airspeed = _level_speed_at_throttle(fdm, amap, CRUISE_THROTTLE, V_min, 2.5 * V_min, altitude_m, latitude_deg)
        cruise_how = f"the level-flight airspeed at JSBSim trim throttle {CRUISE_THROTTLE}"
    else:
        cruise_how = "given on the command line"
    V_max = _level_speed_at_throttle(fdm, amap, MAX_THROTTLE_FOR_VMAX, V_min, 1.5 * airspeed, altitude_m,
                                     latitude_deg)
    if not V_min <= airspeed <= V_max:
        raise InfeasibleError(f"conversion airspeed {airspeed:.1f} m/s is outside [{V_min:.1f}, {V_max:.1f}] m/s "
                              f"(1.3 x stall .. level flight at throttle {MAX_THROTTLE_FOR_VMAX})")

    # --- trim and linearisation -----------------------------------------------------------------
    tr = trim_jsbsim(fdm, airspeed, altitude_m=altitude_m, latitude_deg=latitude_deg, actuator_map=amap)
    pt = _Point(tr, altitude_m, latitude_deg, b, c, S, amap)
    base_rd = _evaluate(fdm, pt)
    C0 = _coefficients(base_rd, pt)
    C0_total = _coefficients(base_rd, pt, with_prop_moment=True)
    d_alpha = _central(fdm, pt, dalpha=_D_ANGLE)
    d_beta = _central(fdm, pt, dbeta=_D_ANGLE)
    d_p, d_q, d_r = (_central(fdm, pt, **{f"rate{k}": _D_RATE}) for k in range(3))
    d_de, d_da = _central(fdm, pt, du1=_D_ANGLE), _central(fdm, pt, du2=_D_ANGLE)
    has_rudder = limits["rudder"] > 0
    d_dr = _central(fdm, pt, du3=_D_ANGLE) if has_rudder else np.zeros(6)
    a_t, b_t = tr.alpha, tr.beta
    de_t, da_t, dr_t = tr.u[1], tr.u[2], tr.u[3]
    # drag polar over an α range about trim at the trim elevator
    a_fit = np.radians(np.arange(math.degrees(a_t) - 4.0, min(math.degrees(a_t) + 8.0, math.degrees(alpha_stall) - 2.0)
                                 + 1e-9, 0.5))
    polar = _lift_curve(fdm, pt, a_fit)
    CD_fit = np.polyfit(a_fit, polar[:, 1], 2)  # C_D2 α² + C_D1 α + C_D0
    C_D_alpha2, C_D_alpha = float(CD_fit[0]), float(CD_fit[1])
    cd_b = [_coefficients(_evaluate(fdm, pt, dbeta=s * math.radians(3.0)), pt)[1] for s in (1, -1)]
    C_D_beta2 = (cd_b[0] + cd_b[1] - 2 * C0[1]) / (2 * math.radians(3.0) ** 2)
    C_D_delta_e = float(d_de[1])
    C_D_0 = C0[1] - C_D_alpha * a_t - C_D_alpha2 * a_t**2 - C_D_beta2 * b_t**2 - C_D_delta_e * de_t
    lat = (C0[2] - d_beta[2] * b_t - d_da[2] * da_t - d_dr[2] * dr_t,
           C0_total[3] - d_beta[3] * b_t - d_da[3] * da_t - d_dr[3] * dr_t,
           C0_total[5] - d_beta[5] * b_t - d_da[5] * da_t - d_dr[5] * dr_t)
    aero = Aero(
        C_L_0=float(C0[0] - d_alpha[0] * a_t - d_de[0] * de_t), C_L_alpha=float(d_alpha[0]), C_L_q=float(d_q[0]),
        C_L_delta_e=float(d_de[0]),
        C_D_0=float(C_D_0), C_D_alpha=C_D_alpha, C_D_alpha2=C_D_alpha2, C_D_beta=0.0, C_D_beta2=float(C_D_beta2),
        C_D_q=float(d_q[1]), C_D_delta_e=C_D_delta_e, C_D_delta_e2=0.0, oswald_efficiency=0.0,
        C_m_0=float(C0_total[4] - d_alpha[4] * a_t - d_de[4] * de_t), C_m_alpha=float(d_alpha[4]),
        C_m_q=float(d_q[4]), C_m_delta_e=float(d_de[4]),
        C_Y_0=float(lat[0]), C_Y_beta=float(d_beta[2]), C_Y_p=float(d_p[2]), C_Y_r=float(d_r[2]),
        C_Y_delta_a=float(d_da[2]), C_Y_delta_r=float(d_dr[2]),
        C_l_0=float(lat[1]), C_l_beta=float(d_beta[3]), C_l_p=float(d_p[3]), C_l_r=float(d_r[3]),
        C_l_delta_a=float(d_da[3]), C_l_delta_r=float(d_dr[3]),
        C_n_0=float(lat[2]), C_n_beta=float(d_beta[5]), C_n_p=float(d_p[5]), C_n_r=float(d_r[5]),
        C_n_delta_a=float(d_da[5]), C_n_delta_r=float(d_dr[5]))

    # --- thrust ---------------------------------------------------------------------------------
    throttles = np.array([0.0, 0.2, 0.4, 0.6, 0.8, 1.0])
    speeds = np.linspace(V_min, max(V_max, airspeed) * 1.05, 6)
    T = _thrust_grid(fdm, pt, throttles, speeds)
    tt, VV = np.meshgrid(throttles, speeds, indexing="ij")
    A = _poly_design(tt, VV)
    y = T.ravel()
    # the trim point weighs as much as the whole grid: thrust at trim must be right
    T_trim = base_rd.force_prop_N[0]
    wts = np.ones(len(y))
    A = np.vstack([A, _poly_design([tr.u[0]], [airspeed]) * math.sqrt(len(y))])
    y = np.concatenate([y, [T_trim * math.sqrt(len(y))]])
    k = np.linalg.lstsq(A * np.concatenate([wts, [1.0]])[:, None], y, rcond=None)[0]
    k[0] += T_trim - float((_poly_design([tr.u[0]], [airspeed]) @ k)[0])  # exact at trim
    fit = (_poly_design(tt, VV) @ k).reshape(T.shape)
    thrust_rms = float(np.sqrt(np.mean((fit - T) ** 2)))
    thrust_max_err = float(np.max(np.abs(fit - T)))
    propulsion = Propulsion(model="polynomial", torque_on_roll=False,
                            **{name_: float(v) for name_, v in zip(POLYNOMIAL_THRUST_KEYS, k)})

    def poly(t, V):
        return float((_poly_design([t], [V]) @ k)[0])

    # --- envelope -------------------------------------------------------------------------------
    qS_c = 0.5 * rho * airspeed**2 * S
    drag_c = qS_c * C0[1]
    climb = RATE_MARGIN * (poly(1.0, airspeed) - drag_c) * airspeed / weight_N
    sink = RATE_MARGIN * (drag_c - poly(0.0, airspeed)) * airspeed / weight_N
    n_aero = qS_c * CL_max / weight_N
    tau_s, rate_deg_s, dyn_where = _fcs_dynamics(model)
    pt_tau = _throttle_time_constant(fdm, pt)
    actuators = Actuators(
        throttle_min=0.0, throttle_max=1.0, elevator_max_deg=round(limits["elevator"], 4),
        aileron_max_deg=round(limits["aileron"], 4), rudder_max_deg=round(limits["rudder"], 4),
        surface_rate_max_deg_s=rate_deg_s or DEFAULT_SURFACE_RATE_DEG_S, throttle_rate_max_per_s=5.0,
        surface_time_constant_s=tau_s or DEFAULT_SURFACE_TAU_S, throttle_time_constant_s=round(pt_tau, 3))
    envelope = Envelope(
        airspeed_min_m_s=round(V_min, 2), airspeed_max_m_s=round(V_max, 2), alpha_stall_deg=math.degrees(alpha_stall),
        bank_max_deg=BANK_MAX_DEG, load_factor_max=round(min(LOAD_FACTOR_LIMIT, n_aero), 3),
        climb_rate_max_m_s=round(max(climb, 0.1), 3), sink_rate_max_m_s=round(max(sink, 0.1), 3),
        body_rate_max_rad_s=BODY_RATE_MAX_RAD_S, cruise_airspeed_m_s=round(airspeed, 3))

    # --- what the TOML cannot express, with sizes ------------------------------------------------
    sizes = _unexpressed(fdm, pt, base_rd, C0, C0_total, aero, curve, alphas, alpha_stall, V_min, V_max, airspeed,
                         b, Jxy, Jyz, Jx, Jz)
    notes = "; ".join(s["text"] for s in sizes)
    lin = f"central differences about the trim (±1 deg in alpha, beta and each surface, ±{_D_RATE} in p^, q^, r^)"
    method = (
        f"Mass, inertia about the CG (body FRD; Jxz = -inertia/ixz-slugs_ft2, JSBSim's tensor element), reference "
        f"geometry (metrics/*) read from the loaded FDM. Surface map: each fcs/*-cmd-norm swept over [-1, 1], "
        f"fcs/*-pos-rad read; signs by a held manoeuvre (moment about the CG for +/- deflection); limits = the smaller "
        f"side of each range. Conversion point: level trim of JSBSim itself at {airspeed:.3f} m/s ({cruise_how}), "
        f"{altitude_m:g} m, standard atmosphere (rho {rho:.4f} kg/m3, g {g:.4f} m/s2). Derivatives: {lin} of "
        "JSBSim's aerodynamic force and moment about the CG (forces/fb*-aero-lbs, moments/*-aero-lbsft) with the "
        "accelerations held (forces/hold-down, so alpha-dot = beta-dot = 0), converted to lift/drag through alpha and "
        "body side force/moments; C_*_0 from the trim point itself, propeller moments included (so fwctl's trim there "
        "is JSBSim's). Drag: quadratic in alpha fitted over "
        f"[{math.degrees(a_fit[0]):.1f}, {math.degrees(a_fit[-1]):.1f}] deg, C_D_beta2 from beta = ±3 deg, C_D_0 "
        f"matched at trim. Thrust: polynomial in throttle and airspeed fitted to JSBSim's steady-state engine and "
        f"propeller (GetSteadyState) on a 6 x 6 grid, throttle 0..1 x {speeds[0]:.1f}..{speeds[-1]:.1f} m/s, exact at "
        f"trim (RMS {thrust_rms:.1f} N, max {thrust_max_err:.1f} N). Envelope: alpha_stall at JSBSim's C_L peak "
        f"({CL_max:.3f}); airspeed_min = {MIN_SPEED_OVER_STALL} x 1 g stall; airspeed_max = level flight at throttle "
        f"{MAX_THROTTLE_FOR_VMAX}; climb/sink = {RATE_MARGIN} x excess/deficit power of the thrust model at cruise "
        f"(full/idle throttle); load factor min({LOAD_FACTOR_LIMIT}, C_L max at cruise); bank {BANK_MAX_DEG} deg and "
        f"body rate {BODY_RATE_MAX_RAD_S} rad/s are defaults. Actuators: "
        + (f"FCS {dyn_where}" if dyn_where else
           f"the FCS has no surface lag or rate limit (JSBSim moves surfaces at once); fwctl defaults "
           f"{DEFAULT_SURFACE_TAU_S} s and {DEFAULT_SURFACE_RATE_DEG_S:g} deg/s")
        + "; throttle time constant = JSBSim's thrust response to a +0.1 throttle step at trim (63 %).")
    provenance = Provenance(
        source=f"JSBSim aircraft {model.spec} (file {_shown_path(model)}), JSBSim {version}, converted by fwctl "
               "aircraft from-jsbsim",
        url="https://github.com/JSBSim-Team/jsbsim", method=method, notes=notes, base_aircraft=model.spec)
    ac = Aircraft(
        name=name, description=f"{_description(model)} (JSBSim {model.name}), linearised about level trim at "
        f"{airspeed:.1f} m/s, {altitude_m:g} m",
        provenance=provenance,
        mass=MassProperties(mass_kg=mass, Jx_kg_m2=Jx, Jy_kg_m2=Jy, Jz_kg_m2=Jz, Jxz_kg_m2=Jxz),
        geometry=Geometry(wing_area_m2=S, span_m=b, chord_m=c),
        environment=Environment(rho_kg_m3=rho, gravity_m_s2=g), aero=aero, stall=Stall(enabled=False),
        propulsion=propulsion, actuators=actuators, envelope=envelope, actuator_map=ActuatorMaps(jsbsim=amap))
    header = (f"{ac.name}: generated from the JSBSim aircraft {model.spec} (JSBSim {version}) by\n"
              f"  fwctl aircraft from-jsbsim {model.name} -o {ac.name}.toml\n"
              f"conversion airspeed {airspeed:.3f} m/s ({cruise_how}), altitude {altitude_m:g} m.\n"
              "Regenerate rather than edit; [provenance] says how each number was obtained.")
    text = aircraft_to_toml(ac, header=header)
    ac = aircraft_from_dict(tomllib.loads(text), default_name=name)
    report = {
        "model": model.spec, "xml": str(model.xml), "jsbsim_version": version, "airspeed_m_s": airspeed,
        "altitude_m": altitude_m, "trim": tr.as_dict(),
        "mass": {"mass_kg": mass, "Jx_kg_m2": Jx, "Jy_kg_m2": Jy, "Jz_kg_m2": Jz, "Jxz_kg_m2": Jxz,
                 "Jxy_dropped_kg_m2": Jxy, "Jyz_dropped_kg_m2": Jyz, "cg_structural_in": cg_in,
                 "aero_rp_structural_in": rp_in},
        "actuator_map": {s.name: {"property": s.position_property, "commands": list(s.commands),
                                  "positions_deg": [math.degrees(p) for p in s.positions_rad],
                                  "nonlinearity_deg": s.nonlinearity_deg, "moment_per_rad_N_m": s.moment_per_rad}
                         for s in sweeps.values()},
        "stall": {"alpha_stall_deg": math.degrees(alpha_stall), "C_L_max": CL_max, "stall_speed_m_s": V_stall},
        "thrust_fit": {"rms_N": thrust_rms, "max_error_N": thrust_max_err, "throttles": throttles.tolist(),
                       "speeds_m_s": speeds.tolist(), "jsbsim_thrust_N": T.tolist()},
        "unexpressed": sizes,
    }
    return Conversion(aircraft=ac, toml=text, trim=tr, report=report)


def _shown_path(model: JSBSimModel) -> str:
    """The aircraft file relative to its JSBSim root (``aircraft/c172p/c172p.xml``) for a
    bundled model, the full path otherwise."""
    return str(model.xml.relative_to(model.root)) if model.spec == f"jsbsim:{model.name}" else str(model.xml)


def _description(model: JSBSimModel) -> str:
    try:
        el = ET.parse(model.xml).getroot().find("fileheader/description")
    except ET.ParseError:
        return model.name
    return " ".join((el.text or "").split()) if el is not None and el.text else model.name


def _unexpressed(fdm, pt: _Point, base_rd, C0, C0_total, aero: Aero, curve, alphas, alpha_stall, V_min, V_max, V_c,
                 b, Jxy, Jyz, Jx, Jz) -> list[dict]:
    """The effects JSBSim has and the TOML's structure cannot hold, each measured at the
    conversion point: a dict with ``name``, ``size`` (a number) and ``text``."""
    out = []
    tr = pt.trim
    CL_t = C0[0]
    # alpha-dot: the same state evaluated without hold-down at an alpha 2 deg off trim, where the
    # body acceleration (hence alpha-dot) is not zero; the difference is the alpha-dot term.
    held = _coefficients(_evaluate(fdm, pt, dalpha=math.radians(2.0)), pt)
    free_rd = _evaluate(fdm, pt, dalpha=math.radians(2.0), hold_down=False)
    free = _coefficients(free_rd, pt)
    adot_hat = free_rd.alphadot_rad_s * pt.chord_m / (2 * tr.airspeed_m_s)
    if abs(adot_hat) > 1e-9:
        CL_ad, Cm_ad = (free[0] - held[0]) / adot_hat, (free[4] - held[4]) / adot_hat
        ad5 = math.radians(5.0) * pt.chord_m / (2 * tr.airspeed_m_s)
        out.append({"name": "alpha_dot", "size": CL_ad * ad5 / CL_t,
                    "text": f"alpha-dot terms (JSBSim C_L_alphadot {CL_ad:.2f}, C_m_alphadot {Cm_ad:.2f} per "
                            f"alpha-dot c/2V) are left out: at alpha-dot = 5 deg/s they add {100 * CL_ad * ad5 / CL_t:.2f} "
                            f"% of the trim C_L and a pitching moment of {100 * Cm_ad / (aero.C_m_q or 1):.0f} % of the "
                            f"C_m_q term of a 5 deg/s pitch rate"})
    # thrust line and propeller moments: from idle to full throttle, folded in only at trim
    rd_full = _evaluate(fdm, pt, du=(1.0 - tr.u[0], 0, 0, 0), steady_engine=True)
    rd_idle = _evaluate(fdm, pt, du=(-tr.u[0], 0, 0, 0), steady_engine=True)
    cf, ci = _coefficients(rd_full, pt, with_prop_moment=True), _coefficients(rd_idle, pt, with_prop_moment=True)
    caf, cai = _coefficients(rd_full, pt), _coefficients(rd_idle, pt)
    dm_prop = (cf[4] - caf[4]) - (ci[4] - cai[4])
    dl_prop = (cf[3] - caf[3]) - (ci[3] - cai[3])
    dn_prop = (cf[5] - caf[5]) - (ci[5] - cai[5])
    out.append({"name": "propeller_moments", "size": dm_prop,
                "text": f"thrust-line offset and propeller torque: their moments are in C_m_0, C_l_0, C_n_0 at the trim "
                        f"throttle only; idle to full throttle changes them by C_m {dm_prop:+.4f} (= "
                        f"{math.degrees(abs(dm_prop / aero.C_m_delta_e)):.2f} deg elevator), C_l {dl_prop:+.4f} (= "
                        f"{math.degrees(abs(dl_prop / (aero.C_l_delta_a or 1))):.2f} deg aileron), C_n {dn_prop:+.4f}"})
    out.append({"name": "propwash", "size": (caf[0] - cai[0]) / CL_t,
                "text": f"propeller slipstream on the aerodynamics (throttle-dependent tables): idle to full throttle at "
                        f"the trim alpha changes C_L by {100 * (caf[0] - cai[0]) / CL_t:+.1f} % of trim C_L, C_m by "
                        f"{caf[4] - cai[4]:+.4f} (= {math.degrees(abs((caf[4] - cai[4]) / aero.C_m_delta_e)):.2f} deg "
                        "elevator); the TOML holds the trim-throttle values"})
    # tables: non-linearity of the lift and moment curves over the flyable range
    mask = (alphas >= tr.alpha - math.radians(4)) & (alphas <= alpha_stall - math.radians(2))
    lin_CL = aero.C_L_0 + aero.C_L_alpha * alphas[mask] + aero.C_L_delta_e * tr.u[1]
    lin_Cm_aero = C0[4] + aero.C_m_alpha * (alphas[mask] - tr.alpha)
    dCL = float(np.max(np.abs(curve[mask, 0] - lin_CL)))
    dCm = float(np.max(np.abs(curve[mask, 4] - lin_Cm_aero)))
    out.append({"name": "tables", "size": dCL / CL_t,
                "text": f"tables in alpha: the linear C_L departs from JSBSim's by up to {dCL:.3f} "
                        f"({100 * dCL / CL_t:.0f} % of trim C_L) and C_m by up to {dCm:.4f} (= "
                        f"{math.degrees(dCm / abs(aero.C_m_delta_e)):.1f} deg elevator) between alpha "
                        f"{math.degrees(tr.alpha) - 4:.1f} and {math.degrees(alpha_stall) - 2:.1f} deg; the stall itself is "
                        "not modelled (stall disabled; the envelope's alpha_stall_deg is JSBSim's lift peak)"})
    # airspeed dependence (Mach, Reynolds number, induced dynamic pressure) at the trim alpha
    cl_v = [_coefficients(_evaluate(fdm, pt, airspeed=V), pt)[0] for V in (V_min, V_max)]
    mach = fdm["velocities/mach"]
    out.append({"name": "airspeed_dependence", "size": (max(cl_v) - min(cl_v)) / CL_t,
                "text": f"Mach / Reynolds / airspeed terms: at the trim alpha and inputs C_L is {cl_v[0]:.4f} at "
                        f"{V_min:.1f} m/s and {cl_v[1]:.4f} at {V_max:.1f} m/s against {CL_t:.4f} at cruise "
                        f"(Mach {mach:.3f} at {V_max:.1f} m/s)"})
    # ground effect
    h_low = 0.25 * b
    try:
        ge = _coefficients(_evaluate(fdm, pt, altitude_m=h_low), pt)[0]
        out.append({"name": "ground_effect", "size": (ge - CL_t) / CL_t,
                    "text": f"ground effect: at {h_low:.1f} m above the ground (a quarter span) C_L is "
                            f"{100 * (ge - CL_t) / CL_t:+.1f} % of its value at the conversion altitude; not modelled"})
    except FwctlError:
        pass
    fdm_alt_rho = []
    for dh in (0.0, 100.0):
        _evaluate(fdm, pt, altitude_m=pt.altitude_m + dh)
        fdm_alt_rho.append(fdm["atmosphere/rho-slugs_ft3"])
    out.append({"name": "atmosphere", "size": (fdm_alt_rho[1] - fdm_alt_rho[0]) / fdm_alt_rho[0],
                "text": f"constant air density and gravity: JSBSim's standard atmosphere changes rho by "
                        f"{100 * (fdm_alt_rho[1] - fdm_alt_rho[0]) / fdm_alt_rho[0]:+.2f} % per 100 m climb"})
    if abs(Jxy) > 1e-9 or abs(Jyz) > 1e-9:
        out.append({"name": "products_of_inertia", "size": max(abs(Jxy) / Jx, abs(Jyz) / Jz),
                    "text": f"products of inertia Jxy {Jxy:.3g} and Jyz {Jyz:.3g} kg m2 (asymmetric point masses) "
                            "are dropped"})
    _evaluate(fdm, pt, steady_engine=True)  # leave the FDM at the trim
    return out
