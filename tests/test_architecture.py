"""The house rules of docs/architecture.md, checked on the source: layers point down, no import
cycle (lazy imports included), the heavy libraries each in their one place, the CLI without the
engine's machinery, and help screens without typer's ``<bool>``."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "bioloidctl"


def _modules() -> dict[str, Path]:
    out = {}
    for f in SRC.rglob("*.py"):
        parts = list(f.relative_to(SRC.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = f
    return out


MODULES = _modules()


def _imports(mod: str, path: Path) -> list[tuple[str, int]]:
    """Every module ``mod`` imports (top level or inside functions) with its line: for ``from .
    import x`` the submodule ``x`` where it is one, else the package."""
    is_pkg = path.name == "__init__.py"
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = mod.split(".") if is_pkg else mod.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base) + (f".{node.module}" if node.module else "")
            else:
                target = node.module or ""
            subs = [f"{target}.{a.name}" for a in node.names]
            if all(s in MODULES for s in subs):
                out += [(s, node.lineno) for s in subs]
            else:
                out.append((target, node.lineno))
                out += [(s, node.lineno) for s in subs if s in MODULES]
    return out


GRAPH = {m: _imports(m, p) for m, p in MODULES.items()}


def test_no_import_cycles():
    """Tarjan's strongly connected components of the module graph: each must be one module."""
    graph = {m: {t for t, _ in deps if t in MODULES and t != m} for m, deps in GRAPH.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    cycles = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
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
                cycles.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    assert cycles == []


def _importers(prefix: str) -> dict[str, list[int]]:
    out: dict[str, list[int]] = {}
    for m, deps in GRAPH.items():
        for t, line in deps:
            if t == prefix or t.startswith(prefix + "."):
                out.setdefault(m, []).append(line)
    return out


def _inside(mod: str, pkg: str) -> bool:
    return mod == pkg or mod.startswith(pkg + ".")


def test_nothing_below_the_cli_imports_it():
    up = [m for m in _importers("bioloidctl.cli") if not _inside(m, "bioloidctl.cli") and m != "bioloidctl.__main__"]
    assert up == []


@pytest.mark.parametrize(
    ("library", "home"),
    [
        ("serial", "bioloidctl.servo.transport"),
        ("mujoco", "bioloidctl.sim"),
        ("viser", "bioloidctl.view"),
        ("typer", "bioloidctl.cli"),
        ("optuna", "bioloidctl.gait.tune"),
    ],
)
def test_each_heavy_library_has_one_home(library, home):
    """Only servo/transport imports pyserial, only sim mujoco, only view viser (the guide); and
    only the CLI typer. (``optional.require`` imports by name: its callers are in those homes.)"""
    outside = sorted(m for m in _importers(library) if not _inside(m, home))
    assert outside == []


def test_the_cli_holds_no_engine():
    """No module in cli/ maps files, forks or runs worker pools: that is records/ (the batch
    engine) and engines (workspace, sim)."""
    engine = ("mmap", "multiprocessing", "concurrent.futures", "os.fork", "threading")
    found = []
    for m, path in MODULES.items():
        if not _inside(m, "bioloidctl.cli"):
            continue
        text = path.read_text(encoding="utf-8")
        found += [(m, t) for t, _ in GRAPH[m] if t in engine or t.split(".")[0] in ("mmap", "multiprocessing")]
        found += [(m, "os.fork") for _ in [1] if "os.fork(" in text]
    assert found == []


def test_package_docstrings_are_current():
    """Each package says what it is in its docstring, and none says it is still to come."""
    for m, path in MODULES.items():
        if path.name != "__init__.py":
            continue
        doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""
        assert len(doc) > 60, m
        assert "planned" not in doc.lower() and "see the open issues" not in doc.lower(), m


def test_no_help_screen_shows_bool():
    """A flag takes no value: typer's ``<bool>`` beside it (and beside ``--help``) is not shown."""
    import typer.main

    from bioloidctl.cli.app import make_app

    def walk(c, path):
        yield path, c
        for name, sub in getattr(c, "commands", {}).items():
            yield from walk(sub, [*path, name])

    import click.testing  # noqa: F401  (typer's runner needs it)
    from typer.testing import CliRunner

    runner = CliRunner()
    app = make_app()
    bad = []
    for path, _cmd in walk(typer.main.get_command(app), []):
        r = runner.invoke(app, [*path, "--help"], env={"COLUMNS": "200"})
        if "<bool>" in r.output:
            bad.append(" ".join(path) or "(root)")
    assert bad == []


#: what each package (or base module) may import: the layer table of docs/architecture.md
BASE = {"errors", "ax12", "actuator", "gyro", "fileio", "ranges", "optional", "rounding"}
ALLOWED = {
    "errors": set(),
    "rounding": set(),
    "ax12": {"errors"},
    "actuator": {"errors"},
    "gyro": {"errors", "fileio"},
    "fileio": {"errors"},
    "ranges": {"errors"},
    "optional": {"errors"},
    "model": BASE,
    "kinematics": BASE | {"model"},
    "records": BASE | {"model", "kinematics"},
    "scene": BASE | {"model", "kinematics"},
    "motion": BASE | {"model", "kinematics", "servo"},
    "servo": BASE,
    "engines": BASE,
    "gait": BASE | {"model", "kinematics", "motion", "scene", "records", "sim"},
    "controller": BASE | {"motion", "servo"},
    "sim": BASE | {"model", "kinematics", "motion", "scene"},
    "view": BASE | {"model", "kinematics", "motion", "scene", "servo"},
    "cli": BASE
    | {"(root)", "model", "kinematics", "records", "scene", "motion", "servo", "engines"}
    | {"gait", "controller", "sim", "view"},
    "__main__": {"cli"},
    "(root)": set(),
}


def _package(mod: str) -> str:
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else "(root)"


def test_layers_point_down():
    """Every import between packages is one the layer table allows (a new package must be
    placed in it, and in docs/architecture.md)."""
    wrong = set()
    for m, deps in GRAPH.items():
        a = _package(m)
        assert a in ALLOWED, f"{a} is not in the layer table"
        for t, _line in deps:
            if t == "bioloidctl" or t.startswith("bioloidctl."):
                b = _package(t) if t != "bioloidctl" else "(root)"
                if b != a and b not in ALLOWED[a]:
                    wrong.add(f"{m} → {t}")
    assert sorted(wrong) == []


def test_the_architecture_doc_names_every_package():
    text = (SRC.parents[1] / "docs" / "architecture.md").read_text(encoding="utf-8")
    for pkg in ALLOWED:
        if pkg not in ("(root)", "__main__"):
            assert f"`{pkg}`" in text, pkg


def test_every_library_imported_is_a_declared_dependency():
    """Each third-party module the package imports belongs to a distribution pyproject.toml
    declares (a dependency or an extra): `make demo`'s virtualenv holds only the dependencies, and
    an import that the test extra happens to bring (click came with dask; typer vendors its own
    since 0.26) broke every command there while the suite passed."""
    import re
    import sys
    from importlib.metadata import packages_distributions

    tomllib = pytest.importorskip("tomllib", reason="tomllib: Python 3.11 on")

    meta = tomllib.loads((SRC.parents[1] / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    declared = list(meta["dependencies"]) + [d for ds in meta["optional-dependencies"].values() for d in ds]
    norm = lambda n: re.sub(r"[-_.]+", "-", n).lower()  # noqa: E731
    names = {norm(re.match(r"[A-Za-z0-9_.\-]+", d).group(0)) for d in declared}
    dists = packages_distributions()
    bad = []
    for mod, edges in GRAPH.items():
        for target, line in edges:
            top = target.split(".")[0]
            if not top or top == "bioloidctl" or top in sys.stdlib_module_names or top == "__future__":
                continue
            owners = {norm(d) for d in dists.get(top, [])}
            if not owners & names:
                bad.append(f"{mod}:{line} imports {top} ({', '.join(sorted(owners)) or 'no distribution'})")
    assert not bad, bad
