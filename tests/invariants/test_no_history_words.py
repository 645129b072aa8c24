"""The repository speaks of partfrac alone: no file tracked by git tells how it was developed.

Every text file that ``git ls-files`` lists is searched, line by line, for

* the word for a sitting of work, ``sess[i]on`` or its plural (any case);
* ``work per[i]od`` and its plural;
* the word ``w[a]ve`` (any case), other than a physical one (``stress w[a]ve``, …);
* a numbered issue of this project: ``iss[u]e`` or ``iss[u]es`` and a number (with or
  without a number sign), or a number sign and a number alone in text (not a quoted colour,
  a CSS colour, an HTML entity or a shell's ``$#``);
* a word of 7 to 40 hex digits that is the start of a commit of this repository (the
  hashes of ``git rev-list --all``).

The code, its comments and the benchmarks' output explain what the code does and what was
measured, with the file that measures it, not which sitting of work changed it. An upstream
project's bug report is cited by its URL (``…/numba/issues/1234``: no space before the
number, so it is not a numbered issue here). The patterns are written with one letter in
brackets so that this file does not match them itself; a genuine technical use of one of
the words is allowed by a narrow pattern of its own (:data:`ALLOWED`), never by file.

Without git, or outside a git checkout of partfrac (an installed sdist), the test is skipped.
"""

from __future__ import annotations

import bisect
import re
import shutil
import subprocess
from collections.abc import Iterable
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

#: What a line must not say, by kind.
FORBIDDEN: dict[str, re.Pattern[str]] = {
    "sess" + "ion": re.compile(r"\bsess[i]ons?\b", re.IGNORECASE),
    "work per" + "iod": re.compile(r"\bwork per[i]ods?\b", re.IGNORECASE),
    "w" + "ave": re.compile(r"\bw[a]ve\b", re.IGNORECASE),
    "numbered issue": re.compile(r"\biss[u]es? #?\d+\b", re.IGNORECASE),
    # a bare number sign and digits in text; a quoted colour, an HTML entity (&#12;), a
    # shell's $# and a CSS colour (followed by ';') are not references
    "numbered reference": re.compile(r"(?<![\w&#/$\"'])#\d{1,6}\b(?![;\w])"),
}

#: Technical uses of a forbidden word, blanked out of a line before it is searched: each
#: names a thing outside partfrac's development.
ALLOWED: tuple[re.Pattern[str], ...] = (
    # pytest's widest fixture scope is named so (``@pytest.fixture(scope="...")``)
    re.compile(r"""\bscope\s*=\s*(["'])sess[i]on\1"""),
    # a physical w[a]ve (the model is quasi-static, but the dynamic codes it is compared
    # with carry stress w[a]ves)
    re.compile(
        r"\b(?:stress|elastic|shock|sound|acoustic|shear|pressure|plane|longitudinal|"
        r"transverse|travell?ing|standing|sine|square)[ -]w[a]ves?\b",
        re.IGNORECASE,
    ),
)

#: A word that may be an abbreviated commit hash.
HEX_WORD = re.compile(r"\b[0-9a-fA-F]{7,40}\b")


def _git(*args: str) -> str:
    """The output of ``git -C ROOT args``; skips the test where git cannot answer."""
    if shutil.which("git") is None:
        pytest.skip("git is not installed: the tracked files are not known")
    r = subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True, check=False)
    if r.returncode != 0:
        pytest.skip(f"{ROOT} is not a git checkout (an installed sdist?): {r.stderr.strip()}")
    return r.stdout


def tracked_files() -> list[Path]:
    """The files git tracks in the checkout of ``ROOT`` (skips outside one)."""
    top = Path(_git("rev-parse", "--show-toplevel").strip()).resolve()
    if top != ROOT:
        pytest.skip(f"{ROOT} is not the top of a git checkout (the checkout is {top})")
    return [ROOT / name for name in _git("ls-files", "-z").split("\0") if name]


def commit_hashes() -> list[str]:
    """Every commit of the repository (``git rev-list --all``), sorted."""
    return sorted(_git("rev-list", "--all").split())


def is_commit(word: str, hashes: list[str]) -> bool:
    """Whether ``word`` (7–40 hex digits) is the start of a hash in sorted ``hashes``."""
    w = word.lower()
    i = bisect.bisect_left(hashes, w)
    return i < len(hashes) and hashes[i].startswith(w)


def _text(path: Path) -> str | None:
    """The file's text, or None for a binary file, a symbolic link or a file not on disk."""
    if path.is_symlink() or not path.is_file():
        return None
    data = path.read_bytes()
    if b"\0" in data[:8192]:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def history_words(text: str, hashes: list[str]) -> list[tuple[int, str, str]]:
    """Each ``(line number, kind, line)`` of ``text`` that says how the code was developed."""
    found: list[tuple[int, str, str]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        searched = line
        for allowed in ALLOWED:
            searched = allowed.sub(lambda m: " " * len(m.group(0)), searched)
        for kind, pattern in FORBIDDEN.items():
            if pattern.search(searched):
                found.append((number, kind, line.strip()))
        for m in HEX_WORD.finditer(searched):
            if is_commit(m.group(0), hashes):
                found.append((number, f"commit {m.group(0)}", line.strip()))
    return found


def listing(paths: Iterable[Path], hashes: list[str]) -> list[str]:
    """``file:line: [kind] line`` for every history word in the text files ``paths``."""
    out: list[str] = []
    for path in paths:
        text = _text(path)
        if text is None:
            continue
        name = path.relative_to(ROOT).as_posix()
        for number, kind, line in history_words(text, hashes):
            out.append(f"{name}:{number}: [{kind}] {line[:160]}")
    return out


def test_no_tracked_file_tells_the_development_history() -> None:
    found = listing(tracked_files(), commit_hashes())
    assert not found, (
        f"{len(found)} lines tell how the code was developed; say what the code does and "
        "what was measured (and where) instead:\n" + "\n".join(found)
    )


HASH = "0123456789abcdef0123456789abcdef01234567"


@pytest.mark.parametrize(
    "line",
    [
        "measured in sess" + "ion 3: 1.19x",
        "two SESS" + "IONS later",
        "the work per" + "iod's end",
        "this w" + "ave makes the package small",
        "the fix of iss" + "ue 18",
        "see iss" + "ues #" + "4 and #" + "5",
        "as in #" + "12, the pin",
        "(base 0123456): the speed",
        "commit 0123456789ABCDEF",
    ],
)
def test_each_kind_of_history_word_is_found(line: str) -> None:
    assert history_words(f"x = 1\n{line}\n", [HASH]), line


@pytest.mark.parametrize(
    "line",
    [
        "the sessile drop; a pytest_sess" + "ionstart hook",
        '@pytest.fixture(scope="sess' + 'ion")',
        "a stress w" + "ave in the explicit code; a wavelength",
        "https://github.com/numba/numba/iss" + "ues/1234",
        "tissue 4 of the sample",
        'PARTICLE = ("#e8d9b5", "#8' + '88888")',
        "color: #" + "333; &#" + "12; $#",
        "a 64-digit sha256: " + "ab" * 32,
        "seed 1234567 and 7 fedcba9 words: not commits",
        "# 12 struts per node",
    ],
)
def test_technical_text_is_not_taken_for_history(line: str) -> None:
    assert not history_words(line, [HASH]), line


def test_a_hex_word_is_a_commit_only_by_its_prefix() -> None:
    hashes = sorted([HASH, "f" * 40])
    assert is_commit("0123456", hashes) and is_commit("FFFFFFF", hashes)
    assert not is_commit("1234567", hashes) and not is_commit("0123457", hashes)
