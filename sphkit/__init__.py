"""sphkit: weakly compressible SPH for free-surface flow in complex geometry.

Physics components (kernels, equations of state, boundaries, ...) are plugins selected by a
``kind`` string in a YAML config; the core composes their numba functions into compiled passes.
"""

__version__ = "0.1.0"


def open_run(path):
    """Open a run's netCDF4 output as an :class:`xarray.Dataset` (see :mod:`sphkit.io.netcdf`)."""
    from sphkit.io.netcdf import open_run as _open_run

    return _open_run(path)


__all__ = ["__version__", "open_run"]
