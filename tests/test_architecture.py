"""The package's layers: no module imports a layer above its own, and the module import graph has no cycles.

Layers, low to high (docs/ARCHITECTURE.md): utils < kernels < rmp < env < learn < export / mpc / render / bench /
sizes < eval < sim2sim / usd < playback < the command modules (warp_quad/<name>.py). Every import counts, those
inside functions too.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "warp_quad"
LAYERS = {
    "utils": 0,
    "kernels": 1,
    "rmp": 2,
    "env": 3,
    "learn": 4,
    "export": 5,
    "mpc": 5,
    "render": 5,
    "bench": 5,
    "sizes": 5,  # warp_quad/sizes.py, a module: the memory estimates the commands and the layers above check
    "eval": 6,
    "sim2sim": 7,
    "usd": 7,
    "playback": 8,
}
COMMAND_LAYER = 9


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def layer_of(module: str) -> int:
    parts = module.split(".")
    if len(parts) == 1:
        return -1  # the package root: a docstring and the version, it imports nothing
    if parts[1] in LAYERS:
        return LAYERS[parts[1]]
    if len(parts) == 2 and (PACKAGE / f"{parts[1]}.py").is_file():
        return COMMAND_LAYER
    raise AssertionError(f"{module} is in no layer: add its folder to LAYERS here and to docs/ARCHITECTURE.md")


def resolve(importer: str, node: ast.ImportFrom | ast.Import) -> list[str]:
    """The warp_quad modules an import statement loads (a `from pkg import sub` names the submodule)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names if alias.name.split(".")[0] == "warp_quad"]
    if node.level:
        package = importer.split(".") if MODULES[importer].name == "__init__.py" else importer.split(".")[:-1]
        base = ".".join(package[: len(package) - node.level + 1] + ([node.module] if node.module else []))
    else:
        base = node.module or ""
    if base.split(".")[0] != "warp_quad":
        return []
    targets = [f"{base}.{alias.name}" for alias in node.names if f"{base}.{alias.name}" in MODULES]
    if len(targets) < len(node.names):
        targets.append(base)
    return targets


def import_graph() -> dict[str, set[str]]:
    graph = {}
    for module, path in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        targets = set()
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                targets.update(resolve(module, node))
        unknown = sorted(t for t in targets if t not in MODULES)
        assert not unknown, f"{module} imports modules that do not exist: {unknown}"
        graph[module] = targets - {module}
    return graph


GRAPH = import_graph()


def test_every_module_has_a_layer():
    for module in MODULES:
        layer_of(module)
    assert {m.split(".")[1] for m in MODULES if "." in m} >= {
        "utils",
        "kernels",
        "rmp",
        "env",
        "learn",
        "eval",
        "usd",
        "bench",
    }


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_imports_a_layer_above_its_own(module):
    upward = sorted(t for t in GRAPH[module] if layer_of(t) > layer_of(module))
    assert not upward, f"{module} (layer {layer_of(module)}) imports higher layers: {upward}"


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state = dict.fromkeys(graph, 0)  # 0 unvisited, 1 on the current path, 2 done
    path: list[str] = []

    def visit(node):
        state[node] = 1
        path.append(node)
        for target in sorted(graph[node]):
            if state[target] == 1:
                return path[path.index(target) :] + [target]
            if state[target] == 0 and (cycle := visit(target)):
                return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if state[node] == 0 and (cycle := visit(node)):
            return cycle
    return None


def test_the_import_graph_has_no_cycles():
    cycle = find_cycle(GRAPH)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_checks_catch_what_they_are_for():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None
    assert layer_of("warp_quad.kernels.env.rewards") < layer_of("warp_quad.env.quadruped") < layer_of("warp_quad.train")
    relative = ast.parse("from ..kernels.env import rewards\nfrom . import config").body
    assert resolve("warp_quad.env.quadruped", relative[0]) == ["warp_quad.kernels.env.rewards"]
    assert resolve("warp_quad.env.quadruped", relative[1]) == ["warp_quad.env.config"]


def documented_tree() -> set[str]:
    """Paths of the tree block of docs/ARCHITECTURE.md, from its indentation (two spaces a level)."""
    text = (PACKAGE.parent / "docs" / "ARCHITECTURE.md").read_text(encoding="utf-8")
    block = text.split("## Tree", 1)[1].split("```", 2)[1]
    paths, stack = set(), []
    for line in block.splitlines():
        if not line.strip():
            continue
        depth = (len(line) - len(line.lstrip())) // 2
        name = line.split()[0]
        stack[depth:] = [name.rstrip("/")]
        paths.add("/".join(stack))
    return paths


def test_architecture_doc_lists_every_module():
    tree = documented_tree()
    modules = {
        str(p.relative_to(PACKAGE.parent))
        for p in PACKAGE.rglob("*.py")
        if p.name not in ("__init__.py", "__main__.py")
    }
    folders = {str(p.parent.relative_to(PACKAGE.parent)) for p in PACKAGE.rglob("__init__.py")}
    missing = sorted((modules | folders) - tree)
    assert not missing, f"docs/ARCHITECTURE.md's tree lacks {missing}: give each its line"
    stale = sorted(p for p in tree - modules - folders if not p.endswith("__init__.py"))
    assert not stale, f"docs/ARCHITECTURE.md's tree lists what is not in the package: {stale}"
