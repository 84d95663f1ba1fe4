"""Values of ``fwctl sitl`` and ``fwctl fly`` options that the hostile-input campaign
(tests/campaign) found accepted: NaN and negative numbers slipped past checks written as
``x <= 0`` (False for NaN). Each is refused in one line, before anything connects."""

from __future__ import annotations

import math

import pytest

from fwctl.errors import ConfigError
from fwctl.link import protocol as proto
from fwctl.link.fly import FlyConfig
from fwctl.link.sitl import SitlConfig


@pytest.mark.parametrize("kwargs", [{"latency_s": math.nan}, {"jitter_s": math.nan}, {"latency_s": math.inf}])
def test_link_delays_must_be_finite(kwargs):
    with pytest.raises(ConfigError, match="latency and jitter"):
        proto.LinkImpairment(**kwargs)


@pytest.mark.parametrize("kwargs, words", [({"offboard_loss_s": math.nan}, "offboard-loss"),
                                           ({"blackout": (math.nan, 1.0)}, "blackout"),
                                           ({"blackout": (1.0, math.inf)}, "blackout")])
def test_sitl_times_must_be_numbers(kwargs, words):
    with pytest.raises(ConfigError, match=words):
        SitlConfig(**kwargs)


@pytest.mark.parametrize("timeout_s", [math.nan, -1.0, 0.0])
def test_fly_connect_timeout_must_be_positive(timeout_s):
    with pytest.raises(ConfigError, match="connect timeout"):
        FlyConfig(connect_timeout_s=timeout_s)


def _no_link(*args, **kwargs):
    raise AssertionError("the command opened its MAVLink connection before checking its options")


@pytest.mark.parametrize("value", ["-1", "nan", "0"])
def test_sitl_refuses_a_duration_before_listening(fwctl_cli, one_error_line, monkeypatch, value):
    import fwctl.link.protocol

    monkeypatch.setattr(fwctl.link.protocol, "MavLink", _no_link)
    code, out, err = fwctl_cli("sitl", "--listen", "udpin:127.0.0.1:0", "--duration", value)
    assert code == 2 and out == ""
    one_error_line(err, "--duration")


def test_fly_checks_its_output_before_connecting(tmp_path, fwctl_cli, one_error_line, monkeypatch):
    import fwctl.control.nmpc
    import fwctl.link.protocol

    monkeypatch.setattr(fwctl.link.protocol, "MavLink", _no_link)
    monkeypatch.setattr(fwctl.control.nmpc, "NMPC", _no_link)
    out_file = tmp_path / "missing" / "flight.mcap"
    code, out, err = fwctl_cli("fly", "--connect", "udpin:127.0.0.1:0", "-o", out_file)
    assert code == 2 and out == ""
    one_error_line(err, "cannot write --output", str(out_file))


@pytest.mark.parametrize("value", ["0", "-1", "nan"])
def test_fly_refuses_a_solve_budget_that_is_not_positive_before_connecting(tmp_path, fwctl_cli, one_error_line,
                                                                            monkeypatch, value):
    import fwctl.control.nmpc
    import fwctl.link.protocol

    monkeypatch.setattr(fwctl.link.protocol, "MavLink", _no_link)
    monkeypatch.setattr(fwctl.control.nmpc, "NMPC", _no_link)
    code, out, err = fwctl_cli("fly", "--connect", "udpin:127.0.0.1:0", "--max-solve-time", value,
                               "-o", tmp_path / "f.mcap")
    assert code != 0 and out == ""
    one_error_line(err, "--max-solve-time")
