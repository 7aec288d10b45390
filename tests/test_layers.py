"""The import graph, parsed from the source (every import, at any depth): ngif_train's packages only
import down the order of docs/architecture.md, and the flow ngif_train → export → ngif_serve has no
way back; ngif_ray (the optional Ray extra) sits beside ngif_serve, which never imports it.
(tests/serve/test_serve_ops.py checks the same of ngif_serve at run time.)"""

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
ROOTS = {
    "ngif_train": REPO / "ngif_train",
    "ngif_export": REPO / "export",
    "ngif_serve": REPO / "ngif_serve",
    "ngif_ray": REPO / "ngif_ray",
}

# ngif_train's packages, lowest first; a package imports only from lower ranks (never from its own
# rank), and the top-level modules (errors, parallel, cli_errors) import no package.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("body", "viz"),
    ("synth",),
    ("data",),
    ("model",),
    ("training",),
    ("evaluation",),
)
TOP = ""  # ngif_train's top-level modules
RANK = {TOP: 0} | {package: rank + 1 for rank, packages in enumerate(LAYERS) for package in packages}


def _modules(top: str) -> dict[str, Path]:
    """Dotted module name → file, for every module of the top-level package `top`."""
    root = ROOTS[top]
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = path.relative_to(root).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join((top, *parts))] = path
    return out


def _imports(module: str, path: Path) -> Iterator[str]:
    """Every module that `module` imports, relative imports resolved; `from a import b` gives `a.b`."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")[: len(package.split(".")) - node.level + 1] if node.level else []
            name = ".".join([*base, *([node.module] if node.module else [])])
            yield name
            yield from (f"{name}.{alias.name}" for alias in node.names)


def _graph(top: str) -> dict[str, set[str]]:
    """Module of `top` → the modules it imports (any package's, ours or not)."""
    return {module: set(_imports(module, path)) for module, path in _modules(top).items()}


def _package(module: str) -> str:
    """The ngif_train package of a module of it (TOP for the top-level modules)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 2 or (len(parts) == 2 and parts[1] in RANK) else TOP


def _train_edges() -> dict[tuple[str, str], list[str]]:
    """(package, imported package) of ngif_train → its `module → imported` lines."""
    modules = _modules("ngif_train")
    edges = {}
    for module, imported in _graph("ngif_train").items():
        for target in sorted(imported):
            if target in modules and _package(target) != _package(module):
                edges.setdefault((_package(module), _package(target)), []).append(f"{module} → {target}")
    return edges


def _upward(edges: dict[tuple[str, str], list[str]]) -> list[str]:
    """The lines of the edges that do not point to a lower rank."""
    return [line for (a, b), lines in sorted(edges.items()) if RANK[b] >= RANK[a] for line in lines]


def _cycle(edges: set[tuple[str, str]]) -> list[str] | None:
    """One cycle of the directed graph `edges`, as its nodes in order, or None."""
    succ: dict[str, list[str]] = {}
    for a, b in edges:
        succ.setdefault(a, []).append(b)
    state: dict[str, int] = {}  # 1 on the DFS path, 2 done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(succ.get(node, [])):
            if state.get(nxt) == 1:
                return [*path[path.index(nxt) :], nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        state[node] = 2
        path.pop()
        return None

    for node in sorted(succ):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_the_parser_sees_the_imports() -> None:
    """A graph the rules below accept must not be an empty one."""
    edges = _train_edges()
    assert ("evaluation", "model") in edges and ("data", "body") in edges, edges
    assert ("body", TOP) in edges  # smpl_file → errors


def test_every_package_of_ngif_train_has_a_layer() -> None:
    packages = {p.parent.name for p in ROOTS["ngif_train"].glob("*/__init__.py")}
    layered = set(RANK) - {TOP}
    assert packages == layered, (
        f"place each package in LAYERS (and docs/architecture.md): {packages ^ layered}"
    )


def test_no_cycle_between_the_packages_of_ngif_train() -> None:
    cycle = _cycle(set(_train_edges()))
    assert cycle is None, " → ".join(p or "ngif_train" for p in cycle or [])


def test_ngif_train_imports_only_down_its_layers() -> None:
    upward = _upward(_train_edges())
    assert not upward, "imports up or across the layers of docs/architecture.md:\n" + "\n".join(upward)


@pytest.mark.parametrize(
    ("top", "forbidden"),
    [
        ("ngif_serve", ("torch", "ngif_train", "ngif_export", "ray", "ngif_ray")),
        ("ngif_ray", ("torch", "ngif_train", "ngif_export")),
        ("ngif_train", ("ngif_export",)),
    ],
)
def test_the_flow_has_no_way_back(top: str, forbidden: tuple[str, ...]) -> None:
    back = sorted(
        f"{module} → {target}"
        for module, imported in _graph(top).items()
        for target in imported
        if target.split(".")[0] in forbidden
    )
    assert not back, "\n".join(back)


# ngif_serve's layers, lowest first: the engine (file → mesh → GLB) knows no HTTP, the api builds on it,
# and the top-level modules (the CLIs) sit on both; nothing imports up.
SERVE_LAYERS = ("ngif_serve.engine", "ngif_serve.api", "ngif_serve")


def _serve_layer(module: str) -> int:
    return next(rank for rank, layer in enumerate(SERVE_LAYERS) if module.startswith(layer))


def test_ngif_serve_imports_only_down_engine_api_cli() -> None:
    modules = _modules("ngif_serve")
    edges = {
        (module, target)
        for module, imported in _graph("ngif_serve").items()
        for target in imported
        if target in modules and target != "ngif_serve"  # the package itself holds only __version__
    }
    assert ("ngif_serve.api.state", "ngif_serve.engine.runtime") in edges  # the parser sees the layers
    upward = sorted(f"{a} → {b}" for a, b in edges if _serve_layer(b) > _serve_layer(a))
    assert not upward, "ngif_serve imports up (engine → api → CLIs):\n" + "\n".join(upward)


def test_the_checks_catch_a_cycle_and_an_upward_import() -> None:
    assert _cycle({("data", "synth"), ("synth", "data"), ("model", "body")}) == ["data", "synth", "data"]
    assert _cycle({("evaluation", "training"), ("training", "model")}) is None
    fake = {("training", "evaluation"): ["up"], ("body", "viz"): ["across"], ("model", TOP): ["down"]}
    assert _upward(fake) == ["across", "up"]
