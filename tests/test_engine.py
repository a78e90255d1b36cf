"""The run loop: reuse of the cell list between the two evaluations of a symplectic step, and
the domain the dam-break case gives the engine.

The second evaluation of a step keeps the first one's cell list when the predictor moved
every particle by less than half the cell slack (``Simulation.evaluate(moved=...)``). The
result must be the same as with a rebuild at every evaluation (to round-off: only the order
of the neighbour sums differs), and a displacement beyond the slack must force a rebuild.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sphkit.config import load_config
from sphkit.engine import Simulation

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "dam_break.yaml"
DAM_BREAK = ["case.dx=0.05", "integrator.kind=symplectic", "run.progress=false", "run.threads=1"]


def _sim(tmp_path, name):
    return Simulation(load_config(CONFIG, DAM_BREAK + [f"output.path={tmp_path / name}"]))


def _run_steps(sim, steps, dt):
    for _ in range(steps):
        sim.integrator.step(sim, dt)
        sim.t += dt
        sim.step_count += 1


def test_symplectic_reuses_cell_list_and_matches_rebuild(tmp_path):
    reuse = _sim(tmp_path, "a.nc")
    rebuild = _sim(tmp_path, "b.nc")
    always = rebuild.evaluate
    rebuild.evaluate = lambda moved=None: always()  # ignore the displacement bound
    dt = reuse.scales.dt0
    steps = 40
    builds0 = reuse.neighbour_builds
    _run_steps(reuse, steps, dt)
    _run_steps(rebuild, steps, dt)
    # one build per step, not two
    assert reuse.neighbour_builds - builds0 == steps
    assert rebuild.neighbour_builds - builds0 == 2 * steps
    for name in ("pos", "vel", "rho"):
        a, b = reuse.particles.in_id_order(name), rebuild.particles.in_id_order(name)
        scale = np.abs(b).max()
        assert np.abs(a - b).max() <= 1e-9 * scale, f"{name}: max diff {np.abs(a - b).max():.3g}"
    # the fluid has moved: the comparison is not trivial
    moved = np.abs(reuse.particles.in_id_order("pos") - reuse.particles.in_id_order("pos0")).max()
    assert moved > 0


def test_displacement_beyond_half_slack_forces_rebuild(tmp_path):
    sim = _sim(tmp_path, "c.nc")
    limit = 0.5 * sim.grid.slack(sim.scales.support_radius)
    assert limit > 0
    sim.evaluate()  # a build: nothing moved since
    n = sim.neighbour_builds
    sim.evaluate(moved=0.4 * limit)
    sim.evaluate(moved=0.4 * limit)
    assert sim.neighbour_builds == n  # 0.8 of the limit in total: kept
    sim.evaluate(moved=0.4 * limit)
    assert sim.neighbour_builds == n + 1  # 1.2 of the limit: rebuilt
    sim.evaluate(moved=0.4 * limit)
    assert sim.neighbour_builds == n + 1  # the count restarts at the build
    sim.evaluate()
    assert sim.neighbour_builds == n + 2  # no bound given: always rebuilt


def test_dam_break_domain_leaves_room_for_the_run_up_jet():
    """The open top of the dam-break domain: a jet launched at the surge speed 2√(gH) rises
    2H above the walls; the default headroom is 3H, and it is configurable."""
    from sphkit.geometry.lattice import WallLayer
    from sphkit.particles import DUMMY
    from sphkit.physics.cases import DamBreak2D

    layers = [WallLayer(offset=0.05, spacing=0.1, tag=DUMMY)]
    case = DamBreak2D(dx=0.1, column=(1.0, 2.0), tank=(4.0, 3.0))
    geo = case.build(layers)
    assert geo.domain_hi[1] == 3.0 + 3 * 2.0
    surge = 2.0 * (case.gravity * 2.0) ** 0.5
    assert geo.domain_hi[1] - 3.0 > surge**2 / (2 * case.gravity)
    assert DamBreak2D(dx=0.1, headroom=0.5).build(layers).domain_hi[1] == 3.5


@pytest.mark.slow  # two full compilations of the passes, ~60 s: in CI's slow step
def test_near_wall_loop_split_matches_single_loop(tmp_path):
    """Terms with ``pair_near_tags`` (the CDSBT and LJ wall forces) run only for fluid
    particles with such a neighbour among their candidates; every other particle takes a
    loop without that code. The rates must equal, bit for bit, those of one loop with the
    code everywhere (the force is exactly 0 for other neighbours)."""
    import dataclasses

    from sphkit.codegen import load_generated
    from sphkit.physics.wcsph import generate

    for boundary in ("coupled_dynamic", "repulsive"):
        sim = Simulation(load_config(CONFIG, DAM_BREAK + [f"output.path={tmp_path / 'n.nc'}",
                                                           f"boundary.kind={boundary}"]))
        assert any(t.pair_near_tags for t in sim.plan.terms)
        assert "n_near" in sim.plan.pass_source.source
        single_terms = [dataclasses.replace(t, pair_near_tags=()) for t in sim.plan.terms]
        single = generate(sim.plan.components, 2, single_terms)
        assert "n_near" not in single.source
        module = load_generated(single.source, single.dependencies, prefix="test_split")
        # a state where fluid presses on the walls: a few symplectic steps of the dam break
        for _ in range(30):
            sim.integrator.step(sim, sim.scales.dt0)
        sim.evaluate()
        pa = sim.particles
        split_acc, split_drho = pa.acc.copy(), pa.drho.copy()
        sim._call(module.rates_pass, sim.plan.pass_source.rates_args)
        np.testing.assert_array_equal(pa.acc, split_acc)
        np.testing.assert_array_equal(pa.drho, split_drho)
        # the comparison covers fluid closer to a wall face than its resting distance dx/2,
        # where the wall force acts
        fluid = pa.tag == 0
        near_wall = np.count_nonzero(fluid & (np.minimum(pa.pos[0], pa.pos[1]) < 0.5 * sim.scales.dx))
        assert near_wall > 0, boundary


def test_stage_breakdown_counts_the_builds_a_step_does(tmp_path):
    """The symplectic step keeps its cell list for the second evaluation: one build per step,
    which the breakdown must subtract once (not once per evaluation); every stage is timed."""
    from sphkit.benchmarking import stage_breakdown

    sim = _sim(tmp_path, "breakdown")
    out = stage_breakdown(sim, repeats=3)
    assert out["neighbour_builds_per_step"] == 1.0
    for stage in ("neighbours", "pressure_pass", "rates_pass", "stats", "step_total", "output_frame"):
        assert out[stage] > 0.0, stage
    assert out["step_total"] >= out["rates_pass"]
    assert out["particles"] == sim.n_total
    assert sim.output is None  # the timing writer is closed again


@pytest.mark.slow  # a 3-D compilation and an O(N²) sum, ~20 s: in CI's slow step
def test_3d_continuity_rates_equal_a_brute_force_sum(tmp_path):
    """The 3-D rates pass (spread-block particle loop, row windows, wall rows without fluid
    skipped) gives every fluid and wall particle the continuity rate Dρ_i = Σ_j m_j v_ij·∇W_ij
    of a brute-force sum over all pairs (walls: over fluid j only), in a state where the
    fluid has moved along the walls for 40 steps."""
    from sphkit.physics.kernels import wendland_c2_fq
    from sphkit.physics.wcsph import MODE_CONTINUITY

    cfg = load_config(Path(__file__).resolve().parents[1] / "benchmarks" / "dam_break_3d.yaml",
                      ["case.dx=0.0125", "run.threads=2", f"output.path={tmp_path / 'b.nc'}"])
    sim = Simulation(cfg)
    _run_steps(sim, 40, 0.5 * sim.scales.dt0)
    sim.evaluate()
    pa = sim.particles
    inv_h, radius, dw_norm = sim.params["kp"][0], sim.params["kp"][1], sim.params["kp"][3]
    fluid = pa.tag == 0
    walls = sim.tag_mode[pa.tag] == MODE_CONTINUITY
    assert fluid.sum() > 500 and walls.sum() > 1000
    pos, vel = pa.pos.T, pa.vel.T
    fq = np.vectorize(wendland_c2_fq, otypes=[float])
    expected = np.zeros(pa.n)
    for i in np.flatnonzero(fluid | walls):
        x_ij = pos[i] - pos
        r = np.sqrt((x_ij ** 2).sum(1))
        near = (r < radius) & (fluid if walls[i] else True)
        f = dw_norm * inv_h * fq(r[near] * inv_h)
        expected[i] = (pa.mass[near] * f * ((vel[i] - vel[near]) * x_ij[near]).sum(1)).sum()
    scale = np.abs(expected[fluid]).max()
    assert np.abs(expected[walls]).max() > 1e-3 * scale  # the walls do get fluid rates
    np.testing.assert_allclose(pa.drho[fluid | walls], expected[fluid | walls], rtol=0, atol=1e-9 * scale)


def test_build_of_an_evaluation_reorders_what_a_pass_before_the_rates_reads():
    """A build at the start of an evaluation leaves drho and acc unordered (the rates pass
    overwrites both), unless a pass of an earlier phase reads one of them; a pass after
    the rates (or one that only writes it) does not count."""
    from sphkit.particles import ParticleArrays
    from sphkit.physics.wcsph import PassSpec, unread_before_rates

    def spec(phase, args, source):
        return PassSpec("p", "f", f"def f({', '.join(args)}):\n    {source}\n", args, phase, "-")

    assert unread_before_rates([]) == ("drho", "acc")
    assert unread_before_rates([spec("wall_fields", ("acc", "out"), "out[0] = acc[0, 0]")]) == ("drho",)
    assert unread_before_rates([spec("corrections", ("drho", "out"), "out[0] = drho[0]")]) == ("acc",)
    assert unread_before_rates([spec("post_rates", ("acc", "drho", "out"), "out[0] = acc[0, 0] + drho[0]")]) == ("drho", "acc")
    assert unread_before_rates([spec("fields", ("acc",), "acc[0, 0] = 1.0")]) == ("drho", "acc")

    pa = ParticleArrays(2, 4)
    pa.add("rho", np.arange(4.0))
    pa.add("acc", np.arange(8.0).reshape(2, 4))
    perm = np.array([2, 0, 3, 1])
    pa.permute(perm, skip=("acc",))
    np.testing.assert_array_equal(pa.rho, [2.0, 0.0, 3.0, 1.0])
    np.testing.assert_array_equal(pa.acc, np.arange(8.0).reshape(2, 4))
