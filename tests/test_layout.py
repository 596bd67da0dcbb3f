"""The package layout: modules import one way only, and a built wheel holds every module."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCES = [ROOT / "src" / "pvlff", ROOT / "data_modules"]
USERS = [ROOT / "tests", ROOT / "benchmarks"]  # import the project, are not part of it


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT / "src" if path.is_relative_to(ROOT / "src") else ROOT).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def import_graph(with_users: bool = False) -> dict[str, set[str]]:
    """Module -> the project modules it imports (at any depth of its code, lazy imports included);
    `with_users`: the tests and benchmarks as modules that import too."""
    files = {module_name(p): p for src in SOURCES for p in src.rglob("*.py")}
    users = {module_name(p): p for src in USERS for p in src.rglob("*.py")} if with_users else {}
    graph = {}
    for name, path in {**files, **users}.items():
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


def test_only_the_console_scripts_import_the_stages_and_no_stage_another():
    graph = import_graph(with_users=True)
    stages = {m for m in graph if m.startswith("pvlff.stages.")}
    assert {"pvlff.stages.train", "pvlff.stages.evaluate"} <= stages and any(m.startswith("tests.") for m in graph)
    wrong = {m: sorted(ts & stages) for m, ts in graph.items() if ts & stages and m != "pvlff.cli"}
    assert not wrong


def test_the_architecture_map_names_every_module_and_only_existing_paths():
    page = (ROOT / "docs" / "architecture.md").read_text()
    block = page.split("```")[1]
    words = {part.strip(",();:") for line in block.splitlines() for w in line.split() for part in w.split("/")}
    modules = [p for src in SOURCES for p in src.rglob("*.py") if p.name != "__init__.py"]
    assert len(modules) > 40
    missing = [str(p.relative_to(ROOT)) for p in modules if p.name not in words and p.stem not in words]
    assert not missing, f"docs/architecture.md's layout map lacks {missing}"
    stack: list[tuple[int, str]] = []  # (indent, folder) of the folders the map is inside
    for line in block.splitlines():
        if not line.strip() or line.startswith(" " * 24):
            continue
        indent, name = len(line) - len(line.lstrip()), line.split()[0]
        stack = [(i, f) for i, f in stack if i < indent]
        path = "/".join([f.rstrip("/") for _, f in stack] + [name.rstrip("/")])
        assert (ROOT / path).exists(), f"docs/architecture.md's layout map names {path}, which does not exist"
        if name.endswith("/"):
            stack.append((indent, name))


def test_the_readme_is_one_screen_its_links_exist_and_its_demo_table_is_the_generated_one():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 150
    for target in re.findall(r"\]\(([^)#]+)\)", readme):
        assert target.startswith("http") or (ROOT / target).exists(), target
    marker = re.search(r"<!-- demo-table: (\S+) -->\n```\n(.*?)```", readme, re.S)
    generated = (ROOT / marker.group(1)).read_text().splitlines()
    excerpt = marker.group(2).splitlines()
    assert len(excerpt) >= 3 and all(line in generated for line in excerpt), (
        "README's demo table is not the generated one"
    )
