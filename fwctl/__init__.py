"""fwctl: fixed-wing UAV autonomy from flight log to scored NMPC flight.

Conventions used everywhere in the package (see README "Conventions"):

* inertial frame NED (x north, y east, z down), origin at home; body frame FRD;
* ``R`` is the body-to-NED rotation matrix, quaternions are stored w-first (PX4);
* SI units internally (m, s, kg, rad); degrees only in human-facing text and in
  TOML keys whose name ends in ``_deg``;
* wind is the velocity of the air mass in NED ("towards", like PX4's estimate).
"""

# The one place the version is written: pyproject.toml reads it (dynamic version), so the installed
# distribution's metadata and ``fwctl --version`` agree with it.
__version__ = "0.1.0"
