"""The import graph of ``fwctl`` and ``sysid`` follows the layer plan of docs/architecture.md.

Every ``import`` and ``from … import`` of every module is read with :mod:`ast` (imports inside
functions included, since they run all the same) and resolved to the project module it names.
The rules:

* every module belongs to a layer of :data:`LAYERS`;
* a module imports only from its own layer or a lower one (arrows point down);
* only ``fwctl.cli`` imports ``sysid`` (``fwctl`` is usable without the identification library);
* the module graph has no cycle;
* no module imports a private name (``_x``) of another module, by ``from m import _x`` or by
  ``m._x`` on an imported module.

The layer table lives here once; docs/architecture.md shows the same table, and a test below
checks that the two agree.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("fwctl", "sysid")

#: Layer of each package (low to high). A module may import only from its own layer or lower.
#: The most specific (longest) matching prefix decides; ``fwctl`` alone is the package root
#: (``__version__``), which every layer may read.
LAYERS: dict[str, int] = {
    "fwctl": 1,
    "fwctl.errors": 1,
    "fwctl.aircraft": 1,
    "fwctl.model": 2,
    "fwctl.codegen": 2,
    "fwctl.plan": 3,
    "fwctl.score": 3,
    "fwctl.control": 4,
    "fwctl.io": 4,
    "fwctl.jsbsim": 4,
    "fwctl.sim": 5,
    "fwctl.report": 6,
    "fwctl.link": 6,
    "sysid": 6,
    "fwctl.cli": 7,
}

#: The only package allowed to import ``sysid``.
SYSID_USERS = ("fwctl.cli",)


@dataclass(frozen=True)
class Import:
    """One import statement's target inside the project.

    ``module`` is the importing module, ``target`` the project module it resolves to, ``names``
    the names taken from it (``from target import a, b``; empty for ``import target``),
    ``line`` the source line.
    """

    module: str
    target: str
    names: tuple[str, ...]
    line: int


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _discover() -> dict[str, Path]:
    modules: dict[str, Path] = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            modules[_module_name(path)] = path
    return modules


MODULES = _discover()


def _is_package(module: str) -> bool:
    return MODULES[module].name == "__init__.py"


def _resolve(name: str) -> str | None:
    """The project module a dotted name refers to (the longest existing prefix), or None."""
    parts = name.split(".")
    while parts:
        candidate = ".".join(parts)
        if candidate in MODULES:
            return candidate
        parts.pop()
    return None


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _imports_of(module: str) -> tuple[list[Import], list[tuple[str, str, int]]]:
    """The project imports of ``module`` and its ``alias._private`` attribute uses.

    Returns (imports, private attribute uses as (target module, name, line)).
    """
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"), filename=str(MODULES[module]))
    package = module if _is_package(module) else module.rpartition(".")[0]
    imports: list[Import] = []
    aliases: dict[str, str] = {}  # local name → project module it is bound to
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                target = _resolve(alias.name)
                if target is None:
                    continue
                imports.append(Import(module, target, (), node.lineno))
                if alias.asname:
                    aliases[alias.asname] = target
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            source_module = _resolve(source)
            if source_module is None:
                continue
            plain: list[str] = []
            for alias in node.names:
                submodule = f"{source_module}.{alias.name}"
                if source == source_module and submodule in MODULES:
                    # ``from package import submodule``: an import of the submodule itself
                    imports.append(Import(module, submodule, (), node.lineno))
                    aliases[alias.asname or alias.name] = submodule
                else:
                    plain.append(alias.name)
            if plain:
                imports.append(Import(module, source_module, tuple(plain), node.lineno))
    private_uses: list[tuple[str, str, int]] = []
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id in aliases
            and _is_private(node.attr)
        ):
            private_uses.append((aliases[node.value.id], node.attr, node.lineno))
    return imports, private_uses


def _layer(module: str) -> int | None:
    best: str | None = None
    for prefix in LAYERS:
        if (module == prefix or module.startswith(prefix + ".")) and (
            best is None or len(prefix) > len(best)
        ):
            best = prefix
    if best == "fwctl" and module != "fwctl":
        return None  # a package under fwctl/ that the layer table does not place
    return None if best is None else LAYERS[best]


def _in(module: str, packages: tuple[str, ...]) -> bool:
    return any(module == p or module.startswith(p + ".") for p in packages)


GRAPH: dict[str, list[Import]] = {}
PRIVATE_USES: dict[str, list[tuple[str, str, int]]] = {}
for _name in MODULES:
    GRAPH[_name], PRIVATE_USES[_name] = _imports_of(_name)


def _where(imp: Import) -> str:
    return f"{MODULES[imp.module].relative_to(ROOT)}:{imp.line}"


def _format(violations: list[str]) -> str:
    return f"{len(violations)} violation(s):\n  " + "\n  ".join(violations)


def test_the_import_parser_sees_the_project():
    """Guards the parser itself: the graph is not empty and known edges are found."""
    assert "fwctl.cli.main" in MODULES and "sysid.identify" in MODULES
    edges = {(imp.module, imp.target) for imps in GRAPH.values() for imp in imps}
    assert len(edges) > 100
    # an absolute import of a name (a class) resolves to the module that defines it
    assert ("sysid.identify", "fwctl.aircraft") in edges


def test_every_module_has_a_layer():
    unplaced = [m for m in MODULES if _layer(m) is None]
    assert not unplaced, "modules outside the layer table: " + ", ".join(unplaced)


def test_imports_point_down():
    violations = []
    for module, imports in GRAPH.items():
        own = _layer(module)
        for imp in imports:
            other = _layer(imp.target)
            if own is not None and other is not None and other > own:
                violations.append(
                    f"{_where(imp)}: {module} (layer {own}) imports {imp.target} (layer {other})"
                )
    assert not violations, _format(violations)


def test_only_the_cli_imports_sysid():
    violations = [
        f"{_where(imp)}: {module} imports {imp.target}"
        for module, imports in GRAPH.items()
        if not _in(module, ("sysid",) + SYSID_USERS)
        for imp in imports
        if _in(imp.target, ("sysid",))
    ]
    assert not violations, _format(violations)


def _cycles() -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan), each sorted."""
    adjacency = {
        m: sorted({imp.target for imp in imps if imp.target != m}) for m, imps in GRAPH.items()
    }
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []
    counter = 0

    def visit(v: str) -> None:
        nonlocal counter
        index[v] = low[v] = counter
        counter += 1
        stack.append(v)
        on_stack.add(v)
        for w in adjacency[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for v in sorted(adjacency):
        if v not in index:
            visit(v)
    return sorted(components)


def test_no_import_cycle():
    cycles = _cycles()
    described = []
    for component in cycles:
        members = set(component)
        edges = [
            f"{_where(imp)} → {imp.target}"
            for m in component
            for imp in GRAPH[m]
            if imp.target in members and imp.target != m
        ]
        described.append(" ↔ ".join(component) + "\n    " + "\n    ".join(edges))
    assert not cycles, _format(described)


def test_no_private_name_crosses_a_module():
    violations = []
    for module, imports in GRAPH.items():
        for imp in imports:
            if imp.target == module:
                continue
            for name in imp.names:
                if _is_private(name):
                    violations.append(f"{_where(imp)}: {module} imports {imp.target}.{name}")
        for target, name, line in PRIVATE_USES[module]:
            if target != module:
                where = f"{MODULES[module].relative_to(ROOT)}:{line}"
                violations.append(f"{where}: {module} uses {target}.{name}")
    assert not violations, _format(violations)


def test_the_layer_table_in_the_docs_matches():
    """docs/architecture.md shows the layer table; it must say what this test enforces."""
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    documented: dict[str, int] = {}
    for match in re.finditer(r"^\|\s*(\d)\s*\|([^|]*)\|", text, flags=re.MULTILINE):
        for package in re.findall(r"`([a-z_.]+)`", match.group(2)):
            documented[package] = int(match.group(1))
    expected = {p: n for p, n in LAYERS.items() if p != "fwctl"}
    assert documented == expected


@pytest.mark.parametrize(
    ("module", "layer"),
    [("fwctl", 1), ("fwctl.model.dynamics", 2), ("fwctl.io.logs", 4), ("sysid.data", 6),
     ("fwctl.cli.main", 7), ("fwctl.unknown", None)],
)
def test_layer_lookup(module, layer):
    assert _layer(module) == layer
