"""Reading a run configuration: a TOML file, a string or a mapping, checked once.

:func:`load_config` reads a file, :func:`loads_config` a string and :func:`config_from_dict`
a mapping; each returns a frozen :class:`~partfrac.config.RunConfig` with every default
filled in, or raises :class:`~partfrac.config.ConfigError` naming the key by its dotted path,
what was expected and what was received. Paths are resolved here (see
:mod:`partfrac.config`).
"""

from __future__ import annotations

import difflib
import os
import tomllib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from partfrac.config.run_config import RunConfig, frozen_values, shown
from partfrac.config.schema import COMMANDS, MAX_BYTES, SCHEMA, used_keys
from partfrac.config.values import BEAM_PROPERTY_SETS, BadValue, ConfigError
from partfrac.paper import AGGREGATE_TO_MATRIX, PAPER_DEPTHS, SIZE_EFFECT_SPECIMENS
from partfrac.validation import MAGNITUDE_TEXT, carried

__all__ = ["config_from_dict", "load_config", "loads_config"]


def _suggest(name: str, options: list[str]) -> str:
    near = difflib.get_close_matches(name, options, n=1, cutoff=0.5)
    if not near:
        lowered = {o.lower(): o for o in options}
        near = [lowered[name.lower()]] if name.lower() in lowered else []
    return f"did you mean {near[0]!r}?" if near else ""


def config_from_dict(
    data: Mapping[str, Any],
    *,
    base_dir: str | os.PathLike[str] | None = None,
    out: str | os.PathLike[str] | None = None,
    source: str | os.PathLike[str] | None = None,
    name: str | None = None,
) -> RunConfig:
    """Check a configuration given as nested mappings (as parsed from TOML).

    Parameters
    ----------
    data
        ``{section: {key: value}}``; None as a value means "unset" (the default).
    base_dir
        Folder that relative paths are read from and that ``output.dir`` must stay inside
        (default: the current directory).
    out
        Output directory chosen by the caller: replaces ``output.dir``, no containment check.
    source
        Name of the file shown in error messages.
    name
        Stem of the default output directory ``runs/<name>`` (default: the command).

    Raises
    ------
    ConfigError
        Naming the key (dotted path), what was expected and what was received.
    """
    src = None if source is None else os.fspath(source)

    def fail(key: str | None, expected: str, got: Any, hint: str = "") -> ConfigError:
        return ConfigError(key, expected, "nothing" if got is None else shown(got), src, hint)

    if not isinstance(data, Mapping):
        raise fail(None, "a table of sections such as [run], [specimen]", data)
    sections = list(SCHEMA)
    for section in data:
        if not isinstance(section, str) or section not in SCHEMA:
            raise fail(
                str(section),
                f"a known section ({', '.join(sections)})",
                section,
                _suggest(str(section), sections),
            )
    run_table = data.get("run", {})
    if run_table is None:
        run_table = {}
    if not isinstance(run_table, Mapping):
        raise fail("run", "a table [run]", run_table)
    command = "tension"
    if run_table.get("command") is not None:
        try:
            command = SCHEMA["run"]["command"].parse(run_table["command"])
        except BadValue as bad:
            raise fail("run.command", bad.expected, run_table["command"]) from None
    used = COMMANDS[command]
    values: dict[str, dict[str, Any]] = {}
    for section in used:
        table = data.get(section, {})
        if table is None:
            table = {}
        if not isinstance(table, Mapping):
            raise fail(section, f"a table [{section}] of keys", table)
        known = list(SCHEMA[section])
        allowed = used_keys(command, section)
        for key in table:
            if not isinstance(key, str) or key not in SCHEMA[section]:
                raise fail(
                    f"{section}.{key}",
                    f"a key of [{section}] ({', '.join(known)})",
                    key,
                    _suggest(str(key), known),
                )
            if key not in allowed:
                raise fail(
                    f"{section}.{key}",
                    f"a key that command {command!r} uses ([{section}]: {', '.join(allowed)})",
                    key,
                )
        parsed: dict[str, Any] = {}
        for key in allowed:
            spec = SCHEMA[section][key]
            raw = table.get(key)
            if raw is None:
                parsed[key] = spec.default
                continue
            try:
                parsed[key] = spec.parse(raw)
            except BadValue as bad:
                got = raw if bad.part is None else bad.part
                raise fail(f"{section}.{key}", bad.expected, got, bad.hint) from None
        values[section] = parsed
    for section in data:
        if section not in used and data[section] not in (None, {}):
            raise fail(
                section,
                f"a section that command {command!r} uses ({', '.join(used)})",
                section,
            )
    base = Path.cwd() if base_dir is None else Path(base_dir)
    base = base.absolute()
    _cross_checks(command, values, fail)
    _test_defaults(command, data, values, fail)
    _resolve_paths(values, base, out, name or command, fail)
    return RunConfig(
        command, frozen_values(values), None if src is None else Path(src), out is not None
    )


def _cross_checks(
    command: str, values: dict[str, dict[str, Any]], fail: Callable[..., ConfigError]
) -> None:
    spec = values.get("specimen")
    if spec is not None:
        given = [k for k in ("particles", "diameters") if spec.get(k) is not None]
        if len(given) > 1:
            raise fail(
                "specimen.particles",
                "either particles (a file) or diameters (a gradation), not both",
                spec["particles"],
            )
        if spec.get("particles") is not None and spec.get("name") is not None:
            raise fail("specimen.name", "no paper name together with particles", spec["name"])
        if spec.get("diameters") is not None:
            if spec.get("name") is not None:
                raise fail("specimen.name", "no paper name together with diameters", spec["name"])
            for key in ("depth", "length"):
                if spec.get(key) is None:
                    raise fail(
                        f"specimen.{key}",
                        f"the specimen {key} in mm (a gradation is packed in depth x length)",
                        None,
                    )
            f, c = spec.get("fractions"), spec.get("counts")
            if (f is None) == (c is None):
                raise fail(
                    "specimen.fractions",
                    "exactly one of fractions or counts with diameters",
                    f if f is not None else c,
                )
            n = len(spec["diameters"])
            which, got = ("fractions", f) if f is not None else ("counts", c)
            assert got is not None
            if len(got) != n:
                raise fail(f"specimen.{which}", f"{n} values, one per diameter", list(got))
            if f is not None and sum(f) >= 1:
                raise fail("specimen.fractions", "fractions summing to less than 1", list(f))
        else:
            for key in ("fractions", "counts"):
                if spec.get(key) is not None:
                    raise fail(f"specimen.{key}", "only with diameters", list(spec[key]))
            if spec.get("particles") is None:
                for key in ("depth", "length"):
                    if spec.get(key) is not None:
                        raise fail(
                            f"specimen.{key}",
                            "no size for a paper specimen (it has its own); "
                            "depth and length go with particles or diameters",
                            spec[key],
                        )
                if "name" in spec and spec["name"] is None:
                    spec["name"] = "1A"
    material = values.get("material")
    if material is not None and material.get("E_a") is None and "E_m" in material:
        if not carried(AGGREGATE_TO_MATRIX * material["E_m"]):
            raise fail(
                "material.E_m",
                f"a modulus in MPa whose default E_a = 6 E_m is of {MAGNITUDE_TEXT} (or give E_a)",
                material["E_m"],
            )
    control = values.get("control")
    loading = values.get("loading") or {}
    gauge = loading.get("gauge")
    if gauge is not None and not (len(gauge) == 2 and gauge[0] < gauge[1]):
        raise fail("loading.gauge", "two positions x_a < x_b in mm", list(gauge))
    if control is not None and control.get("control") == "opening" and command != "tension":
        raise fail(
            "control.control", "'opening' only for tension (the beams have 'cmod')", "opening"
        )
    if control is not None and control.get("control") == "cmod" and command == "tension":
        raise fail(
            "control.control", "'cmod' only for notched beams (tension has 'opening')", "cmod"
        )
    if control is not None and control.get("max_step") is not None:
        limit = control.get("max_displacement")
        if limit is not None and control["max_step"] > limit:
            raise fail(
                "control.max_step",
                f"an increment no larger than control.max_displacement = {limit!r} mm",
                control["max_step"],
            )


#: Keys of [size_effect] that only a study of notched beams (test = "bend") uses.
_BEND_ONLY = ("props", "span_to_depth", "notch_ratio", "g", "g_prime", "E")


def _test_defaults(
    command: str,
    data: Mapping[str, Any],
    values: dict[str, dict[str, Any]],
    fail: Callable[..., ConfigError],
) -> None:
    """Defaults that depend on the test: the sizes of a size-effect study, and the matrix of
    a beam (``material.G_f`` and ``material.f_t`` from the paper's property set unless
    given)."""
    props: int | None = None
    if command == "bend":
        props = values["beam"]["props"]
    se = values.get("size_effect")
    if command == "size-effect" and se is not None:
        raw = data.get("size_effect") or {}
        bend = se["test"] == "bend"
        if not bend:
            for key in _BEND_ONLY:  # a default value written back by the dump is fine
                if raw.get(key) is not None and se[key] != SCHEMA["size_effect"][key].default:
                    raise fail(f"size_effect.{key}", "a key of test = 'bend' only", raw[key])
        if se["sizes"] is None:
            se["sizes"] = PAPER_DEPTHS if bend else SIZE_EFFECT_SPECIMENS
        else:
            kind = float if bend else str
            wrong = [v for v in se["sizes"] if not isinstance(v, kind)]
            if wrong:
                what = "beam depths in mm" if bend else "paper specimen names"
                raise fail("size_effect.sizes", f"{what} for test = {se['test']!r}", wrong[0])
            if len(set(se["sizes"])) != len(se["sizes"]):
                raise fail("size_effect.sizes", "each size once", list(se["sizes"]))
        if (se["g"] is None) != (se["g_prime"] is None):
            missing = "g_prime" if se["g_prime"] is None else "g"
            raise fail(f"size_effect.{missing}", "g and g_prime together", None)
        if bend:
            props = se["props"]
    if props is not None and "material" in values:
        raw_m = data.get("material") or {}
        G_f, f_t = BEAM_PROPERTY_SETS[props]
        if raw_m.get("G_f") is None:
            values["material"]["G_f"] = G_f
        if raw_m.get("f_t") is None:
            values["material"]["f_t"] = f_t


def _resolve_paths(
    values: dict[str, dict[str, Any]],
    base: Path,
    out: str | os.PathLike[str] | None,
    name: str,
    fail: Callable[..., ConfigError],
) -> None:
    for section, key in (("specimen", "particles"), ("size_effect", "table")):
        if section in values and values[section].get(key) is not None:
            values[section][key] = str(base / Path(values[section][key]).expanduser())
    output = values["output"]
    if out is not None:
        output["dir"] = str(Path(out).expanduser().absolute())
        return
    given = output.get("dir")
    rel = Path(given).expanduser() if given is not None else Path("runs") / name  # ~: home
    target = (base / rel).resolve()
    root = base.resolve()
    if not target.is_relative_to(root):
        raise fail(
            "output.dir",
            f"a directory inside {root} (the TOML file's folder; no '..', absolute path or "
            "link leading out of it; pass --out to write elsewhere)",
            given,
        )
    output["dir"] = str(target)


def loads_config(
    text: str,
    *,
    base_dir: str | os.PathLike[str] | None = None,
    out: str | os.PathLike[str] | None = None,
    source: str = "<string>",
    name: str | None = None,
) -> RunConfig:
    """Parse and check a TOML string (see :func:`config_from_dict`)."""
    if not isinstance(text, str):
        raise ConfigError(None, "TOML text", shown(text), source)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(None, f"invalid TOML: {exc}", None, source) from None
    except RecursionError:
        raise ConfigError(None, "invalid TOML: nested too deeply", None, source) from None
    return config_from_dict(data, base_dir=base_dir, out=out, source=source, name=name)


def load_config(
    path: str | os.PathLike[str], *, out: str | os.PathLike[str] | None = None
) -> RunConfig:
    """Read and check a TOML run file. Relative paths in it are read from its folder, and
    ``output.dir`` (default ``runs/<file name>``) must stay inside that folder unless ``out``
    overrides it.

    Only a regular file of at most :data:`MAX_BYTES` (1 MiB) is read
    (:func:`partfrac.io.files.read_bytes`): a FIFO, a device or a larger file is refused at
    once. A UTF-8 byte order mark is skipped.

    Raises
    ------
    ConfigError
        The file is missing, not a regular file, too large, or not UTF-8 TOML, or a key is
        unknown, of the wrong type or out of range (naming the key, the expected and the
        received value).
    """
    from partfrac.errors import InputFileError
    from partfrac.io.files import read_bytes

    p = Path(path)
    try:
        raw = read_bytes(p, max_bytes=MAX_BYTES, what="run file")
    except FileNotFoundError:
        raise ConfigError(None, "no such run file", None, str(p)) from None
    except IsADirectoryError:
        raise ConfigError(None, "expected a TOML run file, got a directory", None, str(p)) from None
    except InputFileError as exc:  # not a regular file, or too large
        raise ConfigError(None, str(exc).removeprefix(f"{p}: "), None, str(p)) from None
    except OSError as exc:
        raise ConfigError(None, f"cannot be read ({exc.strerror})", None, str(p)) from None
    try:
        text = raw.decode("utf-8-sig")  # a byte order mark is skipped
    except UnicodeDecodeError as exc:
        raise ConfigError(None, f"expected UTF-8 TOML text ({exc.reason})", None, str(p)) from None
    return loads_config(text, base_dir=p.parent, out=out, source=str(p), name=p.stem)
