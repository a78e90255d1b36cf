"""Boundary models (``sphkit.physics.boundaries``): wall forces, wall layouts, the Adami wall
pressure and ghost velocity, and that a plan compiles only the selected model's code."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sphkit.config import load_config
from sphkit.geometry.lattice import tank_walls
from sphkit.particles import DUMMY, FLUID, REPULSIVE
from sphkit.physics.boundaries import CoupledDynamic, Dummy, Repulsive, cdsbt_force, lj_force
from sphkit.scheduler import build_plan

ROOT = Path(__file__).resolve().parents[1]
HYDROSTATIC = ROOT / "configs" / "hydrostatic_tank.yaml"
JET = ROOT / "configs" / "jet_impact.yaml"

DX = 0.02
H = 1.3 * DX
SUPPORT = 2.0 * H
LJ = (5.0 * 9.81 * 0.5, DX)  # D = 5 g H [m2 s-2], r0 = dx [m]


def cdsbt(cutoff_dx: float):
    return (0.01 * 22.0**2, 1.0 / (cutoff_dx * DX), 1.0 / (0.75 * H))


FORCES = {
    "lj": (lambda r: lj_force(r, LJ), DX, ()),
    # the breakpoints of f(η): η = 2/3, 1 (r = h/2, 0.75 h)
    "cdsbt_1.0": (lambda r: cdsbt_force(r, cdsbt(1.0)), 1.0 * DX, (0.5 * H, 0.75 * H)),
    "cdsbt_1.5": (lambda r: cdsbt_force(r, cdsbt(1.5)), 1.5 * DX, (0.5 * H, 0.75 * H)),
    # cut-off beyond 1.5 h: there f(η) ends first (η = 2 at r = 1.5 h)
    "cdsbt_3.0": (lambda r: cdsbt_force(r, cdsbt(3.0)), 1.5 * H, (0.5 * H, 0.75 * H)),
}


# ----------------------------------------------------------------------------- forces
@pytest.mark.parametrize("name", FORCES)
def test_force_vanishes_beyond_its_cutoff(name):
    f, cut, _ = FORCES[name]
    for r in np.linspace(cut, 3 * cut, 50):
        assert f(r) == 0.0
    assert f(0.0) == 0.0  # no division by zero for a coincident pair
    assert f(cut * (1 - 1e-3)) > 0.0


@pytest.mark.parametrize("name", FORCES)
def test_force_is_repulsive_inside_its_cutoff(name):
    """F > 0 with a_i = F x_ij: fluid i above a wall particle j (x_ij·ŷ > 0) is pushed up,
    away from the wall, at every distance inside the cut-off."""
    f, cut, _ = FORCES[name]
    wall = np.array([0.0, 0.0])
    for r in np.linspace(0.02 * cut, 0.999 * cut, 200):
        for angle in (0.25 * math.pi, 0.5 * math.pi, 0.75 * math.pi):
            xi = wall + r * np.array([math.cos(angle), math.sin(angle)])
            a = f(r) * (xi - wall)
            assert a[1] > 0.0
            assert np.dot(a, xi - wall) > 0.0


@pytest.mark.parametrize("name", FORCES)
def test_force_is_continuous_in_r(name):
    f, cut, breaks = FORCES[name]
    # at the cut-off and at the breakpoints of the piecewise shape
    for rb in (cut, *breaks):
        eps = 1e-9 * rb
        left, right = f(rb - eps) * rb * rb, f(rb + eps) * rb * rb
        scale = max(abs(f(0.5 * cut)) * (0.5 * cut) ** 2, 1e-300)
        assert abs(left - right) <= 1e-6 * scale, (rb, left, right)
    # and everywhere: a jump would be an isolated spike among the differences of neighbouring
    # samples (the functions are C1 except for the kink of χ at the cut-off)
    r = np.linspace(0.3 * cut, 1.2 * cut, 20001)
    g = np.array([f(x) * x * x for x in r])
    d = np.abs(np.diff(g))
    tol = 1e-12 * np.abs(g).max()
    assert (d[1:-1] <= 3.0 * np.maximum(d[:-2], d[2:]) + tol).all()


def test_lj_force_formula():
    D, r0 = LJ
    for r in (0.3 * r0, 0.7 * r0, 0.95 * r0):
        expect = D * ((r0 / r) ** 12 - (r0 / r) ** 4) / r**2
        assert lj_force(r, LJ) == pytest.approx(expect, rel=1e-12)


def test_cdsbt_force_formula():
    cp = cdsbt(1.5)
    c, inv_dd, inv = cp
    dd = 1.0 / inv_dd
    for r in (0.2 * DX, 0.6 * DX, 0.9 * DX, 1.2 * DX):
        eta = r * inv
        f = 2 / 3 if eta <= 2 / 3 else (2 * eta - 1.5 * eta**2 if eta <= 1 else 0.5 * (2 - eta) ** 2)
        assert cdsbt_force(r, cp) == pytest.approx(c * (1 - r / dd) * f / r**2, rel=1e-12)


# ----------------------------------------------------------------------------- layouts
def _lattice_walls(n: int, W: float, Ht: float, dx: float) -> set:
    """Lattice sites ((i + ½)dx, (j + ½)dx) within n dx behind the faces of an open tank."""
    out = set()
    ni, nj = round(W / dx), round(Ht / dx)
    for i in range(-n, ni + n):
        for j in range(-n, nj):
            if 0 <= i < ni and j >= 0:
                continue
            out.add((round((i + 0.5) * dx / dx * 2), round((j + 0.5) * dx / dx * 2)))
    return out


def _keys(pos, dx):
    return {(round(x / dx * 2), round(y / dx * 2)) for x, y in pos.T}


W_TANK, H_TANK = 0.4, 0.3  # 20 × 15 dx


def test_dummy_layout_is_the_fluid_lattice_continued():
    b = Dummy()
    layers = b.wall_layers(SUPPORT, DX)
    n = math.ceil(SUPPORT / DX)
    assert b.n_layers(SUPPORT, DX) == n == 3
    assert [lay.offset / DX for lay in layers] == pytest.approx([0.5, 1.5, 2.5])
    assert all(lay.tag == DUMMY and lay.spacing == DX for lay in layers)
    pos, tags = tank_walls(W_TANK, H_TANK, layers)
    N, M = round(W_TANK / DX), round(H_TANK / DX)
    assert pos.shape[1] == sum(N + 2 * k + 2 + 2 * (M + k) for k in range(n))
    keys = _keys(pos, DX)
    assert len(keys) == pos.shape[1]  # no duplicates
    assert keys == _lattice_walls(n, W_TANK, H_TANK, DX)  # corners filled, nothing else
    assert (tags == DUMMY).all()


def _face_row_checks(pos, spacing):
    on_face = (np.abs(pos[1]) < 1e-12) | (np.abs(pos[0]) < 1e-12) | (np.abs(pos[0] - W_TANK) < 1e-12)
    assert on_face.all()
    bottom = np.sort(pos[0, np.abs(pos[1]) < 1e-12])
    assert bottom[0] == pytest.approx(0.0, abs=1e-12) and bottom[-1] == pytest.approx(W_TANK)
    np.testing.assert_allclose(np.diff(bottom), spacing, rtol=1e-9)
    left = np.sort(pos[1, np.abs(pos[0]) < 1e-12])
    np.testing.assert_allclose(np.diff(left), spacing, rtol=1e-9)
    assert left[-1] < H_TANK
    assert pos.shape[1] == round(W_TANK / spacing) + 1 + 2 * (math.ceil(H_TANK / spacing - 1e-9) - 1)


def test_repulsive_layout_is_one_row_r0_from_the_resting_fluid():
    """Default: one row dx/2 behind the face (spacing dx/2), so that the first fluid row, dx/2
    inside the face, rests exactly r0 = dx from it (Monaghan's layout: F(r0) = 0 at rest)."""
    b = Repulsive()
    assert (b.offset, b.r0) == (0.5, 1.0)
    layers = b.wall_layers(SUPPORT, DX)
    assert len(layers) == 1 and layers[0].tag == REPULSIVE
    assert layers[0].offset == pytest.approx(0.5 * DX)
    assert layers[0].spacing == pytest.approx(0.5 * DX)
    pos, tags = tank_walls(W_TANK, H_TANK, layers)
    assert (tags == REPULSIVE).all()
    # the face contour moved dx/2 outwards, sampled every dx/2 from the corners: y = −dx/2
    # under the tank (x = −dx/2 … W + dx/2), x = −dx/2 and x = W + dx/2 beside it (y < H)
    q = 0.25 * DX  # keys in units of dx/4
    nb, nh = round(W_TANK / q), round(H_TANK / q)
    expect = {(i, -2) for i in range(-2, nb + 3, 2)}
    expect |= {(x, j) for x in (-2, nb + 2) for j in range(0, nh, 2)}
    keys = {(round(x / q), round(y / q)) for x, y in pos.T}
    assert len(keys) == pos.shape[1] and keys == expect
    fluid = np.array([[0.5 * DX], [0.5 * DX]])  # the corner particle of the fluid lattice
    d = np.sqrt(((pos - fluid) ** 2).sum(axis=0))
    assert d.min() == pytest.approx(b.r0 * DX)
    on_face = Repulsive(offset=0.0, r0=0.5).wall_layers(SUPPORT, DX)
    assert on_face[0].offset == 0.0
    spaced = Repulsive(spacing=1.0).wall_layers(SUPPORT, DX)
    assert spaced[0].spacing == pytest.approx(DX)
    with pytest.raises(ValueError, match="r0"):
        Repulsive(r0=3.0).wall_layers(SUPPORT, DX)


def test_coupled_dynamic_layout():
    b = CoupledDynamic()
    layers = b.wall_layers(SUPPORT, DX)
    assert layers[0].offset == 0.0 and layers[0].tag == REPULSIVE
    assert layers[0].spacing == pytest.approx(0.5 * DX)
    assert [lay.offset / DX for lay in layers[1:]] == pytest.approx([0.5, 1.5, 2.5])
    assert all(lay.tag == DUMMY for lay in layers[1:])
    assert b.n_layers(SUPPORT, DX) == 4
    pos, tags = tank_walls(W_TANK, H_TANK, layers)
    _face_row_checks(pos[:, tags == REPULSIVE], 0.5 * DX)
    dummies = pos[:, tags == DUMMY]
    assert _keys(dummies, DX) == _lattice_walls(3, W_TANK, H_TANK, DX)
    # the face row lies dx/2 from the first dummy row and from the first fluid row: no overlap
    d2 = ((pos[:, tags == REPULSIVE][:, :, None] - dummies[:, None, :]) ** 2).sum(axis=0)
    assert math.sqrt(d2.min()) == pytest.approx(0.5 * DX)
    assert CoupledDynamic(layers=2).n_layers(SUPPORT, DX) == 3


# ----------------------------------------------------------------------------- plans
def _plan(path, boundary: str, *extra):
    return build_plan(load_config(path, [f"boundary={boundary}", *extra]))


MODELS = {
    "dummy": "{kind: dummy}",
    "adami": "{kind: dummy, pressure: adami}",
    "adami_no_slip": "{kind: dummy, pressure: adami, velocity: no_slip}",
    "dbc_no_slip": "{kind: dummy, velocity: no_slip}",
    "repulsive": "{kind: repulsive}",
    "cdsbt": "{kind: coupled_dynamic}",
    "cdsbt_interp": "{kind: coupled_dynamic, dummy_fields: interpolate}",
    "cdsbt_adami": "{kind: coupled_dynamic, dummy_fields: adami}",
}
#: (lj_force, cdsbt_force, wall pre-pass, ghost velocity, continuity-evolved walls)
EXPECT = {
    "dummy": (False, False, False, False, True),
    "adami": (False, False, True, False, False),
    "adami_no_slip": (False, False, True, True, False),
    "dbc_no_slip": (False, False, True, True, True),
    "repulsive": (True, False, False, False, False),
    "cdsbt": (False, True, True, False, True),
    "cdsbt_interp": (False, True, True, False, False),
    "cdsbt_adami": (False, True, True, False, False),
}


@pytest.mark.parametrize("model", MODELS)
def test_plan_contains_only_the_selected_model(model):
    plan = _plan(JET, MODELS[model])
    src = plan.pass_source.source
    text = plan.describe()
    lj, cd, pre, ghost, cont = EXPECT[model]
    assert ("lj_force" in src) == lj and ("Lennard-Jones" in text) == lj
    assert ("cdsbt_force" in src) == cd and ("CDSBT" in text) == cd
    assert ("def wall_fields_pass" in src) == pre and ("wall fields" in text) == pre
    assert ("wall_vel" in src) == ghost and ("ghost velocity" in text) == ghost
    assert ("n_fluid = 0" in src) == cont  # the loop of continuity-evolved wall particles
    assert ("walls (dummy): continuity" in text) == cont
    assert ("Adami et al. 2012, p_w" in text) == model.startswith("adami")
    assert ("eos_density(pw, ep)" in src) == (model.startswith("adami") or cd)
    # Adami's hydrostatic term g·Σ ρ_f x_wf W in the wall pass of the models that use it
    assert ("sg_0 += rho[j] * x_ij_0 * w" in src) == (model.startswith("adami") or model == "cdsbt_adami")
    names = [p.func for p in plan.pass_source.extra_passes if p.phase != "integrate"]
    assert names == (["wall_fields_pass"] if pre else [])
    if ghost:
        assert "wall_vel" in plan.pass_source.rates_args
    compile(src, "<generated>", "exec")


def test_repulsive_strength_auto():
    plan = _plan(JET, "{kind: repulsive}")
    s = plan.scales
    assert s.c0 == pytest.approx(180.0)
    # g = 0 in the jet case: D = (c0/10)² = U²
    assert Repulsive().strength(s) == pytest.approx(18.0**2)
    assert Repulsive(D=7.0).strength(s) == 7.0
    # the tank: (c0/10)² = g H, the square of its expected speed √(gH)
    tank = _plan(HYDROSTATIC, "{kind: repulsive}").scales
    assert Repulsive().strength(tank) == pytest.approx((tank.c0 / 10) ** 2)
    assert Repulsive().strength(tank) == pytest.approx(9.81 * 0.5)
    lp = plan.params["ljp"]
    assert lp == pytest.approx((324.0, s.dx))
    cp = _plan(JET, "{kind: coupled_dynamic, cutoff: 1.5}").params["cdp"]
    assert cp == pytest.approx((0.01 * 180.0**2, 1.0 / (1.5 * s.dx), 1.0 / (0.75 * s.h)))


def test_jet_impact_case():
    plan = _plan(JET, "{kind: coupled_dynamic}")
    case, s, g = plan.components["case"], plan.scales, plan.geometry
    assert (s.dx, s.c0, s.gravity) == (0.00075, pytest.approx(180.0), (0.0, -0.0))
    assert g.fluid.shape[1] == 40 * 20
    assert g.fluid[1].min() == pytest.approx(2.5 * s.dx)  # gap 2 dx below the slab's edge
    assert g.fluid[1].max() == pytest.approx(2 * s.dx + 0.015 - 0.5 * s.dx)
    assert 0.5 * (g.fluid[0].min() + g.fluid[0].max()) == pytest.approx(0.5 * case.tank[0], abs=s.dx)
    np.testing.assert_array_equal(g.fluid_velocity[1], -18.0)
    np.testing.assert_array_equal(g.fluid_velocity[0], 0.0)
    assert case.impact_time() == pytest.approx(2 * 0.00075 / 18.0)
    assert g.walls[1].min() < -2 * s.dx and g.domain_lo[1] < g.walls[1].min()
    with pytest.raises(Exception, match="does not fit"):
        load_config(JET, ["case.tank=[0.02, 0.03]"])


# ----------------------------------------------------------------------------- compiled passes
#: the kernel these wall tests' counts and sums were set for in the tank: h = 2 dx (the tank
#: config ships h = 1.3 dx)
H2 = "kernel.h_factor=2.0"


def _sim(path, *overrides):
    from sphkit.engine import Simulation

    cfg = load_config(path, ["run.threads=1", "output.path=unused.nc", *overrides])
    return Simulation(cfg)


def test_adami_wall_pressure_is_hydrostatic_and_ghost_velocity():
    """One evaluation under a still column: p_w = ρ0 g (H − y_w) to within 2 % (Adami et al.
    2012's extrapolation is exact for a linear pressure field); walls without fluid: p = 0, ρ = ρ0;
    no-slip ghost velocity v_w = −ṽ_fluid."""
    sim = _sim(HYDROSTATIC, "boundary={kind: dummy, pressure: adami, velocity: no_slip}", H2)
    pa, s = sim.particles, sim.scales
    cfg = sim.config
    Hd, g, W = cfg.case.depth, cfg.case.gravity, cfg.case.tank[0]
    wall = pa.tag == DUMMY
    # forget the initial hydrostatic wall state: the pre-pass alone must rebuild it
    pa.p[wall] = 0.0
    pa.rho[wall] = 2.0 * s.rho0
    u = 0.3
    pa.vel[0, pa.tag == FLUID] = u
    sim.evaluate()
    pa = sim.particles
    wall = pa.tag == DUMMY
    x, y = pa.pos[0], pa.pos[1]
    exact = s.rho0 * g * (Hd - y)
    # the floor particles within the support of the first fluid row (deeper ones have no fluid
    # neighbour and rightly get p = 0; they are out of every fluid particle's reach)
    floor = wall & (y < 0) & (y > -(s.support_radius - 0.5 * s.dx)) & (x > 3 * s.dx) & (x < W - 3 * s.dx)
    err = np.abs(pa.p[floor] - exact[floor]) / exact[floor]
    assert floor.sum() > 100 and err.max() < 0.02, err.max()
    reach = s.support_radius - 0.5 * s.dx
    side = wall & (y > 3 * s.dx) & (y < Hd - 3 * s.dx) & (((x < 0) & (x > -reach)) | ((x > W) & (x < W + reach)))
    assert side.sum() > 50
    assert np.abs(pa.p[side] - exact[side]).max() < 0.02 * s.rho0 * g * Hd
    # density from the inverse EOS
    eos = cfg.eos
    np.testing.assert_allclose(pa.rho[floor], eos.density(pa.p[floor], s.c0), rtol=1e-12)
    dry = wall & (y > Hd - 0.5 * s.dx + s.support_radius + 1e-9)
    assert dry.sum() >= 2
    np.testing.assert_array_equal(pa.p[dry], 0.0)
    np.testing.assert_array_equal(pa.rho[dry], s.rho0)
    # no-slip: v_w = 2·0 − Σ v_f W / Σ W = −u under the uniformly moving fluid, v_wall where dry
    np.testing.assert_allclose(pa.wall_vel[0, floor], -u, rtol=1e-12)
    np.testing.assert_allclose(pa.wall_vel[1, floor], 0.0, atol=1e-12)
    np.testing.assert_array_equal(pa.wall_vel[:, dry], 0.0)


WALL_FORCE_MODELS = ["{kind: repulsive}", "{kind: coupled_dynamic}"]


@pytest.mark.parametrize("boundary", WALL_FORCE_MODELS)
def test_wall_force_vanishes_on_resting_fluid(boundary):
    """The default layouts put the face row's cut-off exactly at the resting first fluid row
    (repulsive: row dx/2 behind the face, r0 = dx; coupled_dynamic: row on the face, Δd = dx/2),
    so a slab resting on the lattice (gap 0, p = 0, no viscosity, no gravity) feels no wall
    force at all."""
    sim = _sim(JET, f"boundary={boundary}", "case.gap=0", "viscosity.kind=none")
    pa = sim.particles
    pa.vel[:] = 0.0
    sim.evaluate()
    pa = sim.particles
    fl = pa.tag == FLUID
    assert pa.pos[1, fl].min() == pytest.approx(0.5 * sim.scales.dx)
    np.testing.assert_allclose(pa.acc[:, fl], 0.0, atol=1e-9)


@pytest.mark.parametrize("boundary", WALL_FORCE_MODELS)
def test_repulsive_row_pushes_approaching_fluid_away(boundary):
    """The slab moved dx/4 closer to the face than its resting lattice position (p = 0, no
    viscosity): only the first fluid row, now inside the cut-off of the face row, is
    accelerated, and upwards; no fluid feels a wall below."""
    sim = _sim(JET, f"boundary={boundary}", "case.gap=0", "viscosity.kind=none")
    pa, s = sim.particles, sim.scales
    pa.vel[:] = 0.0
    pa.pos[1, pa.tag == FLUID] -= 0.25 * s.dx
    sim.evaluate()
    pa = sim.particles
    fl = pa.tag == FLUID
    y = pa.pos[1]
    first = fl & (y < s.dx)
    assert first.sum() == 40
    assert (pa.acc[1, first] > 0.0).all()
    np.testing.assert_allclose(pa.acc[:, fl & (y > s.dx)], 0.0, atol=1e-9)
    lp = sim.params.get("ljp") or sim.params["cdp"]
    force = lj_force if "ljp" in sim.params else cdsbt_force
    # the row directly above the middle of the face: the sum of the pair forces
    face = pa.pos[:, pa.tag == REPULSIVE]
    i = np.flatnonzero(first)[np.argmin(np.abs(pa.pos[0, first] - 0.12))]
    xi = pa.pos[:, i]
    expect = np.zeros(2)
    for xj in face.T:
        r = math.hypot(*(xi - xj))
        expect += force(r, lp) * (xi - xj)
    assert expect[1] > 0.0
    np.testing.assert_allclose(pa.acc[:, i], expect, rtol=1e-9, atol=1e-9 * abs(expect[1]))


# ----------------------------------------------------------------------------- wall clamp
def _dry_wall_index(pa, support):
    """A DUMMY particle without fluid within the support (so that Dρ = 0 there)."""
    fl = pa.pos[:, pa.tag == FLUID]
    for i in np.flatnonzero(pa.tag == DUMMY):
        if np.min(np.hypot(fl[0] - pa.pos[0, i], fl[1] - pa.pos[1, i])) > 1.5 * support:
            return int(pa.pid[i])
    raise AssertionError("no dry wall particle")


@pytest.mark.parametrize("clamp_at", ["state", "pressure"])
def test_wall_clamp_state_or_pressure(clamp_at):
    """``state``: a wall density below ρ0 is raised to ρ0 by the next update. ``pressure``: it
    stays (Dρ = 0 on a dry wall) and only the pressure is clamped, p = p(max(ρ, ρ0)) = 0."""
    sim = _sim(HYDROSTATIC, f"boundary={{kind: dummy, clamp_at: {clamp_at}}}")
    pa, s = sim.particles, sim.scales
    k = _dry_wall_index(pa, s.support_radius)
    pa.rho[pa.pid == k] = 0.9 * s.rho0
    sim.integrator.step(sim, 1e-5)
    sim.update_pressure()
    pa = sim.particles
    i = int(np.flatnonzero(pa.pid == k)[0])
    wall = pa.tag == DUMMY
    text = sim.plan.describe()
    if clamp_at == "state":
        assert pa.rho[i] == s.rho0 and pa.rho[wall].min() >= s.rho0
        assert "wall clamp" in text and "Hughes" not in text
    else:
        assert pa.rho[i] == pytest.approx(0.9 * s.rho0, rel=1e-15)
        assert pa.p[i] == 0.0 and pa.p[wall].min() >= 0.0
        assert "wall clamp" not in text and "Hughes & Graham" in text


def test_clamp_at_pressure_needs_continuity_walls():
    from sphkit.config import ConfigError

    with pytest.raises(ConfigError, match="clamp_at"):
        load_config(HYDROSTATIC, ["boundary={kind: dummy, pressure: adami, clamp_at: pressure}"])
    with pytest.raises(ConfigError, match="boundary.clamp_at"):
        load_config(HYDROSTATIC, ["boundary.clamp_at=density"])


@pytest.mark.parametrize("boundary", ["{kind: dummy, clamp_at: pressure, dry_start: true}",
                                      pytest.param("{kind: coupled_dynamic, dry_start: true}",
                                                   marks=pytest.mark.slow)])
def test_dry_start_lowers_only_the_walls_that_dry_sites_reach(boundary):
    """``dry_start``: a wall particle starts at its hydrostatic density minus ρ0 Σ dx² W over
    the dry fluid-side lattice sites. In the hydrostatic tank (water 0.5 m deep in a 1 m
    tank), a floor particle under the water whose support holds no dry site starts exactly
    hydrostatic; a particle of the first side-wall row above the water starts below ρ0 by
    ρ0 times the kernel sum of the lattice half plane beside it; its pressure is
    p(ρ0) = 0, and the densities are not clamped back."""
    tall = "case.tank=[1.0, 1.0]"
    ref = _sim(HYDROSTATIC, f"boundary={boundary.replace(', dry_start: true', '')}", tall, H2)
    sim = _sim(HYDROSTATIC, f"boundary={boundary}", tall, H2)
    pa, s = sim.particles, sim.scales
    ra = ref.particles
    order = np.argsort(ra.pid)
    rho_ref = ra.rho[order][np.argsort(np.argsort(pa.pid))]
    wall = pa.tag == DUMMY
    x, y = pa.pos
    floor_under_water = wall & (y < 0) & (x > 0.3) & (x < 0.7)
    first_row = ((x < 0) & (x > -s.dx)) | ((x > 1.0) & (x < 1.0 + s.dx))
    dry_side = wall & first_row & (y > 0.5 + s.support_radius) & (y < 0.9)
    assert floor_under_water.sum() > 10 and dry_side.sum() > 20
    np.testing.assert_array_equal(pa.rho[floor_under_water], rho_ref[floor_under_water])
    deficit = 1.0 - pa.rho[dry_side] / s.rho0
    # beside the dry part of a side wall, the dry sites are the lattice half plane inside the
    # tank: x_j = (i + ½)dx, i ≥ 0, seen from the first row at dx/2 behind the face
    i, k = np.meshgrid(np.arange(0, 4), np.arange(-4, 5))
    r = np.hypot((i + 1.0) * s.dx, k * s.dx)
    half_plane = (sim.plan.components["kernel"].w(r.ravel(), s.h, 2) * s.dx**2).sum()
    assert 0.25 < half_plane < 0.4  # measured 0.3146 (Wendland C2, h = 2 dx)
    np.testing.assert_allclose(deficit, half_plane, rtol=1e-12)
    sim.integrator.step(sim, 1e-5)
    sim.update_pressure()
    pa = sim.particles
    lowered = (pa.tag == DUMMY) & (pa.rho < s.rho0)
    assert lowered.sum() >= dry_side.sum() and np.all(pa.p[lowered] == 0.0)


def test_dry_start_needs_a_pressure_clamp():
    from sphkit.config import ConfigError

    with pytest.raises(ConfigError, match="dry_start"):
        load_config(HYDROSTATIC, ["boundary={kind: dummy, dry_start: true}"])
    with pytest.raises(ConfigError, match="dry_start"):
        load_config(HYDROSTATIC, ["boundary={kind: coupled_dynamic, dummy_fields: interpolate, dry_start: true}"])


@pytest.mark.parametrize("boundary", ["{kind: dummy, clamp_at: pressure, dry_start: true}",
                                      pytest.param("{kind: coupled_dynamic, dry_start: true}",
                                                   marks=pytest.mark.slow)])
def test_dry_walls_enter_kgc_and_filters_at_rho0(boundary):
    """A dry-started wall's density carries its dry offset (below ρ0 above the water): KGC takes
    its volume as m/ρ0 and the Shepard filter its density as ρ0, as for walls that start at ρ0.
    After a step and the filter, the fluid beside the dry walls at the water line is as
    without ``dry_start`` (ρ0 walls above the water), not pulled towards the offset density."""
    sets = ["case.tank=[1.0, 1.0]", "corrector={kind: kgc}", "density_filter={kind: shepard, every: 1}"]
    ref = _sim(HYDROSTATIC, f"boundary={boundary.replace(', dry_start: true', '')}", *sets)
    sim = _sim(HYDROSTATIC, f"boundary={boundary}", *sets)
    pa, s = sim.particles, sim.scales
    dry = (pa.tag == DUMMY) & (pa.rho < s.rho0 * (1 - 1e-6))
    assert dry.sum() > 20
    assert s.wall_volume_floor == s.rho0 and ref.scales.wall_volume_floor == -np.inf
    for one in (ref, sim):
        one.integrator.step(one, 1e-7)  # an evaluation: the KGC pass
        one.after_step()  # the filter (every step)
    kgc_vol = pa.kgc_vol[dry & (pa.rho < s.rho0)]
    np.testing.assert_allclose(kgc_vol, pa.mass[dry & (pa.rho < s.rho0)] / s.rho0, rtol=1e-12)

    def water_line(one):
        p = one.particles
        x, y = p.pos
        sel = (p.tag == FLUID) & (y > 0.5 - 3 * s.dx) & ((x < 3 * s.dx) | (x > 1.0 - 3 * s.dx))
        return np.sort(p.rho[sel])

    near, near_ref = water_line(sim), water_line(ref)
    assert near.size > 10
    np.testing.assert_allclose(near, near_ref, rtol=2e-4)
