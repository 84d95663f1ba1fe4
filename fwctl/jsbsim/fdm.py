"""Opening a JSBSim flight-dynamics model quietly, and the unit conversions of its properties.

JSBSim's C++ core writes its banner, its load messages and its errors to the process's own
stdout/stderr, bypassing Python's streams; :func:`quiet` captures both file descriptors around a
call so that library code never prints, and what JSBSim said becomes part of fwctl's one-line
error when loading fails. JSBSim's properties are in English units (ft, slug, lbf, slug·ft²,
lbf·ft); the constants below convert them to SI.
"""

from __future__ import annotations

import contextlib
import ctypes
import io
import os
import sys
import tempfile
from collections.abc import Iterator

from fwctl.errors import AircraftFileError
from fwctl.jsbsim.model_files import JSBSimModel

FT_M = 0.3048
"""metres per foot"""
SLUG_KG = 14.593902937
"""kilograms per slug"""
LBF_N = 4.4482216152605
"""newtons per pound-force"""
SLUGFT2_KGM2 = SLUG_KG * FT_M**2
"""kg·m² per slug·ft²"""
LBFFT_NM = LBF_N * FT_M
"""N·m per lbf·ft"""
KTS_M_S = 1852.0 / 3600.0
"""m/s per knot"""
SLUGFT3_KGM3 = SLUG_KG / FT_M**3
"""kg/m³ per slug/ft³"""
IN_M = 0.0254
"""metres per inch"""


class Captured:
    """The text JSBSim wrote to stdout/stderr inside :func:`quiet` (set when the block ends)."""

    text: str = ""

    def last_lines(self, n: int = 2) -> str:
        lines = [ln.strip() for ln in self.text.splitlines() if ln.strip()]
        return " ".join(lines[-n:])


@contextlib.contextmanager
def quiet() -> Iterator[Captured]:
    """Capture everything written to file descriptors 1 and 2 (JSBSim's C++ output) and to
    Python's ``sys.stdout``/``sys.stderr`` in the block; the text is on the yielded
    :class:`Captured` afterwards."""
    captured = Captured()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    _flush_c_streams()
    python_text = io.StringIO()  # what the jsbsim module prints from Python
    saved = [os.dup(1), os.dup(2)]
    with tempfile.TemporaryFile(mode="w+b") as sink:
        try:
            os.dup2(sink.fileno(), 1)
            os.dup2(sink.fileno(), 2)
            with contextlib.redirect_stdout(python_text), contextlib.redirect_stderr(python_text):
                yield captured
        finally:
            with contextlib.suppress(Exception):
                sys.stdout.flush()
                sys.stderr.flush()
            _flush_c_streams()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            sink.seek(0)
            captured.text = sink.read().decode("utf-8", "replace") + python_text.getvalue()


def _flush_c_streams() -> None:
    """Flush the C library's stdio buffers (C++ ``std::cout`` writes through them), so that what
    JSBSim wrote inside :func:`quiet` lands in the capture, not on the terminal later."""
    with contextlib.suppress(Exception):
        ctypes.CDLL(None).fflush(None)


def open_fdm(model: JSBSimModel, *, dt_s: float = 1.0 / 120.0):
    """A ``jsbsim.FGFDMExec`` with ``model`` loaded, its integration step ``dt_s`` (s), JSBSim's
    messages silenced. Raises :class:`fwctl.errors.AircraftFileError` naming the aircraft file
    (with JSBSim's own last words) when it cannot be loaded."""
    import jsbsim

    if not dt_s > 0:
        raise AircraftFileError(f"JSBSim step must be positive, got {dt_s}", path=model.xml)
    with quiet() as said:
        jsbsim.FGJSBBase().debug_lvl = 0
        fdm = jsbsim.FGFDMExec(str(model.root))
        fdm.set_debug_level(0)
        fdm.set_aircraft_path(str(model.aircraft_dir))
        fdm.set_engine_path(str(model.engine_dir))
        fdm.set_systems_path(str(model.systems_dir))
        try:
            ok = fdm.load_model(model.name)
        except Exception as exc:  # JSBSim raises on some malformed files
            ok, error = False, str(exc)
        else:
            error = ""
    if not ok:
        why = error or said.last_lines() or "JSBSim could not load it"
        raise AircraftFileError(f"not a loadable JSBSim aircraft: {_one_line(why)}", path=model.xml)
    fdm.set_dt(dt_s)
    return fdm


def _one_line(text: str, limit: int = 300) -> str:
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 1] + "…"
