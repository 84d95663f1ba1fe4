"""Equation-error identification: measured aerodynamic coefficients and least squares.

Measured coefficients (body FRD, SI) from :class:`sysid.data.IdentificationData` and a base
aircraft (mass, inertia, geometry and thrust model are taken from the base file):

* aerodynamic force f_A = m f_CG − [T(δt, V_a), 0, 0] with T from the base propulsion model
  (:func:`fwctl.model.dynamics.propulsion_expr`, at the logged air density);
  C_X = f_Ax / (q̄ S), C_Y = f_Ay / (q̄ S), C_Z = f_Az / (q̄ S), q̄ = ½ ρ V_a²;
  C_L = C_X sin α − C_Z cos α, C_D = −C_X cos α − C_Z sin α;
* aerodynamic moment m_A = J ω̇ + ω × J ω + [Q_prop, 0, 0];
  C_l = m_Ax / (q̄ S b), C_m = m_Ay / (q̄ S c), C_n = m_Az / (q̄ S b).

Each coefficient group is regressed on its Beard & McLain regressors (normalised rates
p̂ = b p / 2V_a, q̂ = c q / 2V_a, r̂ = b r / 2V_a) by ordinary least squares. Drag comes after
the lift: the angle of attack is reconstructed from the measured lift and the identified lift
model, α̂ = (C_L − C_L_q q̂ − C_L_δe δe − C_L_0) / C_L_α (the accelerometer senses the turbulent α
that the mean-wind α misses, whose error would otherwise resolve lift into drag and bias C_D_0 by
k C_L_α² var(α error) through the polar), C_X, C_Z are resolved with α̂, the polar
(``oswald_efficiency`` > 0 in the base file) removes k (C_L − C_L_q q̂ − C_L_δe δe)², and the
lift's covariance is propagated into the drag's (refits along its principal axes); α², β², δe²
terms are added where the base file has them.

Identifiability: a regressor whose standard deviation over the data is below a floor (α, β
0.2°, normalised rates 2·10⁻⁴, surfaces 0.1°; throttle is not a regressor), the rudder when the
log has no rudder output, and any parameter whose estimate is not significant (2σ ≥ |θ|, i.e.
huge relative standard error) are NOT fitted: they are kept from the base file (their
contribution is subtracted from the measured coefficient) and reported with the reason.

Frequency domain (``domain="auto"`` with multisine lines): the slopes are fitted at the lines of
the inputs that drive each group. When the excitation repeats (a common fundamental of the
lines, at least 4 whole periods) every period is one window; the turbulence that the mean-wind
estimate leaves in α and β is then an errors-in-variables problem, and the least squares on the
period-averaged spectra is bias-compensated with the window-to-window covariance of the
regressors and the output (consistent without knowing the turbulent wind), lines weighted by
their error variance, standard errors by a leave-one-period-out jackknife (of the intercept too,
when that is the larger: the slow part of the turbulence moves the mean of a whole flight).

Standard errors (time domain): the residuals of flight data are coloured (turbulence, smoothing), so the
plain σ² (XᵀX)⁻¹ understates the uncertainty; the reported covariance is the
heteroscedasticity-and-autocorrelation-consistent (Newey–West, Bartlett window) form
(XᵀX)⁻¹ [Σ_l w_l Σ_i e_i e_{i+l} x_i x_{i+l}ᵀ] (XᵀX)⁻¹ with lags up to ``max_lag_s`` —
Morelli's correction for coloured residuals. The plain σ² (XᵀX)⁻¹ is kept as ``cov_white``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from fwctl.aircraft import PARAM_NAMES, Aircraft
from fwctl.model.dynamics import ParamSymbols, propulsion_expr
from sysid.data import IdentificationData

GROUPS = ("C_L", "C_D", "C_Y", "C_l", "C_m", "C_n")

# regressor name -> (coefficient name suffix); the intercept is "_0"
GROUP_REGRESSORS: dict[str, tuple[str, ...]] = {
    "C_L": ("1", "alpha", "q", "delta_e"),
    "C_D": ("1", "alpha", "q", "delta_e"),
    "C_Y": ("1", "beta", "p", "r", "delta_a", "delta_r"),
    "C_l": ("1", "beta", "p", "r", "delta_a", "delta_r"),
    "C_m": ("1", "alpha", "q", "delta_e"),
    "C_n": ("1", "beta", "p", "r", "delta_a", "delta_r"),
}
_SUFFIX = {"1": "0", "alpha": "alpha", "beta": "beta", "p": "p", "q": "q", "r": "r", "delta_e": "delta_e",
           "delta_a": "delta_a", "delta_r": "delta_r", "alpha2": "alpha2", "beta2": "beta2",
           "delta_e2": "delta_e2"}
# input columns (0 δt, 1 δe, 2 δa, 3 δr) whose excitation lines drive each group
GROUP_CHANNELS: dict[str, tuple[int, ...]] = {"C_L": (1,), "C_m": (1,), "C_D": (0, 1), "C_Y": (2, 3),
                                              "C_l": (2, 3), "C_n": (2, 3)}
# minimum standard deviation of a regressor for its coefficient to be identifiable
REGRESSOR_STD_FLOOR = {"alpha": math.radians(0.2), "beta": math.radians(0.2), "p": 2e-4, "q": 2e-4,
                       "r": 2e-4, "delta_e": math.radians(0.1), "delta_a": math.radians(0.1),
                       "delta_r": math.radians(0.1), "alpha2": math.radians(0.2) ** 2,
                       "beta2": math.radians(0.2) ** 2, "delta_e2": math.radians(0.1) ** 2}
UNITS = {"alpha": "rad", "beta": "rad", "p": "rad/s", "q": "rad/s", "r": "rad/s", "delta_e": "rad",
         "delta_a": "rad", "delta_r": "rad", "delta_t": "1", "airspeed": "m/s"}


def coefficient_name(group: str, regressor: str) -> str:
    return f"{group}_{_SUFFIX[regressor]}"


@functools.lru_cache(maxsize=None)
def _thrust_function() -> ca.Function:
    dt, va, rho = ca.SX.sym("dt"), ca.SX.sym("va"), ca.SX.sym("rho")
    p = ca.SX.sym("params", len(PARAM_NAMES))
    i = PARAM_NAMES.index("rho_kg_m3")
    p2 = ca.vertcat(p[:i], rho, p[i + 1:])
    thrust, torque = propulsion_expr(dt, va, ParamSymbols(p2))
    return ca.Function("sysid_thrust", [dt, va, rho, p], [thrust, torque],
                       ["delta_t", "airspeed", "rho", "params"], ["thrust", "torque"])


def thrust_and_torque(aircraft: Aircraft, delta_t: np.ndarray, airspeed: np.ndarray,
                      rho: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Thrust (N, body x) and propeller torque (N m) of the base propulsion model, per sample."""
    n = len(delta_t)
    f = _thrust_function().map(n)
    out = f(delta_t=np.asarray(delta_t)[None, :], airspeed=np.asarray(airspeed)[None, :],
            rho=np.asarray(rho)[None, :], params=aircraft.param_vector())
    return np.asarray(out["thrust"]).ravel(), np.asarray(out["torque"]).ravel()


@dataclass
class MeasuredCoefficients:
    """Measured coefficients (n,) per group and the regressors (n,) by name."""

    values: dict[str, np.ndarray]
    regressors: dict[str, np.ndarray]
    qbar: np.ndarray
    thrust: np.ndarray
    body_force: tuple[np.ndarray, np.ndarray] = (np.zeros(0), np.zeros(0))  # (C_X, C_Z)


def measured_coefficients(data: IdentificationData, aircraft: Aircraft) -> MeasuredCoefficients:
    """C_L, C_D, C_Y, C_l, C_m, C_n from the data (module docstring)."""
    g = aircraft.geometry
    m = aircraft.mass.mass_kg
    J = aircraft.mass.inertia
    va = np.maximum(data.airspeed, 1.0)
    qbar = 0.5 * data.rho * va**2
    T, Q = thrust_and_torque(aircraft, np.clip(data.inputs[:, 0], 0.0, 1.0), va, data.rho)
    fa = m * data.specific_force
    fa[:, 0] -= T
    qs = qbar * g.wing_area_m2
    cx, cy, cz = fa[:, 0] / qs, fa[:, 1] / qs, fa[:, 2] / qs
    sa, ca_ = np.sin(data.alpha), np.cos(data.alpha)
    w = data.rates
    mom = data.omega_dot @ J.T + np.cross(w, w @ J.T)
    mom[:, 0] += Q
    values = {
        "C_L": cx * sa - cz * ca_,
        "C_D": -cx * ca_ - cz * sa,
        "C_Y": cy,
        "C_l": mom[:, 0] / (qs * g.span_m),
        "C_m": mom[:, 1] / (qs * g.chord_m),
        "C_n": mom[:, 2] / (qs * g.span_m),
    }
    de = data.inputs[:, 1]
    regs = {
        "1": np.ones(len(va)),
        "alpha": data.alpha, "beta": data.beta,
        "p": g.span_m * w[:, 0] / (2 * va), "q": g.chord_m * w[:, 1] / (2 * va), "r": g.span_m * w[:, 2] / (2 * va),
        "delta_e": de, "delta_a": data.inputs[:, 2], "delta_r": data.inputs[:, 3],
        "alpha2": data.alpha**2, "beta2": data.beta**2, "delta_e2": de**2,
    }
    return MeasuredCoefficients(values=values, regressors=regs, qbar=qbar, thrust=T, body_force=(cx, cz))


@dataclass
class ParameterEstimate:
    """One coefficient: base (prior) value, estimate, σ, whether the data determine it, reason.

    ``data_share`` is the data's share of the information on the estimate, 1 − (C_post P⁻¹)_ii
    (1: the data alone, 0: the prior alone); ``identified`` means ``data_share`` ≥
    :data:`DATA_SHARE_IDENTIFIED`. ``in_fit``: estimated (from data and prior) rather than fixed
    (by the user, or for want of excitation: then estimate = prior). ``prior_contradicted``: the
    data alone exclude the prior value at 2σ (``data_estimate`` ± 2 ``data_std``)."""

    name: str
    regressor: str
    base: float
    estimate: float
    std: float
    identified: bool
    reason: str = ""
    data_share: float = 1.0
    in_fit: bool = True
    prior_std: float = math.inf
    data_estimate: float = math.nan
    data_std: float = math.nan
    prior_contradicted: bool = False

    @property
    def interval_2sigma(self) -> tuple[float, float]:
        return (self.estimate - 2 * self.std, self.estimate + 2 * self.std)


DATA_SHARE_IDENTIFIED = 0.5
DEFAULT_PRIOR_SCALE = 0.5
"""Prior standard deviation of a coefficient: this fraction of its base value, at least
:data:`PRIOR_STD_FLOOR` (the base file's coefficients are rough priors, not knowledge)."""
PRIOR_STD_FLOOR = {"1": 0.02, "alpha": 0.3, "beta": 0.05, "p": 0.05, "q": 2.0, "r": 0.05, "delta_e": 0.05,
                   "delta_a": 0.02, "delta_r": 0.02, "alpha2": 0.3, "beta2": 0.1, "delta_e2": 0.1}


def prior_std(regressor: str, base_value: float, scale: float = DEFAULT_PRIOR_SCALE) -> float:
    """σ of the prior pseudo-measurement of a coefficient (:data:`DEFAULT_PRIOR_SCALE`)."""
    return max(scale * abs(base_value), PRIOR_STD_FLOOR[regressor])


def fuse_with_prior(theta_d: np.ndarray, cov_d: np.ndarray, theta0: np.ndarray, sigma0: np.ndarray):
    """The data estimate (θ_d, C_d) and independent Gaussian priors (θ₀, σ₀) combined as one
    weighted least-squares problem with the priors as pseudo-measurements:
    C = (C_d⁻¹ + P⁻¹)⁻¹, θ = C (C_d⁻¹ θ_d + P⁻¹ θ₀), P = diag σ₀². C_d may be singular (a
    direction the data do not see: its information is 0, and the prior alone holds it).
    Returns (θ, C, data share per parameter 1 − (C P⁻¹)_ii)."""
    cd = 0.5 * (cov_d + cov_d.T)
    lam, V = np.linalg.eigh(cd)
    tiny = lam <= 1e-12 * max(float(lam.max()), 1e-300)
    inv_lam = np.where(tiny, 0.0, 1.0 / np.where(tiny, 1.0, lam))
    I_d = (V * inv_lam) @ V.T
    Pinv = np.diag(1.0 / sigma0**2)
    C = np.linalg.inv(I_d + Pinv)
    theta = C @ (I_d @ theta_d + Pinv @ theta0)
    share = 1.0 - np.diag(C @ Pinv)
    return theta, 0.5 * (C + C.T), np.clip(share, 0.0, 1.0)


@dataclass
class GroupFit:
    """Least-squares fit of one coefficient group."""

    group: str
    parameters: list[ParameterEstimate]
    r_squared: float
    condition_number: float
    fitted: np.ndarray
    measured: np.ndarray
    cov: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 0)))
    cov_white: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 0)))

    @property
    def residual(self) -> np.ndarray:
        return self.measured - self.fitted


def hac_covariance(X: np.ndarray, e: np.ndarray, max_lag: int) -> np.ndarray:
    """Newey–West covariance of OLS estimates (Bartlett weights up to ``max_lag`` samples)."""
    n, p = X.shape
    XtX_inv = np.linalg.inv(X.T @ X)
    Z = X * e[:, None]
    L = int(max(0, min(max_lag, n - 1)))
    nfft = 1 << int(math.ceil(math.log2(2 * n)))
    F = np.fft.rfft(Z, nfft, axis=0)
    S = np.zeros((p, p))
    lags = np.arange(L + 1)
    w = 1.0 - lags / (L + 1.0)
    for a in range(p):
        for b in range(a, p):
            c = np.fft.irfft(F[:, a].conj() * F[:, b], nfft)  # c[l] = Σ_i Z_ia Z_{i+l}b
            pos = c[:L + 1]
            neg = c[::-1][:L]  # c[-l], l = 1..L
            s = w[0] * pos[0] + np.dot(w[1:], pos[1:] + neg[:L])
            S[a, b] = S[b, a] = s
    return XtX_inv @ S @ XtX_inv


def excited_frequencies(data: IdentificationData, *, band_hz=(0.08, 2.5), prominence: float = 30.0,
                        max_lines: int = 120, channels: tuple[int, ...] | None = None) -> np.ndarray:
    """Frequencies (Hz) at which the control inputs carry distinct spectral lines (multisines).

    The periodogram of each surface/throttle input over the longest segment is searched for bins
    whose power exceeds ``prominence`` times the median power of the band; empty for doublet,
    3-2-1-1 or free-flight data, whose spectra have no lines. ``channels``: input columns to
    search (0 δt, 1 δe, 2 δa, 3 δr; default all).
    """
    if not len(data.segments_s):
        return np.zeros(0)
    seg = max(range(len(data.segments_s)), key=lambda i: np.sum(data.segment == i))
    m = data.segment == seg
    n = int(m.sum())
    if n < 64:
        return np.zeros(0)
    freqs = np.fft.rfftfreq(n, 1.0 / data.rate_hz)
    band = (freqs >= band_hz[0]) & (freqs <= band_hz[1])
    lines: list[float] = []
    for j in (range(data.inputs.shape[1]) if channels is None else channels):
        x = data.inputs[m, j] - data.inputs[m, j].mean()
        P = np.abs(np.fft.rfft(x)) ** 2
        if not band.any() or np.median(P[band]) <= 0:
            continue
        thr = prominence * np.median(P[band])
        idx = np.where(band & (P > thr))[0]
        # local maxima only
        idx = [i for i in idx if P[i] >= P[max(i - 1, 0)] and P[i] >= P[min(i + 1, len(P) - 1)]]
        lines.extend(freqs[idx].tolist())
    lines = sorted(set(np.round(lines, 6)))
    return np.asarray(lines[:max_lines] if len(lines) > max_lines else lines)


def fourier_at(x: np.ndarray, t: np.ndarray, segment: np.ndarray, freqs_hz: np.ndarray) -> np.ndarray:
    """Finite Fourier transform Σ_k x_k e^{−2πi f t_k} Δt of each segment at ``freqs_hz``; the
    segments' transforms are stacked (n_seg · n_f,). ``x`` may be (n,) or (n, m) (columns
    transformed together, result (n_seg · n_f, m)). Linear, so y = X θ in time holds at every
    frequency without any windowing assumption."""
    x = np.asarray(x, dtype=float)
    out = []
    for s in np.unique(segment):
        m = segment == s
        tt = t[m] - t[m][0]
        dt = np.median(np.diff(tt)) if m.sum() > 1 else 1.0
        E = np.exp(-2j * np.pi * np.outer(freqs_hz, tt))
        out.append(E @ x[m] * dt)
    return np.concatenate(out)


@dataclass(frozen=True)
class Periodicity:
    """A periodic excitation: fundamental ``period_s``, the excited ``harmonics`` (integers,
    lines at h / period_s) and ``samples`` per period at the data rate."""

    period_s: float
    harmonics: np.ndarray
    samples: int


def detect_periodicity(data: IdentificationData, freqs_hz: np.ndarray, *, min_periods: int = 4,
                       min_fraction: float = 0.8) -> Periodicity | None:
    """The common fundamental of the excited lines (repeated multisines), or None.

    The lines are expressed as bins of the longest segment's DFT; the largest integer g that
    divides at least ``min_fraction`` of them gives the fundamental g·Δf (lines off that grid are
    dropped). None when fewer than ``min_periods`` whole periods fit in the longest segment, when
    a period is not a whole number of samples (within 1 %), or when no g ≥ 2 divides enough lines.
    """
    if len(freqs_hz) < 3 or not len(data.segments_s):
        return None
    counts = np.bincount(data.segment)
    n = int(counts.max())
    df = data.rate_hz / n
    bins = np.rint(np.asarray(freqs_hz) / df).astype(int)
    bins = bins[bins > 0]
    if len(bins) < 3:
        return None
    # line power of the inputs (each channel's periodogram normalised by its peak): the grid must
    # hold ``min_fraction`` of it, so that a few weak spurious lines (broadband manoeuvres, the
    # feedback's response to turbulence) do not hide the multisine's fundamental
    seg = int(np.argmax(counts))
    m_seg = data.segment == seg
    power = np.zeros(len(bins))
    for j in range(data.inputs.shape[1]):
        x = data.inputs[m_seg, j] - data.inputs[m_seg, j].mean()
        P = np.abs(np.fft.rfft(x)) ** 2
        if P.max() > 0:
            power += P[np.minimum(bins, len(P) - 1)] / P.max()
    total = power.sum()
    for g in range(n // (min_periods * 2), 1, -1):
        on = bins % g == 0
        if on.sum() >= 3 and (power[on].sum() >= min_fraction * total if total > 0
                              else on.sum() >= min_fraction * len(bins)):
            period = 1.0 / (g * df)
            m = period * data.rate_hz
            if abs(m - round(m)) > 0.01 * m or n // int(round(m)) < min_periods:
                return None
            return Periodicity(period_s=float(period), harmonics=np.unique(bins[on] // g),
                               samples=int(round(m)))
    return None


@dataclass(frozen=True)
class DomainChoice:
    """Which estimator runs (``domain``: "time" or "frequency") and why (``reason``, one sentence
    for the user); ``periodicity`` the repeated excitation found (None: none), ``periodic_fraction``
    the largest share of a commanded surface's variance that repeats with that period."""

    domain: str
    reason: str
    periodicity: Periodicity | None = None
    periodic_fraction: float = 0.0
    lines: int = 0


PERIODIC_FRACTION_MIN = 0.75
"""``auto`` picks the frequency domain only when at least this share of a commanded surface's
variance (each period's mean removed, so that slow trim changes do not count) repeats with the
excitation's period."""
SURFACE_CHANNELS = (1, 2, 3)  # δe, δa, δr columns of IdentificationData.inputs


def periodic_fraction(data: IdentificationData, channels=SURFACE_CHANNELS, *, min_period_s: float = 5.0,
                      highpass_hz: float = 0.1) -> tuple[float, float]:
    """(share, period_s): the largest, over the surface ``channels`` and over lags from
    ``min_period_s`` to half the longest segment, normalised autocorrelation of a commanded
    surface high-passed at ``highpass_hz`` (slow trim and speed changes are no excitation) —
    the share of its variance that repeats with that lag (about 1 for a repeated multisine, small
    for doublets and 3-2-1-1 flown at irregular times). (0, nan) when no segment is long enough."""
    from scipy.signal import butter, sosfiltfilt

    counts = np.bincount(data.segment)
    seg = int(np.argmax(counts))
    m = data.segment == seg
    n = int(m.sum())
    k0 = int(math.ceil(min_period_s * data.rate_hz))
    if n < 2 * k0 + 2:
        return 0.0, math.nan
    sos = butter(2, highpass_hz / (0.5 * data.rate_hz), btype="high", output="sos")
    best, lag = 0.0, math.nan
    nfft = 1 << int(math.ceil(math.log2(2 * n)))
    for j in channels:
        x = sosfiltfilt(sos, data.inputs[m, j])
        if float(np.std(x)) < REGRESSOR_STD_FLOOR["delta_e"] * 0.5:
            continue
        F = np.fft.rfft(x, nfft)
        r = np.fft.irfft(np.abs(F) ** 2, nfft)[: n // 2 + 1]
        overlap = n - np.arange(len(r))
        r = r / overlap
        rho = r[k0:] / r[0]
        i = int(np.argmax(rho))
        if rho[i] > best:
            best, lag = float(rho[i]), (k0 + i) / data.rate_hz
    return min(best, 1.0), lag


def choose_domain(data: IdentificationData, requested: str = "auto", *, min_lines: int = 12) -> DomainChoice:
    """The estimator for these data: ``requested`` "time" or "frequency" as asked (frequency falls
    back on time when the inputs carry no spectral lines at all); "auto" the frequency domain
    only for a periodic excitation — a commanded surface whose variance repeats by at least
    :data:`PERIODIC_FRACTION_MIN` at some period (:func:`periodic_fraction`) and inputs with at
    least ``min_lines`` spectral lines — and the time domain for transient manoeuvres (doublets,
    3-2-1-1, steps, free flight), whose spectra are continuous: their prominent bins at slow trim
    and speed changes are no lines. The periodicity used by the bias-compensated estimator (4 or
    more whole periods) is :func:`detect_periodicity`'s."""
    if requested not in ("auto", "time", "frequency"):
        raise ValueError(f"domain must be auto, time or frequency, not {requested!r}")
    if requested == "time":
        return DomainChoice("time", "time domain as requested (--domain time)")
    freqs = excited_frequencies(data)
    per = detect_periodicity(data, freqs) if len(freqs) else None
    frac, lag = periodic_fraction(data)
    if requested == "frequency":
        if not len(freqs):
            return DomainChoice("time", "frequency domain requested, but the inputs carry no spectral lines: "
                                "time domain instead")
        return DomainChoice("frequency", f"frequency domain as requested (--domain frequency), {len(freqs)} lines",
                            per, frac, len(freqs))
    if frac < PERIODIC_FRACTION_MIN:
        return DomainChoice("time", f"no periodic excitation (at most {100 * frac:.0f} % of a surface command "
                            f"repeats; the spectra's {len(freqs)} prominent bins are transient manoeuvres and "
                            "trim changes, not multisine lines): time domain", None, frac, len(freqs))
    if len(freqs) < min_lines:
        return DomainChoice("time", f"the surface commands repeat every {lag:.3g} s ({100 * frac:.0f} %), but "
                            f"carry only {len(freqs)} spectral lines (< {min_lines}): time domain",
                            None, frac, len(freqs))
    return DomainChoice("frequency", f"periodic multisine: {100 * frac:.0f} % of a surface command repeats every "
                        f"{lag:.3g} s, {len(freqs)} lines"
                        + (f", {len(per.harmonics)} harmonics over whole periods" if per is not None else "")
                        + ": frequency domain", per, frac, len(freqs))


class Spectra:
    """Fourier coefficients of time series at the excited lines, per analysis window.

    With a :class:`Periodicity`, every whole period of every segment is one window (shape
    (P, K) per series, by FFT of the reshaped samples): the spread of a window's coefficients
    about their mean over the P windows measures everything that is not the periodic
    excitation (turbulence, noise, manoeuvres). Without, the whole of every segment is one
    window, the segments' lines stacked ((1, n_seg · K)).
    """

    def __init__(self, data: IdentificationData, freqs_hz: np.ndarray, periodicity: Periodicity | None):
        self.periodicity = periodicity
        self._t, self._seg, self._f = data.t_s, data.segment, np.asarray(freqs_hz, dtype=float)
        self.freqs_hz = self._f
        self._idx = None
        if periodicity is not None:
            m = periodicity.samples
            idx, keep = [], []
            for s in np.unique(data.segment):
                where = np.flatnonzero(data.segment == s)
                P = len(where) // m
                if not P:
                    continue
                w_idx = where[:P * m].reshape(P, m)
                idx.append(w_idx)
                # windows of the segment in which the excitation is (mostly) absent — before it
                # starts or after it ends — carry no periodic signal and would count their whole
                # response as noise
                x = data.inputs[w_idx]
                U = np.fft.rfft(x - x.mean(axis=1, keepdims=True), axis=1)[:, periodicity.harmonics, :]
                Pw = np.sum(np.abs(U) ** 2, axis=1)  # (P, channels)
                score = np.mean(Pw / np.maximum(np.median(Pw, axis=0), 1e-300), axis=1)
                keep.append(score >= 0.5 * np.median(score))
            self._idx = np.concatenate(idx, axis=0)
            keep = np.concatenate(keep)
            if keep.sum() >= 2:
                self._idx = self._idx[keep]

    @property
    def window_indices(self) -> np.ndarray:
        """(W, samples) sample indices of the windows (periodic excitation only)."""
        return self._idx

    @property
    def windows(self) -> int:
        return 1 if self._idx is None else self._idx.shape[0]

    def transform(self, x: np.ndarray) -> np.ndarray:
        """(W, K) complex coefficients of the (n,) series ``x`` ((W, K, m) for (n, m))."""
        x = np.asarray(x, dtype=float)
        if self._idx is None:
            c = fourier_at(x, self._t, self._seg, self._f)
            return c[None, ...]
        h = self.periodicity.harmonics
        F = np.fft.rfft(x[self._idx], axis=1)
        return F[:, h, ...] / self.periodicity.samples


def _bcls(F: np.ndarray, Y: np.ndarray, corrected: bool, weights: np.ndarray | None = None) -> np.ndarray | None:
    """Slopes from window spectra F (W, K, p), Y (W, K): least squares on the window means,
    with the errors-in-variables bias removed when ``corrected`` (W ≥ 2):
    θ = (Σ Re X̄ᴴX̄ − Ĉ_XX / W)⁻¹ (Σ Re X̄ᴴȳ − Ĉ_Xy / W), Ĉ the sample covariance over the windows.
    ``weights`` (K,) weight the lines (inverse error variance). None when the corrected normal
    matrix is not positive definite."""
    W = F.shape[0]
    if weights is not None:
        sw = np.sqrt(weights)
        F, Y = F * sw[None, :, None], Y * sw[None, :]
    Xm, ym = F.mean(axis=0), Y.mean(axis=0)
    A = np.real(np.einsum("ki,kj->ij", Xm.conj(), Xm))
    b = np.real(np.einsum("ki,k->i", Xm.conj(), ym))
    if corrected and W >= 2:
        dX, dy = F - Xm, Y - ym
        A = A - np.real(np.einsum("wki,wkj->ij", dX.conj(), dX)) / (W * (W - 1))
        b = b - np.real(np.einsum("wki,wk->i", dX.conj(), dy)) / (W * (W - 1))
        ev = np.linalg.eigvalsh(0.5 * (A + A.T))
        if ev.min() <= 1e-9 * ev.max():
            return None
    return np.linalg.solve(A, b)


def _line_weights(R: np.ndarray, freqs_hz: np.ndarray) -> np.ndarray:
    """Inverse error variance per line from the window spread (W, K) of the equation error,
    smoothed across the lines by a straight-line fit of log variance on log frequency."""
    v = np.maximum(np.var(R, axis=0), 1e-300)
    lf = np.log(freqs_hz)
    A = np.column_stack([np.ones_like(lf), lf])
    c, *_ = np.linalg.lstsq(A, np.log(v), rcond=None)
    return np.exp(-(A @ c))


def _fit_frequency(X_t, y_t, spectra: Spectra, max_lag):
    """Slopes from the excited lines, intercept from the time-domain mean.

    Periodic excitation (≥ 4 windows): bias-compensated least squares on the period-averaged
    spectra (:func:`_bcls`) — consistent although α and β carry the turbulence that the mean-wind
    estimate misses — with a leave-one-period-out jackknife covariance. Otherwise: complex least
    squares with the white-residual covariance.
    """
    slopes = X_t[:, 1:]
    F = spectra.transform(slopes)
    Y = spectra.transform(y_t)
    W = F.shape[0]
    th = _bcls(F, Y, corrected=True) if W >= 4 else None
    if th is not None:
        wts = _line_weights(Y - F @ th, spectra.freqs_hz)
        th = _bcls(F, Y, True, wts)
    jk_full = None
    if th is not None:
        jk = [_bcls(np.delete(F, w, axis=0), np.delete(Y, w, axis=0), True, wts) for w in range(W)]
        if any(j is None for j in jk):
            th = None
        else:
            J = np.array(jk)
            d = J - J.mean(axis=0)
            cov_s = (W - 1) / W * (d.T @ d)
            # the intercept of every replicate too (mean residual without the left-out period):
            # this covers the slow part of the turbulence (periods ≫ its correlation time), which
            # a short-lag HAC of the mean misses
            idx = spectra.window_indices
            Sy, Sx = float(np.sum(y_t)), slopes.sum(axis=0)
            Sy_w, Sx_w = y_t[idx].sum(axis=1), slopes[idx].sum(axis=1)
            n_w = len(y_t) - idx.shape[1]
            c_jk = (Sy - Sy_w - np.einsum("wp,wp->w", Sx - Sx_w, J)) / n_w
            full = np.column_stack([c_jk, J])
            dd = full - full.mean(axis=0)
            jk_full = (W - 1) / W * (dd.T @ dd)
    if th is None:
        A = np.vstack([F.reshape(-1, F.shape[-1]).real, F.reshape(-1, F.shape[-1]).imag])
        b = np.concatenate([Y.ravel().real, Y.ravel().imag])
        th, *_ = np.linalg.lstsq(A, b, rcond=None)
        r = b - A @ th
        dof = max(len(b) - len(th), 1)
        cov_s = float(r @ r) / dof * np.linalg.inv(A.T @ A)
    # intercept: time-domain mean of the residual with the slopes fixed
    e0 = y_t - slopes @ th
    c0 = float(np.mean(e0))
    e = e0 - c0
    var_mean = hac_covariance(np.ones((len(e), 1)), e, max_lag)[0, 0]
    xbar = slopes.mean(axis=0)
    var_c0 = var_mean + float(xbar @ cov_s @ xbar)
    theta = np.concatenate([[c0], th])
    cov = np.zeros((len(theta), len(theta)))
    cov[0, 0] = var_c0
    cov[1:, 1:] = cov_s
    cov[0, 1:] = cov[1:, 0] = -cov_s @ xbar
    if jk_full is not None and jk_full[0, 0] > var_c0:
        cov[0, 0] = jk_full[0, 0]
        cov[0, 1:] = cov[1:, 0] = jk_full[0, 1:]
    return theta, cov, cov.copy(), e


DEFAULT_HIGHPASS_HZ = 0.3
"""Lower band edge of the time-domain slopes (Hz): transient manoeuvres (doublets, 3-2-1-1) put
their power above it; turbulence, which the mean-wind estimate leaves in α and β and which the
aircraft responds to (so that the regressor error correlates with the regressor and biases the
slopes toward zero), has most of its power below it. Measured on turbulent c172p flights of
doublets and 3-2-1-1 (docs/sysid.md): C_l_p −21 % → −2 %, C_Y_beta +43 % → +3 %, C_L_alpha
−56 % → −26 %; in still air the slopes move by < 2 %."""


@dataclass(frozen=True)
class TimeBand:
    """Band-limited time domain: the slopes are fitted on the series high-passed (zero-phase,
    2nd-order Butterworth, per segment) at ``highpass_hz``; 0 = plain least squares."""

    segment: np.ndarray
    rate_hz: float
    highpass_hz: float = DEFAULT_HIGHPASS_HZ

    def filter(self, x: np.ndarray) -> np.ndarray:
        from scipy.signal import butter, sosfiltfilt

        sos = butter(2, self.highpass_hz / (0.5 * self.rate_hz), btype="high", output="sos")
        out = np.empty_like(x, dtype=float)
        for s in np.unique(self.segment):
            m = self.segment == s
            out[m] = sosfiltfilt(sos, x[m], axis=0) if m.sum() > 30 else x[m] - x[m].mean(axis=0)
        return out


def _fit_band(X: np.ndarray, y: np.ndarray, band: TimeBand, max_lag: int):
    """Slopes by least squares on the high-passed series (:class:`TimeBand`), the intercept
    (column 0, all ones) from the unfiltered mean with the slopes fixed; covariance of the slopes
    by the coloured-residual correction of the filtered regression, of the intercept from the
    HAC variance of the mean residual plus the slopes' share."""
    slopes = X[:, 1:]
    Xf, yf = band.filter(slopes), band.filter(y)
    th, *_ = np.linalg.lstsq(Xf, yf, rcond=None)
    ef = yf - Xf @ th
    _, cov_s, cov_ws, _ = _fit_ols_given(Xf, ef, th, max_lag)
    e0 = y - slopes @ th
    c0 = float(np.mean(e0))
    e = e0 - c0
    var_mean = hac_covariance(np.ones((len(e), 1)), e, max_lag)[0, 0]
    xbar = slopes.mean(axis=0)
    theta = np.concatenate([[c0], th])

    def full(cs):
        c = np.zeros((len(theta), len(theta)))
        c[0, 0] = var_mean + float(xbar @ cs @ xbar)
        c[1:, 1:] = cs
        c[0, 1:] = c[1:, 0] = -cs @ xbar
        return c

    return theta, full(cov_s), full(cov_ws), e


def _fit_ols_given(X: np.ndarray, e: np.ndarray, theta: np.ndarray, max_lag: int):
    """Covariances of least-squares estimates ``theta`` with residuals ``e`` (see :func:`_fit_ols`)."""
    dof = max(len(e) - X.shape[1], 1)
    s2 = float(e @ e) / dof
    XtX_inv = np.linalg.pinv(X.T @ X)
    cov_white = s2 * XtX_inv
    cov = coloured_residual_covariance(X, e, max_lag)
    cov = cov + np.diag(np.maximum(np.diag(cov_white) - np.diag(cov), 0.0))
    return theta, cov, cov_white, e


def coloured_residual_covariance(X: np.ndarray, e: np.ndarray, max_lag: int) -> np.ndarray:
    """Covariance of least-squares estimates with coloured residuals: the larger (per diagonal
    element) of the Newey–West form (:func:`hac_covariance`) and Morelli & Klein's residual
    autocorrelation correction (:func:`residual_autocorrelation_covariance`)."""
    nw = hac_covariance(X, e, max_lag)
    mk = residual_autocorrelation_covariance(X, e, max_lag)
    return mk + np.diag(np.maximum(np.diag(nw) - np.diag(mk), 0.0))


def residual_autocorrelation_covariance(X: np.ndarray, e: np.ndarray, max_lag: int) -> np.ndarray:
    """Morelli & Klein's correction of equation-error covariances for coloured residuals:
    (XᵀX)⁻¹ [Σ_i Σ_j x_i R̂_ee(i − j) x_jᵀ] (XᵀX)⁻¹, with R̂_ee(k) = (1/N) Σ_i e_i e_{i+k} the
    residual autocorrelation, taken up to ``max_lag`` samples with Bartlett weights (so that the
    middle matrix stays positive semi-definite)."""
    n, p = X.shape
    XtX_inv = np.linalg.pinv(X.T @ X)
    L = int(max(0, min(max_lag, n - 1)))
    nfft = 1 << int(math.ceil(math.log2(2 * n)))
    Fe = np.fft.rfft(e, nfft)
    ree = np.fft.irfft(np.abs(Fe) ** 2, nfft)[:L + 1] / n  # R̂_ee(0..L)
    w = 1.0 - np.arange(L + 1) / (L + 1.0)
    FX = np.fft.rfft(X, nfft, axis=0)
    M = np.zeros((p, p))
    for a in range(p):
        for b in range(a, p):
            c = np.fft.irfft(FX[:, a].conj() * FX[:, b], nfft)  # c[k] = Σ_i X_ia X_{i+k}b
            pos, neg = c[:L + 1], c[::-1][:L]
            s = w[0] * ree[0] * pos[0] + np.dot(w[1:] * ree[1:], pos[1:] + neg[:L])
            M[a, b] = M[b, a] = s
    return XtX_inv @ M @ XtX_inv


def _fit_ols(X: np.ndarray, y: np.ndarray, max_lag: int):
    theta, *_ = np.linalg.lstsq(X, y, rcond=None)
    e = y - X @ theta
    dof = max(len(y) - X.shape[1], 1)
    s2 = float(e @ e) / dof
    cov_white = s2 * np.linalg.inv(X.T @ X)
    cov = coloured_residual_covariance(X, e, max_lag)
    # never report less uncertainty than the white-noise formula
    cov = cov + np.diag(np.maximum(np.diag(cov_white) - np.diag(cov), 0.0))
    return theta, cov, cov_white, e


def fit_group(group: str, regressor_names: tuple[str, ...], y: np.ndarray, regs: dict[str, np.ndarray],
              base: Aircraft, *, exclude: dict[str, str] | None = None, max_lag: int = 200,
              significance: float = 2.0, frequency: Spectra | None = None,
              band: TimeBand | None = None, fixed_values: dict[str, float] | None = None,
              prior_scale: float = DEFAULT_PRIOR_SCALE) -> GroupFit:
    """Fit one group: the data estimate (frequency domain at the excited lines with ``frequency``,
    band-limited time domain with ``band``, else least squares) fused with the base values as
    prior pseudo-measurements (:func:`fuse_with_prior`, σ from :func:`prior_std`).

    Not estimated: regressors in ``exclude`` (name -> reason; kept at the base value),
    ``fixed_values`` (coefficient name -> value, the user's ``--fix``) and regressors that do not
    move (std below :data:`REGRESSOR_STD_FLOOR`: the prior alone, σ the prior's). ``significance``
    only flags (in the reason) an estimate the data do not tell from zero.
    """
    fixed_values = dict(fixed_values or {})
    fixed: dict[str, tuple[float, float, str]] = {}  # regressor -> (value, std, reason)
    for r in regressor_names:
        name = coefficient_name(group, r)
        b = float(getattr(base.aero, name))
        if name in fixed_values:
            fixed[r] = (float(fixed_values[name]), 0.0, f"fixed at {fixed_values[name]:g} (--fix)")
        elif exclude and r in exclude:
            fixed[r] = (b, 0.0, exclude[r])
        elif r != "1" and float(np.std(regs[r])) < REGRESSOR_STD_FLOOR[r]:
            fixed[r] = (b, prior_std(r, b, prior_scale),
                        f"not excited: std of {r} {np.std(regs[r]):.3g} {UNITS.get(r.rstrip('2'), '')} below "
                        f"{REGRESSOR_STD_FLOOR[r]:.3g}: the prior alone")
    free = [r for r in regressor_names if r not in fixed]
    y_adj = y.copy()
    for r, (v, _, _) in fixed.items():
        y_adj -= v * regs[r]
    theta_d = np.zeros(0)
    cov_d = cov_white = np.zeros((0, 0))
    theta = theta_d
    cov = cov_d
    share = np.zeros(0)
    if free:
        X = np.column_stack([regs[r] for r in free])
        if frequency is not None and free[0] == "1" and len(free) > 1:
            theta_d, cov_d, cov_white, _ = _fit_frequency(X, y_adj, frequency, max_lag)
        elif band is not None and band.highpass_hz > 0 and free[0] == "1" and len(free) > 1:
            theta_d, cov_d, cov_white, _ = _fit_band(X, y_adj, band, max_lag)
        else:
            theta_d, cov_d, cov_white, _ = _fit_ols_pinv(X, y_adj, max_lag)
        theta0 = np.array([float(getattr(base.aero, coefficient_name(group, r))) for r in free])
        sigma0 = np.array([prior_std(r, t0, prior_scale) for r, t0 in zip(free, theta0)])
        theta, cov, share = fuse_with_prior(theta_d, cov_d, theta0, sigma0)
    e = y_adj - (np.column_stack([regs[r] for r in free]) @ theta if free else 0.0)
    std = np.sqrt(np.maximum(np.diag(cov), 0.0)) if free else np.zeros(0)
    std_d = np.sqrt(np.maximum(np.diag(cov_d), 0.0)) if free else np.zeros(0)
    params = []
    for r in regressor_names:
        name = coefficient_name(group, r)
        b = float(getattr(base.aero, name))
        if r in free:
            i = free.index(r)
            contradicted = bool(share[i] > 0.05 and abs(theta_d[i] - b) > 2 * std_d[i])
            reason = ""
            if share[i] < DATA_SHARE_IDENTIFIED:
                reason = (f"prior-dominated: the data carry {100 * share[i]:.0f} % of the information "
                          f"(data alone {theta_d[i]:.3g} ± {2 * std_d[i]:.2g} (2σ))")
            elif significance > 0 and r != "1" and abs(theta[i]) < significance * std[i]:
                reason = f"not distinguishable from zero: {theta[i]:.3g} ± {2 * std[i]:.2g} (2σ)"
            params.append(ParameterEstimate(name, r, b, float(theta[i]), float(std[i]),
                                            bool(share[i] >= DATA_SHARE_IDENTIFIED), reason,
                                            data_share=float(share[i]), in_fit=True,
                                            prior_std=prior_std(r, b, prior_scale),
                                            data_estimate=float(theta_d[i]), data_std=float(std_d[i]),
                                            prior_contradicted=contradicted))
        else:
            v, sd, why = fixed[r]
            params.append(ParameterEstimate(name, r, b, v, sd, False, why, data_share=0.0, in_fit=False,
                                            prior_std=sd))
    fitted = y - e
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - float(e @ e) / ss_tot if ss_tot > 0 else math.nan
    # conditioning of the free regressors
    if free:
        Xf = np.column_stack([regs[r] for r in free])
        Xn = Xf / np.maximum(np.linalg.norm(Xf, axis=0), 1e-300)
        cond = float(np.linalg.cond(Xn))
    else:
        cond = math.nan
    return GroupFit(group=group, parameters=params, r_squared=r2, condition_number=cond, fitted=fitted, measured=y,
                    cov=cov, cov_white=cov_white)


def _fit_ols_pinv(X: np.ndarray, y: np.ndarray, max_lag: int):
    """Least squares that tolerates columns the data do not separate (minimum-norm solution, the
    covariance's unseen directions left to the prior by :func:`fuse_with_prior`)."""
    theta, *_ = np.linalg.lstsq(X, y, rcond=None)
    e = y - X @ theta
    return _fit_ols_given(X, e, theta, max_lag)


def _propagate_lift_uncertainty(drag: GroupFit, lift: GroupFit, est_l: dict[str, float], drag_data,
                                base: Aircraft, max_lag: int, frequency: Spectra | None,
                                band: TimeBand | None = None, prior_scale: float = DEFAULT_PRIOR_SCALE) -> None:
    """Add to the drag covariance what the lift estimates it was built on contribute (in place).

    The drag data depend on the identified lift (α̂ and the polar term), in particular on C_L_0,
    whose error is the flight-mean of the turbulent α error: resolving the force with an α off by
    a constant moves drag into lift by C_L times that constant. Linear propagation: the drag is
    refitted (same free parameters) with the lift moved by ±1σ along each principal axis of its
    covariance, and the outer products of the central differences are added."""
    free_l = [p.regressor for p in lift.parameters if p.in_fit]
    free_d = [p for p in drag.parameters if p.in_fit]
    if not free_l or not free_d or lift.cov.shape[0] != len(free_l):
        return
    fixed = {p.name: p.estimate for p in drag.parameters if not p.in_fit}
    lam, V = np.linalg.eigh(0.5 * (lift.cov + lift.cov.T))
    extra = np.zeros((len(free_d), len(free_d)))
    for j in range(len(lam)):
        if lam[j] <= 0:
            continue
        step = math.sqrt(lam[j]) * V[:, j]
        thetas = []
        for sgn in (1.0, -1.0):
            est = dict(est_l)
            for i, r in enumerate(free_l):
                est[r] += sgn * step[i]
            y, regs = drag_data(est)
            f = fit_group("C_D", tuple(p.regressor for p in drag.parameters), y, regs, base, fixed_values=fixed,
                          max_lag=max_lag, significance=0.0, frequency=frequency, band=band, prior_scale=prior_scale)
            thetas.append(np.array([q.estimate for q in f.parameters if q.in_fit]))
        if len(thetas[0]) != len(free_d) or len(thetas[1]) != len(free_d):
            continue
        d = 0.5 * (thetas[0] - thetas[1])
        extra += np.outer(d, d)
    _add_covariance(drag, extra)


def _add_covariance(fit: GroupFit, extra: np.ndarray) -> None:
    """Add ``extra`` (free parameters × free parameters) to a fit's covariance and standard errors."""
    free = [p for p in fit.parameters if p.in_fit]
    if fit.cov.shape != extra.shape:
        return
    fit.cov = fit.cov + extra
    for i, p in enumerate(free):
        p.std = float(math.sqrt(fit.cov[i, i]))


def excitation_report(data: IdentificationData) -> dict[str, dict[str, float]]:
    """Ranges and standard deviations of the flight variables (SI; rates rad/s, angles rad)."""
    cols = {"airspeed": data.airspeed, "alpha": data.alpha, "beta": data.beta,
            "p": data.rates[:, 0], "q": data.rates[:, 1], "r": data.rates[:, 2],
            "delta_t": data.inputs[:, 0], "delta_e": data.inputs[:, 1], "delta_a": data.inputs[:, 2],
            "delta_r": data.inputs[:, 3]}
    return {k: {"min": float(np.min(v)), "max": float(np.max(v)), "std": float(np.std(v)),
                "unit": UNITS[k]} for k, v in cols.items()}


def drag_regressors(base: Aircraft) -> tuple[str, ...]:
    regs = list(GROUP_REGRESSORS["C_D"])
    a = base.aero
    if a.C_D_alpha2 != 0:
        regs.append("alpha2")
    if a.C_D_beta2 != 0:
        regs.append("beta2")
    if a.C_D_delta_e2 != 0:
        regs.append("delta_e2")
    return tuple(regs)


def equation_error(data: IdentificationData, base: Aircraft, *, max_lag_s: float = 2.0,
                   significance: float = 2.0, domain: str = "auto", min_lines: int = 12,
                   highpass_hz: float = DEFAULT_HIGHPASS_HZ, fixed_values: dict[str, float] | None = None,
                   prior_scale: float = DEFAULT_PRIOR_SCALE) -> tuple[dict[str, GroupFit], MeasuredCoefficients, dict]:
    """Fit every coefficient group (module docstring).

    ``domain``: "time" (OLS on all samples), "frequency" (slopes at the excited spectral lines of
    the inputs — insensitive to the broadband error that turbulence puts into α and β when only
    the mean wind is known), or "auto" (:func:`choose_domain`: frequency only for a periodic
    multisine).
    Returns (fits, measured coefficients, info with the domain and the lines used).
    """
    meas = measured_coefficients(data, base)
    choice = choose_domain(data, domain, min_lines=min_lines)
    use_freq = choice.domain == "frequency"
    per = choice.periodicity if use_freq else None
    freqs = excited_frequencies(data) if use_freq else np.zeros(0)
    if per is not None:
        freqs = per.harmonics / per.period_s
    fq = Spectra(data, freqs, per) if use_freq else None
    group_fq = {g: fq for g in GROUPS}
    if per is not None:
        # each group at the lines of the inputs that drive it (the other lines carry its regressors
        # only through cross-coupling and the turbulence)
        f0 = 1.0 / per.period_s
        for g, chans in GROUP_CHANNELS.items():
            h = np.rint(excited_frequencies(data, channels=chans) / f0).astype(int)
            h = np.intersect1d(h, per.harmonics)
            if len(h) >= 6:
                group_fq[g] = Spectra(data, h * f0, dataclasses.replace(per, harmonics=h))
    info = {"domain": choice.domain, "domain_reason": choice.reason,
            "periodic_fraction": round(choice.periodic_fraction, 4),
            "lines_hz": freqs.tolist() if use_freq else [],
            "period_s": per.period_s if per is not None else None,
            "periods": fq.windows if per is not None else 0}
    max_lag = int(round(max_lag_s * data.rate_hz))
    band = None if use_freq or highpass_hz <= 0 or highpass_hz >= 0.45 * data.rate_hz else \
        TimeBand(data.segment, data.rate_hz, highpass_hz)
    info["highpass_hz"] = band.highpass_hz if band is not None else 0.0
    no_rudder = {}
    if not (data.has_rudder_data and base.has_rudder):
        no_rudder = {"delta_r": "no rudder (absent in the base aircraft or not driven in the log)"}
    regs = meas.regressors
    fits: dict[str, GroupFit] = {}
    for group in ("C_L", "C_Y", "C_l", "C_m", "C_n"):
        fits[group] = fit_group(group, GROUP_REGRESSORS[group], meas.values[group], regs, base,
                                exclude=no_rudder if "delta_r" in GROUP_REGRESSORS[group] else None,
                                max_lag=max_lag, significance=significance, frequency=group_fq[group],
                                band=band, fixed_values=fixed_values, prior_scale=prior_scale)
    # drag: with the identified lift, the angle of attack is reconstructed from the measured lift,
    # α̂ = (C_L − C_L_q q̂ − C_L_δe δe − C_L_0) / C_L_α (the accelerometer sees the true, turbulent α
    # that the mean-wind α misses), and used to resolve C_X, C_Z into drag and for the α regressors
    # of the drag; the polar's k C_L² uses the measured lift without the q̂ and δe terms
    lift = fits["C_L"]
    lift_alpha = next(p for p in lift.parameters if p.regressor == "alpha")
    use_a_hat = lift_alpha.identified and lift_alpha.estimate > 0 and lift_alpha.data_share > 0.9
    k_polar = (1.0 / (math.pi * base.aero.oswald_efficiency * base.geometry.aspect_ratio)
               if base.aero.oswald_efficiency > 0 else 0.0)

    def drag_data(est: dict[str, float]):
        cl_lin = meas.values["C_L"] - est["q"] * regs["q"] - est["delta_e"] * regs["delta_e"]
        y, r = meas.values["C_D"].copy(), regs
        if use_a_hat:
            a_hat = (cl_lin - est["1"]) / est["alpha"]
            cx, cz = meas.body_force
            y = -cx * np.cos(a_hat) - cz * np.sin(a_hat)
            r = dict(regs, alpha=a_hat, alpha2=a_hat**2)
        if k_polar > 0:
            y = y - k_polar * cl_lin**2
        return y, r

    est_l = {p.regressor: p.estimate for p in lift.parameters}
    y_d, regs_d = drag_data(est_l)
    fits["C_D"] = fit_group("C_D", drag_regressors(base), y_d, regs_d, base, max_lag=max_lag,
                            significance=significance, frequency=group_fq["C_D"], band=band,
                            fixed_values=fixed_values, prior_scale=prior_scale)
    _propagate_lift_uncertainty(fits["C_D"], lift, est_l, drag_data, base, max_lag, group_fq["C_D"], band,
                                prior_scale)
    fits = {g: fits[g] for g in GROUPS}
    return fits, meas, info
