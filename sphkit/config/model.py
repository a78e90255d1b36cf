"""The run configuration, built from the registry after plugins load.

Every slot is a discriminated union on ``kind`` over the component classes registered for it,
so a plugin's component is accepted (and shows up in ``sphkit schema``) like a built-in.
"""

from __future__ import annotations

from typing import Annotated, Any, Union

from pydantic import Field, create_model

from sphkit.config.base import Section

#: slot → default kind (None: the slot must be given)
SLOTS: dict[str, str | None] = {
    "case": None,
    "kernel": "wendland_c2",
    "corrector": "none",
    "density_filter": "none",
    "diffusion": "none",
    "boundary": "dummy",
    "eos": "tait",
    "viscosity": "artificial",
    "integrator": None,
}


class Output(Section):
    """Where and how often frames are written."""

    every: float = Field(gt=0, description="simulated time between frames [s]")
    path: str = Field("out/run.nc", description="netCDF4 output file (relative to the working directory)")


class Guard(Section):
    """Limits that stop a run which has blown up (every frame written so far is kept)."""

    density_tolerance: float = Field(
        0.5, gt=0, description="stop when any fluid density leaves [1 − tol, 1 + tol]·ρ0 [-]")
    max_lost_fraction: float = Field(
        0.01, ge=0, le=1, description="stop when more than this fraction of fluid particles has left the domain [-]")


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
    fields["output"] = (Output, Field(..., description="output section"))
    fields["run"] = (RunSettings, Field(default_factory=RunSettings, description="engine settings"))
    fields["name"] = (str | None, Field(None, description="a label for this run"))
    model = create_model("RunConfig", __base__=Section, **fields)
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
