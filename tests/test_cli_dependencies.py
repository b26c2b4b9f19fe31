"""Every package the installed code imports comes with ``pip install .``.

The README's main install is ``pip install -e .`` (no extras), and the README lists commands
(``python -m gaitopt_verify.mutation`` among them) to run after it: a module of ``gaitopt`` or
``gaitopt_verify`` that imports a package only an extra installs crashes there with
``ModuleNotFoundError``. The imports are read from the source (ast), so the test does not depend
on what happens to be installed in the test environment. An import inside ``try: ... except
ImportError`` is optional by construction and allowed from an extra.
"""

from __future__ import annotations

import ast
import sys
import tomllib
from importlib.metadata import packages_distributions
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = [*sorted((ROOT / "gaitopt").rglob("*.py")),
           *sorted(p for p in (ROOT / "verify").rglob("*.py") if "tests" not in p.parts)]
OWN = {"gaitopt", "gaitopt_verify", "gaitopt_specs"}


def _requirement_name(req: str) -> str:
    name = req
    for sep in "<>=!~[; ":
        name = name.split(sep)[0]
    return name.strip().lower().replace("_", "-")


def _guarded(node: ast.AST, parents: dict[ast.AST, ast.AST]) -> bool:
    """True when ``node`` sits in the body of a ``try`` that catches ImportError."""
    child, cur = node, parents.get(node)
    while cur is not None:
        if isinstance(cur, ast.Try) and child in cur.body:
            for h in cur.handlers:
                names = {n.id for n in ast.walk(h.type) if isinstance(n, ast.Name)} if h.type \
                    else {"ImportError"}
                if names & {"ImportError", "ModuleNotFoundError", "Exception"}:
                    return True
        child, cur = cur, parents.get(cur)
    return False


def _imports() -> dict[str, list[str]]:
    """Top-level module name -> the files importing it unguarded."""
    out: dict[str, list[str]] = {}
    for path in SOURCES:
        tree = ast.parse(path.read_text(), str(path))
        parents = {c: p for p in ast.walk(tree) for c in ast.iter_child_nodes(p)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                mods = [node.module]
            else:
                continue
            if _guarded(node, parents):
                continue
            for m in mods:
                out.setdefault(m.split(".")[0], []).append(str(path.relative_to(ROOT)))
    return out


def test_every_unguarded_import_is_a_main_dependency() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    deps = {_requirement_name(r) for r in project["dependencies"]}
    dist_of = packages_distributions()
    missing = {}
    for mod, files in _imports().items():
        if mod in OWN or mod in sys.stdlib_module_names or mod == "__future__":
            continue
        dists = {d.lower().replace("_", "-") for d in dist_of.get(mod, [])}
        if not dists:
            pytest.fail(f"{mod} (imported by {files[0]}) is not installed in the test "
                        "environment: cannot tell which distribution provides it")
        if not dists & deps:
            missing[mod] = sorted(set(files))
    assert not missing, ("imported without a guard but only in an extra (or nowhere): "
                         f"{missing}")
