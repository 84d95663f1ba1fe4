"""Code generation and the compile cache: CasADi Functions and hand-written C, compiled once.

Shared infrastructure of the planner (flatness inversion), the NMPC and the simulator's plant.
CasADi Functions are generated to C and compiled into shared libraries; hand-written C files
shipped inside the package (``condense.c``) are read with :mod:`importlib.resources` and
compiled into the same cache.

The cache key is a hash of the C source (for generated code: the Function's serialisation),
the compiler command, the CasADi version and the CPU, so a change of model code or flags
rebuilds and everything else reuses the library. The Functions fwctl builds itself (the plant,
the NMPC, the flat inversion) are instead keyed by what builds them and a hash of fwctl's
sources (:func:`compiled_named`): a cached entry is then loaded with the interface recorded
beside it, without building the Function (the symbolic work alone took ~1.5 s per process).
Location: ``$FWCTL_CACHE_DIR`` or ``~/.cache/fwctl``. Libraries are written to a temporary name and renamed into place, so
concurrent builds never load a half-written file; a process about to build an entry first takes
an exclusive lock on ``<name>.so.lock`` and looks again, so that processes starting together (the
test workers, a sweep's flights) compile each library once and the others wait for it. Beside each library ``<name>.so`` its SHA-256
is kept in ``<name>.so.sha256``: an entry whose library does not match it (cut short or changed
on disk, or written before the hash was kept) is rebuilt, and so is one that fails to load. Without a C compiler (or with
``FWCTL_NO_COMPILE=1``) the Function is used as is through CasADi's virtual machine: correct,
but slower; :func:`compiled_source` then returns None and its caller uses its NumPy path.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import hashlib
import importlib.resources
import json
import logging
import os
import re
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib.resources.abc import Traversable
from pathlib import Path

import casadi as ca
import numpy as np

from fwctl.errors import SolverError

logger = logging.getLogger(__name__)

# -march=native (the cache key includes the CPU). Measured on the NMPC's 10 node Jacobians:
# -O1 130 µs (3 s to compile), -O2 105 µs (15 s), -O3 without -march=native 142 µs (9 s).
CFLAGS = ("-march=native", "-fPIC", "-shared", "-fno-math-errno")


def cache_dir() -> Path:
    """The compile cache, ``$FWCTL_CACHE_DIR`` or ``~/.cache/fwctl`` (created if missing)."""
    d = Path(os.environ.get("FWCTL_CACHE_DIR", Path.home() / ".cache" / "fwctl"))
    d.mkdir(parents=True, exist_ok=True)
    return d


def _cpu_id() -> str:
    """The CPU model (the build uses -march=native, so a cache must not cross CPU models)."""
    import platform

    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith(("model name", "flags")):
                    return platform.machine() + line
    except OSError:
        pass
    return platform.machine() + platform.processor()


def compiler() -> str | None:
    """The C compiler (``$CC``, else ``gcc``, else ``cc``), or None when there is none or when
    ``FWCTL_NO_COMPILE`` is set (non-empty): then everything runs uncompiled."""
    if os.environ.get("FWCTL_NO_COMPILE"):
        return None
    return shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")


@dataclass(frozen=True)
class Interface:
    """What calling a compiled Function needs without the Function itself: its C name, its
    inputs and outputs as (name, rows, columns), all dense, and ``extra``, JSON data its builder
    keeps beside the library (e.g. the node layout of a packed call)."""

    name: str
    inputs: tuple[tuple[str, int, int], ...]
    outputs: tuple[tuple[str, int, int], ...]
    extra: dict = field(default_factory=dict)

    @classmethod
    def of(cls, fn: ca.Function, extra: dict | None = None) -> Interface:
        for kind, n, sparsity, name in (("input", fn.n_in(), fn.sparsity_in, fn.name_in),
                                        ("output", fn.n_out(), fn.sparsity_out, fn.name_out)):
            for i in range(n):
                if not sparsity(i).is_dense():
                    raise ValueError(f"{kind} {name(i)} of {fn.name()} is not dense")
        return cls(fn.name(), tuple((fn.name_in(i), *fn.size_in(i)) for i in range(fn.n_in())),
                   tuple((fn.name_out(i), *fn.size_out(i)) for i in range(fn.n_out())), dict(extra or {}))

    def to_json(self) -> str:
        return json.dumps({"name": self.name, "inputs": self.inputs, "outputs": self.outputs, "extra": self.extra})

    @classmethod
    def from_json(cls, text: str) -> Interface:
        d = json.loads(text)
        return cls(str(d["name"]), tuple((str(n), int(r), int(c)) for n, r, c in d["inputs"]),
                   tuple((str(n), int(r), int(c)) for n, r, c in d["outputs"]), dict(d["extra"]))


class DirectFunction:
    """Calls a compiled CasADi function through its C entry point with preallocated buffers.

    Inputs and outputs must be dense and are addressed by the Function's names
    (``name_in()``/``name_out()``), resolved once here. ``set(name, value)`` copies an input
    into its buffer, ``evaluate()`` runs the C code, ``output(name)`` is the NumPy view of an
    output (column-major, shaped like the CasADi output) that the next evaluation overwrites;
    ``input(name)`` is an input's buffer. Hot loops keep the arrays that ``input``/``output``
    return instead of looking names up per call. ``inp``/``out`` hold the same buffers in the
    Function's order (``set`` also takes a position, for callers that address by position).
    The per-call overhead is a few µs, instead of the ~0.5 ms that converting CasADi matrices
    costs.
    """

    def __init__(self, fn: ca.Function | None, library: str | None, interface: Interface | None = None):
        iface = interface if interface is not None else Interface.of(fn)
        if fn is None and library is None:
            raise ValueError(f"{iface.name}: a DirectFunction needs the Function or its library")
        self.name = iface.name
        self.interface = iface
        self.inp = [np.zeros((r, c), order="F") for _, r, c in iface.inputs]
        self.out = [np.zeros((r, c), order="F") for _, r, c in iface.outputs]
        self._in_index = {name: i for i, (name, _, _) in enumerate(iface.inputs)}
        self._out_index = {name: i for i, (name, _, _) in enumerate(iface.outputs)}
        self._fn = fn
        self._lib = None
        if library is not None:
            lib = ctypes.CDLL(library)
            cint = ctypes.c_longlong
            work = getattr(lib, f"{self.name}_work")
            work.argtypes = [ctypes.POINTER(cint)] * 4
            sz = [cint() for _ in range(4)]
            if work(*[ctypes.byref(v) for v in sz]) != 0:
                raise SolverError(f"{self.name}: cannot query work sizes")
            sz_arg, sz_res, sz_iw, sz_w = (v.value for v in sz)
            self._arg = (ctypes.c_void_p * max(sz_arg, 1))()
            self._res = (ctypes.c_void_p * max(sz_res, 1))()
            for i, a in enumerate(self.inp):
                self._arg[i] = a.ctypes.data
            for i, r in enumerate(self.out):
                self._res[i] = r.ctypes.data
            self._iw = np.zeros(max(sz_iw, 1), dtype=np.int64)
            self._w = np.zeros(max(sz_w, 1))
            for f in ("incref", "checkout"):
                if hasattr(lib, f"{self.name}_{f}"):
                    getattr(lib, f"{self.name}_{f}")()
            self._call = getattr(lib, self.name)
            self._call.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int]
            self._call.restype = ctypes.c_int
            self._args = (ctypes.cast(self._arg, ctypes.c_void_p), ctypes.cast(self._res, ctypes.c_void_p),
                          self._iw.ctypes.data, self._w.ctypes.data, 0)
            self._lib = lib

    def _index(self, names: dict[str, int], name: str, kind: str) -> int:
        try:
            return names[name]
        except KeyError:
            raise KeyError(f"{self.name} has no {kind} {name!r} (has: {', '.join(names)})") from None

    def input(self, name: str) -> np.ndarray:
        """The buffer of input ``name`` (what :meth:`set` fills and :meth:`evaluate` reads)."""
        return self.inp[self._index(self._in_index, name, "input")]

    def output(self, name: str) -> np.ndarray:
        """The buffer of output ``name``, overwritten by every :meth:`evaluate`."""
        return self.out[self._index(self._out_index, name, "output")]

    def set(self, name: str | int, value) -> None:
        """Copy ``value`` into input ``name`` (or position), reshaped column-major to its shape."""
        buf = self.inp[name] if isinstance(name, int) else self.input(name)
        value = np.asarray(value, dtype=float)
        if value.shape != buf.shape:
            value = value.reshape(buf.shape, order="F")
        buf[...] = value

    def evaluate(self) -> None:
        if self._lib is not None:
            if self._call(*self._args) != 0:
                raise SolverError(f"{self.name}: evaluation failed")
            return
        res = self._fn(*self.inp)
        res = res if isinstance(res, (tuple, list)) else [res]
        for buf, r in zip(self.out, res):
            buf[...] = r.full().reshape(buf.shape, order="F")


def compiled_source(source: Traversable | str | os.PathLike, *, optimize: str = "-O2") -> ctypes.CDLL | None:
    """A hand-written C file compiled into the same cache (None without a compiler).

    ``source`` is a package resource, e.g. ``importlib.resources.files("fwctl.control") /
    "condense.c"`` (so the file is found in a wheel as in a checkout), or a file path."""
    cc = compiler()
    if cc is None:
        return None
    src = Path(source) if isinstance(source, (str, os.PathLike)) else source
    code = src.read_bytes()
    flags = (optimize,) + CFLAGS
    key = hashlib.sha256(code + " ".join((cc,) + flags).encode() + _cpu_id().encode()).hexdigest()[:16]
    lib = cache_dir() / f"{Path(src.name).stem}_{key}.so"

    def build() -> None:
        with importlib.resources.as_file(src) as path:  # a real file for the compiler
            _compile(cc, flags, path, lib)

    loaded, _ = _cached(lib, build, lambda: ctypes.CDLL(str(lib)))
    return loaded


def _digest_path(lib: Path) -> Path:
    """Where the SHA-256 of a cached library is kept: beside it, ``<name>.so.sha256``."""
    return lib.with_name(lib.name + ".sha256")


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _is_intact(lib: Path) -> bool:
    """The cached library exists and matches the SHA-256 recorded beside it when it was built."""
    try:
        return _digest_path(lib).read_text(encoding="ascii").strip() == _sha256(lib)
    except (OSError, UnicodeDecodeError):
        return False


# what loading a shared library that is cut short, damaged or foreign raises: ctypes (OSError, a
# missing symbol: AttributeError) and casadi.external (RuntimeError)
_LOAD_ERRORS = (OSError, RuntimeError, AttributeError)


@contextlib.contextmanager
def _build_lock(lib: Path):
    """Hold an exclusive advisory lock on ``<lib>.lock`` (none where ``fcntl`` or the lock file is
    unavailable: the atomic rename still keeps concurrent builds safe, only not single)."""
    try:
        import fcntl

        fh = open(lib.with_name(lib.name + ".lock"), "a+b")
    except (ImportError, OSError):
        yield
        return
    try:
        fcntl.flock(fh, fcntl.LOCK_EX)
        yield
    finally:
        fh.close()  # releases the lock


def _cached(lib: Path, build, load):
    """``(load(), was it cached)`` for the cache entry ``lib``: built by ``build()`` first unless
    it is intact (:func:`_is_intact`), under the entry's build lock (another process may have
    built it while this one waited); an intact entry that still fails to load is rebuilt once.
    SolverError (one line) when a freshly built library does not load."""
    cached = _is_intact(lib)
    if cached:
        logger.debug("compiled code from the cache: %s", lib)
    else:
        with _build_lock(lib):
            cached = _is_intact(lib)
            if not cached:
                logger.info("compiling %s (once: it is cached for the next runs)", lib.name)
                t0 = time.perf_counter()
                build()
                logger.info("compiled %s in %.1f s", lib.name, time.perf_counter() - t0)
    try:
        return load(), cached
    except _LOAD_ERRORS as exc:
        if not cached:
            raise SolverError(f"the compiled library {lib} does not load ({_first_line(exc)})") from None
    build()
    try:
        return load(), False
    except _LOAD_ERRORS as exc:
        raise SolverError(f"the compiled library {lib} does not load ({_first_line(exc)})") from None


def _first_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return lines[0] if lines else type(exc).__name__


def _compile(cc: str, flags: tuple[str, ...], src: Path, lib: Path) -> None:
    """Compile ``src`` into the shared library ``lib`` atomically (a temporary file, then rename),
    with its SHA-256 beside it (written first: a library is never newer than its digest)."""
    tmp_lib = lib.with_suffix(f".{os.getpid()}.tmp")
    proc = subprocess.run([cc, *flags, str(src), "-o", str(tmp_lib), "-lm"], capture_output=True, text=True)
    if proc.returncode != 0:
        raise SolverError(f"compiling {src.name} failed: {proc.stderr.strip().splitlines()[-1:]}")
    digest = _digest_path(lib)
    tmp_digest = digest.with_name(f"{digest.name}.{os.getpid()}.tmp")
    tmp_digest.write_text(_sha256(tmp_lib) + "\n", encoding="ascii")
    os.replace(tmp_digest, digest)
    os.replace(tmp_lib, lib)


def compiled_direct(fn: ca.Function, *, optimize: str = "-O1") -> tuple[DirectFunction, dict]:
    """Like :func:`compiled`, wrapped for direct calls (falls back to CasADi without a compiler)."""
    if compiler() is None:
        return DirectFunction(fn, None), {"compiled": False, "cached": False, "library": None}
    lib = _library_path(fn, optimize)
    direct, cached = _cached(lib, lambda: _build(fn, optimize, lib), lambda: DirectFunction(fn, str(lib)))
    return direct, {"compiled": True, "cached": cached, "library": str(lib)}


def _library_path(fn: ca.Function, optimize: str) -> Path:
    """The cache entry of ``fn``. The key hashes the Function's serialisation (cheaper than
    generating its C code, which happens only on a cache miss), the compiler command, the CasADi
    version and the CPU."""
    flags = (optimize,) + CFLAGS
    key = hashlib.sha256(fn.serialize().encode() + " ".join((compiler(),) + flags).encode()
                         + ca.__version__.encode() + _cpu_id().encode()).hexdigest()[:16]
    return cache_dir() / f"{fn.name()}_{key}.so"


def _build(fn: ca.Function, optimize: str, lib: Path) -> None:
    """Generate the C code of ``fn`` and compile it into the cache entry ``lib``."""
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f"{fn.name()}.c", {"with_header": False, "mex": False})
        cg.add(fn)
        _compile(compiler(), (optimize,) + CFLAGS, Path(cg.generate(tmp + os.sep)), lib)


@functools.lru_cache(maxsize=1)
def source_digest() -> str:
    """SHA-256 of fwctl's own sources (every ``.py`` and ``.c`` file of the package, by path and
    content): with it in the key, a cache entry named by what builds it (:func:`compiled_named`)
    is rebuilt whenever any of fwctl's code changes."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.suffix in (".py", ".c") and p.is_file()):
        h.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def compiled_named(identity: str, build: Callable[[], ca.Function], *, optimize: str = "-O1",
                   extra: Callable[[ca.Function], dict] | None = None) -> tuple[DirectFunction, dict]:
    """Like :func:`compiled_direct` for the Function ``build()``, keyed by ``identity`` (what builds
    it, with its arguments, e.g. ``"nmpc_linearization_N10_s1"``) and :func:`source_digest`
    instead of the Function's serialisation, so that a cache hit neither builds nor serialises
    the Function (for the flat inversion that is ~1 s of symbolic work per process). Its
    :class:`Interface` is kept beside the library (``<name>.so.json``, with ``extra(fn)``) and
    returned as ``info["interface"]``; an entry without a readable one is rebuilt."""
    if compiler() is None:
        fn = build()
        iface = Interface.of(fn, extra(fn) if extra else None)
        return DirectFunction(fn, None, iface), {"compiled": False, "cached": False, "library": None,
                                                 "interface": iface}
    flags = (optimize,) + CFLAGS
    key = hashlib.sha256(f"named:{identity}".encode() + source_digest().encode()
                         + " ".join((compiler(),) + flags).encode() + ca.__version__.encode()
                         + _cpu_id().encode()).hexdigest()[:16]
    lib = cache_dir() / f"{re.sub(r'[^A-Za-z0-9_]+', '_', identity)}_{key}.so"
    iface_path = lib.with_name(lib.name + ".json")

    def build_entry() -> None:
        fn = build()
        iface = Interface.of(fn, extra(fn) if extra else None)
        _build(fn, optimize, lib)
        tmp = iface_path.with_name(f"{iface_path.name}.{os.getpid()}.tmp")
        tmp.write_text(iface.to_json(), encoding="utf-8")
        os.replace(tmp, iface_path)

    def load() -> DirectFunction:
        try:
            iface = Interface.from_json(iface_path.read_text(encoding="utf-8"))
        except (ValueError, KeyError, TypeError) as exc:
            raise OSError(f"unreadable interface {iface_path.name} ({exc})") from None
        return DirectFunction(None, str(lib), iface)

    direct, cached = _cached(lib, build_entry, load)
    return direct, {"compiled": True, "cached": cached, "library": str(lib), "interface": direct.interface}


def compiled(fn: ca.Function, *, optimize: str = "-O1") -> tuple[ca.Function, dict]:
    """(callable Function, build info) — the compiled version of ``fn`` when a compiler exists."""
    if compiler() is None:
        return fn, {"compiled": False, "cached": False, "library": None}
    lib = _library_path(fn, optimize)
    ext, cached = _cached(lib, lambda: _build(fn, optimize, lib), lambda: ca.external(fn.name(), str(lib)))
    return ext, {"compiled": True, "cached": cached, "library": str(lib)}
