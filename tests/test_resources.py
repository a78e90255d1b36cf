"""The size and resource estimate of a run (:mod:`sphkit.resources`): particle counts against
the scenes the scheduler builds, memory against the arrays of a real simulation, disk per
frame against the growth of real run files, the speed of an estimate for an absurd spacing,
and the guard's refusals."""

from __future__ import annotations

import math
import os
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import sphkit.neighbors
import sphkit.scheduler  # noqa: F401  (imported here, so that no timing below counts its import)
from sphkit import resources as R
from sphkit.config import load_config, validate_config
from sphkit.config.variants import load_study
from sphkit.particles import INACTIVE, INLET
from sphkit.resources import ResourceError, check_resources, estimate_resources
from sphkit.scheduler import build_plan

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
#: scaled counts against the exact ones: measured within 0.35 % (cavity walls; fluid blocks and
#: tanks are exact: their lattice formulas), asserted with margin
COUNT_TOLERANCE = 0.02


def config(name, *overrides):
    return load_config(CONFIGS / name, list(overrides))


def exact_counts(cfg):
    """(fluid, walls, inlet buffer, inlet pool) of the scene the scheduler builds."""
    g = build_plan(cfg).geometry
    tags = g.wall_tags
    buffer, pool = int((tags == INLET).sum()), int((tags == INACTIVE).sum())
    return g.fluid.shape[1], tags.size - buffer - pool, buffer, pool


def assert_counts_close(e, exact, tol=COUNT_TOLERANCE):
    nf, nw, nb, npool = exact
    assert abs(e.n_fluid - nf) <= tol * max(nf, 1), (e.n_fluid, nf)
    assert abs(e.n_wall - nw) <= tol * nw, (e.n_wall, nw)
    # inlet buffer and pool: exact, from the inlet's own formulas
    assert (e.n_inlet, e.n_inactive) == (nb, npool)


# ----------------------------------------------------------------------------- a runaway spacing
def test_a_runaway_spacing_is_estimated_in_no_time_and_refused():
    cfg = config("dam_break.yaml", "case.dx=1e-9")
    estimate_resources(config("dam_break.yaml"))  # what the estimate imports is loaded before the clock starts
    t0 = time.perf_counter()
    e = estimate_resources(cfg)
    elapsed = time.perf_counter() - t0
    assert elapsed < 1.0  # measured 0.02–0.06 s; building the 2e18 particles would never end
    assert e.n_total > 1e17  # 2 m² of water at (1e-9 m)² per particle: 2e18
    assert not e.exact and e.n_fluid == 2 * 10**18
    assert e.memory_bytes > 100 * e.n_total and e.disk_bytes > e.n_frames * 50 * e.n_total
    assert e.steps >= 1e11  # 1 s at Δt0 ≈ 5e-12 s
    assert "2.0e18" in e.describe() and "steps ≥" in e.describe()
    with pytest.raises(ResourceError) as err:
        check_resources(e, available_memory=64 * 10**9, free_disk=10**13)
    msg = str(err.value)
    for text in ("case.dx", "64 GB", "--ignore-resource-limits", "check_resources=False", "output.every",
                 "integrator.t_end", "output.path"):
        assert text in msg
    with pytest.raises(ResourceError, match="memory"):  # this machine's memory and disk
        check_resources(e)


def test_an_estimate_allocates_nothing_of_the_run_size():
    tracemalloc.start()
    try:
        for name in ("dam_break.yaml", "dam_break_3d.yaml"):
            estimate_resources(config(name, "case.dx=1e-7"))
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 100e6  # the reference scenes: ~10⁵ particles, a few tens of MB


# ----------------------------------------------------------------------------- particle counts
@pytest.mark.parametrize("name", sorted(p.name for p in CONFIGS.glob("*.yaml")
                                        if "variants" not in p.read_text()))
def test_every_shipped_config_is_counted_exactly_at_its_own_spacing(name):
    t0 = time.perf_counter()
    e = estimate_resources(config(name))
    assert time.perf_counter() - t0 < 2.0  # measured ≤ 0.35 s warm, 0.7 s with the first DXF import
    assert e.exact
    assert_counts_close(e, exact_counts(config(name)), tol=0.0)


@pytest.mark.parametrize("study", sorted(p.name for p in CONFIGS.glob("*.yaml") if "variants" in p.read_text()))
def test_every_variant_of_the_shipped_studies_is_estimated_quickly(study):
    for variant in load_study(CONFIGS / study).variants:
        # the better of two tries: a one-off pause of a long test session (2.4 s measured
        # once in a full run, for an estimate that takes 0.05 s alone) is no slow estimate;
        # an estimate that builds a full-size scene fails both
        seconds = []
        for _ in range(2):
            t0 = time.perf_counter()
            e = estimate_resources(validate_config(variant.config))
            seconds.append(time.perf_counter() - t0)
            if seconds[-1] < 2.0:
                break
        assert min(seconds) < 2.0, (variant.name, seconds)
        assert e.n_total > 0 and e.memory_bytes > R.BASE_MEMORY and e.disk_bytes > 0


@pytest.fixture
def small_references(monkeypatch):
    """The reference scenes 8× smaller, so that the scaled counts run on scenes small enough to
    build exactly here (a harder test of the scaling than the shipped sizes)."""
    for key in ("PROBE_BOX_SITES", "EXACT_PARTICLES", "REFERENCE_FLUID", "REFERENCE_WALL", "MAX_REFERENCE"):
        monkeypatch.setattr(R, key, {d: v // 8 for d, v in getattr(R, key).items()})


@pytest.mark.parametrize("name, dx", [
    ("dam_break.yaml", 0.01), ("dam_break.yaml", 0.00667),
    ("dam_break_paper_method.yaml", 0.005),
    ("jet_impact.yaml", 0.00015),
    ("hydrostatic_tank_3d.yaml", 0.00833), ("dam_break_3d.yaml", 0.0025),
    ("annular_cavity.yaml", 0.000375), ("die_cavity.yaml", 0.0005),
])
def test_scaled_counts_match_the_scenes_built(small_references, name, dx):
    # t_end short: the inlet pools (counted exactly, never built by the estimate) stay small
    cfg = config(name, f"case.dx={dx}", "integrator.t_end=0.002")
    e = estimate_resources(cfg)
    assert not e.exact and len(e.reference_dx) == 2 and min(e.reference_dx) > 1.4 * dx
    assert_counts_close(e, exact_counts(cfg))


@pytest.mark.parametrize("name, dx", [("dam_break.yaml", 0.0025), ("dam_break_3d.yaml", 0.0015),
                                      ("annular_cavity.yaml", 0.0001)])
def test_scaled_counts_at_the_shipped_reference_sizes(name, dx):
    """2-D (332 000 particles), 3-D (1.06 M) and a cavity (32 000 walls) at the shipped
    reference sizes."""
    cfg = config(name, f"case.dx={dx}", "integrator.t_end=0.001")
    e = estimate_resources(cfg)
    assert not e.exact
    assert_counts_close(e, exact_counts(cfg))


def test_a_packed_fluid_region_is_counted_without_packing_it():
    """A ring-shaped cavity filled with fluid below a level, with coupled dynamic walls: the
    scheduler packs the fluid next to the walls (1 s here), the estimate counts round(area/dx²)
    per part without packing (0.03 s)."""
    ring = {"kind": "difference", "base": {"kind": "circle", "centre": [0.0, 0.0], "radius": 0.2},
            "minus": [{"kind": "circle", "centre": [0.0, 0.0], "radius": 0.06}]}

    def scene():
        return validate_config({
            "case": {"kind": "scene", "dx": 0.01, "speed": 2.0, "depth": 0.4, "surface": 0.05,
                     "bodies": [{"kind": "cavity", "name": "mould", "geometry": ring},
                                {"kind": "fluid_region", "name": "water", "of": "mould", "level": 0.05}]},
            "boundary": {"kind": "coupled_dynamic", "repulsive_spacing": 0.5},
            "integrator": {"kind": "predictor_corrector", "t_end": 0.01}, "output": {"every": 0.005}})

    t0 = time.perf_counter()
    e = estimate_resources(scene())
    assert time.perf_counter() - t0 < 1.0
    assert e.exact
    assert_counts_close(e, exact_counts(scene()), tol=0.0)  # 717 fluid sites (the lattice fill: 664)


def test_the_tank_wall_formula_counts_the_built_walls():
    """The lattice formulas of the estimate against tank_walls / box_walls, for layers of the
    dummy and the coupled dynamic models (the face row at half spacing)."""
    for name, dx in (("dam_break.yaml", 0.013), ("hydrostatic_tank_3d.yaml", 0.0175), ("jet_impact.yaml", 0.0011)):
        for boundary in ("dummy", "coupled_dynamic"):
            cfg = config(name, f"case.dx={dx}", f"boundary.kind={boundary}")
            layers = R._layers_by_body(cfg)
            tank = next(b for b in cfg.case.bodies() if b.kind == "tank")
            built = exact_counts(cfg)[1]
            assert R._tank_wall_sites(tank, layers[tank.label()]) == built, (name, boundary)


# ----------------------------------------------------------------------------- memory and disk
@pytest.fixture(scope="module")
def short_runs(tmp_path_factory):
    """Two short runs of configs/dam_break.yaml at dx = 0.04 m (2 018 particles) over the same
    4 steps, writing 2 and 5 frames: (estimate, simulation, run-file size) of each."""
    from sphkit.engine import Simulation

    out = tmp_path_factory.mktemp("runs")
    dt0 = estimate_resources(config("dam_break.yaml", "case.dx=0.04")).dt0
    t_end = 4 * dt0 * 0.999
    runs = []
    for frames in (2, 5):
        cfg = config("dam_break.yaml", "case.dx=0.04", "run.threads=1", "run.progress=false",
                     f"integrator.t_end={t_end}", f"output.every={t_end / (frames - 1)}",
                     f"output.path={out / f'f{frames}.nc'}")
        sim = Simulation(cfg, output_path=out / f"f{frames}.nc")
        summary = sim.run(progress=False)
        assert summary["frames"] == frames
        runs.append((estimate_resources(cfg, output_path=out / f"f{frames}.nc"), sim,
                     os.path.getsize(out / f"f{frames}.nc")))
    return runs


def test_memory_estimate_matches_the_arrays_of_a_simulation(short_runs):
    e, sim, _ = short_runs[0]
    pa, cells = sim.particles, sim.cells
    real = (sum(a.nbytes for a in pa._fields.values()) + sum(a.nbytes for a in pa._scratch.values())
            + sum(getattr(cells, k).nbytes for k in ("keys", "perm", "cell_start", "fluid_start")))
    parts = e.memory_parts
    estimated = parts["particle arrays"] + parts["reordering scratch"] + parts["cell list"]
    assert e.n_total == sim.n_total
    assert abs(estimated / real - 1) < 0.05  # measured: equal
    # the rest (geometry, copies, chunk caches, interpreter) only adds
    assert e.memory_bytes > real + R.BASE_MEMORY


def test_disk_per_frame_matches_the_growth_of_the_run_file(short_runs):
    (e2, _, size2), (e5, _, size5) = short_runs
    growth = (size5 - size2) / (e5.n_frames - e2.n_frames)
    assert e2.frame_bytes == e5.frame_bytes
    # the file grows by the frame's data (the room reserved for the next frame is not in it)
    assert 0.98 * e2.frame_bytes <= growth <= 1.02 * e2.frame_bytes
    for e, size in ((e2, size2), (e5, size5)):
        assert 0.95 * size <= e.run_file_bytes <= 1.05 * size  # measured +0.3 %


def test_the_frames_and_a_lower_bound_on_the_steps(short_runs):
    e = estimate_resources(config("dam_break.yaml"))
    assert e.n_frames == 1 + math.ceil(1.0 / 0.02)  # t_end 1 s, a frame every 0.02 s
    plan = build_plan(config("dam_break.yaml"))
    assert e.dt0 == plan.scales.dt0 and e.steps == math.ceil(1.0 / plan.scales.dt0)
    _, sim, _ = short_runs[0]
    assert sim.step_count >= estimate_resources(sim.config).steps


# ----------------------------------------------------------------------------- the guard
def test_a_run_that_fits_passes_and_one_that_does_not_fit_the_disk_is_refused(tmp_path):
    e = estimate_resources(config("dam_break.yaml"), output_path=tmp_path / "new" / "run.nc")
    check_resources(e)  # 270 MB, 20 MB on disk: fits this machine
    check_resources(e, available_memory=e.memory_bytes, free_disk=e.disk_bytes)
    with pytest.raises(ResourceError) as err:
        check_resources(e, available_memory=10**12, free_disk=10**6)
    msg = str(err.value)
    assert "disk:" in msg and "memory:" not in msg
    for text in ("1 MB free", "51 frames", "output.every", "integrator.t_end", "case.dx", "output.path",
                 "--ignore-resource-limits", "check_resources=False"):
        assert text in msg
    with pytest.raises(ResourceError, match="more than the 100 MB available"):
        check_resources(e, available_memory=10**8, free_disk=10**12)


def test_free_disk_is_read_at_the_nearest_existing_directory(tmp_path):
    free, where = R.disk_free(tmp_path / "a" / "b" / "run.nc")
    assert where == tmp_path and free > 0
    (tmp_path / "run.nc").write_bytes(b"x" * 10_000)  # a run file to be replaced counts as free
    free2, _ = R.disk_free(tmp_path / "run.nc")
    assert free2 - R.disk_free(tmp_path / "other.nc")[0] == pytest.approx(10_000, abs=1e5)
    assert R.memory_available() > 0


def test_the_engine_constants_the_estimate_repeats():
    from sphkit import engine

    assert (R._NEIGHBOUR_SKIN, R._X_SLABS_3D) == (engine.NEIGHBOUR_SKIN, engine.X_SLABS_3D)
    # the cell count is that of the engine's grid
    cfg = config("dam_break_3d.yaml", "case.dx=0.01")
    e = estimate_resources(cfg)
    plan = build_plan(cfg)
    g = plan.geometry
    grid = sphkit.neighbors.CellGrid.covering(g.domain_lo, g.domain_hi, plan.scales.support_radius,
                                              skin=engine.NEIGHBOUR_SKIN, sub=engine.X_SLABS_3D)
    assert e.n_cells == grid.ncells
    assert np.isclose(e.dt0, plan.scales.dt0)
