"""The one-way data flow of the package (STYLE.md): nothing imports from its right.

geometry → network → material → loading → solvers → results → analysis / io / plots, then
specimens (composition), then the top-level modules (api, config, studies, ensemble, cli).
The material layer is the strut law on arrays and must not know the network. Imports are
read from the source with ``ast`` (every ``import partfrac.X`` / ``from partfrac.X ...``,
including the lazy ones inside functions).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src" / "partfrac"

RANK = {
    "errors": -1,  # the error base classes: anyone may import them
    "validation": -1,  # the range of single input values (imports nothing of partfrac)
    "geometry": 0,
    "network": 1,
    "material": 2,
    "loading": 3,
    "solvers": 4,
    "results": 5,
    "analysis": 6,
    "io": 6,
    "plots": 6,
    "specimens": 7,
}
TOP = 8  # api, config, studies, ensemble, cli, __main__
FORBIDDEN = {("material", "network")}


def _layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _rank(layer: str) -> int:
    return RANK.get(layer, TOP)


def _imports(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names if a.name.startswith("partfrac.")]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module == "partfrac":
                out += [f"partfrac.{a.name}" for a in node.names]
            elif node.module.startswith("partfrac."):
                out.append(node.module)
    return out


MODULES = sorted(p for p in SRC.rglob("*.py"))


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(SRC)))
def test_no_import_from_the_right(path: Path) -> None:
    rel = path.relative_to(SRC)
    own = rel.parts[0] if len(rel.parts) > 1 else ""
    if own == "" and rel.name == "__init__.py":
        return  # the package's lazy re-exports
    own_rank = _rank(own) if own in RANK else TOP
    for target in _imports(path):
        layer = _layer(target)
        if layer in ("", "__version__"):
            continue
        assert (own, layer) not in FORBIDDEN, f"{rel} imports {target}"
        assert _rank(layer) <= own_rank, (
            f"{rel} (rank {own_rank}) imports {target} (rank {_rank(layer)})"
        )


def test_the_layers_exist() -> None:
    # guards the test itself: a renamed folder must be renamed here too
    for layer in RANK:
        assert (SRC / layer).is_dir() or (SRC / f"{layer}.py").is_file(), layer
