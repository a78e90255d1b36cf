"""Input/output for sphkit runs (netCDF4 run files: :mod:`sphkit.io.netcdf`)."""
