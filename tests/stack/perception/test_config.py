"""The scenario's ``[perception]`` table: the source and the detector's settings."""

from __future__ import annotations

import pytest

from conesim.scenario import ScenarioError, load_scenario

BASE = """
[course]
type = "slalom"
count = 2
"""


def test_perception_table_composes_perception_config(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(BASE + '[perception]\nsource = "full"\nclassifier = "colour"\n'
                 "[perception.candidates]\nintensity_min = 25\n")  # fmt: skip
    scenario, _ = load_scenario(f)
    assert scenario.perception.source == "full"
    assert scenario.perception.classifier == "colour"
    assert scenario.perception.candidates.intensity_min == 25
    assert scenario.stack_config().perception == scenario.perception


@pytest.mark.parametrize(
    "extra, key",
    [
        ('[perception]\nclassifier = "svm"\n', "perception.classifier: .*cnn, colour"),
        ("[perception]\ncrop_margn = 0.3\n", "perception.crop_margn: unknown key"),
        ("[perception.candidates]\nrange_max_m = -1.0\n", "perception.candidates.range_max_m"),
        ('[perception]\nsource = "lidar_only"\n', "perception.source"),
    ],
)
def test_bad_perception_keys_name_the_key(tmp_path, extra, key):
    f = tmp_path / "s.toml"
    f.write_text(BASE + extra)
    with pytest.raises(ScenarioError, match=key):
        load_scenario(f)
