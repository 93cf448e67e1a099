"""The scenario's perception keys: ``perception = "full"`` and the ``[detector]`` table."""

from __future__ import annotations

import pytest

from conesim.scenario import ScenarioError, load_scenario

BASE = """
perception = "full"
[course]
type = "slalom"
count = 2
"""


def test_detector_table_composes_perception_config(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(BASE + '[detector]\nclassifier = "colour"\n[detector.candidates]\n'
                 "intensity_min = 25\n")  # fmt: skip
    scenario, _ = load_scenario(f)
    assert scenario.perception == "full"
    assert scenario.detector.classifier == "colour"
    assert scenario.detector.candidates.intensity_min == 25


@pytest.mark.parametrize(
    "extra, key",
    [
        ('[detector]\nclassifier = "svm"\n', "detector.classifier"),
        ("[detector]\ncrop_margn = 0.3\n", "detector.crop_margn: unknown key"),
        ("[detector.candidates]\nrange_max_m = -1.0\n", "detector.candidates.range_max_m"),
    ],
)
def test_bad_detector_keys_name_the_key(tmp_path, extra, key):
    f = tmp_path / "s.toml"
    f.write_text(BASE + extra)
    with pytest.raises(ScenarioError, match=key):
        load_scenario(f)
