"""Where a JSBSim aircraft lives: ``jsbsim:MODEL`` specifications resolved to files.

A model is named by a JSBSim aircraft bundled with the ``jsbsim`` package (``c172p``,
``J3Cub``; see :func:`bundled_models`) or by a path to an aircraft file laid out as JSBSim
expects: ``…/aircraft/NAME/NAME.xml`` (the path of the XML, or of its folder ``…/aircraft/NAME``).
Engines are looked up in ``…/aircraft/NAME/Engines/`` and in the root's ``engine/`` folder, the
root being the folder above ``aircraft/``; systems likewise in ``Systems/`` and the root's
``systems/``. A root without an ``engine/`` folder borrows the bundled one, so an aircraft folder
copied on its own still finds the standard engines and propellers.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from fwctl.errors import AircraftFileError

PLANT_PREFIX = "jsbsim:"


def bundled_root() -> Path:
    """The root folder of the JSBSim data bundled with the ``jsbsim`` package (``aircraft/``,
    ``engine/``, ``systems/``)."""
    try:
        import jsbsim
    except ImportError as exc:  # pragma: no cover - jsbsim is a dependency of fwctl
        raise AircraftFileError("the jsbsim package is not installed (pip install jsbsim)") from exc
    return Path(jsbsim.get_default_root_dir())


def bundled_models() -> list[str]:
    """Names of the aircraft bundled with the ``jsbsim`` package (folders holding ``NAME/NAME.xml``)."""
    aircraft = bundled_root() / "aircraft"
    return sorted(d.name for d in aircraft.iterdir() if (d / f"{d.name}.xml").is_file())


@dataclass(frozen=True)
class JSBSimModel:
    """A resolved JSBSim aircraft: ``name`` (the folder and file stem), ``xml`` (its aircraft
    file), ``root`` (the folder above ``aircraft/``) and ``engine_dir`` / ``systems_dir`` (the
    root's shared folders, or the bundled ones when the root has none)."""

    name: str
    xml: Path
    root: Path
    engine_dir: Path
    systems_dir: Path

    @property
    def aircraft_dir(self) -> Path:
        return self.xml.parent.parent

    @property
    def spec(self) -> str:
        """How the model is named on the command line (``jsbsim:c172p`` or ``jsbsim:/path/...``)."""
        bundled = bundled_root() / "aircraft" / self.name / f"{self.name}.xml"
        return PLANT_PREFIX + (self.name if self.xml == bundled else str(self.xml))


def resolve_model(spec: str | os.PathLike) -> JSBSimModel:
    """The JSBSim aircraft named by ``spec``: a bundled model name, with or without the
    ``jsbsim:`` prefix, or a path to ``…/aircraft/NAME/NAME.xml`` or to its folder.

    Raises :class:`fwctl.errors.AircraftFileError` (one line naming the file) when nothing is
    found there or the layout is not JSBSim's."""
    text = os.fspath(spec)
    if text.startswith(PLANT_PREFIX):
        text = text[len(PLANT_PREFIX):]
    if not text:
        raise AircraftFileError("empty JSBSim model name (use jsbsim:NAME, e.g. jsbsim:c172p, or jsbsim:PATH)")
    path = Path(text).expanduser()
    looks_like_path = os.sep in text or text.endswith(".xml") or path.exists()
    if not looks_like_path:
        xml = bundled_root() / "aircraft" / text / f"{text}.xml"
        if not xml.is_file():
            names = bundled_models()
            close = [n for n in names if n.lower() == text.lower()]
            hint = f"; did you mean {close[0]}?" if close else f"; bundled models: {', '.join(names)}"
            raise AircraftFileError(f"no JSBSim aircraft named {text!r} bundled with jsbsim{hint}")
        return _model_at(xml)
    if path.is_dir():
        path = path / f"{path.name}.xml"
    if not path.is_file():
        raise AircraftFileError("no such JSBSim aircraft file", path=path)
    if path.stem != path.parent.name:
        raise AircraftFileError(f"a JSBSim aircraft file must be .../aircraft/NAME/NAME.xml (the file's folder is "
                                f"{path.parent.name!r})", path=path)
    return _model_at(path.resolve())


def _model_at(xml: Path) -> JSBSimModel:
    root = xml.parent.parent.parent
    bundled = bundled_root()
    engine = root / "engine" if (root / "engine").is_dir() else bundled / "engine"
    systems = root / "systems" if (root / "systems").is_dir() else bundled / "systems"
    return JSBSimModel(name=xml.stem, xml=xml, root=root, engine_dir=engine, systems_dir=systems)
