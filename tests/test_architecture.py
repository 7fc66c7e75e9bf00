"""The package's import graph: no cycle, no upward import, few floors, no hidden import.

The graph is read from the sources with :mod:`ast` (nothing is imported): one node a
module of ``src/condyle`` (a package is its ``__init__``), one edge a module importing
another, at module level or inside a function, relative or absolute. ``from a import b``
is an edge to the module ``a.b`` when ``b`` is one, else to ``a``. The package a module
sits in always runs first; that implicit edge is not drawn (it would make every package
a cycle with its contents), the explicit imports of its ``__init__`` are.

The tiers come from ``docs/architecture.rst`` (the block after ``.. tiers``), where they
are explained: each line ``rank tier: names``, a name standing for that module and every
module below it (``condyle`` itself only for itself), the most specific name deciding.
Tiers of a lower rank are lower; two tiers of the same rank sit side by side and may not
import each other.

The checks:

* a **cycle** between modules is refused (the strongly connected components of the graph);
* an **upward import** is an edge from a module to one of a higher rank, or to a tier
  beside its own;
* a module's **floor** is 1 when it imports no condyle module, else one more than the
  highest floor of the modules it imports: the longest chain of imports beneath it,
  itself included. The package may have at most :data:`MAX_FLOORS`;
* a **function-level import** of a condyle module hides an edge from a reader of the
  module's top. It is allowed only with a ``# lazy: <why>`` comment on its line or the
  line above (above a group of imports, one comment says it for the group), the why
  being an import cost or an optional dependency, never a cycle (the package's lazy
  ``__getattr__`` tables use :mod:`importlib` and are not imports).
"""

from __future__ import annotations

import ast
import dataclasses
import re

import pytest

from helpers.paths import REPO

SRC = REPO / "src"
DOCS = REPO / "docs" / "architecture.rst"
#: The most floors the module graph may have: the floors it has, issue 20's 10 (see
#: docs/architecture.rst). A new floor fails here, so that the chain only gets shorter.
MAX_FLOORS = 10
#: The comment a function-level import must carry, and the words its reason may not use.
LAZY = re.compile(r"#\s*lazy:\s*(?P<why>\S.*)$")
NOT_A_REASON = re.compile(r"cycl|circular", re.IGNORECASE)


@dataclasses.dataclass(frozen=True)
class Import:
    """One import statement's edge: ``importer`` line ``line`` imports ``target``."""

    importer: str
    target: str
    line: int
    in_function: bool
    why: str | None  # the ``# lazy:`` reason on the line or the one above


def modules(src=SRC, package="condyle"):
    """The package's modules: dotted name -> path."""
    found = {}
    for path in sorted((src / package).rglob("*.py")):
        parts = list(path.relative_to(src).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        found[".".join(parts)] = path
    return found


def _resolve(name, mods):
    while name and name not in mods:
        name = name.rpartition(".")[0]
    return name


def imports(mods, package="condyle"):
    """Every import of one of ``mods`` by another, in order of module and line."""
    return [imp for name, path in mods.items() for imp in _imports(name, path, mods, package)]


def _imports(name, path, mods, package):
    """The imports of ``mods`` by the module ``name`` (at ``path``)."""
    found = []
    text = path.read_text(encoding="utf-8")
    lines = text.splitlines()
    tree = ast.parse(text, filename=str(path))
    base = name if path.name == "__init__.py" else name.rpartition(".")[0]

    ends = {n.end_lineno: n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))}

    def why(node):
        """The reason on the statement's lines, or above it or above its group of imports."""
        for k in range(node.lineno - 2, node.end_lineno):
            match = LAZY.search(lines[k]) if k >= 0 else None
            if match:
                return match["why"]
        above = ends.get(node.lineno - 1)
        return None if above is None else why(above)

    def targets(node):
        if isinstance(node, ast.Import):
            return [_resolve(a.name, mods) for a in node.names
                    if a.name.split(".")[0] == package]
        if node.level:
            parts = base.split(".")[: len(base.split(".")) - node.level + 1]
            module = ".".join(parts + ([node.module] if node.module else []))
        else:
            module = node.module or ""
        if module.split(".")[0] != package:
            return []
        return [f"{module}.{a.name}" if f"{module}.{a.name}" in mods
                else _resolve(module, mods) for a in node.names]

    def visit(node, in_function):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                for target in dict.fromkeys(targets(child)):
                    if target != name:
                        found.append(Import(name, target, child.lineno, in_function,
                                            why(child)))
            visit(child, in_function or isinstance(
                child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)))

    visit(tree, False)
    return found


def read_tiers(text):
    """The tiers of ``docs/architecture.rst``: name -> (rank, tier)."""
    block = text.split("\n.. tiers", 1)[1].split("::", 1)[1]
    tiers = {}
    rank = tier = None
    for line in block.splitlines()[1:]:
        if line and not line.startswith(" "):
            break
        head, colon, names = line.partition(":")
        if colon:  # "rank tier: names"; a line without a colon goes on with the names
            rank, tier = head.split()
        else:
            names = head
        for name in names.split():
            tiers[name] = (int(rank), tier)
    return tiers


def tier_of(module, tiers):
    """The ``(rank, tier)`` of ``module``: its most specific name's; None if none.

    The top package's name (``condyle``, the front door) stands for itself only.
    """
    name = module
    while name:
        if name in tiers and ("." in name or name == module):
            return tiers[name]
        name = name.rpartition(".")[0]
    return None


def edges(found):
    graph = {}
    for imp in found:
        graph.setdefault(imp.importer, set()).add(imp.target)
    return graph


def components(mods, graph):
    """The strongly connected components (Tarjan), dependencies before dependents."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def connect(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while not group or group[-1] != v:
                group.append(stack.pop())
                on.discard(group[-1])
            out.append(sorted(group))

    for v in mods:
        if v not in index:
            connect(v)
    return out


def floors(mods, graph):
    """Each module's floor (a cycle's modules share one)."""
    floor = {}
    for group in components(mods, graph):
        below = {w for v in group for w in graph.get(v, ())} - set(group)
        level = 1 + max((floor[w] for w in below), default=0)
        floor.update(dict.fromkeys(group, level))
    return floor


def cycle_errors(mods, found):
    where = {(i.importer, i.target): i.line for i in found}
    errors = []
    for group in components(mods, edges(found)):
        if len(group) > 1:
            inside = sorted(f"{a} line {where[a, b]} -> {b}" for a, b in where
                            if a in group and b in group)
            errors.append(f"cycle between {', '.join(group)}: {'; '.join(inside)}")
    return errors


def upward_errors(mods, found, tiers):
    errors = [f"{m} has no tier in docs/architecture.rst" for m in mods
              if tier_of(m, tiers) is None]
    for imp in found:
        low, high = tier_of(imp.importer, tiers), tier_of(imp.target, tiers)
        if low and high and (high[0] > low[0] or (high[0] == low[0] and high != low)):
            errors.append(f"{imp.importer} line {imp.line} imports {imp.target}: "
                          f"{low[1]} (rank {low[0]}) -> {high[1]} (rank {high[0]})")
    return errors


def floor_errors(mods, found, most=MAX_FLOORS):
    graph = edges(found)
    floor = floors(mods, graph)
    top = max(floor.values())
    if top <= most:
        return []
    chain = [max(floor, key=floor.get)]
    while floor[chain[-1]] > 1:
        chain.append(max((w for w in graph[chain[-1]] if floor[w] < floor[chain[-1]]),
                         key=floor.get))
    return [f"{top} floors (at most {most}): {' -> '.join(chain)}"]


def hidden_errors(found):
    errors = []
    for imp in found:
        if not imp.in_function:
            continue
        if imp.why is None:
            errors.append(f"{imp.importer} line {imp.line} imports {imp.target} inside a "
                          f"function without a `# lazy: <why>` comment")
        elif NOT_A_REASON.search(imp.why):
            errors.append(f"{imp.importer} line {imp.line} imports {imp.target} inside a "
                          f"function to dodge a cycle ({imp.why!r}); a cycle is refused")
    return errors


@pytest.fixture(scope="module")
def graph():
    mods = modules()
    return mods, imports(mods), read_tiers(DOCS.read_text(encoding="utf-8"))


def test_no_cycle(graph):
    mods, found, _ = graph
    assert cycle_errors(mods, found) == []


def test_no_upward_import(graph):
    mods, found, tiers = graph
    assert upward_errors(mods, found, tiers) == []


def test_few_floors(graph):
    mods, found, _ = graph
    assert floor_errors(mods, found) == []


def test_function_level_imports_say_why(graph):
    _, found, _ = graph
    assert hidden_errors(found) == []


# ---------------------------------------------------------------------- the checks can fail
TIERS = """
.. tiers

::

   1 low: pkg.a
     pkg.b
   2 high: pkg pkg.c
   2 side: pkg.d

after
"""


def _package(tmp_path, files):
    for name, text in files.items():
        path = tmp_path / "pkg" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    mods = modules(tmp_path, "pkg")
    return mods, imports(mods, "pkg")


def test_the_tiers_are_read():
    tiers = read_tiers(TIERS)
    assert tiers == {"pkg.a": (1, "low"), "pkg.b": (1, "low"), "pkg": (2, "high"),
                     "pkg.c": (2, "high"), "pkg.d": (2, "side")}
    assert tier_of("pkg.c.x", tiers) == (2, "high")
    assert tier_of("other", tiers) is None
    assert tier_of("pkg.e", tiers) is None  # the top package stands for itself only


def test_a_cycle_is_found_with_its_lines(tmp_path):
    mods, found = _package(tmp_path, {
        "__init__.py": "", "a.py": "from . import b\n",
        "b.py": "def f():\n    # lazy: costly\n    from .a import x\n"})
    (error,) = cycle_errors(mods, found)
    assert error == "cycle between pkg.a, pkg.b: pkg.a line 1 -> pkg.b; pkg.b line 3 -> pkg.a"


def test_an_upward_import_is_found(tmp_path):
    mods, found = _package(tmp_path, {
        "__init__.py": "", "a.py": "import pkg.c.e\n", "c/__init__.py": "",
        "c/e.py": "from ..d import y\n", "d.py": "from pkg import a\n"})
    errors = upward_errors(mods, found, read_tiers(TIERS))
    assert errors == ["pkg.a line 1 imports pkg.c.e: low (rank 1) -> high (rank 2)",
                      "pkg.c.e line 1 imports pkg.d: high (rank 2) -> side (rank 2)"]


def test_too_many_floors_are_found(tmp_path):
    mods, found = _package(tmp_path, {
        "__init__.py": "", "a.py": "", "b.py": "from .a import x\n",
        "c.py": "from . import b\n"})
    assert floor_errors(mods, found, most=3) == []
    assert floor_errors(mods, found, most=2) == ["3 floors (at most 2): pkg.c -> pkg.b -> pkg.a"]


def test_a_function_level_import_must_say_why(tmp_path):
    _, found = _package(tmp_path, {
        "__init__.py": "", "a.py": "",
        "b.py": ("def f():\n    from .a import x\n"
                 "def g():\n    from . import a  # lazy: breaks the cycle with a\n"
                 "def h():\n    # lazy: a loads scipy\n    from .a import (\n        y)\n"
                 "    from . import a\n\n    from .a import z\n"
                 "import json\ndef k():\n    import json\n")})
    assert hidden_errors(found) == [
        "pkg.b line 2 imports pkg.a inside a function without a `# lazy: <why>` comment",
        "pkg.b line 4 imports pkg.a inside a function to dodge a cycle "
        "('breaks the cycle with a'); a cycle is refused",
        "pkg.b line 11 imports pkg.a inside a function without a `# lazy: <why>` comment"]
