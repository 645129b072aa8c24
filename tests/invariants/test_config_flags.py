"""The configuration schema is the only declaration of the command line's settings.

Every key of a run file has exactly one canonical flag (:attr:`partfrac.config.Key.flag`) or
is declared file-only, never both and never neither; every argument of every ``partfrac``
command sets exactly one key, by that key's flag, or is a declared pure command-line switch
(:data:`partfrac.cli.switches.SWITCHES`); an ensemble case's keys
(:data:`partfrac.config.CASE_SCHEMA`) likewise. A flag added by hand to the parser, a key that
loses its flag, or two keys sharing a flag name with different meanings all fail here.

A flag is named after its key's last part, lower case, underscores as hyphens (``G_f``:
``--g-f``), but for the few flags of :data:`NAMED_OTHERWISE`; a former name of a flag is one
of its declared aliases (:class:`partfrac.cli.parser.DeprecatedFlag`).
"""

from __future__ import annotations

import argparse
from collections import Counter

import pytest

from partfrac.cli.parser import LAYOUTS, DeprecatedFlag, build_parser, flag_values
from partfrac.cli.switches import SWITCHES
from partfrac.config import CASE_SCHEMA, FLAG_OF, SCHEMA, Flag, Key
from partfrac.config.keys import key

#: Every key of a run file and of an ensemble case, by its dotted name.
KEYS: dict[str, Key] = {
    f"{s}.{k}": spec
    for tables in (SCHEMA, CASE_SCHEMA)
    for s, keys in tables.items()
    for k, spec in keys.items()
}


#: The keys whose flag is not named after them, with that flag: the output folder, the paper
#: specimen's name, and the inverted ParaView switch.
NAMED_OTHERWISE = {
    "output.dir": "--out",
    "specimen.name": "--specimen",
    "output.vtk": "--no-vtk",
}


def conventional_flag(dotted: str) -> str:
    """The flag named after a key: its last part, lower case, underscores as hyphens."""
    return "--" + dotted.rpartition(".")[2].lower().replace("_", "-")


def misnamed_flags(keys: dict[str, Key]) -> dict[str, str]:
    """The flags of ``keys`` that are named neither by the convention nor in
    :data:`NAMED_OTHERWISE`, by key."""
    out = {}
    for dotted, spec in keys.items():
        if spec.flag is None:
            continue
        expected = NAMED_OTHERWISE.get(dotted, conventional_flag(dotted))
        if spec.flag.name != expected:
            out[dotted] = spec.flag.name
    return out


def test_every_flag_is_named_after_its_key() -> None:
    assert misnamed_flags(KEYS) == {}
    assert set(NAMED_OTHERWISE) <= set(KEYS)  # no stale exception


def test_a_misnamed_flag_is_found() -> None:
    """The check above can fail: a flag in the former spelling, or a new exception, is
    reported."""
    old = key(float, 0.0, "x", flag=Flag("--Gf", "fracture energy, N/mm"))
    other = key(float, 0.0, "x", flag=Flag("--fracture-energy", "fracture energy, N/mm"))
    good = key(float, 0.0, "x", flag=Flag("--g-f", "fracture energy, N/mm"))
    keys = {"material.G_f": old, "beam.G_f": other, "x.G_f": good, "output.dir": good}
    assert misnamed_flags(keys) == {
        "material.G_f": "--Gf",
        "beam.G_f": "--fracture-energy",
        "output.dir": "--g-f",
    }


def test_aliases_are_former_names_that_name_no_other_flag() -> None:
    names = {spec.flag.name for spec in KEYS.values() if spec.flag is not None}
    names |= {n for s in SWITCHES.values() for n in s.names}
    for dotted, spec in KEYS.items():
        if spec.flag is not None:
            for alias in spec.flag.aliases:
                assert alias.startswith("--") and alias not in names, (dotted, alias)
                assert alias != conventional_flag(dotted), (dotted, alias)


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


@pytest.mark.parametrize("dotted", sorted(KEYS))
def test_every_key_has_one_flag_or_is_file_only(dotted: str) -> None:
    spec = KEYS[dotted]
    assert (spec.flag is None) == spec.file_only, (
        f"{dotted}: declare its flag (flag=Flag(...)) or file_only=True, exactly one"
    )
    if spec.flag is not None:
        assert spec.flag.name.startswith("--") and " " not in spec.flag.name


def test_a_flag_name_means_one_key_name() -> None:
    """Keys of different sections may share a flag (``--depth``: ``specimen.depth`` and
    ``beam.depth``) only if they share the key name, so that a message naming the key
    (``depth: ...``) names the flag too."""
    names: dict[str, set[str]] = {}
    for dotted, spec in KEYS.items():
        if spec.flag is not None:
            names.setdefault(spec.flag.name, set()).add(dotted.rpartition(".")[2])
    shared = {flag: keys for flag, keys in names.items() if len(keys) > 1}
    assert not shared
    for keys in SCHEMA.values():
        for name, spec in keys.items():
            if spec.flag is not None and not spec.flag.invert:
                assert FLAG_OF[name] == spec.flag.name


def _switch_of(action: argparse.Action) -> str | None:
    names = tuple(action.option_strings) or (action.dest,)
    for name, switch in SWITCHES.items():
        if switch.names == names:
            return name
    return None


@pytest.mark.parametrize("command", sorted(LAYOUTS))
def test_every_flag_sets_one_key_or_is_a_switch(command: str) -> None:
    parser = _subparsers()[command]
    keyed = dict(parser.get_default("flag_keys"))
    assert len(keyed) == len(parser.get_default("flag_keys")), "an attribute set twice"
    counts = Counter(keyed.values())
    assert all(n == 1 for n in counts.values()), f"a key set by two flags: {counts}"
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        if action.dest in keyed:
            spec = KEYS[keyed[action.dest]]
            assert spec.flag is not None
            if isinstance(action, DeprecatedFlag):  # a former name, hidden from the help
                assert action.option_strings[0] in spec.flag.aliases
                assert action.new == spec.flag.name and action.help == argparse.SUPPRESS
            else:
                assert action.option_strings[0] == spec.flag.name
        else:
            assert _switch_of(action) is not None, (
                f"{command} {action.option_strings or action.dest}: sets no key and is no "
                "declared switch (partfrac.cli.switches.SWITCHES)"
            )


@pytest.mark.parametrize("command", sorted(LAYOUTS))
def test_the_flags_fill_their_keys(command: str) -> None:
    """With every flag at its default, each flag fills its own key, and only the command's."""
    parser = _subparsers()[command]
    defaults = {a.dest: a.default for a in parser._actions}
    args = argparse.Namespace(**defaults, flag_keys=parser.get_default("flag_keys"))
    data = flag_values(args)
    filled = {f"{s}.{k}" for s, keys in data.items() for k in keys}
    assert filled == set(dict(parser.get_default("flag_keys")).values())
    assert filled <= set(KEYS)
