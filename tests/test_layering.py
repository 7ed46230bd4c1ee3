"""``app/`` is layered: every module imports only its own folder and the folders below it, and no
two modules import each other, directly or round a circle.

Every import counts — at the top of a module, inside a function (a "late" import is still a
dependency), under ``TYPE_CHECKING``, and ``__import__("app.…")`` / ``importlib.import_module("app.…")``
with a literal name. The ranks are the layering the package docstrings describe (``app/__init__.py``
has the picture); a new folder must be given a rank here (a folder inside one, e.g. ``app/features/formulas/``,
has its folder's rank; its modules are still checked for circles).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

#: folder (package) -> rank; a module may import its own folder and any folder of a lower rank
RANKS: dict[str, int] = {
    "app.testing": 0,  # the golden-image harness and the pytest plugin: nothing else of app/
    "app.base": 1,  # plain data used everywhere: state, camera, actions, events, palette, words, solving
    "app.features": 2,  # what the playground can do, as functions of the state: scenes, lessons, timeline…
    "app.render": 3,  # OpenGL: draws a SceneDrawList; knows nothing of the state
    "app.view": 4,  # the state -> the 3D view's draw list: robot, overlays, framing, thumbnails
    "app.loop": 5,  # one frame: events -> actions -> update -> draw; sessions, figures, clips
    "app.hosts": 6,  # where frames run: a glfw window or headless EGL
    "app.ui": 7,  # the ImGui panels: read the state, return actions
    "app": 8,  # the playground (app/playground.py) wires the features, view, UI into the loop
    "app.cli": 9,  # every ikplay subcommand
}


def _modules(root: Path) -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` file under ``root`` (a package named after it)."""
    out = {}
    for p in sorted(root.rglob("*.py")):
        parts = p.relative_to(root.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def _package(module: str, modules: dict[str, Path]) -> str:
    """The folder of ``app/`` a module belongs to: ``app.features.formulas.context`` and
    ``app.features.formulas`` belong to ``app.features``; ``app.playground`` and ``app`` to ``app``."""
    parts = module.split(".")
    if len(parts) == 1 or (len(parts) == 2 and modules[module].name != "__init__.py"):
        return parts[0]
    return ".".join(parts[:2])


def _literal_import(node: ast.Call) -> str | None:
    """The module a ``__import__("…")`` or ``importlib.import_module("…")`` call names, if literal."""
    f = node.func
    named = (isinstance(f, ast.Name) and f.id in ("__import__", "import_module")) or (
        isinstance(f, ast.Attribute) and f.attr == "import_module"
    )
    if named and node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str):
        return node.args[0].value
    return None


def imports(root: Path) -> dict[str, dict[str, int]]:
    """module -> {app module it imports: line of the first such import}, every import counted."""
    modules = _modules(root)
    top = root.name
    graph: dict[str, dict[str, int]] = {}
    for name, path in modules.items():
        here = name if path.name == "__init__.py" else name.rpartition(".")[0]
        deps: dict[str, int] = {}

        def add(target: str, line: int, deps: dict[str, int] = deps) -> None:
            # the deepest module the dotted name reaches (``from app.x import y`` may be a function)
            while target and target not in modules:
                target = target.rpartition(".")[0]
            if target:
                deps.setdefault(target, line)

        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.split(".")[0] == top:
                        add(a.name, node.lineno)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = here.split(".")[: len(here.split(".")) - (node.level - 1)]
                    mod = ".".join(base + ([node.module] if node.module else []))
                else:
                    mod = node.module or ""
                if mod.split(".")[0] == top:
                    for a in node.names:
                        add(f"{mod}.{a.name}" if f"{mod}.{a.name}" in modules else mod, node.lineno)
            elif isinstance(node, ast.Call):
                lit = _literal_import(node)
                if lit is not None and lit.split(".")[0] == top:
                    add(lit, node.lineno)
        deps.pop(name, None)
        graph[name] = deps
    return graph


def upward_imports(root: Path, ranks: dict[str, int] = RANKS) -> list[str]:
    """Every import of a folder of higher rank (and every module in a folder without a rank)."""
    modules = _modules(root)
    bad = []
    for name, deps in imports(root).items():
        pkg = _package(name, modules)
        if pkg not in ranks:
            bad.append(f"{name}: its folder {pkg} has no rank in tests/test_layering.py")
            continue
        for dep, line in deps.items():
            dep_pkg = _package(dep, modules)
            if dep_pkg != pkg and ranks.get(dep_pkg, 99) > ranks[pkg]:
                bad.append(
                    f"{modules[name].relative_to(root.parent)}:{line}: {name} (rank {ranks[pkg]}) imports "
                    f"{dep} ({dep_pkg}, rank {ranks.get(dep_pkg, '?')})"
                )
    return bad


def circles(root: Path) -> list[list[str]]:
    """The import circles: each strongly connected group of two or more modules (Tarjan)."""
    graph = {m: sorted(d) for m, d in imports(root).items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                out.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def private_imports(root: Path) -> list[str]:
    """Every use of another app module's private name: ``from app.x import _y``, or ``m._y`` where
    ``m`` is an imported app module (a name one module shares with another is public, documented)."""
    modules = _modules(root)
    top = root.name
    bad = []
    for path in modules.values():
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        aliases = set()
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.ImportFrom)
                and node.level == 0
                and (node.module or "").split(".")[0] == top
            ):
                for a in node.names:
                    full = f"{node.module}.{a.name}"
                    if full in modules:
                        aliases.add(a.asname or a.name)
                    elif a.name.startswith("_"):
                        bad.append(
                            f"{path.relative_to(root.parent)}:{node.lineno}: imports {node.module}.{a.name}"
                        )
            elif isinstance(node, ast.Import):
                aliases |= {a.asname for a in node.names if a.asname and a.name in modules}
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id in aliases
                and node.attr.startswith("_")
                and not node.attr.startswith("__")
            ):
                bad.append(f"{path.relative_to(root.parent)}:{node.lineno}: uses {node.value.id}.{node.attr}")
    return bad


def test_no_import_runs_upward():
    bad = upward_imports(REPO / "app")
    assert not bad, f"{len(bad)} imports run upward (see the ranks in tests/test_layering.py):\n" + "\n".join(
        bad
    )


def test_no_import_circles():
    found = circles(REPO / "app")
    assert not found, "import circles:\n" + "\n".join(" -> ".join(c) for c in found)


def test_no_module_uses_another_modules_private_names():
    bad = private_imports(REPO / "app")
    assert not bad, (
        "private names used across modules (make them public where they are defined):\n" + "\n".join(bad)
    )


def test_every_folder_has_a_rank_and_says_its_role():
    """Each folder of app/ is ranked here and its ``__init__.py`` docstring says what it may import."""
    for init in sorted((REPO / "app").rglob("__init__.py")):
        pkg = ".".join(init.parent.relative_to(REPO).parts)
        if "_data" in pkg:
            continue
        assert ".".join(pkg.split(".")[:2]) in RANKS, f"{pkg} has no rank in tests/test_layering.py"
        doc = ast.get_docstring(ast.parse(init.read_text(encoding="utf-8"))) or ""
        assert "import" in doc.lower(), (
            f"{init.relative_to(REPO)}: its docstring must say what the folder may import"
        )


@pytest.mark.parametrize(
    ("source", "upward", "circular"),
    [
        ("from app.loop.update import apply\n", True, False),
        ("def f():\n    from app.cli import run  # a late import is still an import\n", True, False),
        ("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from app.ui import panels\n", True, False),
        ("x = __import__('app.view.scene_view', fromlist=['y'])\n", True, False),
        ("from app.base import state\n", False, False),
        ("from app.features import b\n", False, True),
    ],
)
def test_the_checks_see_every_kind_of_import(tmp_path, source, upward, circular):
    """The checks themselves: a tiny app/ with features/a.py holding ``source`` (and features/b.py
    importing a) is flagged exactly when ``source`` reaches up, or round to b."""
    root = tmp_path / "app"
    for pkg in ("", "base", "features", "view", "loop", "ui", "cli"):
        (root / pkg).mkdir(parents=True, exist_ok=True)
        (root / pkg / "__init__.py").write_text('"""may import nothing."""\n')
    for mod in ("base/state", "view/scene_view", "loop/update", "ui/panels", "cli/run"):
        (root / f"{mod}.py").write_text("")
    (root / "features" / "a.py").write_text(source)
    (root / "features" / "b.py").write_text("from app.features import a\n")
    assert bool(upward_imports(root)) is upward
    assert bool(circles(root)) is circular


def test_a_folder_inside_a_folder_has_its_rank(tmp_path):
    """``app/features/formulas/x.py`` is a feature: importing the loop is flagged, importing
    ``app.base`` or its own package is not."""
    root = tmp_path / "app"
    for pkg in ("", "base", "features", "features/formulas", "loop"):
        (root / pkg).mkdir(parents=True, exist_ok=True)
        (root / pkg / "__init__.py").write_text('"""may import nothing."""\n')
    (root / "base" / "state.py").write_text("")
    (root / "loop" / "update.py").write_text("")
    (root / "features" / "formulas" / "x.py").write_text(
        "from app.base import state\nfrom app.features import formulas\n"
    )
    assert upward_imports(root) == []
    (root / "features" / "formulas" / "x.py").write_text("from app.loop import update\n")
    assert len(upward_imports(root)) == 1


def test_the_private_name_check_sees_both_forms(tmp_path):
    root = tmp_path / "app"
    (root / "base").mkdir(parents=True)
    for f in ("__init__.py", "base/__init__.py"):
        (root / f).write_text('"""may import nothing."""\n')
    (root / "base" / "state.py").write_text("_HIDDEN = 1\nSHOWN = 2\n")
    (root / "base" / "a.py").write_text(
        "from app.base.state import SHOWN\nfrom app.base import state\nx = state.SHOWN\n"
    )
    assert private_imports(root) == []
    (root / "base" / "a.py").write_text("from app.base.state import _HIDDEN\n")
    assert len(private_imports(root)) == 1
    (root / "base" / "a.py").write_text("from app.base import state as S\nx = S._HIDDEN\n")
    assert len(private_imports(root)) == 1


def ikcore_private_imports(root: Path) -> list[str]:
    """Every import of a private ikcore module or name by the app: ``ikcore.io._common`` (a
    module path with a part that starts with ``_``) or ``from ikcore.x import _y``. The app uses
    ikcore through its public names only (``ikcore.io``, ``ikcore.analysis``, ...)."""
    bad = []
    for path in _modules(root).values():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            names: list[tuple[str, str]] = []
            if isinstance(node, ast.ImportFrom) and node.level == 0:
                mod = node.module or ""
                names = [(mod, a.name) for a in node.names]
            elif isinstance(node, ast.Import):
                names = [(a.name, "") for a in node.names]
            for mod, name in names:
                parts = mod.split(".")
                if parts[0] != "ikcore":
                    continue
                hidden = any(p.startswith("_") and not p.startswith("__") for p in parts[1:])
                if hidden or (name.startswith("_") and not name.startswith("__")):
                    bad.append(
                        f"{path.relative_to(root.parent)}:{node.lineno}: imports {mod}{'.' + name if name else ''}"
                    )
    return bad


def test_the_app_uses_only_public_ikcore_names():
    bad = ikcore_private_imports(REPO / "app")
    assert not bad, "the app imports private ikcore names (make them public in ikcore):\n" + "\n".join(bad)


def test_the_ikcore_private_check_sees_modules_and_names(tmp_path):
    root = tmp_path / "app"
    root.mkdir()
    (root / "__init__.py").write_text('"""x."""\n')
    (root / "a.py").write_text("from ikcore.io import Problems\nimport ikcore.analysis\n")
    assert ikcore_private_imports(root) == []
    (root / "a.py").write_text("from ikcore.io._common import Problems\n")
    assert len(ikcore_private_imports(root)) == 1
    (root / "a.py").write_text("from ikcore.io.scene import _camera\n")
    assert len(ikcore_private_imports(root)) == 1
