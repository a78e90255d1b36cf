"""What a run writes: the netCDF file of a :class:`~sphkit.engine.Simulation`, its static
variables, per-frame fields and diagnostics (:class:`~sphkit.io.netcdf.RunWriter` does the
writing)."""

from __future__ import annotations

import numpy as np
import yaml

from sphkit.config.model import ENGINE_FIELDS, STATIC_WALL_FIELDS
from sphkit.io.netcdf import RunWriter
from sphkit.particles import FLUID, INACTIVE, INLET, LOST
from sphkit.physics.wcsph import MODE_CONTINUITY, MODE_FIXED


class RunOutput:
    """Opens ``sim.output_path`` and writes frames of ``sim``.

    Static: ``mass`` [kg (m^(3−d))], ``tag`` (initial tag; flag values and meanings from the
    scene's tag table), ``body`` (index of the particle's body; meanings = body names). Per
    frame: position, velocity, density, pressure, ``lost`` (int8), ``state`` (current tag,
    int8) and the terms' fields, or those of them ``output.fields`` names (float32 with
    ``output.precision: float32``, zlib-compressed with ``output.compression``); diagnostics
    kinetic_energy, total_mass, max_speed, n_lost, dt, density_min, density_max and the
    terms' diagnostics (dtype of the value returned). With ``output.static_walls: once`` the
    fields of :data:`STATIC_WALL_FIELDS` are written once for the particles of
    :func:`static_particles` (:mod:`sphkit.io.netcdf`, "static particles").
    Global attributes: the resolved config (YAML), each slot's kind and the scales. With
    probes, their variables on the ``probe_time`` axis (:mod:`sphkit.probing`).
    """

    def __init__(self, sim, overwrite: bool = False, append_at: int | None = None):
        """``overwrite``: replace an existing file at ``sim.output_path`` (else refuse it);
        ``append_at``: continue the existing file at this frame index (a resumed run)."""
        pa = sim.particles
        cfg = sim.config
        attrs = {
            "config_yaml": yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False),
            "run_name": cfg.name or "",
        }
        for slot, comp in sim.plan.components.items():
            attrs[f"component_{slot}"] = comp.kind
        for key, value in sim.scales.__dict__.items():
            if key != "tags":
                attrs[f"scale_{key}"] = list(value) if isinstance(value, tuple) else value
        tags = sorted(sim.scales.tags.values.items(), key=lambda kv: kv[1])
        geo = sim.plan.geometry
        static = {"mass": pa.in_id_order("mass"), "tag": pa.in_id_order("tag")}
        static_attrs = {"tag": {"flag_values": np.array([v for _, v in tags], dtype=np.int8),
                                "flag_meanings": " ".join(k.lower() for k, _ in tags)}}
        if geo.body is not None:
            static["body"] = geo.body  # particle ids are the initial order, fluid then walls
            static_attrs["body"] = {"flag_values": np.arange(len(geo.body_names), dtype=np.int16),
                                    "flag_meanings": " ".join(geo.body_names)}
        # the terms' fields (name → (array, units, long_name)) and diagnostics (name → (units,
        # long_name, function of the simulation)), as the simulation holds them
        self.term_fields = sim._term_fields
        self.term_diagnostics = sim._term_diagnostics
        out = cfg.output
        everything = (*ENGINE_FIELDS, *self.term_fields)
        #: the per-frame fields written (output.fields; all by default), in the order of ``everything``
        self.fields = tuple(f for f in everything if out.fields is None or f in out.fields)
        dtypes = {"lost": np.int8, "state": np.int8, "n_lost": np.int64}
        if out.precision == "float32":
            floating = {"position", "velocity", "density", "pressure"} | {
                k for k, v in self.term_fields.items() if np.asarray(getattr(pa, v[0])).dtype.kind == "f"}
            dtypes.update({f: np.float32 for f in self.fields if f in floating})
        dtypes = {k: v for k, v in dtypes.items() if k in self.fields or k == "n_lost"}
        self.writer = RunWriter(
            sim.output_path, sim.n_total, sim.scales.dim,
            static=static,
            attrs=attrs,
            fields=self.fields,
            diagnostics=("kinetic_energy", "total_mass", "max_speed", "n_lost", "dt",
                         "density_min", "density_max", *self.term_diagnostics),
            metadata={"density_min": ("kg m-3", "minimum fluid density"),
                      "density_max": ("kg m-3", "maximum fluid density"),
                      "state": ("1", "current tag of each particle (values and meanings as for tag: "
                                + ", ".join(f"{v} {k.lower()}" for k, v in tags) + ")"),
                      "body": ("1", "index of the particle's body (meanings: its flag_meanings)"),
                      **{k: v[:2] for k, v in self.term_diagnostics.items()},
                      **{k: v[1:] for k, v in self.term_fields.items()}},
            static_attrs=static_attrs,
            # the engine's own integer variables, and float32 where output.precision asks for
            # it; a term's field or diagnostic is otherwise stored with the dtype of its array
            # or of the value its function returns (int → int64)
            dtypes=dtypes,
            compression=out.compression,
            overwrite=overwrite,
            append_at=append_at,
            probes=sim.probes.variables if sim.probes else None,
            static_particles=static_particles(sim) if out.static_walls == "once" else None,
            static_fields=tuple(f for f in STATIC_WALL_FIELDS if f in self.fields),
        )

    def write_frame(self, sim, st, dt: float) -> None:
        """One frame of ``sim`` at ``sim.t`` with its statistics ``st`` and last step ``dt`` [s]."""
        pa = sim.particles
        state = pa.in_id_order("tag")
        arrays = {"position": "pos", "velocity": "vel", "density": "rho", "pressure": "p",
                  **{k: v[0] for k, v in self.term_fields.items()}}
        fields = {}
        for name in self.fields:
            if name == "lost":
                fields[name] = (state == LOST).astype(np.int8)
            elif name == "state":
                fields[name] = state
            else:
                fields[name] = pa.in_id_order(arrays[name])
        self.writer.write_frame(
            sim.t,
            fields,
            {"kinetic_energy": st.kinetic_energy, "total_mass": st.fluid_mass, "max_speed": st.vmax,
             "n_lost": st.n_lost, "dt": dt, "density_min": st.rho_min, "density_max": st.rho_max,
             **{k: v[2](sim) for k, v in self.term_diagnostics.items()}},
        )

    def close(self) -> None:
        self.writer.close()


def static_particles(sim) -> np.ndarray:
    """Permanent ids (ascending) of the particles of ``sim`` that never move and never change
    tag: those whose tag's mode (``sim.tag_mode``) is fixed or continuity-evolved (walls: not
    moved, velocity never integrated) and whose tag is none of fluid, lost, inlet and inactive
    (a pool particle is fixed until it joins an inlet's buffer, a lost one since it left).
    The tag is the current one, so that a resumed run finds the same particles: a wall keeps
    its tag for the whole run."""
    tag = sim.particles.in_id_order("tag")
    modes = np.asarray(sim.tag_mode)[tag]
    still = (modes == MODE_FIXED) | (modes == MODE_CONTINUITY)
    changing = np.isin(tag, (FLUID, LOST, INLET, INACTIVE))
    return np.flatnonzero(still & ~changing)
