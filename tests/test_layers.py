"""The package's layers point down, and no two twipkit modules import each other.

Read from the source with :mod:`ast` (nothing is imported): every ``import`` and ``from ...
import`` of a ``twipkit`` module anywhere in a file counts -- at the top, or inside a
function (a deferred import is still a dependency; deferring it only hides a cycle) -- except
under ``if TYPE_CHECKING:``, which never runs.

The order, highest first (a module may import its own layer and the layers below it)::

    cli, commands                         the command line
    studies, envs, export, identify, report
    analysis
    config.assembly                       the one assembly: scenario -> the engine's inputs
    sim
    control, estimation
    model
    params, errors, names, io, ...        and config's schemas (they read robot files)

``report`` (plots, pages) is imported only by code at the studies' level or above (studies,
envs, export, identify, the command line), never by compute code, and only ``report``
imports matplotlib. ``sim`` does not import ``control.factory`` (turning configuration into
controllers is the assembly's job).

Known exceptions are listed in ``ALLOWED`` with the reason and who removes them; each must
still exist (a stale entry fails), so the list only shrinks.
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "twipkit"

# (prefix, rank): the longest matching prefix decides a module's layer.
LAYERS: dict[str, int] = {
    "twipkit": 0,                 # errors, names, params, io, validation, batch, presets
    "twipkit.config": 0,          # the schemas (robot, scenario, sweep files)
    "twipkit.model": 1,
    "twipkit.control": 2,
    "twipkit.estimation": 2,
    "twipkit.sim": 3,
    "twipkit.config.assembly": 4,
    "twipkit.analysis": 5,
    "twipkit.studies": 6,
    "twipkit.envs": 6,
    "twipkit.export": 6,
    "twipkit.identify": 6,
    "twipkit.report": 6,
    "twipkit.commands": 7,
    "twipkit.cli": 7,
}
#: The lowest layer that may import twipkit.report (plots): the studies' level.
REPORT_USERS_FROM = LAYERS["twipkit.studies"]

#: Imports that break no rank but are still forbidden: (importer prefix, imported, why).
FORBIDDEN: tuple[tuple[str, str, str], ...] = (
    ("twipkit.sim", "twipkit.control.factory",
     "the simulator runs what it is given; building controllers from configuration belongs "
     "to the assembly (twipkit.config)"),
)

#: Known exceptions, each (importer, imported) with the reason it is allowed and who removes
#: it. Keep it short: each entry is work still to do (issue 11).
ALLOWED: dict[tuple[str, str], str] = {}
#: Modules outside report/ that still import matplotlib, with the reason.
MATPLOTLIB_ALLOWED: dict[str, str] = {}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES: dict[str, Path] = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(module: str) -> set[str]:
    """twipkit modules (as in MODULES) that ``module`` imports."""
    path = MODULES[module]
    return _imports_in(path.read_text(), module, is_package=path.name == "__init__.py")


def _imports_in(source: str, module: str, *, is_package: bool = False) -> set[str]:
    """twipkit modules (as in MODULES) that ``source``, the text of ``module``, imports."""
    tree = ast.parse(source)
    package = module if is_package else module.rpartition(".")[0]
    found: set[str] = set()

    def resolve(name: str) -> str | None:
        # the module itself, or the package a name was imported from
        while name and name not in MODULES:
            name = name.rpartition(".")[0]
        return name or None

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "twipkit":
                    found.add(resolve(alias.name))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            if source.split(".")[0] == "twipkit":
                for alias in node.names:
                    # ``from twipkit.sim import engine`` imports the module twipkit.sim.engine
                    target = f"{source}.{alias.name}"
                    found.add(target if target in MODULES else resolve(source))
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    found.discard(None)
    found.discard(module)
    return found  # type: ignore[return-value]


GRAPH: dict[str, set[str]] = {m: _imports(m) for m in MODULES}


def _layer(module: str) -> int:
    best = max((p for p in LAYERS if module == p or module.startswith(p + ".")), key=len)
    return LAYERS[best]


def _imports_matplotlib(module: str) -> bool:
    tree = ast.parse(MODULES[module].read_text())
    for node in ast.walk(tree):
        names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                 else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
        if any(n.split(".")[0] == "matplotlib" for n in names):
            return True
    return False


def test_the_graph_sees_the_package():
    # the parse must find the modules and their imports, or every check below passes vacuously
    assert {"twipkit.sim.engine", "twipkit.model.dynamics", "twipkit.cli"} <= set(MODULES)
    assert "twipkit.model.dynamics" in GRAPH["twipkit.cli"] or any(
        "twipkit.model" in m for m in GRAPH["twipkit.cli"])
    assert GRAPH["twipkit.model.dynamics"] and all(m in MODULES for g in GRAPH.values() for m in g)


def test_the_parser_sees_every_kind_of_import():
    # what the checks rely on: deferred, relative and from-package imports count; imports
    # under TYPE_CHECKING and of other packages do not
    source = """
import numpy
from typing import TYPE_CHECKING
import twipkit.model.dynamics
from twipkit.sim import engine
from .result import SimResult
from .. import names

def later():
    from twipkit.report.plots import save_simulation_plots

if TYPE_CHECKING:
    from twipkit.analysis.metrics import StepMetrics
"""
    found = _imports_in(source, "twipkit.sim.output")
    assert found == {"twipkit.model.dynamics", "twipkit.sim.engine", "twipkit.sim.result",
                     "twipkit.names", "twipkit.report.plots"}
    # ... and the rules flag such an import: sim importing report points up
    assert _layer("twipkit.report.plots") > _layer("twipkit.sim.output")


def test_every_module_has_a_layer():
    for module in MODULES:
        assert _layer(module) >= 0


def test_no_upward_imports():
    upward = sorted(
        f"{a} (layer {_layer(a)}) imports {b} (layer {_layer(b)})"
        for a, targets in GRAPH.items() for b in targets
        if _layer(b) > _layer(a) and (a, b) not in ALLOWED)
    assert not upward, "imports that point up:\n" + "\n".join(upward)


def test_compute_code_does_not_import_report():
    bad = sorted(f"{a} imports {b}" for a, targets in GRAPH.items() for b in targets
                 if b.startswith("twipkit.report") and _layer(a) < REPORT_USERS_FROM
                 and (a, b) not in ALLOWED)
    assert not bad, "compute code importing report/:\n" + "\n".join(bad)


def test_only_report_imports_matplotlib():
    users = {m for m in MODULES if _imports_matplotlib(m) and not m.startswith("twipkit.report")}
    bad = sorted(users - set(MATPLOTLIB_ALLOWED))
    assert not bad, f"modules outside report/ importing matplotlib: {bad}"
    stale = sorted(set(MATPLOTLIB_ALLOWED) - users)
    assert not stale, f"no longer import matplotlib: drop them from MATPLOTLIB_ALLOWED: {stale}"


def test_forbidden_imports():
    bad = sorted(f"{a} imports {b}: {why}" for prefix, b, why in FORBIDDEN
                 for a, targets in GRAPH.items()
                 if (a == prefix or a.startswith(prefix + ".")) and b in targets
                 and (a, b) not in ALLOWED)
    assert not bad, "\n".join(bad)


def _cycles() -> list[list[str]]:
    # Tarjan's strongly connected components; any component of two or more modules is a cycle
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def strong(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in GRAPH[v]:
            if (v, w) in ALLOWED:
                continue
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(GRAPH):
        if v not in index:
            strong(v)
    return out


def test_no_import_cycles():
    cycles = _cycles()
    assert not cycles, "modules that import each other (directly or round a loop):\n" + \
        "\n".join(" <-> ".join(c) for c in cycles)


def test_each_allowed_exception_is_still_needed():
    """A stale entry fails (the list only shrinks; it is empty now)."""
    stale = [f"{a} -> {b}" for a, b in sorted(ALLOWED) if b not in GRAPH.get(a, set())]
    assert not stale, f"no longer imported: drop them from ALLOWED: {stale}"


def test_params_builds_no_model():
    """A published linear-model robot file is read by params (plain data) and built into a
    LinearModel by the model layer (twipkit.model.load_robot): params imports nothing above
    it."""
    assert not {m for m in GRAPH.get("twipkit.params", set())
                if m.startswith("twipkit.model")}
