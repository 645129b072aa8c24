"""Sphinx directives that write the command-line and run-file reference from partfrac's one
configuration schema, at build time.

* ``partfrac-run-file-keys``: one table per section of a run file (:data:`partfrac.config.SCHEMA`):
  each key, what it takes, its default (or what leaving it unset means), its meaning and unit,
  the flag that sets it and the commands that use it (:data:`partfrac.config.schema.COMMANDS`).
* ``partfrac-ensemble-keys``: the same for an ensemble case file
  (:data:`partfrac.config.CASE_SCHEMA`).
* ``partfrac-command-help COMMAND``: the ``partfrac COMMAND --help`` text of the parser that
  ``partfrac`` itself builds (:func:`partfrac.cli.parser.build_parser`).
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
from docutils.statemachine import StringList


def _escape(text: str) -> str:
    """``text`` as plain RST text (no markup character interpreted)."""
    out = text.replace("\\", "\\\\")
    for char in "*`|_[]<>":
        out = out.replace(char, "\\" + char)
    return out


def _literal(text: str) -> str:
    return f"``{text}``" if text else ""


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


def _default(spec: Any) -> str:
    if spec.default is None:
        return _escape(spec.unset) if spec.unset else "none"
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


def _flag_names(flag: Any) -> list[str]:
    names = [flag.name]
    for attribute in ("aliases", "deprecated", "deprecated_names", "old_names"):
        extra = getattr(flag, attribute, None)
        if isinstance(extra, str):
            extra = (extra,)
        if isinstance(extra, (tuple, list, frozenset, set)):
            names += [f"{n} (deprecated)" for n in extra if isinstance(n, str)]
    return names


def _flag(spec: Any) -> str:
    if spec.flag is None:
        return "run file only" if spec.file_only else ""
    names = _flag_names(spec.flag)
    text = ", ".join(_literal(n) for n in names[:1]) + "".join(
        f", {_literal(n.removesuffix(' (deprecated)'))} (deprecated)" for n in names[1:]
    )
    if spec.flag.invert:
        text += " (sets false)"
    return text


def _users(section: str, name: str) -> str:
    from partfrac.config.schema import COMMANDS

    users = [
        command
        for command, sections in COMMANDS.items()
        if section in sections and (sections[section] is None or name in sections[section])
    ]
    return ", ".join(_literal(u) for u in users)


def _table(title: str, header: list[str], rows: list[list[str]], widths: str) -> list[str]:
    lines = [
        f".. list-table:: {title}",
        "   :header-rows: 1",
        f"   :widths: {widths}",
        "   :class: partfrac-keys",
        "",
    ]
    for row in [header, *rows]:
        for i, cell in enumerate(row):
            lead = "   * - " if i == 0 else "     - "
            lines.append(lead + (cell or " "))
    lines.append("")
    return lines


class _Generated(Directive):
    """A directive whose content is RST generated from the schema."""

    def lines(self) -> list[str]:
        raise NotImplementedError

    def run(self) -> list[nodes.Node]:
        container = nodes.container()
        self.state.nested_parse(StringList(self.lines(), source="partfrac schema"), 0, container)
        return list(container.children)


def _section_tables(schema: Any, *, users: bool) -> list[str]:
    lines: list[str] = []
    for section, keys in schema.items():
        rows = []
        for name, spec in keys.items():
            row = [
                _literal(f"{section}.{name}"),
                _escape(_expected(spec)),
                _default(spec),
                _escape(spec.doc),
                _flag(spec),
            ]
            if users:
                row.append(_users(section, name))
            rows.append(row)
        header = ["key", "takes", "default", "meaning (units)", "flag"]
        widths = "14 18 16 32 12"
        if users:
            header.append("commands")
            widths += " 10"
        lines += _table(f"``[{section}]``", header, rows, widths)
    return lines


class RunFileKeys(_Generated):
    """Every section and key of a run file."""

    def lines(self) -> list[str]:
        from partfrac.config import SCHEMA

        return _section_tables(SCHEMA, users=True)


class EnsembleKeys(_Generated):
    """Every table and key of an ensemble case file."""

    def lines(self) -> list[str]:
        from partfrac.config import CASE_SCHEMA

        return _section_tables(CASE_SCHEMA, users=False)


def _subparser(command: str) -> argparse.ArgumentParser:
    from partfrac.cli.parser import build_parser

    parser = build_parser()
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


class CommandKeys(_Generated):
    """The flags of a command with the run-file keys they set."""

    required_arguments = 1

    def lines(self) -> list[str]:
        from partfrac.cli.parser import LAYOUTS, Arg, OneOf
        from partfrac.cli.switches import SWITCHES
        from partfrac.config import key_of

        command = self.arguments[0]
        rows = []
        args: list[Arg] = []
        for item in LAYOUTS[command]:
            args += list(item.args) if isinstance(item, OneOf) else [item]
        for arg in args:
            if arg.ref in SWITCHES:
                switch = SWITCHES[arg.ref]
                help_text = switch.helps.get(command, switch.help)
                rows.append([", ".join(_literal(n) for n in switch.names), "", _escape(help_text)])
                continue
            spec = key_of(arg.ref)
            rows.append([_flag(spec), _literal(arg.ref), _escape(spec.doc)])
        return _table(
            f"``partfrac {command}``", ["flag", "run-file key", "meaning (units)"], rows, "20 20 60"
        )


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
