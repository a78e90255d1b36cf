"""Smoke test of every registered kind of every slot through the compiled passes.

Every registered kind of every slot runs a short scene through the compiled passes (so
wendland_c4, quintic_spline and a plugin's kinds are compiled and run, not only
wendland_c2), in 2-D and 3-D where the kind supports it.

The kinds come from :func:`sphkit.registry.default_registry` (built-ins and installed
entry-point plugins such as sphkit-lucy), for every slot of the registry that enters a run
(the config slots and the slot ``body`` of the bodies a ``scene`` case lists), so a new kind
is covered without editing this file; there is one test per (slot, kind, dimension). The
slot ``metric`` holds post-processing of run files, not physics: its kinds are tested on
hand-made frames in ``tests/test_case_metrics.py``; the slot ``probe`` holds measurements a
run samples without changing it: its kinds run in ``tests/test_probes.py``.

Scenes:

* kinds of the config slots other than ``case``: still water in a tank, in 2-D
  (``hydrostatic_tank_2d``, 1.2 m × 0.8 m, depth 0.6 m, dx = 0.04 m: 450 fluid particles)
  and in 3-D (``hydrostatic_tank_3d``, 0.6 × 0.45 × 0.6 m, depth 0.45 m, dx = 0.05 m: 972
  fluid particles, broad and deep enough for an interior one support radius from every face
  at the quintic spline's 3.9 dx);
* case kinds of fixed dimension: the case itself, in its dimension, at the coarsest
  dx = 2^-m m that the case accepts and that gives at least :data:`MIN_FLUID` fluid
  particles, defaults elsewhere; a case of bodies (``scene``, in 2-D and 3-D): the bodies of
  the tank above, with its expected speed and depth and a hydrostatic start;
* body kinds: a ``scene`` of the tank's bodies (``fluid_block``, ``tank``), with any other
  body kind added as a submerged block on the lattice (:func:`_body_settings`); a body kind
  whose fields take no 3-D values (``solid_block`` is 2-D) is skipped in 3-D with the reason.

Every new combination of components costs one numba compilation (~5–15 s on one thread),
so the non-default kinds of the non-case slots share scenes: in each dimension they are
dealt into *rounds* (:func:`rounds`), at most one kind per slot in a round, defaults in the
other slots; the kernel slot's four non-default kinds make four rounds. With the present
kinds that is 15 compilations (2-D: default, 4 rounds, dam_break_2d, jet_impact_2d, scene;
3-D: default, 4 rounds, dam_break_3d, scene) instead of 37. A kind whose round fails is run
again alone, defaults elsewhere: its test fails if it fails alone, or if every kind of the
round runs alone (an interaction), and passes if another kind of the round fails alone
(that kind's test reports it). Generated modules are cached under ``$SPHKIT_CACHE_DIR``: a
second session takes seconds.

A run lasts ``max(MIN_STEPS, every + 1)`` initial time steps Δt0, ``every`` being the
largest period of the scene's ``filters``-phase passes, so that a density filter's pass runs.
Settings a kind needs are derived, not skipped: a kernel whose support radius
``support·h_factor·dx`` is smaller than the default kernel's gets the default kernel's
support radius (sphkit-lucy's README: h_factor 2.6 for its support of 1·h). A kind that
raises NotImplementedError while its scene is planned for a dimension is skipped there.

Checks (:func:`check_run`), each of which a broken kind can fail (the last test shows a
broken kernel that does):

* tank scenes, at t = 0 (the warm-up evaluation): the mean vertical acceleration (gravity
  included) of the interior fluid, one support radius from every face, from the free
  surface and from any solid block, is within ±:data:`BALANCE_TOLERANCE`·g of 0: the
  compiled pressure gradient balances gravity in the hydrostatic state (measured −0.01 …
  −0.045 g for the present kinds, about −2 g for a kernel gradient of the wrong sign);
* the run ends without a guard stop; at every step (recorded through ``sphkit_step_done``)
  no fluid value is non-finite, the fluid density stays within ±:data:`DENSITY_TOLERANCE`
  of ρ0 and no particle is lost; at the end every particle's position, velocity, density and
  pressure are finite, the fluid is inside the tank faces (tank scenes) or the case's
  domain box, and none is inside a wall body's solid;
* the kind is in the generated module (its header lists ``slot=kind`` and the kind's terms,
  each of its passes is a function of the module; a kernel's and an EOS's jitted functions
  are the ones the module calls) and in the step plan; a body kind's body has particles and
  is listed in the plan.
"""

from __future__ import annotations

import math
import sys
import types
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np
import pytest
from numba import njit

from sphkit.config import ConfigError, validate_config
from sphkit.config.model import SLOTS
from sphkit.engine import Simulation
from sphkit.particles import FLUID, LOST
from sphkit.physics.kernels import Kernel
from sphkit.plugins import hookimpl, make_plugin_manager
from sphkit.registry import build_registry, default_registry
from sphkit.scheduler import build_plan

#: the tank scenes of the non-case kinds, by dimension (faces x = 0 … Lx, (y = 0 … Ly,)
#: floor 0; tank = inner size [m], depth H [m], dx [m])
BASE_CASE = {
    2: {"kind": "hydrostatic_tank_2d", "dx": 0.04, "tank": [1.2, 0.8], "depth": 0.6},
    3: {"kind": "hydrostatic_tank_3d", "dx": 0.05, "tank": [0.6, 0.45, 0.6], "depth": 0.45},
}
#: the integrator of every scene that does not test an integrator kind (the slot has no default)
BASE_INTEGRATOR = "predictor_corrector"
#: fewest fluid particles of a case kind's own scene, by dimension
MIN_FLUID = {2: 200, 3: 400}
#: fewest time steps of a run
MIN_STEPS = 10
#: allowed |ρ − ρ0|/ρ0 of any fluid particle at any step [-] (the hydrostatic initial state
#: of the tanks, c0 = 10√(gH), has ρ/ρ0 − 1 ≤ gH/c0² = 1 %)
DENSITY_TOLERANCE = 0.03
#: allowed |mean vertical acceleration| of the interior fluid at t = 0, in units of g [-]
BALANCE_TOLERANCE = 0.1

REGISTRY = default_registry()
#: the registry slot that is not a config slot: its kinds enter a scene as bodies of a
#: ``scene`` case
BODY_SLOT = "body"
#: registry slots whose components never enter a run (tested elsewhere)
NOT_RUN_SLOTS = ("metric", "probe")


def base_kind(slot: str, registry=REGISTRY) -> str:
    """The kind a scene uses in ``slot`` when it does not test that slot."""
    if SLOTS.get(slot):
        return SLOTS[slot]
    if slot == "integrator" and BASE_INTEGRATOR in registry.kinds(slot):
        return BASE_INTEGRATOR
    return sorted(registry.kinds(slot))[0]


def _fixed_dim(cls):
    """A case class's dimension if it is fixed (an int class attribute), else None (e.g. the
    ``scene`` case, whose dimension is that of its bodies)."""
    d = getattr(cls, "dim", None)
    return d if isinstance(d, int) else None


def _kinds():
    """(slot, kind, dim) of every registered kind of every registry slot: a case of fixed
    dimension in it, every other kind in 2-D and 3-D."""
    out = []
    for slot in [*SLOTS, *sorted(set(REGISTRY.components) - set(SLOTS) - set(NOT_RUN_SLOTS))]:
        for kind, cls in sorted(REGISTRY.kinds(slot).items()):
            fixed = _fixed_dim(cls) if slot == "case" else None
            out += [(slot, kind, d) for d in ((fixed,) if fixed else (2, 3))]
    return out


KINDS = _kinds()


class StepRecorder:
    """A plugin recording the fluid statistics of a run after every step (``sphkit_step_done``)."""

    def __init__(self):
        self.steps = []

    @hookimpl
    def sphkit_step_done(self, run, step, time, dt):
        st = run.stats()
        self.steps.append((step, time, st.n_bad, st.rho_min, st.rho_max, st.n_lost))


def _kernel_settings(cls) -> dict:
    """A kernel's section: its defaults, with h_factor raised where its support radius
    (support·h_factor, in dx) is below the default kernel's."""
    default = REGISTRY.get("kernel", SLOTS["kernel"])()
    radius = default.support * default.h_factor
    comp = cls()
    if comp.support * comp.h_factor < radius * (1 - 1e-12):
        return {"kind": comp.kind, "h_factor": radius / comp.support}
    return {"kind": comp.kind}


def _base_case(dim: int):
    return REGISTRY.get("case", BASE_CASE[dim]["kind"])(**BASE_CASE[dim])


def _body_settings(kind: str, dim: int, registry) -> dict:
    """A body of ``kind`` for the tank scene of ``dim``: its required fields derived from the
    tank (a wall body's ``lo``/``size``: a block on the lattice, 0.2 of the
    tank's length and breadth and 0.25 H high, its lower corner at 0.4 of them and 0.25 H above
    the floor; a plate: that block's top face, solid below; a wall body's 2-D ``geometry`` (a cavity: the fluid inside it stays) from L/6 to
    5L/6 and from H/3 to the surface H, clear of the tank's walls by more than its own wall
    layers; a fluid body's ``geometry``: a block of the block's width in the air, 0.2 H high,
    from 1.07 H; a source's gate ``a``–``b``: across the top of that block, pointing down, at
    the tank's expected speed)."""
    cls = registry.get(BODY_SLOT, kind)
    tank, depth, dx = BASE_CASE[dim]["tank"], BASE_CASE[dim]["depth"], BASE_CASE[dim]["dx"]
    on_lattice = lambda x: round(x / dx) * dx  # noqa: E731
    lo = [*(on_lattice(0.4 * L) for L in tank[:-1]), on_lattice(0.25 * depth)]
    size = [*(on_lattice(0.2 * L) for L in tank[:-1]), on_lattice(0.25 * depth)]
    air_lo, air_hi = [lo[0], on_lattice(1.07 * depth)], [lo[0] + size[0], on_lattice(1.27 * depth)]
    role = cls.role
    derived = {"lo": lo, "size": size,
               "geometry": ({"kind": "rectangle", "lo": air_lo, "hi": air_hi} if role == "fluid" else
                            {"kind": "rectangle", "lo": [on_lattice(tank[0] / 6), on_lattice(depth / 3)],
                             "hi": [on_lattice(5 * tank[0] / 6), depth]}),
               "a": air_hi, "b": [air_lo[0], air_hi[1]], "direction": [0.0, -1.0],
               "speed": _base_case(dim).expected_speed(),
               # a plate: the block's top face, solid below it
               "height": lo[-1] + size[-1], "start": lo[0], "length": size[0], "side": "below"}
    needed = {"fluid": {"geometry"}, "source": {"direction"}, "wall": {"start"}}.get(role, set())
    out = {"kind": kind, "name": f"probe_{kind}"}
    for name, field in cls.model_fields.items():
        if field.is_required() or (name in needed and name in derived):
            assert name in derived, f"body kind {kind!r}: no rule derives its required field {name!r}"
            out[name] = derived[name]
    return out


def _scene_case(dim: int, extra_bodies=()) -> dict:
    """A ``scene`` case of the bodies of the tank scene of ``dim`` (and ``extra_bodies``):
    the required fields of the scene kind derived from the tank case (bodies, expected speed,
    reference depth) and a hydrostatic start below the tank's free surface."""
    base = _base_case(dim)
    derived = {"bodies": [b.model_dump() for b in base.bodies()] + list(extra_bodies),
               "speed": base.expected_speed(), "depth": base.reference_depth(), "dx": base.dx,
               "surface": BASE_CASE[dim]["depth"]}
    return derived


def _case_settings(kind: str, dim: int, registry) -> dict:
    """The case ``kind``: of fixed dimension, with the coarsest dx = 2^-m m it accepts that
    gives at least MIN_FLUID fluid particles (its other parameters at their defaults); else
    (a case of bodies) with the fields derived from the tank scene of ``dim``."""
    cls = registry.get("case", kind)
    if _fixed_dim(cls) is None:
        derived = _scene_case(dim)
        out = {"kind": kind}
        for name, field in cls.model_fields.items():
            key = field.alias or name
            if field.is_required() or key == "surface":
                assert key in derived, f"case kind {kind!r}: no rule derives its required field {key!r}"
                out[key] = derived[key]
        return out
    # a periodic case takes only a dx that divides its period: halvings of its default
    # lengths (a channel's period and width) are tried too
    lengths = sorted({float(f.default) for name, f in cls.model_fields.items()
                      if name in ("length", "width") and isinstance(f.default, float) and f.default > 0})
    for m in range(20):
        for base in (1.0, *lengths):
            dx = base * 2.0 ** -m
            data = {"case": {"kind": kind, "dx": dx}, "integrator": {"kind": base_kind("integrator", registry),
                                                                     "t_end": 1.0}, "output": {"every": 1.0}}
            try:
                plan = build_plan(validate_config(data, registry))
            except ConfigError:
                continue  # too coarse for the case's geometry
            if plan.geometry.fluid.shape[1] >= MIN_FLUID[cls.dim]:
                return {"kind": kind, "dx": dx}
    raise AssertionError(f"case {kind!r}: no dx ≥ 2^-19 m (or its default lengths / 2^19) gives "
                         f"{MIN_FLUID[cls.dim]} fluid particles")


def is_tank_scene(kinds) -> bool:
    """Whether the scene with ``kinds`` is the still-water tank (else a case's own scene)."""
    return all(slot != "case" or _fixed_dim(REGISTRY.get("case", kind)) is None for slot, kind in kinds)


def scene(kinds, dim: int, registry=REGISTRY) -> dict:
    """The raw config of a scene with the (slot, kind) pairs ``kinds``, defaults elsewhere
    (t_end still a placeholder). A body kind enters as a body of a ``scene`` case of the tank
    (beside the tank's own bodies, unless it is one of their kinds)."""
    data = {"case": dict(BASE_CASE[dim]),
            "integrator": {"kind": base_kind("integrator", registry), "t_end": 1.0},
            "output": {"every": 1.0}, "run": {"threads": 1, "progress": False}}
    for slot, kind in kinds:
        if slot == "case":
            data["case"] = _case_settings(kind, dim, registry)
        elif slot == BODY_SLOT:
            own = {b.kind for b in _base_case(dim).bodies()}
            extra = [] if kind in own else [_body_settings(kind, dim, registry)]
            data["case"] = {"kind": "scene", **_scene_case(dim, extra)}
        elif slot not in SLOTS:
            raise AssertionError(f"registry slot {slot!r} is neither a config slot nor {BODY_SLOT!r}: "
                                 "tests/test_every_kind.py does not know how to put its kinds in a scene")
        elif slot == "kernel":
            data["kernel"] = _kernel_settings(registry.get("kernel", kind))
        elif slot == "integrator":
            data["integrator"] = {"kind": kind, "t_end": 1.0}
        else:
            data[slot] = {"kind": kind}
    return data


def supports(slot: str, kind: str, dim: int) -> str | None:
    """Why ``slot:kind`` has no scene in ``dim``, or None if it has. Planning needs no
    compilation (it only generates the source): a kind that raises NotImplementedError there
    does not support ``dim``, nor does a body kind whose fields do not take ``dim``-D values
    (e.g. a 2-D-only solid)."""
    if slot == BODY_SLOT:
        try:
            body = REGISTRY.get(slot, kind).model_validate(_body_settings(kind, dim, REGISTRY))
        except ValueError as exc:
            return f"its fields take no {dim}-D values: {str(exc).splitlines()[0:3]}"
        if body.dim != dim:
            return f"it is {body.dim}-D"
    try:
        build_plan(validate_config(scene([(slot, kind)], dim), REGISTRY))
    except NotImplementedError as exc:
        return f"NotImplementedError: {exc}"
    return None


def rounds(dim: int) -> list[tuple[tuple[str, str], ...]]:
    """The non-default kinds of the config slots (cases excepted) that support ``dim``, dealt
    into rounds: slots with the most kinds first, each kind into the smallest round that has
    no kind of its slot yet."""
    by_slot = {slot: [k for k in sorted(REGISTRY.kinds(slot))
                      if k != base_kind(slot) and supports(slot, k, dim) is None]
               for slot in SLOTS if slot != "case"}
    n = max([len(v) for v in by_slot.values()] + [1])
    out: list[list[tuple[str, str]]] = [[] for _ in range(n)]
    for slot in sorted(by_slot, key=lambda s: (-len(by_slot[s]), list(SLOTS).index(s))):
        for kind in by_slot[slot]:
            free = [r for r in out if all(s != slot for s, _ in r)]
            min(free, key=len).append((slot, kind))
    return [tuple(r) for r in out if r]


@dataclass
class Result:
    """A finished scene: the simulation, its summary and step records, the steps it had to
    take and the interior balance at t = 0 (None for a case's own scene); or the error it
    raised."""

    sim: object = None
    summary: dict | None = None
    recorder: StepRecorder | None = None
    n_steps: int = 0
    balance: tuple[float, int] | None = None
    error: BaseException | None = None


def interior_balance(sim) -> tuple[float, int]:
    """(mean vertical acceleration / g, count) of the fluid at least one support radius from
    every face of the tank scene's tank and below its free surface, and outside every wall
    body's solid by as much, from the current ``acc`` (gravity included)."""
    pa, s = sim.particles, sim.scales
    tank, depth = BASE_CASE[s.dim]["tank"], BASE_CASE[s.dim]["depth"]
    x = pa.pos[:, pa.tag == FLUID]
    a = pa.acc[:, pa.tag == FLUID]
    R = s.support_radius
    inside = (x[-1] >= R) & (x[-1] <= depth - R)
    for axis, length in enumerate(tank[:-1]):
        inside &= (x[axis] >= R) & (x[axis] <= length - R)
    for body in sim.config.case.bodies():
        if getattr(body, "role", "") == "wall" and hasattr(body, "outline"):  # a region's walls
            import shapely

            region = body.outline(s.dx).region
            inside &= shapely.distance(region.boundary, shapely.points(np.ascontiguousarray(x[:2].T))) >= R
        elif getattr(body, "role", "") == "wall" and body.kind != "tank":
            lo, hi = (np.array(v, dtype=float) for v in body.bounds())
            lo, hi = lo - R, hi + R  # the body's extent widened by R
            inside &= ~((x >= lo[:, None]) & (x <= hi[:, None])).all(axis=0)
    g = math.hypot(*s.gravity)
    return float(a[-1, inside].mean() / g) if inside.any() else math.nan, int(inside.sum())


def run_scene(data: dict, directory, registry=REGISTRY, tank: bool = True) -> Result:
    """Run the scene ``data`` for max(MIN_STEPS, every + 1) initial time steps."""
    plan = build_plan(validate_config(data, registry))
    every = [ps.every for ps in plan.pass_source.extra_passes if ps.phase == "filters"]
    n_steps = max([MIN_STEPS] + [e + 1 for e in every])
    t_end = n_steps * plan.scales.dt0
    data = {**data, "integrator": {**data["integrator"], "t_end": t_end},
            "output": {"every": t_end, "path": str(directory / "run.nc")}}
    recorder = StepRecorder()
    sim = Simulation(validate_config(data, registry), directory / "run.nc",
                     plugin_manager=make_plugin_manager(extra_plugins=[recorder]))
    balance = interior_balance(sim) if tank else None  # the warm-up evaluation at t = 0
    summary = sim.run(progress=False)
    return Result(sim, summary, recorder, n_steps, balance)


_SCENES: dict = {}


def scene_result(kinds: tuple, dim: int, tmp_path_factory) -> Result:
    """The result of the scene with ``kinds`` (run once per session)."""
    key = (dim, kinds)
    if key not in _SCENES:
        try:
            _SCENES[key] = run_scene(scene(kinds, dim), tmp_path_factory.mktemp(f"scene{dim}d"),
                                     tank=is_tank_scene(kinds))
        except Exception as exc:  # a guard stop, a compilation error, ...: the kind's test reports it
            _SCENES[key] = Result(error=exc)
    return _SCENES[key]


def check_run(res: Result, slot: str, kind: str):
    """The smoke test's assertions (see the module docstring)."""
    if res.error is not None:
        raise res.error
    sim, summary, recorder = res.sim, res.summary, res.recorder
    dim = sim.scales.dim
    label = f"{slot}:{kind} ({dim}-D)"
    rho0 = sim.scales.rho0
    tank = res.balance is not None
    if tank:
        mean_az, count = res.balance
        assert count > 0, f"{label}: no interior fluid"
        assert abs(mean_az) <= BALANCE_TOLERANCE, (
            f"{label}: mean vertical acceleration of the {count} interior fluid particles at t = 0 is "
            f"{mean_az:+.3f} g, not within ±{BALANCE_TOLERANCE} g of hydrostatic balance")
    assert summary["stopped"] is None, label
    # ≥ n_steps − 1: the adaptive Δt may grow a little above Δt0 once the fluid has settled
    assert summary["steps"] >= res.n_steps - 1, (label, summary["steps"])
    assert [s[0] for s in recorder.steps] == list(range(1, summary["steps"] + 1)), label
    for step, t, n_bad, rmin, rmax, n_lost in recorder.steps:
        assert n_bad == 0, f"{label}: {n_bad} non-finite fluid particle(s) at step {step}"
        assert abs(rmin / rho0 - 1) <= DENSITY_TOLERANCE and abs(rmax / rho0 - 1) <= DENSITY_TOLERANCE, (
            f"{label}: fluid density [{rmin:.6g}, {rmax:.6g}] kg/m3 at step {step} (t = {t:.3g} s) left "
            f"ρ0 ± {DENSITY_TOLERANCE:.0%}")
        assert n_lost == 0, f"{label}: {n_lost} particle(s) lost at step {step}"

    pa = sim.particles
    for name in ("pos", "vel", "rho", "p"):
        assert np.isfinite(getattr(pa, name)).all(), f"{label}: non-finite {name}"
    fluid = pa.tag == FLUID
    assert fluid.sum() == sim.n_fluid and not (pa.tag == LOST).any(), label
    x = pa.pos[:, fluid]
    if tank:  # inside the tank faces: 0 ≤ x ≤ Lx (0 ≤ y ≤ Ly), above the floor
        lo, hi = np.zeros(dim), np.array([*BASE_CASE[dim]["tank"][:-1], np.inf])
    else:
        lo, hi = np.array(sim.plan.geometry.domain_lo), np.array(sim.plan.geometry.domain_hi)
    outside = ((x < lo[:, None]) | (x > hi[:, None])).any(axis=0)
    assert not outside.any(), f"{label}: {outside.sum()} fluid particle(s) left {lo}…{hi}"
    for body in sim.config.case.bodies():
        if getattr(body, "role", "") == "wall":
            assert not body.inside(x).any(), f"{label}: fluid inside wall body {body.label()!r}"

    # the kind went through the compiled passes and is in the plan
    text = sim.plan.describe()
    if slot == BODY_SLOT:
        names = [b.label() for b in sim.config.case.bodies() if b.kind == kind]
        geo = sim.plan.geometry
        counts = np.bincount(geo.body, minlength=len(geo.body_names))
        for name in names:
            assert counts[geo.body_names.index(name)] > 0, (label, name)
            assert f"  {name} " in text, (label, name)
        assert names, label
        return
    ps = sim.plan.pass_source
    header = ps.source.split('"""')[1]
    assert f"{slot}={kind}" in header, (label, header)
    terms_line = next(line for line in header.splitlines() if line.startswith("terms:"))
    for t in sim.plan.terms:
        if t.component.split(" ")[0] != f"{slot}={kind}":
            continue
        assert t.name in terms_line.split(": ", 1)[1].split(", "), (label, t.name, terms_line)
        for spec in t.passes:
            assert callable(getattr(sim.passes, spec.func, None)), (label, spec.func)
    comp = sim.plan.components[slot]
    if slot == "kernel":
        module = sys.modules[type(comp).__module__]
        for alias, name in zip(("kernel_w", "kernel_dwdq"), comp.shape_names(dim)):
            assert getattr(sim.passes, alias) is getattr(module, name), (label, alias)
    if slot == "eos":
        module = sys.modules[type(comp).__module__]
        assert sim.passes.eos_pressure is getattr(module, comp.pressure_name), label
    assert f" {kind} " in text, label


_ROUNDS: dict = {}


def round_of(slot: str, kind: str, dim: int) -> tuple:
    """The kinds of the scene that covers ``slot:kind`` in ``dim``: () = the default scene."""
    if slot == "case" or slot not in SLOTS:
        return ((slot, kind),)
    if kind == base_kind(slot):
        return ()
    if dim not in _ROUNDS:
        _ROUNDS[dim] = rounds(dim)
    for r in _ROUNDS[dim]:
        if (slot, kind) in r:
            return r
    raise AssertionError(f"{slot}:{kind} is in no round of {dim}-D")


def check_kind(slot: str, kind: str, dim: int, result_of, check=check_run):
    """Check ``slot:kind`` in ``dim`` on the scene of its round (``result_of(kinds, dim)`` →
    :class:`Result`). If the round fails, the kind is run alone (defaults elsewhere): it fails
    if it fails alone, or if every kind of its round runs alone (an interaction); it passes
    if another kind of the round fails alone (whose own check reports it)."""
    kinds = round_of(slot, kind, dim)
    try:
        check(result_of(kinds, dim), slot, kind)
    except Exception as together:
        if len(kinds) <= 1:
            raise
        try:
            check(result_of(((slot, kind),), dim), slot, kind)
        except Exception as alone:
            raise AssertionError(f"{slot}:{kind} fails in {dim}-D alone (defaults elsewhere): "
                                 f"{type(alone).__name__}: {alone}") from alone

        def fails_alone(sk):
            try:
                check(result_of((sk,), dim), *sk)
            except Exception:
                return True
            return False

        if not any(fails_alone(sk) for sk in kinds if sk != (slot, kind)):
            raise AssertionError(f"{slot}:{kind} runs alone in {dim}-D, and so does every other kind of "
                                 f"its round {kinds}, but the round fails: {type(together).__name__}: "
                                 f"{together}") from together


#: kinds whose short scene runs in CI's slow step: the periodic cases, each compiling passes of
#: its own, which their validation tests (tests/validation/, also slow) run in full
SLOW_KINDS = {("case", "taylor_green_2d"), ("case", "poiseuille_2d")}


@pytest.mark.parametrize("slot,kind,dim", [
    pytest.param(s, k, d, id=f"{s}:{k}-{d}d", marks=[pytest.mark.slow] if (s, k) in SLOW_KINDS else [])
    for s, k, d in KINDS])
def test_every_kind_runs_a_short_scene(slot, kind, dim, tmp_path_factory):
    fixed = slot == "case" and _fixed_dim(REGISTRY.get(slot, kind)) is not None
    why = None if fixed else supports(slot, kind, dim)
    if why:
        pytest.skip(f"{slot}:{kind} has no {dim}-D scene: {why}")
    check_kind(slot, kind, dim, lambda kinds, d: scene_result(kinds, d, tmp_path_factory))


def test_a_failing_round_is_attributed():
    """The round logic of :func:`check_kind`, on stand-in results (no scene runs): a kind
    that fails alone fails, the other kinds of its round pass; a round that fails although
    each of its kinds runs alone fails every kind's check."""
    r = round_of("kernel", "wendland_c4", 2)
    assert len(r) > 1
    bad = r[-1]

    def ok(res, slot, kind):
        if res.error is not None:
            raise res.error

    def results(failing_alone):
        def result_of(kinds, dim):
            fails = kinds == r or (len(kinds) == 1 and kinds[0] in failing_alone)
            return Result(error=RuntimeError(f"scene {kinds} broke")) if fails else Result()
        return result_of

    with pytest.raises(AssertionError, match="fails in 2-D alone.*broke"):
        check_kind(*bad, 2, results({bad}), check=ok)
    for sk in r[:-1]:
        check_kind(*sk, 2, results({bad}), check=ok)  # passes: `bad` is the culprit
        with pytest.raises(AssertionError, match="but the round fails"):
            check_kind(*sk, 2, results(set()), check=ok)


def test_every_slot_and_kind_is_covered():
    """Each registered kind of each registry slot has a test, the installed plugins' kinds
    included (in both dimensions unless it is a case of fixed dimension), and every
    non-default kind of a config slot is in exactly one round, with no other kind of its slot."""
    covered = {(s, k) for s, k, _ in KINDS}
    for slot in set(REGISTRY.components) - set(NOT_RUN_SLOTS):
        assert REGISTRY.kinds(slot), slot
        for kind, cls in REGISTRY.kinds(slot).items():
            assert (slot, kind) in covered
            dims = sorted(d for s, k, d in KINDS if (s, k) == (slot, kind))
            fixed = _fixed_dim(cls) if slot == "case" else None
            assert dims == ([fixed] if fixed else [2, 3])
    assert {"wendland_c4", "quintic_spline"} <= {k for s, k, _ in KINDS if s == "kernel"}
    for dim in (2, 3):
        dealt = [sk for r in rounds(dim) for sk in r]
        assert len(dealt) == len(set(dealt))
        for r in rounds(dim):
            assert len({s for s, _ in r}) == len(r)  # one kind per slot in a round
        assert set(dealt) == {(s, k) for s, k, d in KINDS if d == dim and s in SLOTS and s != "case"
                              and k != base_kind(s) and supports(s, k, dim) is None}


def test_a_plugin_kind_is_picked_up():
    """A kind registered by a plugin is enumerated like a built-in (the registry drives the list)."""
    from sphkit.physics.kernels import WendlandC2

    class Probe(WendlandC2):
        kind: Literal["every_kind_probe"] = "every_kind_probe"

    mod = types.ModuleType("every_kind_probe_plugin")
    mod.sphkit_add_components = hookimpl(lambda registry: registry.add(Probe))
    reg = build_registry(make_plugin_manager(extra_plugins=[mod]))
    assert "every_kind_probe" in reg.kinds("kernel")
    assert scene([("kernel", "every_kind_probe")], 2, reg)["kernel"] == {"kind": "every_kind_probe"}


# --------------------------------------------------------------------------------------------
# the checks fail on a broken kind


@njit(cache=True, error_model="numpy", inline="always")
def broken_w(q):
    """The Wendland C2 shape (1 − q/2)^4 (2q + 1), q = r/h < 2 (Wendland 1995)."""
    if q >= 2.0:
        return 0.0
    t = 1.0 - 0.5 * q
    return t * t * t * t * (2.0 * q + 1.0)


@njit(cache=True, error_model="numpy", inline="always")
def broken_dwdq(q):
    """dw/dq of :func:`broken_w` with the wrong sign (+5q(1 − q/2)^3): the pressure gradient
    then pulls particles together."""
    if q >= 2.0:
        return 0.0
    t = 1.0 - 0.5 * q
    return 5.0 * q * t * t * t


class BrokenKernel(Kernel):
    """Wendland C2 (σ_2 = 7/(4π), σ_3 = 21/(16π)) with dw/dq of the wrong sign: a broken
    plugin kernel, registered only by :func:`_broken_kernel_plugin`."""

    kind: Literal["broken_gradient"] = "broken_gradient"
    support: ClassVar[float] = 2.0

    def norm(self, dim):
        return {2: 7.0 / (4.0 * math.pi), 3: 21.0 / (16.0 * math.pi)}[dim]

    def shape_functions(self, dim):
        return broken_w, broken_dwdq


def _broken_kernel_plugin():
    mod = types.ModuleType("broken_kernel_plugin")
    mod.sphkit_add_components = hookimpl(lambda registry: registry.add(BrokenKernel))
    return mod


def test_the_checks_catch_a_broken_kernel(tmp_path):
    """A plugin kernel whose gradient has the wrong sign fails the checks: the pressure
    gradient no longer balances gravity (about −2 g in the interior at t = 0)."""
    reg = build_registry(make_plugin_manager(extra_plugins=[_broken_kernel_plugin()]))
    res = run_scene(scene([("kernel", "broken_gradient")], 2, reg), tmp_path, reg)
    assert res.balance[0] < -1.0
    with pytest.raises(AssertionError, match="hydrostatic balance"):
        check_run(res, "kernel", "broken_gradient")
