"""Plugin manager and component registry (sphkit.plugins, sphkit.registry)."""

from __future__ import annotations

import types
from pathlib import Path
from typing import ClassVar, Literal

import pytest

import sphkit.plugins
from sphkit.config import ConfigError, run_config_model, validate_config
from sphkit.config.loading import read_yaml
from sphkit.config.model import SLOTS
from sphkit.physics.kernels import Kernel, WendlandC2
from sphkit.plugins import BUILTIN_PLUGINS, hookimpl, make_plugin_manager
from sphkit.registry import DuplicateComponentError, Registry, build_registry

DAM_BREAK = Path(__file__).resolve().parents[1] / "configs" / "dam_break.yaml"

#: built-in kinds every slot must have (at least) and the module that provides them
BUILTINS = {
    "case": ({"dam_break_2d", "hydrostatic_tank_2d", "dam_break_3d", "hydrostatic_tank_3d", "scene",
              "taylor_green_2d", "poiseuille_2d"}, "sphkit.physics.cases"),
    "body": ({"fluid_block", "tank", "solid_block", "plate"}, "sphkit.physics.bodies"),
    "kernel": ({"wendland_c2", "wendland_c4", "cubic_spline", "quintic_spline"}, "sphkit.physics.kernels"),
    "corrector": ({"none"}, "sphkit.physics.correctors"),
    "density_filter": ({"none"}, "sphkit.physics.filters"),
    "diffusion": ({"none"}, "sphkit.physics.diffusion"),
    "shifting": ({"none", "fickian"}, "sphkit.physics.shifting"),
    "boundary": ({"dummy"}, "sphkit.physics.boundaries"),
    "eos": ({"tait", "linear"}, "sphkit.physics.eos"),
    "viscosity": ({"artificial", "none"}, "sphkit.physics.viscosity"),
    "integrator": ({"predictor_corrector", "symplectic"}, "sphkit.physics.integrators"),
    "probe": ({"pressure", "wall_pressure", "force", "body_force", "elevation"}, "sphkit.physics.probes"),
    "metric": ({"dam_break_front", "dam_break_height", "hydrostatic_pressure", "jet_impact", "cavity_filling",
                "mass_balance", "taylor_green", "poiseuille"}, "sphkit.analysis.case_metrics"),
}
#: built-in modules that add kinds to a slot another module also fills: module → (slot, kinds)
MORE_BUILTINS = {
    "sphkit.physics.cavity": ("body", {"cavity", "fluid_region"}),
    "sphkit.physics.inlet": ("body", {"inlet"}),
}


class ProbeKernel(Kernel):
    """A kernel defined by a test plugin (the Wendland C2 shape under a new kind)."""

    kind: Literal["test_kernel"] = "test_kernel"
    support: ClassVar[float] = 2.0

    def norm(self, dim):
        return WendlandC2().norm(dim)

    def shape_functions(self, dim):
        return WendlandC2().shape_functions(dim)


class ProbePlugin:
    """A plugin object with a hook method."""

    @hookimpl
    def sphkit_add_components(self, registry):
        registry.add(ProbeKernel)


class DuplicateWendland(Kernel):
    kind: Literal["wendland_c2"] = "wendland_c2"

    def norm(self, dim):
        return 1.0


def _duplicate_plugin_module():
    """A module-like plugin (named like an installed plugin module) registering wendland_c2 again."""
    mod = types.ModuleType("my_duplicate_plugin")

    @hookimpl
    def sphkit_add_components(registry):
        registry.add(DuplicateWendland)

    mod.sphkit_add_components = sphkit_add_components
    return mod


@pytest.fixture(scope="module")
def builtin_pm():
    return make_plugin_manager(load_entry_points=False)


@pytest.fixture(scope="module")
def builtin_registry(builtin_pm):
    return build_registry(builtin_pm)


# --------------------------------------------------------------------------------------------
# built-ins


def test_builtin_plugins_are_registered_under_their_module_names(builtin_pm):
    for name in BUILTIN_PLUGINS:
        plugin = builtin_pm.get_plugin(name)
        assert plugin is not None, name
        assert plugin.__name__ == name
    assert {p for _, (_, p) in BUILTINS.items()} | set(MORE_BUILTINS) == set(BUILTIN_PLUGINS)


@pytest.mark.parametrize("module", list(MORE_BUILTINS))
def test_more_builtin_modules_add_their_kinds(builtin_registry, module):
    slot, kinds = MORE_BUILTINS[module]
    for kind in kinds:
        cls = builtin_registry.get(slot, kind)
        assert cls.slot == slot and cls.kind_name() == kind and cls.__module__ == module


@pytest.mark.parametrize("slot", list(BUILTINS))
def test_every_builtin_slot_has_its_kinds(builtin_registry, slot):
    kinds, module = BUILTINS[slot]
    assert kinds <= set(builtin_registry.kinds(slot))
    for kind in kinds:
        cls = builtin_registry.get(slot, kind)
        assert cls.slot == slot and cls.kind_name() == kind
        assert cls.__module__ == module
        assert builtin_registry.providers[(slot, kind)] == module


def test_slots_match_the_config_model():
    # every config slot, plus the registry-only slots 'body' (the bodies of a scene),
    # 'metric' (the error figures of a run, computed by ablation studies) and 'probe' (the
    # items of the config's probes list)
    assert set(BUILTINS) == set(SLOTS) | {"body", "metric", "probe"}


def test_provider_attribution_example(builtin_registry):
    assert builtin_registry.providers[("kernel", "wendland_c2")] == "sphkit.physics.kernels"
    assert builtin_registry.providers[("eos", "tait")] == "sphkit.physics.eos"
    table = builtin_registry.as_table()
    assert table["kernel"]["wendland_c2"] == "sphkit.physics.kernels"
    assert set(table) == set(BUILTINS)
    # every provider entry corresponds to one registered class and vice versa
    assert set(builtin_registry.providers) == {(s, k) for s, ks in builtin_registry.components.items() for k in ks}
    assert "<unknown>" not in builtin_registry.providers.values()


def test_registry_get_unknown_kind_names_the_registered_ones(builtin_registry):
    with pytest.raises(KeyError) as info:
        builtin_registry.get("kernel", "nope")
    assert "nope" in str(info.value) and "wendland_c2" in str(info.value)
    assert builtin_registry.kinds("no_such_slot") == {}


def test_kinds_returns_a_copy(builtin_registry):
    builtin_registry.kinds("kernel").clear()
    assert builtin_registry.kinds("kernel")


def test_default_registry_contains_the_builtins():
    from sphkit.registry import default_registry

    reg = default_registry()
    for slot, (kinds, module) in BUILTINS.items():
        assert kinds <= set(reg.kinds(slot))
        for kind in kinds:
            assert reg.providers[(slot, kind)] == module


# --------------------------------------------------------------------------------------------
# a third-party plugin


def test_extra_plugin_adds_a_kernel():
    plugin = ProbePlugin()
    pm = make_plugin_manager(load_entry_points=False, extra_plugins=[plugin])
    reg = build_registry(pm)
    kinds = reg.kinds("kernel")
    assert kinds["test_kernel"] is ProbeKernel
    assert BUILTINS["kernel"][0] <= set(kinds)
    assert reg.providers[("kernel", "test_kernel")] == pm.get_name(plugin)
    assert reg.providers[("kernel", "wendland_c2")] == "sphkit.physics.kernels"


def test_plugin_kernel_is_accepted_by_the_config_model():
    pm = make_plugin_manager(load_entry_points=False, extra_plugins=[ProbePlugin()])
    reg = build_registry(pm)
    model = run_config_model(reg)
    data = read_yaml(DAM_BREAK)
    data["kernel"] = {"kind": "test_kernel", "h_factor": 1.5}
    cfg = validate_config(data, reg)
    assert isinstance(cfg, model)
    assert isinstance(cfg.kernel, ProbeKernel) and cfg.kernel.h_factor == 1.5
    # and it shows up in the schema
    schema = model.model_json_schema()
    assert "test_kernel" in str(schema["properties"]["kernel"]) or "ProbeKernel" in str(schema["properties"]["kernel"])
    assert "ProbeKernel" in schema["$defs"]
    # the built-in-only model rejects it, naming the allowed kinds
    with pytest.raises(ConfigError) as info:
        validate_config(data, build_registry(make_plugin_manager(load_entry_points=False)))
    assert "kernel.kind" in str(info.value) and "test_kernel" in str(info.value)
    assert "wendland_c2" in str(info.value)


def test_module_plugin_is_attributed_to_its_module_name():
    mod = types.ModuleType("my_probe_plugin")

    @hookimpl
    def sphkit_add_components(registry):
        registry.add(ProbeKernel)

    mod.sphkit_add_components = sphkit_add_components
    reg = build_registry(make_plugin_manager(load_entry_points=False, extra_plugins=[mod]))
    assert reg.providers[("kernel", "test_kernel")] == "my_probe_plugin"


def test_duplicate_kind_names_both_providers():
    pm = make_plugin_manager(load_entry_points=False, extra_plugins=[_duplicate_plugin_module()])
    with pytest.raises(DuplicateComponentError) as info:
        build_registry(pm)
    msg = str(info.value)
    assert "sphkit.physics.kernels" in msg and "my_duplicate_plugin" in msg
    assert "kernel" in msg and "wendland_c2" in msg


def test_duplicate_in_a_bare_registry():
    reg = Registry()
    reg._current_provider = "first"
    reg.add(WendlandC2)
    reg._current_provider = "second"
    with pytest.raises(DuplicateComponentError, match="first.*second"):
        reg.add(DuplicateWendland)
    assert reg.get("kernel", "wendland_c2") is WendlandC2  # the first registration stands


# --------------------------------------------------------------------------------------------
# lifecycle hooks


@pytest.mark.parametrize("name,args", [("sphkit_add_components", ["registry"]),
                                       ("sphkit_run_start", ["run"]),
                                       ("sphkit_step_done", ["run", "step", "time", "dt"]),
                                       ("sphkit_frame_written", ["run", "frame_index", "time"]),
                                       ("sphkit_run_end", ["run", "summary"])])
def test_hooks_are_declared(builtin_pm, name, args):
    hook = getattr(builtin_pm.hook, name, None)
    assert hook is not None, name
    assert hook.spec is not None, f"{name} has no hookspec"
    assert list(hook.spec.argnames) == args


class LifecycleRecorder:
    """A plugin object that records every lifecycle hook the engine fires."""

    def __init__(self):
        self.calls = []

    @hookimpl
    def sphkit_run_start(self, run):
        self.calls.append(("run_start", run))

    @hookimpl
    def sphkit_step_done(self, run, step, time, dt):
        self.calls.append(("step_done", run, step, time, dt))

    @hookimpl
    def sphkit_frame_written(self, run, frame_index, time):
        self.calls.append(("frame_written", run, frame_index, time))

    @hookimpl
    def sphkit_run_end(self, run, summary):
        self.calls.append(("run_end", run, summary))


def test_engine_fires_the_lifecycle_hooks(tmp_path):
    """A plugin registered with the engine's plugin manager sees run_start once, step_done
    after every step (step 1, 2, … at increasing times), frame_written once per frame and
    run_end once, last, with the run's summary."""
    from sphkit.config import load_config
    from sphkit.engine import Simulation

    recorder = LifecycleRecorder()
    pm = make_plugin_manager(extra_plugins=[recorder])
    cfg = load_config(DAM_BREAK, ["case.dx=0.05", "integrator.t_end=0.01", "output.every=0.005",
                                  "run.progress=false", "run.threads=1"])
    sim = Simulation(cfg, tmp_path / "hooks.nc", plugin_manager=pm)
    assert recorder.calls == []  # building the run fires nothing
    summary = sim.run(progress=False)

    calls = recorder.calls
    assert all(c[1] is sim for c in calls)
    kinds = [c[0] for c in calls]
    assert kinds.count("run_start") == 1 and kinds[0] == "run_start"
    assert kinds.count("run_end") == 1 and kinds[-1] == "run_end"
    assert calls[-1][2] is summary

    steps = [c for c in calls if c[0] == "step_done"]
    assert summary["steps"] >= 2 and len(steps) == summary["steps"]
    assert [c[2] for c in steps] == list(range(1, summary["steps"] + 1))
    times = [c[3] for c in steps]
    assert all(b > a for a, b in zip(times, times[1:])) and times[0] > 0.0
    assert all(c[4] > 0.0 for c in steps)
    assert sum(c[4] for c in steps) == pytest.approx(times[-1], rel=1e-12)
    assert times[-1] == summary["t_end"] == pytest.approx(0.01, rel=1e-12)

    frames = [c for c in calls if c[0] == "frame_written"]
    assert summary["frames"] == 3 and len(frames) == summary["frames"]
    assert [c[2] for c in frames] == list(range(summary["frames"]))
    # frame 0 (t = 0) follows run_start; every other frame follows the step that reached its time
    assert kinds[1] == "frame_written" and frames[0][3] == 0.0
    for i, c in enumerate(calls):
        if c[0] == "frame_written" and c[2] > 0:
            assert calls[i - 1][0] == "step_done" and calls[i - 1][3] == c[3]
    assert [c[3] for c in frames[1:]] == pytest.approx([0.005, 0.01], rel=1e-12)


def test_a_misspelled_hook_is_refused():
    from pluggy import PluginValidationError

    class Typo:
        @hookimpl
        def sphkit_run_strat(self, run):
            pass

    pm = make_plugin_manager(load_entry_points=False, extra_plugins=[Typo()])
    with pytest.raises(PluginValidationError):
        pm.check_pending()


def test_hookimpl_marker_belongs_to_the_project():
    assert sphkit.plugins.PROJECT == "sphkit"
    assert hookimpl.project_name == "sphkit"
