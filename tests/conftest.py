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
