"""Shared fixtures: the compiled default scene, plant factories, scenario helpers."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

REPO = Path(__file__).resolve().parent.parent
SCENARIOS = REPO / "scenarios"


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture
def plant():
    from quadmj.plant import Plant

    return Plant.from_file()


@pytest.fixture
def spy_batches(monkeypatch):
    """``spy_batches()`` from then on counts the runs of every batch quadmj.batch builds
    (``"batches"``) and of every array group (``"arrays"``), and lowers the routing minimum to
    the array minimum (small, fast groups still batch); returns the two lists."""

    def install() -> dict[str, list[int]]:
        import quadmj.batch as qb

        seen: dict[str, list[int]] = {"batches": [], "arrays": []}
        one_batch, array_lockstep = qb._run_one_batch, qb._array_lockstep

        def spy_batch(scenarios, *a, **k):
            seen["batches"].append(len(scenarios))
            return one_batch(scenarios, *a, **k)

        def spy_arrays(vehicles, *a, **k):
            seen["arrays"].append(len(vehicles))
            return array_lockstep(vehicles, *a, **k)

        monkeypatch.setattr(qb, "_run_one_batch", spy_batch)
        monkeypatch.setattr(qb, "_array_lockstep", spy_arrays)
        monkeypatch.setattr(qb, "ROUTE_MIN_GROUP", qb.ARRAY_MIN_GROUP)
        return seen

    return install
