"""Filling of the multi-corner die cavity (``configs/die_cavity.yaml``, outline
``configs/geometry/die_cavity.dxf``): 8.7 m/s through a 15 mm gate, to 53.64 ms.

What the data must show, with the paper's method and with ``boundary: dummy``: the run
reaches 53.64 ms without blow-up; no fluid particle in the die's wall material at any frame;
the fluid mass equals the prescribed inflow ρ0 w U t at every frame (to one gate row of
particles, or 0.5 %); the frames at 7.15, 25.03, 39.34 and 53.64 ms exist; the fill fraction
grows as the inflow brings fluid in (the die is not full before the last frame: geometric fill
time 63.3 ms). The coarse runs (dx = 2.5 mm, 6 particles across the channel) are in the
default test run; the paper's resolution (dx = 1 mm) is a slow test. Figures:
docs/cases/die_cavity.md.
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from sphkit.config import load_config
from sphkit.engine import Simulation

CONFIG = "configs/die_cavity.yaml"
W, U, RHO0 = 0.015, 8.7, 1000.0
FRAMES_MS = (7.15, 25.03, 39.34, 53.64)
AREA = 8.2603e-3  # m², configs/geometry/README.md


def run(tmp_path, dx: float, boundary=None):
    sets = [f"case.dx={dx}", f"output.path={tmp_path / 'die.nc'}"]
    if boundary == "dummy":
        sets += ["boundary.kind=dummy", "boundary.layers=auto"]
    summary = Simulation(load_config(CONFIG, sets)).run(progress=False)
    return summary, xr.open_dataset(tmp_path / "die.nc")


def check_die(summary, ds, dx: float, report) -> None:
    t = ds.time.values
    mass = ds.total_mass.values
    prescribed = RHO0 * W * U * t
    fill = ds.fill_fraction_die.values
    report({"t_end [ms]": round(1e3 * float(t[-1]), 3), "fill at the frames": [
        round(float(fill[np.argmin(np.abs(t - 1e-3 * f))]), 3) for f in FRAMES_MS],
        "geometric fill at the frames": [round(RHO0 * W * U * 1e-3 * f / (RHO0 * AREA), 3) for f in FRAMES_MS],
        "max |M − ρ0 w U t| [kg/m]": round(float(np.abs(mass - prescribed).max()), 5),
        "max penetration": int(ds.penetration_die.values.max())})
    assert summary["stopped"] is None and abs(t[-1] - 0.05364) < 1e-9
    for f in FRAMES_MS:  # the times to the 0.01 ms they are given in
        assert np.min(np.abs(t - 1e-3 * f)) < 5e-6, f
    assert int(ds.penetration_die.values.max()) == 0
    assert np.all(np.abs(mass - prescribed) <= np.maximum(0.005 * mass, RHO0 * W * dx * 1.0001))
    assert np.all(np.diff(fill) > 0) and fill[-1] < 0.99


@pytest.mark.parametrize("boundary", ["coupled_dynamic", "dummy"])
def test_die_cavity_coarse(tmp_path, boundary, validation_report):
    summary, ds = run(tmp_path, 0.0025, boundary)
    check_die(summary, ds, 0.0025, validation_report)


@pytest.mark.slow
@pytest.mark.validation
@pytest.mark.parametrize("boundary", ["coupled_dynamic", "dummy"])
def test_die_cavity_paper_resolution(tmp_path, boundary, validation_report):
    summary, ds = run(tmp_path, 0.001, boundary)
    check_die(summary, ds, 0.001, validation_report)
