"""The browser-free parts of docs/make_screenshots.py: picture checks and tab selection."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from quadmj.episode import Episode
from quadmj.recording.blueprint import blueprint_for_episode

_PATH = Path(__file__).resolve().parent.parent / "docs" / "make_screenshots.py"
_spec = importlib.util.spec_from_file_location("make_screenshots", _PATH)
assert _spec is not None and _spec.loader is not None
shots = importlib.util.module_from_spec(_spec)
sys.modules["make_screenshots"] = shots
_spec.loader.exec_module(shots)


def test_blank_and_coloured_pictures_are_told_apart():
    white = np.full((100, 160, 3), 250, dtype=np.uint8)
    assert shots.is_blank(white)
    assert shots.coloured_fraction(white) == 0.0
    ui = white.copy()
    ui[:, :40] = 60  # a grey side panel: structure, but no data
    assert not shots.is_blank(ui)
    assert shots.coloured_fraction(ui) == 0.0
    plot = ui.copy()
    plot[50:52, 40:] = (228, 26, 28)  # one red series line
    assert shots.coloured_fraction(plot) == pytest.approx(2 * 120 / (100 * 160))
    assert shots.changed_fraction(ui, plot) == pytest.approx(2 * 120 / (100 * 160))
    assert shots.changed_fraction(ui, ui) == 0.0


def _episode() -> Episode:
    n = 5
    t = np.arange(n) * 0.01
    return Episode(
        "demo",
        t,
        {
            "truth/position": np.zeros((n, 3)),
            "reference/position": np.zeros((n, 3)),
            "error/position": np.zeros((n, 3)),
            "rotor/speed": np.full((n, 4), 450.0),
        },
        {"rotor_speed_limits": [0.0, 1000.0]},
    )


def test_tabs_are_found_by_title_prefix_and_activated():
    bp = blueprint_for_episode(_episode())
    titles = shots.tab_titles(bp)
    assert len(titles) >= 2
    first, last = titles[0], titles[-1]
    assert shots.match_tab(titles, first) == first
    assert shots.match_tab(titles, last[:3].upper()) == last
    with pytest.raises(shots.ScreenshotError, match="not found"):
        shots.match_tab(titles, "no such tab")
    shots.with_active_tab(bp, last)
    assert shots._tabs_container(bp).active_tab == titles.index(last)


def test_ambiguous_tab_prefix_is_refused():
    with pytest.raises(shots.ScreenshotError, match="ambiguous"):
        shots.match_tab(["Rotors", "Roll"], "ro")


def test_bad_arguments_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        shots.parse_args(["--size", "big"])
    assert exc.value.code == 2
