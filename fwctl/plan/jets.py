"""Flat jets along a path: the time derivatives of the flat output p(s(t)).

Time derivatives of p(s(t)) (v, a, jerk, snap; NED m/s … m/s⁴) follow from the path's
s-derivatives (up to snap) and the sampling speed V(s) with its s-derivatives
(:func:`fwctl.plan.sampling.speed_derivatives`) by Faà di Bruno; they are what the flatness
inversion (:mod:`fwctl.plan.flatness`) turns into states and inputs.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from fwctl.plan.path import BernsteinPath
from fwctl.plan.sampling import check_sampling, speed_derivatives

SigmaFn = Callable[[np.ndarray], np.ndarray]
"""A fast σ(s) of a path (:meth:`BernsteinPath.sigma_interpolant`)."""


def path_jets(path: BernsteinPath, s, *, airspeed_m_s: float, wind=(0.0, 0.0, 0.0), sampling: str = "time",
              sigma_fn: SigmaFn | None = None):
    """(p (n,3), jet (n,12) = v, a, jerk, snap NED, ṡ (n,), s̈ (n,), s⃛ (n,)) at arc lengths s
    (m) for a constant ``wind`` (3,) NED m/s under ``sampling`` (:mod:`fwctl.plan.sampling`);
    ``sigma_fn``: see :meth:`BernsteinPath.eval_s`."""
    check_sampling(sampling)
    s = np.atleast_1d(np.asarray(s, dtype=float))
    d = path.eval_s(s, 4, sigma_fn=sigma_fn)
    V, V1, V2, V3 = speed_derivatives(d, wind, airspeed_m_s, sampling)
    s1 = V
    s2 = V * V1
    s3 = V * (V1**2 + V * V2)
    s4 = V * (V1**3 + 4 * V * V1 * V2 + V**2 * V3)
    p1, p2, p3, p4 = d[1], d[2], d[3], d[4]
    c = lambda x: x[:, None]  # noqa: E731
    v = p1 * c(s1)
    a = p2 * c(s1**2) + p1 * c(s2)
    j = p3 * c(s1**3) + p2 * c(3 * s1 * s2) + p1 * c(s3)
    q = p4 * c(s1**4) + p3 * c(6 * s1**2 * s2) + p2 * c(3 * s2**2 + 4 * s1 * s3) + p1 * c(s4)
    return d[0], np.concatenate([v, a, j, q], axis=1), s1, s2, s3
