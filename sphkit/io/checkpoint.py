"""Checkpoints of a run: the full state needed to continue it bit-identically.

A checkpoint sits beside its run file, ``RUN.nc`` → ``RUN.nc.checkpoint.npz`` (a NumPy
``.npz`` archive): every per-particle array of the engine in its current (cell-sorted) order,
and a JSON header with the step counter, the time, the frame count, the next output time, the
counters of the scene's particle sources and monitors, and the config it was written for.

It is written atomically: to a temporary file in the same directory, then renamed over the
previous checkpoint (``os.replace``). A run killed at any moment, even during the write,
leaves either the previous checkpoint or the new one, never a torn file. It is not fsynced
(``durable=False``, the default): a killed process's writes are in the kernel's page cache and
reach the disk anyway; only a power loss or a kernel crash could lose the newest checkpoint,
and fsync costs more than the write itself.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["checkpoint_path", "write_checkpoint", "read_checkpoint", "config_differences",
           "RESUME_MAY_DIFFER", "CheckpointError"]

#: format version of the header; a reader refuses other versions
FORMAT = 1
_HEADER = "__header__"
_ARRAY = "array:"

#: config keys (dotted) that a resumed run may change: they do not enter the physics of the
#: steps already taken (``integrator.t_end`` may only grow past the checkpoint's time)
RESUME_MAY_DIFFER = ("name", "output.path", "run.threads", "run.progress", "integrator.t_end")


class CheckpointError(ValueError):
    """A checkpoint that is missing, unreadable, or does not belong to the config."""


def checkpoint_path(run_path: str | os.PathLike) -> Path:
    """The checkpoint file of run file ``run_path``: ``RUN.nc`` → ``RUN.nc.checkpoint.npz``."""
    p = Path(run_path)
    return p.with_name(p.name + ".checkpoint.npz")


def write_checkpoint(path: str | os.PathLike, arrays: dict[str, np.ndarray], header: dict[str, Any],
                     durable: bool = False) -> Path:
    """Write ``arrays`` (name → array) and the JSON-serialisable ``header`` to ``path``
    atomically (temporary file, rename; with ``durable`` also fsync of the file and its
    directory, which survives a power loss); returns ``path``. An OSError (e.g. a full disk)
    leaves the previous checkpoint in place and removes the temporary file."""
    path = Path(path)
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    payload = {_ARRAY + k: np.ascontiguousarray(v) for k, v in arrays.items()}
    payload[_HEADER] = np.frombuffer(json.dumps({"format": FORMAT, **header}).encode(), dtype=np.uint8)
    try:
        with open(tmp, "wb") as fh:
            np.savez(fh, **payload)
            if durable:
                fh.flush()
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    if not durable:
        return path
    try:  # make the rename itself durable
        fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError:
        pass
    return path


def read_checkpoint(path: str | os.PathLike) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """(arrays, header) of the checkpoint at ``path``; CheckpointError if it is missing or
    unreadable."""
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"no checkpoint {path}: a run writes one with every frame "
                              f"(output.checkpoint_every) and when it is interrupted")
    try:
        with np.load(path, allow_pickle=False) as data:
            header = json.loads(bytes(data[_HEADER]).decode())
            arrays = {k[len(_ARRAY):]: data[k] for k in data.files if k.startswith(_ARRAY)}
    except (OSError, ValueError, KeyError) as exc:
        raise CheckpointError(f"checkpoint {path} cannot be read: {exc}") from None
    if header.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {path}: format {header.get('format')!r}, this sphkit reads {FORMAT}")
    return arrays, header


def _flatten(node: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(node, dict):
        out: dict[str, Any] = {}
        for k, v in node.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        return out or {prefix[:-1]: {}}
    return {prefix[:-1]: node}


def config_differences(saved: dict, current: dict, ignore: tuple[str, ...] = RESUME_MAY_DIFFER) -> list[str]:
    """The dotted keys whose values differ between two config dumps (``model_dump(mode="json")``),
    as "key: checkpoint V1, this config V2" lines, leaving out the keys in ``ignore``."""
    a, b = _flatten(saved), _flatten(current)
    lines = []
    for key in sorted(set(a) | set(b)):
        if key in ignore:
            continue
        va, vb = a.get(key, "(absent)"), b.get(key, "(absent)")
        if va != vb:
            lines.append(f"{key}: checkpoint {va!r}, this config {vb!r}")
    return lines
