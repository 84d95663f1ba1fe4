"""Latency compensation of ``fwctl fly``: the link's round trip from TIMESYNC replies, the state
carried over the dead time by the dynamics core, and the reference that far ahead."""

from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np

from fwctl.aircraft import load_aircraft
from fwctl.link.fly import MAX_PREDICTION_S, StatePredictor
from fwctl.link.telemetry import VehicleTelemetry
from fwctl.model.layout import STATE
from fwctl.model.trim import trim
from fwctl.sim.plant import Plant


def _timesync(tc1: int, ts1: int, system: int = 1):
    return SimpleNamespace(get_srcSystem=lambda: system, get_type=lambda: "TIMESYNC", tc1=tc1, ts1=ts1)


def test_round_trip_is_the_median_of_the_replies_to_our_stamps():
    tel = VehicleTelemetry(1)
    assert np.isnan(tel.round_trip_s)
    now = time.monotonic()
    tel.update(_timesync(0, int((now - 1.0) * 1e9)), now)  # a request (tc1 = 0), not a reply
    assert np.isnan(tel.round_trip_s)
    for rtt in (0.040, 0.042, 0.300, 0.041):  # one late outlier
        tel.update(_timesync(123456789, int((now - rtt) * 1e9)), now)
    assert abs(tel.round_trip_s - 0.0415) < 1e-6
    tel.update(_timesync(1, int((now - 0.04) * 1e9), system=7), now)  # another vehicle's reply
    assert len(tel.round_trips) == 4


def test_prediction_matches_the_plant_over_the_dead_time():
    """Level trimmed flight with a held elevator step: the 4-step RK4 prediction over 50 ms agrees
    with the 1 kHz plant flown under the same held input (not the model's own step: a finer
    integration of the whole period)."""
    aerosonde = load_aircraft("aerosonde")
    tr = trim(aerosonde, 22.0)
    x0 = tr.x.copy()
    u = tr.u.copy()
    u[1] += np.deg2rad(3.0)  # elevator step: pitch rate builds up over the dead time
    wind = np.array([0.0, 5.0, 0.0])
    plant = Plant(aerosonde, x0, dt_s=0.001, period_s=0.01)
    for _ in range(5):
        plant.step(_Held(u), u, 0.01, lambda dt: wind)
    pred = StatePredictor(aerosonde).predict(x0, u, wind, 0.05)
    assert np.linalg.norm(STATE.get(pred, "p") - STATE.get(plant.x, "p")) < 1e-3
    assert np.abs(STATE.get(pred, "omega") - STATE.get(plant.x, "omega")).max() < 1e-4
    assert np.linalg.norm(STATE.get(pred, "omega") - STATE.get(x0, "omega")) > 1e-2  # something happened
    np.testing.assert_array_equal(StatePredictor(aerosonde).predict(x0, u, wind, 0.0), x0)
    far = StatePredictor(aerosonde).predict(x0, tr.u, np.zeros(3), 10.0)  # trimmed; clamped to 0.2 s
    np.testing.assert_allclose(STATE.get(far, "p"), STATE.get(x0, "p") + STATE.get(x0, "v") * MAX_PREDICTION_S,
                               atol=0.01)


class _Held:
    """Actuators that hold the input exactly (the prediction holds it too)."""

    def __init__(self, u):
        self.u = np.asarray(u, dtype=float)

    def step(self, u_cmd, dt):
        return self.u


def test_the_horizon_ahead_keeps_the_reference_of_now_in_its_first_row(default_plan):
    from fwctl.control.sampling import ReferenceSampler

    w = np.array([0.0, 8.0, 0.0])
    now = ReferenceSampler(default_plan, "wind-aware", horizon_steps=10, dt_s=0.2, s0_m=50.0)
    ahead = ReferenceSampler(default_plan, "wind-aware", horizon_steps=10, dt_s=0.2, s0_m=50.0)
    h0 = now.horizon(0.0, np.zeros(18), w, advance_s=0.01)
    h1 = ahead.horizon(0.0, np.zeros(18), w, advance_s=0.01, ahead_s=0.05)
    for f in ("pn_m", "pe_m", "pd_m", "qw", "qx"):
        if f in h0.reference:
            assert h1.reference[f][0] == h0.reference[f][0], f
    assert h1.horizon.x_ref.shape == h0.horizon.x_ref.shape and h1.horizon.u_ref.shape == h0.horizon.u_ref.shape
    np.testing.assert_allclose(h1.s_nodes, h0.s_nodes + h0.progress_speed_m_s * 0.05, atol=1e-9)
    assert now.s == ahead.s  # the target itself advances as before
