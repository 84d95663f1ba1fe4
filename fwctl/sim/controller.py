"""The controller block of the simulated closed loop (:mod:`fwctl.sim.closed_loop`).

Every control law the simulator flies offers one call, made once per control period::

    command = controller.step(t_s, x_hat, wind_est)

with ``t_s`` the time (s) of the period's start, ``x_hat`` the state estimate (the named state
layout of :mod:`fwctl.model.layout`: p NED m, v NED m/s, R body-to-NED, ω body FRD rad/s) and
``wind_est`` the wind estimate (NED, "towards", m/s). It returns a :class:`Command`: the input
to apply over the period (throttle, then surfaces in rad, Beard & McLain signs; the actuators
clamp it to their limits), the body-rate setpoint behind it, and what a tracking controller
has to add for the flight record. Two controllers exist: the NMPC with its reference sampling
(:class:`fwctl.sim.tracking.TrackingController`, ``fwctl sim``) and the attitude-hold
autopilot of identification flights (:class:`fwctl.sim.stabilizer.AttitudeHoldStabilizer`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from fwctl.control.nmpc import ControlResult
from fwctl.control.sampling import SampledHorizon


@dataclass
class Command:
    """What a controller commands for one control period.

    ``u`` (4,): inputs in the input layout (δt in [0, 1]; δe, δa, δr in rad). ``omega_sp`` (3,):
    the body-rate setpoint (rad/s, FRD) the command is meant to produce (zero for a controller
    that only damps the rates). ``sampled`` and ``result``: the reference horizon and the
    solver outcome of a tracking (NMPC) controller, None otherwise. ``note``: a message the
    flight record should log at this step (e.g. a solver fallback), or None.
    """

    u: np.ndarray
    omega_sp: np.ndarray
    sampled: SampledHorizon | None = None
    result: ControlResult | None = None
    note: str | None = None


class Controller(Protocol):
    """A control law of the closed loop (module docstring)."""

    def step(self, t_s: float, x_hat: np.ndarray, wind_est: np.ndarray) -> Command: ...
