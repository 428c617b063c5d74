"""The package layering, read from the source (AST): ``scheduler`` is pure planning and
dispatch and imports nothing from ``scenarios`` (its ``run`` shim forwards by name), and
project modules import project modules at the top, not inside functions, except a module
whose import needs an optional heavy dependency (libsumo, matplotlib, ...)."""
from __future__ import annotations

import ast

from tests._imports import MODULES, ROOT, imports, modules_needing, project_module, tree_of

HEAVY = frozenset({"libsumo", "sumo", "sumolib", "traci", "matplotlib", "pyrosm", "osmium"})
#: function-level imports of project modules that remain in files other branches own, each
#: with why; the set may only shrink (a new entry needs a reason here)
ALLOWED = {
    ("scenarios/sweep.py", "scenarios.config"): "sweep workers import late (owner: sweep branch)",
    ("scenarios/report.py", "scenarios.sweep"): "report imports the sweep late (owner: report branch)",
    ("scenarios/live_traffic.py", "sumo_nets.lines"): "owner: modes branch",
    ("sumo_nets/import_cli.py", "sumo_nets.osm_import"): "the CLI loads one importer per command",
    ("sumo_nets/import_cli.py", "sumo_nets.monaco"): "the CLI loads one importer per command",
    ("sumo_nets/import_cli.py", "sumo_nets.gtfs"): "the CLI loads one importer per command",
    ("sumo_nets/build.py", "sumo_nets.city_import"): "city_import imports build (a cycle)",
    ("scenarios/cosim/traffic.py", "scenarios.cosim.capacity"): "capacity imports traffic (a cycle)",
    ("sumo_nets/network_folder.py", "sumo_nets.build"): "sumo_nets.build imports network_folder (a cycle)",
    ("scenarios/planning_history.py", "scenarios.app"): "app imports planning_history (a cycle)",
}


def _tree(module: str) -> ast.Module:
    return tree_of(MODULES[module])


def _imports(node: ast.AST, module: str) -> list[tuple[ast.stmt, str]]:
    return imports(node, module, MODULES[module].name == "__init__.py" if module in MODULES else False)


def _needs_heavy(module: str) -> bool:
    return module in modules_needing(HEAVY)


_project = project_module


def test_scheduler_imports_nothing_from_scenarios():
    bad = [f"{MODULES[m].relative_to(ROOT)}:{stmt.lineno} imports {name}"
           for m in MODULES if m.startswith("scheduler") and m != "scheduler.run"
           for stmt, name in _imports(_tree(m), m) if name.split(".")[0] == "scenarios"]
    assert not bad, bad
    # the shim forwards by name: no import statement of scenarios at all
    assert not [n for _, n in _imports(_tree("scheduler.run"), "scheduler.run") if n.startswith("scenarios")]


def test_no_function_level_imports_of_project_modules():
    bad = []
    for m, path in MODULES.items():
        tree = _tree(m)
        rel = str(path.relative_to(ROOT))
        for f in ast.walk(tree):
            if not isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for stmt, name in _imports(f, m):
                dep = _project(name)
                if dep is None or _needs_heavy(dep) or (rel, dep) in ALLOWED or (rel, name) in ALLOWED:
                    continue
                bad.append(f"{rel}:{stmt.lineno} imports {name} inside {f.name}()")
    assert not bad, "\n".join(sorted(set(bad)))


def test_the_allowed_list_has_no_stale_entries():
    live = set()
    for m, path in MODULES.items():
        rel = str(path.relative_to(ROOT))
        for f in ast.walk(_tree(m)):
            if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef)):
                live |= {(rel, _project(name)) for _, name in _imports(f, m)} | \
                        {(rel, name) for _, name in _imports(f, m)}
    assert not set(ALLOWED) - live, sorted(set(ALLOWED) - live)


def test_the_checker_sees_a_violation(tmp_path):
    # the checker itself: a function-level import is found, a top-level one is not
    tree = ast.parse("import os\nfrom scheduler import plan\ndef f():\n    from scenarios import config\n")
    names = [n for _, n in _imports(tree.body[2], "scheduler.plan")]
    assert names == ["scenarios", "scenarios.config"] and "scheduler" in {n for _, n in _imports(tree, "scheduler.plan")}
