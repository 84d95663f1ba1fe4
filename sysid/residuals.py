"""What a fitted model leaves in its residuals: how coloured they are, and which structure the
model is missing.

Equation-error residuals e = measured − fitted coefficient (one series per group: C_L, C_D, C_Y,
C_l, C_m, C_n; dimensionless) are never white on a real flight (sensor dynamics, turbulence), so
whiteness alone says little; what matters is whether something the model does not contain
explains them. :func:`residual_report` therefore gives, per group:

* the residual's **correlation time** (s): the first lag at which its autocorrelation falls below
  1/e (one sample for white noise); the standard errors are already corrected for it
  (:func:`sysid.regression.residual_autocorrelation_covariance`);
* its **structure**: the share of the residual's variance that each candidate term the group's
  model lacks explains on its own (the squared correlation of the residual with the candidate,
  both without their per-segment means). Candidates (:data:`CANDIDATES`): throttle (propulsive
  forces and moments: thrust line off the CG, propeller torque, slipstream), α̇ (downwash lag),
  α² and β² (non-linearity), α·β (coupling), the airspeed (Reynolds, Mach, slipstream).

A group is flagged (:attr:`GroupResiduals.flags`) when a candidate explains at least
:data:`STRUCTURE_SHARE` of a residual that is itself not negligible (at least
:data:`RESIDUAL_SHARE` of the measured variance, i.e. R² ≤ 1 − that): the model of that group is
too simple there, and the warning names the term.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sysid.data import IdentificationData
from sysid.regression import TimeBand

STRUCTURE_SHARE = 0.30
"""A candidate that explains this share of the residual's variance is structure the model lacks.
Set above what light turbulence alone produces on a model of the right structure: the α error a
gust makes (the wind estimate has only the mean wind) correlates with α̇ and α·β, by up to 24 %
of the C_L residual's variance on fwctl's own 60 s transient identification flight
(tests/sysid/test_domain_priors.py)."""

RESIDUAL_SHARE = 0.02
"""A residual below this share of the measured coefficient's variance is not worth explaining."""


def _alpha_dot(d: IdentificationData, regs: dict) -> np.ndarray:
    """dα/dt (rad/s), central differences within each segment."""
    out = np.zeros(len(d))
    for k in np.unique(d.segment):
        i = np.flatnonzero(d.segment == k)
        if len(i) >= 3:
            out[i] = np.gradient(d.alpha[i], d.t_s[i])
    return out


CANDIDATES: dict[str, tuple[Callable[[IdentificationData, dict], np.ndarray], str]] = {
    "throttle": (lambda d, r: d.inputs[:, 0], "propulsive forces and moments (thrust line off the CG, propeller "
                                              "torque, slipstream)"),
    "alpha_dot": (_alpha_dot, "alpha-dot (downwash lag) terms"),
    "alpha^2": (lambda d, r: d.alpha**2, "a non-linear dependence on alpha (stall onset)"),
    "beta^2": (lambda d, r: d.beta**2, "a non-linear dependence on sideslip"),
    "alpha*beta": (lambda d, r: d.alpha * d.beta, "alpha-beta coupling"),
    "airspeed": (lambda d, r: d.airspeed, "an airspeed dependence (Reynolds number, Mach, slipstream)"),
}
"""Candidate terms: name -> (series from the data and regressors, what its presence suggests)."""

GROUP_CANDIDATES: dict[str, tuple[str, ...]] = {
    "C_L": ("throttle", "alpha_dot", "alpha^2", "beta^2", "airspeed"),
    "C_D": ("throttle", "beta^2", "airspeed"),
    "C_Y": ("throttle", "alpha*beta", "airspeed"),
    "C_l": ("throttle", "alpha*beta", "airspeed"),
    "C_m": ("throttle", "alpha_dot", "alpha^2", "beta^2", "airspeed"),
    "C_n": ("throttle", "alpha*beta", "airspeed"),
}
"""The candidates tried for each group: terms its model (sysid.regression.GROUP_REGRESSORS) lacks."""


@dataclass(frozen=True)
class GroupResiduals:
    """One group's residual: its RMS, its share of the measured variance (1 − R²), its correlation
    time (s), the variance share each candidate explains, and the flagged candidates."""

    group: str
    rms: float
    unexplained_share: float
    correlation_time_s: float
    shares: dict[str, float]
    flags: tuple[str, ...]

    def warning(self) -> str | None:
        """The one-line warning of a flagged group, or None."""
        if not self.flags:
            return None
        parts = [f"{c} ({100 * self.shares[c]:.0f} % of its variance)" for c in self.flags]
        hints = "; ".join(CANDIDATES[c][1] for c in self.flags)
        return (f"{self.group}: the model is too simple here: its residual ({100 * self.unexplained_share:.0f} % of "
                f"the measured variance) follows {', '.join(parts)}: it lacks {hints}")

    def as_dict(self) -> dict:
        return {"rms": self.rms, "unexplained_share": self.unexplained_share,
                "correlation_time_s": self.correlation_time_s, "shares": dict(self.shares), "flags": list(self.flags)}


def _demeaned(x: np.ndarray, segment: np.ndarray) -> np.ndarray:
    out = np.asarray(x, dtype=float).copy()
    for k in np.unique(segment):
        m = segment == k
        out[m] -= out[m].mean()
    return out


def correlation_time_s(e: np.ndarray, rate_hz: float) -> float:
    """The first lag (s) at which the autocorrelation of ``e`` falls below 1/e (NaN when never)."""
    e = np.asarray(e, dtype=float) - np.mean(e)
    n = len(e)
    if n < 4 or not np.any(e):
        return math.nan
    nfft = 1 << int(math.ceil(math.log2(2 * n)))
    f = np.fft.rfft(e, nfft)
    acf = np.fft.irfft(f * np.conj(f), nfft)[:n]
    acf = acf / acf[0]
    below = np.flatnonzero(acf < math.exp(-1.0))
    return float(below[0] / rate_hz) if below.size else math.nan


def explained_share(e: np.ndarray, c: np.ndarray) -> float:
    """The share of the variance of ``e`` that ``c`` explains alone (squared correlation; both
    already without their means)."""
    ee, cc = float(e @ e), float(c @ c)
    if ee <= 0 or cc <= 0:
        return 0.0
    return float((e @ c) ** 2 / (ee * cc))


def group_residuals(group: str, residual: np.ndarray, measured: np.ndarray, data: IdentificationData,
                    regressors: dict, highpass_hz: float = 0.0) -> GroupResiduals:
    """:class:`GroupResiduals` of one group's residual series (time domain, one value per sample),
    in the band above ``highpass_hz`` (Hz; 0: the whole band without per-segment means)."""
    if highpass_hz > 0:
        band = TimeBand(data.segment, data.rate_hz, highpass_hz)

        def prep(x):
            return band.filter(np.asarray(x, dtype=float))
    else:
        def prep(x):
            return _demeaned(x, data.segment)
    e = prep(residual)
    y = prep(measured)
    vy = float(y @ y)
    unexplained = float(e @ e) / vy if vy > 0 else math.nan
    shares = {}
    for name in GROUP_CANDIDATES[group]:
        c = prep(CANDIDATES[name][0](data, regressors))
        shares[name] = explained_share(e, c) if np.all(np.isfinite(c)) else 0.0
    flags = ()
    if math.isfinite(unexplained) and unexplained >= RESIDUAL_SHARE:
        flags = tuple(sorted((n for n, s in shares.items() if s >= STRUCTURE_SHARE), key=lambda n: -shares[n]))
    return GroupResiduals(group, float(np.sqrt(np.mean(e**2))), unexplained,
                          correlation_time_s(e, data.rate_hz), shares, flags)


def residual_report(fits: dict, data: IdentificationData, regressors: dict,
                    highpass_hz: float = 0.0) -> dict[str, GroupResiduals]:
    """:func:`group_residuals` of every fitted group (``fits``: group -> GroupFit) in the band
    above ``highpass_hz``."""
    return {g: group_residuals(g, f.residual, f.measured, data, regressors, highpass_hz) for g, f in fits.items()
            if g in GROUP_CANDIDATES and len(f.residual) == len(data)}
