"""The Taylor–Green vortex at Re = 100 (configs/taylor_green.yaml: 50 × 50 particles in the
periodic unit square, quintic spline h = dx, laminar ν = 0.01 m² s-1, Fickian shifting A = 10
every 4 steps) to t = 1 s against the exact decay e^{2bt}, b = −8π²ν/L².

Target: the kinetic energy's decay rate within 5 % of exact. Measured (docs/validation.md,
"Taylor–Green vortex"): +1.22 % rate error and an RMS velocity error of 1.45 % of U e^{bt} at
t = 1 s; without shifting the particles disorder along the streamlines and the rate is 4.3×
exact (+331 %). 5–10 s of stepping and a compilation per run on one thread.
"""

from __future__ import annotations

from pathlib import Path

import pytest

import sphkit
from sphkit.analysis.metrics import decay_rate, taylor_green_velocity_error
from sphkit.config import load_config
from sphkit.engine import Simulation

CONFIG = Path(__file__).parents[2] / "configs" / "taylor_green.yaml"

#: measured with the shipped config: decay-rate error, RMS velocity error at t = 1 s
MEASURED_RATE_ERROR = 0.0122
MEASURED_VELOCITY_L2 = 0.0145
#: measured without shifting: the decay rate over the exact one, minus 1
MEASURED_PLAIN_RATE_ERROR = 3.31


def _run(tmp_path, *overrides):
    cfg = load_config(CONFIG, [*overrides, "run.threads=1", f"output.path={tmp_path / 'tg.nc'}"])
    Simulation(cfg, overwrite=True).run(progress=False, log=lambda m: None)
    ds = sphkit.open_run(tmp_path / "tg.nc")
    nu = cfg.viscosity.nu
    rate_error = decay_rate(ds.time.values, ds.kinetic_energy.values) / (2.0 * cfg.case.decay_rate(nu)) - 1.0
    return rate_error, taylor_green_velocity_error(ds, ds.time.size - 1, cfg.case, nu)


@pytest.mark.slow
def test_taylor_green_decays_at_the_exact_rate_with_shifting(tmp_path):
    rate_error, velocity_l2 = _run(tmp_path)
    assert abs(rate_error) < min(0.05, MEASURED_RATE_ERROR + 0.02)
    assert velocity_l2 < MEASURED_VELOCITY_L2 + 0.01


@pytest.mark.slow
def test_without_shifting_the_vortex_decays_several_times_too_fast(tmp_path):
    """The reason the shipped config shifts: plain WCSPH loses the vortex (one-sided)."""
    rate_error, velocity_l2 = _run(tmp_path, "shifting.kind=none")
    assert rate_error > 0.5 * MEASURED_PLAIN_RATE_ERROR
    assert velocity_l2 > 0.2
