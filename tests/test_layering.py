"""The package's layering, read from its source with ``ast`` (nothing is imported).

Every ``import`` and ``from ... import`` statement of every module of ``ifo_kit`` counts,
those inside functions too, relative imports resolved. ``from ifo_kit import X`` is an edge
to the submodule ``ifo_kit.X`` when X is one, else to ``ifo_kit/__init__.py``; an import of
a package ``ifo_kit.x`` is an edge to ``ifo_kit/x/__init__.py``.

- the core (everything outside ``ifo_kit/research/``, except the command line:
  ``ifo_kit/__main__.py`` and ``ifo_kit/cli*``) never imports the research wing;
- the import graph within ``ifo_kit`` has no cycle;
- every import of an ``ifo_kit`` module names a module that exists;
- every third-party module the package imports is a dependency ``pyproject.toml`` declares.
"""

from __future__ import annotations

import ast
import re
import sys
from collections import deque
from importlib.metadata import packages_distributions
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "ifo_kit"
WING = "ifo_kit.research"


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(path): path for path in sorted(PACKAGE.rglob("*.py"))}


MODULES = _modules()


def _lazy_exports() -> dict[str, str]:
    """``ifo_kit/__init__.py``'s ``_EXPORTS``: public name -> the module that defines it
    (``from ifo_kit import load_expert`` loads ``ifo_kit.experts`` on first use)."""
    tree = ast.parse(MODULES["ifo_kit"].read_text())
    for node in tree.body:
        if (isinstance(node, ast.AnnAssign | ast.Assign)
                and "_EXPORTS" in [getattr(t, "id", None) for t in
                                   (node.targets if isinstance(node, ast.Assign)
                                    else [node.target])]):
            return ast.literal_eval(node.value)
    return {}


EXPORTS = _lazy_exports()


def _is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def _resolve(name: str) -> str | None:
    """The module an imported dotted name loads: the longest prefix that is a module of
    the kit (``ifo_kit.results.records.SHIPPED_TABLE`` cannot be imported, but a prefix
    that is not a module is reported by the caller)."""
    parts = name.split(".")
    for end in range(len(parts), 0, -1):
        candidate = ".".join(parts[:end])
        if candidate in MODULES:
            return candidate
    return None


def _imports(module: str) -> list[tuple[int, str, str]]:
    """(line, the module as written, the kit module it loads or "") for each import of an
    ``ifo_kit`` name in ``module``."""
    path = MODULES[module]
    return _imports_in(path.read_text(), module, is_package=_is_package(module))


def _imports_in(source: str, module: str, is_package: bool = False) -> list[tuple[int, str, str]]:
    """:func:`_imports` of ``source``, read as the text of the kit module ``module``."""
    tree = ast.parse(source)
    package = module if is_package else module.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name == "ifo_kit" or alias.name.startswith("ifo_kit."):
                    target = alias.name if alias.name in MODULES else ""
                    found.append((node.lineno, alias.name, target))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = package.split(".")
                base_parts = base_parts[:len(base_parts) - (node.level - 1)]
                base = ".".join(base_parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            if not (base == "ifo_kit" or base.startswith("ifo_kit.")):
                continue
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                if sub in MODULES:  # a submodule: `from ifo_kit import envs`
                    found.append((node.lineno, sub, sub))
                    continue
                if base == "ifo_kit" and alias.name in EXPORTS:  # loaded on first use
                    found.append((node.lineno, sub, EXPORTS[alias.name]))
                else:  # a name defined in (or re-exported by) the module `base`
                    found.append((node.lineno, base, base if base in MODULES else ""))
    return sorted(set(found))


def _graph() -> dict[str, set[str]]:
    graph = {module: set() for module in MODULES}
    for module in MODULES:
        for _, _, target in _imports(module):
            if target and target != module:
                graph[module].add(target)
    return graph


def _in_wing(module: str) -> bool:
    return module == WING or module.startswith(WING + ".")


def _is_cli(module: str) -> bool:
    return module == "ifo_kit.__main__" or module.startswith("ifo_kit.cli")


def _where(module: str, line: int) -> str:
    return f"{MODULES[module].relative_to(PACKAGE.parent)}:{line}"


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One shortest cycle through each strongly connected component with more than one
    module (Tarjan's algorithm, then a breadth-first search inside the component)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def strongconnect(node: str) -> None:  # recursion depth <= number of modules
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for succ in sorted(graph[node]):
            if succ not in index:
                strongconnect(succ)
                low[node] = min(low[node], low[succ])
            elif succ in on_stack:
                low[node] = min(low[node], index[succ])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            strongconnect(node)

    cycles = []
    for component in sorted(components):
        members = set(component)
        start = component[0]
        parent = {start: None}
        queue = deque([start])
        closing = None
        while queue and closing is None:
            node = queue.popleft()
            for succ in sorted(graph[node] & members):
                if succ == start:
                    closing = node
                    break
                if succ not in parent:
                    parent[succ] = node
                    queue.append(succ)
        path = [closing]
        while parent[path[-1]] is not None:
            path.append(parent[path[-1]])
        cycles.append(path[::-1] + [start])
    return cycles


def test_the_walk_sees_the_package_and_its_wing():
    """Guards the walk itself: it finds the core, the wing and the command line, and
    resolves the import forms the kit uses."""
    assert {"ifo_kit", "ifo_kit.__main__", "ifo_kit.cli", "ifo_kit.methods.proprio",
            WING} <= set(MODULES)
    assert sum(_in_wing(module) for module in MODULES) >= 6
    rendering = {target for _, _, target in _imports("ifo_kit.rendering")}
    assert "ifo_kit._gl" in rendering  # `from ifo_kit import _gl` is the submodule
    assert EXPORTS["load_expert"] == "ifo_kit.experts"
    cli = {target for _, _, target in _imports("ifo_kit.cli.research")}
    assert any(_in_wing(target) for target in cli)  # imports inside functions count


def test_imports_resolve_as_python_resolves_them():
    """Each form of import, resolved to the kit module it loads."""
    def targets(source, module="ifo_kit.plotting.curves", is_package=False):
        return [target for _, _, target in _imports_in(source, module, is_package)]

    assert targets("from ifo_kit import research") == [WING]
    assert targets("from ifo_kit import load_expert, envs") == ["ifo_kit.envs", "ifo_kit.experts"]
    assert targets("from ifo_kit.results import curve_peaks") == ["ifo_kit.results"]
    assert targets("from ifo_kit.results.curves import curve_peaks") == ["ifo_kit.results.curves"]
    assert targets("import ifo_kit.research.study as s") == ["ifo_kit.research.study"]
    assert targets("def f():\n    from ..research import study") == ["ifo_kit.research.study"]
    assert targets("from . import style") == ["ifo_kit.plotting.style"]
    assert targets("from .records import curve_array", "ifo_kit.results",
                   is_package=True) == ["ifo_kit.results.records"]
    assert targets("import numpy\nfrom pathlib import Path") == []
    assert targets("from ifo_kit.study import study_table") == [""]  # no such module


def test_the_core_never_imports_the_research_wing():
    offending = [f"{_where(module, line)} imports {name}"
                 for module in MODULES if not (_in_wing(module) or _is_cli(module))
                 for line, name, target in _imports(module)
                 if _in_wing(name) or (target and _in_wing(target))]
    assert not offending, ("the core imports the research wing (move the function the core "
                           "needs into the core):\n" + "\n".join(offending))


def test_every_kit_import_names_an_existing_module():
    missing = [f"{_where(module, line)} imports {name}"
               for module in MODULES for line, name, target in _imports(module) if not target]
    assert not missing, "imports of kit modules that do not exist:\n" + "\n".join(missing)


def test_the_import_graph_has_no_cycle():
    cycles = _cycles(_graph())
    assert not cycles, "import cycles within ifo_kit:\n" + "\n".join(
        " -> ".join(cycle) for cycle in cycles)


def _third_party_imports() -> dict[str, list[str]]:
    """Top-level third-party module -> the kit modules that import it (stdlib and the kit
    itself left out; relative imports are the kit's)."""
    found: dict[str, list[str]] = {}
    for module, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.partition(".")[0]
                if top != "ifo_kit" and top not in sys.stdlib_module_names:
                    found.setdefault(top, []).append(module)
    return found


def _normalised(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def test_every_third_party_import_is_a_declared_dependency():
    tomllib = pytest.importorskip("tomllib")
    project = tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text())["project"]
    declared = {_normalised(re.split(r"[\[<>=!~; ]", requirement, maxsplit=1)[0])
                for requirement in project["dependencies"]}
    distributions = packages_distributions()
    imports = _third_party_imports()
    assert {"numpy", "torch", "pandas"} <= set(imports)  # the walk sees them
    undeclared = [f"{top} (imported by {', '.join(sorted(set(modules)))})"
                  for top, modules in sorted(imports.items())
                  if not {_normalised(d) for d in distributions.get(top, [top])} & declared]
    assert not undeclared, "imported but not in pyproject's dependencies:\n" + "\n".join(
        undeclared)
