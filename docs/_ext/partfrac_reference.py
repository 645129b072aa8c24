"""Sphinx directives that write the command-line and run-file reference from partfrac's one
configuration schema, at build time.

* ``partfrac-run-file-keys``: one table per section of a run file (:data:`partfrac.config.SCHEMA`):
  each key, what it takes, its default (or what leaving it unset means), its meaning and unit,
  the flag that sets it and the commands that use it (:data:`partfrac.config.schema.COMMANDS`).
* ``partfrac-ensemble-keys``: the same for an ensemble case file
  (:data:`partfrac.config.CASE_SCHEMA`).
* ``partfrac-command-help COMMAND``: the ``partfrac COMMAND --help`` text of the parser that
  ``partfrac`` itself builds (:func:`partfrac.cli.parser.build_parser`); ``partfrac`` alone:
  ``partfrac --help``.
* ``partfrac-command-keys COMMAND``: the flags of a command and the run-file keys they set.

Nothing here is written by hand: a key, a flag or a default changed in the schema changes the
reference at the next build.
"""

from __future__ import annotations

import argparse
import os
from typing import Any

from docutils import nodes
from docutils.parsers.rst import Directive

#: A table cell: runs of text, each plain (False) or an inline literal (True).
Cell = list[tuple[str, bool]]


def _text(text: str) -> Cell:
    return [(text, False)] if text else []


def _literal(text: str) -> Cell:
    return [(text, True)] if text else []


def _joined(cells: list[Cell], sep: str = ", ") -> Cell:
    out: Cell = []
    for i, cell in enumerate(cells):
        if i:
            out.append((sep, False))
        out += cell
    return out


def _expected(spec: Any) -> str:
    """What a key's parser takes, as its own error message says it."""
    from partfrac.config.values import BadValue

    try:
        spec.parse(object())
    except BadValue as error:
        return str(error.expected)
    except Exception:  # a parser that fails otherwise says nothing usable
        return ""
    return ""


def _default(spec: Any) -> Cell:
    if spec.default is None:
        return _text(spec.unset) if spec.unset else _text("none")
    value = spec.default
    if isinstance(value, bool):
        return _literal("true" if value else "false")
    if isinstance(value, str):
        return _literal(f'"{value}"')
    if isinstance(value, float):
        return _literal(f"{value:.6g}")
    if isinstance(value, tuple):
        return _literal("[" + ", ".join(map(str, value)) + "]")
    return _literal(str(value))


def _aliases(flag: Any) -> list[str]:
    """Deprecated names a flag may also carry (whatever the attribute is called)."""
    names: list[str] = []
    for attribute in ("aliases", "deprecated", "deprecated_names", "old_names"):
        extra = getattr(flag, attribute, None)
        if isinstance(extra, str):
            extra = (extra,)
        if isinstance(extra, (tuple, list, frozenset, set)):
            names += [n for n in extra if isinstance(n, str) and n != flag.name]
    return names


def _flag(spec: Any) -> Cell:
    if spec.flag is None:
        return _text("run file only") if spec.file_only else []
    cell = _literal(spec.flag.name)
    for alias in _aliases(spec.flag):
        cell += [(", ", False), (alias, True), (" (deprecated)", False)]
    if spec.flag.invert:
        cell += [(" (sets false)", False)]
    return cell


def _users(section: str, name: str) -> Cell:
    from partfrac.config.schema import COMMANDS

    users = [
        command
        for command, sections in COMMANDS.items()
        if section in sections and (sections[section] is None or name in sections[section])
    ]
    return _joined([_literal(u) for u in users])


def _paragraph(cell: Cell) -> nodes.paragraph:
    para = nodes.paragraph()
    for text, literal in cell:
        para += nodes.literal(text, text) if literal else nodes.Text(text)
    return para


def _table(
    title: Cell, header: list[str], rows: list[list[Cell]], widths: list[int]
) -> nodes.table:
    """A docutils table with a title, a header row and the rows."""
    table = nodes.table(classes=["partfrac-keys"])
    caption = nodes.title()
    for text, literal in title:
        caption += nodes.literal(text, text) if literal else nodes.Text(text)
    table += caption
    group = nodes.tgroup(cols=len(header))
    table += group
    for width in widths:
        group += nodes.colspec(colwidth=width)
    head = nodes.thead()
    group += head
    body = nodes.tbody()
    group += body
    for target, cells in ((head, [_text(h) for h in header]), *((body, r) for r in rows)):
        row = nodes.row()
        for cell in cells:
            entry = nodes.entry()
            entry += _paragraph(cell)
            row += entry
        target += row
    return table


def _section_tables(schema: Any, *, users: bool) -> list[nodes.Node]:
    tables: list[nodes.Node] = []
    for section, keys in schema.items():
        rows = []
        for name, spec in keys.items():
            row = [
                _literal(f"{section}.{name}"),
                _text(_expected(spec)),
                _default(spec),
                _text(spec.doc),
                _flag(spec),
            ]
            if users:
                row.append(_users(section, name))
            rows.append(row)
        header = ["key", "takes", "default", "meaning (units)", "flag"]
        widths = [14, 18, 16, 32, 12]
        if users:
            header.append("commands")
            widths.append(10)
        tables.append(_table(_literal(f"[{section}]"), header, rows, widths))
    return tables


class RunFileKeys(Directive):
    """Every section and key of a run file."""

    def run(self) -> list[nodes.Node]:
        from partfrac.config import SCHEMA

        return _section_tables(SCHEMA, users=True)


class EnsembleKeys(Directive):
    """Every table and key of an ensemble case file."""

    def run(self) -> list[nodes.Node]:
        from partfrac.config import CASE_SCHEMA

        return _section_tables(CASE_SCHEMA, users=False)


def _subparser(command: str) -> argparse.ArgumentParser:
    """The parser of ``partfrac COMMAND`` (``partfrac``: the program's own)."""
    from partfrac.cli.parser import build_parser

    parser = build_parser()
    if command == "partfrac":
        return parser
    for action in parser._actions:  # the subparsers action holds every command's parser
        if isinstance(action, argparse._SubParsersAction):
            return action.choices[command]  # type: ignore[no-any-return]
    raise KeyError(command)


class CommandHelp(Directive):
    """``partfrac COMMAND --help`` as a literal block."""

    required_arguments = 1

    def run(self) -> list[nodes.Node]:
        command = self.arguments[0]
        env = self.state.document.settings.env
        documented = getattr(env, "partfrac_commands", set())
        documented.add(command)
        env.partfrac_commands = documented
        saved = os.environ.get("COLUMNS")
        os.environ["COLUMNS"] = "92"  # argparse wraps at the terminal's width
        try:
            text = _subparser(command).format_help()
        finally:
            if saved is None:
                del os.environ["COLUMNS"]
            else:
                os.environ["COLUMNS"] = saved
        block = nodes.literal_block(text, text)
        block["language"] = "text"
        return [block]


class CommandKeys(Directive):
    """The flags of a command with the run-file keys they set."""

    required_arguments = 1

    def run(self) -> list[nodes.Node]:
        from partfrac.cli.parser import LAYOUTS, Arg, OneOf
        from partfrac.cli.switches import SWITCHES
        from partfrac.config import key_of

        command = self.arguments[0]
        rows: list[list[Cell]] = []
        args: list[Arg] = []
        for item in LAYOUTS[command]:
            args += list(item.args) if isinstance(item, OneOf) else [item]
        for arg in args:
            if arg.ref in SWITCHES:
                switch = SWITCHES[arg.ref]
                names = _joined([_literal(n) for n in switch.names])
                rows.append([names, [], _text(switch.helps.get(command, switch.help))])
                continue
            spec = key_of(arg.ref)
            rows.append([_flag(spec), _literal(arg.ref), _text(spec.doc)])
        title = _literal(f"partfrac {command}")
        return [_table(title, ["flag", "run-file key", "meaning (units)"], rows, [20, 20, 60])]


def _check_every_command(app: Any, env: Any) -> None:
    """Warn (an error under ``-W``) if a command of ``partfrac`` has no help on the site."""
    from partfrac.cli.parser import LAYOUTS

    missing = sorted(set(LAYOUTS) - getattr(env, "partfrac_commands", set()))
    if missing:
        from sphinx.util import logging

        logging.getLogger(__name__).warning(
            "partfrac commands without a partfrac-command-help directive: %s", ", ".join(missing)
        )


def _merge(app: Any, env: Any, docnames: Any, other: Any) -> None:
    env.partfrac_commands = getattr(env, "partfrac_commands", set()) | getattr(
        other, "partfrac_commands", set()
    )


def setup(app: Any) -> dict[str, Any]:
    app.connect("env-check-consistency", _check_every_command)
    app.connect("env-merge-info", _merge)
    app.add_directive("partfrac-run-file-keys", RunFileKeys)
    app.add_directive("partfrac-ensemble-keys", EnsembleKeys)
    app.add_directive("partfrac-command-help", CommandHelp)
    app.add_directive("partfrac-command-keys", CommandKeys)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
