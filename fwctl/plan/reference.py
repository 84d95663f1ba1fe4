"""The reference of a plan at given arc lengths, as :mod:`fwctl.plan.columns` tables.

:func:`reference_along` evaluates a plan's reference at isolated arc lengths (an NMPC horizon) for a
constant wind under a sampling strategy (:mod:`fwctl.plan.sampling`). Frames and units: NED m,
m/s, rad; quaternions body(FRD)-to-NED w-first.
"""

from __future__ import annotations

import dataclasses
import numpy as np

from fwctl.plan.columns import reference_columns
from fwctl.plan.flatness import RATE_STEP_S, FlatInversion, ReferenceSample, shift_jet
from fwctl.plan.jets import SigmaFn, path_jets
from fwctl.plan.path import BernsteinPath


def sample_columns(s: np.ndarray, ref: ReferenceSample) -> dict[str, np.ndarray]:
    """The :data:`~fwctl.plan.columns.REFERENCE_FIELDS` columns of an inverted sample at arc
    lengths s (m)."""
    return reference_columns(s, ref.p, ref.v, ref.quat, ref.omega, ref.airspeed, ref.alpha, ref.beta, ref.bank,
                             ref.u)


def reference_along(inv: FlatInversion, path: BernsteinPath, s, airspeed_m_s: float, wind=(0.0, 0.0, 0.0), *,
                    sampling: str = "wind-triangle", guess: ReferenceSample | None = None,
                    sigma_fn: SigmaFn | None = None) -> dict:
    """Reference along ``path`` at arc lengths ``s`` (m, any order, e.g. an NMPC horizon) for a
    constant wind (NED m/s) and the planned airspeed (m/s), inverted by ``inv``:
    :data:`~fwctl.plan.columns.REFERENCE_FIELDS` columns plus ``x`` (n,18), ``u`` (n,4),
    ``omega_dot_rad_s2``, ``ground_speed_m_s`` and ``sample`` (a ReferenceSample to pass back as
    ``guess`` next step, which makes the call a single warm Newton pass). Sampling: see
    :mod:`fwctl.plan.sampling`; ``sigma_fn``: see :meth:`BernsteinPath.eval_s`. What
    :meth:`fwctl.plan.plan.Plan.reference_at` evaluates."""
    s = np.atleast_1d(np.asarray(s, dtype=float))
    w = np.asarray(wind, dtype=float).reshape(3)
    V = airspeed_m_s
    if sampling == "wind-aware":
        ref = _invert_nodes(inv, path, s, V, np.zeros(3), "time", guess, sigma_fn)
        _, jet, gs, _, _ = path_jets(path, s, airspeed_m_s=V, wind=w, sampling="wind-aware", sigma_fn=sigma_fn)
        v = jet[:, 0:3]
        ref = dataclasses.replace(ref, v=v, airspeed=np.linalg.norm(v - w, axis=1))
    else:
        ref = _invert_nodes(inv, path, s, V, w, sampling, guess, sigma_fn)
        gs = np.linalg.norm(ref.v, axis=1)
    out: dict = sample_columns(s, ref)
    out.update(x=ref.x, u=ref.u.copy(), omega_dot_rad_s2=ref.omega_dot.copy(),
               ground_speed_m_s=np.asarray(gs, dtype=float), converged=ref.converged, sample=ref)
    return out


def _invert_nodes(inv: FlatInversion, path: BernsteinPath, s: np.ndarray, V: float, wind, sampling: str,
                  guess: ReferenceSample | None, sigma_fn: SigmaFn | None = None) -> ReferenceSample:
    """Isolated nodes (an NMPC horizon): the flat jets at t ∓ h of the ±h rate stencil come from
    a Taylor shift of each node's jet (v, a, jerk, snap; crackle neglected, an O(h⁵) error with
    h = 0.1 s), which saves a second path evaluation per control step."""
    p, jet, s1, s2, s3 = path_jets(path, s, airspeed_m_s=V, wind=wind, sampling=sampling, sigma_fn=sigma_fn)
    n = s.size
    sides = [shift_jet(jet, -RATE_STEP_S), shift_jet(jet, RATE_STEP_S)]
    args = (p, jet[:, 0:3], jet[:, 3:6], jet[:, 6:9], jet[:, 9:12], wind)
    if guess is not None and len(guess) == n:
        out = inv.invert(*args, guess, side_jets=(sides[0], sides[1]))
        if np.all(out.converged):
            return out
        # the warm single step did not converge (e.g. after a jump of s): solve cold
    return inv.invert_converged(*args, side_jets=(sides[0], sides[1]), raise_on_failure=False)
