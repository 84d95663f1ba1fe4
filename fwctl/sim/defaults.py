"""The defaults and names of flights that the command line shows in its help (``fwctl sim``,
``fwctl sweep``, ``fwctl fly``), defined once here.

This module imports nothing, so that ``--help`` and tab completion can show them without loading
the simulator (NumPy, SciPy, CasADi); :mod:`fwctl.sim.runner` and :mod:`fwctl.sim.sweep` use them.
"""

from __future__ import annotations

DEFAULT_AIRCRAFT = "aerosonde"
"""The aircraft of the built-in mission."""

DEFAULT_MISSION = {"shape": "circle", "radius_m": 150.0, "airspeed_m_s": 22.0, "altitude_m": 100.0,
                   "max_bank_deg": 30.0}
"""The built-in mission: a 150 m circle at 100 m altitude, 22 m/s; where the aircraft flies faster
(22 m/s outside its envelope: its cruise airspeed), the circle widens to the radius that a
``max_bank_deg`` bank turns in still air (a Cessna 172 at its 52.5 m/s cruise: 487 m)."""

DEFAULT_DURATION_S = 60.0
"""Flight time of a closed plan (a loop) when none is given, s."""

DEFAULT_WIND_NED = (0.0, 8.0, 0.0)
"""The built-in mission's wind, NED m/s (the velocity of the air mass): 8 m/s towards east."""

CONTROLLERS = ("nmpc", "px4")
"""The controllers a flight can fly: the NMPC, or the PX4-style baseline (:mod:`fwctl.sim.px4`).
In a sweep the NMPC is one case per sampling strategy and the baseline, which samples no
reference, one case per wind, direction and seed (with sampling "px4")."""

TURBULENCE_LEVELS = ("none", "light", "moderate")
"""Dryden turbulence levels (MIL-F-8785C low altitude); ``none`` is still air."""

ACTUATIONS = ("surfaces", "rates")
"""How the NMPC's command reaches the plant: its surfaces directly, or its body rates and thrust
through a PX4-like rate loop (as the paper deploys it)."""

DEFAULT_ACTUATION = "surfaces"

DEFAULT_WIND_ESTIMATE = "truth"
"""The wind estimate a flight's controller sees (:meth:`fwctl.sim.environment.WindEstimator.parse`)."""

STARTS = ("reference", "trim-on-plan")
"""Where a flight starts: ``reference`` — the NMPC's own sampled reference at s = 0 for the
estimated wind (the wind triangle for ``time``, the still-air attitude carried by the wind for
``wind-aware``; the PX4-style baseline: the wind triangle of the estimated horizontal wind);
``trim-on-plan`` — the plan's first point flown at the planned airspeed in the scenario's
(constant) wind by the exact wind triangle (crab, bank and α of the dynamic inversion, and its
inputs): one initial state for every sampling strategy, controller and wind estimate
(:func:`fwctl.sim.closed_loop.start_on_plan`)."""

DEFAULT_START = "reference"
