"""Cases (sphkit.physics.cases): the 3-D tank and dam break geometry, initial hydrostatic
depth, gravity vectors and config validation. No 3-D simulation is run here."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sphkit.config import ConfigError, validate_config
from sphkit.config.loading import read_yaml
from sphkit.geometry.lattice import dummy_layers
from sphkit.particles import DUMMY, REPULSIVE
from sphkit.physics.boundaries import CoupledDynamic, Dummy, Repulsive
from sphkit.physics.cases import DamBreak2D, DamBreak3D, HydrostaticTank2D, HydrostaticTank3D, JetImpact2D
from sphkit.registry import default_registry

DAM_BREAK = Path(__file__).resolve().parents[1] / "configs" / "dam_break.yaml"


def min_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Smallest distance between a point of ``a`` (d, n) and one of ``b`` (d, m)."""
    best = np.inf
    for k in range(0, a.shape[1], 256):
        d2 = ((a[:, k:k + 256, None] - b[:, None, :]) ** 2).sum(0)
        best = min(best, float(d2.min()))
    return math.sqrt(best)


def lattice_sites(pos: np.ndarray, dx: float) -> set:
    """Integer sites i with x = (i + ½) dx; fails if a point is off that lattice."""
    f = pos / dx - 0.5
    i = np.rint(f)
    assert np.max(np.abs(f - i)) < 1e-9
    return set(map(tuple, i.astype(np.int64).T.tolist()))


def config_with_case(case: dict):
    data = read_yaml(DAM_BREAK)
    data["case"] = case
    return validate_config(data)


def config_error(case: dict) -> str:
    with pytest.raises(ConfigError) as info:
        config_with_case(case)
    return str(info.value)


# --------------------------------------------------------------------------------------------
# registry, dimension and gravity


def test_3d_cases_are_registered_and_validate_from_a_config():
    kinds = default_registry().kinds("case")
    assert kinds["hydrostatic_tank_3d"] is HydrostaticTank3D and kinds["dam_break_3d"] is DamBreak3D
    cfg = config_with_case({"kind": "hydrostatic_tank_3d", "dx": 0.05})
    assert isinstance(cfg.case, HydrostaticTank3D)
    assert cfg.case.tank == (0.6, 0.3, 0.6) and cfg.case.depth == 0.4
    cfg = config_with_case({"kind": "dam_break_3d", "dx": 0.025})
    assert isinstance(cfg.case, DamBreak3D)
    assert cfg.case.column == (0.1, 0.1, 0.2) and cfg.case.tank == (0.4, 0.1, 0.3) and cfg.case.headroom is None


def test_dimension_and_gravity_vector():
    for case in (DamBreak2D(dx=0.02), HydrostaticTank2D(dx=0.02), JetImpact2D(dx=0.00075)):
        assert case.dim == 2 and len(case.gravity_vector()) == 2
    assert DamBreak2D(dx=0.02, gravity=3.0).gravity_vector() == (0.0, -3.0)
    assert HydrostaticTank3D(dx=0.05, gravity=3.0).gravity_vector() == (0.0, 0.0, -3.0)
    assert DamBreak3D(dx=0.025).gravity_vector() == (0.0, 0.0, -9.81)
    assert HydrostaticTank3D.dim == 3 and DamBreak3D.dim == 3


def test_dx_is_required():
    msg = config_error({"kind": "dam_break_3d"})
    assert "case.dx" in msg and "required" in msg


# --------------------------------------------------------------------------------------------
# hydrostatic tank


def boundary_layers(model, dx, h_factor=1.3, support=2.0):
    return model.wall_layers(support * h_factor * dx, dx)


def test_hydrostatic_tank_3d_geometry():
    dx = 0.05
    case = HydrostaticTank3D(dx=dx)
    layers = boundary_layers(Dummy(), dx)
    assert len(layers) == 3  # ⌈2.6 dx / dx⌉
    geo = case.build(layers)
    Lx, Ly, Lz = case.tank
    H = case.depth
    assert geo.fluid.shape == (3, 12 * 6 * 8) and geo.walls.shape[0] == 3
    assert geo.wall_tags.shape == (geo.walls.shape[1],) and np.all(geo.wall_tags == DUMMY)
    # fluid inside the water block, walls outside the box
    f = geo.fluid
    assert np.all((f[0] > 0) & (f[0] < Lx) & (f[1] > 0) & (f[1] < Ly) & (f[2] > 0) & (f[2] < H))
    w = geo.walls
    assert not np.any((w[0] > 0) & (w[0] < Lx) & (w[1] > 0) & (w[1] < Ly) & (w[2] > 0))
    # first fluid row dx/2 inside the face, first wall layer dx/2 behind: distance dx
    assert min_distance(f, w) == pytest.approx(dx) and min_distance(f, w) > 0.99 * dx
    # fluid and walls are one lattice, no site twice
    sites = lattice_sites(np.hstack([f, w]), dx)
    assert len(sites) == f.shape[1] + w.shape[1]
    # every particle inside the domain box, at least dx from its faces
    lo, hi = np.array(geo.domain_lo)[:, None], np.array(geo.domain_hi)[:, None]
    allp = np.hstack([f, w])
    assert len(geo.domain_lo) == len(geo.domain_hi) == 3
    assert np.all(allp >= lo + dx * (1 - 1e-9)) and np.all(allp <= hi - dx * (1 - 1e-9))
    assert geo.domain_hi[2] == pytest.approx(2.0 * Lz)
    assert geo.fluid_velocity is None


def test_hydrostatic_tank_3d_depth():
    dx = 0.05
    case = HydrostaticTank3D(dx=dx, tank=(0.4, 0.2, 0.5), depth=0.3)
    geo = case.build(dummy_layers(2, dx, DUMMY))
    f, w = geo.fluid, geo.walls
    np.testing.assert_allclose(geo.fluid_depth, 0.3 - f[2])
    np.testing.assert_allclose(geo.wall_depth, np.clip(0.3 - w[2], 0.0, None))
    # a few points: the bottom fluid row, the top fluid row, the deepest floor layer, a side
    # wall particle above the surface
    assert geo.fluid_depth[np.argmin(f[2])] == pytest.approx(0.3 - 0.5 * dx)
    assert geo.fluid_depth.min() == pytest.approx(0.5 * dx)
    assert geo.wall_depth.max() == pytest.approx(0.3 + 1.5 * dx)
    above = w[2] > 0.3
    assert np.any(above) and np.all(geo.wall_depth[above] == 0.0)
    assert np.all(geo.fluid_depth > 0)


@pytest.mark.parametrize("model", [CoupledDynamic(), Repulsive()])
def test_hydrostatic_tank_3d_with_face_rows(model):
    """Face rows of spacing dx/2 (coupled_dynamic: on the face; repulsive: dx/2 behind): the
    row has no duplicate points, and the fluid keeps dx/2 (resp. dx) from it."""
    dx = 0.05
    case = HydrostaticTank3D(dx=dx)
    layers = boundary_layers(model, dx)
    geo = case.build(layers)
    face = geo.walls[:, geo.wall_tags == REPULSIVE]
    spacing = layers[0].spacing
    assert face.shape[1] > 0
    rows = face.T
    d2 = ((rows[:, None, :] - rows[None, :, :]) ** 2).sum(-1) + np.eye(rows.shape[0]) * 1e9
    assert math.sqrt(d2.min()) > 0.99 * spacing
    assert min_distance(geo.fluid, face) == pytest.approx(layers[0].offset + 0.5 * dx)
    dummies = geo.walls[:, geo.wall_tags == DUMMY]
    if dummies.size:
        assert min_distance(geo.fluid, dummies) > 0.99 * dx


# --------------------------------------------------------------------------------------------
# dam break


def test_dam_break_3d_defaults_geometry():
    dx = 0.025
    case = DamBreak3D(dx=dx)
    a, b, H = case.column
    assert H / a == pytest.approx(2.0) and b == case.tank[1] and case.tank[0] >= 4 * a
    geo = case.build(boundary_layers(Dummy(), dx))
    f, w = geo.fluid, geo.walls
    assert f.shape == (3, 4 * 4 * 8)
    assert case.column_y0() == 0.0
    assert np.all((f[0] > 0) & (f[0] < a) & (f[1] > 0) & (f[1] < b) & (f[2] > 0) & (f[2] < H))
    assert min_distance(f, w) > 0.99 * dx
    sites = lattice_sites(np.hstack([f, w]), dx)
    assert len(sites) == f.shape[1] + w.shape[1]
    assert case.expected_speed() == pytest.approx(math.sqrt(2 * 9.81 * 0.2))
    assert case.reference_depth() == 0.2
    # domain: margin below and beside, open headroom 3H above the walls
    margin = 2.5 * dx + dx  # deepest layer (k = 2, 3 layers for support 2.6 dx) + dx
    np.testing.assert_allclose(geo.domain_lo, (-margin,) * 3)
    np.testing.assert_allclose(geo.domain_hi, (0.4 + margin, 0.1 + margin, 0.3 + 3 * H))
    assert DamBreak3D(dx=dx, headroom=0.1).build(dummy_layers(1, dx, DUMMY)).domain_hi[2] == pytest.approx(0.4)


def test_dam_break_3d_hydrostatic_depth_full_width():
    """Full-width column: the floor under it, the x = 0 wall and the side walls beside it
    (x < a) start at depth H − z; walls beyond the column front at 0."""
    dx = 0.025
    case = DamBreak3D(dx=dx)
    H, a = case.column[2], case.column[0]
    geo = case.build(dummy_layers(3, dx, DUMMY))
    w = geo.walls
    np.testing.assert_allclose(geo.fluid_depth, H - geo.fluid[2])
    beside = w[0] < a
    np.testing.assert_allclose(geo.wall_depth[beside], np.clip(H - w[2, beside], 0.0, None))
    assert np.all(geo.wall_depth[~beside] == 0.0)
    # side wall (y < 0) next to the column, at mid-height
    k = np.nonzero((w[1] < 0) & (w[0] < a) & np.isclose(w[2], 0.5 * dx + 3 * dx))[0]
    assert k.size and np.allclose(geo.wall_depth[k], H - 3.5 * dx)
    # floor under the column, deepest layer
    k = np.argmin(np.where(beside, w[2], np.inf))
    assert geo.wall_depth[k] == pytest.approx(H + 2.5 * dx)


def test_dam_break_3d_partial_width_column_is_centred():
    dx = 0.025
    case = DamBreak3D(dx=dx, column=(0.1, 0.1, 0.2), tank=(0.4, 0.2, 0.3))
    assert case.column_y0() == pytest.approx(0.05)
    geo = case.build(dummy_layers(3, dx, DUMMY))
    f, w = geo.fluid, geo.walls
    assert f.shape == (3, 4 * 4 * 8)
    assert f[1].min() == pytest.approx(0.05 + 0.5 * dx) and f[1].max() == pytest.approx(0.15 - 0.5 * dx)
    # the side walls do not touch the column: no pressure there
    assert np.all(geo.wall_depth[(w[1] < 0) | (w[1] > 0.2)] == 0.0)
    under = (w[0] < 0.1) & (w[1] > 0.05) & (w[1] < 0.15)
    assert np.all(geo.wall_depth[under & (w[2] < 0.2)] > 0)
    assert np.all(geo.wall_depth[(w[1] < 0.05) | (w[1] > 0.15)] == 0.0)
    assert len(lattice_sites(np.hstack([f, w]), dx)) == f.shape[1] + w.shape[1]


# --------------------------------------------------------------------------------------------
# validation: errors name the key


@pytest.mark.parametrize("case,words", [
    ({"kind": "dam_break_3d", "dx": 0.025, "column": [0.5, 0.1, 0.2]}, ["case", "column", "tank", "x: 0.5 > 0.4"]),
    ({"kind": "dam_break_3d", "dx": 0.025, "column": [0.1, 0.2, 0.2]}, ["column", "tank", "y: 0.2 > 0.1"]),
    ({"kind": "dam_break_3d", "dx": 0.025, "column": [0.1, 0.1, 0.4]}, ["column", "tank", "z: 0.4 > 0.3"]),
    ({"kind": "dam_break_3d", "dx": 0.03}, ["case", "dx = 0.03", "too coarse", "column"]),
    ({"kind": "dam_break_3d", "dx": 0.025, "tank": [0.4, 0.1]}, ["case.tank"]),
    ({"kind": "dam_break_3d", "dx": 0.025, "column": [0.1, -0.1, 0.2]}, ["case.column[1]", "greater than 0"]),
    ({"kind": "dam_break_3d", "dx": 0.025, "colum": [0.1, 0.1, 0.2]}, ["case.colum", "column"]),
    ({"kind": "hydrostatic_tank_3d", "dx": 0.05, "depth": 0.7}, ["case", "depth", "tank[2] = 0.6"]),
    ({"kind": "hydrostatic_tank_3d", "dx": 0.1}, ["case", "dx = 0.1", "too coarse", "tank"]),
    ({"kind": "hydrostatic_tank_3d", "dx": 0.05, "tank": [0.6, 0.3, 0.6, 1.0]}, ["case.tank"]),
    ({"kind": "hydrostatic_tank_3d", "dx": 0.05, "depth": -1}, ["case.depth", "greater than 0"]),
])
def test_validation_errors_name_the_key(case, words):
    msg = config_error(case)
    for word in words:
        assert word in msg, (word, msg)


def test_validation_accepts_the_limits():
    """Exactly 4 particles across and a column filling the tank are valid."""
    assert DamBreak3D(dx=0.025, column=(0.4, 0.1, 0.3)).column == (0.4, 0.1, 0.3)
    assert HydrostaticTank3D(dx=0.075, depth=0.6).depth == 0.6
