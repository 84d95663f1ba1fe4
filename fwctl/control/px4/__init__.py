"""A PX4-style fixed-wing autopilot as control laws: NPFG lateral guidance, TECS, the attitude
and rate loops (docs/px4_baseline.md). Pure math on numbers; the closed-loop wrapper is
:mod:`fwctl.sim.px4`."""
