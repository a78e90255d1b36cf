"""Kernel gradient correctors (slot ``corrector``)."""

from __future__ import annotations

from typing import ClassVar, Literal

from sphkit.config.base import Component
from sphkit.plugins import hookimpl


class Corrector(Component):
    """Base of every gradient corrector. ``active`` False means no correction pass."""

    slot: ClassVar[str] = "corrector"

    @property
    def active(self) -> bool:
        return False


class NoCorrector(Corrector):
    """The raw kernel gradient ∇_i W_ij = dW/dr · x_ij / r."""

    kind: Literal["none"] = "none"


@hookimpl
def sphkit_add_components(registry):
    registry.add(NoCorrector)
