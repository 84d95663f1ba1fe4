"""Topic names and flat field lists of every fwctl MCAP artifact.

One place defines what ``fwctl plan`` and ``fwctl sim`` write and what ``fwctl score`` and
``fwctl sysid`` read. Flat ``fwctl.*`` schemas carry one number per field, with the unit in the
field name, so that every field is a ready Foxglove Plot series. Frames: positions and velocities
NED (m, m/s), quaternions body(FRD)-to-NED stored w-first, body rates FRD (rad/s), wind NED
"towards" (velocity of the air mass).
"""

from __future__ import annotations

from fwctl.plan import columns

# --- Foxglove well-known schemas (panels understand these) -------------------------------------
TF = "/tf"  # foxglove.FrameTransform, static world(ENU) -> ned
AIRCRAFT_POSE = "/aircraft/pose"  # foxglove.PoseInFrame, frame "ned"
REFERENCE_PATH = "/reference/path"  # foxglove.PosesInFrame, whole planned path, frame "ned"
FLOWN_PATH = "/aircraft/path"  # foxglove.PosesInFrame, flown path so far (decimated)
HORIZON = "/nmpc/horizon"  # foxglove.SceneUpdate, NMPC prediction as a LINE_STRIP
LOG = "/log"  # foxglove.Log
LOCATION = "/aircraft/fix"  # foxglove.LocationFix: the aircraft on the Map panel (its track)
REFERENCE_GEOJSON = "/reference/geojson"  # foxglove.GeoJSON: the planned path on the Map panel

# --- field groups shared by several flat schemas -------------------------------------------------
POSITION_FIELDS = ("north_m", "east_m", "down_m")  # NED position relative to home, m
VELOCITY_FIELDS = ("vn_m_s", "ve_m_s", "vd_m_s")  # NED ground velocity, m/s
QUATERNION_FIELDS = ("qw", "qx", "qy", "qz")  # body(FRD)-to-NED attitude, w first
RATE_FIELDS = ("p_rad_s", "q_rad_s", "r_rad_s")  # body FRD angular velocity, rad/s

# --- flat fwctl.* schemas ------------------------------------------------------------------------
STATE = "/fwctl/state"
STATE_SCHEMA = "fwctl.State"
STATE_FIELDS = (
    *POSITION_FIELDS,
    *VELOCITY_FIELDS,
    *QUATERNION_FIELDS,
    *RATE_FIELDS,
    "airspeed_m_s", "alpha_rad", "beta_rad",
    "roll_rad", "pitch_rad", "yaw_rad",
    "fx_m_s2", "fy_m_s2", "fz_m_s2",  # specific force, body FRD (what an ideal IMU measures)
    "p_dot_rad_s2", "q_dot_rad_s2", "r_dot_rad_s2",
)

REFERENCE = "/fwctl/reference"
REFERENCE_SCHEMA = "fwctl.Reference"
REFERENCE_FIELDS = columns.REFERENCE_FIELDS  # the columns a plan produces (home: fwctl.plan.columns)

INPUT = "/fwctl/input"  # what the plant received (after actuator limits/lag)
INPUT_SCHEMA = "fwctl.Input"
INPUT_FIELDS = ("delta_t", "delta_e_rad", "delta_a_rad", "delta_r_rad")

COMMAND = "/fwctl/command"  # what the controller asked for
COMMAND_SCHEMA = "fwctl.Command"
RATE_SETPOINT_FIELDS = ("p_sp_rad_s", "q_sp_rad_s", "r_sp_rad_s")  # the controller's body-rate setpoint, FRD
COMMAND_FIELDS = INPUT_FIELDS + RATE_SETPOINT_FIELDS + ("thrust_sp",)

WIND = "/fwctl/wind"
WIND_SCHEMA = "fwctl.Wind"
WIND_TRUTH_FIELDS = ("wn_m_s", "we_m_s", "wd_m_s")  # the wind the plant flew in, NED towards, m/s
WIND_FIELDS = WIND_TRUTH_FIELDS + ("est_wn_m_s", "est_we_m_s", "est_wd_m_s")  # + the NMPC's estimate

SOLVER = "/fwctl/solver"
SOLVER_SCHEMA = "fwctl.SolverStats"
SOLVER_FIELDS = (
    "solve_time_s", "sqp_iterations", "qp_iterations", "status", "cost",
    "primal_residual", "stationarity", "fallback",
)

# Real-time accounting of a flown flight (fwctl fly), one row per control period.
REALTIME = "/fwctl/realtime"
REALTIME_SCHEMA = "fwctl.Realtime"
REALTIME_FIELDS = (
    "state_age_s",  # age of the newest vehicle state at the period's start (local receive clock)
    "lateness_s",  # how late the period started against its schedule
    "solve_time_s",  # NMPC solve (the solver's own clock)
    "send_time_s",  # from the period's scheduled start to the setpoint written to the link
    "state_to_setpoint_s",  # from receiving the newest state to writing the setpoint
    "missed_deadline",  # 1 when the setpoint left after the period's end (or not at all)
    "streaming",  # 1 when setpoints were sent this period (0: shadow mode or handed back)
    "offboard",  # 1 when the vehicle's last heartbeat said OFFBOARD
    "round_trip_s",  # the link's round trip by MAVLink TIMESYNC (median of the latest; NaN before one)
    "prediction_s",  # how far ahead the measured state was predicted before the solve (0: not)
)

# Noisy sensor view of the flight (what a real log would hold); sysid reads this.
SENSORS = "/fwctl/sensors"
SENSORS_SCHEMA = "fwctl.Sensors"
SENSORS_FIELDS = (
    "qw", "qx", "qy", "qz",
    "gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s",
    "accel_x_m_s2", "accel_y_m_s2", "accel_z_m_s2",
    "north_m", "east_m", "down_m", "vn_m_s", "ve_m_s", "vd_m_s",
    "airspeed_m_s", "wind_n_m_s", "wind_e_m_s", "wind_d_m_s", "rho_kg_m3",
    "delta_t", "delta_e_rad", "delta_a_rad", "delta_r_rad",
)

# Air data, magnetometer and GNSS of the flight (what PX4 logs besides the IMU and the estimate);
# the ULog and tlog exports read them. Pressures Pa, temperatures °C, field Gauss (body FRD).
SENSORS_AUX = "/fwctl/sensors_aux"
SENSORS_AUX_SCHEMA = "fwctl.SensorsAux"
SENSORS_AUX_FIELDS = (
    "baro_pressure_pa", "baro_temperature_c", "baro_altitude_m",
    "diff_pressure_pa", "air_temperature_c",
    "mag_x_gauss", "mag_y_gauss", "mag_z_gauss",
)
# One row per GNSS fix (at the receiver's rate, ``sample_t_s`` = the time the fix describes, one
# latency before the row's time).
GNSS = "/fwctl/gnss"
GNSS_SCHEMA = "fwctl.Gnss"
GNSS_FIELDS = (
    "lat_deg", "lon_deg", "alt_m", "vn_m_s", "ve_m_s", "vd_m_s",
    "eph_m", "epv_m", "satellites", "fix_type", "sample_t_s",
)
METADATA_SENSORS = "fwctl.sensors"  # geodetic origin (home) of the flight and the sensor set-up

# --- plan artifacts ------------------------------------------------------------------------------
PLAN_GEOMETRY = "/plan/geometry"  # fwctl.PlanGeometry: one message, control points + segment data
PLAN_FEASIBILITY = "/plan/feasibility"  # fwctl.Feasibility: one message
PLAN_REFERENCE = "/plan/reference"  # fwctl.Reference rows, dense samples along the plan

# --- sysid report artifacts (sysid.mcap) ---------------------------------------------------------
SYSID_FIT = "/sysid/fit"  # one row per sample: measured, fitted, residual per coefficient group
SYSID_FIT_SCHEMA = "fwctl.SysidFit"
SYSID_TABLE = "/sysid/table"  # one message: the coefficient table and summary as a JSON string
SYSID_TABLE_SCHEMA = "fwctl.SysidTable"

# --- metadata / attachments ----------------------------------------------------------------------
METADATA_RUN = "fwctl.run"  # command line, fwctl version, kind (plan|sim|sysid), aircraft name
ATTACHMENT_AIRCRAFT = "aircraft.toml"
ATTACHMENT_SCENARIO = "scenario.toml"
