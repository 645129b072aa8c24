"""The checked configuration of a run (:class:`RunConfig`) and its TOML text.

:meth:`RunConfig.to_toml` writes every key of the command back (unset optional ones as
comments, each with its meaning): ``partfrac run --dump-config``; :func:`toml_value` writes
one value as TOML.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

from partfrac.config.schema import SCHEMA
from partfrac.config.values import BadValue, ConfigError, Said

__all__ = ["RunConfig", "frozen_values", "shown", "toml_value"]


@dataclass(frozen=True)
class RunConfig:
    """A checked run configuration with every default filled in.

    ``values`` maps each section the command uses to its keys' values (None: an optional key
    left unset). Paths (``specimen.particles``, ``size_effect.table``, ``output.dir``) are
    absolute. ``source`` is the file it came from (None for a mapping or the command line).
    """

    command: str
    values: Mapping[str, Mapping[str, Any]]
    source: Path | None = None
    out_overridden: bool = False

    def __getitem__(self, section: str) -> Mapping[str, Any]:
        return self.values[section]

    @property
    def out_dir(self) -> Path:
        """The output directory (absolute)."""
        return Path(self.values["output"]["dir"])

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Plain nested dict (lists for tuples, strings for paths, None for unset keys)."""
        return {
            section: {k: (list(v) if isinstance(v, tuple) else v) for k, v in keys.items()}
            for section, keys in self.values.items()
        }

    def to_toml(self) -> str:
        """The configuration as TOML, every key of the command with its value, unset
        optional keys as comments, each with its meaning; :func:`loads_config` reads it back
        to an equal configuration."""
        lines = [
            "# partfrac run configuration (resolved: every key, with its default if not given)",
        ]
        for section, keys in self.to_dict().items():
            lines.append("")
            lines.append(f"[{section}]")
            for key, value in keys.items():
                spec = SCHEMA[section][key]
                if value is None:
                    lines.append(f"# {key} = ...  # {spec.doc}; unset: {spec.unset}")
                else:
                    lines.append(f"{key} = {toml_value(value)}  # {spec.doc}")
        return "\n".join(lines) + "\n"

    def updated(self, section: str, **values: Any) -> RunConfig:
        """A copy with ``values`` set in ``section``, each checked like a run file's."""
        data = {s: dict(k) for s, k in self.values.items()}
        for key, value in values.items():
            if key not in data.get(section, {}):
                raise ConfigError(f"{section}.{key}", "a key of this configuration", key)
            try:
                data[section][key] = SCHEMA[section][key].parse(value)
            except BadValue as bad:
                raise ConfigError(f"{section}.{key}", bad.expected, shown(value)) from None
        return RunConfig(self.command, frozen_values(data), self.source, self.out_overridden)

    def with_out(self, out: str | os.PathLike[str]) -> RunConfig:
        """A copy writing into ``out`` (no containment check: the caller chose it)."""
        values = {s: dict(k) for s, k in self.values.items()}
        values["output"]["dir"] = str(Path(out).expanduser().absolute())
        return RunConfig(self.command, frozen_values(values), self.source, True)


def frozen_values(values: Mapping[str, Mapping[str, Any]]) -> Mapping[str, Mapping[str, Any]]:
    """``values`` as read-only mappings (those of a :class:`RunConfig`)."""
    return MappingProxyType({s: MappingProxyType(dict(k)) for s, k in values.items()})


def _toml_string(text: str) -> str:
    out = ['"']
    escapes = {'"': '\\"', "\\": "\\\\", "\n": "\\n", "\t": "\\t", "\r": "\\r"}
    for ch in text:
        if ch in escapes:
            out.append(escapes[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def toml_value(value: Any) -> str:
    """``value`` (bool, int, float, str or a list of them) as TOML."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)  # shortest round trip; TOML reads 1e-10, inf, nan
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise TypeError(f"value: cannot write {type(value).__name__} to TOML")


def shown(value: Any) -> str:
    """``value`` as written in TOML where it can be (``true``, ``"x"``, ``[1, 2]``); a
    :class:`~partfrac.config.values.Said` as it is."""
    if isinstance(value, Said):
        return str(value)
    try:
        text = toml_value(value)
    except (TypeError, RecursionError):
        text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."
