"""Item: a huge pattern (circle of radius 1e9 m, waypoint legs of 1e9 m) grew to 24 GB and was
killed by the kernel; its size is now checked before the work is allocated."""

import resource
import subprocess
import sys
import time

import numpy as np
import pytest

from fwctl.aircraft import load_aircraft
from fwctl.errors import ConfigError
from fwctl.plan.budget import MAX_REFERENCE_SAMPLES, MAX_SEGMENTS
from fwctl.plan.planner import make_plan
from fwctl.plan.qp import plan_geometry


@pytest.mark.parametrize("kwargs, needle", [
    (dict(shape="circle", shape_options={"radius_m": 1e9}), r"needs 3\.14e\+09 samples"),
    (dict(shape="racetrack", shape_options={"radius_m": 150.0, "length_m": 1e9}), "path segments"),
    (dict(shape="lawnmower", shape_options={"radius_m": 150.0, "length_m": 1e9}), "path segments"),
    (dict(shape="spiral", shape_options={"radius_m": 150.0, "turns": 1e9}), "path segments"),
    (dict(waypoints=[(0, 0, -100), (1e9, 0, -100), (1e9, 1e9, -100)]), "samples"),
    (dict(shape="circle", spacing_m=1e-6), "samples"),
])
def test_oversized_work_is_refused_before_it_is_allocated(kwargs, needle):
    ac = load_aircraft("aerosonde")
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match=needle):
        make_plan(ac, **kwargs)
    assert time.perf_counter() - t0 < 1.0


def test_the_waypoint_qp_refuses_more_segments_than_fit():
    wp = np.column_stack([np.arange(MAX_SEGMENTS + 2) * 50.0, np.zeros(MAX_SEGMENTS + 2), np.full(MAX_SEGMENTS + 2, -100.0)])
    with pytest.raises(ConfigError, match=f"more than the {MAX_SEGMENTS}"):
        plan_geometry(wp)
    assert MAX_REFERENCE_SAMPLES * 2.0 >= 50_000  # a 50 km path at the default 2 m spacing still plans


def _limit_memory():
    resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))


def test_cli_refuses_a_huge_circle_under_a_memory_limit(fwctl_env, one_error_line):
    """Under a 3 GB address-space limit: one line and exit 2 (before: MemoryError or the OOM killer)."""
    r = subprocess.run([sys.executable, "-m", "fwctl.cli.main", "plan", "--shape", "circle", "--radius", "1e9"],
                       capture_output=True, text=True, timeout=60, env=fwctl_env, preexec_fn=_limit_memory)
    assert r.returncode == 2, r.stderr
    one_error_line(r.stderr, "samples", "more than the 40000")
