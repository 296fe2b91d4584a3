"""Tests of pgamr_jax.config: presets, round trip, ``--set`` overrides and error messages.

Why: the config is the only user-facing input; every preset must load, the resolved TOML must
reload to the same Config, and every mistake must surface as a one-line ConfigError naming the
dotted key, never as another exception from deep inside the solver.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import tomllib
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pgamr_jax.config import (
    DEFAULT_PRESET,
    SCENES,
    Config,
    ConfigError,
    GridConfig,
    RefinementConfig,
    SceneConfig,
    config_from_dict,
    config_to_toml,
    dumps_toml,
    list_presets,
    load_config,
)

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
PRESETS = list_presets(CONFIGS)
EXPECTED_PRESETS = {
    "sod",
    "lax",
    "123",
    "leblanc",
    "toro3",
    "toro4",
    "toro5",
    "shu_osher",
    "riemann2d",
    "entropy_wave",
    "isentropic_vortex",
    "sedov_planar",
    "sedov_cylindrical",
    "sedov_spherical",
    "sedov_2d",
}


def _raw(name: str) -> dict[str, Any]:
    """The raw TOML dict of a preset."""
    return tomllib.loads((CONFIGS / f"{name}.toml").read_text(encoding="utf-8"))


def _write(path: Path, data: dict[str, Any]) -> Path:
    path.write_text(dumps_toml(data), encoding="utf-8")
    return path


def _assert_one_line(err: ConfigError) -> str:
    msg = str(err)
    assert msg and "\n" not in msg and len(msg.splitlines()) == 1, repr(msg)
    return msg


# ------------------------------------------------------------------------------------------
# presets and round trip
# ------------------------------------------------------------------------------------------


def test_expected_presets_exist() -> None:
    assert EXPECTED_PRESETS <= set(PRESETS)
    for name in PRESETS:
        first = (CONFIGS / f"{name}.toml").read_text(encoding="utf-8").splitlines()[0]
        assert first.startswith("# "), f"{name}.toml lacks a comment header"


@pytest.mark.parametrize("name", PRESETS)
def test_preset_loads(name: str) -> None:
    cfg = load_config(name, presets_dir=CONFIGS)
    assert isinstance(cfg, Config)
    assert cfg.source == name
    assert cfg.precision.x64 is True  # presets verify in float64
    hash(cfg)


@pytest.mark.parametrize("name", PRESETS)
def test_round_trip(name: str, tmp_path: Path) -> None:
    cfg = load_config(name, presets_dir=CONFIGS)
    text = config_to_toml(cfg)
    path = tmp_path / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    again = load_config(path)
    assert again == cfg
    assert again.source == str(path)
    assert config_to_toml(again).splitlines()[1:] == text.splitlines()[1:]


def test_round_trip_with_optional_tables(tmp_path: Path) -> None:
    cfg = load_config(
        "sod",
        ["output.dir='out/sod'", "output.every=0.05", "refinement.ratio=2", "refinement.extent=[0.2, 0.8]"],
        presets_dir=CONFIGS,
    )
    assert cfg.refinement == RefinementConfig(ratio=2, extent=(0.2, 0.8))
    path = tmp_path / "x.toml"
    path.write_text(config_to_toml(cfg), encoding="utf-8")
    assert load_config(path) == cfg


def test_sod_values() -> None:
    cfg = load_config("sod", presets_dir=CONFIGS)
    assert cfg.scene.name == "riemann"
    assert dict(cfg.scene.params["left"]) == {"rho": 1.0, "u": 0.0, "p": 1.0}
    assert dict(cfg.scene.params["right"]) == {"rho": 0.125, "u": 0.0, "p": 0.1}
    assert cfg.scene.params["x0"] == 0.5
    assert cfg.physics.gamma == 1.4
    assert cfg.grid == GridConfig("cartesian1d", (400,), (0.0,), (1.0,))
    assert cfg.time.t_end == 0.2


def test_leblanc_values() -> None:
    cfg = load_config("leblanc", presets_dir=CONFIGS)
    gamma = cfg.physics.gamma
    assert gamma == 5.0 / 3.0
    assert math.isclose(cfg.scene.params["left"]["p"], (gamma - 1) * 1.0 * 0.1, rel_tol=1e-15)
    assert math.isclose(cfg.scene.params["right"]["p"], (gamma - 1) * 1e-3 * 1e-7, rel_tol=1e-15)
    assert cfg.grid.lo == (0.0,) and cfg.grid.hi == (9.0,)
    assert cfg.scene.params["x0"] == 3.0 and cfg.time.t_end == 6.0


def test_riemann2d_defaults_are_lax_liu_3() -> None:
    cfg = load_config("riemann2d", presets_dir=CONFIGS)
    raw = _raw("riemann2d")
    del raw["scene"]
    raw["scene"] = {"name": "riemann2d"}
    assert config_from_dict(raw).scene == cfg.scene
    assert cfg.scene.params["sw"] == {"rho": 0.138, "u": 1.206, "v": 1.206, "p": 0.029}
    assert cfg.scene.params["split"] == (0.8, 0.8)


def test_default_preset(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("PGAMR_CONFIGS", raising=False)
    cfg = load_config()
    assert cfg.source == DEFAULT_PRESET
    assert cfg == load_config(DEFAULT_PRESET, presets_dir=CONFIGS)


def test_env_presets_dir(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    raw = _raw("sod")
    raw["time"]["t_end"] = 0.05
    _write(tmp_path / "mine.toml", raw)
    monkeypatch.setenv("PGAMR_CONFIGS", str(tmp_path))
    assert list_presets() == ["mine"]
    assert load_config("mine").time.t_end == 0.05


def test_scene_grid_defaults() -> None:
    raw = _raw("sod")
    raw["grid"] = {"n": [100]}
    cfg = config_from_dict(raw)
    assert cfg.grid == GridConfig("cartesian1d", (100,), (0.0,), (1.0,))
    raw = {"scene": {"name": "noh"}, "grid": {"n": [64]}, "time": {"t_end": 0.6, "cfl": 0.3}}
    cfg = config_from_dict(raw)
    assert (cfg.grid.geometry, cfg.grid.r_max, cfg.grid.k) == ("radial1d", 1.0, 2)


def test_polar_grid() -> None:
    raw = {
        "scene": {"name": "noh"},
        "grid": {"geometry": "polar2d", "n": [64], "r_max": 1, "n_theta": 128},
        "time": {"t_end": 0.6, "dt": 1e-3},
    }
    cfg = config_from_dict(raw)
    assert cfg.grid.r_max == 1.0 and isinstance(cfg.grid.r_max, float)
    assert cfg.grid.n_theta == 128 and cfg.grid.k is None and cfg.grid.ndim == 2


def test_direct_construction_normalises() -> None:
    grid = GridConfig("cartesian2d", [8, 16], [0, 0], [1, 2])  # type: ignore[arg-type]
    assert grid.n == (8, 16) and grid.lo == (0.0, 0.0) and grid.hi == (1.0, 2.0)
    assert isinstance(grid.lo[0], float)
    scene = SceneConfig("noh", {})
    assert dict(scene.params) == {"rho0": 1.0, "u0": 1.0, "p0": 1e-6}
    with pytest.raises(dataclasses.FrozenInstanceError):
        scene.name = "riemann"  # type: ignore[misc]


def test_scene_registry_is_documented() -> None:
    for name, schema in SCENES.items():
        assert schema.name == name and schema.description and "\n" not in schema.description
        for spec in schema.params.values():
            assert spec.doc and "\n" not in spec.doc
    # the scenes the contracts name are there; a new scene file adds to them without editing this test
    assert {"riemann", "shu_osher", "riemann2d", "entropy_wave", "isentropic_vortex", "noh", "sedov"} <= set(SCENES)


# ------------------------------------------------------------------------------------------
# overrides
# ------------------------------------------------------------------------------------------


def test_overrides() -> None:
    cfg = load_config(
        "sod",
        ["grid.n=[800]", "time.t_end=0.1", "scene.left.rho=2.0", "output.dir=out/run1", "numerics.rk=rk4"],
        presets_dir=CONFIGS,
    )
    assert cfg.grid.n == (800,)
    assert cfg.time.t_end == 0.1
    assert cfg.scene.params["left"]["rho"] == 2.0
    assert cfg.output.dir == "out/run1"
    assert cfg.numerics.rk == "rk4"


def test_override_int_for_float_and_bare_scene_name() -> None:
    cfg = load_config("lax", ["physics.gamma=2", "scene.name=riemann"], presets_dir=CONFIGS)
    assert cfg.physics.gamma == 2.0 and isinstance(cfg.physics.gamma, float)
    assert cfg.scene.name == "riemann"


def test_override_creates_tables_and_dt() -> None:
    raw = _raw("sod")
    del raw["time"]["cfl"]
    cfg = config_from_dict(raw | {"time": {"t_end": 0.2, "dt": 1e-4}})
    assert cfg.time.dt == 1e-4 and cfg.time.cfl is None
    cfg = load_config("sod", ["output.every=0.01"], presets_dir=CONFIGS)
    assert cfg.output.every == 0.01


def test_a_block_override_switches_an_adaptive_preset_to_the_static_block_and_back() -> None:
    """`extent` and `window` are alternatives: a `--set` of one removes the other from the preset, so that
    `noh_paper_cold --set 'refinement.extent=[0.22]'` is the static block; setting both is refused."""
    adaptive = load_config("noh_paper_cold", presets_dir=CONFIGS)
    assert adaptive.refinement.window == 0.3 and adaptive.refinement.extent == ()
    static = load_config("noh_paper_cold", ["refinement.extent=[0.22]"], presets_dir=CONFIGS)
    assert static.refinement.window is None and static.refinement.extent == (0.22,)
    back = load_config("noh_paper", ["refinement.window=0.3"], presets_dir=CONFIGS)
    assert back.refinement.window == 0.3 and back.refinement.extent == ()
    with pytest.raises(ConfigError, match="refinement: give exactly one of 'extent' and 'window'"):
        load_config("noh_paper", ["refinement.window=0.3", "refinement.extent=[0.4]"], presets_dir=CONFIGS)


def test_with_overrides_switches_a_resolved_window_to_the_static_block() -> None:
    """A loaded adaptive config holds its window's resolved keys (threshold, every, buffer): a block override on
    it removes them with the window, so `Config.with_overrides` gives what the same override at load time gives."""
    adaptive = load_config("noh_paper_cold", presets_dir=CONFIGS)
    assert adaptive.refinement.threshold is not None
    static = adaptive.with_overrides("refinement.extent=[0.22]")
    assert (
        static.refinement == load_config("noh_paper_cold", ["refinement.extent=[0.22]"], presets_dir=CONFIGS).refinement
    )
    assert static.refinement.threshold is None and static.refinement.every is None
    again = static.with_overrides("refinement.window=0.3")
    assert again.refinement == adaptive.refinement


@pytest.mark.parametrize(
    ("window", "message"),
    [
        ("0.31", "refinement.window: 0.31 is not a whole number of coarse cells (15.5 of width 0.02)"),
        ("1.5", "refinement.window: 1.5 is wider than axis 0 (75 coarse cells, the grid has 50)"),
        ("1e-12", "refinement.window: 1e-12 is narrower than one coarse cell (width 0.02)"),
    ],
)
def test_a_window_off_the_coarse_faces_or_wider_than_the_axis_is_refused_by_name(window, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        load_config("noh_paper_cold", [f"refinement.window={window}"], presets_dir=CONFIGS)


# ------------------------------------------------------------------------------------------
# errors
# ------------------------------------------------------------------------------------------

Mutate = Callable[[dict[str, Any]], None]


def _add_dt(raw: dict[str, Any]) -> None:
    raw["time"]["dt"] = 0.001


def test_set_dt_switches_from_cfl() -> None:
    """--set time.dt on a cfl preset replaces cfl (the two are exclusive), and vice versa."""
    cfg = load_config("sod", ["time.dt=0.001"], presets_dir=CONFIGS)
    assert cfg.time.dt == 0.001 and cfg.time.cfl is None
    back = load_config("sod", ["time.dt=0.001", "time.t_end=0.1"], presets_dir=CONFIGS)
    assert back.time.t_end == 0.1


def _drop_cfl(raw: dict[str, Any]) -> None:
    del raw["time"]["cfl"]


def _polar_odd_theta(raw: dict[str, Any]) -> None:
    raw["scene"] = {"name": "noh"}
    raw["grid"] = {"geometry": "polar2d", "n": [64], "r_max": 1.0, "n_theta": 63}


def _riemann2d_on_1d(raw: dict[str, Any]) -> None:
    raw["scene"] = {"name": "riemann2d"}


def _drop_p(raw: dict[str, Any]) -> None:
    del raw["scene"]["left"]["p"]


def _lo_on_polar(raw: dict[str, Any]) -> None:
    raw["scene"] = {"name": "noh"}
    raw["grid"]["geometry"] = "polar2d"
    raw["grid"]["n_theta"] = 64


def _entropy_amplitude(raw: dict[str, Any]) -> None:
    raw.update(_raw("entropy_wave"))
    raw["scene"]["amplitude"] = 1.5


ERROR_CASES: list[tuple[str, Mutate | None, list[str], str]] = [
    # (id, mutation of the sod raw dict, overrides, expected dotted key in the message)
    ("unknown-top-level-table", None, ["solver.cfl=0.4"], "'solver'"),
    ("unknown-key-in-table", None, ["viscosity.cq=1.0"], "'viscosity.cq'"),
    ("unknown-scene-param", None, ["scene.left.rhoo=1.0"], "'scene.left.rhoo'"),
    ("unknown-scene-top-param", None, ["scene.y0=1.0"], "'scene.y0'"),
    ("unknown-scene-name", None, ["scene.name=foo"], "scene.name:"),
    ("str-for-float", None, ["physics.gamma='abc'"], "physics.gamma:"),
    ("float-for-int", None, ["grid.n=[400.0]"], "grid.n:"),
    ("bool-for-float", None, ["time.t_end=true"], "time.t_end:"),
    ("str-for-list", None, ["grid.n='abc'"], "grid.n:"),
    ("table-not-table", None, ["physics=3"], "physics:"),
    ("rho-zero", None, ["scene.left.rho=0.0"], "scene.left.rho:"),
    ("rho-negative", None, ["scene.left.rho=-1.0"], "scene.left.rho:"),
    ("p-negative", None, ["scene.right.p=-0.1"], "scene.right.p:"),
    ("state-missing-key", _drop_p, [], "scene.left.p: missing"),
    ("gamma-one", None, ["physics.gamma=1.0"], "physics.gamma:"),
    ("n-below-8", None, ["grid.n=[4]"], "grid.n:"),
    ("n-wrong-length", None, ["grid.n=[400, 400]"], "grid.n:"),
    ("hi-not-above-lo", None, ["grid.hi=[0.0]"], "grid.hi:"),
    ("odd-n-theta", _polar_odd_theta, [], "grid.n_theta:"),
    ("lo-refused-for-polar", _lo_on_polar, [], "grid.lo:"),
    ("both-cfl-and-dt", _add_dt, [], "time:"),
    ("both-cfl-and-dt-set", None, ["time.dt=0.001", "time.cfl=0.3"], "time:"),
    ("neither-cfl-nor-dt", _drop_cfl, [], "time:"),
    ("cfl-ge-1", None, ["time.cfl=1.0"], "time.cfl:"),
    ("t-end-zero", None, ["time.t_end=0.0"], "time.t_end:"),
    ("t-end-missing", None, ["time={cfl=0.4}"], "time.t_end: missing"),
    ("x0-outside", None, ["scene.x0=1.5"], "scene.x0:"),
    ("x0-on-boundary", None, ["scene.x0=1.0"], "scene.x0:"),
    ("geometry-scene-mismatch", _riemann2d_on_1d, [], "grid.geometry: scene 'riemann2d' needs cartesian2d"),
    ("entropy-amplitude", _entropy_amplitude, [], "scene.amplitude:"),
    ("bad-rk", None, ["numerics.rk=rk3"], "numerics.rk:"),
    ("negative-viscosity", None, ["viscosity.c_q=-1"], "viscosity.c_q:"),
    ("infinite-float", None, ["physics.gamma=inf"], "physics.gamma:"),
    ("malformed-set-no-equals", None, ["abc"], "--set 'abc': expected KEY=VALUE"),
    ("malformed-set-empty-key", None, ["=3"], "--set '=3'"),
    ("malformed-set-empty-part", None, ["grid..n=3"], "--set 'grid..n=3'"),
    ("set-through-non-table", None, ["grid.n.x=3"], "'grid.n' is not a table"),
]


@pytest.mark.parametrize(("mutate", "overrides", "key"), [c[1:] for c in ERROR_CASES], ids=[c[0] for c in ERROR_CASES])
def test_error_messages(tmp_path: Path, mutate: Mutate | None, overrides: list[str], key: str) -> None:
    raw = _raw("sod")
    if mutate is not None:
        mutate(raw)
    path = _write(tmp_path / "case.toml", raw)
    with pytest.raises(ConfigError) as info:
        load_config(path, overrides)
    msg = _assert_one_line(info.value)
    assert key in msg


def test_toml_syntax_error(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text('[scene]\nname = "riemann"\nx0 = = 0.5\n', encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    msg = _assert_one_line(info.value)
    assert str(path) in msg and "TOML syntax error" in msg and "line 3" in msg


def test_missing_file() -> None:
    with pytest.raises(ConfigError) as info:
        load_config("no_such_preset_xyz", presets_dir=CONFIGS)
    msg = _assert_one_line(info.value)
    assert "config 'no_such_preset_xyz': no such file or preset" in msg and "sod" in msg
    with pytest.raises(ConfigError, match="no such file"):
        load_config("does/not/exist.toml", presets_dir=CONFIGS)


def test_unreadable_path(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as info:
        load_config(tmp_path)  # a directory
    assert str(tmp_path) in _assert_one_line(info.value)


def test_messages_escape_control_characters() -> None:
    raw = _raw("sod")
    raw["grid"]["bad\nkey"] = 1
    with pytest.raises(ConfigError) as info:
        config_from_dict(raw)
    assert "grid.bad\\nkey" in _assert_one_line(info.value)


# ------------------------------------------------------------------------------------------
# property test: arbitrary TOML merged over sod gives a Config or a one-line ConfigError
# ------------------------------------------------------------------------------------------

TABLE_KEYS: dict[str, list[str]] = {
    "scene": [
        "name",
        "rho",
        "u",
        "v",
        "p",
        *sorted({k for schema in SCENES.values() for k in schema.params}),
    ],
    "physics": ["gamma"],
    "grid": ["geometry", "n", "lo", "hi", "r_max", "n_theta", "k"],
    "time": ["t_end", "cfl", "dt"],
    "numerics": ["rk", "kernel", "limiter"],
    "viscosity": ["c_q", "c_l", "g1", "g2", "c_4"],
    "output": ["dir", "every"],
    "precision": ["x64"],
    "refinement": ["ratio", "extent"],
}
REAL_KEYS = sorted({key for table_keys in TABLE_KEYS.values() for key in table_keys} | set(TABLE_KEYS))
BOGUS_KEYS = ["foo", "", "a.b", "rhoo", "x 0", "ü", "\n", "[x]", '"q"']
REAL_STRINGS = [*SCENES, "cartesian1d", "cartesian2d", "polar2d", "radial1d", "rk2", "rk4", "mp4", "none", "bounded"]

keys = st.sampled_from(REAL_KEYS) | st.sampled_from(BOGUS_KEYS) | st.text(max_size=4)
scalars = st.one_of(
    st.integers(min_value=-20, max_value=1000),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(),
    st.floats(min_value=-2.0, max_value=2.0),
    st.booleans(),
    st.sampled_from(REAL_STRINGS),
    st.text(max_size=6),
)
values = st.recursive(
    scalars,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(keys, inner, max_size=3),
    max_leaves=8,
)


def _table_patch(table: str) -> st.SearchStrategy[dict[str, Any]]:
    """Random entries for ``table``, keys mostly its own real ones."""
    own = st.sampled_from(TABLE_KEYS[table])
    return st.dictionaries(own | own | own | keys, values, max_size=3)


table_patches = st.sampled_from(list(TABLE_KEYS)).flatmap(lambda t: st.tuples(st.just(t), _table_patch(t)))
patches = st.one_of(
    st.lists(table_patches, min_size=1, max_size=3).map(dict),
    st.lists(table_patches, max_size=2).map(dict),
    st.dictionaries(keys, values, max_size=2),
)


def _merge(base: dict[str, Any], patch: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in patch.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


@pytest.fixture(scope="module")
def prop_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("prop")


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(patch=patches)
def test_random_configs_fail_cleanly(prop_dir: Path, patch: dict[str, Any]) -> None:
    raw = _merge(_raw("sod"), patch)
    text = dumps_toml(raw)
    path = prop_dir / "random.toml"
    path.write_text(text, encoding="utf-8")
    try:
        cfg = load_config(path)
    except ConfigError as err:
        _assert_one_line(err)
        return
    again = prop_dir / "again.toml"
    again.write_text(config_to_toml(cfg), encoding="utf-8")
    assert load_config(again) == cfg
