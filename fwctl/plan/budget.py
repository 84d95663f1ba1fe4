"""The size of a plan's work, checked before it is allocated.

The waypoint QP is dense in its variables (4 per joint at degree 7, continuity 3: Q and R are
(4n)² doubles each, about 1.3 GB peak at 1500 segments) and the dense reference costs about
32 kB per sample (measured: a circle of radius 8 km, 25 000 samples at 2 m, 0.92 GB peak RSS).
A geometry or a grid larger than these budgets is refused with a :class:`ConfigError` before any
array of that size exists, instead of growing until the kernel kills the process.
"""

from __future__ import annotations

import math

from fwctl.errors import ConfigError

MAX_SEGMENTS = 1500
"""Bernstein segments of one path (the waypoint QP's size)."""
MAX_REFERENCE_SAMPLES = 40_000
"""Samples of the dense reference and its feasibility grid (about 1.3 GB)."""
MAX_PATH_SAMPLES = 2_000_000
"""Samples of the cheap geometric tables along a path (σ(s) interpolant, curvature scans)."""


def check_segments(n: float, what: str) -> int:
    """``n`` (the number of segments ``what`` needs) as an int, or ConfigError when it exceeds
    :data:`MAX_SEGMENTS` (or is not finite)."""
    if not (math.isfinite(n) and n <= MAX_SEGMENTS):
        raise ConfigError(f"{what} needs {n:.3g} path segments, more than the {MAX_SEGMENTS} a plan can hold: "
                          "make the pattern smaller")
    return int(n)


def sample_count(length_m: float, spacing_m: float, what: str, limit: int = MAX_REFERENCE_SAMPLES) -> int:
    """ceil(length / spacing), or ConfigError when it exceeds ``limit`` (or is not finite)."""
    n = length_m / spacing_m if spacing_m > 0 else math.inf
    if not (math.isfinite(n) and n <= limit):
        raise ConfigError(f"{what}: a path of {length_m:.4g} m sampled every {spacing_m:g} m needs {n:.3g} samples, "
                          f"more than the {limit} that fit in memory: shorten the path or sample it more coarsely")
    return max(0, int(math.ceil(n)))
