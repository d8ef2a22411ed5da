"""The import graph keeps the layering: no circle, no import between studies and reports, none upward.

Bottom up: plants, systems, analysis, results (the study directory's formats),
then studies and reports side by side, then the command line (the package
root). Every ``import`` statement counts, those inside functions too, so a
lazy import cannot hide a circle. The graph is read from the source files
with ``ast``; nothing is imported.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Folder -> the subpackage it holds (pyproject.toml's package-dir).
FOLDERS = {
    "plants": "logbalance.plants",
    "systems": "logbalance.systems",
    "analysis": "logbalance.analysis",
    "results": "logbalance.results",
    "studies": "logbalance.studies",
    "reports": "logbalance.reports",
    "logbalance": "logbalance",
}

#: Each layer's rank; a module may import only from a lower rank or its own.
RANK = {
    "plants": 0,
    "systems": 1,
    "analysis": 2,
    "results": 3,
    "studies": 4,
    "reports": 4,
    "logbalance": 5,
}

#: The largest module allowed, in lines.
MAX_LINES = 500


def _modules() -> dict[str, Path]:
    modules = {}
    for folder, package in FOLDERS.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            parts = path.relative_to(ROOT / folder).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            modules[".".join((package, *parts))] = path
    return modules


MODULES = _modules()


def _layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in RANK else "logbalance"


def _resolve(name: str) -> str | None:
    """The project module an imported name lives in (a name may be a module's attribute)."""
    while name:
        if name in MODULES:
            return name
        name = name.rpartition(".")[0]
    return None


def _imports(module: str, path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [f"{node.module}.{a.name}" for a in node.names]
        for name in names:
            target = _resolve(name) if name.startswith("logbalance") else None
            if target is not None and target != module:
                found.add(target)
    return found


GRAPH = {module: _imports(module, path) for module, path in MODULES.items()}


def test_the_graph_sees_every_layer():
    assert {_layer(m) for m in MODULES} == set(RANK)
    assert sum(len(v) for v in GRAPH.values()) > 100


def test_no_import_runs_up_a_layer_or_across_between_studies_and_reports():
    wrong = []
    for module, targets in GRAPH.items():
        for target in targets:
            here, there = _layer(module), _layer(target)
            if there == "logbalance" and target == "logbalance":
                continue  # the package root's __init__ holds only the version
            if RANK[there] > RANK[here] or (RANK[there] == RANK[here] and there != here):
                wrong.append(f"{module} -> {target}")
    assert not wrong, "imports against the layering:\n" + "\n".join(sorted(wrong))


#: What the reports may not import although it lies below them: they read the study directory and
#: never run or recompute the physics (the simulators, the closed loops, the analyses).
REPORTS_NEVER_IMPORT = (
    "logbalance.analysis",
    "logbalance.systems.loop.simulation",
    "logbalance.systems.loop.closed_loop",
    "logbalance.systems.loop.muscle_closed_loop",
)


def test_reports_read_the_study_directory_and_never_run_the_physics():
    wrong = [
        f"{module} -> {target}"
        for module, targets in GRAPH.items()
        if _layer(module) == "reports"
        for target in targets
        if target.startswith(REPORTS_NEVER_IMPORT)
    ]
    assert not wrong, "reports importing simulation or analysis:\n" + "\n".join(sorted(wrong))


def _cycle() -> list[str] | None:
    """One import circle among the project's modules, or None (depth-first search)."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for t in sorted(GRAPH[m]):
            if state.get(t) == 1:
                return [*stack[stack.index(t) :], t]
            if t not in state and (found := visit(t)) is not None:
                return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(GRAPH):
        if m not in state and (found := visit(m)) is not None:
            return found
    return None


def test_no_import_circle():
    circle = _cycle()
    assert circle is None, "import circle: " + " -> ".join(circle)


def test_the_cycle_search_finds_a_planted_circle(monkeypatch):
    a, b = "logbalance.plants.dynamics", "logbalance.plants.body_params"
    monkeypatch.setitem(GRAPH, b, GRAPH[b] | {a})
    assert a in GRAPH[a] or _cycle() is not None


@pytest.mark.parametrize("module", sorted(MODULES))
def test_module_is_under_the_size_limit(module):
    lines = len(MODULES[module].read_text().splitlines())
    assert lines < MAX_LINES, f"{MODULES[module].relative_to(ROOT)}: {lines} lines (limit {MAX_LINES})"
