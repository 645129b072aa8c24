"""The documentation's *Exit codes and guarantees* (``docs/guarantees.md``, linked from the
README) names, beside each guarantee, the tests that check it: every test module and test
function named there must exist, so a renamed or deleted test cannot leave a promise without
its check."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _section() -> str:
    """The page from its title to its next section (``## Verification``)."""
    text = (ROOT / "docs" / "guarantees.md").read_text(encoding="utf-8")
    start = text.index("# Exit codes and guarantees")
    end = text.index("\n## ", start + 1)
    return text[start:end]


def _references(section: str) -> list[tuple[str, str | None]]:
    """(module path, test name or None) of each reference, ``::name`` continuing the last
    module named in the same cell."""
    out: list[tuple[str, str | None]] = []
    for line in section.splitlines():
        if not line.startswith("|"):
            continue
        module = None
        for ref in re.findall(r"`([^`]*test_[^`]*)`", line):
            path, _, name = ref.partition("::")
            if path:
                module = path if path.startswith("tests/") else f"tests/unit/{path}"
            if module is None:
                raise AssertionError(f"docs/guarantees.md: {ref!r} continues no module")
            out.append((module, name or None))
    return out


def _test_names(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}


def test_every_guarantee_names_a_test_that_exists() -> None:
    refs = _references(_section())
    assert len(refs) >= 40  # the section is there and read: dozens of references
    missing = []
    for module, name in refs:
        path = ROOT / module
        if not path.is_file():
            missing.append(module)
        elif name is not None and name not in _test_names(path):
            missing.append(f"{module}::{name}")
    assert not missing, f"docs/guarantees.md names tests that do not exist: {missing}"


def test_every_row_of_the_tables_names_a_test() -> None:
    rows = [
        line
        for line in _section().splitlines()
        if line.startswith("| ") and not line.startswith(("| guarantee", "| code"))
    ]
    code_rows = [r for r in rows if re.match(r"\| `\d", r)]
    unchecked = [r for r in rows if r not in code_rows and "test_" not in r]
    assert not unchecked, f"guarantees without a test: {unchecked}"
