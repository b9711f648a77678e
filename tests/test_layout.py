"""The import layout (issue 40): no import circle in the add-on or the scripts, and no import
from a lower floor of the add-on to a higher one.

Plain Python: the modules are parsed with ``ast``, never imported, so no bpy is needed. Every
``import`` statement counts, at module level or inside a function (a lazy import still ties the
two modules together); relative imports are resolved against the importing module's package.
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = "camdodge_addon"

# The floors, bottom up: a module may import its own floor and the floors below it.
BOTTOM = {"settings", "tags", "errors", "session"}
FLOORS = {"core": 1, "blender": 2, "stages": 3, "ui": 4, "api": 4}
# The package's own __init__ (registration) and the API may import anything.
UNBOUND = {PACKAGE, f"{PACKAGE}.api"}


def _modules():
    """Every module of the add-on and the scripts: dotted name -> (path, is a package)."""
    found = {}
    for path in sorted((ROOT / PACKAGE).rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        if is_package:
            parts.pop()
        found[".".join(parts)] = (path, is_package)
    for path in sorted((ROOT / "scripts").glob("*.py")):
        # The scripts import each other by bare name (their folder is on sys.path).
        found[f"scripts.{path.stem}"] = (path, False)
    return found


def _imported_names(name, path, is_package):
    """For each name an import statement of the module reaches: the dotted names it may be,
    most specific first (``from x import y`` is the module x.y when there is one, else x)."""
    package = name if is_package else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                yield [".".join(parts[:n]) for n in range(len(parts), 0, -1)]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                base = ".".join(base + ([node.module] if node.module else []))
            else:
                base = node.module
            for alias in node.names:
                yield [f"{base}.{alias.name}", base]


def import_graph():
    """module -> the set of modules of the add-on and the scripts it imports."""
    modules = _modules()
    graph = {}
    for name, (path, is_package) in modules.items():
        targets = set()
        for candidates in _imported_names(name, path, is_package):
            if name.startswith("scripts."):
                # A script's bare-name import finds the scripts folder first.
                candidates = [f"scripts.{c}" for c in candidates] + candidates
            found = next((c for c in candidates if c in modules), None)
            if found is not None and found != name:
                targets.add(found)
        graph[name] = targets
    return graph


def _floor(name):
    parts = name.split(".")
    if parts[0] != PACKAGE or len(parts) < 2:
        return None
    return 0 if parts[1] in BOTTOM else FLOORS.get(parts[1])


def cycles(graph):
    """(circle, its component) for each strongly connected component of more than one
    module (Tarjan): the circle a shortest one through it, the component all its modules."""
    index, low, stack, on_stack, components = {}, {}, [], set(), []

    def visit(node):
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in sorted(graph[node]):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = set()
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.add(member)
                if member == node:
                    break
            if len(component) > 1:
                components.append(component)

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return [(_circle_in(graph, c), sorted(c)) for c in components]


def _circle_in(graph, component):
    """A shortest circle through the component's first module, as a list of modules."""
    start = min(component)
    paths = {start: [start]}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for target in sorted(graph[node] & component):
                if target == start:
                    return paths[node] + [start]
                if target not in paths:
                    paths[target] = paths[node] + [target]
                    following.append(target)
        frontier = following
    raise AssertionError(f"no circle through {start}")


def upward_imports(graph):
    """(importer, imported) pairs where a lower floor of the add-on imports a higher one."""
    upward = []
    for name, targets in sorted(graph.items()):
        floor = _floor(name)
        if name in UNBOUND or floor is None:
            continue
        for target in sorted(targets):
            target_floor = 5 if target in UNBOUND else _floor(target)
            if target_floor is not None and target_floor > floor:
                upward.append((name, target))
    return upward


def test_the_graph_sees_module_level_function_level_and_relative_imports():
    graph = import_graph()
    # module level, relative, ``from .. import module``
    assert "camdodge_addon.tags" in graph["camdodge_addon.blender.motors"]
    assert "camdodge_addon.core.danger" in graph["camdodge_addon.blender.motors"]
    # function level, relative within the floor
    assert "camdodge_addon.blender.world" in graph["camdodge_addon.blender.motors"]
    # absolute import of the package from a script, and a bare-name import between scripts
    assert "camdodge_addon.stages.compare" in graph["scripts.evaluate"]
    assert "scripts.shotlib" in graph["scripts.evaluate"]


def test_the_checks_catch_a_circle_and_an_upward_import():
    graph = {
        "camdodge_addon.core.a": {"camdodge_addon.blender.b"},
        "camdodge_addon.blender.b": {"camdodge_addon.core.a"},
        "scripts.x": {"scripts.y"},
        "scripts.y": {"scripts.x", "camdodge_addon.core.a"},
    }
    assert sorted(circle for circle, _ in cycles(graph)) == [
        ["camdodge_addon.blender.b", "camdodge_addon.core.a", "camdodge_addon.blender.b"],
        ["scripts.x", "scripts.y", "scripts.x"],
    ]
    assert upward_imports(graph) == [("camdodge_addon.core.a", "camdodge_addon.blender.b")]


def test_no_import_circle():
    circles = cycles(import_graph())
    assert not circles, "import circles:\n" + "\n".join(
        " -> ".join(circle) + f"  (all tied: {', '.join(component)})"
        for circle, component in circles
    )


def test_no_import_from_a_lower_floor_to_a_higher_one():
    upward = upward_imports(import_graph())
    assert not upward, "upward imports:\n" + "\n".join(f"{a} -> {b}" for a, b in upward)


# Every room at most this many lines: the add-on's modules, and the scripts outside the
# benchmarks (``bench_*.py``, which lay out one measurement each from top to bottom).
MODULE_LINES = 450
SCRIPT_LINES = 250


def _oversized():
    modules = [(p, MODULE_LINES) for p in sorted((ROOT / PACKAGE).rglob("*.py"))]
    scripts = [(p, SCRIPT_LINES) for p in sorted((ROOT / "scripts").glob("*.py"))]
    scripts = [(p, limit) for p, limit in scripts if not p.name.startswith("bench_")]
    sizes = [(p, len(p.read_text().splitlines()), limit) for p, limit in modules + scripts]
    return [(str(p.relative_to(ROOT)), n, limit) for p, n, limit in sizes if n > limit]


def test_every_module_and_script_fits_its_room():
    oversized = _oversized()
    assert not oversized, "\n".join(
        f"{p}: {n} lines (at most {limit})" for p, n, limit in oversized
    )
