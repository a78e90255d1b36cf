"""δ-SPH density diffusion terms in the continuity equation (slot ``diffusion``)."""

from __future__ import annotations

from typing import ClassVar, Literal

from sphkit.config.base import Component
from sphkit.plugins import hookimpl


class Diffusion(Component):
    """Base of every density-diffusion term; an active one adds to the continuity sum."""

    slot: ClassVar[str] = "diffusion"


class NoDiffusion(Diffusion):
    """No density diffusion."""

    kind: Literal["none"] = "none"


@hookimpl
def sphkit_add_components(registry):
    registry.add(NoDiffusion)
