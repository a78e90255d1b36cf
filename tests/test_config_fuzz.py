"""Fuzzing the config validation (hypothesis): every shipped config broken in one way is
rejected with a message that names the broken key and what is allowed; valid changes to the
shipped configs survive a dump to YAML and back unchanged; the command line refuses broken
configs before it writes anything.

The broken configs come from the shipped run configs (configs/*.yaml with a ``case``), one
change each: a wrong type, an unknown kind, an unknown key (top level, in a section, in a
scene's body), inf or nan, a number outside the range of its field (read from the JSON
schema of the component class in use), a missing required key, or a contradiction between
keys (a column that does not fit in its tank, a kernel support that reaches no neighbour, an
inlet outside the domain or inside a wall, ...). Only validation runs here: no geometry is
built.
"""

from __future__ import annotations

import copy
import math
import subprocess
import sys
from collections import Counter
from functools import cache
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from sphkit.config import run_config_model
from sphkit.config.loading import ConfigError, read_yaml, validate_config
from sphkit.config.model import SLOTS
from sphkit.registry import default_registry

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = {p.stem: read_yaml(p) for p in sorted((ROOT / "configs").glob("*.yaml"))}
#: the run configs (study files have variants instead of a case)
RUN_CONFIGS = {name: data for name, data in CONFIGS.items() if "case" in data}
MODELS = {name: validate_config(data) for name, data in RUN_CONFIGS.items()}
NAMES = sorted(RUN_CONFIGS)
REGISTRY = default_registry()
RUN_CONFIG = run_config_model()

#: how many broken configs each test checked (the last test adds them up)
CHECKED: Counter = Counter()
#: examples per test; together at least 500 broken configs per run
EXAMPLES = {"non_finite": 90, "out_of_range": 90, "wrong_type": 70, "unknown_kind": 50,
            "unknown_key": 70, "missing": 50, "contradiction": 120}


def fuzz(n: int):
    return settings(max_examples=n, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                           HealthCheck.data_too_large])


# ------------------------------------------------------------------------------- the schema
def dotted(parts) -> str:
    """("case", "column", 0) → "case.column[0]"."""
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out


@cache
def sections(name: str) -> list[tuple[tuple, type]]:
    """(path, model class) of every section of the validated config ``name``: each slot's
    component in use, output, run and run.guard."""
    m = MODELS[name]
    out = [((slot,), type(getattr(m, slot))) for slot in SLOTS]
    return out + [(("output",), type(m.output)), (("run",), type(m.run)), (("run", "guard"), type(m.run.guard))]


@cache
def body_sections(name: str) -> list[tuple[tuple, type, str]]:
    """(path, body class, label) of a scene's bodies (the error names a body by its label)."""
    data = RUN_CONFIGS[name]
    if data["case"].get("kind") != "scene":
        return []
    kinds = REGISTRY.kinds("body")
    return [(("case", "bodies", i), kinds[b["kind"]], b.get("name") or b["kind"])
            for i, b in enumerate(data["case"]["bodies"])]


def _members(prop: dict) -> list[dict]:
    return prop.get("anyOf", [prop])


@cache
def numbers_of(cls) -> list[tuple[tuple, dict]]:
    """(relative path, number schema) of every number of ``cls``: scalar fields and the items
    of fixed-length arrays, with their JSON-schema bounds."""
    out = []
    for key, prop in cls.model_json_schema()["properties"].items():
        for m in _members(prop):
            if m.get("type") in ("number", "integer"):
                out.append(((key,), m))
            elif m.get("type") == "array" and "prefixItems" in m:
                out += [((key, i), item) for i, item in enumerate(m["prefixItems"])
                        if item.get("type") in ("number", "integer")]
    return out


def bounded(spec: dict) -> bool:
    return any(k in spec for k in ("minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum"))


@cache
def number_slots(name: str, with_bodies: bool = True) -> list[tuple[tuple, dict, str]]:
    """(path, schema, the path the error names) of every number of config ``name``."""
    out = [(path + rel, spec, dotted(path + rel)) for path, cls in sections(name) for rel, spec in numbers_of(cls)]
    if with_bodies:
        out += [(path + rel, spec, f"{dotted(path)} ({label}).{'.'.join(map(str, rel))}")
                for path, cls, label in body_sections(name) for rel, spec in numbers_of(cls)]
    return out


def get(data, parts):
    for p in parts:
        data = data[p]
    return data


def put(data: dict, parts, value) -> dict:
    """``data`` with ``value`` at ``parts`` (a copy; sections that are not there are created,
    with the kind of the component the config uses)."""
    out = copy.deepcopy(data)
    node = out
    for i, p in enumerate(parts[:-1]):
        if isinstance(node, dict) and p not in node:
            node[p] = {}
            if i == 0 and p in SLOTS and isinstance(parts[1], str):
                node[p]["kind"] = SLOTS[p]
        node = node[p]
    last = parts[-1]
    if isinstance(node, list) and isinstance(last, int):
        node[last] = value
    elif isinstance(node, dict):
        node[last] = value
    else:  # a fixed-length array given as a default: fill it in first
        raise AssertionError(f"cannot set {dotted(parts)}")
    return out


def with_defaults(name: str, parts, data: dict | None = None) -> dict:
    """The raw config ``name`` (or ``data``, a changed copy of it) where the array holding
    ``parts`` (if any) is written out, so that one of its items can be changed."""
    data = copy.deepcopy(RUN_CONFIGS[name] if data is None else data)
    if isinstance(parts[-1], int):
        try:
            get(data, parts[:-1])
        except (KeyError, TypeError):
            data = put(data, parts[:-1], list(get(MODELS[name].model_dump(mode="json", by_alias=True), parts[:-1])))
    return data


def rejected(data: dict, *words: str) -> str:
    """The message of the ConfigError ``data`` raises; every one of ``words`` must be in it."""
    with pytest.raises(ConfigError) as info:
        validate_config(data)
    msg = str(info.value)
    assert msg.startswith("invalid configuration ("), msg
    for w in words:
        assert w in msg, f"{w!r} not in:\n{msg}"
    return msg


#: phrases by which a message says what is allowed
ALLOWED = ("allowed", "should be", "give a finite number", "required key is missing", "Field required",
           "not permitted")


def says_what_is_allowed(msg: str) -> None:
    assert any(w in msg for w in ALLOWED), msg


config_names = st.sampled_from(NAMES)


# --------------------------------------------------------------------------- non-finite numbers
@fuzz(EXAMPLES["non_finite"])
@given(data=st.data(), bad=st.sampled_from([math.inf, -math.inf, math.nan, "inf", "-inf", "nan", ".inf"]))
def test_non_finite_numbers_are_rejected_everywhere(data, bad):
    name = data.draw(config_names, label="config")
    path, spec, where = data.draw(st.sampled_from(number_slots(name)), label="number")
    if bad == ".inf":  # what YAML makes of .inf, as --set integrator.t_end=.inf gives it
        bad = yaml.safe_load(".inf")
    msg = rejected(put(with_defaults(name, path), path, bad), where)
    # an integer field takes no string for a number at all
    assert "finite" in msg or (spec["type"] == "integer" and "valid integer" in msg), msg
    CHECKED["non_finite"] += 1


# ------------------------------------------------------------------------ numbers out of range
def beyond(spec: dict, side: str, frac: float):
    """A number beyond the bound of ``spec`` on ``side`` by ``frac`` × the bound's scale; at an
    exclusive bound, frac = 0 is the bound itself (None: no bound on that side)."""
    ex, inc, sign = ("exclusiveMinimum", "minimum", -1) if side == "low" else ("exclusiveMaximum", "maximum", 1)
    if ex in spec:
        b, exclusive = spec[ex], True
    elif inc in spec:
        b, exclusive = spec[inc], False
    else:
        return None
    step = max(abs(b), 1.0) * frac
    if spec["type"] == "integer":
        return int(b) + sign * (int(step) + (0 if exclusive else 1))
    if not exclusive and step == 0:
        step = max(abs(b), 1.0) * 1e-9
    return b + sign * step


def violates(spec: dict, v) -> bool:
    return (("minimum" in spec and v < spec["minimum"])
            or ("exclusiveMinimum" in spec and v <= spec["exclusiveMinimum"])
            or ("maximum" in spec and v > spec["maximum"])
            or ("exclusiveMaximum" in spec and v >= spec["exclusiveMaximum"]))


@fuzz(EXAMPLES["out_of_range"])
@given(data=st.data(), side=st.sampled_from(["low", "high"]),
       frac=st.one_of(st.just(0.0), st.floats(1e-6, 1e3, allow_nan=False)))
def test_numbers_outside_their_range_are_rejected(data, side, frac):
    name = data.draw(config_names, label="config")
    slots = [s for s in number_slots(name) if bounded(s[1])]
    path, spec, where = data.draw(st.sampled_from(slots), label="number")
    value = beyond(spec, side, frac)
    if value is None:
        side = "high" if side == "low" else "low"
        value = beyond(spec, side, frac)
    assert value is not None and violates(spec, value), (spec, value)
    msg = rejected(put(with_defaults(name, path), path, value), where)
    assert ("greater than" if side == "low" else "less than") in msg, msg
    CHECKED["out_of_range"] += 1


# --------------------------------------------------------------------------------- wrong types
@cache
def fields_of(cls) -> list[tuple[str, dict]]:
    return [(k, p) for k, p in cls.model_json_schema()["properties"].items() if k != "kind"]


def wrong_values(prop: dict) -> list:
    """Values of the wrong type for a field of JSON schema ``prop``."""
    types = {m.get("type") for m in _members(prop)}
    consts = [m["const"] for m in _members(prop) if "const" in m]
    if "null" in types:
        types.discard("null")
    if types <= {"number", "integer"} and types:
        out = ["abc", "12 m", [1.0], {"x": 1}]
        return out + ([2.5] if types == {"integer"} else [])
    if types == {"boolean"}:
        return ["maybe", 2.5, [True], {"x": 1}]
    if types == {"string"} or consts:
        enum = [e for m in _members(prop) for e in m.get("enum", [])] + consts
        out = [123, [1], {"x": 1}] if not (enum or consts) else ["bogus_choice", 123, [1]]
        # a number is no wrong type where a member accepts numbers (e.g. eos.c0: > 0 or 'auto')
        return [v for v in out if not isinstance(v, int)] if types & {"number", "integer"} else out
    if types == {"array"}:
        return ["abc", 5, {"x": 1}]
    if types == {"object"} or "$ref" in prop:
        return ["abc", 5, [1, 2]]
    return [object]  # not a YAML value: never drawn (filtered below)


@fuzz(EXAMPLES["wrong_type"])
@given(data=st.data())
def test_values_of_the_wrong_type_are_rejected(data):
    name = data.draw(config_names, label="config")
    where_kinds = [(path, cls) for path, cls in sections(name)]
    choice = data.draw(st.sampled_from(["field", "section", "top"]), label="what")
    raw = copy.deepcopy(RUN_CONFIGS[name])
    if choice == "top":
        key = data.draw(st.sampled_from(sorted(RUN_CONFIG.model_fields)), label="key")
        bad = data.draw(st.sampled_from([5, "abc", [1, 2]] if key != "name" else [5, [1, 2], {"x": 1}]))
        path = (key,)
    elif choice == "section":
        path, _ = data.draw(st.sampled_from(where_kinds), label="section")
        bad = data.draw(st.sampled_from([5, "abc", [1, 2], True]))
    else:
        path, cls = data.draw(st.sampled_from([w for w in where_kinds if fields_of(w[1])]), label="section")
        fields = [(k, p) for k, p in fields_of(cls) if wrong_values(p) != [object]]
        key, prop = data.draw(st.sampled_from(fields), label="field")
        bad = data.draw(st.sampled_from(wrong_values(prop)), label="value")
        path = path + (key,)
    msg = rejected(put(raw, path, bad), dotted(path))
    says_what_is_allowed(msg)
    CHECKED["wrong_type"] += 1


# -------------------------------------------------------------------------------- unknown kinds
kind_names = st.text("abcdefghijklmnopqrstuvwxyz_0123456789", min_size=1, max_size=14)


@fuzz(EXAMPLES["unknown_kind"])
@given(data=st.data(), kind=st.one_of(kind_names, st.sampled_from(["wendland_c3", "Tait", "dummy ", "scene2", ""])))
def test_unknown_kinds_are_rejected_with_the_kinds_allowed(data, kind):
    name = data.draw(config_names, label="config")
    bodies = body_sections(name)
    slot = data.draw(st.sampled_from(list(SLOTS) + (["body"] if bodies else [])), label="slot")
    if slot == "body":
        path, _, _ = data.draw(st.sampled_from(bodies), label="body")
        assume(kind not in REGISTRY.kinds("body"))
        msg = rejected(put(RUN_CONFIGS[name], path + ("kind",), kind), dotted(path), repr(kind), "allowed")
    else:
        assume(kind not in REGISTRY.kinds(slot))
        msg = rejected(put(RUN_CONFIGS[name], (slot, "kind"), kind), f"{slot}.kind = {kind!r}", "allowed kinds")
        assert all(repr(k) in msg for k in REGISTRY.kinds(slot)), msg
    CHECKED["unknown_kind"] += 1


# --------------------------------------------------------------------------------- unknown keys
key_names = st.from_regex(r"[a-z][a-z0-9_]{0,11}", fullmatch=True)


def typo(word: str) -> st.SearchStrategy:
    """Misspellings of ``word``: a letter dropped or doubled."""
    return st.integers(0, len(word) - 1).flatmap(
        lambda i: st.sampled_from([word[:i] + word[i + 1:], word[:i] + word[i] + word[i:]]))


@fuzz(EXAMPLES["unknown_key"])
@given(data=st.data())
def test_unknown_keys_are_rejected_with_the_keys_allowed(data):
    name = data.draw(config_names, label="config")
    bodies = body_sections(name)
    where = data.draw(st.sampled_from(["top", "section"] + (["body"] if bodies else [])), label="where")
    if where == "top":
        path, known = (), set(RUN_CONFIG.model_fields)
    elif where == "section":
        path, cls = data.draw(st.sampled_from(sections(name)), label="section")
        known = {f.alias or k for k, f in cls.model_fields.items()}
    else:
        path, cls, label = data.draw(st.sampled_from(bodies), label="body")
        known = {f.alias or k for k, f in cls.model_fields.items()}
    key = data.draw(st.one_of(key_names, st.sampled_from(sorted(known)).flatmap(typo)), label="key")
    assume(key and key not in known and key != "extends")
    bad = put(RUN_CONFIGS[name], path + (key,), 1.0)
    if where == "body":
        rejected(bad, f"{dotted(path)} ({label}).{key}", "allowed keys")
    else:
        rejected(bad, f"{dotted(path + (key,))} = 1.0", f"unknown key {key!r}", "allowed keys")
    CHECKED["unknown_key"] += 1


# ------------------------------------------------------------------------- missing required keys
@cache
def required_keys(name: str) -> list[tuple[tuple, str]]:
    """(path to delete, the path the error names) of every required key of config ``name``."""
    out = [((k,), k) for k, f in RUN_CONFIG.model_fields.items() if f.is_required()]
    data = RUN_CONFIGS[name]
    for path, cls in sections(name):
        if path[0] in SLOTS and path[0] in data:
            out.append((path + ("kind",), dotted(path + ("kind",))))
        out += [(path + (f.alias or k,), dotted(path + (f.alias or k,))) for k, f in cls.model_fields.items()
                if f.is_required() and isinstance(data.get(path[0]), dict)]
    for path, cls, label in body_sections(name):
        out += [(path + (k,), f"{dotted(path)} ({label}).{k}") for k, f in cls.model_fields.items() if f.is_required()]
    return out


@fuzz(EXAMPLES["missing"])
@given(data=st.data())
def test_missing_required_keys_are_named(data):
    name = data.draw(config_names, label="config")
    path, where = data.draw(st.sampled_from(required_keys(name)), label="key")
    raw = copy.deepcopy(RUN_CONFIGS[name])
    del get(raw, path[:-1])[path[-1]]
    msg = rejected(raw, where)
    assert "required" in msg or "Field required" in msg, msg
    CHECKED["missing"] += 1


# ------------------------------------------------------------------------------- contradictions
def kind_of(name: str) -> str:
    return RUN_CONFIGS[name]["case"]["kind"]


def of_kind(*kinds: str) -> list[str]:
    return [n for n in NAMES if kind_of(n) in kinds]


@st.composite
def contradictions(draw):
    """(broken config, words its message must contain: the path first)."""
    what = draw(st.sampled_from(["kernel", "column", "coarse", "r0", "c0", "until", "domain", "gate_outside",
                                 "buffer_outside", "gate_in_wall", "velocity"]))
    if what == "kernel":  # support × h_factor ≤ 1: no neighbour within the support
        name = draw(config_names)
        kinds = [k for k, c in REGISTRY.kinds("kernel").items() if c.support * 0.5 < 1.0]
        kind = draw(st.sampled_from(kinds))
        top = 1.0 / REGISTRY.kinds("kernel")[kind].support
        h = draw(st.floats(0.5, top, exclude_min=True))
        return put(RUN_CONFIGS[name], ("kernel",), {"kind": kind, "h_factor": h}), ["kernel.h_factor", "neighbours"]
    if what in ("column", "coarse"):
        name = draw(st.sampled_from(of_kind("dam_break_2d", "dam_break_3d", "hydrostatic_tank_2d",
                                            "hydrostatic_tank_3d", "jet_impact_2d")))
        case = MODELS[name].case
        raw = copy.deepcopy(RUN_CONFIGS[name])
        raw["case"].update(case.model_dump(mode="json", exclude={"kind"}))
        grow = draw(st.floats(1e-6, 10.0))
        if what == "coarse":  # fewer than 4 particles across
            largest = 10.0
            if case.kind.startswith("dam_break"):
                smallest = min(case.column)
            elif case.kind.startswith("hydrostatic_tank"):
                smallest = min(*case.tank[:-1], case.depth)
            else:  # the jet's gap is in units of dx: keep the slab's top in the tank
                smallest = min(case.slab)
                largest = (case.tank[1] - case.slab[1]) / case.gap
            raw["case"]["dx"] = draw(st.floats(smallest / 4 * (1 + 1e-9), largest))
            return raw, ["case.dx", "too coarse", "allowed"]
        if case.kind in ("dam_break_2d", "dam_break_3d"):
            axis = draw(st.integers(0, case.dim - 1))
            raw["case"]["column"][axis] = case.tank[axis] * (1 + grow)
            return raw, ["case.column", "does not fit", "allowed"]
        if case.kind.startswith("hydrostatic_tank"):
            raw["case"]["depth"] = case.tank[-1] * (1 + grow)
            return raw, ["case.depth", "exceeds the tank height", "allowed"]
        axis = draw(st.integers(0, 1))  # jet impact: wider than the tank, or its top above the tank
        room = case.tank[0] if axis == 0 else case.tank[1] - case.gap * case.dx
        raw["case"]["slab"][axis] = room * (1 + grow)
        return raw, ["case.slab", "does not fit", "allowed"]
    if what == "r0":  # the repulsive force reaching beyond the kernel support
        name = draw(config_names)
        h = draw(st.floats(0.6, 1.9))
        r0 = draw(st.floats(2 * h * (1 + 1e-9), 4.0))  # the check allows a rounding error of 1e-12
        raw = put(RUN_CONFIGS[name], ("kernel",), {"kind": "wendland_c2", "h_factor": h})
        return put(raw, ("boundary",), {"kind": "repulsive", "r0": r0}), ["boundary.r0", "truncated", "allowed"]
    if what == "c0":  # a sound speed at or below the flow speed
        name = draw(config_names)
        speed = MODELS[name].case.expected_speed()
        c0 = speed * draw(st.floats(1e-3, 1.0))
        return put(RUN_CONFIGS[name], ("eos", "c0"), c0), ["eos.c0", "supersonic", "allowed"]
    if what == "until":  # a fill fraction of a cavity the scene does not have
        name = draw(config_names)
        cavities = [b.label() for b in MODELS[name].case.bodies() if b.kind == "cavity"]
        key = draw(st.sampled_from(["fill_fraction_" + k for k in ("nope", "mold", "x")]
                                   + ([] if cavities else ["fill_fraction"])))
        return put(RUN_CONFIGS[name], ("run", "until"), {key: 0.9}), [f"run.until.{key}", "cavity", "allowed"]
    scenes = of_kind("scene")
    name = draw(st.sampled_from(scenes))
    raw = copy.deepcopy(RUN_CONFIGS[name])
    bodies = MODELS[name].case.bodies()
    gate_i, gate = next((i, b) for i, b in enumerate(bodies) if b.kind == "inlet")
    xs, ys = (gate.a[0], gate.b[0]), (gate.a[1], gate.b[1])
    if what == "domain":  # an empty domain box
        axis = draw(st.integers(0, 1))
        lo = [-1.0, -1.0]
        hi = [1.0, 1.0]
        hi[axis] = lo[axis] - draw(st.floats(0.0, 1.0))
        raw["case"].update(domain_lo=lo, domain_hi=hi)
        return raw, ["case.domain_hi", "empty", "allowed"]
    if what == "gate_outside":  # the whole gate on the far side of domain_lo or domain_hi
        d = draw(st.floats(1e-4, 1.0))
        side = draw(st.sampled_from(["lo", "hi"]))
        if side == "lo":
            raw["case"]["domain_lo"] = [min(xs) - 1.0, max(ys) + d]
        else:
            raw["case"]["domain_hi"] = [max(xs) + 1.0, min(ys) - d]
        return raw, [f"case.bodies[{gate_i}].a", "outside the domain", f"domain_{side}", "allowed"]
    if what == "buffer_outside":  # the gate inside domain_lo, the buffer upstream of it not
        m = MODELS[name]
        support = m.kernel.support * m.kernel.h_factor * m.case.dx
        assert gate.frame()[2][1] == 1.0, "the shipped inlets flow along +y"
        depth = (gate.n_layers(support, m.case.dx) - 0.5) * m.case.dx
        raw["case"]["domain_lo"] = [min(xs) - 1.0, min(ys) - depth * draw(st.floats(0.0, 0.99))]
        return raw, [f"case.bodies[{gate_i}]", "its buffer", "reaches outside the domain", "allowed"]
    if what == "gate_in_wall":  # a solid block over the gate
        pad = draw(st.floats(1e-3, 0.05))
        block = {"kind": "solid_block", "name": "plug", "lo": [min(xs) - pad, min(ys) - pad],
                 "size": [max(xs) - min(xs) + 2 * pad, max(ys) - min(ys) + 2 * pad]}
        raw["case"]["bodies"].append(block)
        return raw, [f"case.bodies[{gate_i}]", "inside the solid", "(plug)", "allowed"]
    # a fluid block whose velocity has the wrong number of components
    n = draw(st.sampled_from([1, 3, 4]))
    raw["case"]["bodies"].append({"kind": "fluid_block", "name": "extra", "lo": [0.0, 0.0], "size": [0.01, 0.01],
                                  "velocity": [0.5] * n})
    return raw, [f"case.bodies[{len(bodies)}]", "velocity", "allowed"]


@fuzz(EXAMPLES["contradiction"])
@given(case=contradictions())
def test_contradictory_combinations_are_rejected_at_validation(case):
    raw, words = case
    rejected(raw, *words)
    CHECKED["contradiction"] += 1


# ------------------------------------------------------------------------------- a few by hand
@pytest.mark.parametrize("override, words", [
    (("integrator", "t_end"), ["integrator.t_end = inf", "finite"]),
    (("output", "every"), ["output.every = inf", "finite"]),
    (("eos", "c0"), ["eos.c0 = inf", "finite", "'auto'"]),
])
def test_the_non_finite_values_of_the_issue(override, words):
    rejected(put(RUN_CONFIGS["dam_break"], override, math.inf), *words)


def test_the_limits_of_the_contradictions_are_valid():
    """Exactly at the limit each check lets the config through."""
    base = RUN_CONFIGS["dam_break"]
    validate_config(put(base, ("kernel",), {"kind": "lucy", "h_factor": 1.0 + 1e-9}))
    validate_config(put(base, ("case", "column"), [4.0, 3.0]))
    raw = put(base, ("boundary",), {"kind": "repulsive", "r0": 2.6})
    validate_config(raw)
    validate_config(put(base, ("eos", "c0"), MODELS["dam_break"].case.expected_speed() * 1.0001))
    # the inlet's buffer: 3 rows (⌈2.6⌉) of dx upstream of the gate, the deepest at 2.5 dx
    cavity = RUN_CONFIGS["annular_cavity"]
    y_gate, dx = cavity["case"]["bodies"][1]["a"][1], cavity["case"]["dx"]
    validate_config(put(cavity, ("case", "domain_lo"), [-0.1, y_gate - 2.5 * dx]))
    rejected(put(cavity, ("case", "domain_lo"), [-0.1, y_gate - 2.4 * dx]), "case.bodies[1]", "its buffer")


# ------------------------------------------------------------------------------- round trip
def valid_number(spec: dict, current):
    """A strategy for numbers inside the range of ``spec``, near ``current`` where the range
    is open."""
    integer = spec.get("type") == "integer"
    lo = spec.get("minimum", spec.get("exclusiveMinimum"))
    hi = spec.get("maximum", spec.get("exclusiveMaximum"))
    if integer:
        lo = -10 if lo is None else math.floor(lo) + ("exclusiveMinimum" in spec)
        hi = max(lo, current) * 4 + 4 if hi is None else math.ceil(hi) - ("exclusiveMaximum" in spec)
        return st.integers(int(lo), int(hi))
    if lo is None or hi is None:  # around the current value
        scale = abs(current) if current else 1.0
        lo = current - 0.5 * scale if lo is None else max(lo, current * 0.5 if current > 0 else lo)
        hi = current + 0.5 * scale if hi is None else min(hi, max(current, lo) * 2 + 1.0)
    return st.floats(lo, hi, exclude_min="exclusiveMinimum" in spec, exclude_max="exclusiveMaximum" in spec,
                     allow_nan=False, allow_infinity=False)


@st.composite
def valid_configs(draw):
    name = draw(config_names)
    dump = MODELS[name].model_dump(mode="json", by_alias=True)
    slots = []
    for path, spec, _ in number_slots(name, with_bodies=False):
        try:
            current = get(dump, path)
        except (KeyError, IndexError, TypeError):
            continue
        if isinstance(current, (int, float)) and not isinstance(current, bool):
            slots.append((path, spec, current))
    raw = copy.deepcopy(RUN_CONFIGS[name])
    changes = draw(st.lists(st.sampled_from(slots), min_size=1, max_size=4, unique_by=lambda s: s[0]))
    for path, spec, current in changes:
        raw = put(with_defaults(name, path, raw), path, draw(valid_number(spec, current)))
    return raw


@fuzz(150)
@given(raw=valid_configs())
def test_valid_configs_round_trip_through_yaml(raw):
    try:
        cfg = validate_config(raw)
    except ConfigError as exc:
        # a change within each field's range may still contradict another key (a column
        # grown past its tank): such a config is not a valid one
        assume(False)
        raise AssertionError from exc
    text = yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False)
    again = validate_config(yaml.safe_load(text))
    assert again == cfg
    assert again.model_dump(mode="json") == cfg.model_dump(mode="json")


def test_the_shipped_configs_round_trip_through_yaml():
    for name, cfg in MODELS.items():
        text = yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False)
        assert validate_config(yaml.safe_load(text)) == cfg, name


# -------------------------------------------------------------------------- the command line
def sphkit(*args, cwd) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sphkit.cli", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=120)


def broken_file(tmp_path: Path, name: str, change) -> Path:
    data = copy.deepcopy(RUN_CONFIGS[name])
    data["output"] = {**data["output"], "path": str(tmp_path / "out" / f"{name}.nc")}
    change(data)
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.mark.parametrize("command, name, change, sets, where", [
    ("run", "dam_break", lambda d: None, ["integrator.t_end=.inf"], "integrator.t_end = inf"),
    ("run", "dam_break", lambda d: d["case"].update(column=[5.0, 2.0]), [], "case.column = [5.0, 2.0]"),
    ("run", "annular_cavity", lambda d: d["case"].update(domain_lo=[-0.1, 0.0]), [], "case.bodies[1].a"),
    ("run", "jet_impact", lambda d: d.update(colour="red"), [], "colour = 'red': unknown key"),
    ("validate", "hydrostatic_tank", lambda d: None, ["kernel={kind: lucy, h_factor: 0.9}"], "kernel.h_factor = 0.9"),
], ids=["t_end-inf", "column", "inlet-outside-domain", "unknown-key", "lucy-support"])
def test_the_command_line_refuses_broken_configs_before_writing(tmp_path, command, name, change, sets, where):
    path = broken_file(tmp_path, name, change)
    args = [command, str(path)] + [a for s in sets for a in ("--set", s)]
    if command == "run":
        args += ["--no-progress"]
    proc = sphkit(*args, cwd=tmp_path)
    assert proc.returncode != 0, proc
    assert where in proc.stderr and "invalid configuration" in proc.stderr, proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name], list(tmp_path.iterdir())


# ------------------------------------------------------------------------------- the count
def test_at_least_500_broken_configs_were_checked():
    """Runs last: the fuzz tests above together checked at least 500 broken configs."""
    if set(CHECKED) != set(EXAMPLES):
        pytest.skip(f"only some of the fuzz tests ran: {dict(CHECKED)}")
    total = sum(CHECKED.values())
    print(f"broken configs checked: {total} {dict(CHECKED)}")
    assert total >= 500, dict(CHECKED)
