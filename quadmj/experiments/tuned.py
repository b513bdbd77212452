"""Stored tuned sets: ``tunes/tuned/<vehicle>/<controller>.yaml``, the ``best.yaml`` of a tune
(:mod:`quadmj.experiments.tune`) kept with the command that made it; the benchmark runs them as
its ``*_tuned`` columns (:func:`quadmj.experiments.bench.tuned_columns`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from quadmj.errors import ConfigError
from quadmj.experiments.spec import _yaml_value

TUNED_DIR = "tuned"
"""``tunes/tuned/<vehicle>/<controller>.yaml``: a tune's best.yaml, kept with the command that
made it (its comment lines), per vehicle and controller."""


@dataclass(frozen=True)
class TunedSet:
    """A stored tuned set: the ``controller.gains`` mapping and where it came from."""

    vehicle: str
    controller: str
    gains: Mapping[str, Any]
    path: Path
    command: str

    @property
    def overrides(self) -> tuple[str, ...]:
        """``--set`` strings that fly these gains (the controller's name, the gains, the oracle
        channels it needs)."""
        from quadmj.controllers import registry

        cls = registry.get(self.controller)
        oracle = ", ".join(getattr(cls, "oracle_channels", ()))
        return (
            f"controller.name={self.controller}",
            f"controller.gains={_yaml_value(dict(self.gains), str(self.path))}",
            f"controller.oracle=[{oracle}]",
        )


def tuned_sets(vehicle: str = "paper") -> dict[str, TunedSet]:
    """The stored tuned sets of a vehicle: controller -> set (the bundled ``tunes/tuned/``)."""
    from quadmj.resources import tune_dir
    from quadmj.scenario import read_yaml_file

    folder = tune_dir() / TUNED_DIR / vehicle
    out: dict[str, TunedSet] = {}
    if not folder.is_dir():
        return out
    for path in sorted(folder.glob("*.yaml")):
        gains = read_yaml_file(path) or {}
        if not isinstance(gains, Mapping):
            raise ConfigError("", "expected a controller.gains mapping", str(path))
        made = [ln for ln in path.read_text(encoding="utf-8").splitlines() if "Made by:" in ln]
        command = made[0].split("Made by:", 1)[1].strip() if made else ""
        out[path.stem] = TunedSet(vehicle, path.stem, dict(gains), path, command)
    return out
