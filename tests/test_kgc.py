"""Kernel gradient correction (``corrector: {kind: kgc}``), Bonet & Lok (1999) eqs. 42/45.

Properties checked:

* the numpy reference :func:`sphkit.physics.correctors.kgc_matrix` makes the SPH gradient of
  any linear field exact, in 2-D and 3-D, on randomly perturbed lattices, also next to a
  lattice of dummy wall layers;
* on the unperturbed lattice L = I/m with m the kernel's lattice gradient moment;
* the compiled 2-D pass writes the same L (and the same fallback flags) as the reference, and
  the rates pass uses it where ``apply_to`` says;
* the fallback triggers at a free-surface corner and at an isolated particle, never inside;
* a short dam break with KGC runs and writes ``kgc_fallback_count``; the plan lists the pass,
  and ``corrector: none`` compiles no KGC code.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sphkit
from sphkit.config import ConfigError, load_config, validate_config
from sphkit.engine import Simulation
from sphkit.particles import FLUID, REPULSIVE
from sphkit.physics.correctors import KGC, NoCorrector, gradient_moment, kgc_matrix
from sphkit.physics.kernels import CubicSpline, QuinticSpline, WendlandC2, WendlandC4
from sphkit.scheduler import build_plan
from sphkit.testing.kernels import lattice_gradient_moment

CONFIG = Path(__file__).parents[1] / "configs" / "dam_break.yaml"
KERNELS = {k.kind: k for k in (CubicSpline(), QuinticSpline(), WendlandC2(), WendlandC4())}
HYP = settings(deadline=None, max_examples=40)


# --- numpy reference ------------------------------------------------------------------------
def _grid(dim: int, n: int) -> np.ndarray:
    ax = np.arange(-n, n + 1, dtype=np.float64)
    return np.array(list(itertools.product(ax, repeat=dim))).reshape(-1, dim)


def _linear_gradient_error(x, V, i, kernel, h, L, g) -> float:
    """|Σ_j V_j (f_j − f_i) L ∇_i W_ij − g| / |g| for f = c + g·x."""
    dim = x.shape[1]
    f = 3.7 + x @ g
    xji = x - x[i]
    r = np.sqrt(np.einsum("ja,ja->j", xji, xji))
    k = (r > 0.0) & (r < kernel.support * h)
    grad = (np.asarray(kernel.dwdr(r[k], h, dim)) / r[k])[:, None] * (-xji[k])
    est = L @ np.einsum("j,j,ja->a", V[k], f[k] - f[i], grad)
    return float(np.linalg.norm(est - g) / np.linalg.norm(g))


def _perturbed_lattice(rng, dim, dx, h, kernel, perturb, vol_noise=0.2):
    """Particle 0 and every lattice neighbour within reach, all jittered by ≤ perturb·dx,
    volumes dx^d·(1 ± vol_noise)."""
    n = int(math.ceil(kernel.support * h / dx + perturb)) + 1
    X = _grid(dim, n)
    X = X[np.argsort(np.einsum("ja,ja->j", X, X), kind="stable")]  # the origin first
    X = (X + rng.uniform(-perturb, perturb, X.shape)) * dx
    V = dx**dim * rng.uniform(1.0 - vol_noise, 1.0 + vol_noise, X.shape[0])
    return X, V


lattice_params = dict(
    seed=st.integers(0, 2**32 - 1),
    kind=st.sampled_from(sorted(KERNELS)),
    h_over_dx=st.floats(1.2, 2.0),
    perturb=st.floats(0.0, 0.3),
    dx=st.floats(1e-3, 1.0),
)


@pytest.mark.parametrize("dim", [2, 3])
@HYP
@given(**lattice_params)
def test_linear_gradient_exact_perturbed_lattice(dim, seed, kind, h_over_dx, perturb, dx):
    rng = np.random.default_rng(seed)
    kernel = KERNELS[kind]
    h = h_over_dx * dx
    x, V = _perturbed_lattice(rng, dim, dx, h, kernel, perturb)
    L = kgc_matrix(x, V, 0, kernel, h)
    g = rng.normal(size=dim)
    assert _linear_gradient_error(x, V, 0, kernel, h, L, g) < 1e-10
    M = gradient_moment(x, V, 0, kernel, h)
    np.testing.assert_allclose(L @ M, np.eye(dim), atol=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
@HYP
@given(**lattice_params, row=st.integers(0, 2))
def test_linear_gradient_exact_next_to_dummy_layers(dim, seed, kind, h_over_dx, perturb, dx, row):
    """Half-space: fluid (jittered) at y > 0, unjittered wall lattice layers at y < 0 filling
    the support (as the dummy boundary lays them), all neighbours; particle i in fluid row
    ``row`` next to the wall."""
    rng = np.random.default_rng(seed)
    kernel = KERNELS[kind]
    h = h_over_dx * dx
    n = int(math.ceil(kernel.support * h_over_dx)) + 2
    X = _grid(dim, n) + 0.5  # cell centres: layers at ±(k + ½)
    fluid = X[:, 1] > 0.0
    xi = np.zeros(dim)
    xi[1] = row + 0.5
    X[fluid] += rng.uniform(-perturb, perturb, (int(fluid.sum()), dim))
    k_i = int(np.argmin(np.einsum("ja,ja->j", X - xi, X - xi)))
    x = X * dx
    V = dx**dim * np.where(fluid, rng.uniform(0.8, 1.2, X.shape[0]), rng.uniform(0.95, 1.05, X.shape[0]))
    L = kgc_matrix(x, V, k_i, kernel, h)
    g = rng.normal(size=dim)
    assert _linear_gradient_error(x, V, k_i, kernel, h, L, g) < 1e-10


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("h_over_dx", [1.3, 2.0])
@pytest.mark.parametrize("kind", sorted(KERNELS))
def test_unperturbed_lattice_isotropic(kind, h_over_dx, dim, validation_report):
    kernel = KERNELS[kind]
    dx = 0.01
    x, V = _perturbed_lattice(np.random.default_rng(0), dim, dx, h_over_dx * dx, kernel, 0.0, 0.0)
    L = kgc_matrix(x, V, 0, kernel, h_over_dx * dx)
    m = float(lattice_gradient_moment(kernel, dim, h_over_dx)[0, 0])
    off = L - np.diag(np.diag(L))
    assert np.abs(off).max() < 1e-12
    np.testing.assert_allclose(np.diag(L), 1.0 / m, rtol=1e-12)
    validation_report({"kernel": kind, "dim": dim, "h/dx": h_over_dx, "m": f"{m:.6f}",
                       "L_diag = 1/m": f"{1.0 / m:.6f}"})
    if kind == "wendland_c2" and dim == 2:
        assert abs(m - {1.3: 0.9739, 2.0: 0.9992}[h_over_dx]) < 1e-4


# --- component / plan -----------------------------------------------------------------------
def test_component_contract():
    assert not NoCorrector().active
    assert KGC().active
    k = KGC()
    assert k.apply_to == "both" and k.min_det == 0.8
    plan = build_plan(load_config(CONFIG, ["output.path=x.nc"]))
    assert NoCorrector().wcsph_terms(plan.scales) == []
    (term,) = k.wcsph_terms(plan.scales)
    assert term.arrays == {"kgc_L": (4, np.float64), "kgc_fallback": (False, np.int8),
                           "kgc_vol": (False, np.float64)}
    assert set(term.diagnostics) == {"kgc_fallback_count"}
    assert term.fields == {
        "kgc_fallback": ("kgc_fallback", "1", "1 where KGC fell back to the raw gradient")}
    (ps,) = term.passes
    assert ps.phase == "corrections" and "prange" in ps.source
    with pytest.raises(ConfigError):
        validate_config({"case": {"kind": "dam_break_2d", "dx": 0.05},
                         "corrector": {"kind": "kgc", "min_det": 0.0},
                         "integrator": {"kind": "predictor_corrector", "t_end": 0.1},
                         "output": {"every": 0.1}})


def test_plan_lists_kgc_and_none_compiles_no_kgc(capsys):
    from sphkit.cli import main

    assert main(["plan", str(CONFIG), "--set", "corrector.kind=kgc"]) == 0
    out = capsys.readouterr().out
    assert "kgc: fluid: KGC matrix" in out
    assert "KGC L_i ∇W in continuity and momentum" in out
    plan = build_plan(load_config(CONFIG, ["corrector.kind=kgc"]))
    assert [s[1] for s in plan.stages].index("kgc") < [s[1] for s in plan.stages].index("rates")
    assert "kgc_matrix_pass" in plan.pass_source.source
    none = build_plan(load_config(CONFIG))
    assert "kgc" not in none.pass_source.source.lower()
    assert "kgc" not in none.describe().lower()


# --- the compiled 2-D pass ------------------------------------------------------------------
def _scene(apply_to="both", boundary=None, min_det=0.5, **case):
    # the pass-against-reference tests use min_det = 0.5 (their thresholds are stated for
    # it); the default, 0.8, is tested by test_default_min_det_keeps_second_surface_row
    corrector = {"kind": "kgc", "apply_to": apply_to}
    if min_det is not None:
        corrector["min_det"] = min_det
    data = {
        "name": "kgc_scene",
        "case": {"kind": "dam_break_2d", "dx": 0.025, "column": [0.5, 0.5], "tank": [1.0, 0.7], **case},
        "kernel": {"kind": "wendland_c2", "h_factor": 1.3},
        "corrector": corrector,
        "integrator": {"kind": "predictor_corrector", "t_end": 0.01},
        "output": {"every": 0.01, "path": "unused.nc"},
        "run": {"progress": False},
    }
    if boundary:
        data["boundary"] = boundary
    return Simulation(validate_config(data))


@pytest.fixture(scope="module")
def scene():
    sim = _scene()
    sim.base_pos = sim.particles.in_id_order("pos").copy()  # (n, 2), id order
    sim.base_rho = sim.particles.in_id_order("rho").copy()
    return sim


def _reset(sim, jitter=None, rho=None):
    """Positions (and densities) back to the initial ones in id order, fluid jittered."""
    pa = sim.particles
    pos = sim.base_pos.copy()
    if jitter is not None:
        fluid_ids = np.flatnonzero(sim.particles.in_id_order("tag") == FLUID)
        pos[fluid_ids] += jitter[: fluid_ids.size]
    pa.pos[:] = pos[pa.pid].T
    pa.rho[:] = sim.base_rho[pa.pid] if rho is None else rho
    pa.vel[:] = 0.0


def _lattice_det_ref(sim) -> float:
    kernel = sim.plan.components["kernel"]
    m = lattice_gradient_moment(kernel, 2, sim.scales.h / sim.scales.dx)[0, 0]
    return float(m * m)


@settings(deadline=None, max_examples=6)
@given(seed=st.integers(0, 2**32 - 1), perturb=st.floats(0.0, 0.3))
def test_compiled_matrix_matches_reference(scene, seed, perturb):
    sim = scene
    rng = np.random.default_rng(seed)
    dx, h = sim.scales.dx, sim.scales.h
    _reset(sim, rng.uniform(-perturb, perturb, (sim.n_fluid, 2)) * dx)
    sim.evaluate()
    pa = sim.particles
    kernel = sim.plan.components["kernel"]
    x, V = pa.pos.T, pa.mass / pa.rho
    det_min = sim.config.corrector.min_det * _lattice_det_ref(sim)
    g = rng.normal(size=2)
    checked = 0
    for i in np.flatnonzero(pa.tag == FLUID):
        M = gradient_moment(x, V, i, kernel, h)
        det = np.linalg.det(M)
        L_c = pa.kgc_L[:, i].reshape(2, 2)
        if abs(det - det_min) > 1e-9 * det_min:  # away from the threshold, the flags agree
            assert pa.kgc_fallback[i] == (0 if det > det_min else 1), (i, det, det_min)
        if pa.kgc_fallback[i]:
            np.testing.assert_array_equal(L_c, np.eye(2))
            continue
        L = np.linalg.inv(M)
        np.testing.assert_allclose(L_c, L, rtol=1e-10, atol=1e-10 * np.abs(L).max())
        assert _linear_gradient_error(x, V, i, kernel, h, L_c, g) < 1e-10
        checked += 1
    assert checked > 0.8 * sim.n_fluid


def test_compiled_unperturbed_interior_is_isotropic(scene):
    sim = scene
    _reset(sim, rho=sim.scales.rho0)  # V_j = dx² exactly
    sim.evaluate()
    pa = sim.particles
    m = math.sqrt(_lattice_det_ref(sim))
    R = sim.scales.support_radius
    col_w, col_h = sim.config.case.column
    fluid = pa.tag == FLUID
    # full support: the fluid lattice continued by the wall layers (left wall, floor, corner)
    interior = fluid & (pa.pos[0] < col_w - R) & (pa.pos[1] < col_h - R)
    assert interior.sum() > 150
    L = pa.kgc_L[:, interior]
    assert np.abs(L[1]).max() < 1e-12 and np.abs(L[2]).max() < 1e-12
    np.testing.assert_allclose(L[[0, 3]] * m, 1.0, rtol=1e-10)
    assert not pa.kgc_fallback[interior].any()


def test_compiled_fallback_corner_isolated_not_interior(scene):
    sim = scene
    dx = sim.scales.dx
    col_w, col_h = sim.config.case.column
    pid_ord = sim.particles.in_id_order("pos")
    fluid_ids = np.flatnonzero(sim.particles.in_id_order("tag") == FLUID)
    # the free-surface corner (top right of the column) and one particle moved far from all
    corner = fluid_ids[np.argmin(np.hypot(pid_ord[fluid_ids, 0] - (col_w - dx / 2),
                                          pid_ord[fluid_ids, 1] - (col_h - dx / 2)))]
    lone = fluid_ids[np.argmin(np.hypot(pid_ord[fluid_ids, 0] - 0.25, pid_ord[fluid_ids, 1] - 0.25))]
    _reset(sim)
    pa = sim.particles
    k_lone = int(np.flatnonzero(pa.pid == lone)[0])
    pa.pos[:, k_lone] = (0.85, 0.6)
    sim.evaluate()
    pa = sim.particles
    flag = dict(zip(pa.pid.tolist(), pa.kgc_fallback.tolist()))
    assert flag[corner] == 1 and flag[lone] == 1
    k_lone = int(np.flatnonzero(pa.pid == lone)[0])
    np.testing.assert_array_equal(pa.kgc_L[:, k_lone], [1.0, 0.0, 0.0, 1.0])
    R = sim.scales.support_radius
    fluid = pa.tag == FLUID
    inside = fluid & (pa.pos[0] < col_w - R) & (pa.pos[1] < col_h - R) & (pa.pid != lone)
    assert not pa.kgc_fallback[inside].any()
    # the top row falls back (relative det 0.39 < 0.5) except where the left wall fills in
    top = fluid & (pa.pos[1] > col_h - dx) & (pa.pos[0] > R)
    assert pa.kgc_fallback[top].all()
    (term,) = [t for t in sim.plan.terms if t.name == "kgc"]
    count = term.diagnostics["kgc_fallback_count"][2](sim)
    assert count == pa.kgc_fallback[fluid].sum() and 0 < count < 0.2 * sim.n_fluid


def test_default_min_det_keeps_second_surface_row():
    """min_det = 0.8 (default): on the unperturbed column the outermost free-surface row
    falls back (relative det 0.39), the row beneath it (0.92) and the interior keep KGC."""
    sim = _scene(min_det=None)
    assert sim.config.corrector.min_det == 0.8
    sim.evaluate()
    pa = sim.particles
    dx, R = sim.scales.dx, sim.scales.support_radius
    col_w, col_h = sim.config.case.column
    fluid = pa.tag == FLUID
    away_from_right = pa.pos[0] < col_w - R
    top = fluid & (pa.pos[1] > col_h - dx) & away_from_right & (pa.pos[0] > R)
    second = fluid & (pa.pos[1] > col_h - 2 * dx) & (pa.pos[1] < col_h - dx) & away_from_right
    inside = fluid & (pa.pos[1] < col_h - 2 * dx) & away_from_right
    assert top.sum() > 5 and second.sum() > 5 and inside.sum() > 100
    assert pa.kgc_fallback[top].all()
    assert not pa.kgc_fallback[second].any()
    assert not pa.kgc_fallback[inside].any()


def _raw_and_corrected(sim, i):
    """(j, m_j, raw ∇_i W_ij, L_i ∇_i W_ij) over the neighbours of i."""
    pa = sim.particles
    kernel = sim.plan.components["kernel"]
    h = sim.scales.h
    xij = pa.pos[:, [i]] - pa.pos
    r = np.hypot(xij[0], xij[1])
    j = np.flatnonzero((r > 0.0) & (r < kernel.support * h))
    g = np.asarray(kernel.dwdr(r[j], h, 2)) / r[j] * xij[:, j]
    return j, pa.mass[j], g, pa.kgc_L[:, i].reshape(2, 2) @ g


@pytest.mark.parametrize("apply_to", ["both", "continuity", "momentum"])
def test_rates_pass_uses_corrected_gradient(apply_to, scene):
    sim = scene if apply_to == "both" else _scene(apply_to)
    if apply_to != "both":
        sim.base_pos = sim.particles.in_id_order("pos").copy()
        sim.base_rho = sim.particles.in_id_order("rho").copy()
    rng = np.random.default_rng(7)
    rho0 = sim.scales.rho0
    # 1) uniform ρ, linear v = A x + b: the corrected continuity sum is exactly −ρ0 tr A
    _reset(sim, rng.uniform(-0.2, 0.2, (sim.n_fluid, 2)) * sim.scales.dx, rho=rho0)
    A = rng.normal(size=(2, 2))
    pa = sim.particles
    pa.vel[:] = A @ pa.pos + np.array([[0.3], [-0.1]])
    sim.evaluate()
    pa = sim.particles
    ok = np.flatnonzero((pa.tag == FLUID) & (pa.kgc_fallback == 0))
    assert ok.size > 0.8 * sim.n_fluid
    for i in ok[::7]:
        j, mj, g, gl = _raw_and_corrected(sim, i)
        gc = gl if apply_to in ("both", "continuity") else g
        ref = np.sum(mj * np.einsum("aj,aj->j", pa.vel[:, [i]] - pa.vel[:, j], gc))
        assert abs(pa.drho[i] - ref) < 1e-10 * rho0 * np.abs(A).max()
        if apply_to != "momentum":
            assert abs(pa.drho[i] + rho0 * np.trace(A)) < 1e-9 * rho0 * np.abs(A).max()
    # 2) at rest (Π = 0) with varied ρ: the momentum sum −Σ m_j (p_i/ρ_i² + p_j/ρ_j²) G + g
    _reset(sim, rng.uniform(-0.2, 0.2, (sim.n_fluid, 2)) * sim.scales.dx,
           rho=rho0 * rng.uniform(1.0, 1.01, sim.n_total))
    sim.evaluate()
    pa = sim.particles
    gvec = np.array(sim.scales.gravity)
    ok = np.flatnonzero((pa.tag == FLUID) & (pa.kgc_fallback == 0))
    for i in ok[::7]:
        j, mj, g, gl = _raw_and_corrected(sim, i)
        gm = gl if apply_to in ("both", "momentum") else g
        pij = pa.p[i] / pa.rho[i] ** 2 + pa.p[j] / pa.rho[j] ** 2
        ref = -np.sum(mj * pij * gm, axis=1) + gvec
        scale = np.sum(np.abs(mj * pij * gm))
        np.testing.assert_allclose(pa.acc[:, i], ref, rtol=0, atol=1e-10 * scale)


def test_coupled_dynamic_walls_repulsive_row_left_out():
    """CDSBT walls: the REPULSIVE face row takes no part in the SPH sums, so it is left out of
    M too, and the corrected continuity sum stays exact for linear v next to the walls."""
    sim = _scene(boundary={"kind": "coupled_dynamic"})
    sim.base_pos = sim.particles.in_id_order("pos").copy()
    sim.base_rho = sim.particles.in_id_order("rho").copy()
    assert "kgc_vol[i] = 0.0 if tag[i] == REPULSIVE" in sim.plan.pass_source.source
    rng = np.random.default_rng(3)
    rho0, dx, h = sim.scales.rho0, sim.scales.dx, sim.scales.h
    _reset(sim, rng.uniform(-0.2, 0.2, (sim.n_fluid, 2)) * dx, rho=rho0)
    A = rng.normal(size=(2, 2))
    pa = sim.particles
    pa.vel[:] = A @ pa.pos
    sim.evaluate()
    pa = sim.particles
    kernel = sim.plan.components["kernel"]
    R = sim.scales.support_radius
    fluid = pa.tag == FLUID
    near_wall = (fluid & ((pa.pos[0] < R) | (pa.pos[1] < R))
                 & (pa.pos[0] < 0.5 - R) & (pa.pos[1] < 0.5 - R))
    assert near_wall.sum() > 40 and not pa.kgc_fallback[near_wall].any()
    sph = pa.tag != REPULSIVE
    x, V = pa.pos.T[sph], (pa.mass / pa.rho)[sph]
    idx = np.cumsum(sph) - 1
    for i in np.flatnonzero(near_wall):
        np.testing.assert_allclose(pa.kgc_L[:, i].reshape(2, 2), kgc_matrix(x, V, idx[i], kernel, h),
                                   rtol=1e-10, atol=1e-12)
        assert abs(pa.drho[i] + rho0 * np.trace(A)) < 1e-9 * rho0 * np.abs(A).max()


# --- a short dam break run ------------------------------------------------------------------
def test_dam_break_run_writes_fallback_count(tmp_path):
    out = tmp_path / "db_kgc.nc"
    cfg = load_config(CONFIG, ["corrector.kind=kgc", "case.dx=0.05", "integrator.t_end=0.05",
                               "output.every=0.025", f"output.path={out}", "run.progress=false"])
    sim = Simulation(cfg)
    summary = sim.run(progress=False)
    assert summary["stopped"] is None and summary["frames"] == 3
    with sphkit.open_run(out) as ds:
        count = ds["kgc_fallback_count"].values
        assert count.shape == (3,)
        assert np.all(count > 0) and np.all(count < 0.2 * sim.n_fluid)
        assert ds["kgc_fallback_count"].attrs.get("units") == "1"
        flags = ds["kgc_fallback"].values  # (time, particle)
        assert flags.shape == (3, sim.n_total) and set(np.unique(flags)) <= {0, 1}
        np.testing.assert_array_equal(flags.sum(axis=1), count)
        assert ds["kgc_fallback"].attrs.get("long_name") == "1 where KGC fell back to the raw gradient"
