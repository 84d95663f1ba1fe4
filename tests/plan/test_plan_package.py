"""The plan package's homes: one list of sampling strategies, the reference columns, the
re-exported names, and no import of io from plan."""

from __future__ import annotations

import subprocess
import sys

import click
import numpy as np
import pytest

import fwctl.plan
from fwctl.errors import ConfigError
from fwctl.io import topics
from fwctl.plan import columns, sampling


def _choices(command, option: str) -> tuple[str, ...]:
    (param,) = [p for p in command.params if p.name == option]
    assert isinstance(param.type, click.Choice)
    return tuple(param.type.choices)


def test_one_list_of_sampling_strategies():
    from fwctl.cli.sim import sim_command
    from fwctl.cli.sweep import sweep_command
    from fwctl.control.sampling import ReferenceSampler
    from fwctl.plan.jets import path_jets

    assert sampling.SAMPLINGS == ("time", "wind-aware", "wind-triangle")
    assert _choices(sim_command, "sampling") == sampling.SAMPLINGS
    assert _choices(sweep_command, "samplings") == sampling.SAMPLINGS
    with pytest.raises(ConfigError, match="unknown sampling strategy 'wind'.*time, wind-aware, wind-triangle"):
        ReferenceSampler(None, "wind", horizon_steps=10, dt_s=0.2)
    with pytest.raises(ConfigError, match="unknown sampling strategy 'crab'"):
        path_jets(None, [0.0], airspeed_m_s=20.0, sampling="crab")


def test_reference_columns_have_their_home_in_plan():
    assert topics.REFERENCE_FIELDS is columns.REFERENCE_FIELDS
    n = 3
    u = np.array([[0.5, -0.1, 0.02, 0.003]] * n)
    cols = columns.reference_columns(np.arange(n), np.ones((n, 3)), np.zeros((n, 3)), np.tile([1.0, 0, 0, 0], (n, 1)),
                                     np.zeros((n, 3)), np.full(n, 20.0), np.zeros(n), np.zeros(n), np.zeros(n), u)
    assert tuple(cols) == columns.REFERENCE_FIELDS
    assert cols["delta_t"][0] == 0.5 and cols["delta_e_rad"][0] == -0.1 and cols["delta_r_rad"][0] == 0.003


def test_public_names_are_re_exported():
    import importlib

    for name in fwctl.plan.__all__:
        value = getattr(fwctl.plan, name)
        home = importlib.import_module(f"fwctl.plan.{fwctl.plan._EXPORTS[name]}")
        assert value is getattr(home, name), name
    with pytest.raises(AttributeError):
        fwctl.plan.write_plan  # noqa: B018 (plan artifacts live in fwctl.io.plan_artifact)


def test_plan_imports_nothing_from_io_and_columns_stay_light():
    code = ("import sys, fwctl.plan.planner, fwctl.control.sampling; "
            "print(sorted(m for m in sys.modules if m.startswith('fwctl.io')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
    code = "import sys, fwctl.io.topics; print('casadi' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
