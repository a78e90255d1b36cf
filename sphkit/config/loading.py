"""YAML loading (safe), ``extends:`` overlays, ``--set`` overrides and readable errors."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError


class ConfigError(ValueError):
    """Invalid configuration; the message names the YAML path, the value and what is allowed."""


def deep_merge(base: dict, overlay: dict) -> dict:
    """``overlay`` over ``base``; nested mappings merge, a changed ``kind`` replaces the section."""
    out = copy.deepcopy(base)
    for key, value in overlay.items():
        if (isinstance(value, dict) and isinstance(out.get(key), dict)
                and value.get("kind", out[key].get("kind")) == out[key].get("kind")):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def read_yaml(path: str | Path, _seen: tuple = ()) -> dict:
    """Read a YAML mapping, resolving ``extends: other.yaml`` (relative to the file) recursively."""
    path = Path(path).resolve()
    if path in _seen:
        raise ConfigError(f"extends: cycle through {path}")
    try:
        with open(path) as fh:
            data = yaml.safe_load(fh) or {}
    except FileNotFoundError:
        raise ConfigError(f"config file not found: {path}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping, got {type(data).__name__}")
    _resolve_file_paths(data, path.parent)
    base = data.pop("extends", None)
    if base is not None:
        bases = base if isinstance(base, list) else [base]
        merged: dict = {}
        for b in bases:
            merged = deep_merge(merged, read_yaml(path.parent / b, _seen + (path,)))
        data = deep_merge(merged, data)
    return data


#: kinds of config mappings whose ``path`` names a file read at run time (CAD outlines)
FILE_KINDS = ("dxf", "svg")


def _resolve_file_paths(node, base: Path) -> None:
    """Make the relative ``path`` of every ``{kind: dxf|svg, path: ...}`` mapping absolute,
    relative to ``base`` (the directory of the YAML file that names it)."""
    if isinstance(node, dict):
        if node.get("kind") in FILE_KINDS and isinstance(node.get("path"), str) and not Path(node["path"]).is_absolute():
            node["path"] = str((base / node["path"]).resolve())
        for value in node.values():
            _resolve_file_paths(value, base)
    elif isinstance(node, list):
        for value in node:
            _resolve_file_paths(value, base)


def apply_overrides(data: dict, overrides: list[str]) -> dict:
    """Apply ``dotted.key=value`` overrides; values are parsed as YAML scalars/flow values.

    Changing a section's ``kind`` drops the section's keys that the new kind does not accept
    (``--set viscosity.kind=none`` drops ``alpha``; ``--set integrator.kind=symplectic`` keeps
    ``t_end``); set new parameters after it.
    """
    data = copy.deepcopy(data)
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected dotted.key=value")
        key, raw = item.split("=", 1)
        try:
            value = yaml.safe_load(raw)
        except yaml.YAMLError as exc:
            raise ConfigError(f"--set {key}: value {raw!r} is not valid YAML: {exc}") from None
        set_dotted(data, key.strip(), value, where=f"--set {key}")
    return data


def set_dotted(data: dict, key: str, value, where: str) -> None:
    """Set ``data[a][b]... = value`` for ``key`` = "a.b...", in place, creating mappings on the
    way. A value replaces what is there (a mapping replaces the whole section: change single
    options with their dotted keys); changing a section's ``kind`` drops the keys the new kind
    does not accept. ``where`` prefixes error messages."""
    parts = key.split(".")
    if not all(parts):
        raise ConfigError(f"{where}: {key!r} is not a dotted key (e.g. boundary.kind)")
    node = data
    for part in parts[:-1]:
        nxt = node.get(part)
        if nxt is None:
            nxt = node[part] = {}
        if not isinstance(nxt, dict):
            raise ConfigError(f"{where}: {part!r} is not a mapping")
        node = nxt
    last = parts[-1]
    if last == "kind" and node.get("kind") not in (None, value):
        _keep_fields_of(node, parts[0] if len(parts) == 2 else None, value)
    node[last] = copy.deepcopy(value)


def _keep_fields_of(section: dict, slot: str | None, kind) -> None:
    """Drop the keys of ``section`` that the component ``slot:kind`` does not accept."""
    from sphkit.registry import default_registry

    cls = default_registry().kinds(slot).get(kind) if slot else None
    allowed = set(cls.model_fields) if cls is not None else set()
    for key in [k for k in section if k not in allowed]:
        del section[key]


def _yaml_path(loc: tuple, data: Any) -> tuple[str, Any, Any]:
    """Turn a pydantic error location into a YAML path, dropping union tags; returns
    (path, the offending value or a marker, the parent mapping)."""
    parts, node, parent = [], data, None
    missing = object()
    for item in loc:
        if isinstance(node, dict) and item in node:
            parent, node = node, node[item]
            parts.append(str(item))
        elif isinstance(node, (list, tuple)) and isinstance(item, int) and item < len(node):
            parent, node = node, node[item]
            parts.append(f"[{item}]")
        elif isinstance(node, dict) and node.get("kind") == item:
            continue  # the discriminator tag pydantic inserts into the location
        elif node is not missing and not isinstance(node, (dict, list, tuple)):
            break  # past a scalar: the rest are pydantic's union member labels
        else:
            parts.append(str(item))
            parent, node = node, missing
    path = ".".join(parts).replace(".[", "[")
    return path, (None if node is missing else node), parent


def _allowed_keys(model_cls, loc: tuple, data: dict) -> list[str] | None:
    """Field names of the model at ``loc``'s parent, for 'unknown key' messages."""
    from typing import get_args

    cls, node = model_cls, data
    for item in loc[:-1]:
        if isinstance(node, dict) and node.get("kind") == item and item not in (cls.model_fields if cls else {}):
            continue
        if cls is None or item not in cls.model_fields:
            return None
        ann = cls.model_fields[item].annotation
        node = node.get(item) if isinstance(node, dict) else None
        candidates = [a for a in (get_args(ann) or (ann,)) if hasattr(a, "model_fields")]
        if not candidates:
            for a in get_args(ann):
                candidates += [b for b in get_args(a) if hasattr(b, "model_fields")]
        kind = node.get("kind") if isinstance(node, dict) else None
        match = [c for c in candidates if "kind" in c.model_fields and c.model_fields["kind"].default == kind]
        cls = (match or candidates or [None])[0]
    return sorted(f.alias or name for name, f in cls.model_fields.items()) if cls is not None else None


def _kinds_at(model_cls, loc: tuple, data: dict) -> list[str]:
    """The ``kind`` tags of the discriminated union at ``loc`` (for 'kind is missing')."""
    cls, node = model_cls, data
    for i, item in enumerate(loc):
        fields = cls.model_fields if cls is not None else {}
        if isinstance(node, dict) and node.get("kind") == item and item not in fields:
            continue  # the discriminator tag pydantic inserts into the location
        if item not in fields:
            return []
        members = [a for a in _flat_args(fields[item].annotation) if hasattr(a, "model_fields")]
        node = node.get(item) if isinstance(node, dict) else None
        if i == len(loc) - 1:
            return sorted(c.model_fields["kind"].default for c in members if "kind" in c.model_fields)
        kind = node.get("kind") if isinstance(node, dict) else None
        cls = next((c for c in members if "kind" in c.model_fields and c.model_fields["kind"].default == kind),
                   members[0] if members else None)
    return []


def _flat_args(ann) -> list:
    """``ann`` and the members of its unions, ``Annotated`` and ``Optional`` wrappers, flattened."""
    from typing import get_args

    args = get_args(ann)
    if not args:
        return [ann]
    return [x for a in args for x in _flat_args(a)]


def format_validation_error(exc: ValidationError, data: dict, model_cls, registry=None) -> str:
    """The errors of ``exc`` as YAML paths with the offending value and what is allowed; where a
    kind is unknown and ``registry`` lists plugins not in use (blocked, or failed to load), they
    are named, since one of them may provide it."""
    from sphkit.config.base import NO_VALUE, InvalidValue

    entries: dict[str, list[str]] = {}
    unknown_kind = False
    for err in exc.errors():
        path, value, _ = _yaml_path(err["loc"], data)
        msg = err["msg"]
        cause = (err.get("ctx") or {}).get("error")
        shown = None  # " = value" after the path, unless a branch below decides otherwise
        if isinstance(cause, InvalidValue):
            # a validator's error about one key: name that key, not the whole section
            path, _, _ = _yaml_path(tuple(err["loc"]) + cause.key, data)
            shown = "" if cause.value is NO_VALUE else f" = {cause.value!r}"
            msg = cause.message
        elif err["type"] == "value_error" and cause is not None:
            msg = str(cause)  # without pydantic's "Value error, " prefix
        elif err["type"] == "finite_number":
            msg = "inf and nan are not allowed: give a finite number"
        elif err["type"] == "extra_forbidden":
            allowed = _allowed_keys(model_cls, err["loc"], data)
            msg = f"unknown key {err['loc'][-1]!r}" + (f"; allowed keys: {', '.join(allowed)}" if allowed else "")
        elif err["type"] == "union_tag_invalid":
            path, value = f"{path}.kind", (value or {}).get("kind") if isinstance(value, dict) else value
            msg = f"unknown kind; allowed kinds: {err['ctx']['expected_tags']}"
            unknown_kind = True
        elif err["type"] == "union_tag_not_found":
            path, shown = f"{path}.kind", ""
            kinds = _kinds_at(model_cls, err["loc"], data)
            msg = "required key is missing (it selects the component)" + (
                f"; allowed kinds: {', '.join(repr(k) for k in kinds)}" if kinds else "")
        elif err["type"] == "missing":
            msg = "required key is missing"
            shown = ""
        if shown is None:
            shown = f" = {value!r}"
        msgs = entries.setdefault(f"{path}{shown}", [])
        if msg not in msgs:
            msgs.append(msg)
    n = len(entries)
    lines = [f"invalid configuration ({n} error{'s' if n > 1 else ''}):"]
    lines += [f"  {where}: {' or '.join(msgs)}" for where, msgs in entries.items()]
    if unknown_kind and registry is not None and registry.problems:
        lines.append("  " + registry.problems_note())
    return "\n".join(lines)


def validate_config(data: dict, registry=None):
    """Validate a raw mapping into a ``RunConfig``; raises :class:`ConfigError`."""
    from sphkit.config.model import run_config_model

    if registry is None:
        from sphkit.registry import default_registry

        registry = default_registry()
    model = run_config_model(registry)
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, data, model, registry)) from None


def load_config(path: str | Path, overrides: list[str] = (), registry=None):
    """Read, overlay and validate a YAML config file."""
    return validate_config(apply_overrides(read_yaml(path), list(overrides)), registry)
