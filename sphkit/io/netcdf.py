"""netCDF4 output of SPH runs: one file per run, appended frame by frame.

Layout of a run file (CF-1.8 style, all quantities in SI units)::

    dimensions:  time = UNLIMITED, particle = n, spatial = dim
    coordinates: time(time)          float64  "s"   simulation time
                 particle(particle)  int64    "1"   permanent particle id 0..n-1
                 spatial(spatial)    int64    "1"   axis index 0..dim-1, attribute axes = "x y[ z]"
    per frame:   position(time, particle, spatial)  float64 "m"
                 velocity(time, particle, spatial)  float64 "m s-1"
                 density(time, particle)            float64 "kg m-3"
                 pressure(time, particle)           float64 "Pa"
                 ... any extra field, e.g. lost(time, particle) int8
    diagnostics: kinetic_energy(time) "J", total_mass(time) "kg", max_speed(time) "m s-1",
                 n_lost(time) int64 "1", dt(time) "s", ... any extra diagnostic
    static:      e.g. mass(particle) "kg", tag(particle) int8
    probes:      only in runs with probes: dimension probe_time = UNLIMITED, coordinate
                 probe_time(probe_time) float64 "s", and each probe's variables
                 probe_NAME(probe_time[, spatial]) float64 with their units

Static particles (``RunWriter(static_particles=..., static_fields=...)``; sphkit's runs with
``output.static_walls: once``): the fields named in ``static_fields`` (sphkit: position,
velocity, lost, state) of particles that never move are written once instead of every frame::

    dimensions:  moving_particle = n_m, static_particle = n_s   (n_m + n_s = n)
    coordinates: moving_particle(moving_particle)  int64 "1"  ids of the other particles, ascending
                 static_particle(static_particle)  int64 "1"  ids of the static particles, ascending
    per frame:   position(time, moving_particle, spatial) ... (the moving particles only)
    static:      position_static(static_particle, spatial) ... (the first frame's values)

Every frame's values of the static particles equal the first frame's bit for bit (the writer
refuses a frame where they do not). :func:`open_run` puts the two parts together again, so that
it returns the same dataset as for a file written without static particles: ``position(time,
particle, spatial)`` and so on, without the ``moving_particle``/``static_particle`` axes and the
``*_static`` variables.

Each per-frame variable (field or diagnostic) takes its data type from the caller: a dtype
declared in ``RunWriter(dtypes=...)``, else the first value written (the array's dtype for a
field, the scalar's type for a diagnostic: Python int → int64, float → float64, a numpy scalar
its own dtype; bool → int8 in both). The per-frame variables are created when the first frame
is written, so a file with no frame yet holds only the coordinates and the static variables.

In 2-D runs extensive quantities (mass, kinetic energy) are per unit depth (kg m-1, J m-1);
the ``units`` attributes keep the 3-D names for simplicity.

The file is written with netCDF4-python rather than xarray because xarray cannot append along
a dimension. :meth:`RunWriter.write_frame` calls ``Dataset.sync()`` after every frame, so a run
that is killed keeps every finished frame and its file stays readable with :func:`open_run`.

HDF5 file locking
-----------------
HDF5 (>= 1.10) takes an exclusive ``flock`` on a file opened for writing, so another process
cannot open a live run's file for reading ("unable to lock file, errno = 11"), and locking fails
outright on some network file systems. This module therefore sets
``HDF5_USE_FILE_LOCKING=FALSE`` (unless the environment already sets it) *before* importing
netCDF4. HDF5 reads the variable whenever it opens a file, so this also takes effect if netCDF4
was imported earlier. Readers must only read frames the writer has synced, which is what the
unlimited ``time`` length reported at open time guarantees.
"""

from __future__ import annotations

import os

os.environ.setdefault("HDF5_USE_FILE_LOCKING", "FALSE")

import datetime as _dt  # noqa: E402
import errno  # noqa: E402
import json  # noqa: E402
from collections.abc import Mapping, Sequence  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import netCDF4  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402
from xarray.backends import BackendArray  # noqa: E402
from xarray.core import indexing  # noqa: E402

__all__ = [
    "DEFAULT_METADATA",
    "DEFAULT_FIELDS",
    "DEFAULT_DIAGNOSTICS",
    "RunWriter",
    "open_run",
    "open_runs",
]

#: ``name -> (units, long_name)`` for the variables sphkit knows about.
DEFAULT_METADATA: dict[str, tuple[str, str]] = {
    # per-frame fields
    "position": ("m", "particle position"),
    "velocity": ("m s-1", "particle velocity"),
    "density": ("kg m-3", "particle density"),
    "pressure": ("Pa", "particle pressure"),
    "lost": ("1", "1 where the particle has left the domain"),
    # diagnostics
    "kinetic_energy": ("J", "total kinetic energy (J m-1 in 2-D)"),
    "total_mass": ("kg", "total particle mass (kg m-1 in 2-D)"),
    "max_speed": ("m s-1", "maximum particle speed"),
    "n_lost": ("1", "number of particles that have left the domain"),
    "dt": ("s", "time step"),
    # static
    "mass": ("kg", "particle mass (kg m-1 in 2-D)"),
    "tag": ("1", "particle type tag"),
}

DEFAULT_FIELDS: tuple[str, ...] = ("position", "velocity", "density", "pressure")
DEFAULT_DIAGNOSTICS: tuple[str, ...] = ("kinetic_energy", "total_mass", "max_speed", "n_lost", "dt")

_AXIS_LABELS = ("x", "y", "z")
_COORDS = ("time", "particle", "spatial")
# Attributes that CF requires to have the data type of their variable.
_TYPED_ATTRS = frozenset({"flag_values", "flag_masks", "valid_min", "valid_max", "valid_range"})
_TIME_CHUNK = 512
#: HDF5 chunk cache of a per-frame field variable while writing [bytes], with one slot: a frame
#: is one chunk, written whole and never read back, so the cache holds at most the last one.
#: netCDF's default (64 MiB, 1000 slots per variable) keeps every frame written in memory until
#: it is full: 544 MB peak against 255 MB for 101 frames of 86 018 particles (measured).
#: (A size of 0 means netCDF's default, not "no cache".)
FIELD_CHUNK_CACHE = 4 * 1024 * 1024
#: netCDF's default fill of a double (9.969e36), which marks unwritten times in files whose
#: time variable has no NaN fill
_NETCDF_DEFAULT_FILL_F8 = 9.9e36


def _attr_value(value: Any) -> Any:
    """Convert a Python value to something netCDF can store as an attribute."""
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    if isinstance(value, (str, int, float, np.integer, np.floating)):
        return value
    if isinstance(value, np.ndarray) and value.dtype.kind in "iuf":
        return value
    if isinstance(value, Path):
        return str(value)
    return json.dumps(value, default=str)


class RunWriter:
    """Write one SPH run to a netCDF4 file, one frame at a time.

    Parameters
    ----------
    path:
        Output file; parent directories are created. An existing file is refused
        (FileExistsError) unless ``overwrite`` is True or ``append_at`` is given.
    n_particles:
        Number of particles ``n`` (fixed for the run; ids are ``0..n-1``).
    dim:
        Number of spatial dimensions (1, 2 or 3).
    static:
        Time-independent per-particle arrays, each of shape ``(n,)`` or ``(n, dim)``, e.g.
        ``{"mass": m, "tag": tag}`` with ``m`` in kg (kg m-1 in 2-D).
    attrs:
        Global attributes (run configuration). Strings, ints and floats are stored as is,
        bools as 0/1, anything else (dicts, lists) as JSON text.
    fields:
        Names of the per-frame particle fields passed to :meth:`write_frame`. Each takes its
        shape from the first array written, ``(n,)`` -> ``(time, particle)`` and ``(n, dim)``
        -> ``(time, particle, spatial)``, and its dtype from ``dtypes`` or else from that
        array (bool is stored as int8). sphkit's runs write ``position``/``velocity``
        ``(n, dim)`` float64 [m, m s-1], ``density`` ``(n,)`` float64 [kg m-3], ``pressure``
        ``(n,)`` float64 [Pa] and ``lost`` ``(n,)`` int8.
    diagnostics:
        Names of the per-frame scalar diagnostics. Each takes its dtype from ``dtypes`` or
        else from the first value written (Python int → int64, float → float64, a numpy
        scalar its own dtype, bool → int8). Units from ``metadata``, e.g. kinetic_energy J,
        total_mass kg, max_speed m s-1, n_lost 1, dt s.
    metadata:
        ``name -> (units, long_name)`` merged over :data:`DEFAULT_METADATA`. Names not in
        either get units ``"1"`` and their name as long_name.
    static_attrs:
        ``name -> {attribute: value}`` extra attributes for static variables, e.g.
        ``{"tag": {"flag_values": [0, 1, 2], "flag_meanings": "fluid wall inlet"}}``.
    dtypes:
        ``name -> dtype`` (anything :class:`numpy.dtype` accepts) declared for fields and
        diagnostics; values written are cast to it, and a value of another kind (a float for
        an integer variable) raises TypeError.
    compression:
        zlib level (1–9, with HDF5's byte shuffle) of the per-frame field variables; 0 = none.
    probes:
        ``name -> (vector, units, long_name)`` of probe variables, written on their own
        unlimited ``probe_time`` axis by :meth:`write_probe_samples` (float64; a ``vector``
        has ``dim`` components along ``spatial``). None or empty: no probe axis.
    static_particles:
        Permanent ids of the particles whose ``static_fields`` never change (walls that do not
        move): those fields are written once, with the first frame, for these particles, and
        every frame holds them for the other particles only (module docstring). Each later
        frame must carry the first frame's values of them bit for bit (else ValueError). None,
        empty or every particle: the ordinary layout. When appending, they must be the ids the
        file was written with.
    static_fields:
        The fields (of ``fields``) written once for ``static_particles``.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        n_particles: int,
        dim: int,
        static: Mapping[str, np.ndarray],
        attrs: Mapping[str, Any],
        fields: Sequence[str] = DEFAULT_FIELDS,
        diagnostics: Sequence[str] = DEFAULT_DIAGNOSTICS,
        metadata: Mapping[str, tuple[str, str]] | None = None,
        static_attrs: Mapping[str, Mapping[str, Any]] | None = None,
        dtypes: Mapping[str, Any] | None = None,
        overwrite: bool = False,
        append_at: int | None = None,
        probes: Mapping[str, tuple[bool, str, str]] | None = None,
        compression: int = 0,
        static_particles: Sequence[int] | np.ndarray | None = None,
        static_fields: Sequence[str] = (),
    ) -> None:
        n_particles = int(n_particles)
        dim = int(dim)
        if n_particles < 1:
            raise ValueError(f"n_particles must be >= 1, got {n_particles}")
        if dim not in (1, 2, 3):
            raise ValueError(f"dim must be 1, 2 or 3, got {dim}")
        self.path = Path(path)
        self.n_particles = n_particles
        self.dim = dim
        self.fields = tuple(fields)
        self.diagnostics = tuple(diagnostics)
        self._metadata = {**DEFAULT_METADATA, **(metadata or {})}
        self._n_frames = 0
        #: ``(static ids, moving ids)``, ascending, or None for the ordinary layout
        self._split = _split_particles(static_particles, static_fields, self.fields, n_particles)
        self.static_fields = tuple(static_fields) if self._split else ()
        once = (*("moving_particle", "static_particle"), *(f"{f}_static" for f in self.static_fields))
        self._dtypes = _checked_declarations(self.fields, self.diagnostics, static, dtypes or {},
                                             static_attrs or {}, tuple(probes or ()), once if self._split else ())
        self.probes = dict(probes or {})
        self.compression = int(compression)
        #: field name -> the values of the static particles written once (read back when appending)
        self._static_values: dict[str, np.ndarray] = {}

        if append_at is not None:
            self._ds = _open_for_append(self.path, n_particles, dim, int(append_at), self._split)
            self._n_frames = int(append_at)
            for name in self.static_fields:
                if f"{name}_static" in self._ds.variables:
                    self._static_values[name] = np.ma.getdata(self._ds.variables[f"{name}_static"][...])
            return
        if self.path.exists() and not overwrite:
            raise FileExistsError(f"{self.path} exists; refusing to overwrite it (pass overwrite=True, "
                                  f"on the command line --overwrite, or choose another output path)")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._ds = netCDF4.Dataset(self.path, mode="w", format="NETCDF4")
        try:
            _define_coordinates(self._ds, n_particles, dim, self._split)
            _define_static(self._ds, static, static_attrs or {}, self._metadata, n_particles, dim)
            if self.probes:
                _define_probes(self._ds, self.probes)
            _set_global_attrs(self._ds, attrs)
            self._ds.sync()
        except BaseException:
            self._ds.close()
            raise

    @property
    def n_frames(self) -> int:
        """Number of frames written so far."""
        return self._n_frames

    def write_frame(
        self, time: float, fields: Mapping[str, np.ndarray], diagnostics: Mapping[str, float]
    ) -> int:
        """Append one frame and sync it to disk; return the frame's index.

        ``time`` is the simulation time in s. ``fields`` must hold exactly the names given
        to the constructor, each array in particle-id order; ``diagnostics`` likewise.
        Raises ValueError on missing/unexpected names or a wrong array shape (the message
        names the field, the expected and the actual shape), TypeError on a value whose kind
        does not fit its variable (see the ``dtypes`` parameter). The first call creates the
        per-frame variables, with the dtypes described in the class docstring.
        """
        if not self._ds.isopen():
            raise ValueError(f"RunWriter for {self.path} is closed")
        _check_frame_names("field", fields, self.fields)
        _check_frame_names("diagnostic", diagnostics, self.diagnostics)
        # Validate everything before writing anything, so a bad call leaves no partial frame.
        ds, n, dim = self._ds, self.n_particles, self.dim
        arrays = {name: _field_array(ds, self._dtypes, name, fields[name], n, dim) for name in self.fields}
        scalars = {name: _diagnostic_array(ds, self._dtypes, name, diagnostics[name])
                   for name in self.diagnostics}
        once = {}
        if self._split:
            static_ids, moving_ids = self._split
            for name in self.static_fields:
                fixed = arrays[name][static_ids]
                known = self._static_values.get(name)
                if known is None:
                    once[name] = fixed
                else:
                    _check_unchanged(name, known, fixed, static_ids)
                arrays[name] = arrays[name][moving_ids]
        i = self._n_frames
        _reserve_space(self.path, sum(a.nbytes for a in (*arrays.values(), *once.values())) + 8 * (len(scalars) + 1))
        _append_frame(ds, self._metadata, i, time, arrays, scalars, self.compression, once, self.static_fields)
        self._static_values.update(once)
        self._n_frames = i + 1
        return i

    def write_probe_samples(self, start: int, times: np.ndarray, values: Mapping[str, np.ndarray]) -> None:
        """Write probe samples at indices ``start`` … ``start + k − 1`` of the ``probe_time``
        axis: ``times`` (k,) [s] and, for each declared probe variable, ``values[name]`` of
        shape (k,) or, for a vector, (k, dim); the times last, then sync (a sample whose time
        is unset was cut off, and :func:`open_run` leaves it out)."""
        if not self._ds.isopen():
            raise ValueError(f"RunWriter for {self.path} is closed")
        _check_frame_names("probe variable", values, tuple(self.probes))
        k = len(times)
        arrays = {}
        for name, (vector, _, _) in self.probes.items():
            arr = np.asarray(values[name], dtype=np.float64)
            expected = (k, self.dim) if vector else (k,)
            if arr.shape != expected:
                raise ValueError(f"probe variable {name!r}: expected shape {expected}, got {arr.shape}")
            arrays[name] = arr
        _reserve_space(self.path, sum(a.nbytes for a in arrays.values()) + 8 * k)
        ds = self._ds
        for name, arr in arrays.items():
            ds.variables[name][start:start + k] = arr
        ds.variables["probe_time"][start:start + k] = np.asarray(times, dtype=np.float64)
        ds.sync()

    def close(self) -> None:
        """Close the file (idempotent), and free the disk blocks reserved past its end."""
        if self._ds.isopen():
            self._ds.close()
            try:
                os.truncate(self.path, self.path.stat().st_size)
            except OSError:
                pass

    def __enter__(self) -> RunWriter:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "open" if self._ds.isopen() else "closed"
        return (
            f"RunWriter({str(self.path)!r}, n_particles={self.n_particles}, dim={self.dim}, "
            f"n_frames={self._n_frames}, {state})"
        )


# -- definition of a run file (helpers of RunWriter) -------------------------------------------


def _open_for_append(path: Path, n: int, dim: int, frame: int, split=None):
    """``path`` opened for appending at frame index ``frame``; ValueError unless it is a run
    file of ``n`` particles in ``dim`` dimensions with at least ``frame`` frames, written with
    the static particles of ``split`` (:func:`_split_particles`; None: without any)."""
    if not path.exists():
        raise FileNotFoundError(f"{path}: no run file to append to")
    ds = netCDF4.Dataset(path, mode="a")
    try:
        sizes = {k: v.size for k, v in ds.dimensions.items()}
        if sizes.get("particle") != n or sizes.get("spatial") != dim:
            raise ValueError(f"{path}: {sizes.get('particle')} particles in {sizes.get('spatial')}-D, "
                             f"expected {n} in {dim}-D")
        if sizes.get("time", 0) < frame:
            raise ValueError(f"{path}: {sizes.get('time', 0)} frames, cannot append at frame {frame}")
        theirs = np.ma.getdata(ds.variables["static_particle"][...]) if "static_particle" in ds.variables else None
        if (theirs is None) != (split is None) or (split is not None and not np.array_equal(theirs, split[0])):
            had = "no static particles" if theirs is None else f"{theirs.size} static particles"
            given = "no static particles" if split is None else f"{split[0].size} static particles"
            if theirs is not None and split is not None and theirs.size == split[0].size:
                given += " of other ids"
            raise ValueError(f"{path}: written with {had} (fields written once), cannot append with {given}")
        for var in ds.variables.values():
            if var.dimensions[:2] in (("time", "particle"), ("time", "moving_particle")):
                var.set_var_chunk_cache(size=FIELD_CHUNK_CACHE, nelems=1, preemption=1.0)
    except BaseException:
        ds.close()
        raise
    return ds


def _split_particles(static_particles, static_fields: Sequence[str], fields: tuple[str, ...],
                     n: int) -> tuple[np.ndarray, np.ndarray] | None:
    """``(static ids, moving ids)`` (int64, ascending) of :class:`RunWriter`'s
    ``static_particles`` among ``n`` particles, or None where the file keeps the ordinary
    layout (no static particle, or no moving one: a netCDF dimension cannot have length 0).
    ValueError for ids out of range or repeated, or ``static_fields`` not among ``fields``."""
    unknown = [f for f in static_fields if f not in fields]
    if unknown:
        raise ValueError(f"static_fields {unknown} are not among the fields {list(fields)}")
    if static_particles is None or not static_fields:
        return None
    ids = np.asarray(static_particles, dtype=np.int64).ravel()
    if ids.size and (ids.min() < 0 or ids.max() >= n):
        raise ValueError(f"static_particles: ids must lie in 0..{n - 1}, got {ids.min()}..{ids.max()}")
    ids = np.unique(ids)
    if ids.size != np.asarray(static_particles).size:
        raise ValueError("static_particles: an id is given more than once")
    if ids.size in (0, n):
        return None
    return ids, np.setdiff1d(np.arange(n, dtype=np.int64), ids, assume_unique=True)


def _check_unchanged(name: str, known: np.ndarray, now: np.ndarray, ids: np.ndarray) -> None:
    """ValueError unless the static particles' values of field ``name`` are ``known`` (those
    written once) bit for bit (so −0.0 differs from 0.0: what is read back is exact)."""
    as_bits = np.dtype(f"u{known.dtype.itemsize}")
    same = known.view(as_bits) == now.view(as_bits)
    if not same.all():
        bad = ids[~same.reshape(len(ids), -1).all(axis=1)]
        raise ValueError(f"field {name!r}: {bad.size} static particle(s) changed since the first frame "
                         f"(ids {bad[:5].tolist()}{' …' if bad.size > 5 else ''}); a field written once "
                         f"(static_fields) must keep its values")


def _checked_declarations(fields: tuple[str, ...], diagnostics: tuple[str, ...], static: Mapping,
                          dtypes: Mapping[str, Any], static_attrs: Mapping,
                          probes: tuple[str, ...] = (), once: tuple[str, ...] = ()) -> dict[str, np.dtype]:
    """Check the names declared to :class:`RunWriter` and return ``dtypes`` as numpy dtypes.

    Raises ValueError where a name is used more than once among the coordinates, ``fields``,
    ``diagnostics``, ``static``, ``probes`` (with their axis ``probe_time``) and ``once`` (the
    names a split layout adds: its two particle axes and the ``*_static`` variables), where
    ``dtypes`` names an undeclared field or diagnostic, or where ``static_attrs`` names a
    variable not in ``static``.
    """
    names = [*_COORDS, *fields, *diagnostics, *static, *((*probes, "probe_time") if probes else ()), *once]
    duplicates = sorted({name for name in names if names.count(name) > 1})
    if duplicates:
        raise ValueError(f"variable names used more than once: {duplicates}")
    parsed = {name: np.dtype(dt) for name, dt in dtypes.items()}
    unknown_dtypes = set(parsed) - set(fields) - set(diagnostics)
    if unknown_dtypes:
        raise ValueError(f"dtypes given for undeclared fields/diagnostics: {sorted(unknown_dtypes)}")
    unknown_attrs = set(static_attrs) - set(static)
    if unknown_attrs:
        raise ValueError(f"static_attrs given for unknown static variables: {sorted(unknown_attrs)}")
    return parsed


def _create_variable(ds, metadata: Mapping[str, tuple[str, str]], name: str, dtype: np.dtype,
                     dims: tuple[str, ...], chunks=None, compression: int = 0):
    """Create variable ``name`` in ``ds`` with its ``units`` and ``long_name`` from
    ``metadata`` (units "1" and the name itself where ``metadata`` lacks it), zlib-compressed
    at level ``compression`` with byte shuffle (0 = not compressed)."""
    units, long_name = metadata.get(name, ("1", name))
    packing = {"zlib": True, "complevel": compression, "shuffle": True} if compression else {}
    var = ds.createVariable(name, dtype, dims, chunksizes=chunks, **packing)
    var.units = units
    var.long_name = long_name
    return var


def _field_dims(vector: bool, n: int, dim: int, particle: str = "particle") -> tuple[tuple[str, ...], tuple[int, ...]]:
    """Dimensions and chunk shape (one frame) of a per-frame field: ``(time, particle,
    spatial)`` for a ``vector`` field of ``n`` particles in ``dim`` dimensions, else
    ``(time, particle)``; ``particle`` names the particle axis."""
    if vector:
        return ("time", particle, "spatial"), (1, n, dim)
    return ("time", particle), (1, n)


def _define_coordinates(ds, n: int, dim: int, split=None) -> None:
    """The dimensions ``time`` (unlimited), ``particle`` (``n``), ``spatial`` (``dim``) and
    their coordinate variables: time [s], particle ids 0..n−1, axis indices 0..dim−1 with
    ``axes`` = "x y[ z]"; with ``split`` (static ids, moving ids), also the axes
    ``static_particle`` and ``moving_particle`` with those ids."""
    ds.createDimension("time", None)
    ds.createDimension("particle", n)
    ds.createDimension("spatial", dim)

    # NaN fill: a frame cut off before its time was written reads as NaN, and open_run drops it
    time = ds.createVariable("time", "f8", ("time",), chunksizes=(_TIME_CHUNK,), fill_value=np.nan)
    time.units = "s"
    time.long_name = "simulation time"
    time.axis = "T"
    particle = ds.createVariable("particle", "i8", ("particle",))
    particle.units = "1"
    particle.long_name = "permanent particle id"
    particle[:] = np.arange(n, dtype=np.int64)
    spatial = ds.createVariable("spatial", "i8", ("spatial",))
    spatial.units = "1"
    spatial.long_name = "spatial axis index"
    spatial.axes = " ".join(_AXIS_LABELS[:dim])
    spatial[:] = np.arange(dim, dtype=np.int64)
    if split is not None:
        for axis, ids, what in (("static_particle", split[0], "whose fields marked static are written once"),
                                ("moving_particle", split[1], "whose every field is written every frame")):
            ds.createDimension(axis, ids.size)
            var = ds.createVariable(axis, "i8", (axis,))
            var.units = "1"
            var.long_name = f"permanent id of the particles {what}"
            var[:] = ids


def _define_probes(ds, probes: Mapping[str, tuple[bool, str, str]]) -> None:
    """The unlimited ``probe_time`` axis (NaN fill: a sample cut off before its time was
    written reads NaN) and one float64 variable per probe quantity, ``(probe_time,)`` or, for
    a vector, ``(probe_time, spatial)``, with its units and long_name."""
    ds.createDimension("probe_time", None)
    time = ds.createVariable("probe_time", "f8", ("probe_time",), chunksizes=(_TIME_CHUNK,), fill_value=np.nan)
    time.units = "s"
    time.long_name = "simulation time of the probe samples"
    dim = ds.dimensions["spatial"].size
    for name, (vector, units, long_name) in probes.items():
        dims, chunks = (("probe_time", "spatial"), (_TIME_CHUNK, dim)) if vector else (("probe_time",), (_TIME_CHUNK,))
        var = ds.createVariable(name, "f8", dims, chunksizes=chunks, fill_value=np.nan)
        var.units = units
        var.long_name = long_name


def _define_static(ds, static: Mapping[str, np.ndarray], static_attrs: Mapping,
                   metadata: Mapping[str, tuple[str, str]], n: int, dim: int) -> None:
    """Write the time-independent variables: each array of ``static`` has shape ``(n,)`` or
    ``(n, dim)`` (else ValueError), bool is stored as int8; ``static_attrs[name]`` adds
    attributes, those CF types by their variable (``_TYPED_ATTRS``) cast to its dtype."""
    for name, values in static.items():
        arr = np.asarray(values)
        if arr.shape == (n,):
            dims = ("particle",)
        elif arr.shape == (n, dim):
            dims = ("particle", "spatial")
        else:
            raise ValueError(
                f"static {name!r}: expected shape {(n,)} or {(n, dim)}, got {arr.shape}"
            )
        if arr.dtype == np.bool_:
            arr = arr.astype(np.int8)
        var = _create_variable(ds, metadata, name, arr.dtype, dims)
        for key, value in static_attrs.get(name, {}).items():
            if key in _TYPED_ATTRS:
                value = np.asarray(value, dtype=arr.dtype)
            var.setncattr(key, _attr_value(value))
        var[:] = arr


def _set_global_attrs(ds, attrs: Mapping[str, Any]) -> None:
    """Global attributes: ``attrs`` (see :func:`_attr_value`), ``Conventions`` = CF-1.8, a
    default ``title``, ``history`` (creation stamp before any given history) and the sphkit
    version where it can be read."""
    for key, value in attrs.items():
        ds.setncattr(key, _attr_value(value))
    ds.Conventions = "CF-1.8"
    if "title" not in attrs:
        ds.title = "sphkit SPH run"
    stamp = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    created = f"{stamp}: created by sphkit.io.netcdf.RunWriter"
    ds.history = f"{created}\n{attrs['history']}" if "history" in attrs else created
    try:
        import sphkit

        ds.sphkit_version = str(sphkit.__version__)
    except Exception:  # noqa: BLE001 - version stamp is best effort
        pass


# -- checks of a frame's values (helpers of RunWriter.write_frame) -----------------------------


def _check_frame_names(kind: str, given: Mapping, declared: tuple[str, ...]) -> None:
    """ValueError unless the names ``given`` for a frame are exactly those ``declared``;
    ``kind`` ('field', 'diagnostic') names them in the message."""
    missing = [name for name in declared if name not in given]
    extra = [name for name in given if name not in declared]
    if missing or extra:
        raise ValueError(f"{kind}s: missing {missing}, not declared {extra}")


def _target_dtype(ds, declared: Mapping[str, np.dtype], kind: str, name: str, given: np.dtype) -> np.dtype:
    """The dtype of variable ``name``: the existing variable's, else the one ``declared``, else
    ``given``. Raises TypeError if ``given`` data cannot be stored in it without changing
    kind (e.g. float data in an integer variable); ``kind`` ('field', 'diagnostic') names it
    in the message."""
    if name in ds.variables:
        target = np.dtype(ds.variables[name].dtype)
    else:
        target = declared.get(name, given)
    if not np.can_cast(given, target, casting="same_kind"):
        raise TypeError(f"{kind} {name!r}: cannot store {given} data in a {target} variable")
    return target


def _field_array(ds, declared: Mapping[str, np.dtype], name: str, value: Any, n: int, dim: int) -> np.ndarray:
    """``value`` of field ``name`` as the array to store: shape ``(n,)`` or ``(n, dim)`` (the
    existing variable's, once created; else ValueError), bool as int8, cast to the target
    dtype of :func:`_target_dtype`."""
    arr = np.asarray(value)
    if arr.dtype == np.bool_:
        arr = arr.astype(np.int8)
    if name in ds.variables:
        expected = (n, dim) if ds.variables[name].ndim == 3 else (n,)
        if arr.shape != expected:
            raise ValueError(f"field {name!r}: expected shape {expected}, got {arr.shape}")
    elif arr.shape not in ((n,), (n, dim)):
        raise ValueError(
            f"field {name!r}: expected shape {(n,)} or {(n, dim)}, got {arr.shape}"
        )
    return arr.astype(_target_dtype(ds, declared, "field", name, arr.dtype), copy=False)


def _diagnostic_array(ds, declared: Mapping[str, np.dtype], name: str, value: Any) -> np.ndarray:
    """``value`` of diagnostic ``name`` as the 0-d array to store: a number (else ValueError
    for a non-scalar, TypeError for a non-number), bool as int8, cast to the target dtype of
    :func:`_target_dtype`."""
    arr = np.asarray(value)
    if arr.shape != ():
        raise ValueError(f"diagnostic {name!r}: expected a scalar, got shape {arr.shape}")
    if arr.dtype == np.bool_:
        arr = arr.astype(np.int8)
    if arr.dtype.kind not in "iuf":
        raise TypeError(f"diagnostic {name!r}: expected a number, got {value!r}")
    return arr.astype(_target_dtype(ds, declared, "diagnostic", name, arr.dtype), copy=False)


def _append_frame(ds, metadata: Mapping[str, tuple[str, str]], i: int, time,
                  arrays: Mapping[str, np.ndarray], scalars: Mapping[str, np.ndarray],
                  compression: int = 0, once: Mapping[str, np.ndarray] | None = None,
                  static_fields: tuple[str, ...] = ()) -> None:
    """Write frame ``i`` at ``time`` [s]: the checked field ``arrays`` and diagnostic
    ``scalars`` (creating their variables on the first frame, with one frame per chunk for
    fields and ``_TIME_CHUNK`` frames for diagnostics), then the time, then sync. ``once``:
    the static particles' values to write as ``NAME_static`` (first frame of a split layout);
    the fields of ``static_fields`` then lie on the ``moving_particle`` axis."""
    dim = ds.dimensions["spatial"].size
    for name, arr in (once or {}).items():
        dims = ("static_particle", "spatial") if arr.ndim == 2 else ("static_particle",)
        units, long_name = metadata.get(name, ("1", name))
        var = ds.variables.get(name + "_static")  # there already if a first try of this frame failed
        if var is None:
            var = _create_variable(ds, {name + "_static": (units, f"{long_name} of the static particles (constant "
                                                                  f"in time, written once)")},
                                   name + "_static", arr.dtype, dims, compression=compression)
        var[:] = arr
    for name, arr in arrays.items():
        if name not in ds.variables:
            dims, chunks = _field_dims(arr.ndim == 2, arr.shape[0], dim,
                                       "moving_particle" if name in static_fields else "particle")
            _create_variable(ds, metadata, name, arr.dtype, dims, chunks, compression).set_var_chunk_cache(
                size=FIELD_CHUNK_CACHE, nelems=1, preemption=1.0)
        ds.variables[name][i] = arr
    for name, value in scalars.items():
        if name not in ds.variables:
            _create_variable(ds, metadata, name, value.dtype, ("time",), (_TIME_CHUNK,))
        ds.variables[name][i] = value
    # Written last: a frame whose time is set is complete.
    ds.variables["time"][i] = float(time)
    ds.sync()


#: room reserved for a frame beyond its raw bytes: HDF5's chunk index and metadata [bytes]
_FRAME_RESERVE_MARGIN = 256 * 1024
_FULL_ERRNOS = (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)
#: fallocate(2) mode: allocate blocks past the end of the file without changing its size
_FALLOC_FL_KEEP_SIZE = 1


def _linux_fallocate():
    """libc's fallocate(fd, mode, offset, len), or None where there is none (not Linux)."""
    import ctypes

    try:
        func = ctypes.CDLL(None, use_errno=True).fallocate
    except (AttributeError, OSError):
        return None
    func.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int64, ctypes.c_int64]
    func.restype = ctypes.c_int
    return func


_fallocate = _linux_fallocate()


def _reserve_space(path: Path, nbytes: int) -> None:
    """Make sure the next frame (``nbytes`` of data plus a margin) fits before HDF5 writes it,
    so that a full disk or a file-size limit is found while the file is still consistent:
    OSError then, and nothing of the frame is written (a write that fails inside HDF5 leaves
    a file that no longer opens). The limit is the process's RLIMIT_FSIZE; the disk blocks
    are allocated past the end of the file without changing its size (Linux fallocate with
    FALLOC_FL_KEEP_SIZE), and HDF5 then writes the frame into them. Where the file system
    cannot allocate ahead, nothing is reserved."""
    import resource

    need = int(nbytes * 1.1) + _FRAME_RESERVE_MARGIN
    size = path.stat().st_size
    limit = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    if limit != resource.RLIM_INFINITY and size + need > limit:
        raise OSError(errno.EFBIG, f"no room for the next frame ({need / 1e6:.2f} MB) in {path}: the file-size "
                                   f"limit (ulimit -f) is {limit / 1e6:.2f} MB")
    if _fallocate is None:
        return
    import ctypes

    fd = os.open(path, os.O_WRONLY)
    try:
        if _fallocate(fd, _FALLOC_FL_KEEP_SIZE, size, need) != 0:
            err = ctypes.get_errno()
            if err in _FULL_ERRNOS:
                raise OSError(err, f"no room for the next frame ({need / 1e6:.2f} MB) in {path}: {os.strerror(err)}")
    finally:
        os.close(fd)


def _label_spatial(ds: xr.Dataset) -> xr.Dataset:
    if "spatial" not in ds.coords:
        return ds
    attrs = dict(ds["spatial"].attrs)
    axes = str(attrs.get("axes", " ".join(_AXIS_LABELS[: ds.sizes["spatial"]]))).split()
    attrs["long_name"] = "spatial axis"
    return ds.assign_coords(spatial=("spatial", axes, attrs))


class _JoinedField(BackendArray):
    """A field of a split layout (module docstring) read as ``(time, particle[, spatial])``:
    each read takes the moving particles' values from the file, lazily, and the static
    particles' from the values written once (``static``, in memory), broadcast over time."""

    def __init__(self, moving: xr.Variable, static: np.ndarray, is_static: np.ndarray, rank: np.ndarray):
        self._moving = moving
        self._static = static
        self._is_static = is_static  # per particle id: written once
        self._rank = rank  # per particle id: its index along moving_particle or static_particle
        self.shape = (moving.shape[0], is_static.size, *moving.shape[2:])
        self.dtype = moving.dtype

    def __getitem__(self, key):
        return indexing.explicit_indexing_adapter(key, self.shape, indexing.IndexingSupport.OUTER, self._read)

    def _read(self, key: tuple) -> np.ndarray:
        """The values at the outer index ``key`` (per axis an int, a slice or an int array)."""
        key = tuple(key) + (slice(None),) * (len(self.shape) - len(key))
        dropped = tuple(isinstance(k, (int, np.integer)) for k in key)
        key = tuple(slice(int(k) % n, int(k) % n + 1) if d else k for k, n, d in zip(key, self.shape, dropped))
        lengths = [len(range(*k.indices(n))) if isinstance(k, slice) else len(k) for k, n in zip(key, self.shape)]
        ids = np.arange(self.shape[1])[key[1]]
        fixed = self._is_static[ids]
        out = np.empty(lengths, dtype=self.dtype)
        moving = self._rank[ids[~fixed]]
        if moving.size:
            step = _as_slice(moving)
            out[:, ~fixed] = self._moving[(key[0], step, *key[2:])].values
        if fixed.any():
            values = self._static[self._rank[ids[fixed]]]
            if len(key) > 2:
                values = values[:, key[2]]
            out[:, fixed] = values
        return out[tuple(0 if d else slice(None) for d in dropped)]


def _as_slice(index: np.ndarray):
    """``index`` (ints) as a slice where it is a run of consecutive ascending ones: one
    contiguous read of the file instead of a gather."""
    if index[-1] - index[0] + 1 == index.size and np.all(np.diff(index) == 1):
        return slice(int(index[0]), int(index[-1]) + 1)
    return index


def _join_static(ds: xr.Dataset) -> xr.Dataset:
    """``ds`` of a split layout (module docstring) as the ordinary layout: each field on
    ``moving_particle`` with its ``NAME_static`` put together on ``particle`` (lazily, see
    :class:`_JoinedField`; the static values, one frame's worth of the static particles, are
    held in memory), the two axes and the ``*_static`` variables dropped."""
    if "moving_particle" not in ds.sizes:
        return ds
    n = ds.sizes["particle"]
    static_ids = ds["static_particle"].values
    is_static = np.zeros(n, dtype=bool)
    is_static[static_ids] = True
    rank = np.empty(n, dtype=np.int64)
    rank[static_ids] = np.arange(static_ids.size)
    rank[~is_static] = np.arange(n - static_ids.size)
    joined = {}
    for name, var in ds.data_vars.items():
        if "moving_particle" not in var.dims:
            continue
        moving = var.variable
        data = _JoinedField(moving, ds[f"{name}_static"].values, is_static, rank)
        # as xarray's own backend wraps its arrays (copy on write, cached once loaded)
        wrapped = indexing.MemoryCachedArray(indexing.CopyOnWriteArray(indexing.LazilyIndexedArray(data)))
        encoding = {k: v for k, v in moving.encoding.items()
                    if k not in ("chunksizes", "original_shape", "preferred_chunks")}
        dims = tuple("particle" if d == "moving_particle" else d for d in moving.dims)
        joined[name] = xr.Variable(dims, wrapped, attrs=moving.attrs, encoding=encoding)
    drop = [f"{name}_static" for name in joined] + ["moving_particle", "static_particle"]
    out = ds.drop_vars(drop).assign(joined)
    # the variables in the order of an ordinary file: the coordinates, then as written
    order = [name for name in ds.data_vars if name not in drop]
    return out[order]


def open_run(path: str | os.PathLike) -> xr.Dataset:
    """Open a run file as a lazily loaded :class:`xarray.Dataset`.

    The ``spatial`` coordinate is labelled ``"x"``, ``"y"`` (, ``"z"``), so components are
    selected with ``ds.position.sel(spatial="x")``. Probe variables (``probe_NAME``) lie on
    their own ``probe_time`` axis. Works on a file whose writer is still open or was killed:
    the dataset holds every frame and probe sample synced before the call, and leaves out a
    frame or sample whose writing was cut off (its time, written last, is unset). Close the dataset (or
    use it as a context manager) when done.
    """
    raw = xr.open_dataset(path, engine="netcdf4", decode_timedelta=False)
    ds = _join_static(raw)
    if "time" in ds.sizes and ds.sizes["time"]:
        t = ds["time"].values
        complete = np.isfinite(t) & (np.abs(t) < _NETCDF_DEFAULT_FILL_F8)
        if not complete.all():
            ds = ds.isel(time=np.flatnonzero(complete))
    if "probe_time" in ds.sizes and ds.sizes["probe_time"]:
        written = np.isfinite(ds["probe_time"].values)
        if not written.all():
            ds = ds.isel(probe_time=np.flatnonzero(written))
    ds = _label_spatial(ds)
    # closing the derived dataset must close the file (else it stays open in this process and
    # a writer cannot replace it)
    if ds is not raw:
        ds.set_close(raw.close)
    return ds


def open_runs(paths: Sequence[str | os.PathLike], variant_names: Sequence[str]) -> xr.Dataset:
    """Open several runs and concatenate them along a new ``variant`` dimension.

    Runs are aligned with an outer join: differing particle counts or time axes are padded
    with NaN (integer variables then become float). Global attributes that differ between
    runs are dropped.
    """
    paths = list(paths)
    variant_names = [str(name) for name in variant_names]
    if len(paths) != len(variant_names):
        raise ValueError(f"{len(paths)} paths but {len(variant_names)} variant names")
    if not paths:
        raise ValueError("open_runs needs at least one path")
    datasets = [open_run(path) for path in paths]
    try:
        combined = xr.concat(
            datasets,
            dim=xr.DataArray(variant_names, dims="variant", name="variant"),
            data_vars="all",
            coords="different",
            compat="equals",
            join="outer",
            combine_attrs="drop_conflicts",
        )
    except BaseException:
        for ds in datasets:
            ds.close()
        raise
    return combined
