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
