"""Physical checks of an identification: what a fit may not claim, and what the result must do.

Per coefficient (:func:`coefficient_problem`): the sign physics fixes (lift-curve slope and
zero-lift drag positive, the damping derivatives C_m_q, C_l_p, C_n_r negative, static stability
C_m_alpha < 0, C_n_beta > 0, side force C_Y_beta < 0, control derivatives with the sign of the
base aircraft's) and a plausible magnitude. Per group: a fit with R² below :data:`R2_MIN`
explains nothing, so none of its coefficients is identified. A coefficient failing a check is
not marked identified and is kept from the base. Of the result (:func:`aircraft_problems`):
it must trim in straight level flight at its cruise airspeed within its limits, and its short
period, roll and Dutch roll modes must be stable (phugoid and spiral may diverge slowly).
"""

from __future__ import annotations

import math

import numpy as np

from fwctl.aircraft import Aircraft
from fwctl.errors import FwctlError
from fwctl.model.trim import linearize, modes, trim

R2_MIN = -10.0
"""A group fit with R² below this is worse than a constant: none of its coefficients is identified."""

# name: (sign, |max|): sign +1 / -1 required (0: any), magnitude bound per rad (rates non-dimensional)
PHYSICS: dict[str, tuple[int, float, str]] = {
    "C_L_0": (0, 1.5, ""),
    "C_L_alpha": (+1, 10.0, "lift-curve slope"),
    "C_L_q": (+1, 50.0, "lift due to pitch rate"),
    "C_D_0": (+1, 0.3, "zero-lift drag"),
    "C_D_alpha": (0, 3.0, ""),
    "C_D_q": (0, 5.0, ""),
    "C_D_delta_e": (0, 1.0, ""),
    "C_m_0": (0, 0.5, ""),
    "C_m_alpha": (-1, 10.0, "static stability"),
    "C_m_q": (-1, 200.0, "pitch damping"),
    "C_Y_0": (0, 0.5, ""),
    "C_Y_beta": (-1, 5.0, "side force due to sideslip"),
    "C_Y_p": (0, 5.0, ""),
    "C_Y_r": (0, 5.0, ""),
    "C_l_0": (0, 0.1, ""),
    "C_l_beta": (0, 1.0, ""),
    "C_l_p": (-1, 5.0, "roll damping"),
    "C_l_r": (0, 2.0, ""),
    "C_n_0": (0, 0.1, ""),
    "C_n_beta": (+1, 1.0, "weathercock stability"),
    "C_n_p": (0, 1.0, ""),
    "C_n_r": (-1, 2.0, "yaw damping"),
}
CONTROL_DERIVATIVE_MAX = 5.0
"""|C_·_delta_·| bound (per rad); their sign must be the base aircraft's (the actuator convention)."""
DECISIVE = ("C_L_alpha", "C_D_0", "C_m_alpha", "C_m_q", "C_m_delta_e", "C_Y_beta", "C_l_p", "C_l_delta_a",
            "C_n_beta", "C_n_r", "C_n_delta_r")
"""Coefficients whose sign is so certain that a fit giving the wrong one beyond its 2σ interval
says the data are wrong (a reversed surface or sensor, misaligned data), not the coefficient:
the identification as a whole fails. (C_L_q and C_L_delta_e are not among them: a turbulent
flight's alpha leaves them weak enough to come out of the wrong sign, measured on the noisy
90 s Aerosonde flight of the tests.)"""
MUST_BE_STABLE = ("short_period", "roll", "dutch_roll")
FAST_MODE_RATE = 1.0
"""|λ| (1/s) above which an unclassified mode counts as fast (short period, roll, Dutch roll)."""


def coefficient_problem(name: str, estimate: float, base: float) -> str:
    """Why ``estimate`` of coefficient ``name`` cannot be physical ('' if it can)."""
    if not math.isfinite(estimate):
        return "not finite"
    if "_delta_" in name:
        if abs(estimate) > CONTROL_DERIVATIVE_MAX:
            return f"|{name}| {abs(estimate):.3g} above the plausible {CONTROL_DERIVATIVE_MAX:g} per rad"
        if base != 0 and estimate * base < 0:
            return f"sign opposite to the base aircraft's ({base:g}): the actuator convention does not change"
        return ""
    sign, bound, what = PHYSICS.get(name, (0, math.inf, ""))
    if sign and estimate * sign <= 0:
        return f"wrong sign: {what} needs {name} {'> 0' if sign > 0 else '< 0'}"
    if abs(estimate) > bound:
        return f"|{name}| {abs(estimate):.3g} above the plausible {bound:g}"
    return ""


def aircraft_problems(aircraft: Aircraft) -> list[str]:
    """What the identified aircraft fails: a straight level trim at its cruise airspeed within its
    limits, and stable short period, roll and Dutch roll modes there ([] if it passes)."""
    v = aircraft.envelope.cruise_airspeed_m_s
    try:
        tr = trim(aircraft, v)
    except FwctlError as exc:
        return [f"it cannot be trimmed in level flight at {v:g} m/s ({exc.message})"]
    if not tr.feasible:
        return [f"its level trim at {v:g} m/s is outside its limits ({'; '.join(tr.violations)})"]
    try:
        found = modes(aircraft, tr)
    except FwctlError:
        # the eigenvalues do not fall into the five classic modes: judge them directly, a fast
        # (|λ| ≥ FAST_MODE_RATE) one must be stable; slow ones (spiral, phugoid) may not be
        lam = np.linalg.eigvals(linearize(aircraft, tr)[0])
        bad = [z for z in lam if abs(z) >= FAST_MODE_RATE and z.real > 0]
        return [f"a fast mode is unstable at {v:g} m/s (eigenvalue {complex(z):.3g} 1/s)" for z in bad[:1]]
    return [f"its {m.name.replace('_', ' ')} mode is unstable at {v:g} m/s (damping ratio {m.damping_ratio:.2f}, "
            f"eigenvalue real part {m.eigenvalue.real:+.3g} 1/s)" for m in found
            if m.name in MUST_BE_STABLE and not m.stable]
