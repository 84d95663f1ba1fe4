"""from-jsbsim: the converted aircraft against JSBSim itself (trim and an open-loop replay), and the
command that writes the shipped files."""

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from fwctl.aircraft import load_aircraft
from fwctl.cli.main import cli
from fwctl.jsbsim.bridge import JSBSimBridge
from fwctl.jsbsim.model_files import resolve_model
from fwctl.jsbsim.trim import DEFAULT_ALTITUDE_M, jsbsim_simple_trim
from fwctl.model.dynamics import Model
from fwctl.model.layout import INPUT, STATE, rotation_from_state
from fwctl.model.trim import trim

AIRCRAFT = [("c172p", "c172p"), ("j3cub", "J3Cub")]  # shipped name, JSBSim model
LATITUDE_DEG = 45.0  # the conversion's (fwctl.jsbsim.flight.DEFAULT_LATITUDE_DEG)


@pytest.fixture(scope="module", params=AIRCRAFT, ids=[a for a, _ in AIRCRAFT])
def pair(request):
    name, model = request.param
    ac = load_aircraft(name)
    bridge = JSBSimBridge(resolve_model(model), home_lla=(LATITUDE_DEG, 0.0, 0.0))
    theirs = jsbsim_simple_trim(bridge, ac.envelope.cruise_airspeed_m_s, altitude_m=DEFAULT_ALTITUDE_M)
    return ac, bridge, theirs


def test_fwctl_trim_of_the_converted_aircraft_is_jsbsims_trim(pair):
    ac, _, theirs = pair
    ours = trim(ac, ac.envelope.cruise_airspeed_m_s)
    d_alpha = math.degrees(ours.alpha - theirs.alpha)
    d_elev = math.degrees(ours.u[INPUT.index("delta_e")] - theirs.u[INPUT.index("delta_e")])
    d_thr = ours.u[INPUT.index("delta_t")] - theirs.u[INPUT.index("delta_t")]
    print(f"{ac.name}: trim differences alpha {d_alpha:+.4f} deg, elevator {d_elev:+.4f} deg, throttle {d_thr:+.5f}")
    assert abs(d_alpha) < 0.3 and abs(d_elev) < 0.5 and abs(d_thr) < 0.03


def test_open_loop_replay_stays_with_jsbsim(pair):
    """Both models from JSBSim's trim, the same inputs for 2 s: trim plus an elevator doublet
    (±1°) and an aileron doublet (±2°); position within 2 m, attitude within 3°."""
    ac, bridge, theirs = pair
    x0 = theirs.x.copy()
    x0[STATE.slice("p")] = [0.0, 0.0, -DEFAULT_ALTITUDE_M]  # home at sea level
    u0 = theirs.u.copy()
    bridge.initialize(x0, u0)
    model, x, dt = Model(ac), x0.copy(), bridge.dt_s
    pos_err, att_err, q_max = [], [], 0.0
    for k in range(int(round(2.0 / dt))):
        t, u = k * dt, u0.copy()
        u[INPUT.index("delta_e")] += math.radians(1.0) * ((0.2 <= t < 0.7) - (0.7 <= t < 1.2))
        u[INPUT.index("delta_a")] += math.radians(2.0) * ((1.0 <= t < 1.3) - (1.3 <= t < 1.6))
        bridge.set_inputs(u)
        bridge.run(1)
        x = model.step(x, u, h=dt)
        xj = bridge.state()
        q_max = max(q_max, abs(STATE.get(xj, "omega")[1] - STATE.get(x0, "omega")[1]))
        pos_err.append(np.linalg.norm(STATE.get(xj, "p") - STATE.get(x, "p")))
        rel = rotation_from_state(xj).T @ rotation_from_state(x)
        att_err.append(math.degrees(math.acos(min(1.0, max(-1.0, (np.trace(rel) - 1) / 2)))))
    assert q_max > math.radians(1.0)  # the elevator doublet did pitch JSBSim's aircraft
    print(f"{ac.name}: replay max position error {max(pos_err):.3f} m, attitude error {max(att_err):.3f} deg")
    assert max(pos_err) < 2.0 and max(att_err) < 3.0


def test_the_shipped_file_is_what_the_command_writes(tmp_path):
    out = tmp_path / "j3cub.toml"
    res = CliRunner().invoke(cli, ["aircraft", "from-jsbsim", "J3Cub", "-o", str(out), "--format", "json"])
    assert res.exit_code == 0, res.output
    report = json.loads(res.output)
    shipped = load_aircraft("j3cub")
    # the same file: every line equal, numbers to 1e-9 (the fits' last digits follow the BLAS and CPU)
    ours, theirs = out.read_text().splitlines(), open(shipped.path, encoding="utf-8").read().splitlines()
    assert len(ours) == len(theirs)
    for a, b in zip(ours, theirs):
        ka, _, va = a.partition(" = ")
        kb, _, vb = b.partition(" = ")
        try:
            fa, fb = float(va), float(vb)
        except ValueError:
            assert a == b
        else:
            assert ka == kb and fa == pytest.approx(fb, rel=1e-9, abs=1e-12), (a, b)
    ac = load_aircraft(out)
    assert ac.propulsion.model == "polynomial" and ac.actuator_map.jsbsim.defined
    # the JSBSim facts the file must carry: mass and geometry of J3Cub.xml, the elevator range of its FCS
    assert ac.geometry.wing_area_m2 == pytest.approx(178.5 * 0.3048**2)
    assert ac.actuators.elevator_max_deg == pytest.approx(math.degrees(0.14), abs=1e-3)
    assert {s["name"] for s in report["unexpressed"]} >= {"alpha_dot", "propeller_moments", "tables", "ground_effect"}
    assert abs(report["fwctl_trim"]["alpha_deg"] - report["trim"]["alpha_deg"]) < 0.3


def test_an_unknown_model_is_one_line_and_exit_2(tmp_path):
    res = CliRunner().invoke(cli, ["aircraft", "from-jsbsim", "c173", "-o", str(tmp_path / "x.toml")])
    assert res.exit_code == 2 and "no JSBSim aircraft named 'c173'" in res.output
    assert not (tmp_path / "x.toml").exists()
