"""Defaults of ``fwctl fly`` that its help shows, defined once here.

This module imports nothing, so that ``fwctl fly --help`` can show them without loading the
controller and the link (NumPy, SciPy, CasADi, pymavlink); :class:`fwctl.link.fly.FlyConfig`
uses them.
"""

from __future__ import annotations

LATENCY_COMPENSATION = False
"""Predict the vehicle's state over the link's dead time (:mod:`fwctl.link.fly`). Off: measured
against ``fwctl sitl`` with 20 ms each way and 2 % loss (``benchmarks/bench_fly.py
--uncompensated-too``, quiet machine, 2026-12-21) it gave 0.153 m position RMSE against 0.108 m
without it."""

# The NMPC's wall-time budget in fly, as a share of the control period: no SQP iteration starts
# after it, so that the setpoint goes out within the period (the rest of the period polls the link,
# samples the reference and records). Without it, on a loaded machine the JSBSim Cessna's solves
# ran past the period, whole periods were skipped, the next solve started farther from its warm
# start and took longer still: 34 SQP iterations and 66 ms median, and fly lost the aircraft.
SOLVE_BUDGET_SHARE = 0.6
