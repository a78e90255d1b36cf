"""Reference data sets shipped in ``sphkit/data`` (see its README for the citations)."""

from __future__ import annotations

from importlib import resources

import numpy as np


def load_csv(name: str) -> tuple[list[str], np.ndarray, str]:
    """``(column names, data, citation)`` of a shipped CSV; '#' lines form the citation."""
    text = resources.files("sphkit.data").joinpath(name).read_text()
    comments = [line[1:].strip() for line in text.splitlines() if line.startswith("#")]
    rows = [line for line in text.splitlines() if line and not line.startswith("#")]
    header = rows[0].split(",")
    data = np.array([[float(v) for v in r.split(",")] for r in rows[1:]])
    return header, data, " ".join(comments)


def martin_moyce_front() -> np.ndarray:
    """Martin & Moyce (1952) Table 2, n² = 2: columns T = t√(2g/a), Z = x/a."""
    return load_csv("martin_moyce_1952_front_n2_2.csv")[1]


def martin_moyce_height() -> np.ndarray:
    """Martin & Moyce (1952) Table 6, n² = 2: columns τ = t√(g/a), η = h/(2a)."""
    return load_csv("martin_moyce_1952_height_n2_2.csv")[1]


def koshizuka_oka_front() -> np.ndarray:
    """Koshizuka & Oka (1996) experiment: columns T = t√(2g/L), Z = x/L."""
    return load_csv("koshizuka_oka_1996_front_exp.csv")[1]
