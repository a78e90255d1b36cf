"""Scenes of bodies: cases as generators of bodies, the ``scene`` case, a boundary model per
wall body (instances with their own tags and names), and what a run writes per body."""

from __future__ import annotations

import numpy as np
import pytest

from sphkit.config.loading import ConfigError, validate_config
from sphkit.engine import Simulation
from sphkit.particles import DUMMY, FLUID, REPULSIVE, TagTable
from sphkit.scheduler import build_plan

DX = 0.025

WATER = {"kind": "fluid_block", "name": "water", "lo": [0.0, 0.0], "size": [1.0, 0.4]}
TANK = {"kind": "tank", "name": "tank", "size": [1.0, 0.6]}
BLOCK = {"kind": "solid_block", "name": "block", "lo": [0.4, 0.1], "size": [0.2, 0.1],
         "boundary": {"kind": "coupled_dynamic"}}


def _scene(bodies, **extra):
    case = {"kind": "scene", "dx": DX, "speed": 2.8, "depth": 0.4, "surface": 0.4, "bodies": bodies}
    cfg = {"case": case, "kernel": {"kind": "wendland_c2", "h_factor": 2.0},
           "integrator": {"kind": "symplectic", "t_end": 0.3}, "output": {"every": 0.15, "path": "unused.nc"},
           "run": {"threads": 1, "progress": False}}
    cfg.update(extra)
    return validate_config(cfg)


def test_scene_of_a_case_s_bodies_is_the_case():
    """The hydrostatic tank written as bodies gives the same particles, tags, depths and
    domain as the named case, which generates the same bodies."""
    named = build_plan(validate_config({
        "case": {"kind": "hydrostatic_tank_2d", "dx": DX, "tank": [1.0, 0.6], "depth": 0.4},
        "kernel": {"kind": "wendland_c2", "h_factor": 2.0}, "integrator": {"kind": "symplectic", "t_end": 0.1},
        "output": {"every": 0.1}}))
    scene = build_plan(_scene([WATER, TANK]))
    a, b = named.geometry, scene.geometry
    np.testing.assert_array_equal(a.fluid, b.fluid)
    np.testing.assert_array_equal(a.walls, b.walls)
    np.testing.assert_array_equal(a.wall_tags, b.wall_tags)
    np.testing.assert_array_equal(a.fluid_depth, b.fluid_depth)
    np.testing.assert_array_equal(a.wall_depth, b.wall_depth)
    assert b.body_names == ("water", "tank")
    assert scene.pass_source.source.split("\n", 3)[3] == named.pass_source.source.split("\n", 3)[3]


def test_two_wall_models_get_their_own_tags_and_names():
    plan = build_plan(_scene([WATER, TANK, BLOCK]))
    table = plan.scales.tags
    assert set(table.values) >= {"DUMMY", "REPULSIVE_1", "DUMMY_1"}
    geo = plan.geometry
    block = geo.body[geo.fluid.shape[1]:] == geo.body_names.index("block")
    tank = ~block
    assert set(np.unique(geo.wall_tags[tank])) == {DUMMY}
    assert set(np.unique(geo.wall_tags[block])) == {table.values["REPULSIVE_1"], table.values["DUMMY_1"]}
    src = plan.pass_source.source
    assert "REPULSIVE_1 = " in src and "def wall_fields_pass_1(" in src and "cdp_1" in src
    # the CDSBT force acts on the block's face row only, and the block's row is out of KGC's sums
    assert "tag[j] == REPULSIVE_1" in src and "tag[j] == REPULSIVE\n" not in src
    text = plan.describe()
    assert "block" in text and "boundary=coupled_dynamic_1 (block)" in text and "boundary=dummy (tank)" in text
    # no fluid inside the solid block
    x, y = geo.fluid
    assert not np.any((x > 0.4) & (x < 0.6) & (y > 0.1) & (y < 0.2))


def test_two_wall_models_run_and_hold_the_fluid(tmp_path):
    """A tank of dummy walls with a CDSBT block inside stays at rest: no fluid enters the
    block or crosses the floor, the density stays within 1 % of ρ0 and the speed small."""
    cfg = _scene([WATER, TANK, BLOCK], output={"every": 0.15, "path": str(tmp_path / "s.nc")})
    sim = Simulation(cfg)
    summary = sim.run(progress=False)
    import sphkit

    ds = sphkit.open_run(summary["output"])
    fluid = ds.tag.values == FLUID
    pos = ds.position.isel(time=-1).values[fluid]
    x, y = pos[:, 0], pos[:, 1]
    assert not np.any((x > 0.4) & (x < 0.6) & (y > 0.1) & (y < 0.2))
    assert y.min() > 0.0
    # measured to t = 0.5 s: max speed 0.0049 m/s, ρ within [1000.2, 1004.9] kg/m3 (the
    # hydrostatic floor density is 1004.8)
    assert float(ds.max_speed.max()) < 0.015
    assert 999.0 < float(ds.density_min.min()) and float(ds.density_max.max()) < 1007.0
    # per frame: the current tag of each particle; per body: names
    assert ds.state.dims == ("time", "particle") and ds.state.dtype == np.int8
    assert ds.body.attrs["flag_meanings"] == "water tank block"
    names = ds.tag.attrs["flag_meanings"].split()
    assert "repulsive_1" in names and "dummy_1" in names


def test_one_model_for_all_walls_is_the_short_form():
    plan = build_plan(_scene([WATER, TANK, {**BLOCK, "boundary": None}],
                             boundary={"kind": "coupled_dynamic"}))
    assert len(plan.instances) == 1 and plan.instances[0].suffix == ""
    assert set(np.unique(plan.geometry.wall_tags)) == {DUMMY, REPULSIVE}


@pytest.mark.parametrize("bodies, words", [
    ([WATER, {"kind": "tnak", "size": [1, 1]}], ["bodies[1]", "'tnak'", "allowed", "tank"]),
    ([WATER, {**TANK, "size": [1.0, -1.0]}], ["bodies[1] (tank).size.1", "greater than 0"]),
    ([WATER, {**TANK, "colour": "red"}], ["bodies[1] (tank).colour", "Extra inputs"]),
    ([WATER, {**BLOCK, "boundary": {"kind": "dumy"}}], ["bodies[1] (block).boundary", "'dumy'", "allowed"]),
    ([WATER, {**BLOCK, "boundary": {"kind": "dummy", "layers": 0}}], ["bodies[1] (block).boundary.layers"]),
    ([WATER, {**TANK, "name": "water"}], ["names ['water'] are used more than once"]),
    ([TANK], ["no fluid body"]),
    ([{**WATER, "lo": [0.0, 0.0, 0.0]}, TANK], ["bodies[0] (water)", "lo has 3 components and size 2"]),
    ([WATER, {**TANK, "size": [1.0]}], ["bodies[1] (tank)", "2 or 3 components"]),
    ([WATER, {**TANK, "size": [1.0, 0.6, 0.6]}], ["different dimensions"]),
])
def test_bad_bodies_are_named(bodies, words):
    with pytest.raises(ConfigError) as e:
        _scene(bodies)
    msg = str(e.value)
    assert "case" in msg
    for w in words:
        assert w in msg


def test_tag_table_registers_names_once():
    table = TagTable()
    assert table.add("DUMMY") == DUMMY
    v = table.add("SPRING", in_sums=False, owner="boundary=spring")
    assert v == 6 and table.name(6) == "SPRING" and "SPRING" in table.names_not_in_sums()
    with pytest.raises(ValueError, match="registered by boundary=spring and boundary=other"):
        table.add("SPRING", owner="boundary=other")
    with pytest.raises(ValueError, match="upper-case identifier"):
        table.add("spring")


def test_a_model_registers_its_own_tag():
    """A boundary model whose wall row has a tag of its own (declared in ``tags``) gets it
    registered, in the generated module as a constant, and left out of KGC's sums when it
    is not in the SPH sums."""
    from typing import ClassVar, Literal

    from sphkit.geometry.lattice import WallLayer
    from sphkit.physics.boundaries import Repulsive
    from sphkit.physics.wcsph import Term

    class Spring(Repulsive):
        kind: Literal["spring_test"] = "spring_test"
        tags: ClassVar[dict] = {"SPRING": False}

        def wall_layers(self, support_radius, dx):
            return [WallLayer(0.5 * dx, 0.5 * dx, "SPRING")]

        def wcsph_terms(self, scales):
            return [Term("spring", args=("spring_k",), params={"spring_k": (1.0,)}, branch_free=True,
                         code={"fluid_pair_pre": "on_row = tag[j] == SPRING\n"
                                                 "acc_i[k] += (spring_k[0] if on_row else 0.0) * x_ij[k]\n"
                                                 "m_j = 0.0 if on_row else m_j"})]

    from sphkit.particles import TagTable
    from sphkit.scene import wall_instances
    from sphkit.physics.bodies import Tank

    table = TagTable()
    (inst,) = wall_instances([Tank(name="t", size=(1.0, 1.0))], Spring(), table, 0.05, DX)
    value = table.values["SPRING"]
    assert value >= 6 and inst.layers[0].tag == value and "SPRING" in table.names_not_in_sums()
    pts, tags = Tank(name="t", size=(1.0, 1.0)).particles(inst.layers, 0.1)
    assert set(np.unique(tags)) == {value}
    assert f"SPRING = {value}" in table.constants_source()
