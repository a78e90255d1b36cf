"""The worked example of docs/plugins.md: the spring-wall boundary plugin in
``docs/examples/boundary_plugin.py``, registered through ``sphkit_add_components``, selected
by a YAML config, shown in the step plan and run in a 2-D and a 3-D hydrostatic tank."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from sphkit.config import ConfigError, validate_config
from sphkit.engine import RunAborted, Simulation
from sphkit.particles import FLUID, REPULSIVE
from sphkit.plugins import hookimpl, make_plugin_manager
from sphkit.registry import build_registry
from sphkit.scheduler import build_plan

EXAMPLE = Path(__file__).resolve().parents[1] / "docs" / "examples" / "boundary_plugin.py"
MODULE = "sphkit_boundary_plugin_example"


def _load_example():
    """Import the example file as the module ``MODULE`` (in sys.modules, so that the pass
    generator can read its source for the cache key, as for an installed plugin)."""
    if MODULE in sys.modules:
        return sys.modules[MODULE]
    spec = importlib.util.spec_from_file_location(MODULE, EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[MODULE] = mod
    spec.loader.exec_module(mod)
    return mod


example = _load_example()

#: a user's config selecting the plugin's boundary (2-D still-water tank, depth 0.6 m)
CONFIG_2D = """
case:       {kind: hydrostatic_tank_2d, dx: 0.04, tank: [1.2, 0.8], depth: 0.6}
boundary:   {kind: spring_wall, stiffness: 0.2}
integrator: {kind: predictor_corrector, t_end: 0.15}
output:     {every: 0.15}
run:        {threads: 1, progress: false}
"""
#: the 3-D tank (0.6 × 0.3 × 0.6 m, depth 0.4 m, 576 fluid particles at dx = 0.05 m)
CONFIG_3D = """
case:       {kind: hydrostatic_tank_3d, dx: 0.05}
boundary:   {kind: spring_wall}
integrator: {kind: predictor_corrector, t_end: 0.08}
output:     {every: 0.08}
run:        {threads: 1, progress: false}
"""


@pytest.fixture(scope="module")
def registry():
    return build_registry(make_plugin_manager(extra_plugins=[example]))


class Floor:
    """A plugin recording, after every step, the lowest fluid particle's height above the
    floor face (z = 0) in dx and the fluid density range (``sphkit_step_done``)."""

    def __init__(self):
        self.lowest, self.rho = [], []

    @hookimpl
    def sphkit_step_done(self, run, step, time, dt):
        pa = run.particles
        fluid = pa.tag == FLUID
        self.lowest.append(pa.pos[-1, fluid].min() / run.scales.dx)
        self.rho.append((pa.rho[fluid].min(), pa.rho[fluid].max()))


def _run(text, registry, tmp_path, overrides=None):
    data = yaml.safe_load(text)
    for section, values in (overrides or {}).items():
        data[section] = {**data.get(section, {}), **values}
    data["output"]["path"] = str(tmp_path / "run.nc")
    floor = Floor()
    sim = Simulation(validate_config(data, registry), tmp_path / "run.nc",
                     plugin_manager=make_plugin_manager(extra_plugins=[floor]))
    return sim, floor


def test_the_plugin_registers_its_kind(registry):
    assert registry.get("boundary", "spring_wall") is example.SpringWall
    assert registry.providers[("boundary", "spring_wall")] == MODULE
    assert registry.get("boundary", "dummy").__module__ == "sphkit.physics.boundaries"


def test_a_yaml_config_selects_it(registry):
    cfg = validate_config(yaml.safe_load(CONFIG_2D), registry)
    assert isinstance(cfg.boundary, example.SpringWall) and cfg.boundary.stiffness == 0.2
    bad = yaml.safe_load(CONFIG_2D)
    bad["boundary"]["stiffness"] = -1.0
    with pytest.raises(ConfigError, match="boundary.stiffness"):
        validate_config(bad, registry)
    # without the plugin the kind is unknown, and the message lists the registered ones
    with pytest.raises(ConfigError, match="boundary.kind.*dummy"):
        builtins_only = build_registry(make_plugin_manager(load_entry_points=False))
        validate_config(yaml.safe_load(CONFIG_2D), builtins_only)


def test_it_appears_in_the_plan(registry):
    cfg = validate_config(yaml.safe_load(CONFIG_2D), registry)
    plan = build_plan(cfg)
    text = plan.describe()
    assert "spring_wall" in text and "spring wall force K (r0 − r) x_ij/r" in text
    K = 0.2 * (plan.scales.c0 / plan.scales.dx) ** 2
    assert plan.params["spring_p"] == pytest.approx((K, plan.scales.dx))
    header = plan.pass_source.source.split('"""')[1]
    assert "boundary=spring_wall" in header and "spring_wall" in header.split("terms:")[1]
    # the snippet, expanded for d = 2: one statement per component of acc_i
    assert "acc_i_0 += spring_a * x_ij_0" in plan.pass_source.source
    assert "acc_i_1 += spring_a * x_ij_1" in plan.pass_source.source
    # one REPULSIVE row per wall, dx/2 behind the faces
    geo = plan.geometry
    assert (geo.wall_tags == REPULSIVE).all()
    assert geo.walls[1].min() == pytest.approx(-0.5 * plan.scales.dx)


@pytest.mark.parametrize("text", [CONFIG_2D, CONFIG_3D], ids=["2d", "3d"])
def test_the_spring_wall_holds_the_water(text, registry, tmp_path):
    """Still water on the spring wall: the fluid settles onto the floor row (the lowest
    particle goes below its resting height dx/2, so the springs carry it), never reaches
    the floor face z = 0 nor a side face, and its density stays within 5 % of ρ0 (measured
    3.3 %: the row is not in the sums, so the fluid next to a wall is compressed to carry the
    water above it)."""
    sim, floor = _run(text, registry, tmp_path)
    summary = sim.run(progress=False)
    assert summary["stopped"] is None and summary["steps"] == len(floor.lowest) > 50
    lowest = np.array(floor.lowest)
    assert lowest.min() > 0.25  # in dx (measured 0.39): the face z = 0 is never approached
    assert lowest.min() < 0.49  # the wall is loaded: the first row has compressed the springs
    rho = np.array(floor.rho)
    assert np.abs(rho / sim.scales.rho0 - 1).max() < 0.05
    pa = sim.particles
    x = pa.pos[:, pa.tag == FLUID]
    for axis, length in enumerate(sim.config.case.tank[:-1]):
        assert 0.0 < x[axis].min() and x[axis].max() < length
    assert np.isfinite(pa.pos).all() and np.isfinite(pa.vel).all()


def test_a_soft_enough_wall_lets_the_water_through(registry, tmp_path):
    """The same run with a spring 10⁵ times softer: the water falls through the floor face
    (this is what the assertions above would catch if the wall term did nothing)."""
    sim, floor = _run(CONFIG_2D, registry, tmp_path, {"boundary": {"stiffness": 2e-6},
                                                      "run": {"guard": {"max_lost_fraction": 1.0}}})
    try:
        sim.run(progress=False)
    except RunAborted:
        pass
    assert min(floor.lowest) < 0.0
