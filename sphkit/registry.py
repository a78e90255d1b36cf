"""Slot → kind → component class, filled by the ``sphkit_add_components`` hook."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field


class DuplicateComponentError(Exception):
    """Two plugins registered the same (slot, kind)."""


@dataclass
class Registry:
    """Component classes by slot and kind, with the plugin that provided each."""

    components: dict[str, dict[str, type]] = field(default_factory=dict)
    providers: dict[tuple[str, str], str] = field(default_factory=dict)
    _current_provider: str = "<unknown>"

    def add(self, component_cls: type) -> None:
        """Register ``component_cls`` under its ``slot`` and ``kind`` class attributes."""
        slot, kind = component_cls.slot, component_cls.kind_name()
        if (slot, kind) in self.providers:
            raise DuplicateComponentError(
                f"duplicate component {slot}:{kind!r}: provided by both "
                f"{self.providers[(slot, kind)]!r} and {self._current_provider!r}"
            )
        self.components.setdefault(slot, {})[kind] = component_cls
        self.providers[(slot, kind)] = self._current_provider

    def kinds(self, slot: str) -> dict[str, type]:
        return dict(self.components.get(slot, {}))

    def get(self, slot: str, kind: str) -> type:
        try:
            return self.components[slot][kind]
        except KeyError:
            raise KeyError(
                f"no component {slot}:{kind!r}; registered kinds: {sorted(self.kinds(slot))}"
            ) from None

    def as_table(self) -> dict[str, dict[str, str]]:
        """``{slot: {kind: provider}}``, as printed by ``sphkit plugins --json``."""
        return {
            slot: {kind: self.providers[(slot, kind)] for kind in sorted(kinds)}
            for slot, kinds in sorted(self.components.items())
        }


def build_registry(pm) -> Registry:
    """Call every plugin's ``sphkit_add_components`` hook, one plugin at a time, so that each
    registration is attributed to its provider."""
    from sphkit.plugins import _provider_name

    from sphkit.plugins import BUILTIN_PLUGINS

    reg = Registry()
    order = {name: k for k, name in enumerate(BUILTIN_PLUGINS)}
    # deterministic: built-ins in their listed order, then the others by name
    plugins = sorted(pm.get_plugins(), key=lambda p: (order.get(pm.get_name(p), len(order)), str(pm.get_name(p))))
    for plugin in plugins:
        hook = getattr(plugin, "sphkit_add_components", None)
        if hook is None:
            continue
        reg._current_provider = _provider_name(pm, plugin)
        pm.subset_hook_caller("sphkit_add_components", remove_plugins=[
            p for p in pm.get_plugins() if p is not plugin
        ])(registry=reg)
    reg._current_provider = "<unknown>"
    return reg


@functools.lru_cache(maxsize=1)
def default_registry() -> Registry:
    from sphkit.plugins import default_plugin_manager

    return build_registry(default_plugin_manager())
