"""Base class of every configurable component.

A component is a frozen pydantic model with a ``kind`` literal (the LAMMPS ``pair_style``
idea: a short string selects one class) and a ``slot`` class attribute. Each slot has one
uniform interface, defined by its base class in :mod:`sphkit.physics`.
"""

from __future__ import annotations

from typing import ClassVar

from pydantic import BaseModel, ConfigDict


class Component(BaseModel):
    """A physics or engine component selected by ``kind`` in its slot."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    #: the config slot this component fills (``kernel``, ``eos``, ...)
    slot: ClassVar[str] = ""

    @classmethod
    def kind_name(cls) -> str:
        """The ``kind`` string that selects this class."""
        return cls.model_fields["kind"].default

    def jit_sources(self) -> tuple:
        """Python modules whose jitted functions the generated passes import for this component.

        Their source text is part of the compiled-code cache key, so editing a component
        recompiles every pass that uses it.
        """
        return (type(self).__module__,)

    def wcsph_terms(self, scales) -> list:
        """What this component adds to the compiled passes (:class:`sphkit.physics.wcsph.Term`
        objects) for a scene with these :class:`~sphkit.scheduler.Scales`; none by default."""
        return []


class Section(BaseModel):
    """A non-component config section (``output``, ``run``): strict, frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True)
