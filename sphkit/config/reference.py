"""The configuration reference page, generated from the run config's JSON schema and the
component registry.

Every top-level key of a run config, every slot with each of its kinds (from built-ins and
installed plugins) and every parameter of each kind, and every nested model the schema
reaches (``output``, ``run``, ``run.guard``, geometry shapes, ...), with its type, default,
unit, allowed values and description. Units are taken from the field descriptions, where
they are written in brackets (``"reference density ρ0 [kg m-3]"``).

Regenerate the page, or check that it is current::

    python -m sphkit.config.reference --out docs/config_reference.md
    python -m sphkit.config.reference --out docs/config_reference.md --check

The page records which plugin distributions it documents (a comment in its header). A
check with another set of plugins installed compares only the built-in part: every line a
plugin contributes is marked (a ``plugin `NAME``` provider cell, a ``(plugin `NAME`)`` list
item, or a block between ``<!-- begin plugin NAME -->`` and ``<!-- end plugin NAME -->``),
so that :func:`builtin_part` can drop it.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import typing
from dataclasses import dataclass, field
from pathlib import Path

from pydantic import BaseModel

#: where the page lives, relative to the repository root
DEFAULT_PATH = "docs/config_reference.md"
#: the command that writes it
REGENERATE = f"python -m sphkit.config.reference --out {DEFAULT_PATH}"

_PLUGINS_COMMENT = "<!-- plugin-distributions: "
_PLUGINS_LINE = "Kinds from plugin distributions are marked with their distribution; this page includes"
_BEGIN = re.compile(r"^<!-- begin plugin .* -->$")
_END = re.compile(r"^<!-- end plugin .* -->$")
_PLUGIN_ROW = re.compile(r"^\| [^|]* \| plugin `[^`]+` \|")
_PLUGIN_ITEM = re.compile(r"^- .* \(plugin `[^`]+`\)$")

#: where the slots that are not top-level keys are used
_SLOT_USE = {
    "body": "Not a top-level key: the items of `case.bodies` of the [`scene`](#case-scene) case "
            "(`bodies: [{kind: ..., options}]`); the named cases generate their own bodies.",
    "metric": "Not a top-level key: the items of a study file's `metrics:` list (they replace the "
              "metrics each case declares; docs/user_guide.md, \"Ablation studies\").",
}

#: keys that files may hold besides the run-config schema (read by the loader and by studies)
_EXTRA_KEYS = {
    "extends": "a YAML file, or a list of them, relative to this file, that this file is laid over: "
               "mappings merge, a section whose `kind` changes is replaced (sphkit.config.loading)",
    "variants": "study files only: the named override sets, `product` and `zip` grids of an "
                "ablation study (sphkit.config.variants; docs/user_guide.md, \"Ablation studies\")",
    "executor": "study files only: `{kind: serial|local|dask, workers, threads_per_worker, address}` "
                "(sphkit.executors); command-line options win",
    "metrics": "study files only: a list of [`metric`](#slot-metric) components, replacing each "
               "case's declared metrics",
}

# A unit: "-" or "1" (dimensionless), "%" or a product of SI-style symbols with exponents
# ("kg m-3", "m2 s-2", "m^d", "dx"); a bracket that lists units ("s, m s-1") is one too.
_TOKEN = r"(?:kg|m|s|deg|rad|dx|Pa|N|J|W|K|Hz)(?:\^?-?\d+|\^d|[²³])?"
_ONE_UNIT = rf"(?:-|1|%|{_TOKEN}(?: {_TOKEN})*)"
_UNIT = re.compile(rf"(?:^|\s+)\[({_ONE_UNIT}(?:, {_ONE_UNIT})*)\](?=$|[\s,;.:)])")

#: schema keywords the rendering understands (others are shown verbatim among the allowed values)
_KNOWN_KEYS = frozenset({
    "type", "title", "description", "default", "examples", "deprecated", "readOnly", "writeOnly",
    "$ref", "$defs", "anyOf", "oneOf", "allOf", "discriminator", "const", "enum", "items",
    "prefixItems", "minItems", "maxItems", "uniqueItems", "additionalProperties", "properties",
    "required", "minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum", "ge", "gt", "le", "lt",
    "minLength", "maxLength", "pattern", "multipleOf", "format"})

_ABBREVIATIONS = {"al", "e.g", "i.e", "eq", "eqs", "cf", "fig", "figs", "vol", "no", "pp", "ref", "refs", "vs"}


def split_unit(description: str) -> tuple[str, str]:
    """``(unit, description without it)``: the first bracketed unit of a field description
    (``"reference density ρ0 [kg m-3]"`` → ``("kg m-3", "reference density ρ0")``), or ``""``
    and the description unchanged where it states none."""
    m = _UNIT.search(description)
    if m is None:
        return "", description
    return m.group(1), (description[:m.start()] + description[m.end():]).strip()


def provider_label(provider: str) -> tuple[bool, str]:
    """``(built_in, name)`` of a registry provider string: a built-in plugin's module name, or
    the plugin's distribution name without its version (``"sphkit-lucy 0.1.0 (lucy)"`` →
    ``(False, "sphkit-lucy")``); a plugin registered without a distribution keeps its name."""
    from sphkit.plugins import BUILTIN_PLUGINS

    if provider in BUILTIN_PLUGINS:
        return True, provider
    m = re.fullmatch(r"(\S+) \S+ \((.*)\)", provider)
    return False, normalise_distribution(m.group(1) if m else provider)


def normalise_distribution(name: str) -> str:
    """A distribution name in its normalised form (PEP 503: lower case, runs of ``-_.`` → ``-``)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def plugin_distributions(registry=None) -> list[str]:
    """Sorted names of the plugin distributions that registered components in ``registry``."""
    registry = _registry(registry)
    return sorted({name for p in registry.providers.values() for builtin, name in [provider_label(p)] if not builtin})


def recorded_plugin_distributions(text: str) -> list[str] | None:
    """The plugin distributions a generated page records in its header (None: no record)."""
    for line in text.splitlines():
        if line.startswith(_PLUGINS_COMMENT):
            names = line[len(_PLUGINS_COMMENT):].removesuffix("-->").strip()
            return [] if names in ("", "none") else sorted(n.strip() for n in names.split(","))
    return None


def builtin_part(text: str) -> str:
    """The page without what plugins contribute (their marked lines and blocks, and the header
    lines naming them): what is equal for every set of installed plugins."""
    out, depth, after_block = [], 0, False
    for line in text.splitlines():
        if _BEGIN.match(line):
            depth += 1
        elif _END.match(line):
            depth -= 1
            after_block = depth == 0
            continue
        elif depth == 0 and not (after_block and line == "") and not (
                _PLUGIN_ROW.match(line) or _PLUGIN_ITEM.match(line)
                or line.startswith((_PLUGINS_COMMENT, _PLUGINS_LINE))):
            out.append(line)
        after_block = False
    return "\n".join(out) + "\n"


def _registry(registry):
    if registry is None:
        from sphkit.registry import default_registry

        registry = default_registry()
    return registry


# -- rendering of schema pieces ------------------------------------------------------------------


def _cell(text: str) -> str:
    """Text fit for a table cell: one line, pipes escaped, no accidental HTML tags."""
    text = " ".join(str(text).split())
    text = text.replace("|", "\\|")
    return re.sub(r"<(?=[A-Za-z/!])", "&lt;", text)


def _value(v) -> str:
    return "`" + json.dumps(v, ensure_ascii=False) + "`"


def _first_paragraph(doc: str) -> str:
    return " ".join(doc.strip().split("\n\n")[0].split()) if doc else ""


def first_sentence(text: str) -> str:
    """The first sentence of ``text`` (a period, ! or ? ending it outside parentheses and
    followed by a capital, not after an abbreviation such as "et al." or an initial)."""
    text = _first_paragraph(text)
    depth = 0
    for i, ch in enumerate(text):
        if ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth = max(depth - 1, 0)
        elif ch in ".!?" and depth == 0 and text[i + 1:i + 2] == " " and text[i + 2:i + 3].isupper():
            word = re.split(r"[\s(]", text[:i])[-1]
            # journal names and initials ("Adv. Comput. Math.", "L. B.") are capitalised
            if ch == "." and (word.lower() in _ABBREVIATIONS or word[:1].isupper()):
                continue
            return text[:i + 1]
    return text


def _bounds(s: dict) -> list[str]:
    out = []
    for keys, sign in ((("minimum", "ge"), "≥"), (("exclusiveMinimum", "gt"), ">"),
                       (("maximum", "le"), "≤"), (("exclusiveMaximum", "lt"), "<")):
        for key in keys:
            if key in s:
                out.append(f"{sign} {json.dumps(s[key])}")
    if "minLength" in s:
        out.append(f"length ≥ {s['minLength']}")
    if "maxLength" in s:
        out.append(f"length ≤ {s['maxLength']}")
    if "pattern" in s:
        out.append(f"matches `{s['pattern']}`")
    if "multipleOf" in s:
        out.append(f"multiple of {json.dumps(s['multipleOf'])}")
    if "format" in s:
        out.append(f"format {s['format']}")
    # a constraint this page does not know how to word is shown as the schema has it
    out += [f"{k} = {json.dumps(v)}" for k, v in sorted(s.items()) if k not in _KNOWN_KEYS]
    return out


@dataclass
class _NestedType:
    """A model the schema reaches that is neither the run config nor a registered kind."""

    name: str
    anchor: str
    schema: dict
    cls: type | None
    defs: dict
    classes: dict
    #: who uses it: (label, built-in, nested type the user is or None, plugin provider or "")
    users: list = field(default_factory=list)
    rows: list | None = None
    builtin: bool = False
    #: plugin distributions whose kinds reach it
    plugins: set = field(default_factory=set)


class _Page:
    """Collects the tables of every model (and the nested types they reach), then the page is
    written from them."""

    def __init__(self):
        self.types: dict[tuple[str, str], _NestedType] = {}
        self.names: set[str] = set()

    def nested(self, ref: str, defs: dict, classes: dict, user: tuple) -> _NestedType:
        """The nested type of ``$ref`` ``ref`` in ``defs`` (one entry per name and schema),
        with ``user`` recorded."""
        name = ref.rsplit("/", 1)[-1]
        schema = defs[name]
        key = (name, json.dumps(schema, sort_keys=True))
        t = self.types.get(key)
        if t is None:
            display, k = name, 2
            while display in self.names:
                display, k = f"{name} ({k})", k + 1
            self.names.add(display)
            anchor = "type-" + re.sub(r"[^a-z0-9]+", "-", display.lower()).strip("-")
            t = self.types[key] = _NestedType(display, anchor, schema, classes.get(name), defs, classes)
        if user not in t.users:
            t.users.append(user)
        return t

    def type_of(self, s: dict, ctx: tuple) -> tuple[str, list[str]]:
        """(type, allowed values) of property schema ``s``; ``ctx`` = (defs, classes, user)."""
        if "$ref" in s:
            t = self.nested(s["$ref"], *ctx)
            return f"[{t.name}](#{t.anchor})", []
        if "discriminator" in s and ("oneOf" in s or "anyOf" in s):
            mapping = s["discriminator"].get("mapping", {})
            links = [f"[`{kind}`](#{self.nested(mapping[kind], *ctx).anchor})" for kind in sorted(mapping)]
            return "one of " + ", ".join(links) + f" (by `{s['discriminator']['propertyName']}`)", []
        if len(s.get("allOf", ())) == 1:
            inner_t, inner_al = self.type_of(s["allOf"][0], ctx)
            return inner_t, inner_al + _bounds({k: v for k, v in s.items() if k != "allOf"})
        branches = s.get("anyOf") or s.get("oneOf")
        if branches:
            types, allowed = [], []
            typed = sum(1 for b in branches if b.get("type") != "null") > 1
            for tp, al in (self.type_of(b, ctx) for b in branches):
                if tp not in types:
                    types.append(tp)
                if al:
                    allowed.append(f"{tp}: {', '.join(al)}" if typed else ", ".join(al))
            return " or ".join(types), ["; ".join(allowed)] if allowed else []
        if "const" in s:
            return _value(s["const"]), []
        if "enum" in s:
            return s.get("type", "value"), ["one of " + ", ".join(_value(v) for v in s["enum"])]
        tp = s.get("type")
        if tp == "array":
            return self._array(s, ctx)
        if tp == "object":
            extra = s.get("additionalProperties")
            if "properties" in s:
                return "mapping (" + ", ".join(f"`{k}`" for k in s["properties"]) + ")", []
            if isinstance(extra, dict) and extra:
                vt, val = self.type_of(extra, ctx)
                return f"mapping of string → {vt}", [f"each {a}" for a in val]
            return "mapping", []
        if isinstance(tp, list):
            return " or ".join(tp), _bounds(s)
        if tp is None:
            return "any", []
        return tp, _bounds(s)

    def _array(self, s: dict, ctx: tuple) -> tuple[str, list[str]]:
        allowed = []
        if "prefixItems" in s:
            items = [self.type_of(b, ctx) for b in s["prefixItems"]]
            if len({json.dumps(b, sort_keys=True) for b in s["prefixItems"]}) == 1:
                allowed += [f"each {a}" for a in items[0][1]]
            else:
                allowed += [f"[{k}] {', '.join(al)}" for k, (_, al) in enumerate(items) if al]
            text = "[" + ", ".join(t for t, _ in items) + "]"
        else:
            item_t, item_al = self.type_of(s.get("items", {}), ctx)
            text = f"list of {item_t}"
            allowed += [f"each {a}" for a in item_al]
        lo, hi = s.get("minItems"), s.get("maxItems")
        if not ("prefixItems" in s and lo == hi == len(s["prefixItems"])):
            if lo is not None and lo == hi:
                allowed.append(f"{lo} items")
            else:
                if lo:
                    allowed.append(f"≥ {lo} items")
                if hi is not None:
                    allowed.append(f"≤ {hi} items")
        return text, allowed

    def rows_of(self, schema: dict, cls, defs: dict, classes: dict, where: str, builtin: bool,
                plugin: str = "", nested_user=None) -> list[tuple]:
        """One row per property of model ``schema`` (``cls``: its class, for default
        factories), but a constant ``kind``: (key, type, default, unit, allowed, description).
        ``where`` labels the model in its nested types' "used by" lists."""
        rows = []
        required = set(schema.get("required", ()))
        fields_by_key = {(f.alias or n): f for n, f in cls.model_fields.items()} if cls is not None else {}
        for key, p in schema.get("properties", {}).items():
            if key == "kind" and "const" in p:
                continue
            user = (f"{where} `{key}`", builtin, nested_user, plugin)
            tp, allowed = self.type_of(p, (defs, classes, user))
            if "default" in p:
                default = _value(p["default"])
            elif key in required:
                default = "**required**"
            else:
                default = _factory_default(fields_by_key.get(key))
            desc = p.get("description", "")
            if not desc and "$ref" in p:
                desc = first_sentence(defs[p["$ref"].rsplit("/", 1)[-1]].get("description", ""))
            unit, desc = split_unit(desc)
            rows.append((f"`{key}`", tp, default, f"`{unit}`" if unit else "", "; ".join(allowed), desc or "—"))
        return rows

    def work_off(self):
        """Tables of the nested types reached so far, and of those they reach."""
        while True:
            todo = [t for t in self.types.values() if t.rows is None]
            if not todo:
                return
            for t in todo:
                t.rows = self.rows_of(t.schema, t.cls, t.defs, t.classes, f"[{t.name}](#{t.anchor})",
                                      False, "", nested_user=t)

    def settle(self):
        """Which nested types a built-in reaches, and which plugins' kinds reach each."""
        changed = True
        while changed:
            changed = False
            for t in self.types.values():
                builtin = any(b if nu is None else nu.builtin for _, b, nu, _ in t.users)
                plugins = set().union(*({p} - {""} if nu is None else nu.plugins for _, _, nu, p in t.users))
                if builtin != t.builtin or plugins != t.plugins:
                    t.builtin, t.plugins, changed = builtin, plugins, True


def _factory_default(f) -> str:
    if f is None or f.default_factory is None:
        return "—"
    try:
        value = f.default_factory()
    except TypeError:
        return "—"
    if isinstance(value, BaseModel):
        kind = getattr(type(value), "kind_name", None)
        if kind is not None and "kind" in type(value).model_fields:
            return f"`{{kind: {kind()}}}`"
        return "its defaults"
    return _value(value)


def _model_classes(cls) -> dict[str, type]:
    """Every pydantic model reachable from ``cls``'s fields, by class name (as the JSON
    schema names its ``$defs``)."""
    found: dict[str, type] = {}

    def visit(tp):
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            if tp.__name__ in found:
                return
            found[tp.__name__] = tp
            for f in tp.model_fields.values():
                visit(f.annotation)
            return
        for arg in typing.get_args(tp):
            visit(arg)

    visit(cls)
    return found


def _table(rows, header=("key", "type", "default", "unit", "allowed", "description")) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return lines


# -- the page ------------------------------------------------------------------------------------


def config_reference_markdown(registry=None) -> str:
    """The configuration reference page (Markdown) for ``registry`` (default: the built-ins
    and the installed plugins)."""
    from sphkit.config.model import run_config_model

    registry = _registry(registry)
    model = run_config_model(registry)
    page = _Page()
    root = model.model_json_schema()
    root_defs, root_classes = root.get("$defs", {}), _model_classes(model)
    required = set(root.get("required", ()))
    dists = plugin_distributions(registry)
    slots = [k for k in root["properties"] if k in registry.components]
    slots += sorted(s for s in registry.components if s not in slots)

    top_rows, sections = [], []
    for key, p in root["properties"].items():
        default = "**required**" if key in required else _factory_default(model.model_fields[key])
        if key in registry.components:
            top_rows.append((f"`{key}`", f"[`{key}`](#{_slot_anchor(key)}) component", default,
                             p.get("description", "")))
        elif "$ref" in p:
            name = p["$ref"].rsplit("/", 1)[-1]
            sections.append((key, root_defs[name], root_classes.get(name)))
            top_rows.append((f"`{key}`", f"[section](#{_section_anchor(key)})", default, p.get("description", "")))
        else:
            row = page.rows_of({"properties": {key: p}, "required": sorted(required)}, model, root_defs,
                               root_classes, "top level", True)[0]
            top_rows.append((row[0], row[1], row[2], row[5] + (f" [{row[3].strip('`')}]" if row[3] else "")))
    section_rows = {key: page.rows_of(s, cls, root_defs, root_classes, f"`{key}`", True)
                    for key, s, cls in sections}

    # built-in kinds and the nested types they reach first, so that these keep their plain
    # names (and anchors) whatever plugins add
    kinds = {}
    for slot in slots:
        for kind, cls in registry.kinds(slot).items():
            kinds[(slot, kind)] = (cls, *provider_label(registry.providers[(slot, kind)]))
    kind_rows = {}
    for want_builtin in (True, False):
        for (slot, kind), (cls, builtin, prov) in sorted(kinds.items()):
            if builtin == want_builtin:
                s = cls.model_json_schema()
                kind_rows[(slot, kind)] = (s, page.rows_of(s, cls, s.get("$defs", {}), _model_classes(cls),
                                                           f"`{slot}: {kind}`", builtin, "" if builtin else prov))
        page.work_off()
    page.settle()

    out = ["# Configuration reference", "",
           f"<!-- Generated by `{REGENERATE}` from the run config's JSON schema (`sphkit schema`) "
           "and the component registry (`sphkit plugins`); do not edit by hand. -->",
           _PLUGINS_COMMENT + (", ".join(dists) if dists else "none") + " -->", "",
           "Every key of a run config file (`sphkit run CONFIG`): the top-level keys, each slot with "
           "every kind registered for it and each kind's parameters, the sections without a kind and "
           "the nested models they use. Units are SI, as the parameters' descriptions state them "
           "(`-` and `1`: dimensionless; `dx`: multiples of the particle spacing). A **required** key "
           "has no default; unknown keys are errors, and so are numbers that are not finite (inf, nan). "
           "Checks across keys (a column that does not fit in its tank, a kernel support that reaches no "
           "neighbour, ...) are listed in [the user guide](user_guide.md#invalid-configurations).", "",
           f"{_PLUGINS_LINE}: " + (", ".join(f"`{d}`" for d in dists) if dists else "none") + ".", "",
           "Contents:", "", "- [Top level](#top-level)"]
    for slot in slots:
        only = _slot_plugin_only(kinds, slot)
        out.append(f"- [Slot `{slot}`](#{_slot_anchor(slot)})" + (f" (plugin `{', '.join(only)}`)" if only else ""))
    out += [f"- [Section `{key}`](#{_section_anchor(key)})" for key, _, _ in sections]
    out += ["- [Nested types](#nested-types)", "- [Keys outside the schema](#keys-outside-the-schema)", ""]

    out += ['<a id="top-level"></a>', "", "## Top level", "", _first_paragraph(root.get("description", "")), ""]
    out += _table(top_rows, ("key", "type", "default", "description")) + [""]
    for slot in slots:
        out += _slot_section(slot, kinds, kind_rows, root, model)
    for key, s, _ in sections:
        out += [f'<a id="{_section_anchor(key)}"></a>', "", f"## Section `{key}`", "",
                _first_paragraph(s.get("description", "")), ""]
        out += _table(section_rows[key]) + [""]

    out += ['<a id="nested-types"></a>', "", "## Nested types", "",
            "Models used inside the kinds and sections above.", ""]
    for t in sorted(page.types.values(), key=lambda t: (not t.builtin, t.name)):
        block = [f'<a id="{t.anchor}"></a>', "", f"### `{t.name}`", ""]
        kind = t.schema.get("properties", {}).get("kind", {})
        if "const" in kind:
            block += [f"Select with `kind: {kind['const']}`.", ""]
        doc = _first_paragraph(t.schema.get("description", ""))
        if doc:
            block += [doc, ""]
        block += ["Used by:", ""]
        for label, builtin, nu, plugin in sorted(t.users, key=lambda u: u[0]):
            if (builtin if nu is None else nu.builtin):
                block.append(f"- {label}")
            else:
                block.append(f"- {label} (plugin `{plugin or ', '.join(sorted(nu.plugins))}`)")
        block += [""] + _table(t.rows) + [""]
        out += block if t.builtin else _plugin_block(sorted(t.plugins), block)

    out += ['<a id="keys-outside-the-schema"></a>', "", "## Keys outside the schema", "",
            "Read by the loader and by `sphkit ablate`, not part of the run config's schema:", ""]
    out += _table([(f"`{k}`", v) for k, v in _EXTRA_KEYS.items()], ("key", "description")) + [""]
    return "\n".join(out).rstrip("\n") + "\n"


def _slot_anchor(slot: str) -> str:
    return "slot-" + slot.replace("_", "-")


def _section_anchor(key: str) -> str:
    return "section-" + key.replace("_", "-")


def _kind_anchor(slot: str, kind: str) -> str:
    return f"{slot}-{kind}".replace("_", "-")


def _plugin_block(names: list[str], lines: list[str]) -> list[str]:
    joined = ", ".join(names)
    return [f"<!-- begin plugin {joined} -->", ""] + lines + [f"<!-- end plugin {joined} -->", ""]


def _slot_plugin_only(kinds: dict, slot: str) -> list[str]:
    """The plugin distributions of a slot that no built-in fills (else [])."""
    labels = [(b, prov) for (s, _), (_, b, prov) in kinds.items() if s == slot]
    return [] if any(b for b, _ in labels) else sorted({p for _, p in labels})


def _slot_section(slot: str, kinds: dict, kind_rows: dict, root: dict, model) -> list[str]:
    head = [f'<a id="{_slot_anchor(slot)}"></a>', "", f"## Slot `{slot}`", ""]
    if slot in root["properties"]:
        default = ("required" if slot in root.get("required", ())
                   else f"default {_factory_default(model.model_fields[slot])}")
        head += [f"Top-level key `{slot}` ({default}): `{slot}: {{kind: KIND, parameters...}}`.", ""]
    else:
        head += [_SLOT_USE.get(slot, "Not a top-level key: used inside the kinds and sections that name it."), ""]
    rows, blocks = [], []
    for (s, kind), (cls, builtin, prov) in sorted(kinds.items()):
        if s != slot:
            continue
        schema, krows = kind_rows[(slot, kind)]
        anchor = _kind_anchor(slot, kind)
        rows.append((f"[`{kind}`](#{anchor})", "built-in" if builtin else f"plugin `{prov}`",
                     first_sentence(schema.get("description", "")) or "—"))
        where = f"built-in module `{prov}`" if builtin else f"plugin distribution `{prov}`"
        block = [f'<a id="{anchor}"></a>', "", f"### `{slot}`: `{kind}`", "",
                 f"Provider: {where}; class `{cls.__module__}.{cls.__qualname__}`. Select with `kind: {kind}`.", ""]
        doc = _first_paragraph(schema.get("description", ""))
        if doc:
            block += [doc, ""]
        block += _table(krows) + [""] if krows else ["No parameters besides `kind`.", ""]
        blocks += block if builtin else _plugin_block([prov], block)
    section = head + _table(rows, ("kind", "provider", "summary")) + [""] + blocks
    only = _slot_plugin_only(kinds, slot)
    return _plugin_block(only, section) if only else section


# -- checking a page -----------------------------------------------------------------------------


@dataclass
class CheckResult:
    """Whether a page is current. ``full``: the installed plugin distributions are the ones
    the page records, so the whole page was compared; otherwise only :func:`builtin_part`."""

    current: bool
    full: bool
    recorded: list[str] | None
    installed: list[str]
    message: str


def check_reference(text: str, path: str = DEFAULT_PATH, registry=None) -> CheckResult:
    """Compare page ``text`` (read from ``path``, named in messages) with a fresh one."""
    registry = _registry(registry)
    fresh = config_reference_markdown(registry)
    recorded = recorded_plugin_distributions(text)
    installed = plugin_distributions(registry)
    full = recorded == installed
    if full:
        current = fresh == text
    else:
        current = builtin_part(fresh) == builtin_part(text)
    if current:
        message = f"{path} is current" + ("" if full else " in its built-in part")
    else:
        message = (f"{path} is out of date with the config schema and the component registry "
                   f"({'the whole page' if full else 'its built-in part'} differs); regenerate it "
                   f"with: {REGENERATE}")
    if not full:
        message += (f". It documents the plugin distributions {recorded or 'none'}, but {installed or 'none'} "
                    "are installed: only the built-in part was compared (install the repo's plugins, "
                    "pip install -e plugins/NAME, to compare all of it)")
    return CheckResult(current, full, recorded, installed, message)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m sphkit.config.reference",
        description="Write the configuration reference (Markdown) generated from the config's JSON "
                    "schema and the component registry, or check that a written one is current.")
    parser.add_argument("--out", help=f"file to write (default with --check: {DEFAULT_PATH}; "
                                      "without either: standard output)")
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 if the file differs from a fresh page")
    args = parser.parse_args(argv)
    if args.check:
        path = Path(args.out or DEFAULT_PATH)
        if not path.exists():
            print(f"{path} does not exist; write it with: {REGENERATE}", file=sys.stderr)
            return 1
        result = check_reference(path.read_text(encoding="utf-8"), str(path))
        print(result.message, file=sys.stdout if result.current else sys.stderr)
        return 0 if result.current else 1
    text = config_reference_markdown()
    if args.out:
        path = Path(args.out)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        print(f"wrote {path}")
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
