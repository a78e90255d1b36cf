"""The term contract: vector notation, the vocabulary check and the phase order of passes."""

from __future__ import annotations

import numpy as np
import pytest

from sphkit.codegen import expand_vectors
from sphkit.physics.vocabulary import SYMBOLS, TermError, check_terms, vocabulary_table
from sphkit.physics.wcsph import PassSpec, Term, check_phase_order


# ----------------------------------------------------------------------------- notation
def test_free_index_statement_repeats_per_component():
    assert expand_vectors("acc_i[k] += fr * x_ij[k]\n", 3).split() == (
        "acc_i_0 += fr * x_ij_0 acc_i_1 += fr * x_ij_1 acc_i_2 += fr * x_ij_2".split())
    assert expand_vectors("acc_i[k] += fr * x_ij[k]\n", 2).count("+=") == 2


def test_dot_sum_loops_and_arrays():
    src = """
def f(pos, kgc_L, i):
    x[k] = pos[k, i]
    r2 = dot(x, x)
    for a in dims:
        for b in dims:
            l[a, b] = kgc_L[a * dim + b, i]
    s = sum(l[m, m] for m in dims)
"""
    out = expand_vectors(src, 3)
    assert "x_2 = pos[2, i]" in out  # arrays (function arguments) keep their subscripts
    assert "r2 = x_0 * x_0 + x_1 * x_1 + x_2 * x_2" in out
    assert "l_1_2 = kgc_L[1 * 3 + 2, i]" in out
    assert "s = l_0_0 + l_1_1 + l_2_2" in out
    # and it is valid Python for numba
    compile(out, "<generated>", "exec")


def test_same_snippet_evaluates_the_same_physics_in_2d_and_3d():
    """A vector-notation snippet computes the d-dimensional dot product and update."""
    snippet = "acc[k] = acc[k] + s * (x[k] - y[k])\nr2 = dot(x, y)\n"
    for dim in (2, 3):
        env = {"x": np.arange(1.0, dim + 1), "y": np.full(dim, 2.0), "acc": np.zeros(dim), "s": 3.0}
        exec(expand_vectors(snippet, dim, arrays=("x", "y", "acc")), env)
        np.testing.assert_allclose(env["acc"], 3.0 * (np.arange(1.0, dim + 1) - 2.0))
        assert env["r2"] == pytest.approx(2.0 * sum(range(1, dim + 1)))


# ----------------------------------------------------------------------------- vocabulary
def _check(*terms):
    for n, t in enumerate(terms):
        t.component = t.component or f"boundary=plugin{n}"
    check_terms(list(terms), sound_speed=True)


def test_a_valid_plugin_term_passes():
    _check(Term("wall_push", args=("push_p",), params={"push_p": (1.0,)}, branch_free=True,
                code={"fluid_pair_pre": "push = push_p[0] if tag[j] == REPULSIVE else 0.0\n"
                                        "acc_i[k] += push * x_ij[k]\nm_j = 0.0 if tag[j] == REPULSIVE else m_j"}))


@pytest.mark.parametrize("code, point, words", [
    ("acc_i[k] += rx * r", "fluid_pair_pre", ["unknown symbol 'rx'", "fluid_pair_pre"]),
    ("gx = gradW[0]", "fluid_pair_pre", ["'gradW'", "readable at ['fluid_grad'"]),
    ("gradc[k] = gradW[k]", "fluid_pair_pre", ["assigns 'gradc'", "writable at ['fluid_grad']"]),
    ("m_j = 0.0", "fluid_momentum", ["assigns 'm_j'", "writable at ['fluid_pair_pre']"]),
    ("x_ij[k] = 0.0", "fluid_grad", ["assigns 'x_ij'", "read-only"]),
    ("acc_i[k] = 0.0", "fluid_final", ["with '='", "use += or -="]),
    ("pij = 0.0", "fluid_momentum", ["'pij'", "+= or -="]),
    ("rho[i] = 1.0", "fluid_final", ["particle array 'rho'"]),
    ("cx = 1", "fluid_i", ["local of the pass template"]),
    ("x = 1", "fluid_everywhere", ["unknown insertion point"]),
])
def test_violations_name_component_point_and_symbol(code, point, words):
    with pytest.raises(TermError) as e:
        _check(Term("bad_term", code={point: code}, component="boundary=mine"))
    msg = str(e.value)
    assert "term 'bad_term' of boundary=mine" in msg
    for w in words:
        assert w in msg


def test_clashing_temporaries_and_declarations():
    a = Term("a", code={"fluid_pair_pre": "tmp = r * 2.0"}, component="boundary=one")
    b = Term("b", code={"fluid_momentum": "tmp = r * 3.0\npij += tmp"}, component="viscosity=two")
    with pytest.raises(TermError, match=r"both use the temporary 'tmp'"):
        _check(a, b)
    p1 = Term("a", params={"shared": (1.0,)}, component="boundary=one")
    p2 = Term("b", params={"shared": (2.0,)}, component="viscosity=two")
    with pytest.raises(TermError, match=r"parameter 'shared', which term 'a' of boundary=one"):
        _check(p1, p2)
    a1 = Term("a", arrays={"extra": (False, np.float64)}, component="boundary=one")
    a2 = Term("b", arrays={"extra": (True, np.float64)}, component="viscosity=two")
    with pytest.raises(TermError, match=r"array 'extra'"):
        _check(a1, a2)
    with pytest.raises(TermError, match=r"argument 'nowhere'"):
        _check(Term("c", args=("nowhere",), component="eos=three"))


def test_temporaries_carry_across_points_of_one_term():
    _check(Term("t", code={"fluid_i": "t_scale = rho_i * 2.0",
                           "fluid_momentum": "pij += t_scale * r2",
                           "fluid_final": "drho_i += t_scale"}))


def test_generate_checks_before_numba_sees_the_code(monkeypatch):
    from sphkit.config.loading import load_config
    from sphkit.physics.viscosity import Artificial
    from sphkit.scheduler import build_plan

    def bad_terms(self, scales):
        return [Term("broken_visc", code={"fluid_momentum": "pij += vvx * rx"})]

    monkeypatch.setattr(Artificial, "wcsph_terms", bad_terms)
    with pytest.raises(TermError, match=r"term 'broken_visc' of viscosity=artificial reads unknown symbol"):
        build_plan(load_config("configs/dam_break.yaml"))


def test_table_lists_every_symbol():
    table = vocabulary_table()
    for s in SYMBOLS:
        assert f"`{s.name}" in table


# ----------------------------------------------------------------------------- phases
def _spec(name, phase, source, args):
    return PassSpec(name, name, source, args, phase, name)


def test_phase_order_rejects_a_pass_reading_a_field_written_later():
    reader = _spec("reader", "corrections", "def reader(rho, vol):\n    vol[0] = rho[0]\n", ("rho", "vol"))
    writer = _spec("writer", "post_rates", "def writer(rho, p, pr2):\n    rho[0] = 1.0\n    p[0] = 0.0\n"
                   "    pr2[0] = 0.0\n", ("rho", "p", "pr2"))
    with pytest.raises(ValueError, match=r"pass 'reader' \(phase corrections\) reads \['rho'\].*'writer'"):
        check_phase_order([reader, writer])
    # in the other phase order it is fine, and the passes are sorted by phase
    early = _spec("writer", "wall_fields", writer.source, writer.args)
    assert [p.name for p in check_phase_order([reader, early])] == ["writer", "reader"]


def test_a_pass_that_changes_density_must_update_pressure():
    bad = _spec("walls", "wall_fields", "def walls(rho, p):\n    rho[0] = 1.0\n    p[0] = 1.0\n", ("rho", "p"))
    with pytest.raises(ValueError, match="assigns rho but not p and pr2"):
        check_phase_order([bad])


def test_kgc_and_adami_walls_read_fields_of_the_current_evaluation():
    """With Adami walls and KGC, the wall pass (phase wall_fields) runs before KGC
    (corrections), so the KGC volumes V = m/ρ of the walls and the rates pass's p/ρ² of the
    walls are those the wall pass computed in this same evaluation."""
    from sphkit.config.loading import load_config
    from sphkit.engine import Simulation

    cfg = load_config("configs/hydrostatic_tank.yaml", overrides=[
        "case.dx=0.05", "boundary.kind=dummy", "boundary.pressure=adami", "corrector.kind=kgc",
        "integrator.t_end=0.01"])
    sim = Simulation(cfg, output_path="unused.nc")
    names = [n for _, n, _ in sim.plan.stages]
    assert names.index("wall fields") < names.index("kgc") < names.index("rates")
    for _ in range(3):
        sim.integrator.step(sim, 1e-3)
    sim.evaluate()
    pa = sim.particles
    walls = pa.tag != 0
    np.testing.assert_allclose(pa.kgc_vol[walls], pa.mass[walls] / pa.rho[walls], rtol=1e-14)
    np.testing.assert_allclose(pa.pr2[walls], pa.p[walls] / pa.rho[walls] ** 2, rtol=1e-14, atol=0)
