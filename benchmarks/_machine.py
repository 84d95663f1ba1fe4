"""Describe the machine a benchmark ran on (platform, CPU model, cores, Python, CasADi)."""

from __future__ import annotations

import os
import platform


def describe_machine() -> dict:
    cpu = platform.processor() or ""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    import casadi
    import numpy

    return {"platform": platform.platform(), "cpu": cpu, "cores": os.cpu_count(),
            "python": platform.python_version(), "casadi": casadi.__version__, "numpy": numpy.__version__}
