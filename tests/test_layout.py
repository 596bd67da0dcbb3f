"""The package layout: modules import one way only, and a built wheel holds every module."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCES = [ROOT / "src" / "pvlff", ROOT / "data_modules"]


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT / "src" if path.is_relative_to(ROOT / "src") else ROOT).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def import_graph() -> dict[str, set[str]]:
    """Module -> the project modules it imports (at any depth of its code, lazy imports included)."""
    files = {module_name(p): p for src in SOURCES for p in src.rglob("*.py")}
    graph = {}
    for name, path in files.items():
        targets = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                candidates = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                candidates = [a.name for a in node.names]
            else:
                continue
            targets |= {c for c in candidates if c in files and c != name}
        graph[name] = targets
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return path[path.index(nxt) :] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        state[node] = 2
        path.pop()
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_the_cycle_finder_finds_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_no_module_imports_one_that_imports_it_back():
    graph = import_graph()
    assert len(graph) > 40 and "pvlff.stages.evaluate" in graph
    assert find_cycle(graph) is None


def test_data_modules_never_import_the_method():
    graph = import_graph()
    up = {m: sorted(t for t in ts if t.startswith("pvlff")) for m, ts in graph.items() if m.startswith("data_modules")}
    assert not any(up.values()), {m: t for m, t in up.items() if t}


def test_only_the_console_scripts_import_the_stages():
    graph = import_graph()
    below = {m: sorted(t for t in ts if t.startswith("pvlff.stages")) for m, ts in graph.items()}
    wrong = {m: t for m, t in below.items() if t and not m.startswith(("pvlff.stages", "pvlff.cli"))}
    assert not wrong


def test_the_readme_map_names_every_module_and_only_existing_paths():
    readme = (ROOT / "README.md").read_text()
    block = readme.split("## Layout", 1)[1].split("```")[1]
    words = {part.strip(",();:") for line in block.splitlines() for w in line.split() for part in w.split("/")}
    modules = [p for src in SOURCES for p in src.rglob("*.py") if p.name != "__init__.py"]
    assert len(modules) > 40
    missing = [str(p.relative_to(ROOT)) for p in modules if p.name not in words and p.stem not in words]
    assert not missing, f"README's layout map lacks {missing}"
    stack: list[tuple[int, str]] = []  # (indent, folder) of the folders the map is inside
    for line in block.splitlines():
        if not line.strip() or line.startswith(" " * 24):
            continue
        indent, name = len(line) - len(line.lstrip()), line.split()[0]
        stack = [(i, f) for i, f in stack if i < indent]
        path = "/".join([f.rstrip("/") for _, f in stack] + [name.rstrip("/")])
        assert (ROOT / path).exists(), f"README's layout map names {path}, which does not exist"
        if name.endswith("/"):
            stack.append((indent, name))
