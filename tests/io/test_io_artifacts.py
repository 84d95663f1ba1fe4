"""The one home of each fwctl artifact in ``fwctl.io``: what the writer puts in a flight or sysid
MCAP comes back from the reader; one renderer of label values."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from fwctl.aircraft import load_aircraft
from fwctl.io import topics
from fwctl.io.flight_artifact import SIM_SUMMARY, FlightRecorder, FlightRun, load_flight
from fwctl.io.mcap import read_artifact
from fwctl.io.sysid_report import GroupFitSeries, SysidReport, fit_fields, write_sysid_report
from fwctl.model.layout import make_state
from fwctl.score.flight import label_text

DT = 0.1
V = 20.0


@pytest.fixture(scope="module")
def aerosonde():
    return load_aircraft("aerosonde")


def _plan_table(n: int = 101) -> dict[str, np.ndarray]:
    """A straight plan north at V m/s, 100 m up, level attitude (fwctl.Reference columns)."""
    t = np.arange(n) * 0.2
    table = {f: np.zeros(n) for f in topics.REFERENCE_FIELDS}
    table.update(t_s=t, s_m=V * t, north_m=V * t, down_m=np.full(n, -100.0), qw=np.ones(n),
                 vn_m_s=np.full(n, V), airspeed_m_s=np.full(n, V))
    return table


def _step(k: int, plan: dict[str, np.ndarray]) -> dict:
    """The keyword arguments of FlightRecorder.record at step k: 1 m east of the plan."""
    t = k * DT
    x = make_state(np.array([V * t, 1.0, -100.0]), np.array([V, 0.0, 0.0]), np.eye(3), np.zeros(3))
    ref = {f: np.array([np.interp(t, plan["t_s"], plan[f])]) for f in topics.REFERENCE_FIELDS}
    result = SimpleNamespace(u=np.array([0.4, -0.05, 0.0, 0.0]), solve_time_s=0.002 + 0.001 * (k % 2),
                             sqp_iterations=2 + k % 3, qp_iterations=10, status=0, cost=1.0,
                             primal_residual=0.0, stationarity=0.0, fallback=k == 3,
                             predicted_states=np.tile(x, (11, 1)))
    meas = SimpleNamespace(airspeed_m_s=V + 0.5, alpha_rad=0.04, beta_rad=0.0,
                           specific_force_body=np.array([0.0, 0.0, -9.81]), omega_dot=np.zeros(3))
    return dict(t=t, x=x, x_hat=x, u_applied=result.u, u_cmd=result.u, omega_sp=np.zeros(3),
                wind=np.array([0.0, 5.0, 0.0]), wind_est=np.array([0.0, 5.0, 0.0]),
                sampled=SimpleNamespace(reference=ref), result=result, meas=meas, sensors=None)


def test_flight_recorder_round_trip(tmp_path, aerosonde):
    plan = _plan_table()
    run = FlightRun(aircraft=aerosonde, labels={"wind_m_s": 5.0, "sampling": "time", "seed": 0},
                    scenario={"duration_s": 2.0}, nmpc={"horizon_steps": 10}, plan={"length_m": 400.0},
                    command_line="fwctl sim --test")
    rec = FlightRecorder(tmp_path / "flight.mcap", run, plan, horizon_every=10, pose_every=5)
    for k in range(20):
        rec.record(**_step(k, plan))
    rec.log(0.3, "NMPC fallback at t = 0.30 s")
    rec.write_summary({"steps": 20, "interrupted": False})
    path = rec.close()
    assert path == tmp_path / "flight.mcap" and not (tmp_path / "flight.mcap.partial").exists()

    art = read_artifact(path)
    assert art.kind == "sim" and art.metadata[topics.METADATA_RUN]["command_line"] == "fwctl sim --test"
    assert art.metadata[SIM_SUMMARY] == {"steps": "20", "interrupted": "false"}
    assert set(art.attachments) == {topics.ATTACHMENT_AIRCRAFT, topics.ATTACHMENT_SCENARIO}
    assert art.count(topics.STATE) == 20 and art.count(topics.AIRCRAFT_POSE) == 4
    assert art.count(topics.HORIZON) == 2 and art.count(topics.PLAN_REFERENCE) == plan["t_s"].size
    assert art.count(topics.LOG) == 1

    flight = load_flight(path)
    assert flight.name == "flight"
    assert flight.labels == {"wind_m_s": "5", "sampling": "time", "seed": "0"}
    assert flight.alpha_stall_rad == pytest.approx(aerosonde.alpha_stall_rad)
    np.testing.assert_allclose(flight.input_lower, aerosonde.input_lower)
    np.testing.assert_allclose(flight.t_s, np.arange(20) * DT)
    np.testing.assert_allclose(flight.position_ned[:, 1], 1.0)
    np.testing.assert_allclose(flight.ref_position_ned[:, 1], 0.0)
    np.testing.assert_allclose(flight.ref_s_m, V * flight.t_s)  # on the plan's arc-length scale
    np.testing.assert_allclose(flight.path_s, plan["s_m"])
    np.testing.assert_allclose(flight.airspeed_m_s - flight.ref_airspeed_m_s, 0.5)
    np.testing.assert_allclose(flight.wind_ned[:, 1], 5.0)
    np.testing.assert_allclose(flight.inputs[:, 0], 0.4)
    assert flight.fallback.tolist() == [float(k == 3) for k in range(20)]
    np.testing.assert_allclose(flight.sqp_iterations, [2 + k % 3 for k in range(20)])


def test_flight_recorder_abort_leaves_no_file(tmp_path, aerosonde):
    run = FlightRun(aircraft=aerosonde, labels={}, scenario={}, nmpc={}, plan={})
    rec = FlightRecorder(tmp_path / "gone.mcap", run, _plan_table())
    rec.abort()
    assert list(tmp_path.iterdir()) == []


def test_sysid_report_round_trip(tmp_path, aerosonde):
    t = np.array([-0.01, 0.0, 0.01, 0.02])
    report = SysidReport(
        aircraft=aerosonde, source_log="flight.ulg", t_s=t,
        fits={"C_L": GroupFitSeries(np.array([0.5, 0.6, 0.7, 0.8]), np.array([0.5, 0.5, 0.7, 0.9])),
              "C_m": GroupFitSeries(np.zeros(4), np.full(4, 0.01))},
        airspeed_m_s=np.full(4, 20.0), alpha_rad=np.full(4, 0.05), beta_rad=np.zeros(4),
        summary={"r_squared": {"C_L": 0.9, "C_m": math.inf}})
    with pytest.raises(ValueError):  # the summary must be finite JSON: nothing is written
        write_sysid_report(tmp_path / "bad.mcap", report)
    assert not (tmp_path / "bad.mcap").exists()

    good = SysidReport(**{**report.__dict__, "summary": {"r_squared": {"C_L": 0.9}}})
    path = write_sysid_report(tmp_path / "sysid.mcap", good)
    art = read_artifact(path)
    assert art.kind == "sysid" and art.metadata[topics.METADATA_RUN]["source_log"] == "flight.ulg"
    fit = art.table(topics.SYSID_FIT)
    assert tuple(f for f in fit if f != "t_s") == fit_fields(["C_L", "C_m"])
    np.testing.assert_allclose(fit["t_s"], [0.0, 0.0, 0.01, 0.02])  # negative times at 0
    np.testing.assert_allclose(fit["C_L_residual"], [0.0, 0.1, 0.0, -0.1], atol=1e-15)
    np.testing.assert_allclose(fit["C_m_fitted"], 0.01)
    (_, table), = art.messages(topics.SYSID_TABLE)
    assert json.loads(table["json"]) == {"r_squared": {"C_L": 0.9}}
    (tmp_path / "attached.toml").write_bytes(art.attachments[topics.ATTACHMENT_AIRCRAFT])
    attached = load_aircraft(tmp_path / "attached.toml")
    assert attached.name == "aerosonde" and attached.mass == aerosonde.mass


@pytest.mark.parametrize("value, text", [(4.0, "4"), (4, "4"), (2.5, "2.5"), (True, "true"),
                                         (False, "false"), ("wind-aware", "wind-aware"),
                                         (math.nan, "nan"), (math.inf, "inf")])
def test_label_text(value, text):
    assert label_text(value) == text
