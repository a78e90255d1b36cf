"""Configuration: readable errors, ``extends:`` overlays, ``--set`` overrides, dx rescaling of
a plan, and the JSON schema (sphkit.config, sphkit.scheduler)."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from sphkit.config import ConfigError, load_config, run_config_model, validate_config
from sphkit.config.loading import apply_overrides, deep_merge, read_yaml
from sphkit.config.model import SLOTS
from sphkit.particles import FLUID

ROOT = Path(__file__).resolve().parents[1]
DAM_BREAK = ROOT / "configs" / "dam_break.yaml"


@pytest.fixture(scope="module")
def dam_break() -> dict:
    return read_yaml(DAM_BREAK)


def error_of(data: dict, overrides=()) -> str:
    with pytest.raises(ConfigError) as info:
        validate_config(apply_overrides(data, list(overrides)))
    return str(info.value)


def write(path: Path, text: str) -> Path:
    path.write_text(textwrap.dedent(text))
    return path


# --------------------------------------------------------------------------------------------
# errors name the key, the value and what is allowed


def test_the_shipped_config_is_valid(dam_break):
    cfg = validate_config(dam_break)
    assert cfg.case.kind == "dam_break_2d" and cfg.case.dx == 0.02
    assert cfg.kernel.h_factor == 1.3 and cfg.integrator.t_end == 1.0
    assert cfg.output.every == 0.02


def test_unknown_kind_single_kind_slot(dam_break):
    msg = error_of(dam_break, ["boundary.kind=dumy"])
    assert "boundary.kind" in msg and "dumy" in msg and "dummy" in msg


@pytest.mark.parametrize("slot,bad,allowed", [("kernel", "wendlnd", ["wendland_c2", "cubic_spline"]),
                                              ("eos", "taitt", ["tait", "linear"]),
                                              ("case", "dam", ["dam_break_2d", "hydrostatic_tank_2d"])])
def test_unknown_kind_multi_kind_slot(dam_break, slot, bad, allowed):
    msg = error_of(dam_break, [f"{slot}.kind={bad}"])
    assert f"{slot}.kind" in msg and bad in msg
    for kind in allowed:
        assert kind in msg


def test_misspelled_key(dam_break):
    msg = error_of(dam_break, ["kernel.h_fator=1.3"])
    assert "kernel.h_fator" in msg and "h_factor" in msg


@pytest.mark.parametrize("key,good", [("eos.gamm", "gamma"), ("case.colum", "column"),
                                      ("run.guard.density_tol", "density_tolerance"),
                                      ("output.evry", "every")])
def test_misspelled_key_other_sections(dam_break, key, good):
    msg = error_of(dam_break, [f"{key}=1"])
    assert key in msg and good in msg


def test_negative_dx(dam_break):
    msg = error_of(dam_break, ["case.dx=-1"])
    assert "case.dx" in msg and "-1" in msg and "greater than 0" in msg


def test_non_numeric_t_end(dam_break):
    msg = error_of(dam_break, ["integrator.t_end=soon"])
    assert "integrator.t_end" in msg and "soon" in msg and "number" in msg


def test_out_of_range_value_names_the_bound(dam_break):
    msg = error_of(dam_break, ["eos.gamma=20"])
    assert "eos.gamma" in msg and "20" in msg and "15" in msg


def test_missing_output_section(dam_break):
    data = dict(dam_break)
    del data["output"]
    msg = error_of(data)
    assert "output" in msg and "missing" in msg


def test_missing_required_slot(dam_break):
    data = dict(dam_break)
    del data["integrator"]
    msg = error_of(data)
    assert "integrator" in msg and "missing" in msg


def test_unknown_top_level_key(dam_break):
    msg = error_of(dam_break, ["kernal.h_factor=1.3"])
    assert "kernal" in msg and "kernel" in msg and "unknown key" in msg


def test_several_errors_are_all_reported(dam_break):
    msg = error_of(dam_break, ["case.dx=-1", "kernel.h_fator=1.3", "integrator.t_end=soon"])
    assert "3 errors" in msg
    assert "case.dx" in msg and "kernel.h_fator" in msg and "integrator.t_end" in msg


def test_errors_are_raised_by_load_config_before_anything_runs(tmp_path, monkeypatch):
    import sphkit.scheduler

    called = []
    monkeypatch.setattr(sphkit.scheduler, "build_plan", lambda *a: called.append(a))
    with pytest.raises(ConfigError, match="boundary.kind"):
        load_config(DAM_BREAK, ["boundary.kind=dumy"])
    assert not called


@pytest.mark.parametrize("override,key,value", [("boundary.layers=0", "boundary.layers", "0"),
                                                ("boundary.layers=many", "boundary.layers", "many"),
                                                ("eos.c0=fast", "eos.c0", "fast")])
def test_union_field_error_names_key_and_value(dam_break, override, key, value):
    msg = error_of(dam_break, [override])
    assert f"{key} = " in msg and value in msg
    assert f"{key}." not in msg


@pytest.mark.parametrize("override,expect", [
    ("integrator.t_end=.inf", "integrator.t_end = inf: inf and nan are not allowed: give a finite number"),
    ("output.every=.nan", "output.every = nan: inf and nan are not allowed"),
    ("case.column=[1.0, .inf]", "case.column[1] = inf: inf and nan"),
    ("case.column=[5.0, 2.0]", "case.column = [5.0, 2.0]: column [5.0, 2.0] m does not fit in tank [4.0, 3.0] m "
                               "(x: 5 > 4); allowed: column ≤ tank"),
    ("case.dx=0.3", "case.dx = 0.3: dx = 0.3 m is too coarse for column [1.0, 2.0] m"),
    ("kernel={kind: lucy, h_factor: 0.9}", "kernel.h_factor = 0.9: kernel 'lucy': the support radius"),
    ("boundary={kind: repulsive, r0: 3.0}", "boundary.r0 = 3.0: the repulsive force's cut-off"),
    ("eos.c0=5.0", "eos.c0 = 5.0: the sound speed does not exceed"),
    ("run.until={fill_fraction: 0.9}", "run.until.fill_fraction = 0.9: the scene has no cavity body"),
    ("integrator.kind=rk4", "integrator.kind = 'rk4': unknown kind; allowed kinds: 'predictor_corrector'"),
    ("case={dx: 0.02}", "case.kind: required key is missing (it selects the component); allowed kinds: "
                        "'dam_break_2d'"),
])
def test_errors_name_the_key_its_value_and_what_is_allowed(dam_break, override, expect):
    lines = error_of(dam_break, [override]).splitlines()
    assert len(lines) == 2 and lines[0] == "invalid configuration (1 error):", lines
    assert lines[1].startswith(f"  {expect}"), lines


def test_a_scene_lists_its_keys_as_written(dam_break):
    """The scene's bodies are the field ``bodies_`` in Python and ``bodies`` in YAML."""
    msg = error_of(dam_break, ["case={kind: scene, dx: 0.01, speed: 1, depth: 1, bodies: [], bodys: 1}"])
    assert "case.bodys = 1: unknown key 'bodys'; allowed keys: bodies, depth" in msg and "bodies_" not in msg


def test_output_every_longer_than_the_run_is_valid(dam_break):
    """Frame 0 and the frame at t_end are written whatever ``output.every`` is."""
    cfg = validate_config(apply_overrides(dam_break, ["output.every=100"]))
    assert cfg.output.every > cfg.integrator.t_end


# --------------------------------------------------------------------------------------------
# files: bad YAML, missing file, extends


def test_bad_yaml_file(tmp_path):
    path = write(tmp_path / "bad.yaml", "case: {kind: dam_break_2d, dx: [0.02\nkernel: :\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert "bad.yaml" in str(info.value) and "YAML" in str(info.value)


def test_top_level_must_be_a_mapping(tmp_path):
    path = write(tmp_path / "list.yaml", "- 1\n- 2\n")
    with pytest.raises(ConfigError, match="mapping"):
        read_yaml(path)


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError) as info:
        load_config(tmp_path / "nope.yaml")
    assert "nope.yaml" in str(info.value) and "not found" in str(info.value)


def test_missing_extends_base(tmp_path):
    path = write(tmp_path / "child.yaml", "extends: gone.yaml\n")
    with pytest.raises(ConfigError, match="gone.yaml"):
        read_yaml(path)


def test_extends_overlay(tmp_path):
    base = yaml.safe_load(DAM_BREAK.read_text())
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    write(tmp_path / "child.yaml", """\
        extends: base.yaml
        name: child
        kernel: {h_factor: 1.6}
        integrator: {t_end: 0.5}
    """)
    data = read_yaml(tmp_path / "child.yaml")
    assert "extends" not in data
    assert data["kernel"] == {"kind": "wendland_c2", "h_factor": 1.6}
    assert data["integrator"] == {**base["integrator"], "t_end": 0.5}
    for key in ("case", "corrector", "boundary", "eos", "viscosity", "output"):
        assert data[key] == base[key]
    assert data["name"] == "child"
    cfg = load_config(tmp_path / "child.yaml")
    assert cfg.kernel.h_factor == 1.6 and cfg.kernel.kind == "wendland_c2"
    assert cfg.integrator.t_end == 0.5 and cfg.integrator.cfl == 0.25
    assert cfg.case.column == (1.0, 2.0) and cfg.output.path == "out/dam_break.nc"
    # --set applies on top of the overlay
    assert load_config(tmp_path / "child.yaml", ["kernel.h_factor=1.2"]).kernel.h_factor == 1.2


def test_extends_changed_kind_replaces_the_section(tmp_path):
    base = yaml.safe_load(DAM_BREAK.read_text())
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    (tmp_path / "sub").mkdir()
    write(tmp_path / "sub" / "child.yaml", """\
        extends: ../base.yaml
        case: {kind: hydrostatic_tank_2d, dx: 0.05, depth: 0.8, tank: [2.0, 1.2]}
        kernel: {kind: cubic_spline}
    """)
    data = read_yaml(tmp_path / "sub" / "child.yaml")
    # no key of the base's dam-break case (column) leaks into the tank case
    assert data["case"] == {"kind": "hydrostatic_tank_2d", "dx": 0.05, "depth": 0.8, "tank": [2.0, 1.2]}
    assert data["kernel"] == {"kind": "cubic_spline"}
    cfg = validate_config(data)
    assert cfg.case.kind == "hydrostatic_tank_2d" and cfg.case.depth == 0.8
    assert cfg.kernel.kind == "cubic_spline" and cfg.kernel.h_factor == 1.3  # the default
    assert cfg.eos == validate_config(base).eos


def test_extends_chain_and_list(tmp_path):
    write(tmp_path / "a.yaml", "kernel: {kind: wendland_c2, h_factor: 1.1}\nname: a\n")
    write(tmp_path / "b.yaml", "extends: a.yaml\nkernel: {h_factor: 1.2}\neos: {gamma: 7}\n")
    write(tmp_path / "c.yaml", "extends: b.yaml\neos: {rho0: 999}\n")
    data = read_yaml(tmp_path / "c.yaml")
    assert data == {"kernel": {"kind": "wendland_c2", "h_factor": 1.2}, "name": "a",
                    "eos": {"gamma": 7, "rho0": 999}}
    # a list of bases merges left to right; a diamond (two bases sharing one) is no cycle
    write(tmp_path / "d.yaml", "extends: [a.yaml, b.yaml]\n")
    assert read_yaml(tmp_path / "d.yaml")["kernel"]["h_factor"] == 1.2


@pytest.mark.parametrize("files", [
    {"a.yaml": "extends: a.yaml\n"},
    {"a.yaml": "extends: b.yaml\n", "b.yaml": "extends: a.yaml\n"},
    {"a.yaml": "extends: b.yaml\n", "b.yaml": "extends: c.yaml\n", "c.yaml": "extends: [a.yaml]\n"},
])
def test_extends_cycle(tmp_path, files):
    for name, text in files.items():
        write(tmp_path / name, text)
    with pytest.raises(ConfigError, match="cycle"):
        read_yaml(tmp_path / "a.yaml")


def test_deep_merge_does_not_mutate_inputs():
    base = {"kernel": {"kind": "wendland_c2", "h_factor": 1.3}, "x": [1, 2]}
    over = {"kernel": {"h_factor": 2.0}, "x": [3]}
    out = deep_merge(base, over)
    assert out == {"kernel": {"kind": "wendland_c2", "h_factor": 2.0}, "x": [3]}
    assert base == {"kernel": {"kind": "wendland_c2", "h_factor": 1.3}, "x": [1, 2]}
    out["kernel"]["h_factor"] = 5
    assert over["kernel"]["h_factor"] == 2.0


# --------------------------------------------------------------------------------------------
# --set parsing


def test_set_parses_yaml_scalars_and_flow_values(dam_break):
    data = apply_overrides(dam_break, ["case.column=[0.5, 1.0]", "run.threads=2", "run.progress=false",
                                       "boundary.clamp=true", "name=null", "output.path=out/x.nc",
                                       "eos.c0=auto", "case.dx=1e-2"])
    assert data["case"]["column"] == [0.5, 1.0]
    assert data["run"] == {"threads": 2, "progress": False}
    assert type(data["run"]["threads"]) is int
    assert data["boundary"]["clamp"] is True
    assert data["name"] is None
    assert data["output"]["path"] == "out/x.nc"
    assert data["eos"]["c0"] == "auto"
    assert dam_break["case"]["column"] == [1.0, 2.0], "apply_overrides mutated its input"
    cfg = validate_config(data)
    assert cfg.case.column == (0.5, 1.0)
    assert cfg.run.threads == 2 and cfg.run.progress is False
    assert cfg.boundary.clamp is True and cfg.name is None
    assert cfg.case.dx == 0.01


@pytest.mark.parametrize("raw,value", [("true", True), ("false", False), ("True", True), ("off", False),
                                       ("3", 3), ("3.5", 3.5), ("'3'", "3"), ("{a: 1}", {"a": 1}),
                                       ("a=b", "a=b")])
def test_set_value_parsing(raw, value):
    assert apply_overrides({}, [f"x.y={raw}"]) == {"x": {"y": value}}


def test_set_errors():
    with pytest.raises(ConfigError, match="dotted.key=value"):
        apply_overrides({}, ["kernel.h_factor"])
    with pytest.raises(ConfigError, match="not valid YAML"):
        apply_overrides({}, ["case.column=[1, 2"])
    with pytest.raises(ConfigError, match="not a mapping"):
        apply_overrides({"name": "x"}, ["name.sub=1"])


def test_set_creates_missing_sections():
    assert apply_overrides({}, ["run.guard.density_tolerance=0.1"]) == {"run": {"guard": {"density_tolerance": 0.1}}}


# --------------------------------------------------------------------------------------------
# dx rescaling


def _plan(data, dx):
    from sphkit.scheduler import build_plan

    return build_plan(validate_config(apply_overrides(data, [f"case.dx={dx}"])))


def _lattice_spacing(pos: np.ndarray, sample: int = 300) -> float:
    """Nearest-neighbour distance of a point set (brute force for a sample of points)."""
    rng = np.random.default_rng(0)
    idx = rng.choice(pos.shape[1], size=min(sample, pos.shape[1]), replace=False)
    d2 = (pos[0, idx, None] - pos[0, None, :]) ** 2 + (pos[1, idx, None] - pos[1, None, :]) ** 2
    d2[np.arange(idx.size), idx] = np.inf
    nn = np.sqrt(d2.min(axis=1))
    assert nn.max() - nn.min() <= 1e-9 * nn.max(), "not a uniform lattice"
    return float(nn.min())


def test_dx_rescales_the_whole_plan(dam_break):
    from sphkit.scheduler import initial_particles

    coarse, fine = _plan(dam_break, 0.02), _plan(dam_break, 0.01)
    sc, sf = coarse.scales, fine.scales
    assert (sc.dx, sf.dx) == (0.02, 0.01)
    assert sc.mass / sf.mass == pytest.approx(4.0, rel=1e-12)
    assert sc.mass == pytest.approx(1000.0 * 0.02**2, rel=1e-12)
    assert sc.h / sf.h == pytest.approx(2.0, rel=1e-12)
    assert sc.h == pytest.approx(1.3 * 0.02, rel=1e-12)
    assert sc.support_radius / sf.support_radius == pytest.approx(2.0, rel=1e-12)
    assert sc.dt0 / sf.dt0 == pytest.approx(2.0, rel=1e-9)
    assert sc.c0 == sf.c0  # set by the case's speed, not by dx
    nfc, nff = coarse.geometry.fluid.shape[1], fine.geometry.fluid.shape[1]
    assert nff / nfc == pytest.approx(4.0, rel=1e-12)
    assert nfc == round(1.0 / 0.02) * round(2.0 / 0.02)
    # the fluid lattice spacing is dx, and the fluid block fills the column
    for plan, dx in ((coarse, 0.02), (fine, 0.01)):
        fl = plan.geometry.fluid
        assert _lattice_spacing(fl) == pytest.approx(dx, rel=1e-9)
        assert fl[0].min() == pytest.approx(dx / 2) and fl[0].max() == pytest.approx(1.0 - dx / 2)
        assert fl[1].min() == pytest.approx(dx / 2) and fl[1].max() == pytest.approx(2.0 - dx / 2)
        pa = initial_particles(plan)
        assert pa.n == fl.shape[1] + plan.geometry.walls.shape[1]
        np.testing.assert_allclose(pa.mass, 1000.0 * dx**2, rtol=1e-12)
        assert np.count_nonzero(pa.tag == FLUID) == fl.shape[1]
        # total fluid mass is independent of dx: ρ0 × column area
        assert pa.mass[pa.tag == FLUID].sum() == pytest.approx(1000.0 * 1.0 * 2.0, rel=1e-9)
    # the wall layers fill the kernel support at either resolution
    assert sc.wall_layers == sf.wall_layers == math.ceil(sc.support_radius / sc.dx - 1e-9)


def test_dx_from_a_file_override(tmp_path, dam_break):
    """The same rescaling through load_config(path, ['case.dx=...']), as the CLI does."""
    from sphkit.scheduler import build_plan

    a = build_plan(load_config(DAM_BREAK, ["case.dx=0.02"])).scales
    b = build_plan(load_config(DAM_BREAK, ["case.dx=0.04"])).scales
    assert b.mass / a.mass == pytest.approx(4.0) and b.h / a.h == pytest.approx(2.0)


# --------------------------------------------------------------------------------------------
# schema


def _kinds_in_schema(schema: dict, node: dict) -> set[str]:
    """Every ``kind`` const reachable from a property schema (through $ref / oneOf / anyOf)."""
    out: set[str] = set()
    stack = [node]
    while stack:
        n = stack.pop()
        if "$ref" in n:
            stack.append(schema["$defs"][n["$ref"].split("/")[-1]])
        for key in ("oneOf", "anyOf", "allOf"):
            stack.extend(n.get(key, []))
        kind = n.get("properties", {}).get("kind")
        if kind is not None:
            out.add(kind["const"])
    return out


def test_schema_has_every_slot_and_its_kinds():
    from sphkit.registry import default_registry

    schema = run_config_model().model_json_schema()
    props = schema["properties"]
    registry = default_registry()
    for slot in SLOTS:
        assert slot in props, slot
        kinds = set(registry.kinds(slot))
        assert kinds, slot
        assert _kinds_in_schema(schema, props[slot]) == kinds, slot
    for key in ("output", "run", "name"):
        assert key in props
    assert {"case", "integrator", "output"} <= set(schema["required"])
    # the built-ins at least
    assert {"wendland_c2", "wendland_c4", "cubic_spline", "quintic_spline"} <= _kinds_in_schema(schema, props["kernel"])
    assert _kinds_in_schema(schema, props["eos"]) == {"tait", "linear"}
    assert "dummy" in _kinds_in_schema(schema, props["boundary"])


def test_defaults_fill_optional_slots(dam_break):
    data = {"case": dam_break["case"], "integrator": {"kind": "symplectic", "t_end": 1},
            "output": {"every": 0.1}}
    cfg = validate_config(data)
    for slot, default in SLOTS.items():
        if default is not None:
            assert getattr(cfg, slot).kind == default
    assert cfg.run.threads is None and cfg.run.guard.density_tolerance == 0.5
