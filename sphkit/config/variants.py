"""Ablation studies: a config with a ``variants:`` block, expanded into one run config per variant.

A study file is a run config (``extends:`` allowed) plus three study keys:

``variants``
    Either a list of named override sets, or a mapping with any of ``sets`` (that list),
    ``product`` and ``zip``::

        variants:
          sets:                                  # named override sets
            - {name: tank, config: hydrostatic_tank.yaml, set: {case.dx: 0.02}}
            - {name: dam_break}                  # the study file's own config
          product:                               # every combination of the per-key lists
            boundary: {dummy: {kind: dummy}, repulsive: {kind: repulsive}}   # label: value
            corrector.kind: [none, kgc]                                        # plain list
          zip:                                   # lists of one length, taken element-wise
            case.dx: [0.04, 0.02]
            output.every: [0.04, 0.02]

    The grid is the product of the ``product`` lists, times the rows of ``zip``; with ``sets``
    too, every set is combined with every grid point. A set's ``config`` (a YAML file,
    relative to the study file) replaces the study's base config; ``set`` maps dotted keys to
    values applied on top, as ``--set`` does (a mapping value replaces the whole section).
    Grid keys are dotted keys, applied after the set's.

``executor``
    ``{kind: serial|local|dask, workers, threads_per_worker, address}`` (command-line options
    win; see :mod:`sphkit.executors`).

``metrics``
    Optional list of metric components (``{kind: ...}``) that replaces each case's declared
    metrics (:mod:`sphkit.analysis.case_metrics`).

Every variant is expanded and validated before any run starts; the invalid ones are reported
together, each with its name and the key at fault.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sphkit.config.loading import ConfigError, apply_overrides, read_yaml, set_dotted, validate_config

#: top-level keys of a study file that are not run-config keys
STUDY_KEYS = ("variants", "executor", "metrics")
#: keys of a ``variants:`` mapping
VARIANT_KEYS = ("sets", "product", "zip")
#: keys of one named override set
SET_KEYS = ("name", "config", "set")
#: characters kept in a variant's file stem
_STEM_UNSAFE = re.compile(r"[^A-Za-z0-9._=+-]+")


@dataclass
class Variant:
    """One run of a study: its ``name``, the file ``stem`` of its outputs, the ``coords`` (one
    per varied key: the set's name under ``set``, a grid key's label or number under the key)
    and its validated run ``config`` as a plain dict."""

    name: str
    stem: str
    coords: dict[str, Any]
    config: dict

    @property
    def config_hash(self) -> str:
        """sha256 of the physics config (without output path, threads and progress), which a
        completed run's record must match to be skipped on resume."""
        cfg = copy.deepcopy(self.config)
        cfg.get("output", {}).pop("path", None)
        for key in ("threads", "progress"):
            cfg.get("run", {}).pop(key, None)
        return hashlib.sha256(json.dumps(cfg, sort_keys=True, default=str).encode()).hexdigest()[:16]


@dataclass
class Study:
    """An expanded, validated study: its ``variants`` in order, the study file's ``executor``
    settings and the ``metrics`` override (None: each case's own)."""

    name: str
    path: Path
    variants: list[Variant]
    executor: dict = field(default_factory=dict)
    metrics: list[dict] | None = None

    @property
    def varied_keys(self) -> list[str]:
        """The coordinate names, in the order they were declared."""
        keys: list[str] = []
        for v in self.variants:
            keys += [k for k in v.coords if k not in keys]
        return keys


def _label(key: str, value) -> str:
    """A short label of a grid value: ``kgc`` for corrector.kind, ``dx=0.02`` for case.dx,
    ``dummy(pressure=adami)`` for a mapping with a kind."""
    leaf = key.split(".")[-1]
    if isinstance(value, dict):
        rest = ",".join(f"{k}={_label(k, v)}" for k, v in value.items() if k != "kind")
        kind = str(value.get("kind", ""))
        return f"{kind}({rest})" if rest and kind else (kind or rest)
    if isinstance(value, (list, tuple)):
        return "x".join(_label(key, v) for v in value)
    if leaf == "kind" or isinstance(value, str):
        return str(value)
    return f"{leaf}={value:g}" if isinstance(value, float) else f"{leaf}={value}"


def _axis(block: str, key, values) -> list[tuple[str, Any, Any]]:
    """(label, coordinate value, config value) of each entry of one grid key's list or
    label → value mapping."""
    where = f"variants.{block}.{key}"
    if not isinstance(key, str) or not key:
        raise ConfigError(f"variants.{block}: key {key!r} must be a dotted config key (e.g. corrector.kind)")
    if isinstance(values, dict):
        items = [(str(label), str(label), value) for label, value in values.items()]
    elif isinstance(values, list):
        items = []
        for value in values:
            numeric = isinstance(value, (int, float)) and not isinstance(value, bool)
            items.append((_label(key, value), value if numeric else _label(key, value), value))
    else:
        raise ConfigError(f"{where} = {values!r}: give a list of values or a mapping label: value")
    if not items:
        raise ConfigError(f"{where}: the list is empty")
    labels = [it[0] for it in items]
    if len(set(labels)) != len(labels):
        raise ConfigError(f"{where}: two values have the same label {labels}; give a mapping label: value")
    return items


def _grid(spec: dict) -> list[list[tuple[str, str, Any, Any]]]:
    """Grid points, each a list of (key, label, coordinate value, config value)."""
    axes = []
    product = spec.get("product") or {}
    if not isinstance(product, dict):
        raise ConfigError(f"variants.product = {product!r}: must be a mapping of dotted key: list")
    for key, values in product.items():
        axes.append([[(key, *item)] for item in _axis("product", key, values)])
    zipped = spec.get("zip") or {}
    if not isinstance(zipped, dict):
        raise ConfigError(f"variants.zip = {zipped!r}: must be a mapping of dotted key: list")
    if zipped:
        columns = {key: _axis("zip", key, values) for key, values in zipped.items()}
        lengths = {key: len(c) for key, c in columns.items()}
        if len(set(lengths.values())) != 1:
            raise ConfigError(f"variants.zip: the lists must have one length; got {lengths}")
        axes.append([[(key, *columns[key][k]) for key in columns] for k in range(len(next(iter(columns.values()))))])
    if not axes:
        return [[]]
    return [sum(combo, []) for combo in itertools.product(*axes)]


def _sets(spec, base_dir: Path) -> list[tuple[str, dict | None, dict]]:
    """(name, replacement base config or None, overrides) of each named set."""
    if not isinstance(spec, list):
        raise ConfigError(f"variants.sets = {spec!r}: must be a list of {{name, config, set}} mappings")
    out = []
    for k, entry in enumerate(spec):
        where = f"variants.sets[{k}]"
        if not isinstance(entry, dict) or "name" not in entry:
            raise ConfigError(f"{where} = {entry!r}: each set is a mapping with a 'name' (and 'config', 'set')")
        unknown = sorted(set(entry) - set(SET_KEYS))
        if unknown:
            raise ConfigError(f"{where}: unknown key(s) {unknown}; allowed keys: {', '.join(SET_KEYS)}")
        name = entry["name"]
        if not isinstance(name, str) or not name:
            raise ConfigError(f"{where}.name = {name!r}: must be a non-empty string")
        base = None
        if entry.get("config") is not None:
            base = read_yaml(base_dir / str(entry["config"]))
        overrides = entry.get("set") or {}
        if not isinstance(overrides, dict):
            raise ConfigError(f"{where}.set = {overrides!r}: must be a mapping of dotted key: value")
        out.append((name, base, overrides))
    return out


def expand_variants(data: dict, base_dir: Path) -> list[tuple[str, dict[str, Any], dict]]:
    """(name, coords, raw config) of every variant of a study mapping (study keys removed
    from the configs); raises :class:`ConfigError` on a malformed ``variants:`` block."""
    spec = data.get("variants")
    base = {k: v for k, v in data.items() if k not in STUDY_KEYS}
    if spec is None:
        raise ConfigError("variants: missing; a study needs a 'variants:' block (a list of named sets, "
                          "or a mapping with sets, product, zip)")
    if isinstance(spec, list):
        spec = {"sets": spec}
    if not isinstance(spec, dict) or not spec:
        raise ConfigError(f"variants = {spec!r}: give a list of named sets or a mapping with {', '.join(VARIANT_KEYS)}")
    unknown = sorted(set(spec) - set(VARIANT_KEYS))
    if unknown:
        raise ConfigError(f"variants: unknown key(s) {unknown}; allowed keys: {', '.join(VARIANT_KEYS)}")
    sets = _sets(spec["sets"], base_dir) if spec.get("sets") is not None else [(None, None, {})]
    grid = _grid(spec)
    out = []
    for (set_name, set_base, set_overrides), point in itertools.product(sets, grid):
        cfg = copy.deepcopy(set_base if set_base is not None else base)
        parts, coords = [], {}
        if set_name is not None:
            parts.append(set_name)
            coords["set"] = set_name
            for key, value in set_overrides.items():
                set_dotted(cfg, str(key), value, where=f"variants.sets[{set_name}].set.{key}")
        for key, label, coord, value in point:
            parts.append(label)
            coords[key] = coord
            set_dotted(cfg, key, value, where=f"variants: {key}")
        name = "+".join(parts) or "base"
        cfg["name"] = name
        out.append((name, coords, cfg))
    return out


def _stem(name: str) -> str:
    return _STEM_UNSAFE.sub("_", name).strip("_") or "variant"


def load_study(path: str | Path, overrides: list[str] = (), registry=None) -> Study:
    """Read a study file, apply ``overrides`` (``dotted.key=value``, to every variant), expand
    its variants and validate each (:func:`sphkit.config.validate_config`). Raises
    :class:`ConfigError` listing every invalid variant with its name and the key at fault."""
    path = Path(path)
    data = read_yaml(path)
    executor = data.get("executor") or {}
    if not isinstance(executor, dict):
        raise ConfigError(f"executor = {executor!r}: must be a mapping (kind, workers, threads_per_worker, address)")
    metrics = data.get("metrics")
    if metrics is not None and not (isinstance(metrics, list) and all(isinstance(m, dict) and "kind" in m
                                                                       for m in metrics)):
        raise ConfigError(f"metrics = {metrics!r}: must be a list of {{kind: ...}} mappings")
    expanded = expand_variants(data, path.resolve().parent)
    variants, problems, stems = [], [], {}
    for name, coords, raw in expanded:
        raw = apply_overrides(raw, list(overrides))
        stem = _stem(name)
        if stem in stems:
            problems.append(f"variant {name!r}: its file name {stem!r} is that of variant {stems[stem]!r}; "
                            "give the values distinct labels")
            continue
        stems[stem] = name
        try:
            cfg = validate_config(raw, registry)
        except ConfigError as exc:
            problems.append(f"variant {name!r}: " + str(exc).replace("\n", "\n  "))
            continue
        variants.append(Variant(name=name, stem=stem, coords=coords, config=cfg.model_dump(mode="json")))
    if problems:
        n = len(problems)
        raise ConfigError(f"{path}: {n} of {len(expanded)} variant{'s' if len(expanded) > 1 else ''} "
                          f"invalid:\n" + "\n".join(problems))
    if metrics is not None:
        from sphkit.analysis.case_metrics import metric_components

        metric_components(metrics, registry)  # validates the kinds and their parameters
    return Study(name=path.stem, path=path.resolve(), variants=variants, executor=executor, metrics=metrics)
