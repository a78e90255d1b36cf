"""Plugin manager, hook specifications and the list of built-in plugins.

Built-in physics is registered through exactly the same hooks as a third-party plugin (the
pytest model: ``_pytest.config.default_plugins``). Third-party plugins are found through the
``sphkit`` entry-point group.
"""

from __future__ import annotations

import functools

import pluggy

PROJECT = "sphkit"
ENTRY_POINT_GROUP = "sphkit"

hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)

#: Modules that provide the built-in components. Each is registered as a plugin under its
#: module name, exactly like an entry-point plugin would be.
BUILTIN_PLUGINS = (
    "sphkit.physics.kernels",
    "sphkit.physics.eos",
    "sphkit.physics.viscosity",
    "sphkit.physics.correctors",
    "sphkit.physics.filters",
    "sphkit.physics.diffusion",
    "sphkit.physics.boundaries",
    "sphkit.physics.integrators",
    "sphkit.physics.cases",
    "sphkit.physics.bodies",
    "sphkit.physics.cavity",
    "sphkit.physics.inlet",
    "sphkit.analysis.case_metrics",
)


class HookSpecs:
    """The ``sphkit_*`` hooks. Hooks are for registration and lifecycle, never the inner loop."""

    @hookspec
    def sphkit_add_components(self, registry):
        """Register component classes: call ``registry.add(ComponentClass)`` for each.

        :param registry: the :class:`sphkit.registry.Registry` being filled.
        """

    @hookspec
    def sphkit_run_start(self, run):
        """Called once a run's scene is built and its passes are compiled, before the first step."""

    @hookspec
    def sphkit_step_done(self, run, step, time, dt):
        """Called after every completed time step (after periodic passes and the guards' check),
        so that tests and plugins can observe a run without copying its loop. ``step`` is the
        step count, ``time`` [s] the time reached and ``dt`` [s] the step just taken. Keep
        implementations cheap: this runs once per step, in Python."""

    @hookspec
    def sphkit_frame_written(self, run, frame_index, time):
        """Called after each output frame is written and synced. ``time`` in s."""

    @hookspec
    def sphkit_run_end(self, run, summary):
        """Called when a run ends (finished or stopped by a guard); ``summary`` is a dict."""


def _provider_name(pm: pluggy.PluginManager, plugin) -> str:
    for p, dist in pm.list_plugin_distinfo():
        if p is plugin:
            return f"{dist.project_name} {dist.version} ({pm.get_name(plugin)})"
    return pm.get_name(plugin) or repr(plugin)


def make_plugin_manager(load_entry_points: bool = True, extra_plugins=()) -> pluggy.PluginManager:
    """A fresh plugin manager with the built-ins, entry-point plugins and ``extra_plugins``."""
    import importlib

    pm = pluggy.PluginManager(PROJECT)
    pm.add_hookspecs(HookSpecs)
    for name in BUILTIN_PLUGINS:
        pm.register(importlib.import_module(name), name=name)
    if load_entry_points:
        pm.load_setuptools_entrypoints(ENTRY_POINT_GROUP)
    for plugin in extra_plugins:
        pm.register(plugin, name=getattr(plugin, "__name__", None) or type(plugin).__qualname__)
    return pm


@functools.lru_cache(maxsize=1)
def default_plugin_manager() -> pluggy.PluginManager:
    """The process-wide plugin manager (built-ins plus installed entry-point plugins)."""
    return make_plugin_manager()
