"""Periodic density re-initialisation (slot ``density_filter``)."""

from __future__ import annotations

from typing import ClassVar, Literal

from sphkit.config.base import Component
from sphkit.plugins import hookimpl


class DensityFilter(Component):
    """Base of every density filter; an active filter contributes a ``periodic`` pass."""

    slot: ClassVar[str] = "density_filter"


class NoFilter(DensityFilter):
    """No density re-initialisation."""

    kind: Literal["none"] = "none"


@hookimpl
def sphkit_add_components(registry):
    registry.add(NoFilter)
