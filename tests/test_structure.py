"""The package's structure: imports go one way, and a component is declared in one place."""
import ast
import io
import re
import tokenize
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "uwrl"


def _module(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module(p): p for p in PACKAGE.rglob("*.py")}


def import_graph(module_level_only: bool = False) -> dict[str, set[str]]:
    """Module -> the uwrl modules it imports, at module level or (by default) anywhere: an import
    inside a function is a dependency too, and layers go one way either way."""
    graph = {}
    for name, path in MODULES.items():
        deps = set()
        tree = ast.parse(path.read_text())
        for node in (tree.body if module_level_only else ast.walk(tree)):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    pkg = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
                    pkg = pkg[:len(pkg) - node.level + 1]
                    base = ".".join(pkg + ([base] if base else []))
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names]
            for t in targets:
                while t not in MODULES and "." in t:
                    t = t.rsplit(".", 1)[0]
                if t in MODULES and t != name and not name.startswith(t + "."):   # a parent package is no cycle
                    deps.add(t)
        graph[name] = deps
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle_in_the_package():
    assert cycles(import_graph(module_level_only=True)) == []
    assert cycles(import_graph()) == []           # not even through an import inside a function


def test_the_registry_is_the_bottom_layer():
    assert import_graph()["uwrl.registry"] == set()


def _string_literals(path: Path):
    """(line, value) of every string literal except docstrings (prose may name anything)."""
    for tok in tokenize.generate_tokens(io.StringIO(path.read_text()).readline):
        if tok.type != tokenize.STRING or tok.string.lstrip("rbfuRBFU").startswith(('"""', "'''")):
            continue
        yield tok.start[0], tok.string


@pytest.mark.parametrize("name", ["geonet", "monodepth", "supervised_depth", "transmission_cnn", "wpnet"])
def test_a_perception_model_is_named_in_its_module_and_its_yaml_only(name):
    from uwrl.perception.models import MODELS

    home = Path(__import__(MODELS[name].__module__, fromlist=["_"]).__file__).resolve()
    word = re.compile(rf"(?<![A-Za-z0-9_]){name}(?![A-Za-z0-9_])")
    found = [f"{p.relative_to(PACKAGE)}:{line}" for p in PACKAGE.rglob("*.py") if p.resolve() != home
             for line, s in _string_literals(p) if word.search(s)]
    assert found == [], f"perception model '{name}' spelled outside its module: {found}"
    assert (PACKAGE.parent / "conf" / "perception" / f"{name}.yaml").is_file()
