"""The import graph of the repository's Python files, read with `ast` (nothing is imported).

Every import statement counts, also those inside functions and `TYPE_CHECKING` blocks: a
lazy import is still a dependency. `from pkg import name` points at `pkg/name.py` when that
is a module, else at the package's `__init__.py`.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass
class Module:
    """One source file: its dotted name and what it imports."""

    name: str
    path: Path
    is_package: bool
    imports: set[str] = field(default_factory=set)
    """Dotted names of the repository modules it imports."""
    private: list[tuple[int, str]] = field(default_factory=list)
    """(line, 'module.name') for each `_private` name it takes from another module."""


def module_name(path: Path, root: Path = ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def read_modules(packages: tuple[str, ...], root: Path = ROOT) -> dict[str, Module]:
    """Every .py file under `packages` (top-level folders of `root`), imports resolved."""
    mods: dict[str, Module] = {}
    for pkg in packages:
        for path in sorted((root / pkg).rglob("*.py")):
            name = module_name(path, root)
            mods[name] = Module(name, path, path.name == "__init__.py")
    for mod in mods.values():
        _read_imports(mod, mods)
    return mods


def _package_of(mod: Module) -> str:
    return mod.name if mod.is_package else mod.name.rpartition(".")[0]


def _absolute(mod: Module, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = _package_of(mod).split(".")
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _known(name: str, mods: dict[str, Module]) -> str | None:
    """The longest prefix of `name` that is a repository module (or namespace package)."""
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        cand = ".".join(parts[:k])
        if cand in mods or any(m.startswith(cand + ".") for m in mods):
            return cand
    return None


def _read_imports(mod: Module, mods: dict[str, Module]) -> None:
    tree = ast.parse(mod.path.read_text(), str(mod.path))
    bound: dict[str, str] = {}  # local name -> repository module it is bound to
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                target = _known(alias.name, mods)
                if target is not None:
                    mod.imports.add(target)
                    if alias.asname:
                        bound[alias.asname] = target
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(mod, node)
            if _known(base, mods) is None:
                continue
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                if sub in mods or any(m.startswith(sub + ".") for m in mods):
                    mod.imports.add(sub)
                    bound[alias.asname or alias.name] = sub
                    continue
                mod.imports.add(_known(base, mods) or base)
                if alias.name.startswith("_") and not alias.name.startswith("__") \
                        and base != mod.name:
                    mod.private.append((node.lineno, f"{base}.{alias.name}"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) \
                and node.value.id in bound and node.attr.startswith("_") \
                and not node.attr.startswith("__") and bound[node.value.id] != mod.name:
            mod.private.append((node.lineno, f"{bound[node.value.id]}.{node.attr}"))
    mod.imports.discard(mod.name)


def file_edges(mods: dict[str, Module]) -> dict[str, set[str]]:
    """module -> the repository modules it imports (namespace packages left out)."""
    return {m.name: {t for t in m.imports if t in mods} for m in mods.values()}


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges.get(v, ())):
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

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return sorted(out)


# --- the floors ---------------------------------------------------------------------------

FLOORS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("the contract", ("navdata", "navdata.spec", "navdata.envs", "navdata.stats",
                      "navdata.resources", "navdata.exactmath")),
    ("worlds", ("navdata.worlds",)),
    ("sim", ("navdata.sim", "navdata.policy")),
    ("experts", ("navdata.experts", "navdata.policies")),
    ("dataset, eval", ("navdata.dataset", "navdata.eval")),
    ("hub, sources, viz, demo, ros", ("navdata.hub", "navdata.sources", "navdata.viz",
                                      "navdata.demo", "navdata.ros", "navdata.deploy")),
    ("cli", ("navdata.cli", "navdata.__main__")),
    ("outside: the learner", ("baselines",)),
)
"""Floor k (bottom first): its name and the packages / modules on it. A module may import
from its own floor and the floors below, never from above; ``navdata`` is the package's
face (its version and lazy doors), on the ground floor."""

PACKAGES = ("navdata", "baselines")
"""The top-level folders whose imports are read."""

ALLOWED_PRIVATE: dict[tuple[str, str], str] = {}
"""(module, private name) imports that are known and why they stay for now."""


def floor_of(module: str) -> int:
    """The floor of a dotted module name (longest package prefix; ``navdata`` itself is
    the face). KeyError for a module on no floor."""
    best, where = -1, None
    for k, (_, members) in enumerate(FLOORS):
        for m in members:
            hit = module == m if m == "navdata" else module == m or module.startswith(m + ".")
            if hit and len(m) > best:
                best, where = len(m), k
    if where is None:
        raise KeyError(f"{module} is on no floor: add it to FLOORS in tests/imports_graph.py")
    return where


def back_arrows(edges: dict[str, set[str]]) -> list[tuple[str, str]]:
    """(importer, imported) pairs where the import runs up a floor."""
    return sorted((a, b) for a, bs in edges.items() for b in bs if floor_of(b) > floor_of(a))


def private_imports(mods: dict[str, Module]) -> list[tuple[str, int, str]]:
    """(module, line, private name) imported across modules and not in ALLOWED_PRIVATE."""
    return sorted((m.name, line, name) for m in mods.values() for line, name in m.private
                  if (m.name, name) not in ALLOWED_PRIVATE)


def _member(module: str) -> str:
    """The FLOORS member a module belongs to."""
    k = floor_of(module)
    members = [m for m in FLOORS[k][1]
               if module == m or (m != "navdata" and module.startswith(m + "."))]
    return max(members, key=len)


def floors_markdown(mods: dict[str, Module]) -> str:
    """The generated part of docs/architecture.md: the floors, top first, and for each of
    their members the members it imports."""
    edges = file_edges(mods)
    uses: dict[str, set[str]] = {}
    for a, bs in edges.items():
        ma = _member(a)
        uses.setdefault(ma, set()).update(_member(b) for b in bs if _member(b) != ma)
    lines = ["| floor | member | imports from |", "| --- | --- | --- |"]
    for k in range(len(FLOORS) - 1, -1, -1):
        name, members = FLOORS[k]
        for m in members:
            got = sorted(uses.get(m, ()), key=lambda x: (-floor_of(x), x))
            lines.append(f"| {k} {name} | `{m}` | {', '.join(f'`{x}`' for x in got) or '—'} |")
    return "\n".join(lines) + "\n"


BEGIN = ("<!-- floors: generated by `python tests/imports_graph.py --write`; "
         "checked by tests/test_import_graph.py -->")
END = "<!-- end of floors -->"
DOC = ROOT / "docs" / "architecture.md"


def render_doc(text: str, table: str) -> str:
    """`text` with the block between BEGIN and END replaced by `table`."""
    head, sep, rest = text.partition(BEGIN)
    if not sep or END not in rest:
        raise ValueError(f"{DOC}: no floors block ({BEGIN} ... {END})")
    return head + BEGIN + "\n\n" + table + "\n" + END + rest.partition(END)[2]


if __name__ == "__main__":
    import sys

    mods = read_modules(PACKAGES)
    if "--write" in sys.argv[1:]:
        DOC.write_text(render_doc(DOC.read_text(), floors_markdown(mods)))
    else:
        print(floors_markdown(mods), end="")
    edges = file_edges(mods)
    print(f"back arrows: {len(back_arrows(edges))}, circles: {len(cycles(edges))}, "
          f"private imports: {len(private_imports(mods))}", file=sys.stderr)
