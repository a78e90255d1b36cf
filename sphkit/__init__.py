"""sphkit: weakly compressible SPH for free-surface flow in complex geometry.

Physics components (kernels, equations of state, boundaries, ...) are plugins selected by a
``kind`` string in a YAML config; the core composes their numba functions into compiled passes.
"""

__version__ = "0.1.0"


def open_run(path):
    """Open a run's netCDF4 output as an :class:`xarray.Dataset` (see :mod:`sphkit.io.netcdf`)."""
    from sphkit.io.netcdf import open_run as _open_run

    return _open_run(path)


def open_ablation(path):
    """The results of a study directory (``sphkit ablate``) as an :class:`xarray.Dataset`
    along ``variant`` (see :func:`sphkit.ablation.open_ablation`)."""
    from sphkit.ablation import open_ablation as _open_ablation

    return _open_ablation(path)


def open_ablation_runs(path, variants=None, combine: bool = False):
    """The run files of a study's variants (see :func:`sphkit.ablation.open_ablation_runs`)."""
    from sphkit.ablation import open_ablation_runs as _open_ablation_runs

    return _open_ablation_runs(path, variants, combine)


__all__ = ["__version__", "open_run", "open_ablation", "open_ablation_runs"]
