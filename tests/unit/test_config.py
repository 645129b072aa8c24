"""Run files: defaults, every kind of bad value named by its dotted key, the dump round trip,
output paths kept inside the file's folder, and property tests over the loader."""

from __future__ import annotations

import math
import os
import string
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from partfrac.config import (
    COMMANDS,
    SCHEMA,
    ConfigError,
    RunConfig,
    config_from_dict,
    load_config,
    loads_config,
)

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_defaults_of_an_empty_file(tmp_path: Path) -> None:
    cfg = loads_config("", base_dir=tmp_path, name="case")
    assert cfg.command == "tension"
    assert cfg["specimen"]["name"] == "1A" and cfg["specimen"]["seed"] == 0
    assert cfg["material"]["G_f"] == 0.024 and cfg["material"]["E_a"] is None
    assert cfg["control"]["stop_fraction"] == 0.1 and cfg["control"]["tol"] == 1e-10
    assert cfg["output"]["vtk"] is True and cfg["output"]["history"] is True
    assert cfg["output"]["vtk_steps"] == 20
    assert cfg.out_dir == (tmp_path / "runs" / "case").resolve()
    assert set(cfg.values) == set(COMMANDS["tension"])


def test_the_examples_load(tmp_path: Path) -> None:
    tension = load_config(EXAMPLES / "tension_1A.toml")
    assert tension.command == "tension" and tension["specimen"]["name"] == "1A"
    assert tension.out_dir == (EXAMPLES / "runs" / "tension_1A").resolve()
    size = load_config(EXAMPLES / "size_effect.toml")
    assert size.command == "size-effect"
    assert size["size_effect"]["sizes"] == ("1A", "2A")


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (
            "[material]\nG_f = -1",
            r"material\.G_f: expected a positive finite number in N/mm, got -1",
        ),
        ("[material]\nG_f = true", r"material\.G_f: expected .*, got true"),
        ('[material]\nG_f = "0.024"', r'material\.G_f: expected .*, got "0.024"'),
        ("[material]\nG_f = nan", r"material\.G_f: expected a positive finite number"),
        (
            "[material]\nGf = 0.02",
            r"material\.Gf: expected a key of \[material\].*did you mean 'G_f'",
        ),
        ("[material]\nbeta = 1.0", r"material\.beta: expected a number > 1"),
        ("[material]\ngamma = 1.5", r"material\.gamma: expected a number in \(0, 1\]"),
        ('[material]\nunloading = "elastic"', r"material\.unloading: expected one of 'parallel'"),
        (
            "[control]\nstop_fraction = 1.0",
            r"control\.stop_fraction: expected a fraction in \(0, 1\)",
        ),
        ("[control]\nstop_fraction = 0", r"control\.stop_fraction: expected a fraction"),
        ("[control]\ntol = 0.5", r"control\.tol: expected a relative tolerance"),
        (
            "[control]\nmax_step = 2\nmax_displacement = 1",
            r"control\.max_step: expected an increment",
        ),
        ("[specimen]\nseed = -1", r"specimen\.seed: expected an integer in \[0, 2\*\*64\), got -1"),
        (
            "[specimen]\nseed = 1.5",
            r"specimen\.seed: expected an integer in \[0, 2\*\*64\), got 1.5",
        ),
        ('[specimen]\nname = "4A"', r"specimen\.name: expected one of 1A"),
        ("[specimen]\ndepth = 30", r"specimen\.depth: expected no size for a paper specimen"),
        ('[specimen]\nparticles = "p.csv"\nname = "1A"', r"specimen\.name: expected no paper name"),
        ("[specimen]\ndiameters = [12.0]\nfractions = [0.3]", r"specimen\.depth: expected the"),
        (
            "[specimen]\ndiameters = [12.0, 5.0]\nfractions = [0.3]\ndepth = 36\nlength = 96",
            r"specimen\.fractions: expected 2 values, one per diameter",
        ),
        (
            "[specimen]\ndiameters = [12.0, 5.0]\nfractions = [0.6, 0.5]\ndepth = 36\nlength = 96",
            r"specimen\.fractions: expected fractions summing to less than 1",
        ),
        ("[specimen]\ndiameters = [-1.0]\ncounts = [3]\ndepth = 1\nlength = 1", r"specimen\.diam"),
        ("[specimen]\ndepth = 0\nparticles = 'p.csv'", r"specimen\.depth: expected a positive"),
        ("[specimen]\nlength = -5\nparticles = 'p.csv'", r"specimen\.length: expected a positive"),
        ("[specimen]\nfractions = [0.1]", r"specimen\.fractions: expected only with diameters"),
        ("[output]\nvtk = 1", r"output\.vtk: expected true or false, got 1"),
        ("[output]\nvtk_steps = 0", r"output\.vtk_steps: expected a positive integer"),
        ("[output]\ndir = '../elsewhere'", r"output\.dir: expected a directory inside"),
        ("[output]\ndir = '/tmp'", r"output\.dir: expected a directory inside"),
        ("[run]\ncommand = 'bending'", r"run\.command: expected one of 'tension'"),
        ("[run]\ncomand = 'tension'", r"run\.comand: .*did you mean 'command'"),
        ("[materials]\nG_f = 1", r"materials: expected a known section .*did you mean 'material'"),
        ("material = 3", r"material: expected a table \[material\]"),
        ("[paper]\nquick = true", r"paper: expected a section that command 'tension' uses"),
        ("[run]\ncommand = 'elastic'\n[control]\ntol = 1e-9", r"control\.tol: expected a key that"),
        ("[run]\ncommand = 'paper'\n[paper]\nquick = 'yes'", r"paper\.quick: expected true or"),
        ("[run]\ncommand = 'size-effect'\n[size_effect]\nsizes = []", r"size_effect\.sizes"),
        ("[run]\ncommand = 'size-effect'\n[size_effect]\nseeds = [0, -2]", r"size_effect\.seeds"),
        ("[material\nG_f = 1", r"invalid TOML"),
        ("G_f = ", r"invalid TOML"),
    ],
)
def test_bad_values_name_the_key(tmp_path: Path, text: str, match: str) -> None:
    with pytest.raises(ConfigError, match=match) as info:
        loads_config(text, base_dir=tmp_path, source="case.toml")
    assert str(info.value).startswith("case.toml: ")
    assert isinstance(info.value, ValueError)


def test_error_attributes(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as info:
        loads_config("[material]\nf_t = -2.5", base_dir=tmp_path)
    err = info.value
    assert err.key == "material.f_t"
    assert err.received == "-2.5"
    assert "MPa" in err.expected


def test_missing_and_unreadable_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no such run file"):
        load_config(tmp_path / "none.toml")
    with pytest.raises(ConfigError, match="the run file is a folder, expected a regular file"):
        load_config(tmp_path)
    bad = tmp_path / "latin1.toml"
    bad.write_bytes(b"# caf\xe9\n")
    with pytest.raises(ConfigError, match="expected UTF-8 TOML"):
        load_config(bad)


def test_output_dir_is_relative_to_the_file_and_stays_inside(tmp_path: Path) -> None:
    case = tmp_path / "cases" / "a.toml"
    case.parent.mkdir()
    case.write_text("[output]\ndir = 'out/deeper'\n")
    assert load_config(case).out_dir == (case.parent / "out" / "deeper").resolve()
    case.write_text("[output]\ndir = 'out/../../escape'\n")
    with pytest.raises(ConfigError, match="output.dir: expected a directory inside"):
        load_config(case)
    # --out overrides, without the containment rule (the user chose it)
    assert load_config(case, out=tmp_path / "x").out_dir == tmp_path / "x"
    # an absolute path inside the folder is fine, one outside is not
    case.write_text(f"[output]\ndir = '{(case.parent / 'abs').as_posix()}'\n")
    assert load_config(case).out_dir == (case.parent / "abs").resolve()


@pytest.mark.skipif(not hasattr(os, "symlink"), reason="no symbolic links")
def test_a_link_cannot_lead_the_output_out(tmp_path: Path) -> None:
    case_dir = tmp_path / "cases"
    case_dir.mkdir()
    (tmp_path / "outside").mkdir()
    (case_dir / "link").symlink_to(tmp_path / "outside")
    case = case_dir / "a.toml"
    case.write_text("[output]\ndir = 'link/run'\n")
    with pytest.raises(ConfigError, match="output.dir"):
        load_config(case)


def test_input_paths_are_read_from_the_file_folder(tmp_path: Path) -> None:
    case = tmp_path / "a.toml"
    case.write_text("[specimen]\nparticles = 'data/p.csv'\n")
    cfg = load_config(case)
    assert cfg["specimen"]["particles"] == str(tmp_path / "data" / "p.csv")
    assert cfg["specimen"]["name"] is None


@pytest.mark.parametrize("command", list(COMMANDS))
def test_dump_round_trips(tmp_path: Path, command: str) -> None:
    cfg = loads_config(f"[run]\ncommand = '{command}'\n", base_dir=tmp_path)
    text = cfg.to_toml()
    again = loads_config(text, base_dir=tmp_path)
    assert again.to_dict() == cfg.to_dict()
    for section in COMMANDS[command]:
        assert f"[{section}]" in text
    # every key the command uses is shown, set or as a comment
    for section, keys in cfg.to_dict().items():
        for key in keys:
            assert f"{key} = " in text, (section, key)


def test_dump_writes_values_that_read_back_exactly(tmp_path: Path) -> None:
    text = (
        "[specimen]\nparticles = 'we\"ird\\\\ na\\u00efme.csv'\ndepth = 36.000000000000007\n"
        "[material]\nG_f = 0.1\nE_a = 1.2345678901234567e29\n"
        "[control]\ntol = 1.5e-11\nmax_step = 3e-6\n"
    )
    cfg = loads_config(text, base_dir=tmp_path)
    again = loads_config(cfg.to_toml(), base_dir=tmp_path)
    assert again.to_dict() == cfg.to_dict()
    assert again["specimen"]["depth"] == 36.000000000000007


def test_updated_checks_the_value(tmp_path: Path) -> None:
    cfg = loads_config("", base_dir=tmp_path)
    assert cfg.updated("output", vtk=False)["output"]["vtk"] is False
    with pytest.raises(ConfigError, match="output.vtk: expected true or false"):
        cfg.updated("output", vtk="no")


# ---------------------------------------------------------------------------- properties
_scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**20), max_value=10**20),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(alphabet=string.printable, max_size=12),
)
_values = st.one_of(_scalars, st.lists(_scalars, max_size=4))
_section_names = st.one_of(st.sampled_from(list(SCHEMA)), st.text(max_size=8))


@st.composite
def config_dicts(draw: st.DrawFn) -> dict:
    data: dict = {}
    for section in draw(st.lists(_section_names, max_size=5, unique=True)):
        known = list(SCHEMA.get(section, {})) + ["bogus", "G_f", "seed"]
        keys = draw(st.lists(st.one_of(st.sampled_from(known), st.text(max_size=6)), max_size=6))
        table = {k: draw(_values) for k in keys}
        if section == "run" and draw(st.booleans()):
            table["command"] = draw(st.sampled_from(list(COMMANDS)))
        data[section] = draw(st.one_of(st.just(table), _scalars)) if draw(st.booleans()) else table
    return data


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(config_dicts())
def test_any_mapping_is_a_config_or_a_config_error(data: dict) -> None:
    try:
        cfg = config_from_dict(data, base_dir=Path.cwd())
    except ConfigError as exc:
        assert str(exc)
        return
    assert isinstance(cfg, RunConfig)
    for section in cfg.values:
        for key, value in cfg[section].items():
            spec = SCHEMA[section][key]
            assert value is not None or spec.optional, (section, key)
            if isinstance(value, float):
                assert math.isfinite(value)


_toml_fragments = st.sampled_from(
    [
        "[run]\n",
        "[specimen]\n",
        "[material]\n",
        "[control]\n",
        "[output]\n",
        "[size_effect]\n",
        "command = 'size-effect'\n",
        "command = 'elastic'\n",
        "G_f = 0.03\n",
        "G_f = -1\n",
        "seed = 3\n",
        "name = '2A'\n",
        "sizes = ['1A', '2A']\n",
        "stop_fraction = 0.5\n",
        "stop_fraction = 2\n",
        "vtk = false\n",
        "dir = 'out'\n",
        "dir = '../x'\n",
        "x = [1, 2\n",
        "= 3\n",
        "[[material]]\n",
        "a.b = 1\n",
        '"" = 1\n',
    ]
)


@settings(max_examples=300, deadline=None)
@given(st.one_of(st.lists(_toml_fragments, max_size=8).map("".join), st.text(max_size=60)))
def test_any_text_is_a_config_or_a_config_error(text: str) -> None:
    try:
        cfg = loads_config(text, base_dir=Path.cwd())
    except ConfigError as exc:
        assert str(exc)
        return
    assert isinstance(cfg, RunConfig)
    assert loads_config(cfg.to_toml(), base_dir=Path.cwd()).to_dict() == cfg.to_dict()
