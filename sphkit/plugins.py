"""Plugin manager, hook specifications and the list of built-in plugins.

Built-in physics is registered through exactly the same hooks as a third-party plugin (the
pytest model: ``_pytest.config.default_plugins``). Third-party plugins are found through the
``sphkit`` entry-point group, one at a time: ``SPHKIT_DISABLE_PLUGIN_AUTOLOAD=1`` loads none,
``SPHKIT_BLOCK_PLUGINS`` (``sphkit -p no:NAME``) blocks single ones, and a plugin whose import,
registration or lifecycle hook raises is reported (:class:`PluginLoadWarning`,
:class:`PluginProblem`) and skipped while the others work.
"""

from __future__ import annotations

import functools
import os
import warnings
from dataclasses import dataclass

import pluggy

PROJECT = "sphkit"
ENTRY_POINT_GROUP = "sphkit"
#: set to 1 to load no entry-point plugins (built-ins only), as PYTEST_DISABLE_PLUGIN_AUTOLOAD
DISABLE_AUTOLOAD_ENV = "SPHKIT_DISABLE_PLUGIN_AUTOLOAD"
#: comma-separated plugin names not to load (the command line's ``-p no:NAME`` sets it)
BLOCK_ENV = "SPHKIT_BLOCK_PLUGINS"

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
    "sphkit.physics.shifting",
    "sphkit.physics.boundaries",
    "sphkit.physics.integrators",
    "sphkit.physics.cases",
    "sphkit.physics.bodies",
    "sphkit.physics.cavity",
    "sphkit.physics.inlet",
    "sphkit.physics.probes",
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


class PluginLoadWarning(UserWarning):
    """A plugin was skipped: blocked, its import failed or its registration hook raised."""


@dataclass(frozen=True)
class PluginProblem:
    """A plugin that is not in use, and why.

    ``name`` is the plugin's name (an entry point's name, or a built-in's module name),
    ``distribution`` the distribution that declares it ("sphkit-kajtar 0.1.0") or "" for a
    plugin not installed through an entry point, ``entry_point`` the entry point
    ("kajtar = sphkit_kajtar") or "", ``reason`` one of "blocked", "import failed",
    "registration failed", "hook failed", and ``error`` the exception as text."""

    name: str
    distribution: str
    entry_point: str
    reason: str
    error: str = ""

    def describe(self) -> str:
        where = ", ".join(x for x in (f"distribution {self.distribution}" if self.distribution else "",
                                      f"entry point {self.entry_point!r} in group {ENTRY_POINT_GROUP!r}"
                                      if self.entry_point else "") if x)
        head = f"plugin {self.name!r}" + (f" ({where})" if where else "")
        if self.reason == "blocked":
            return f"{head} is blocked (-p no:{self.name} or {BLOCK_ENV})"
        return f"{head}: {self.reason}: {self.error}"


def blocked_names(blocked=()) -> set[str]:
    """Plugin names blocked by ``blocked`` and by the comma-separated :data:`BLOCK_ENV`."""
    names = {b.strip() for b in os.environ.get(BLOCK_ENV, "").split(",") if b.strip()}
    return names | {b for b in blocked if b}


def autoload_disabled() -> bool:
    """True when :data:`DISABLE_AUTOLOAD_ENV` is set to anything but "", "0" or "false"."""
    return os.environ.get(DISABLE_AUTOLOAD_ENV, "").strip().lower() not in ("", "0", "false", "no")


def _warn(problem: PluginProblem) -> None:
    if problem.reason != "blocked":
        warnings.warn(problem.describe() + "; sphkit goes on without it", PluginLoadWarning, stacklevel=3)


def plugin_identity(pm: pluggy.PluginManager, plugin) -> tuple[str, str, str]:
    """``(name, distribution, entry point)`` of a registered plugin, as in :class:`PluginProblem`."""
    name = pm.get_name(plugin) or repr(plugin)
    dist, ep = getattr(pm, "sphkit_distributions", {}).get(name, ("", ""))
    return name, dist, ep


def _provider_name(pm: pluggy.PluginManager, plugin) -> str:
    name, dist, _ = plugin_identity(pm, plugin)
    return f"{dist} ({name})" if dist else name


def _load_entry_points(pm: pluggy.PluginManager, problems: list) -> None:
    """Import and register every plugin of the ``sphkit`` entry-point group, one at a time, so
    that a plugin whose import raises is reported (:class:`PluginProblem`) and skipped
    instead of stopping every run."""
    from importlib.metadata import entry_points

    for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
        dist = f"{ep.dist.name} {ep.dist.version}" if ep.dist is not None else ""
        spec = f"{ep.name} = {ep.value}"
        if pm.is_blocked(ep.name):
            problems.append(PluginProblem(ep.name, dist, spec, "blocked"))
            continue
        if pm.get_plugin(ep.name) is not None:
            continue
        try:
            plugin = ep.load()
            pm.register(plugin, name=ep.name)
        except Exception as exc:  # noqa: BLE001 - any failure of third-party code is reported
            problem = PluginProblem(ep.name, dist, spec, "import failed", f"{type(exc).__name__}: {exc}")
            problems.append(problem)
            _warn(problem)
            continue
        pm.sphkit_distributions[ep.name] = (dist, spec)


def make_plugin_manager(load_entry_points: bool | None = None, extra_plugins=(), blocked=()) -> pluggy.PluginManager:
    """A fresh plugin manager with the built-ins, the entry-point plugins and ``extra_plugins``.

    ``load_entry_points``: None = unless :data:`DISABLE_AUTOLOAD_ENV` is set. ``blocked``:
    plugin names (entry-point names, or a built-in's module name) not to load, besides those
    of :data:`BLOCK_ENV`. Plugins that are blocked or fail to import are listed in
    ``pm.sphkit_problems`` (:class:`PluginProblem`)."""
    import importlib

    pm = pluggy.PluginManager(PROJECT)
    pm.add_hookspecs(HookSpecs)
    pm.sphkit_problems = []
    pm.sphkit_distributions = {}
    for name in sorted(blocked_names(blocked)):
        pm.set_blocked(name)
    for name in BUILTIN_PLUGINS:
        if pm.is_blocked(name):
            pm.sphkit_problems.append(PluginProblem(name, "", "", "blocked"))
            continue
        pm.register(importlib.import_module(name), name=name)
    if load_entry_points is None:
        load_entry_points = not autoload_disabled()
    if load_entry_points:
        _load_entry_points(pm, pm.sphkit_problems)
    for plugin in extra_plugins:
        pm.register(plugin, name=getattr(plugin, "__name__", None) or type(plugin).__qualname__)
    return pm


def call_hook(pm: pluggy.PluginManager, hook: str, problems: list | None = None, **kwargs) -> None:
    """Call lifecycle hook ``hook`` of every plugin, each on its own, in pluggy's order.

    A third-party implementation that raises is reported (a :class:`PluginLoadWarning` naming
    its plugin, distribution and entry point, and a :class:`PluginProblem` appended to
    ``problems``) and unregistered, so that one broken observer does not stop a run; an
    exception of a built-in plugin propagates."""
    caller = getattr(pm.hook, hook)
    impls = caller.get_hookimpls()
    if any(impl.hookwrapper or impl.wrapper for impl in impls):
        caller(**kwargs)  # wrappers need pluggy's call loop; no isolation then
        return
    for impl in reversed(impls):
        try:
            impl.function(*[kwargs[a] for a in impl.argnames])
        except Exception as exc:  # noqa: BLE001 - third-party failures are reported, built-ins re-raised
            name, dist, ep = plugin_identity(pm, impl.plugin)
            if name in BUILTIN_PLUGINS:
                raise
            problem = PluginProblem(name, dist, ep, "hook failed", f"{hook} raised {type(exc).__name__}: {exc}")
            if problems is not None:
                problems.append(problem)
            pm.unregister(impl.plugin)
            warnings.warn(problem.describe() + "; the plugin is unregistered, the run goes on",
                          PluginLoadWarning, stacklevel=2)


@functools.lru_cache(maxsize=1)
def default_plugin_manager() -> pluggy.PluginManager:
    """The process-wide plugin manager (built-ins plus installed entry-point plugins)."""
    return make_plugin_manager()
