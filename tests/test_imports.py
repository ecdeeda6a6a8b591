"""The import graph of core/ and app/, read from the source with `ast`: no import cycle among their modules, and
no private name used outside the part of the code that owns it.

Every `import` counts, also inside functions and under `if TYPE_CHECKING:` (a loop through either still means the
two modules cannot be read, or split, one without the other). Who owns a private name:
- a module-level `_name` (function, class, constant, private submodule) belongs to its package: siblings may
  import it, another package may not (core.sgp vs core.sim vs app.rest vs app);
- a private attribute `obj._name` (set as `self._name` or defined in a class body) belongs to the module of its
  class: code elsewhere goes through a public method;
- a third-party private (viser's `_websock_server`, `_messages`) is read in app/viser_shim.py only, behind its
  version check.
"""

from __future__ import annotations

import ast
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache
from itertools import pairwise
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TOP = ("core", "app")
THIRD_PARTY_PRIVATE_OK = {"app.viser_shim"}
# Underscored by their library's convention, yet its documented API: namedtuple's methods, and the type
# argparse's add_subparsers() returns (argparse has no public name for it; the commands annotate with it).
PUBLIC_BY_CONVENTION = {"_replace", "_asdict", "_fields", "_make", "_SubParsersAction"}
ACCESSORS = {"getattr", "setattr", "hasattr", "delattr"}

# Known violations in files other helpers own while issue 15 is being worked on. The lead empties both sets
# after the merge; the tests fail as soon as an entry is no longer needed.
ALLOWED_CYCLES: set[frozenset[str]] = set()
ALLOWED_LEAKS: set[tuple[str, str]] = set()                     # (module, private name)


@dataclass(frozen=True)
class Module:
    """One module of core/ or app/: its dotted name, its file, whether it is a package's __init__."""

    name: str
    path: Path
    is_package: bool

    @property
    def package(self) -> str:
        """The package the module belongs to (a package's __init__ belongs to that package)."""
        return self.name if self.is_package else self.name.rpartition(".")[0]

    @property
    def where(self) -> str:
        """The file, relative to the checkout."""
        return str(self.path.relative_to(ROOT))


@cache
def modules() -> dict[str, Module]:
    """Every module under core/ and app/ by dotted name."""
    found = {}
    for top in TOP:
        for path in sorted((ROOT / top).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            is_package = parts[-1] == "__init__"
            name = ".".join(parts[:-1] if is_package else parts)
            found[name] = Module(name, path, is_package)
    return found


@cache
def tree(name: str) -> ast.Module:
    module = modules()[name]
    return ast.parse(module.path.read_text(), filename=str(module.path))


def _base(module: Module, node: ast.ImportFrom) -> str:
    """The absolute module name a `from ... import` reads from."""
    if not node.level:
        return node.module or ""
    parts = module.name.split(".") if module.is_package else module.name.split(".")[:-1]
    parts = parts[:len(parts) - (node.level - 1)]
    return ".".join([*parts, node.module] if node.module else parts)


def imports(name: str) -> Iterator[tuple[str, int]]:
    """(first-party module imported, line) for every import statement of module `name`, at any depth."""
    known, module = modules(), modules()[name]
    for node in ast.walk(tree(name)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                hits = [".".join(parts[:i]) for i in range(len(parts), 0, -1) if ".".join(parts[:i]) in known]
                if hits:
                    yield hits[0], node.lineno
        elif isinstance(node, ast.ImportFrom):
            base = _base(module, node)
            for alias in node.names:
                target = f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base
                if target in known:
                    yield target, node.lineno


def _cycles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """One cycle (a, b, ..., a) through each strongly connected set of modules (Tarjan), shortest first."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[set[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.add(w)
                if w == v:
                    break
            if len(group) > 1 or v in graph[v]:
                groups.append(group)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    cycles = []
    for group in groups:                       # breadth first: a shortest way back to the group's first module
        start = min(group)
        paths, frontier, cycle = {start: [start]}, [start], None
        while cycle is None:
            step = []
            for v in frontier:
                for w in sorted(graph[v]):
                    if w == start and cycle is None:
                        cycle = [*paths[v], start]
                    elif w in group and w not in paths:
                        paths[w] = [*paths[v], w]
                        step.append(w)
            frontier = step
        cycles.append(cycle)
    return sorted(cycles, key=len)


def test_no_import_cycle_among_the_modules_of_core_and_app():
    graph = {name: {} for name in modules()}
    for name in modules():
        for target, line in imports(name):
            graph[name].setdefault(target, line)
    cycles = _cycles(graph)
    found = [c for c in cycles if frozenset(c) not in ALLOWED_CYCLES]
    shown = [" -> ".join(f"{a} ({modules()[a].where}:{graph[a][b]})" for a, b in pairwise(c))
             + f" -> {c[-1]}" for c in found]
    assert not found, "import cycles:\n" + "\n".join(shown)
    stale = ALLOWED_CYCLES - {frozenset(c) for c in cycles}
    assert not stale, f"ALLOWED_CYCLES entries no longer needed (remove them): {sorted(map(sorted, stale))}"


def test_the_cycle_finder_finds_a_cycle_and_passes_a_tree():
    assert _cycles({"a": {"b": 1}, "b": {"c": 1}, "c": {"a": 1}, "d": {"a": 1}}) == [["a", "b", "c", "a"]]
    assert _cycles({"a": {"a": 1}}) == [["a", "a"]]
    assert _cycles({"a": {"b": 1, "c": 1}, "b": {"c": 1}, "c": {}}) == []


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


@cache
def module_privates() -> dict[str, set[str]]:
    """The private names each module defines at its top level."""
    out: dict[str, set[str]] = {}
    for name in modules():
        names: set[str] = set()
        for node in tree(name).body:
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                names.add(node.name)
            elif isinstance(node, ast.Assign | ast.AnnAssign | ast.AugAssign):
                for target in node.targets if isinstance(node, ast.Assign) else [node.target]:
                    names.update(n.id for n in ast.walk(target) if isinstance(n, ast.Name))
        out[name] = {n for n in names if _private(n)}
    return out


@cache
def attribute_owners() -> dict[str, set[str]]:
    """For each private attribute name, the modules whose classes define it (`self._x = `, class-body names)."""
    owners: dict[str, set[str]] = {}
    for name in modules():
        for node in ast.walk(tree(name)):
            found: list[str] = []
            if isinstance(node, ast.ClassDef):
                for item in node.body:
                    if isinstance(item, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                        found.append(item.name)
                    elif isinstance(item, ast.Assign | ast.AnnAssign):
                        for target in item.targets if isinstance(item, ast.Assign) else [item.target]:
                            found.extend(n.id for n in ast.walk(target) if isinstance(n, ast.Name))
            elif (isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store)
                  and isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")):
                found.append(node.attr)
            for attr in found:
                if _private(attr):
                    owners.setdefault(attr, set()).add(name)
    return owners


def _module_aliases(module: Module) -> dict[str, str]:
    """Local names bound to first-party modules by `import x.y as z` / `from x import y` (y a module)."""
    known, aliases = modules(), {}
    for node in ast.walk(tree(module.name)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.asname and alias.name in known:
                    aliases[alias.asname] = alias.name
                elif alias.name.split(".")[0] in TOP:
                    aliases[alias.name.split(".")[0]] = alias.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom):
            base = _base(module, node)
            for alias in node.names:
                if f"{base}.{alias.name}" in known:
                    aliases[alias.asname or alias.name] = f"{base}.{alias.name}"
    return aliases


def _dotted(node: ast.expr) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        head = _dotted(node.value)
        return None if head is None else f"{head}.{node.attr}"
    return None


def _owner_module(base: str, name: str) -> str | None:
    """The first-party module that defines module-level `name` as read through `base` (or None)."""
    known = modules()
    if f"{base}.{name}" in known:
        return base                            # a private submodule belongs to its package
    return base if base in known and name in module_privates()[base] else None


def leaks(name: str) -> Iterator[tuple[str, str]]:
    """(private name, 'file:line: what') for each private name module `name` uses that it does not own."""
    module = modules()[name]
    aliases = _module_aliases(module)
    own_attrs = {a for a, owners in attribute_owners().items() if name in owners}

    def third_party(line: int, private: str, what: str) -> Iterator[tuple[str, str]]:
        if name not in THIRD_PARTY_PRIVATE_OK and private not in PUBLIC_BY_CONVENTION:
            yield private, f"{module.where}:{line}: {what} (a third-party private: app/viser_shim.py only)"

    for node in ast.walk(tree(name)):
        if isinstance(node, ast.ImportFrom):
            base = _base(module, node)
            for alias in (a for a in node.names if _private(a.name)):
                owner = _owner_module(base, alias.name)
                what = f"from {base} import {alias.name}"
                if owner is None and base.split(".")[0] not in TOP:
                    yield from third_party(node.lineno, alias.name, what)
                elif owner is not None and modules()[owner].package != module.package:
                    yield alias.name, f"{module.where}:{node.lineno}: {what} (private to {owner})"
        elif isinstance(node, ast.Attribute) and _private(node.attr):
            head = _dotted(node.value)
            target = None if head is None else aliases.get(head.split(".")[0])
            what = f"{head or '(...)'}.{node.attr}"
            if target is not None:             # module.attr: a module-level private of a first-party module
                owner = _owner_module(".".join([target, *head.split(".")[1:]]), node.attr)
                if owner is not None and modules()[owner].package != module.package:
                    yield node.attr, f"{module.where}:{node.lineno}: {what} (private to {owner})"
            elif head not in ("self", "cls") and node.attr not in own_attrs:
                owners = attribute_owners().get(node.attr)
                if owners:
                    yield node.attr, f"{module.where}:{node.lineno}: {what} (private to {', '.join(sorted(owners))})"
                else:
                    yield from third_party(node.lineno, node.attr, what)
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ACCESSORS
              and len(node.args) > 1 and isinstance(node.args[1], ast.Constant)
              and isinstance(node.args[1].value, str) and _private(node.args[1].value)
              and node.args[1].value not in own_attrs):
            yield node.args[1].value, f"{module.where}:{node.lineno}: {node.func.id}(..., {node.args[1].value!r})"


def test_no_private_name_is_used_outside_its_owner():
    found = [((name, private), text) for name in modules() for private, text in leaks(name)]
    refused = sorted(text for key, text in found if key not in ALLOWED_LEAKS)
    assert not refused, "private names used outside their owner:\n" + "\n".join(refused)
    stale = ALLOWED_LEAKS - {key for key, _ in found}
    assert not stale, f"ALLOWED_LEAKS entries no longer needed (remove them): {sorted(stale)}"


PLANTED = {
    "core/__init__.py": "",
    "core/a/__init__.py": "",
    "core/a/m.py": "from core.b.n import _helper\nclass A:\n    def __init__(self):\n        self._state = 1\n"
                   "    def f(self):\n        from . import k\n        return k\n",
    "core/a/k.py": "from .m import A\nimport core.b.n as n\ndef f(a: A):\n    return a._state + n._helper()\n",
    "core/b/__init__.py": "",
    "core/b/n.py": "import viser\ndef _helper():\n    return 0\n"
                   "def g(a):\n    return viser._secret, getattr(a, '_state'), a._replace()\n",
    "app/__init__.py": "",
}


def test_the_checks_find_what_is_planted_in_a_small_tree(tmp_path, monkeypatch):
    for name, text in PLANTED.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    caches = (modules, tree, module_privates, attribute_owners)
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    for f in caches:
        f.cache_clear()
    try:
        graph = {name: {target: line for target, line in imports(name)} for name in modules()}
        assert _cycles(graph) == [["core.a.k", "core.a.m", "core.a.k"]]      # the import inside f() counts
        found = sorted(text.split(": ", 1)[1] for name in modules() for _, text in leaks(name))
    finally:
        for f in caches:
            f.cache_clear()
    assert found == ["a._state (private to core.a.m)",                       # another module's attribute
                     "from core.b.n import _helper (private to core.b.n)",   # another package's function
                     "getattr(..., '_state')",
                     "n._helper (private to core.b.n)",
                     "viser._secret (a third-party private: app/viser_shim.py only)"]
