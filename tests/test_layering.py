"""The package's architecture as a test: imports point one way between its parts, no module circles,
no private name used across modules, and ``ls etc_mujoco`` shows the packages.

Every import counts: module level, function-local and ``TYPE_CHECKING`` ones alike.
"""

from __future__ import annotations

import ast
from pathlib import Path

import etc_mujoco

PKG = Path(etc_mujoco.__file__).parent

# Bottom to top; a part may import only parts before it (and itself). The same order is stated in
# etc_mujoco/__init__.py's docstring (test_the_package_docstring_states_the_order).
ORDER = [
    "",  # etc_mujoco/__init__.py: __version__ (its lazy API loader is the one exception, below)
    "errors",
    "config",
    "runtime",
    "problem",
    "control",
    "records",
    "plant",
    "recording",
    "sim",
    "figures",
    "montecarlo",
    "experiments",
    "bench",
    "api",
    "cli",
    "__main__",
]
# The public surface: etc_mujoco.load_config/simulate/run resolve lazily to etc_mujoco.api.
ROOT_LAZY = {("etc_mujoco", "etc_mujoco.api")}


def module_name(path: Path) -> str:
    parts = ["etc_mujoco", *path.relative_to(PKG).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PKG.rglob("*.py"))}


def imports_of(name: str, path: Path, known: set[str]) -> list[tuple[str, int, list[str]]]:
    """(imported module, line, names taken from it) for every import in the file."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found: list[tuple[str, int, list[str]]] = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found += [(a.name, node.lineno, []) for a in node.names if a.name.split(".")[0] == "etc_mujoco"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "etc_mujoco":
                continue
            plain = []
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                if sub in known:
                    found.append((sub, node.lineno, []))
                else:
                    plain.append(alias.name)
            if plain:
                found.append((target, node.lineno, plain))
    return found


def part(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def graph() -> dict[str, list[tuple[str, int, list[str]]]]:
    mods = modules()
    return {name: imports_of(name, path, set(mods)) for name, path in mods.items()}


def test_every_part_has_a_place_in_the_order():
    assert {part(m) for m in modules()} <= set(ORDER)


def test_imports_point_one_way_between_parts():
    rank = {p: i for i, p in enumerate(ORDER)}
    upward = []
    for name, found in graph().items():
        for target, line, _ in found:
            if part(target) != part(name) and rank[part(target)] > rank[part(name)]:
                if (name, target) not in ROOT_LAZY:
                    upward.append(f"{name}:{line} imports {target}")
    assert upward == []


def test_there_are_no_module_circles():
    edges = {name: {t for t, _, _ in found if t != name} for name, found in graph().items()}
    # a package's __init__ importing its own modules is how a package is made, not a circle
    edges = {n: {t for t in ts if not t.startswith(n + ".")} for n, ts in edges.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    circles: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                circles.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    assert circles == []


def private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


# Standard-library functions whose public name starts with an underscore.
PUBLIC_UNDERSCORED = {"os._exit"}


def test_no_private_name_is_used_across_modules():
    """``from m import _x`` across modules, and ``obj._x`` where ``_x`` is not defined in the module
    reading it (another module's object's private state), both count."""
    mods = modules()
    crossing = []
    for name, path in mods.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for target, line, names in imports_of(name, path, set(mods)):
            crossing += [f"{name}:{line} takes {target}.{n}" for n in names if private(n) and target != name]
        defined = set()
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                defined.add(node.name)
            elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
                defined.add(node.attr)
            elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
                defined.add(node.id)
        for node in ast.walk(tree):
            if not (isinstance(node, ast.Attribute) and private(node.attr)) or node.attr in defined:
                continue
            if isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"):
                continue
            if ast.unparse(node) not in PUBLIC_UNDERSCORED:
                crossing.append(f"{name}:{node.lineno} uses {ast.unparse(node)}")
    assert crossing == []


def test_ls_shows_the_architecture():
    flat = sorted(p.name for p in PKG.glob("*.py"))
    assert len(flat) <= 10, flat
    packages = sorted(p.name for p in PKG.iterdir() if (p / "__init__.py").exists())
    assert {"config", "control", "plant", "problem", "recording", "runtime", "sim", "cli"} <= set(packages)


def test_the_package_docstring_states_the_order():
    doc = etc_mujoco.__doc__ or ""
    positions = [doc.find(f"``{p}``") for p in ORDER if p]
    assert -1 not in positions and positions == sorted(positions), positions


def test_code_and_docs_speak_of_the_project_not_of_a_tracker():
    """Comments and docs state invariants and name tests; tracker numbers go to commit messages."""
    import re

    root = PKG.parent
    texts = [*PKG.rglob("*.py"), *(root / "docs").glob("*.md"), root / "README.md"]
    found = [
        f"{p.relative_to(root)}: {m.group(0)}"
        for p in texts
        for m in re.finditer(r"\bissues? #?[0-9]+\b", p.read_text(encoding="utf-8"))
    ]
    assert found == []


def test_no_library_module_sets_the_environment():
    """No module sets an environment variable when it is imported (module level): the CLI's entry
    (etc_mujoco.__main__) does, once. Setting one inside a function is the caller's choice."""
    found = []
    for name, path in modules().items():
        if name == "etc_mujoco.__main__":
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for stmt in tree.body:
            for node in ast.walk(stmt):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                    break
                text = ast.unparse(node) if isinstance(node, (ast.Call, ast.Assign)) else ""
                if "os.environ.setdefault" in text or "os.environ[" in text.split("=")[0] or "putenv" in text:
                    found.append(f"{name}:{node.lineno}")
    assert found == []
