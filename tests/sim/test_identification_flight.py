"""Identification flights: the manoeuvre library, the airspeed schedule, the air-data/GNSS
sensors, and the flight written as ULog and tlog and read back against the flight MCAP."""

import math
import warnings

import numpy as np
import pytest

from fwctl.aircraft import load_aircraft
from fwctl.errors import ConfigError
from fwctl.io import topics
from fwctl.io.logs import read_log
from fwctl.io.mcap import read_artifact
from fwctl.io.px4_export import export_px4_ulog
from fwctl.io.px4_outputs import controls_from_pwm, pwm_from_controls, px4_output_params
from fwctl.io.tlog_export import export_tlog
from fwctl.model.layout import INPUT
from fwctl.sim.closed_loop import Scenario
from fwctl.sim.excitation import (ThrottleSteps, identification_program, mode_pulse_widths, parse_excitation,
                                  schedule_program, surface_amplitudes)
from fwctl.sim.runner import identification_plan, simulate
from fwctl.sim.sensors import AuxiliarySensors, isa_pressure_temperature
from sysid.data import deflections_from_log

R_AIR = 287.05287


@pytest.fixture(scope="module")
def aerosonde():
    return load_aircraft("aerosonde")


def test_names_parse_and_unknown_is_a_config_error():
    assert parse_excitation("none") == () and parse_excitation(None) == ()
    assert parse_excitation("doublet+3211") == ("doublet", "3211")
    with pytest.raises(ConfigError, match="unknown manoeuvre 'wiggle'"):
        parse_excitation("doublet+wiggle")


def test_sequence_flies_each_axis_in_turn_then_throttle(aerosonde):
    prog = identification_program(("sequence",), aerosonde, start_s=2.0, gap_s=3.0)
    got = [(w.name, w.channel) for w in prog.windows]
    axes = ("delta_e", "delta_a", "delta_r")
    assert got == [(n, c) for c in axes for n in ("doublet", "3211", "multisine")] + [("throttle-steps", "delta_t")]
    for a, b in zip(prog.windows, prog.windows[1:]):
        assert b.start_s == pytest.approx(a.end_s + 3.0)
    # only the window's channel moves inside each window, and nothing outside the windows
    t = np.arange(0.0, prog.end_s + 2.0, 0.01)
    u = prog.signal.sample(t)
    for w in prog.windows:
        inside = (t >= w.start_s) & (t < w.end_s)
        others = [INPUT.index(c) for c in INPUT.element_names if c != w.channel]
        assert np.max(np.abs(u[inside][:, INPUT.index(w.channel)])) == pytest.approx(w.amplitude, rel=0.02)
        assert np.all(u[inside][:, others] == 0.0)
    idle = ~np.any([(t >= w.start_s - 0.02) & (t < w.end_s + 0.02) for w in prog.windows], axis=0)
    assert np.all(u[idle] == 0.0)


def test_amplitudes_and_pulses_follow_the_aircraft(aerosonde):
    amp = surface_amplitudes(aerosonde, 2.0)
    assert amp["delta_e"] == pytest.approx(2 * surface_amplitudes(aerosonde)["delta_e"])
    slow, fast = mode_pulse_widths(aerosonde, 15.0), mode_pulse_widths(aerosonde, 30.0)
    assert all(fast[c] <= slow[c] for c in fast)  # faster modes at higher airspeed, shorter pulses
    s = ThrottleSteps(0.1, 1.0, 2.0)
    assert [s.value(x) for x in (0.5, 1.5, 3.5, 5.5, 7.5, 9.5)] == [0.0, 0.1, 0.0, -0.1, 0.0, 0.0]


def test_schedule_segments_scale_amplitudes_and_refuse_outside_envelope(aerosonde):
    prog = schedule_program(("doublet",), aerosonde, (20.0, 30.0), start_s=2.0, settle_s=6.0)
    assert [v for _, v in prog.segments] == [20.0, 30.0] and prog.segments[0][0] == 0.0
    first = [w for w in prog.windows if w.airspeed_m_s == 20.0]
    second = [w for w in prog.windows if w.airspeed_m_s == 30.0]
    assert second[0].start_s == pytest.approx(prog.segments[1][0] + 6.0)
    assert max(w.end_s for w in first) < prog.segments[1][0]
    vc = aerosonde.envelope.cruise_airspeed_m_s
    assert second[0].amplitude == pytest.approx(first[0].amplitude * (vc / 30.0) ** 2)
    with pytest.raises(ConfigError, match="outside the envelope"):
        schedule_program(("doublet",), aerosonde, (5.0,))


def test_air_data_and_gnss_sensors():
    aux = AuxiliarySensors(np.random.default_rng(3))
    rho = 1.2682
    fixes, rows = [], []
    for k in range(300):  # 3 s at 100 Hz, flying north at 25 m/s, climbing 1 m/s
        t = k * 0.01
        truth = {"p_ned": np.array([25.0 * t, 0.0, -100.0 - t]), "v_ned": np.array([25.0, 0.0, -1.0]),
                 "q_wxyz": np.array([1.0, 0.0, 0.0, 0.0]), "rho": rho, "airspeed_meas": 25.0}
        row, fix = aux.measure(t, truth)
        rows.append(row)
        if fix is not None:
            fixes.append((t, fix))
    # GNSS at 10 Hz, each fix describing the position one latency (110 ms) earlier
    dt = np.diff([t for t, _ in fixes])
    assert np.allclose(dt, 0.1, atol=0.011) and 28 <= len(fixes) <= 30
    for t, fix in fixes:
        assert fix["sample_t_s"] == pytest.approx(t - 0.11)
    # the static pressure and air temperature give back the flight's density (baro noise 3 Pa)
    p = np.array([r["baro_pressure_pa"] for r in rows]) - aux.baro_offset
    temp = np.array([r["air_temperature_c"] for r in rows]) + 273.15
    assert np.median(p / (R_AIR * temp)) == pytest.approx(rho, rel=2e-3)
    # 3 m of climb is 3 m of pressure altitude (ISA lapse), within the baro noise
    alt = np.array([r["baro_altitude_m"] for r in rows])
    assert np.mean(alt[-50:]) - np.mean(alt[:50]) == pytest.approx(2.5, abs=0.3)
    assert rows[0]["diff_pressure_pa"] == pytest.approx(0.5 * rho * 25.0**2)
    mag = np.array([[r[f"mag_{a}_gauss"] for a in "xyz"] for r in rows])
    assert np.linalg.norm(mag.mean(axis=0)) == pytest.approx(0.477, abs=0.03)
    p_isa, _ = isa_pressure_temperature(0.0)
    assert p_isa == pytest.approx(101325.0)


def test_px4_output_pwm_round_trip():
    params = px4_output_params(has_rudder=True)
    assert params["PWM_MAIN_FUNC5"] == 101 and params["PWM_MAIN_FUNC1"] == 201 and params["CA_SV_CS2_TYPE"] == 3
    rng = np.random.default_rng(0)
    c = np.column_stack([rng.uniform(-1, 1, (50, 3)), rng.uniform(0, 1, 50)])
    pwm = pwm_from_controls(c, params)
    assert np.all((pwm[:, :5] >= 1000) & (pwm[:, :5] <= 2000)) and np.all(pwm[:, 5:] == 0)
    # a positive roll moves the left aileron's servo down and the right one's up (PX4's torques)
    assert np.all(np.sign(pwm[:, 0] - 1500) == -np.sign(np.round(500 * c[:, 0])))
    assert np.allclose(controls_from_pwm(pwm, params), c, atol=1.5e-3)


def _angle_between(q1, q2):
    d = np.abs(np.sum(q1 * q2, axis=1))
    return 2 * np.arccos(np.clip(d, -1, 1))


@pytest.fixture(scope="module")
def identification_files(tmp_path_factory, aerosonde):
    """A short identification flight at two trim airspeeds on the built-in plant, as MCAP,
    ULog and tlog."""
    d = tmp_path_factory.mktemp("idflight")
    prog = schedule_program(("doublet",), aerosonde, (22.0, 25.0), start_s=1.0, settle_s=1.0, gap_s=0.5)
    plan = identification_plan(aerosonde, (22.0, 25.0))
    scn = Scenario(duration_s=round(prog.end_s + 1.0, 2), seed=4)
    out = simulate(plan, scn, d / "f.mcap", program=prog)
    export_px4_ulog(out.path, aerosonde, d / "f.ulg")
    export_tlog(out.path, aerosonde, d / "f.tlog")
    return prog, read_artifact(out.path), d


def test_the_schedule_changes_the_reference_airspeed_and_is_recorded(identification_files):
    prog, art, _ = identification_files
    ref = art.table(topics.REFERENCE)
    t1 = prog.segments[1][0]
    before, after = ref["airspeed_m_s"][ref["t_s"] < t1], ref["airspeed_m_s"][ref["t_s"] >= t1 + 0.01]
    assert np.all(before == 22.0) and np.all(after == 25.0)
    lines = [m["message"] for _, m in art.messages(topics.LOG) if m["message"].startswith("excite:")]
    assert len(lines) == len(prog.windows) + len(prog.segments)
    assert art.metadata["fwctl.excitation"]["segments"].startswith("[[0.0, 22.0]")
    state = art.table(topics.STATE)
    late = state["t_s"] > prog.end_s - 0.5
    assert np.mean(state["airspeed_m_s"][late]) > 23.5  # flying the faster segment


@pytest.mark.parametrize("fmt", ["ulg", "tlog"])
def test_logs_read_back_against_the_flight(identification_files, aerosonde, fmt):
    prog, art, d = identification_files
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = read_log(d / f"f.{fmt}")
    assert log.vehicle_type == "fixed_wing"
    st, inp = art.table(topics.STATE), art.table(topics.INPUT)
    # ULog time = flight time (+1 s start); tlog time 0 = the first frame, 1 ms before the flight
    shift = {"ulg": 0.0, "tlog": -1e-3}[fmt]
    att = log.series["attitude"]
    t = att.t_s + shift
    q_true = np.column_stack([np.interp(t, st["t_s"], st[f]) for f in topics.QUATERNION_FIELDS])
    err = _angle_between(att.values, q_true / np.linalg.norm(q_true, axis=1, keepdims=True))
    assert np.sqrt(np.mean(err**2)) < 0.012  # attitude noise 3.5e-3 rad per axis (6e-3 rad total)
    rates = log.series["rates"]
    tr = rates.t_s + shift
    w_true = np.column_stack([np.interp(tr, st["t_s"], st[f]) for f in topics.RATE_FIELDS])
    e = rates.values - w_true
    assert np.all(np.abs(e.mean(axis=0)) < 0.03)  # gyro bias σ 8.7e-3 rad/s
    assert np.all(e.std(axis=0) < 0.006)  # gyro white noise 3.4e-3 rad/s
    air = log.series["airspeed"]
    ta = air.t_s + shift
    va = np.interp(ta, st["t_s"], st["airspeed_m_s"])
    assert np.sqrt(np.mean((air.values[:, 0] - va) ** 2)) < 0.45  # airspeed sensor 0.3 m/s
    # air density: the ULog's vehicle_air_data.rho; the tlog's from SCALED_PRESSURE's static pressure
    # and air temperature (0.3 K noise: 0.1 %)
    rho_true = float(np.median(art.table(topics.SENSORS)["rho_kg_m3"]))
    assert np.allclose(log.series["rho"].values[:, 0], rho_true, rtol=5e-3)
    # the wind estimate is horizontal, as PX4 logs and streams it (WIND_COV.wind_z = 0)
    if fmt == "tlog":
        assert np.all(log.series["wind"].values[:, 2] == 0.0)
    # servo -> surface mapping as fwctl sysid does it: the log's PX4 output parameters (tlog:
    # PWM_MAIN_FUNCn and the surfaces' torques; ULog: CA_SV_CS{i}_TYPE of actuator_servos)
    tu, u, rudder = deflections_from_log(log, aerosonde, lambda text: None)
    tu = tu + shift
    assert rudder == aerosonde.has_rudder
    if fmt == "tlog":  # the same as the output functions' own inverse
        u_px4 = aerosonde.actuator_map.px4.from_controls(controls_from_pwm(log.series["servo_pwm"].values, log.params),
                                                         aerosonde.actuators)
        assert np.allclose(u, u_px4)
    u_true = np.column_stack([np.interp(tu, inp["t_s"], inp[f]) for f in topics.INPUT_FIELDS])
    assert np.ptp(u_true[:, INPUT.index("delta_e")]) > 0.1  # the doublets are in the data
    # PWM resolution 1 µs = 0.002 of the half range; the 1 ms clock offset of the tlog at steps
    assert np.median(np.abs(u - u_true), axis=0).max() < 2e-3
    # the manoeuvre windows travel with the log
    if fmt == "ulg":
        import pyulog

        msgs = [m.message for m in pyulog.ULog(str(d / "f.ulg")).logged_messages]
        assert sum(m.startswith("excite:") for m in msgs) == len(prog.windows) + len(prog.segments)
        assert log.params["PWM_MAIN_FUNC5"] == 101
    else:
        assert log.params["PWM_MAIN_FUNC5"] == 101 and log.params["CA_SV_CS0_TRQ_R"] == -0.5


def test_cli_refuses_unknown_manoeuvres_and_airspeeds(tmp_path, fwctl_cli, one_error_line):
    r = fwctl_cli("sim", "--excite", "wiggle", "-o", tmp_path / "o.mcap")
    assert r.code == 2
    one_error_line(r.err, "unknown manoeuvre 'wiggle'")
    r = fwctl_cli("sim", "--excite", "sequence", "--excite-airspeeds", "22,90", "-o", tmp_path / "o.mcap")
    assert r.code == 2
    one_error_line(r.err, "excitation airspeed 90 m/s outside the envelope")
    assert not (tmp_path / "o.mcap").exists()
