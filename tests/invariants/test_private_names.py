"""No module uses a private name (``_x``) of another module.

A name with a leading underscore belongs to the module that defines it, and a private module
(``_m.py``) to its package: what two modules share is public, with a docstring. Read with
``ast`` over the source: ``from partfrac.a import _x``, ``partfrac.a._x`` and ``a._x`` (``a``
bound to a partfrac module by an import), and an import of a private module from outside its
package, all fail. Dunder names (``__version__``) are not private.
"""

from __future__ import annotations

import ast

import pytest
from source_imports import absolute_module, imports_of, source_modules

MODULES = source_modules()


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _outside_package(importer: str, module: str) -> bool:
    """Whether ``module`` has a private part (``partfrac.a._m``) that ``importer`` is not in."""
    parts = module.split(".")
    for i, part in enumerate(parts):
        if _private(part):
            package = ".".join(parts[:i])
            return not (importer == package or importer.startswith(package + "."))
    return False


def private_uses(name: str, tree: ast.Module, modules: set[str], is_package: bool) -> list[str]:
    """Each use in module ``name`` (parsed ``tree``) of a private name of another module."""
    found: list[str] = []
    bound: dict[str, str] = {}  # local name -> partfrac module it stands for
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name in modules:
                    bound[a.asname or "partfrac"] = a.name if a.asname else "partfrac"
        elif isinstance(node, ast.ImportFrom):
            base = absolute_module(node.module, node.level, name, is_package)
            for a in node.names:
                if f"{base}.{a.name}" in modules:
                    bound[a.asname or a.name] = f"{base}.{a.name}"
    for imp in imports_of(name, tree, modules, is_package):
        target = f"{imp.module}.{imp.name}" if imp.name else imp.module
        if imp.module != name and imp.name and _private(imp.name):
            found.append(f"line {imp.line}: from {imp.module} import {imp.name}")
        elif _outside_package(name, target):
            found.append(f"line {imp.line}: imports the private module {target}")
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Attribute) and _private(node.attr)):
            continue
        chain: list[str] = []
        value: ast.expr = node.value
        while isinstance(value, ast.Attribute):
            chain.append(value.attr)
            value = value.value
        if isinstance(value, ast.Name) and value.id in bound:
            target = ".".join([bound[value.id], *reversed(chain)])
            if target in modules and target != name:
                found.append(f"line {node.lineno}: {target}.{node.attr}")
    return found


@pytest.mark.parametrize("module", sorted(MODULES), ids=lambda m: m)
def test_no_private_name_of_another_module(module: str) -> None:
    path = MODULES[module]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    assert not private_uses(module, tree, set(MODULES), path.name == "__init__.py")


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("from partfrac.solvers.events import _x\n", "from partfrac.solvers.events import _x"),
        ("from partfrac.solvers import events\nevents._x()\n", "partfrac.solvers.events._x"),
        (
            "import partfrac.solvers.events\npartfrac.solvers.events._x\n",
            "partfrac.solvers.events._x",
        ),
        ("import partfrac.solvers.events as ev\nev._x\n", "partfrac.solvers.events._x"),
        ("def f():\n    from partfrac.studies import _r\n", "from partfrac.studies import _r"),
        (
            "import partfrac.solvers._fused_numba\n",
            "the private module partfrac.solvers._fused_numba",
        ),
    ],
)
def test_the_finder_finds_each_form(source: str, expected: str) -> None:
    # guards the test above: each way of reaching a private name is found
    modules = {
        "partfrac",
        "partfrac.solvers",
        "partfrac.solvers.events",
        "partfrac.studies",
        "partfrac.solvers._fused_numba",
        "partfrac.io.checkpoint",
    }
    found = private_uses("partfrac.io.checkpoint", ast.parse(source), modules, False)
    assert len(found) == 1 and found[0].endswith(expected), found


def test_the_finder_allows_own_and_public_names() -> None:
    modules = {
        "partfrac",
        "partfrac.solvers",
        "partfrac.solvers.events",
        "partfrac.solvers._fused_numba",
        "partfrac.solvers.fused",
    }
    source = (
        "from partfrac.solvers.events import DriverState, __doc__\n"
        "import partfrac.solvers._fused_numba\n"  # inside its own package
        "def _own():\n    return _own\n"
        "x = DriverState._private_attribute_of_a_class\n"
    )
    assert private_uses("partfrac.solvers.fused", ast.parse(source), modules, False) == []
