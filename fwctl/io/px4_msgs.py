"""PX4 uORB message definitions that fwctl writes (ULog export) and reads (ROS 2 bags).

Each definition is the field list of PX4-Autopilot's ``msg/<Name>.msg`` (field types and names in
file order; comments and constants dropped), copied from PX4-Autopilot ``main`` (2025). The same
text is what ``px4_msgs`` (the ROS 2 package generated from those files) carries as the ``ros2msg``
schema of ``px4_msgs/msg/<Name>``, so one definition serves the ULog ``F`` format messages and
the ROS 2 bag schemas.

:data:`TOPIC_MESSAGES` maps every topic fwctl exports to its message; ``*_groundtruth`` topics
share the message of the estimate, as in PX4 (``# TOPICS`` lines of the .msg files).

:data:`FLIGHT_REVIEW_FIELDS` lists fields that PX4 removed from the message definitions but that
PX4 Flight Review (``app/plot_app/configured_plots.py``) still reads: without them its Airspeed
figure is dropped. The ULog export appends them after the current fields; ROS 2 schemas do not
carry them.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

_DEFINITIONS: dict[str, str] = {
    "VehicleAttitude": """
uint64 timestamp
uint64 timestamp_sample
float32[4] q
float32[4] delta_q_reset
uint8 quat_reset_counter
""",
    "VehicleAngularVelocity": """
uint64 timestamp
uint64 timestamp_sample
float32[3] xyz
float32[3] xyz_derivative
""",
    "VehicleAcceleration": """
uint64 timestamp
uint64 timestamp_sample
float32[3] xyz
""",
    "SensorCombined": """
uint64 timestamp
float32[3] gyro_rad
uint32 gyro_integral_dt
int32 accelerometer_timestamp_relative
float32[3] accelerometer_m_s2
uint32 accelerometer_integral_dt
uint8 accelerometer_clipping
uint8 gyro_clipping
uint8 accel_calibration_count
uint8 gyro_calibration_count
""",
    "VehicleLocalPosition": """
uint64 timestamp
uint64 timestamp_sample
bool xy_valid
bool z_valid
bool v_xy_valid
bool v_z_valid
float32 x
float32 y
float32 z
float32[2] delta_xy
uint8 xy_reset_counter
float32 delta_z
uint8 z_reset_counter
float32 vx
float32 vy
float32 vz
float32 z_deriv
float32[2] delta_vxy
uint8 vxy_reset_counter
float32 delta_vz
uint8 vz_reset_counter
float32 ax
float32 ay
float32 az
float32 heading
float32 heading_var
float32 unaided_heading
float32 delta_heading
uint8 heading_reset_counter
bool heading_good_for_control
float32 tilt_var
bool xy_global
bool z_global
uint64 ref_timestamp
float64 ref_lat
float64 ref_lon
float32 ref_alt
float32 dist_bottom
float32 dist_bottom_var
bool dist_bottom_valid
uint8 dist_bottom_sensor_bitfield
float32 eph
float32 epv
float32 evh
float32 evv
bool dead_reckoning
float32 vxy_max
float32 vz_max
float32 hagl_min
float32 hagl_max
""",
    "VehicleGlobalPosition": """
uint64 timestamp
uint64 timestamp_sample
float64 lat
float64 lon
float32 alt
float32 alt_ellipsoid
bool lat_lon_valid
bool alt_valid
bool alt_ellipsoid_valid
float32 delta_alt
float32 delta_terrain
uint8 lat_lon_reset_counter
uint8 alt_reset_counter
uint8 terrain_reset_counter
float32 eph
float32 epv
float32 terrain_alt
bool terrain_alt_valid
bool dead_reckoning
""",
    "SensorGps": """
uint64 timestamp
uint64 timestamp_sample
uint32 device_id
float64 latitude_deg
float64 longitude_deg
float64 altitude_msl_m
float64 altitude_ellipsoid_m
float32 s_variance_m_s
float32 c_variance_rad
uint8 fix_type
float32 eph
float32 epv
float32 hdop
float32 vdop
int32 noise_per_ms
uint16 automatic_gain_control
uint8 jamming_state
int32 jamming_indicator
uint8 spoofing_state
uint8 authentication_state
float32 vel_m_s
float32 vel_n_m_s
float32 vel_e_m_s
float32 vel_d_m_s
float32 cog_rad
bool vel_ned_valid
int32 timestamp_time_relative
uint64 time_utc_usec
uint8 satellites_used
uint32 system_error
float32 heading
float32 heading_offset
float32 heading_accuracy
float32 rtcm_injection_rate
uint8 selected_rtcm_instance
bool rtcm_crc_failed
uint8 rtcm_msg_used
float32 antenna_offset_x
float32 antenna_offset_y
float32 antenna_offset_z
""",
    "SensorBaro": """
uint64 timestamp
uint64 timestamp_sample
uint32 device_id
float32 pressure
float32 temperature
uint32 error_count
""",
    "DifferentialPressure": """
uint64 timestamp
uint64 timestamp_sample
uint32 device_id
float32 differential_pressure_pa
float32 temperature
uint32 error_count
""",
    "VehicleMagnetometer": """
uint64 timestamp
uint64 timestamp_sample
uint32 device_id
float32[3] magnetometer_ga
uint8 calibration_count
""",
    "Airspeed": """
uint64 timestamp
uint64 timestamp_sample
float32 indicated_airspeed_m_s
float32 true_airspeed_m_s
float32 confidence
""",
    "AirspeedValidated": """
uint64 timestamp
float32 indicated_airspeed_m_s
float32 calibrated_airspeed_m_s
float32 true_airspeed_m_s
float32 calibrated_ground_minus_wind_m_s
float32 cal_airspeed_synth_m_s
int8 airspeed_source
float32 airspeed_derivative_filtered
float32 throttle_filtered
float32 pitch_filtered
""",
    "Wind": """
uint64 timestamp
uint64 timestamp_sample
float32 windspeed_north
float32 windspeed_east
float32 variance_north
float32 variance_east
float32 tas_innov
float32 tas_innov_var
float32 beta_innov
float32 beta_innov_var
""",
    "VehicleAirData": """
uint64 timestamp
uint64 timestamp_sample
uint32 baro_device_id
float32 baro_alt_meter
float32 baro_pressure_pa
float32 ambient_temperature
uint8 temperature_source
float32 rho
uint8 calibration_count
""",
    "TecsStatus": """
uint64 timestamp
float32 altitude_sp
float32 altitude_sp_filtered
float32 height_rate_setpoint
float32 height_rate
float32 equivalent_airspeed_sp
float32 true_airspeed_sp
float32 true_airspeed_filtered
float32 true_airspeed_derivative_sp
float32 true_airspeed_derivative
float32 true_airspeed_derivative_raw
float32 total_energy_rate_sp
float32 total_energy_rate
float32 total_energy_balance_rate_sp
float32 total_energy_balance_rate
float32 throttle_integ
float32 pitch_integ
float32 throttle_sp
float32 pitch_sp_rad
float32 throttle_trim
uint8 mode
""",
    "VehicleAttitudeSetpoint": """
uint64 timestamp
float32 roll_body
float32 pitch_body
float32 yaw_body
float32 yaw_sp_move_rate
float32[4] q_d
float32[3] thrust_body
bool reset_integral
bool fw_control_yaw_wheel
""",
    "VehicleRatesSetpoint": """
uint64 timestamp
float32 roll
float32 pitch
float32 yaw
float32[3] thrust_body
bool reset_integral
""",
    "VehicleLocalPositionSetpoint": """
uint64 timestamp
float32 x
float32 y
float32 z
float32 yaw
float32 yawspeed
float32 vx
float32 vy
float32 vz
float32[3] acceleration
float32[3] jerk
float32[3] thrust
""",
    "VehicleTorqueSetpoint": """
uint64 timestamp
uint64 timestamp_sample
float32[3] xyz
float32[3] filtered_xyz
float32[3] g1_term
float32[3] g2_term
float32[3] delta_xyz
""",
    "VehicleThrustSetpoint": """
uint64 timestamp
uint64 timestamp_sample
float32[3] xyz
""",
    "ActuatorServos": """
uint64 timestamp
uint64 timestamp_sample
float32[15] control
""",
    "ActuatorMotors": """
uint64 timestamp
uint64 timestamp_sample
uint16 reversible_flags
float32[12] control
""",
    "VehicleStatus": """
uint64 timestamp
uint64 armed_time
uint64 takeoff_time
uint8 arming_state
uint8 latest_arming_reason
uint8 latest_disarming_reason
uint64 nav_state_timestamp
uint8 nav_state_user_intention
uint8 nav_state
uint8 executor_in_charge
uint32 valid_nav_states_mask
uint32 can_set_nav_states_mask
uint16 failure_detector_status
uint8 hil_state
uint8 vehicle_type
bool failsafe
bool failsafe_and_user_took_over
uint8 failsafe_defer_state
bool emergency_declared
bool gcs_connection_lost
uint8 gcs_connection_lost_counter
bool high_latency_data_link_lost
bool is_vtol
bool is_vtol_tailsitter
bool in_transition_mode
bool in_transition_to_fw
uint8 system_type
uint8 system_id
uint8 component_id
bool safety_button_available
bool safety_off
bool power_input_valid
bool usb_connected
bool open_drone_id_system_present
bool open_drone_id_system_healthy
bool parachute_system_present
bool parachute_system_healthy
bool avoidance_system_required
bool avoidance_system_valid
bool rc_calibration_in_progress
bool calibration_enabled
bool pre_flight_checks_pass
""",
    "HomePosition": """
uint64 timestamp
float64 lat
float64 lon
float32 alt
float32 x
float32 y
float32 z
float32 yaw
bool valid_alt
bool valid_hpos
bool valid_lpos
bool manual_home
uint32 update_count
""",
}

#: Topic -> message name of every topic of the ULog export (snake-case message names, as PX4).
TOPIC_MESSAGES: dict[str, str] = {
    "vehicle_attitude": "VehicleAttitude",
    "vehicle_attitude_groundtruth": "VehicleAttitude",
    "vehicle_angular_velocity": "VehicleAngularVelocity",
    "vehicle_angular_velocity_groundtruth": "VehicleAngularVelocity",
    "vehicle_acceleration": "VehicleAcceleration",
    "sensor_combined": "SensorCombined",
    "vehicle_local_position": "VehicleLocalPosition",
    "vehicle_local_position_groundtruth": "VehicleLocalPosition",
    "vehicle_global_position": "VehicleGlobalPosition",
    "vehicle_global_position_groundtruth": "VehicleGlobalPosition",
    "vehicle_gps_position": "SensorGps",
    "sensor_baro": "SensorBaro",
    "differential_pressure": "DifferentialPressure",
    "vehicle_magnetometer": "VehicleMagnetometer",
    "airspeed": "Airspeed",
    "airspeed_validated": "AirspeedValidated",
    "wind": "Wind",
    "vehicle_air_data": "VehicleAirData",
    "tecs_status": "TecsStatus",
    "vehicle_attitude_setpoint": "VehicleAttitudeSetpoint",
    "vehicle_rates_setpoint": "VehicleRatesSetpoint",
    "vehicle_local_position_setpoint": "VehicleLocalPositionSetpoint",
    "vehicle_torque_setpoint": "VehicleTorqueSetpoint",
    "vehicle_thrust_setpoint": "VehicleThrustSetpoint",
    "actuator_servos": "ActuatorServos",
    "actuator_motors": "ActuatorMotors",
    "vehicle_status": "VehicleStatus",
    "home_position": "HomePosition",
}

#: Fields Flight Review still reads that current PX4 messages no longer have (module docstring).
FLIGHT_REVIEW_FIELDS: dict[str, tuple[tuple[str, str, int], ...]] = {
    "VehicleGlobalPosition": (("float32", "vel_n", 0), ("float32", "vel_e", 0), ("float32", "vel_d", 0)),
    "AirspeedValidated": (("bool", "airspeed_sensor_measurement_valid", 0),
                          ("float32", "true_ground_minus_wind_m_s", 0)),
}

_FIELD_RE = re.compile(r"^([a-z0-9]+)(?:\[(\d+)\])?\s+([A-Za-z_][A-Za-z0-9_]*)$")

#: .msg primitive type -> ULog type name
ULOG_TYPE = {"bool": "bool", "int8": "int8_t", "uint8": "uint8_t", "int16": "int16_t",
             "uint16": "uint16_t", "int32": "int32_t", "uint32": "uint32_t", "int64": "int64_t",
             "uint64": "uint64_t", "float32": "float", "float64": "double"}


@dataclass(frozen=True)
class MessageDefinition:
    """One PX4 message: ``name`` (CamelCase, as the .msg file), ``fields`` ((type, name,
    array length or 0), ...) in file order, ``timestamp`` first."""

    name: str
    fields: tuple[tuple[str, str, int], ...]

    @property
    def snake_name(self) -> str:
        """The uORB / ULog format name (``VehicleLocalPosition`` -> ``vehicle_local_position``)."""
        return re.sub(r"(?<!^)(?=[A-Z])", "_", self.name).lower()

    @property
    def ros2_type(self) -> str:
        """The ROS 2 type name of px4_msgs (``px4_msgs/msg/<Name>``)."""
        return f"px4_msgs/msg/{self.name}"

    def ros2msg(self) -> str:
        """The definition as ROS 2 ``.msg`` text (the ``ros2msg`` schema of a bag)."""
        return "".join(f"{t}{f'[{n}]' if n else ''} {name}\n" for t, name, n in self.fields)

    def field_names(self) -> list[str]:
        """Flat field names as pyulog reports them (arrays as ``name[i]``)."""
        out = []
        for _, name, n in self.fields:
            out.extend([f"{name}[{i}]" for i in range(n)] if n else [name])
        return out


def _parse(name: str, text: str) -> MessageDefinition:
    fields = []
    for line in text.strip().splitlines():
        m = _FIELD_RE.match(line.strip())
        if m is None or m.group(1) not in ULOG_TYPE:
            raise ValueError(f"{name}: cannot parse field line {line!r}")
        fields.append((m.group(1), m.group(3), int(m.group(2) or 0)))
    if fields[0][:2] != ("uint64", "timestamp"):
        raise ValueError(f"{name}: the first field must be uint64 timestamp")
    return MessageDefinition(name, tuple(fields))


MESSAGES: dict[str, MessageDefinition] = {n: _parse(n, t) for n, t in _DEFINITIONS.items()}


def message_of(topic: str) -> MessageDefinition:
    """The message definition of an exported topic (KeyError for others)."""
    return MESSAGES[TOPIC_MESSAGES[topic]]


def ulog_fields(topic: str) -> tuple[tuple[str, str, int], ...]:
    """The fields the ULog export writes for ``topic``: the message's fields plus the
    :data:`FLIGHT_REVIEW_FIELDS` of its message."""
    msg = message_of(topic)
    return msg.fields + FLIGHT_REVIEW_FIELDS.get(msg.name, ())


def field_count(topic: str, field: str) -> int:
    """The array length of ``topic``'s field ``field`` (0 for a scalar; KeyError when absent)."""
    for _, name, count in ulog_fields(topic):
        if name == field:
            return count
    raise KeyError(f"{topic} has no field {field}")
