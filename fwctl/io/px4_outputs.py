"""PX4's output configuration of a fixed wing (control allocation, PX4 ≥ 1.13) and the servo
PWM it produces, used by the ULog and tlog exports and by readers of those logs.

Parameters (names and values as in PX4-Autopilot's ``src/modules/control_allocator/module.yaml``
and ``src/lib/mixer_module/output_functions.yaml`` / ``module.yaml``):

* ``CA_AIRFRAME`` = 1 (fixed wing); ``CA_ROTOR_COUNT`` = 1, ``CA_ROTOR0_AX`` = 1 (a pusher/puller
  along body x); ``CA_SV_CS_COUNT`` = 4 and per surface i ``CA_SV_CS{i}_TYPE`` (1 left aileron,
  2 right aileron, 3 elevator, 4 rudder) with its torque ``CA_SV_CS{i}_TRQ_R/P/Y`` (−0.5, +0.5 roll;
  +1 pitch; +1 yaw, PX4's defaults for those types);
* ``PWM_MAIN_FUNC{n}``: the function of output MAIN n (101 = Motor 1, 201 + i = Servo i + 1);
  ``PWM_MAIN_MIN{n}``, ``PWM_MAIN_MAX{n}``, ``PWM_MAIN_CENT{n}`` (µs, CENT from PX4 1.15),
  ``PWM_MAIN_DIS{n}`` (disarmed), ``PWM_MAIN_FAIL{n}`` (failsafe), ``PWM_MAIN_REV`` (bitmask of
  reversed outputs, bit n − 1 for MAIN n).

Layout written here (:data:`PX4_FIXED_WING_LAYOUT`): MAIN1 left aileron, MAIN2 right aileron,
MAIN3 elevator, MAIN4 rudder (Servo 1–4), MAIN5 the motor. Servo values are the allocation's
normalised outputs: left aileron −roll, right aileron +roll, elevator +pitch, rudder +yaw (PX4
controls: +roll right wing down, +pitch nose up, +yaw nose right), mapped to PWM linearly on
each side of CENT (MIN at −1, MAX at +1); the motor's [0, 1] to [MIN, MAX].
"""

from __future__ import annotations

import numpy as np

PX4_FUNCTION_MOTOR1 = 101
PX4_FUNCTION_SERVO1 = 201
PX4_SURFACE_LEFT_AILERON, PX4_SURFACE_RIGHT_AILERON, PX4_SURFACE_ELEVATOR, PX4_SURFACE_RUDDER = 1, 2, 3, 4

#: (MAIN output, function, surface type or None for the motor, torque (roll, pitch, yaw))
PX4_FIXED_WING_LAYOUT = (
    (1, PX4_FUNCTION_SERVO1 + 0, PX4_SURFACE_LEFT_AILERON, (-0.5, 0.0, 0.0)),
    (2, PX4_FUNCTION_SERVO1 + 1, PX4_SURFACE_RIGHT_AILERON, (0.5, 0.0, 0.0)),
    (3, PX4_FUNCTION_SERVO1 + 2, PX4_SURFACE_ELEVATOR, (0.0, 1.0, 0.0)),
    (4, PX4_FUNCTION_SERVO1 + 3, PX4_SURFACE_RUDDER, (0.0, 0.0, 1.0)),
    (5, PX4_FUNCTION_MOTOR1, None, None),
)
PWM_MIN_US, PWM_MAX_US, PWM_CENTER_US = 1000, 2000, 1500
PWM_MOTOR_DISARMED_US = 900
N_MAIN_OUTPUTS = 8


def px4_output_params(has_rudder: bool = True) -> dict[str, int | float]:
    """The PX4 parameters of :data:`PX4_FIXED_WING_LAYOUT` (module docstring); without a rudder
    the rudder surface and MAIN4 are left unassigned (function 0)."""
    p: dict[str, int | float] = {"CA_AIRFRAME": 1, "CA_ROTOR_COUNT": 1, "CA_ROTOR0_AX": 1.0,
                                 "CA_ROTOR0_AY": 0.0, "CA_ROTOR0_AZ": 0.0, "PWM_MAIN_REV": 0}
    surfaces = [row for row in PX4_FIXED_WING_LAYOUT if row[2] is not None
                and (has_rudder or row[2] != PX4_SURFACE_RUDDER)]
    p["CA_SV_CS_COUNT"] = len(surfaces)
    for i, (_, _, typ, trq) in enumerate(surfaces):
        p[f"CA_SV_CS{i}_TYPE"] = typ
        p[f"CA_SV_CS{i}_TRQ_R"], p[f"CA_SV_CS{i}_TRQ_P"], p[f"CA_SV_CS{i}_TRQ_Y"] = (float(x) for x in trq)
        p[f"CA_SV_CS{i}_TRIM"] = 0.0
    servo_index = {typ: i for i, (_, _, typ, _) in enumerate(surfaces)}
    for n in range(1, N_MAIN_OUTPUTS + 1):
        row = next((r for r in PX4_FIXED_WING_LAYOUT if r[0] == n), None)
        if row is None or (row[2] is not None and row[2] not in servo_index):
            func = 0
        else:
            func = PX4_FUNCTION_MOTOR1 if row[2] is None else PX4_FUNCTION_SERVO1 + servo_index[row[2]]
        p[f"PWM_MAIN_FUNC{n}"] = func
        p[f"PWM_MAIN_MIN{n}"] = PWM_MIN_US
        p[f"PWM_MAIN_MAX{n}"] = PWM_MAX_US
        p[f"PWM_MAIN_CENT{n}"] = PWM_CENTER_US
        motor = func == PX4_FUNCTION_MOTOR1
        p[f"PWM_MAIN_DIS{n}"] = PWM_MOTOR_DISARMED_US if motor else PWM_CENTER_US
        p[f"PWM_MAIN_FAIL{n}"] = PWM_MOTOR_DISARMED_US if motor else PWM_CENTER_US
    return p


def servo_values(controls: np.ndarray, params: dict) -> tuple[np.ndarray, np.ndarray]:
    """(servos (n, CA_SV_CS_COUNT) in [−1, 1], motor (n,) in [0, 1]) of normalised PX4 controls
    (n, 4) roll, pitch, yaw, throttle through the surfaces' torques ``CA_SV_CS{i}_TRQ_*``
    (for a single-axis surface: its torque's sign times the control, PX4's allocation of the
    default fixed-wing effectiveness)."""
    c = np.asarray(controls, dtype=float).reshape(-1, 4)
    k = int(params.get("CA_SV_CS_COUNT", 0))
    servos = np.zeros((len(c), k))
    for i in range(k):
        trq = np.array([params.get(f"CA_SV_CS{i}_TRQ_{a}", 0.0) for a in "RPY"], dtype=float)
        servos[:, i] = c[:, :3] @ np.sign(trq)
    return np.clip(servos, -1.0, 1.0), np.clip(c[:, 3], 0.0, 1.0)


def pwm_from_controls(controls: np.ndarray, params: dict, n_outputs: int = N_MAIN_OUTPUTS) -> np.ndarray:
    """Servo PWM (n, ``n_outputs``) µs of MAIN1.. from normalised PX4 controls (n, 4) through the
    output parameters (:func:`px4_output_params`); an unassigned output reads 0 (not driven)."""
    servos, motor = servo_values(controls, params)
    out = np.zeros((len(motor), n_outputs))
    rev = int(params.get("PWM_MAIN_REV", 0))
    for n in range(1, n_outputs + 1):
        func = int(params.get(f"PWM_MAIN_FUNC{n}", 0))
        lo, hi = float(params[f"PWM_MAIN_MIN{n}"]), float(params[f"PWM_MAIN_MAX{n}"])
        if func == PX4_FUNCTION_MOTOR1:
            v = motor
            out[:, n - 1] = lo + (hi - lo) * (1.0 - v if rev >> (n - 1) & 1 else v)
        elif PX4_FUNCTION_SERVO1 <= func < PX4_FUNCTION_SERVO1 + servos.shape[1]:
            v = servos[:, func - PX4_FUNCTION_SERVO1] * (-1.0 if rev >> (n - 1) & 1 else 1.0)
            cent = float(params.get(f"PWM_MAIN_CENT{n}", 0.5 * (lo + hi)))
            out[:, n - 1] = np.where(v >= 0, cent + v * (hi - cent), cent + v * (cent - lo))
    return np.round(out)


def controls_from_pwm(pwm: np.ndarray, params: dict) -> np.ndarray:
    """Normalised PX4 controls (n, 4) roll, pitch, yaw, throttle from servo PWM (n, ≥ outputs)
    µs of MAIN1.. and the log's output parameters: the inverse of :func:`pwm_from_controls`
    (each axis the mean of the surfaces acting on it, signed by their torques)."""
    p = np.asarray(pwm, dtype=float)
    n = len(p)
    k = int(params.get("CA_SV_CS_COUNT", 0))
    rev = int(params.get("PWM_MAIN_REV", 0))
    acc, cnt = np.zeros((n, 3)), np.zeros(3)
    thr = np.zeros(n)
    for ch in range(1, p.shape[1] + 1):
        func = int(params.get(f"PWM_MAIN_FUNC{ch}", 0))
        if func == 0 or f"PWM_MAIN_MIN{ch}" not in params:
            continue
        lo, hi = float(params[f"PWM_MAIN_MIN{ch}"]), float(params[f"PWM_MAIN_MAX{ch}"])
        x = p[:, ch - 1]
        if func == PX4_FUNCTION_MOTOR1:
            v = np.clip((x - lo) / max(hi - lo, 1.0), 0.0, 1.0)
            thr = 1.0 - v if rev >> (ch - 1) & 1 else v
        elif PX4_FUNCTION_SERVO1 <= func < PX4_FUNCTION_SERVO1 + k:
            i = func - PX4_FUNCTION_SERVO1
            cent = float(params.get(f"PWM_MAIN_CENT{ch}", 0.5 * (lo + hi)))
            v = np.where(x >= cent, (x - cent) / max(hi - cent, 1.0), (x - cent) / max(cent - lo, 1.0))
            v = v * (-1.0 if rev >> (ch - 1) & 1 else 1.0)
            trq = np.sign([params.get(f"CA_SV_CS{i}_TRQ_{a}", 0.0) for a in "RPY"])
            for a in range(3):
                if trq[a] != 0:
                    acc[:, a] += trq[a] * v
                    cnt[a] += 1
    axes = acc / np.maximum(cnt, 1)
    return np.column_stack([axes, thr])
