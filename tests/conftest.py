"""Shared fixtures: a per-session numba/codegen cache and the validation report."""

from __future__ import annotations

import json
import os

import pytest

_REPORT: list[tuple[str, dict]] = []


@pytest.fixture
def validation_report(request):
    """Call ``validation_report(dict)`` to print measured figures in the terminal summary
    (and in ``$SPHKIT_VALIDATION_JSON`` if set), whether the test passes or fails."""

    def add(values: dict):
        _REPORT.append((request.node.nodeid, values))

    return add


def pytest_terminal_summary(terminalreporter):
    if not _REPORT:
        return
    terminalreporter.section("sphkit validation figures")
    for nodeid, values in _REPORT:
        terminalreporter.write_line(nodeid)
        for k, v in values.items():
            terminalreporter.write_line(f"    {k}: {v}")
    path = os.environ.get("SPHKIT_VALIDATION_JSON")
    if path:
        with open(path, "w") as fh:
            json.dump({n: v for n, v in _REPORT}, fh, indent=2, default=str)
