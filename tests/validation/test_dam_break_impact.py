"""Dam-break impact on the far wall (configs/dam_break_impact.yaml and
configs/dam_break_impact_paper_method.yaml): the sensors at 0.01 H, 0.1 H and 0.27 H, read
from the fluid (the probes' default interpolation) and from the wall particles (``source:
wall``), at dx = H/60 for the two shipped configs (Adami's wall pressure on dummy walls and on
the coupled dynamic walls' dummies) and for the continuity dummies of configs/dam_break.yaml,
and at H/120 for the agreement of the two shipped configs, a target not yet met
(docs/validation.md, "Dam-break impact on the far wall"). Marked ``long``: 2–3 min per run
at H/60, 10–11 min at H/120, on one thread."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import sphkit
from sphkit.analysis.metrics import impact_sensor_summary
from sphkit.config import validate_config
from sphkit.config.loading import apply_overrides, read_yaml
from sphkit.engine import Simulation

CONFIGS = Path(__file__).parents[2] / "configs"
SENSORS = ("P1", "P2", "P3")
RUNS = {
    "default": ("dam_break_impact.yaml", []),
    "paper_method": ("dam_break_impact_paper_method.yaml", []),
    # the walls of configs/dam_break.yaml: the dummies' density evolved by continuity
    "continuity_walls": ("dam_break_impact.yaml", ["boundary={kind: dummy, layers: auto, clamp: true}"]),
}
_results: dict[tuple[str, float], dict] = {}


def _run(tmp_path, name, dx=0.005):
    """The sensors' summaries (impact_sensor_summary) of run ``name`` at ``dx`` [m]."""
    if (name, dx) in _results:
        return _results[name, dx]
    file, sets = RUNS[name]
    out = tmp_path / f"{name}_{dx:g}.nc"
    data = apply_overrides(read_yaml(CONFIGS / file), [f"output.path={out}", "run.threads=1", "run.progress=false",
                                                       f"case.dx={dx}", *sets])
    sensors = [p for p in data["probes"] if p["name"] in SENSORS]
    data["probes"] += [dict(p, name=p["name"] + "_wall", source="wall") for p in sensors]
    cfg = validate_config(data)
    Simulation(cfg).run(progress=False)
    H, g, rho0 = cfg.case.column[1], cfg.case.gravity, 1000.0
    with sphkit.open_run(out) as ds:
        t = ds.probe_time.values
        _results[name, dx] = {k[len("probe_"):]: impact_sensor_summary(
            t, ds[k].values, pressure_scale=rho0 * g * H, time_scale=math.sqrt(H / g))
            for k in ds.data_vars if k.startswith("probe_P")}
    return _results[name, dx]


@pytest.mark.slow
@pytest.mark.long
@pytest.mark.validation
@pytest.mark.parametrize("name", list(RUNS))
def test_far_wall_sensors(tmp_path, name, validation_report):
    s = _run(tmp_path, name)
    validation_report({"run": name, **{f"{k} {f}": f"{v[f]:.3f}" for k, v in s.items() for f in v}})
    wet = [s[k]["first_wet"] for k in SENSORS]
    mean = {k: s[k]["mean"] for k in s}
    # the surge reaches the wall at T ≈ 2.5–2.7, the lowest sensor first (measured 2.45–2.71 at
    # P1 and 2.73–3.27 at P3, over runs whose frame intervals, and so time steps, differ)
    assert 2.3 < wet[0] < wet[1] < wet[2] < 3.4
    # after the impact the water over the sensors is in compression, the deepest most (the
    # paper's method's P1 reads 0.43–0.75 ρ0 g H over such runs, its P2 0.41–0.42)
    assert mean["P1"] > mean["P2"] > mean["P3"] > 0
    if name == "continuity_walls":
        # the continuity dummies keep the compression of the impact: their own pressure is
        # 4.9–18.6× the fluid's (measured), no wall load
        for k in SENSORS:
            assert mean[f"{k}_wall"] > 2 * mean[k], k
    else:
        # Adami's extrapolated pressure: the wall particles carry the fluid's load (measured
        # within 0–5 % at T = 3–6)
        for k in SENSORS:
            assert abs(mean[f"{k}_wall"] / mean[k] - 1) < 0.15, k


@pytest.mark.slow
@pytest.mark.long
@pytest.mark.validation
@pytest.mark.xfail(strict=True, reason="target not met: at H/120 the paper's method reads 23–34 % less than "
                   "the default at P1–P3 (medians of runs with different frame intervals), docs/validation.md")
def test_shipped_configs_agree_at_h_over_120(tmp_path, validation_report):
    """At dx = H/120 the quasi-static loads (T = 3…6) of the default and of the paper's method
    agree within 15 % at every sensor. Not met: the run with the configs' frames read −30 / −23 / −34 % (P1 / P2 /
    P3), and the paper's method's P1 reads 0.42–0.59 ρ0 g H over runs whose frame intervals
    (and so time steps) differ; strict, so that it fails once the configs agree."""
    a, b = _run(tmp_path, "default", 0.0025), _run(tmp_path, "paper_method", 0.0025)
    validation_report({f"{k} mean, default / paper's method": f"{a[k]['mean']:.3f} / {b[k]['mean']:.3f}"
                       for k in SENSORS})
    for k in SENSORS:
        assert abs(b[k]["mean"] / a[k]["mean"] - 1) < 0.15, k
