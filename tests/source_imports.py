"""The imports of partfrac's source, read with ``ast`` (never by importing it).

Every ``import partfrac.X``, ``from partfrac.X import Y`` and
``importlib.import_module("partfrac.X")`` counts, at module level and inside functions (the lazy
imports) alike; relative imports are resolved against the importing module.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "partfrac"


def module_name(path: Path, src: Path = SRC) -> str:
    """Dotted name of the module in ``path`` (a package's ``__init__.py`` is the package)."""
    parts = list(path.relative_to(src.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def source_modules(src: Path = SRC) -> dict[str, Path]:
    """Every module of the package under ``src`` by dotted name."""
    return {module_name(p, src): p for p in sorted(src.rglob("*.py"))}


@dataclass(frozen=True)
class Import:
    """One imported partfrac object: ``module`` (the module it is read from, resolved), and
    ``name`` (the imported name of that module, ``""`` for the module itself)."""

    module: str
    name: str
    line: int


def absolute_module(module: str | None, level: int, importer: str, is_package: bool) -> str:
    """The absolute name of the module a ``from`` import of ``importer`` reads from (``level``
    leading dots before ``module``)."""
    if level == 0:
        return module or ""
    base = importer.split(".")
    base = base if is_package else base[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join([*base, module] if module else base)


def imports_of(name: str, tree: ast.Module, modules: set[str], is_package: bool) -> list[Import]:
    """The partfrac imports of module ``name`` (its parsed ``tree``); ``modules`` are the dotted
    names of every module, to tell ``from partfrac.a import b`` of module ``partfrac.a.b``
    from the import of a name ``b`` of ``partfrac.a``."""
    out: list[Import] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [
                Import(a.name, "", node.lineno)
                for a in node.names
                if a.name == "partfrac" or a.name.startswith("partfrac.")
            ]
        elif isinstance(node, ast.ImportFrom):
            base = absolute_module(node.module, node.level, name, is_package)
            if base != "partfrac" and not base.startswith("partfrac."):
                continue
            for a in node.names:
                full = f"{base}.{a.name}"
                out.append(
                    Import(full, "", node.lineno)
                    if full in modules
                    else Import(base, a.name, node.lineno)
                )
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr == "import_module"
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
            and node.args[0].value.startswith("partfrac")
        ):
            out.append(Import(node.args[0].value, "", node.lineno))
    return out


def package_imports(src: Path = SRC) -> dict[str, list[Import]]:
    """The partfrac imports of every module of the package, by module."""
    modules = source_modules(src)
    names = set(modules)
    return {
        name: imports_of(
            name,
            ast.parse(path.read_text(encoding="utf-8")),
            names,
            path.name == "__init__.py",
        )
        for name, path in modules.items()
    }
