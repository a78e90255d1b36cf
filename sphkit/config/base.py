"""Base class of every configurable component.

A component is a frozen pydantic model with a ``kind`` literal (the LAMMPS ``pair_style``
idea: a short string selects one class) and a ``slot`` class attribute. Each slot has one
uniform interface, defined by its base class in :mod:`sphkit.physics`.
"""

from __future__ import annotations

from typing import Any, ClassVar

from pydantic import BaseModel, ConfigDict

#: ``InvalidValue.value`` when the message shows no value
NO_VALUE: Any = object()


class InvalidValue(ValueError):
    """A validator's error about one key of the model it validates, so that the message names
    that key (``case.column``) rather than the whole section.

    ``key``: the key's path from the validated model, a tuple of field names and list indices
    (``("column",)``, ``("bodies", 2)``, ``("kernel", "h_factor")`` from the ``RunConfig``; a
    last element that is no key of the data is shown as it is, e.g. a path with a body's name);
    ``value``: the value shown after the path (``NO_VALUE``: none); ``message``: what is wrong
    and what is allowed. :func:`sphkit.config.loading.format_validation_error` turns it into
    ``case.column = [5.0, 1.0]: message``.
    """

    def __init__(self, key: tuple | str, value: Any, message: str):
        super().__init__(message)
        self.key = (key,) if isinstance(key, str) else tuple(key)
        self.value = value
        self.message = message


class Component(BaseModel):
    """A physics or engine component selected by ``kind`` in its slot.

    Numbers must be finite: inf and nan are rejected in every field (a field that needs them
    would have to say so with its own ``allow_inf_nan=True``)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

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
    """A non-component config section (``output``, ``run``): strict, frozen, finite numbers."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
