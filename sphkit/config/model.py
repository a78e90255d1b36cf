"""The run configuration, built from the registry after plugins load.

Every slot is a discriminated union on ``kind`` over the component classes registered for it,
so a plugin's component is accepted (and shows up in ``sphkit schema``) like a built-in.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal, Union

from pydantic import Field, create_model, model_validator

from sphkit.config.base import NO_VALUE, InvalidValue, Section

#: slot → default kind (None: the slot must be given)
SLOTS: dict[str, str | None] = {
    "case": None,
    "kernel": "wendland_c2",
    "corrector": "none",
    "density_filter": "none",
    "diffusion": "none",
    "shifting": "none",
    "boundary": "dummy",
    "eos": "tait",
    "viscosity": "artificial",
    "integrator": None,
}


class FrameWindow(Section):
    """A time window with denser frames (e.g. around an impact)."""

    start: float = Field(ge=0, description="first frame time of the window [s]")
    end: float = Field(gt=0, description="last frame time of the window [s]")
    every: float = Field(gt=0, description="simulated time between frames inside the window [s]")

    @model_validator(mode="after")
    def _ordered(self):
        if self.end <= self.start:
            raise InvalidValue("end", self.end, f"the window ends before it starts ({self.start:g} s); "
                               f"allowed: end > start")
        return self


#: the per-frame particle fields the engine writes, in order (the terms add theirs)
ENGINE_FIELDS = ("position", "velocity", "density", "pressure", "lost", "state")
#: the per-frame fields that cannot change for a wall particle (never moved, never retagged):
#: ``output.static_walls: once`` writes them once for the walls
STATIC_WALL_FIELDS = ("position", "velocity", "lost", "state")


class Output(Section):
    """Where and how often frames are written. Frame 0 and the frame at ``integrator.t_end`` are
    always written, so ``every`` longer than the run is allowed (those two frames only). Frames
    fall on the multiples of ``every`` and, inside each of ``windows``, on start + k × its
    ``every``; the steps land on them."""

    every: float = Field(gt=0, description="simulated time between frames [s]")
    path: str = Field("out/run.nc", description="netCDF4 output file (relative to the working directory)")
    checkpoint_every: int = Field(
        1, ge=0, description="frames between checkpoints (the full state beside the run file, PATH.checkpoint.npz, "
        "for --resume); the last frame and an interrupted run always write one; 0 = only then [-]")
    probe_every: float = Field(
        0.0, ge=0, description="simulated time between probe samples (the probes list), independent of the "
        "frames; a sample is taken after the first step that reaches its time, at that step's time; "
        "0 = after every step [s]")
    fields: list[str] | None = Field(
        None, description="the per-frame particle fields written (of position, velocity, density, pressure, "
        "lost, state and the terms' fields, e.g. a filter's or a cavity's); null = all of them")
    precision: Literal["float64", "float32"] = Field(
        "float64", description="storage of the floating-point per-frame fields: float32 halves them (7 digits: "
        "positions to 1e-7 of the domain); the checkpoint always keeps float64")
    compression: int = Field(0, ge=0, le=9, description="zlib level of the per-frame fields (with HDF5's byte "
                             "shuffle), 0 = none; lossless [-]")
    windows: list[FrameWindow] = Field(default_factory=list, description="time windows with denser frames")
    static_walls: Literal["every_frame", "once"] = Field(
        "every_frame", description="how the per-frame fields that cannot change for particles that never move "
        "(position, velocity, lost, state of the wall particles, whose tag is neither moved nor prescribed) are "
        "stored: every_frame = in every frame, as for the fluid; once = once per run file, so each frame holds "
        "them for the moving particles only (a 2-D float64 wall particle saves 34 of its 50 bytes a frame); "
        "sphkit.open_run gives back the very same arrays either way")

    @model_validator(mode="after")
    def _known_fields(self):
        if self.fields is not None:
            twice = sorted({f for f in self.fields if self.fields.count(f) > 1})
            if twice:
                raise InvalidValue("fields", self.fields, f"{twice} given more than once; allowed: each field once")
        return self

    def next_frame_time(self, t: float) -> float:
        """The first frame time after ``t`` [s] (frames at t itself excluded, within 1e-9 of a
        period)."""
        candidates = [(math.floor(t / self.every + 1e-9) + 1) * self.every]
        for w in self.windows:
            if t < w.end * (1 - 1e-12):
                k = 0 if t < w.start else math.floor((t - w.start) / w.every + 1e-9) + 1
                when = w.start + k * w.every
                if when <= w.end * (1 + 1e-12):
                    candidates.append(when)
        return min(candidates)

    def frame_count(self, t_end: float) -> int:
        """Frames of a run to ``t_end`` [s]: frame 0, each frame time before t_end, and t_end;
        with windows an upper bound (a window frame that falls on another frame time is
        counted twice)."""
        n = 1 + max(0, math.ceil(t_end / self.every * (1 - 1e-9)))
        for w in self.windows:
            if w.start < t_end:
                n += math.floor((min(w.end, t_end) - w.start) / w.every * (1 + 1e-9)) + 1
        return n


class Guard(Section):
    """Limits that stop a run which has blown up (every frame written so far is kept)."""

    density_tolerance: float = Field(
        0.5, gt=0, description="stop when any fluid density leaves [1 − tol, 1 + tol]·ρ0 [-]")
    max_lost_fraction: float = Field(
        0.01, ge=0, le=1, description="stop when more than this fraction of fluid particles has left the domain [-]")
    min_dt_fraction: float = Field(
        1e-3, ge=0, lt=1, description="stop when the time step falls below this fraction of Δt0, the step of the "
        "fluid at rest (0 = never) [-]")
    max_step_time_ratio: float | None = Field(
        100.0, gt=1, description="stop when one step takes this many times the median wall time of the steps "
        "so far and at least 1 s (a swapping or stalled machine); null = never [-]")


class RunSettings(Section):
    """Engine settings that do not change the physics."""

    threads: int | None = Field(None, ge=1, description="numba threads; null = all cores")
    guard: Guard = Field(default_factory=Guard)
    progress: bool = Field(True, description="show a progress bar on a terminal")
    until: dict[str, Annotated[float, Field(allow_inf_nan=False)]] = Field(
        default_factory=dict, description="stop before t_end once a per-frame diagnostic reaches its value "
        "(e.g. {fill_fraction: 0.99}; fill_fraction = every cavity's fill fraction); checked every "
        "until_every steps")
    until_every: int = Field(20, ge=1, description="steps between checks of 'until'")


def _slot_annotation(classes: list[type]):
    if len(classes) == 1:
        return classes[0]
    return Annotated[Union[tuple(classes)], Field(discriminator="kind")]


_MODELS: dict[int, tuple[object, type]] = {}


def _check_inlet_buffers(scene, support: float) -> None:
    """Each inlet's buffer (rows upstream of its gate, one kernel ``support`` [m] deep with
    layers: auto) inside the sides of the domain the scene gives (an automatic side is the
    bodies' box, known only once the geometry is built)."""
    import numpy as np

    lo, hi = scene.domain_lo, scene.domain_hi
    for i, body in enumerate(scene.bodies()):
        if body.role != "source" or not hasattr(body, "buffer_sites"):
            continue
        buf = body.buffer_sites(support, scene.dx)
        below = lo is not None and not np.all(buf >= np.asarray(lo)[:, None])
        above = hi is not None and not np.all(buf < np.asarray(hi)[:, None])
        if below or above:
            side, corner = ("domain_lo", lo) if below else ("domain_hi", hi)
            reach = buf.min(axis=1) if below else buf.max(axis=1)
            raise InvalidValue(("case", "bodies", i), NO_VALUE, f"inlet {body.label()!r}: its buffer "
                               f"({body.n_layers(support, scene.dx)} rows of {scene.dx:g} m upstream of the gate) "
                               f"reaches outside the domain: it spans to {[round(float(x), 12) for x in reach]}, "
                               f"beyond case.{side} = {list(corner)}; allowed: a case.{side} that holds the buffer")


def _check_probes(config) -> None:
    """Each probe's coordinates fit the scene's dimension, and their names are distinct; a
    scene with periodic axes takes no probes (their interpolation does not wrap)."""
    probes = getattr(config, "probes", ())
    if not probes:
        return
    if config.case.periods():
        raise InvalidValue(("probes",), NO_VALUE, f"case {config.case.kind!r} has periodic axes (periods "
                           f"{list(config.case.periods())} m), across which probes do not interpolate; allowed: "
                           "no probes in a periodic scene")
    dim = config.case.dim
    seen = {}
    for i, probe in enumerate(probes):
        try:
            probe.check(dim)
            if hasattr(probe, "faces"):
                probe.faces(config.case.bodies())
        except InvalidValue as exc:
            raise InvalidValue(("probes", i) + exc.key, exc.value, exc.message) from None
        if probe.name in seen:
            raise InvalidValue(("probes", i, "name"), probe.name, f"probe {seen[probe.name]} has this name too; "
                               f"allowed: a name no other probe has")
        seen[probe.name] = i


def _check_consistency(config):
    """Contradictions between slots, found before any geometry is built; each error names one
    key (:class:`~sphkit.config.base.InvalidValue` with its path from the top)."""
    from sphkit.physics.boundaries import Repulsive

    case, kernel, eos = config.case, config.kernel, config.eos
    reach = kernel.support * kernel.h_factor  # the support radius in units of dx
    boundaries = [(("boundary",), config.boundary)]
    if "bodies_" in type(case).model_fields:  # a scene: wall bodies may name their own model
        from sphkit.scene import resolve_boundary

        boundaries += [(("case", "bodies", i, "boundary"), resolve_boundary(b.boundary))
                       for i, b in enumerate(case.bodies()) if getattr(b, "boundary", None) is not None]
    for key, model in boundaries:
        if isinstance(model, Repulsive) and model.r0 > reach * (1 + 1e-12):
            raise InvalidValue(key + ("r0",), model.r0, f"the repulsive force's cut-off r0·dx exceeds the kernel "
                               f"support radius support × h_factor = {kernel.support:g} × {kernel.h_factor:g} = "
                               f"{reach:g} dx (kernel {kernel.kind!r}), so the force would be truncated; "
                               f"allowed: r0 ≤ {reach:g} (or a larger kernel.h_factor)")
    if "bodies_" in type(case).model_fields and (case.domain_lo is not None or case.domain_hi is not None):
        _check_inlet_buffers(case, reach * case.dx)
    if getattr(eos, "c0", "auto") != "auto":
        try:
            speed = float(case.expected_speed())
        except NotImplementedError:
            speed = 0.0
        if eos.c0 <= speed:
            raise InvalidValue(("eos", "c0"), eos.c0, f"the sound speed does not exceed the largest speed expected "
                               f"in the flow, {speed:g} m/s (case {case.kind!r}): the flow would be supersonic, "
                               f"far from weakly compressible; allowed: c0 > {speed:g} m/s, about 10× it "
                               f"(c0: auto gives c0_factor × {speed:g} m/s)")
    _check_probes(config)
    fills = [name for name in config.run.until if name.startswith("fill_fraction")]
    cavities = [b.label() for b in case.bodies() if b.kind == "cavity"] if fills else []
    known = (["fill_fraction"] + [f"fill_fraction_{c}" for c in cavities]) if cavities else []
    for name in fills:
        if name not in known:
            raise InvalidValue(("run", "until", name), config.run.until[name],
                               (f"no cavity body of that name; allowed: {known}" if cavities else
                                "the scene has no cavity body, so no fill fraction; allowed: no fill_fraction")
                               + " or another per-frame diagnostic of the scene")
    return config


def _build(registry) -> type:
    fields: dict[str, Any] = {}
    for slot, default in SLOTS.items():
        kinds = registry.kinds(slot)
        if not kinds:
            raise RuntimeError(f"no component registered for slot {slot!r}")
        ann = _slot_annotation(list(kinds.values()))
        if default is None:
            fields[slot] = (ann, Field(..., description=f"{slot} component"))
        else:
            cls = kinds[default]
            fields[slot] = (ann, Field(default_factory=cls, description=f"{slot} component (default {default!r})"))
    probe_kinds = list(registry.kinds("probe").values())
    if probe_kinds:
        fields["probes"] = (list[_slot_annotation(probe_kinds)], Field(
            default_factory=list, description="what the run measures between frames, sampled every "
            "output.probe_every (pressure at points, on wall faces, wall forces, surface elevation); "
            "empty = none, and nothing of them is compiled"))
    fields["output"] = (Output, Field(..., description="output section"))
    fields["run"] = (RunSettings, Field(default_factory=RunSettings, description="engine settings"))
    fields["name"] = (str | None, Field(None, description="a label for this run"))
    model = create_model("RunConfig", __base__=Section,
                         __validators__={"_consistent": model_validator(mode="after")(_check_consistency)},
                         **fields)
    model.__doc__ = "A complete sphkit run: one component per slot plus output and run settings."
    return model


def run_config_model(registry=None) -> type:
    """The pydantic ``RunConfig`` class for ``registry`` (default: built-ins + entry points)."""
    if registry is None:
        from sphkit.registry import default_registry

        registry = default_registry()
    cached = _MODELS.get(id(registry))
    if cached is None or cached[0] is not registry:
        cached = _MODELS[id(registry)] = (registry, _build(registry))
    return cached[1]
