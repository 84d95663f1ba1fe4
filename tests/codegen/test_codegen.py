"""fwctl.codegen, the one home of code generation and the compile cache: compiled and
uncompiled Functions agree, libraries are cached, packaged C is found, and without a C compiler
the NMPC (CasADi's virtual machine and the NumPy condensing) gives the compiled solutions."""

from __future__ import annotations

import importlib.resources

import casadi as ca
import numpy as np
import pytest

from fwctl.aircraft import load_aircraft
from fwctl.codegen import compiled, compiled_direct, compiled_source, compiler
from fwctl.control.config import NMPCConfig
from fwctl.control.nmpc import NMPC
from fwctl.control.reference import SteadyTrimReference
from fwctl.model.dynamics import rk4_function
from fwctl.model.layout import STATE

# the NMPC's hand-written kernel, shipped as package data
CONDENSE_C = importlib.resources.files("fwctl.control") / "condense.c"
needs_cc = pytest.mark.skipif(compiler() is None, reason="no C compiler")


def _function() -> ca.Function:
    x, y = ca.SX.sym("x", 3), ca.SX.sym("y", 2)
    J = ca.densify(ca.jacobian(ca.sin(x) * y[0], x))  # diagonal: DirectFunction wants dense outputs
    return ca.Function("fwctl_test_codegen", [x, y], [ca.sin(x) * y[0] + y[1], J], ["x", "y"], ["f", "J"])


def test_no_compile_switch(monkeypatch):
    monkeypatch.setenv("FWCTL_NO_COMPILE", "1")
    assert compiler() is None
    assert compiled_source(CONDENSE_C) is None
    fn, info = compiled(_function())
    assert info == {"compiled": False, "cached": False, "library": None}
    direct, info = compiled_direct(_function())
    assert info["compiled"] is False
    direct.set(0, [0.1, 0.2, 0.3])
    direct.set(1, [2.0, 1.0])
    direct.evaluate()
    np.testing.assert_allclose(direct.out[0].ravel(), 2.0 * np.sin([0.1, 0.2, 0.3]) + 1.0, rtol=1e-15)


@needs_cc
def test_compiled_direct_matches_casadi_and_is_cached(monkeypatch, tmp_path):
    monkeypatch.setenv("FWCTL_CACHE_DIR", str(tmp_path))
    fn = _function()
    direct, info = compiled_direct(fn)
    assert info["compiled"] and not info["cached"] and info["library"].startswith(str(tmp_path))
    x, y = np.array([0.4, -1.0, 2.5]), np.array([-0.5, 3.0])
    direct.set(0, x)
    direct.set(1, y)
    direct.evaluate()
    f, J = fn(x, y)
    np.testing.assert_allclose(direct.out[0], f.full(), rtol=1e-14)
    np.testing.assert_allclose(direct.out[1], J.full(), rtol=1e-14)
    again, info2 = compiled_direct(fn)
    assert info2["cached"] and info2["library"] == info["library"]
    ext, info3 = compiled(fn)
    assert info3["cached"] and float(ext(x, y)[0][0]) == pytest.approx(float(f[0]), rel=1e-14)


@needs_cc
def test_packaged_c_source_compiles_into_the_cache(monkeypatch, tmp_path):
    monkeypatch.setenv("FWCTL_CACHE_DIR", str(tmp_path))
    assert CONDENSE_C.is_file()  # found as package data, in a checkout as in a wheel
    lib = compiled_source(CONDENSE_C, optimize="-O1")
    assert hasattr(lib, "fwctl_condense")
    (built,) = tmp_path.glob("condense_*.so")
    stamp = built.stat().st_mtime_ns
    compiled_source(CONDENSE_C, optimize="-O1")
    assert built.stat().st_mtime_ns == stamp  # reused, not rebuilt


@needs_cc
def test_nmpc_without_a_compiler_gives_the_compiled_solutions(monkeypatch):
    """The fallback path (CasADi virtual machine for the model functions, NumPy for the
    condensing of condense.c): same SQP and QP iterations, same inputs, on a closed loop that
    starts 11 m off the reference."""
    ac = load_aircraft("aerosonde_simple")
    wind = np.array([5.0, 0.0, 0.0])
    ref = SteadyTrimReference(ac, 25.0, turn_radius_m=150.0, wind_ned=wind)
    fast = NMPC(ac, NMPCConfig(rk4_substeps=2))
    monkeypatch.setenv("FWCTL_NO_COMPILE", "1")
    slow = NMPC(ac, NMPCConfig(rk4_substeps=2))
    assert fast.build_info["compiled"] and not slow.build_info["compiled"]
    assert compiled_source(CONDENSE_C) is None  # so the NMPC condenses in NumPy
    plant = rk4_function(5)
    p = ac.param_vector()
    x = ref.state(0.0)
    x[STATE.slice("p")] += [0.0, 10.0, -5.0]
    iterations = []
    for k in range(20):
        hz = ref.horizon(0.01 * k, fast.N, fast.dt)
        a, b = fast.step(x, hz, wind), slow.step(x, hz, wind)
        assert (b.status, b.sqp_iterations, b.qp_iterations) == (a.status, a.sqp_iterations, a.qp_iterations)
        np.testing.assert_allclose(b.u, a.u, rtol=0, atol=1e-8)
        np.testing.assert_allclose(b.predicted_states, a.predicted_states, rtol=0, atol=1e-6)
        assert b.cost == pytest.approx(a.cost, rel=1e-8)
        iterations.append(a.sqp_iterations)
        x = np.asarray(plant(x, a.u, wind, p, 0.01)).ravel()
    assert iterations[0] > 5 and sum(iterations) > 40  # the loop exercised many SQP iterations


def _damaged_entry(monkeypatch, tmp_path, build, damage: str):
    """Build into cache A (loaded by this process), then give cache B the same entry damaged:
    ``cut`` (the library cut to 100 bytes, its old digest kept), ``no-digest`` (the library
    whole, no digest beside it: a cache of an older fwctl) or ``foreign`` (bytes that are no
    library, with their own digest: the check passes, the load fails). Returns B's entry."""
    import hashlib
    import shutil

    a, b = tmp_path / "a", tmp_path / "b"
    monkeypatch.setenv("FWCTL_CACHE_DIR", str(a))
    lib_a = build()
    b.mkdir()
    lib_b = b / lib_a.name
    digest_a = lib_a.with_name(lib_a.name + ".sha256")
    digest_b = lib_b.with_name(lib_b.name + ".sha256")
    if damage == "cut":
        lib_b.write_bytes(lib_a.read_bytes()[:100])
        if digest_a.exists():
            shutil.copy(digest_a, digest_b)
    elif damage == "no-digest":
        shutil.copy(lib_a, lib_b)
    else:
        junk = b"\x7fELF" + bytes(200)
        lib_b.write_bytes(junk)
        digest_b.write_text(hashlib.sha256(junk).hexdigest() + "\n")
    monkeypatch.setenv("FWCTL_CACHE_DIR", str(b))
    return lib_b, lib_a.stat().st_size


@needs_cc
@pytest.mark.parametrize("damage", ["cut", "no-digest", "foreign"])
def test_a_damaged_cache_entry_is_rebuilt(monkeypatch, tmp_path, damage):
    """A cached library cut short on disk (``head -c 100`` over the .so), one without its digest,
    or one that does not load is rebuilt, not loaded (no traceback), and works."""
    import hashlib
    from pathlib import Path

    fn = _function()
    lib, size = _damaged_entry(monkeypatch, tmp_path, lambda: Path(compiled_direct(fn)[1]["library"]),
                               damage)
    direct, info = compiled_direct(fn)
    assert info["library"] == str(lib) and not info["cached"]
    assert lib.stat().st_size == size
    digest = lib.with_name(lib.name + ".sha256").read_text().strip()
    assert digest == hashlib.sha256(lib.read_bytes()).hexdigest()
    direct.set("x", [0.1, 0.2, 0.3])
    direct.set("y", [2.0, 1.0])
    direct.evaluate()
    np.testing.assert_allclose(direct.output("f").ravel(), 2.0 * np.sin([0.1, 0.2, 0.3]) + 1.0, rtol=1e-14)
    ext, info = compiled(fn)  # the casadi.external path reads the same entry, now intact
    assert info["cached"]
    np.testing.assert_allclose(ext(np.array([0.1, 0.2, 0.3]), np.array([2.0, 1.0]))[0].full().ravel(),
                               2.0 * np.sin([0.1, 0.2, 0.3]) + 1.0, rtol=1e-14)


@needs_cc
def test_a_cut_hand_written_library_is_rebuilt(monkeypatch, tmp_path):
    from pathlib import Path

    lib, size = _damaged_entry(monkeypatch, tmp_path, lambda: Path(compiled_source(CONDENSE_C)._name), "cut")
    assert compiled_source(CONDENSE_C) is not None
    assert lib.stat().st_size == size


@needs_cc
@pytest.mark.parametrize("damage", [None, "no-interface", "bad-interface"])
def test_a_named_entry_loads_without_building_the_function(monkeypatch, tmp_path, damage):
    """compiled_named: the first call builds the Function and compiles it; a later call (a new
    process, as here with a fresh call) loads the library and its recorded interface without
    calling the builder; an entry whose interface is missing or unreadable is rebuilt."""
    from pathlib import Path

    from fwctl.codegen import compiled_named

    monkeypatch.setenv("FWCTL_CACHE_DIR", str(tmp_path))
    builds = []

    def build():
        builds.append(1)
        return _function()

    first, info = compiled_named("fwctl_test_named", build, extra=lambda fn: {"n_in": fn.n_in()})
    assert builds == [1] and not info["cached"] and info["interface"].extra == {"n_in": 2}
    iface = Path(info["library"] + ".json")
    if damage == "no-interface":
        iface.unlink()
    elif damage == "bad-interface":
        iface.write_text("{not json")
    again, info2 = compiled_named("fwctl_test_named", build, extra=lambda fn: {"n_in": fn.n_in()})
    assert info2["library"] == info["library"]
    assert builds == ([1] if damage is None else [1, 1]) and info2["cached"] == (damage is None)
    assert info2["interface"] == info["interface"]
    x, y = np.array([0.4, -1.0, 2.5]), np.array([-0.5, 3.0])
    for direct in (first, again):
        direct.set("x", x)
        direct.set("y", y)
        direct.evaluate()
        f, J = _function()(x, y)
        np.testing.assert_allclose(direct.output("f"), f.full(), rtol=1e-14)
        np.testing.assert_allclose(direct.output("J"), J.full(), rtol=1e-14)


_CONCURRENT_BUILD = r"""
import logging, sys, time
from pathlib import Path
import casadi as ca
from fwctl.codegen import compiled_direct
logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(message)s")
x = ca.SX.sym("x", 40)
f = ca.Function("fwctl_test_concurrent", [x], [ca.densify(ca.jacobian(ca.sin(x) * ca.sumsqr(x), x))])
go = Path(sys.argv[1])
while not go.exists():
    time.sleep(0.001)
direct, info = compiled_direct(f)
print(info["cached"])
"""


@needs_cc
def test_processes_starting_together_compile_a_library_once(tmp_path):
    """Two processes that ask for the same missing library at the same moment: one compiles it,
    the other waits on the entry's lock and loads the result (both used to compile it)."""
    import os
    import subprocess
    import sys
    import time

    env = os.environ | {"FWCTL_CACHE_DIR": str(tmp_path / "cache")}
    go = tmp_path / "go"
    procs = [subprocess.Popen([sys.executable, "-c", _CONCURRENT_BUILD, str(go)], env=env, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE) for _ in range(2)]
    time.sleep(3.0)  # both imported and waiting
    go.touch()
    outs = [p.communicate(timeout=120) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    compiling = [line for _, err in outs for line in err.splitlines() if line.startswith("compiling ")]
    assert len(compiling) == 1, outs
    assert sorted(out.strip() for out, _ in outs) == ["False", "True"]
    assert len(list((tmp_path / "cache").glob("fwctl_test_concurrent_*.so"))) == 1
