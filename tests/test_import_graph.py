"""The package's import graph: no circle, no import from a higher layer, and nothing outside
the command line imports it.

The layers are the table of docs/architecture.md, bottom first (``LAYERS``); a module imports
only from its own layer and the ones below it.

Every import counts, module-level or inside a function (a lazy import still ties the two
modules together); only imports under ``if TYPE_CHECKING:`` are left out, since they never
run.
"""

from __future__ import annotations

import ast
from pathlib import Path

import losavoid

ROOT = Path(losavoid.__file__).parent

# bottom first; a module belongs to the layer of its longest matching prefix
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("plumbing", ("losavoid", "losavoid.io", "losavoid.methods", "losavoid.units",
                  "losavoid.sim.jitcache")),
    ("geometry", ("losavoid.geometry", "losavoid.paths")),
    ("laws", ("losavoid.laws",)),
    ("input", ("losavoid.scenario", "losavoid.scenario_records", "losavoid.unit_checks",
               "losavoid.encounter_check")),
    ("simulation", ("losavoid.sim",)),
    ("presentation", ("losavoid.viz",)),
    ("analysis", ("losavoid.runs", "losavoid.certify", "losavoid.experiments",
                  "losavoid.swarm")),
    ("perception", ("losavoid.perception",)),
    ("robot", ("losavoid.robot", "losavoid.rig", "losavoid.foxglove")),
    ("cli", ("losavoid.cli", "losavoid.__main__")),
)  # fmt: skip


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for inner in node.body:
                skip.update(id(n) for n in ast.walk(inner))
    return skip


def import_graph(root: Path = ROOT) -> dict[str, set[str]]:
    """Module -> the package's modules it imports (runtime imports only)."""
    files = {_module_name(p, root): p for p in root.rglob("*.py")}
    graph: dict[str, set[str]] = {name: set() for name in files}
    for name, path in files.items():
        tree = ast.parse(path.read_text())
        skip = _type_checking_nodes(tree)
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(tree):
            if id(node) in skip:
                continue
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(up + ([node.module] if node.module else []))
                targets = [base] + [f"{base}.{a.name}" for a in node.names]
            graph[name].update(t for t in targets if t in files and t != name)
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def layer_of(module: str) -> int | None:
    """Index in ``LAYERS`` of the module's layer (longest prefix), None if it has none."""
    best: tuple[int, int] | None = None
    for i, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            # the root package "losavoid" is itself plumbing, not a prefix of every module
            inside = module == p or (p != "losavoid" and module.startswith(p + "."))
            if inside and (best is None or len(p) > best[1]):
                best = (i, len(p))
    return None if best is None else best[0]


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    """Every import of a module from a layer above its own, as 'a (layer) -> b (layer)'."""
    found = []
    for a in sorted(graph):
        for b in sorted(graph[a]):
            la, lb = layer_of(a), layer_of(b)
            if la is not None and lb is not None and lb > la:
                found.append(f"{a} ({LAYERS[la][0]}) -> {b} ({LAYERS[lb][0]})")
    return found


def test_every_module_has_a_layer():
    graph = import_graph()
    assert len(graph) > 100
    assert [m for m in graph if layer_of(m) is None] == []


def test_no_module_imports_from_a_higher_layer():
    assert upward_imports(import_graph()) == []


def test_the_package_has_no_import_circle():
    assert circles(import_graph()) == []


def _in_cli(name: str) -> bool:
    return name == "losavoid.cli" or name.startswith("losavoid.cli.")


def test_nothing_below_the_command_line_imports_it():
    importers = sorted(
        m for m, deps in import_graph().items() if not _in_cli(m) and any(_in_cli(d) for d in deps)
    )
    assert importers == ["losavoid.__main__"]


def test_a_circle_or_a_cli_import_added_is_found(tmp_path):
    pkg = tmp_path / "losavoid"
    (pkg / "laws").mkdir(parents=True)
    (pkg / "cli").mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "cli" / "__init__.py").write_text("")
    (pkg / "cli" / "app.py").write_text("from losavoid.laws import a\n")
    (pkg / "laws" / "__init__.py").write_text("")
    (pkg / "laws" / "a.py").write_text("def f():\n    from . import b\n")  # lazy, still counts
    (pkg / "laws" / "b.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from losavoid.cli.app import x\n"
    )
    graph = import_graph(pkg)
    assert circles(graph) == []  # a type-only import ties nothing
    (pkg / "laws" / "b.py").write_text("from losavoid.laws.a import f\nimport losavoid.cli.app\n")
    graph = import_graph(pkg)
    assert circles(graph) == [["losavoid.cli.app", "losavoid.laws.a", "losavoid.laws.b"]]
    assert "losavoid.cli.app" in graph["losavoid.laws.b"]


def test_an_upward_import_added_is_found(tmp_path):
    pkg = tmp_path / "losavoid"
    (pkg / "laws").mkdir(parents=True)
    (pkg / "sim").mkdir()
    for f in ("__init__.py", "laws/__init__.py", "sim/__init__.py", "geometry.py"):
        (pkg / f).write_text("")
    (pkg / "sim" / "engine.py").write_text("from losavoid.laws import los\n")  # down: fine
    (pkg / "laws" / "los.py").write_text("from losavoid import geometry\n")
    assert upward_imports(import_graph(pkg)) == []
    (pkg / "laws" / "los.py").write_text("def f():\n    from losavoid.sim import engine\n")
    assert upward_imports(import_graph(pkg)) == [
        "losavoid.laws.los (laws) -> losavoid.sim (simulation)",
        "losavoid.laws.los (laws) -> losavoid.sim.engine (simulation)",
    ]
