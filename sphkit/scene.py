"""From a case's bodies to the particles of a scene, with a boundary model per wall body.

Each wall body uses its own boundary model (``boundary:`` of the body) or the config's
``boundary`` slot. Bodies with equal models share one *instance* of it; the first instance
uses the model's tags and names as they are, every further instance gets a suffix ``_1``,
``_2``, … on its tags (``DUMMY_1``) and on every name its terms own (temporaries, parameters,
arrays, pass functions, output fields), so that two models, or two differently configured
copies of one model, run side by side in one compiled module without sharing state.
"""

from __future__ import annotations

import ast
import dataclasses
import textwrap
from dataclasses import dataclass, field

import numpy as np

from sphkit.particles import FLUID, TAG_NAMES, TagTable


def _margin(wall_layers, dx: float) -> float:
    """Domain margin [m] beyond the wall faces: the deepest wall layer plus one dx."""
    return max((layer.offset for layer in wall_layers), default=0.0) + dx


# ----------------------------------------------------------------------------- validation
_ADAPTERS: dict[int, tuple] = {}


def _body_adapter(registry):
    """A pydantic TypeAdapter over the registry's body kinds (cached per registry)."""
    from typing import Annotated, Union

    from pydantic import Field, TypeAdapter

    cached = _ADAPTERS.get(id(registry))
    if cached is None or cached[0] is not registry:
        classes = list(registry.kinds("body").values())
        ann = classes[0] if len(classes) == 1 else Annotated[Union[tuple(classes)], Field(discriminator="kind")]
        cached = _ADAPTERS[id(registry)] = (registry, TypeAdapter(ann), sorted(registry.kinds("body")))
    return cached[1], cached[2]


def validate_bodies(items, registry=None) -> list:
    """Body components from config dicts, checked against the registry's slot ``body``;
    an invalid body is reported as ``bodies[i] (name): key: message``."""
    from pydantic import ValidationError

    from sphkit.registry import default_registry

    registry = registry or default_registry()
    adapter, kinds = _body_adapter(registry)
    out = []
    for i, item in enumerate(items):
        label = f"bodies[{i}]" + (f" ({item.get('name')})" if isinstance(item, dict) and item.get("name") else "")
        if not isinstance(item, dict) or "kind" not in item:
            raise ValueError(f"{label}: a body is a mapping with a 'kind' (one of {kinds}), got {item!r}")
        if item["kind"] not in kinds:
            raise ValueError(f"{label}: kind {item['kind']!r} is not a body kind; allowed: {kinds}")
        try:
            body = adapter.validate_python(item)
        except ValidationError as e:
            err = e.errors()[0]
            loc = ".".join(str(x) for x in err["loc"][1:]) or "(body)"
            raise ValueError(f"{label}.{loc}: {err['msg']} (got {err.get('input')!r})") from None
        if getattr(body, "boundary", None) is not None:
            resolve_boundary(body.boundary, registry, label)
        out.append(body)
    names = [b.label() for b in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"bodies: names {dup} are used more than once; give each body its own 'name'")
    for i, body in enumerate(out):
        try:
            body.link(out)
        except ValueError as e:
            raise ValueError(f"bodies[{i}] ({body.label()}).{e}") from None
    return out


def resolve_boundary(spec: dict, registry=None, label: str = "body"):
    """The boundary component a body's ``boundary:`` mapping selects."""
    from pydantic import TypeAdapter, ValidationError

    from sphkit.config.model import _slot_annotation
    from sphkit.registry import default_registry

    registry = registry or default_registry()
    kinds = registry.kinds("boundary")
    if not isinstance(spec, dict) or spec.get("kind") not in kinds:
        raise ValueError(f"{label}.boundary: kind {spec.get('kind') if isinstance(spec, dict) else spec!r} "
                         f"is not a boundary kind; allowed: {sorted(kinds)}")
    try:
        return TypeAdapter(_slot_annotation(list(kinds.values()))).validate_python(spec)
    except ValidationError as e:
        err = e.errors()[0]
        loc = ".".join(str(x) for x in err["loc"][1:])
        raise ValueError(f"{label}.boundary.{loc}: {err['msg']}") from None


def bounding_box(bodies, dx: float):
    """(lo, hi) [m] of the bodies' extents (:meth:`~sphkit.physics.bodies.Body.bounds`)."""
    los, his = zip(*(b.bounds() for b in bodies))
    return tuple(float(v) for v in np.min(los, axis=0)), tuple(float(v) for v in np.max(his, axis=0))


# ----------------------------------------------------------------------------- instances
@dataclass
class WallInstance:
    """One boundary model instance: the model, its name suffix, its tags and its bodies."""

    model: object
    suffix: str
    bodies: list = field(default_factory=list)
    #: the model's built-in tag value → this instance's tag value
    tag_values: dict = field(default_factory=dict)
    #: the model's tag name → this instance's tag name
    tag_names: dict = field(default_factory=dict)
    #: the model's wall layers with this instance's tag values
    layers: list = field(default_factory=list)

    @property
    def label(self) -> str:
        return f"boundary={self.model.kind}{self.suffix} ({', '.join(b.label() for b in self.bodies)})"


def wall_instances(bodies, default_model, table: TagTable, support: float, dx: float) -> list[WallInstance]:
    """Group the wall bodies by model and register each instance's tags in ``table``."""
    out: list[WallInstance] = []
    for body in bodies:
        if body.role != "wall":
            continue
        model = resolve_boundary(body.boundary) if body.boundary is not None else default_model
        inst = next((w for w in out if w.model == model), None)
        if inst is None:
            inst = WallInstance(model, "" if not out else f"_{len(out)}")
            own = getattr(model, "tags", {})  # a model's own tag names → whether in the SPH sums
            for layer in model.wall_layers(support, dx):
                if isinstance(layer.tag, str):  # a tag the model registers
                    base = layer.tag
                    if base not in own:
                        raise ValueError(f"boundary kind {model.kind!r}: wall layer tag {base!r} is not in "
                                         f"its 'tags' declaration {sorted(own)}")
                    in_sums = own[base]
                else:
                    base = TAG_NAMES[layer.tag].upper()
                    in_sums = table.in_sums[base]
                name = base + inst.suffix
                if name in table.values and (not isinstance(layer.tag, str) and not inst.suffix):
                    value = table.values[name]
                else:
                    value = table.add(name, in_sums, owner=f"boundary={model.kind}{inst.suffix}")
                inst.tag_values[layer.tag] = value
                inst.tag_names[base] = name
                inst.layers.append(dataclasses.replace(layer, tag=value))
            out.append(inst)
        inst.bodies.append(body)
    return out


def assemble(case, instances: list[WallInstance], support: float, dx: float, table: TagTable,
             t_end: float = 0.0, kernel=None):
    """The scene's particles (:class:`~sphkit.physics.cases.CaseGeometry`): fluid sites of the
    fluid bodies (less those inside a wall body's solid), then each wall body's particles from
    its model's layers, with the instance's tags (less those in a source's buffer band), then
    each source's buffer (tag INLET) and its pool of inactive particles, sized for a run to
    ``t_end`` [s]. With the run's ``kernel``, fluid bodies may pack their sites
    (:class:`~sphkit.geometry.packing.PackingContext`)."""
    from sphkit.particles import INACTIVE, INLET

    from sphkit.physics.cases import CaseGeometry

    bodies = case.bodies()
    dim = case.dim
    fluid_parts, fluid_vel, fluid_body = [], [], []
    wall_parts, wall_tags, wall_body, wall_volume, layers_all = [], [], [], [], []
    names = [b.label() for b in bodies]
    walls = [b for b in bodies if b.role == "wall"]
    packing = None
    if kernel is not None:
        from sphkit.geometry.packing import PackingContext

        h = kernel.h_factor * dx
        packing = PackingContext(kernel, h, frozenset(v for name, v in table.values.items() if table.in_sums[name]))
    for idx, body in enumerate(bodies):
        if body.role == "fluid":
            pts = body.sites_in_scene(dx, lambda wall: next(i.layers for i in instances if wall in i.bodies),
                                      packing=packing)
            keep = np.ones(pts.shape[1], dtype=bool)
            for w in walls:
                keep &= ~w.inside(pts, dx)
            pts = pts[:, keep]
            fluid_parts.append(pts)
            v = np.zeros_like(pts)
            if body.velocity is not None:
                v[:] = np.asarray(body.velocity, dtype=np.float64)[:, None]
            fluid_vel.append(v)
            fluid_body.append(np.full(pts.shape[1], idx, dtype=np.int16))
    sources = [b for b in bodies if b.role == "source"]
    for k, pts in enumerate(fluid_parts):
        keep = np.ones(pts.shape[1], dtype=bool)
        for src in sources:
            keep &= ~src.clears(pts, support, dx)
        fluid_parts[k], fluid_vel[k], fluid_body[k] = pts[:, keep], fluid_vel[k][:, keep], fluid_body[k][keep]
    for inst in instances:
        layers_all += inst.layers
        for body in inst.bodies:
            out = body.particles(inst.layers, dx)
            pts, tags = out[0], np.asarray(out[1], dtype=np.int8)
            vol = np.asarray(out[2], dtype=np.float64) if len(out) > 2 else np.full(pts.shape[1], dx ** dim)
            if vol.shape != (pts.shape[1],) or not np.all(np.isfinite(vol) & (vol > 0)):
                raise ValueError(f"body {body.label()!r}: wall particle volumes must be {pts.shape[1]} finite "
                                 f"values > 0, got shape {vol.shape}")
            keep = np.ones(pts.shape[1], dtype=bool)
            for src in sources:
                keep &= ~src.clears(pts, support, dx)
            wall_parts.append(pts[:, keep])
            wall_tags.append(tags[keep])
            wall_volume.append(vol[keep])
            wall_body.append(np.full(int(keep.sum()), names.index(body.label()), dtype=np.int16))
    for src in sources:
        buffer = src.buffer_sites(support, dx)
        pool = src.capacity(support, dx, t_end)
        wall_parts.append(np.hstack([buffer, np.repeat(buffer[:, :1], pool, axis=1)]))
        wall_tags.append(np.concatenate([np.full(buffer.shape[1], INLET, np.int8), np.full(pool, INACTIVE, np.int8)]))
        wall_volume.append(np.full(buffer.shape[1] + pool, src.spacing(dx) * dx))
        wall_body.append(np.full(buffer.shape[1] + pool, names.index(src.label()), dtype=np.int16))
    fluid = np.hstack(fluid_parts) if fluid_parts else np.zeros((dim, 0))
    wall_pos = np.hstack(wall_parts) if wall_parts else np.zeros((dim, 0))
    lo, hi = case.domain(_margin(layers_all, dx))
    for src in sources:
        buf = src.buffer_sites(support, dx)
        if not (np.all(buf >= np.asarray(lo)[:, None]) and np.all(buf < np.asarray(hi)[:, None])):
            raise ValueError(f"inlet {src.label()!r}: its buffer ({src.n_layers(support, dx)} rows of {dx:g} m "
                             f"upstream of the gate) reaches outside the domain {tuple(lo)}–{tuple(hi)}; "
                             "widen case.domain_lo / domain_hi")
    n = fluid.shape[1] + wall_pos.shape[1]
    velocity_field = case.initial_velocity(fluid)
    if velocity_field is not None:
        fluid_vel = [np.asarray(velocity_field, dtype=np.float64)]
    return CaseGeometry(
        fluid, wall_pos, np.concatenate(wall_tags) if wall_tags else np.zeros(0, np.int8),
        tuple(lo), tuple(hi), case.hydrostatic_depth(fluid), case.hydrostatic_depth(wall_pos),
        fluid_velocity=np.hstack(fluid_vel) if velocity_field is not None or any(
            b.velocity is not None for b in bodies if b.role == "fluid") else None,
        body=np.concatenate(fluid_body + wall_body) if n else np.zeros(0, np.int16),
        body_names=tuple(names),
        volume=np.concatenate([np.full(fluid.shape[1], dx ** dim), *wall_volume]))


def assemble_single(case, wall_layers):
    """:func:`assemble` with one model, given by its ``wall_layers``, for every wall body."""

    class _Layers:
        def wall_layers(self, support, dx):
            return wall_layers

    table = TagTable()
    inst = WallInstance(_Layers(), "", [b for b in case.bodies() if b.role == "wall"],
                        {layer.tag: layer.tag for layer in wall_layers}, layers=list(wall_layers))
    return assemble(case, [inst] if inst.bodies else [], 0.0, case.dx, table)


# ----------------------------------------------------------------------------- namespacing
class _Rename(ast.NodeTransformer):
    def __init__(self, names: dict[str, str]):
        self.names = names

    def visit_Name(self, node):
        if node.id in self.names:
            node.id = self.names[node.id]
        return node

    def visit_FunctionDef(self, node):
        node.name = self.names.get(node.name, node.name)
        self.generic_visit(node)
        return node

    def visit_arg(self, node):
        node.arg = self.names.get(node.arg, node.arg)
        return node


def _rename_source(src: str, names: dict[str, str]) -> str:
    tree = _Rename(names).visit(ast.parse(textwrap.dedent(src)))
    return ast.unparse(tree) + "\n"


def namespace_terms(terms, suffix: str, tag_names: dict[str, str]):
    """Copies of ``terms`` whose owned names (temporaries, parameters, arrays, pass and helper
    functions, output fields and diagnostics) carry ``suffix`` and whose tag names are
    renamed by ``tag_names`` (e.g. DUMMY → DUMMY_1)."""
    from sphkit.physics.vocabulary import ARRAYS, PARAMS, SYMBOL, _names

    if not suffix:
        return terms
    out = []
    for t in terms:
        owned = set(t.params) | set(t.arrays)
        for code in t.code.values():
            loads, stores, sub_stores, bound = _names(code)
            owned |= {n for n in stores | sub_stores if n not in SYMBOL and n not in ARRAYS and n not in PARAMS}
        for ps in t.passes:
            owned |= {n.name for n in ast.walk(ast.parse(textwrap.dedent(ps.source))) if isinstance(n, ast.FunctionDef)}
        names = {n: n + suffix for n in owned}
        names.update({k: v for k, v in tag_names.items() if k != v})
        passes = tuple(dataclasses.replace(
            ps, name=f"{ps.name}{suffix}", func=names.get(ps.func, ps.func),
            source=_rename_source(ps.source, names), args=tuple(names.get(a, a) for a in ps.args))
            for ps in t.passes)
        out.append(dataclasses.replace(
            t, name=t.name + suffix,
            code={p: _rename_source(c, names) for p, c in t.code.items()},
            args=tuple(names.get(a, a) for a in t.args),
            params={names.get(k, k): v for k, v in t.params.items()},
            arrays={names.get(k, k): v for k, v in t.arrays.items()},
            passes=passes,
            diagnostics={k + suffix: v for k, v in t.diagnostics.items()},
            fields={k + suffix: (names.get(v[0], v[0]), *v[1:]) for k, v in t.fields.items()},
            continuity_tags=tuple(tag_names.get(x, x) for x in t.continuity_tags),
            prescribed_tags=tuple(tag_names.get(x, x) for x in t.prescribed_tags),
            pair_near_tags=tuple(tag_names.get(x, x) for x in t.pair_near_tags),
        ))
    return out


__all__ = ["assemble", "assemble_single", "namespace_terms", "validate_bodies", "wall_instances", "FLUID"]
