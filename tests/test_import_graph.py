"""derrt's modules import one another without a circle.

A circle makes the import order matter (a module half-initialised when the other one
asks for its names) and hides which module depends on which. Imports inside functions
count too: deferring one only postpones the circle to the first call. Imports guarded
by ``if TYPE_CHECKING:`` are left out (they never run).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "derrt"


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(tree: ast.AST):
    """Every Import / ImportFrom node, at any depth, except under ``if TYPE_CHECKING:``."""
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            for child in node.orelse:
                yield from _imports_in(child)
            continue
        yield from _imports_in(node)


def _imports_in(node: ast.AST):
    if isinstance(node, (ast.Import, ast.ImportFrom)):
        yield node
    yield from _imports(node)


def imported(name: str, path: Path, known: set[str]) -> set[str]:
    """The derrt modules that module ``name`` (file ``path``) imports.

    ``from P import x`` names the submodule ``P.x`` when there is one (importing a
    submodule, not the package's re-export), else the module ``P``.
    """
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    for node in _imports(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        else:
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            targets = [f"{source}.{a.name}" if f"{source}.{a.name}" in known else source for a in node.names]
        for target in targets:
            while target and target not in known:   # `import derrt.models.gru as g` -> derrt.models.gru
                target = target.rpartition(".")[0]
            if target and target != name:
                out.add(target)
    return out


def graph() -> dict[str, set[str]]:
    found = modules()
    known = set(found)
    return {name: imported(name, path, known) for name, path in found.items()}


def find_cycle(edges: dict[str, set[str]]) -> list[str] | None:
    """One import circle as ``[a, b, ..., a]``, or None (depth-first search)."""
    state: dict[str, int] = {}   # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(edges):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def test_the_parser_sees_relative_lazy_and_submodule_imports():
    edges = graph()
    assert "derrt.seam" in edges["derrt.steering"]
    # `from . import collision` in the package is an edge to the submodule, `from .. import _validate` too
    assert "derrt.collision" in edges["derrt"] and "derrt._validate" in edges["derrt.seam"]
    # lazy imports inside functions count
    assert "derrt.models.gru" in edges["derrt.models"]


def test_the_seam_and_the_map_readers_depend_on_neither_side():
    """The planner and the models both import the seam; the world imports the map readers."""
    edges = graph()
    sides = ("derrt.steering", "derrt.models", "derrt.rrtstar")
    assert not {m for m in edges["derrt.seam"] if m.startswith(sides)}
    assert "derrt.world" not in edges["derrt.maps"] and "derrt.maps" in edges["derrt.world"]


def test_find_cycle_reports_the_circle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycle_in_derrt():
    cycle = find_cycle(graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def layers() -> list[tuple[str, set[str]]]:
    """The layers of docs/architecture.md's module map, lowest first, read from its table (so
    the documented and the tested layers are one): a cell's `name` is a module, `pkg/` a
    package with its submodules ("all but `x`" leaves `pkg.x` out), `derrt/__init__` the top."""
    text = (PACKAGE.parent / "docs" / "architecture.md").read_text()
    table = text.split("## Module map", 1)[1].split("\n## ", 1)[0]
    known = set(modules())
    out = []
    for line in table.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if not line.startswith("| ") or cells[0] in ("layer", "") or set(cells[0]) <= set("-:"):
            continue
        left_out = set(re.findall(r"all but `([^`]+)`", cells[1]))
        members: set[str] = set()
        for name in re.findall(r"`([^`]+)`", cells[1]):
            if name in left_out:
                continue
            dotted = "derrt" if name == "derrt/__init__" else "derrt." + name.rstrip("/").replace("/", ".")
            if name.endswith("/"):
                members |= {m for m in known if m == dotted or m.startswith(dotted + ".")}
                members -= {f"{dotted}.{x}" for x in left_out}
            else:
                members.add(dotted)
        out.append((cells[0], members))
    return out


def test_the_documented_layers_name_real_modules_once_each():
    found = layers()
    assert [name for name, _ in found][:2] == ["base", "geometry"] and len(found) >= 5
    every = [m for _, members in found for m in members]
    assert len(every) == len(set(every)), "a module in two layers"
    assert set(every) <= set(modules()), f"not modules: {sorted(set(every) - set(modules()))}"


def test_every_module_has_a_layer_and_imports_only_from_its_layer_or_below():
    found = layers()
    level = {m: i for i, (_, members) in enumerate(found) for m in members}
    edges = graph()
    assert set(edges) == set(level), f"modules without a layer: {sorted(set(edges) - set(level))}"
    upward = [f"{a} ({found[level[a]][0]}) imports {b} ({found[level[b]][0]})"
              for a, targets in edges.items() for b in targets if level[b] > level[a]]
    assert not upward, "imports against the layers: " + "; ".join(sorted(upward))


def test_the_splits_live_in_one_module_and_every_generator_takes_them_from_there():
    for path in (PACKAGE / "envs").glob("*.py"):
        tree = ast.parse(path.read_text())
        defined = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
        assert path.name == "splits.py" or "split_rng" not in defined, path
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and {"split_rng", "SPLITS"} & {a.name for a in node.names}:
                assert node.module == "splits", f"{path.name} imports the splits from {node.module}"
