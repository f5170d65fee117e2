"""The layout of docs/layout.md, held against the package's imports.

The layer table is read from the page itself, so the page and the rule cannot drift apart.
Every ``import`` and ``from ... import`` of every module counts, at module level or inside a
function (a lazy import is still a dependency).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import quadattitude

PACKAGE = Path(quadattitude.__file__).resolve().parent
LAYOUT = Path(__file__).resolve().parents[1] / "docs" / "layout.md"


def layers() -> dict[str, int]:
    """``{unit: layer}`` from the ``layer N: unit unit ...`` lines of docs/layout.md."""
    found = re.findall(r"^layer (\d+): (.+)$", LAYOUT.read_text(), flags=re.M)
    out: dict[str, int] = {}
    for number, units in found:
        for unit in units.split():
            assert unit not in out, f"{unit} is on two layers of docs/layout.md"
            out[unit] = int(number)
    return out


def modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = modules()


def _resolve(name: str) -> str | None:
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def imports() -> list[tuple[str, str, str]]:
    """``(importer, imported module, imported name)`` for every import of a package module."""
    out = []
    for module, path in MODULES.items():
        package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package[: len(package) - node.level + 1]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                if not target.startswith("quadattitude"):
                    continue
                for alias in node.names:
                    imported = _resolve(f"{target}.{alias.name}") or _resolve(target)
                    if imported and imported != module:
                        # "from pkg import submodule" imports the submodule; otherwise a name of target
                        is_module = imported == f"{target}.{alias.name}"
                        out.append((module, imported, "" if is_module else alias.name))
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.startswith("quadattitude"):
                        imported = _resolve(alias.name)
                        if imported and imported != module:
                            out.append((module, imported, ""))
    return out


IMPORTS = imports()


def unit_of(module: str, table: dict[str, int]) -> str:
    parts = module.split(".")
    for n in range(len(parts), 0, -1):
        candidate = ".".join(parts[:n])
        if candidate in table:
            return candidate
    raise AssertionError(f"{module} belongs to no unit of docs/layout.md's layer table")


def test_the_layout_page_places_every_module_of_the_package():
    table = layers()
    assert len(table) >= 10 and table["quadattitude"] == max(table.values())
    for module in MODULES:
        unit_of(module, table)
    # and every unit it names exists
    assert all(u in MODULES for u in table), sorted(u for u in table if u not in MODULES)


def upward(edges: list[tuple[str, str, str]], table: dict[str, int]) -> list[str]:
    """The imports that do not go down the layers (nor stay inside their unit)."""
    wrong = []
    for importer, imported, _ in edges:
        a, b = unit_of(importer, table), unit_of(imported, table)
        if a != b and table[b] >= table[a]:
            wrong.append(f"{importer} (layer {table[a]}) imports {imported} (layer {table[b]})")
    return sorted(set(wrong))


def cycles(edges: list[tuple[str, str, str]]) -> list[list[str]]:
    """The import cycles: Tarjan's strongly connected components of more than one module."""
    graph: dict[str, set[str]] = {}
    for importer, imported, _ in edges:
        graph.setdefault(importer, set()).add(imported)
        graph.setdefault(imported, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    found = []
    for root in sorted(graph):
        if root in index:
            continue
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        work = [(root, iter(sorted(graph[root])))]
        while work:
            node, children = work[-1]
            for child in children:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    if len(component) > 1:
                        found.append(sorted(component))
    return found


def private(edges: list[tuple[str, str, str]], table: dict[str, int]) -> list[str]:
    """Private names, or names of a private module, taken from another unit (the base
    layer 0's private modules excepted: they are the package's shared internals)."""
    base = {u for u, n in table.items() if n == 0}
    wrong = []
    for importer, imported, name in edges:
        a, b = unit_of(importer, table), unit_of(imported, table)
        if a == b:
            continue
        private_module = any(part.startswith("_") for part in imported.split(".")[1:]) and b not in base
        if private_module or (name.startswith("_") and not name.startswith("__")):
            wrong.append(f"{importer} takes {imported}{'.' + name if name else ''}")
    return sorted(set(wrong))


def test_every_import_goes_down_the_layers_or_stays_in_its_unit():
    assert not upward(IMPORTS, layers()), "\n".join(upward(IMPORTS, layers()))


def test_the_import_graph_has_no_cycle():
    assert not cycles(IMPORTS), cycles(IMPORTS)


def test_no_private_name_crosses_a_unit():
    assert not private(IMPORTS, layers()), "\n".join(private(IMPORTS, layers()))


def test_the_checks_find_what_they_look_for():
    table = layers()
    # an upward import, and a study importing the other study, are found; a downward one is not
    assert upward([("quadattitude.sim.loop", "quadattitude.runner.episodes", "run_episodes")], table)
    assert upward([("quadattitude.analysis.robustness", "quadattitude.harness.sweep", "SweepConfig")], table)
    assert not upward([("quadattitude.runner.episodes", "quadattitude.sim.loop", "run_batch")], table)
    assert upward([("quadattitude._validate", "quadattitude.model", "CONTROL_DT")], table)
    # a cycle of three, and none in a chain
    ring = [("quadattitude.a", "quadattitude.b", ""), ("quadattitude.b", "quadattitude.c", ""), ("quadattitude.c", "quadattitude.a", "")]
    assert cycles(ring) == [["quadattitude.a", "quadattitude.b", "quadattitude.c"]]
    assert cycles(ring[:2]) == []
    # a private module or name of another unit; the base layer's internals are allowed
    assert private([("quadattitude.env.attitude", "quadattitude.plant._kernels", "")], table)
    assert private([("quadattitude.cli.margin", "quadattitude.analysis.robustness", "_scale_range")], table)
    assert not private([("quadattitude.sim.loop", "quadattitude._validate", "")], table)


def test_no_module_of_the_package_is_over_400_lines():
    long = {m: n for m, p in MODULES.items() if (n := len(p.read_text().splitlines())) > 400}
    assert not long, long
