"""Print the cruise airspeed (m/s), the radius of a 30 deg bank at cruise (m), the stall angle of
attack (deg) and a wind of 30 % of cruise (m/s) of an aircraft file, for run.sh."""

import math
import sys

from fwctl.aircraft import load_aircraft

ac = load_aircraft(sys.argv[1])
V = ac.envelope.cruise_airspeed_m_s
radius = V * V / (ac.environment.gravity_m_s2 * math.tan(math.radians(30.0)))
print(f"{V:.3f} {radius:.1f} {ac.envelope.alpha_stall_deg:.3f} {0.3 * V:.3f}")
