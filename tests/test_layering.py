"""The layers stay layered: no import cycles in marl/ or in the Rust core's modules."""

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every module that reaches itself, with one path back (depth-first search)."""
    found = []
    for start in sorted(graph):
        stack, seen = [(start, [start])], set()
        while stack:
            node, path = stack.pop()
            for nxt in sorted(graph.get(node, ())):
                if nxt == start:
                    found.append(path + [start])
                    stack.clear()
                    break
                if nxt not in seen:
                    seen.add(nxt)
                    stack.append((nxt, path + [nxt]))
    return found


def python_import_graph(package: Path) -> dict[str, set[str]]:
    """Module-level imports between the package's modules, `if TYPE_CHECKING:` blocks
    included (a cycle hidden from the interpreter is still one for the reader)."""
    modules = {
        ".".join((package.name, *p.relative_to(package).with_suffix("").parts)).removesuffix(".__init__"): p
        for p in package.rglob("*.py")
    }
    graph: dict[str, set[str]] = {name: set() for name in modules}
    for name, path in modules.items():
        for node in ast.parse(path.read_text()).body:
            for statement in node.body if isinstance(node, ast.If) else [node]:
                if isinstance(statement, ast.ImportFrom) and (statement.module or "").startswith(package.name):
                    for alias in statement.names:
                        target = f"{statement.module}.{alias.name}"
                        # `from marl import _core` names the extension, not the package.
                        if target in modules or not target.endswith("._core"):
                            graph[name].add(target if target in modules else statement.module)
                elif isinstance(statement, ast.Import):
                    graph[name] |= {a.name for a in statement.names if a.name in modules}
    return graph


def rust_module_graph(src: Path) -> dict[str, set[str]]:
    """`crate::module` references between a crate's modules, comments excluded."""
    graph = {}
    for path in src.glob("*.rs"):
        code = "\n".join(line.split("//")[0] for line in path.read_text().splitlines())
        graph[path.stem] = set(re.findall(r"crate::([a-z_]+)", code)) - {path.stem}
    return graph


def test_the_python_package_has_no_import_cycles():
    graph = python_import_graph(ROOT / "marl")
    assert graph["marl.eval.metrics"] == {"marl.eval.records"}  # the check sees imports
    assert _cycles(graph) == []


def test_the_rust_core_has_no_module_cycles():
    graph = rust_module_graph(ROOT / "rust" / "cdpr" / "src")
    assert "robot" in graph["collision"]  # the check sees references
    assert _cycles(graph) == []


def test_the_cycle_check_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c", "a"], ["b", "c", "a", "b"], ["c", "a", "b", "c"]]
