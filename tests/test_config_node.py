"""The `node:` section: defaults as the issue asks, bad values refused with the key's name."""

from __future__ import annotations

import pytest
import yaml

from steerfuse.config import NodeParams, load_params
from steerfuse.errors import SteerfuseError


def test_params_yaml_node_section_is_the_defaults() -> None:
    node = load_params().node
    assert node == NodeParams()
    assert node.watchdog_timeout_s == 0.1 and node.deadline_s == 0.025
    assert node.command_topic == load_params().topics.ackermann


@pytest.mark.parametrize(
    ("key", "value", "words"),
    [
        ("scan_topic", "scan", "absolute"),
        ("watchdog_timeout_s", 0, "watchdog_timeout_s"),
        ("speed_m_s", 9.0, "speed_m_s"),
        ("max_steering_deg", -1, "max_steering_deg"),
    ],
)
def test_bad_node_values_are_refused(tmp_path, key, value, words) -> None:
    p = tmp_path / "params.yaml"
    p.write_text(yaml.safe_dump({"node": {key: value}}))
    with pytest.raises(SteerfuseError, match=words):
        load_params(p)
