"""JSBSim aircraft as an independent world: locating models, opening and driving the FDM,
trimming it, and converting a JSBSim aircraft into an fwctl aircraft file (docs/jsbsim.md)."""
