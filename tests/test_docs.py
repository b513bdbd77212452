"""The documentation's examples run: a broken example in a doc is a bug."""

from __future__ import annotations

import re
from pathlib import Path

from quadmj.scenario import load_scenario_dict, parse_yaml
from quadmj.simulate import build

REPO = Path(__file__).resolve().parent.parent


def _blocks(doc: str, lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", (REPO / doc).read_text(), flags=re.S)


def test_the_scenario_example_in_the_docs_loads_and_builds():
    text = _blocks("docs/scenarios.md", "yaml")[0]
    sc = load_scenario_dict(parse_yaml(text), "example.yaml", REPO / "scenarios")
    setup = build(sc)
    assert setup.plant.vehicle.mass == sc.plant.mass_scale * setup.nominal.mass


def test_the_plugin_example_in_the_docs_runs(tmp_path):
    code = _blocks("docs/controllers.md", "python")[0]
    namespace: dict = {}
    exec(compile(code, "docs/controllers.md", "exec"), namespace)
    result = namespace["result"]
    assert result.termination.value == "completed"
    assert result.metrics["position_error_max_m"] < 0.05


def test_readme_starts_with_the_two_commands():
    head = (REPO / "README.md").read_text().split("\n## ")[0]
    assert "python -m quadmj.run scenarios/hover_yaw.yaml" in head
    assert "python -m pytest" in head


def test_every_metric_is_documented():
    from quadmj.metrics import METRIC_DOCS

    text = (REPO / "docs" / "metrics.md").read_text()
    missing = [k for k in METRIC_DOCS if f"`{k}`" not in text]
    assert not missing
