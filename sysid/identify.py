"""Top-level identification: :func:`identify` (log or sim MCAP + base aircraft → new aircraft).

Steps: :func:`sysid.data.load_identification_data` (segments, alignment, biases, air data),
:func:`sysid.regression.equation_error` (measured coefficients, least squares, identifiability),
:func:`sysid.residuals.residual_report` (what each group's residual says the model lacks),
optionally :func:`sysid.output_error.refine`, then a new :class:`fwctl.aircraft.Aircraft` made
with ``with_aero`` from the identified coefficients (the others kept from the base file) and a
provenance naming the log, the segments, R² per group and the method.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

from fwctl.aircraft import Aircraft, Provenance
from sysid.checks import DECISIVE, R2_MIN, aircraft_problems, coefficient_problem
from sysid.data import IdentificationData, concatenate, load_identification_data
from sysid.regression import GROUPS, GroupFit, MeasuredCoefficients, equation_error, excitation_report
from sysid.residuals import residual_report
from sysid.verdict import Assessment, assessment, coefficient_verdict

COARSE_RATE_HZ = 20.0


@dataclass(frozen=True)
class SysidOptions:
    """Options of :func:`identify` (times in s from the log start, lever arm body FRD in m)."""

    t_from_s: float | None = None
    t_to_s: float | None = None
    imu_lever_arm_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    output_error: bool = False
    domain: str = "auto"
    highpass_hz: float = 0.3
    cutoff_hz: float = 5.0
    estimate_biases: bool = True
    velocity_fusion_hz: float = 0.1
    significance: float = 2.0
    name: str | None = None
    fixed: tuple[tuple[str, float], ...] = ()
    """Coefficients held at a value, not estimated (``--fix C_Y_p=0``)."""
    prior_scale: float = 0.5
    """σ of the base values as priors, relative (at least :data:`sysid.regression.PRIOR_STD_FLOOR`)."""


@dataclass
class TableRow:
    name: str
    group: str
    base: float
    estimate: float
    low_2sigma: float
    high_2sigma: float
    identified: bool
    reason: str
    data_share: float = 1.0
    verdict: str = ""
    verdict_reason: str = ""
    prior_contradicted: bool = False

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


@dataclass
class SysidResult:
    aircraft: Aircraft
    table: list[TableRow]
    warnings: list[str]
    fits: dict[str, GroupFit]
    data: IdentificationData
    measured: MeasuredCoefficients
    excitation: dict
    info: dict = field(default_factory=dict)
    assessment: Assessment | None = None
    problems: list[str] = field(default_factory=list)
    """Why the identified aircraft is not physical (:func:`sysid.checks.aircraft_problems`); empty
    when it trims and its fast modes are stable."""

    def row(self, name: str) -> TableRow:
        for r in self.table:
            if r.name == name:
                return r
        raise KeyError(name)

    def as_dict(self) -> dict:
        return {"aircraft": self.aircraft.name, "source": self.data.source,
                "segments_s": [list(s) for s in self.data.segments_s], "rate_hz": self.data.rate_hz,
                "samples": len(self.data), "method": self.aircraft.provenance.method,
                "r_squared": {g: _finite(f.r_squared) for g, f in self.fits.items()},
                "condition_number": {g: _finite(f.condition_number) for g, f in self.fits.items()},
                "coefficients": [r.as_dict() for r in self.table], "excitation": self.excitation,
                "warnings": list(self.warnings), "problems": list(self.problems),
                "trustworthy": self.assessment.trustworthy if self.assessment else None,
                "verdict": self.assessment.headline if self.assessment else None,
                **{k: v for k, v in self.info.items() if k != "lines_hz"}}


def _finite(v):
    return v if isinstance(v, (int, float)) and math.isfinite(v) else None


def _coarseness_warnings(data: IdentificationData, exc: dict, base: Aircraft) -> list[str]:
    out = []
    if data.rate_hz < COARSE_RATE_HZ:
        out.append(f"coarse: data at {data.rate_hz:.1f} Hz (telemetry rate) cannot resolve angular accelerations "
                   f"or the fast modes (roll subsidence, short period): moment coefficients are rough at best")
    for k, floor_deg in (("alpha", 1.0), ("beta", 1.0)):
        if math.degrees(exc[k]["std"]) < floor_deg:
            out.append(f"coarse: little excitation in {k} (std {math.degrees(exc[k]['std']):.2f} deg); fly "
                       "doublets, 3-2-1-1 or multisines for identifiable derivatives")
    for k in ("p", "q", "r"):
        if exc[k]["std"] < math.radians(2.0):
            out.append(f"coarse: little excitation in the body rate {k} (std {math.degrees(exc[k]['std']):.2f} deg/s)")
    if exc["alpha"]["max"] > 0.8 * base.alpha_stall_rad:
        out.append("alpha came within 80 % of the stall angle: the linear model does not hold there and the "
                   "stall terms are not identified")
    return out


def identify(log_path_or_data, base_aircraft: Aircraft, options: SysidOptions | None = None) -> SysidResult:
    """Identify aerodynamic coefficients (module docstring); raises LogError/ArtifactError on bad input.

    ``log_path_or_data``: a log or sim MCAP path, loaded data, or a list of them (one campaign:
    e.g. the same manoeuvres flown at several trim airspeeds; every flight's segments are kept as
    segments of their own, :func:`sysid.data.concatenate`)."""
    opt = options or SysidOptions()
    sources = list(log_path_or_data) if isinstance(log_path_or_data, (list, tuple)) else [log_path_or_data]
    data = concatenate([load_identification_data(s, base_aircraft, t_from_s=opt.t_from_s, t_to_s=opt.t_to_s,
                                                 imu_lever_arm_m=opt.imu_lever_arm_m, cutoff_hz=opt.cutoff_hz,
                                                 estimate_biases=opt.estimate_biases,
                                                 fusion_hz=opt.velocity_fusion_hz)
                        for s in sources])
    fits, meas, info = equation_error(data, base_aircraft, significance=opt.significance, domain=opt.domain,
                                       highpass_hz=opt.highpass_hz, fixed_values=_fixed(opt, base_aircraft),
                                       prior_scale=opt.prior_scale)
    exc = excitation_report(data)
    warnings = list(data.warnings) + _coarseness_warnings(data, exc, base_aircraft)
    problems = _refuse_unphysical(fits)
    # the residuals in the band the slopes were fitted in (the frequency domain: above the default high-pass)
    residuals = residual_report(fits, data, meas.regressors, info.get("highpass_hz") or opt.highpass_hz)
    info["residuals"] = {g: r.as_dict() for g, r in residuals.items()}
    warnings += [w for w in (r.warning() for r in residuals.values()) if w]
    estimates: dict[str, float] = {}
    table: list[TableRow] = []
    user_fixed = dict(opt.fixed)
    for g in GROUPS:
        for p in fits[g].parameters:
            lo, hi = p.interval_2sigma if p.std > 0 else (math.nan, math.nan)
            verdict, why = coefficient_verdict(in_fit=p.in_fit, std=p.std, data_share=p.data_share,
                                               estimate=p.estimate, group_r2=fits[g].r_squared,
                                               fixed_by_user=p.name in user_fixed)
            table.append(TableRow(p.name, g, p.base, p.estimate, lo, hi, p.identified, p.reason, p.data_share,
                                  verdict, why, p.prior_contradicted))
            estimates[p.name] = p.estimate
            if p.prior_contradicted:
                warnings.append(f"{p.name}: the prior {p.base:g} is contradicted by the data "
                                f"({p.data_estimate:.4g} ± {2 * p.data_std:.2g} (2σ) from the data alone)")
            if not p.identified and p.name not in user_fixed:
                warnings.append(f"{p.name} not determined by the data ({p.reason}); estimate {p.estimate:.4g}")
    if info["domain"] == "frequency" and info.get("periods"):
        how = (f"frequency-domain slopes at the excited input lines, bias-compensated over "
               f"{info['periods']} periods of {info['period_s']:g} s, jackknife standard errors")
    elif info["domain"] == "frequency":
        how = "frequency-domain slopes at the excited input lines, Newey-West standard errors"
    elif info.get("highpass_hz"):
        how = (f"time-domain least squares on the series above {info['highpass_hz']:g} Hz (intercepts from the "
               "means), standard errors corrected for coloured residuals")
    else:
        how = "time-domain least squares, standard errors corrected for coloured residuals"
    if not info.get("periods"):
        warnings.append(
            "no repeated excitation periods (fewer than 4): the slopes are plain least squares, which "
            "noise in alpha/beta (gusts the wind estimate does not contain, e.g. the vertical wind PX4 "
            "never estimates) biases toward zero; the 2-sigma intervals do not include that bias. Fly "
            "at least 4 periods of the periodic multisine (fwctl sim --excite multisine, >= 2 min) for "
            "the bias-compensated estimator")
    method = f"equation error, {how}; {len(data)} samples at {data.rate_hz:.1f} Hz"
    if opt.output_error:
        from sysid.output_error import refine

        free = [r.name for r in table if r.identified and r.name.startswith(("C_l_", "C_m_", "C_n_"))]
        oe = refine(data, base_aircraft.with_aero(**estimates), free)
        info["output_error"] = {"rms_before_rad_s": _finite(oe.rms_before), "rms_after_rad_s": _finite(oe.rms_after),
                                "windows": oe.windows, "accepted": oe.accepted}
        warnings.append(oe.message)
        if oe.accepted:
            for r in table:
                if r.name in free:
                    problem = coefficient_problem(r.name, oe.coefficients[r.name], r.base)
                    if problem:  # the equation-error estimate stays
                        warnings.append(f"{r.name}: the output-error value {oe.coefficients[r.name]:g} is refused "
                                        f"({problem})")
                        continue
                    r.estimate = oe.coefficients[r.name]
                    estimates[r.name] = r.estimate
            method += "; output-error refinement of the moment coefficients (body-rate replay)"
    src = str(data.source)
    names = ", ".join(Path(p).name for p in src.split(" + "))
    prov = Provenance(
        source=f"fwctl sysid of {names} with base aircraft {base_aircraft.name}",
        notes=" ".join(warnings)[:2000], method=method, base_aircraft=base_aircraft.name, source_log=src,
        segments_s=tuple((round(a, 3), round(b, 3)) for a, b in data.segments_s),
        r_squared={g: round(f.r_squared, 6) for g, f in fits.items() if math.isfinite(f.r_squared)})
    ac = base_aircraft.with_aero(**estimates)
    ac = dataclasses.replace(ac, provenance=prov, name=opt.name or f"{base_aircraft.name}_sysid",
                             description=f"{base_aircraft.description} — re-identified from {names}")
    return SysidResult(aircraft=ac, table=table, warnings=warnings, fits=fits, data=data, measured=meas,
                       excitation=exc, info=info, problems=problems + aircraft_problems(ac),
                       assessment=assessment(table, {g: f.r_squared for g, f in fits.items()}))


def _fixed(opt: SysidOptions, base: Aircraft) -> dict[str, float]:
    """The ``fixed`` option as a name -> value map; unknown names are refused."""
    from fwctl.aircraft import AERO_COEFFICIENTS
    from fwctl.errors import ConfigError

    out = {}
    for name, value in opt.fixed:
        if name not in AERO_COEFFICIENTS:
            raise ConfigError(f"--fix {name}: not an aerodynamic coefficient of the model")
        out[name] = float(value)
    return out


def _refuse_unphysical(fits: dict[str, GroupFit]) -> list[str]:
    """Coefficients a fit may not claim are not identified (kept from the base, with the reason):
    every one of a group whose fit is worse than a constant (R² < R2_MIN), and any whose sign or
    magnitude is not physical (:func:`sysid.checks.coefficient_problem`). Returns the failed fits:
    data the model does not describe at all (a problem of the identification as a whole)."""
    failed = []
    for g, fit in fits.items():
        bad_fit = not (math.isfinite(fit.r_squared) and fit.r_squared >= R2_MIN)
        if bad_fit:
            failed.append(f"the {g} fit is worse than a constant (R² {fit.r_squared:.3g}): the data do not "
                          f"follow the model (an unexcited axis, or corrupted or misaligned data)")
        for p in fit.parameters:
            if not p.identified:
                continue
            problem = (f"the {g} fit explains nothing (R² {fit.r_squared:.3g} < {R2_MIN:g})" if bad_fit
                       else coefficient_problem(p.name, p.estimate, p.base))
            if problem and not bad_fit and p.name in DECISIVE and "sign" in problem and abs(p.estimate) > 2 * p.std:
                failed.append(f"{p.name} = {p.estimate:.4g} ± {2 * p.std:.2g} (2σ): {problem}")
            if problem:
                p.identified, p.reason = False, f"refused: {p.estimate:.4g} fails the physical checks: {problem}"
                p.estimate = p.base
    return failed
