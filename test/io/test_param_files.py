"""Reading ROS 2 parameter files."""
import pytest

from sea_diagnostics.io.param_files import load_node_parameters
from sea_diagnostics.core.validation import ParameterError


def test_wildcard_then_node_section_merged_per_parameter(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("/**:\n  ros__parameters:\n    a: 1\n    b: 1\n"
                 "    filter: {cutoff_hz: 10.0}\n"
                 "sea_monitor:\n  ros__parameters:\n    b: 2\n"
                 "    filter: {mode: filter_then_abs}\n")
    assert load_node_parameters(f, "sea_monitor") == {
        "a": 1, "b": 2, "filter.cutoff_hz": 10.0, "filter.mode": "filter_then_abs"}


def test_missing_file(tmp_path):
    with pytest.raises(ParameterError, match=r"nope\.yaml: cannot read parameter file"):
        load_node_parameters(tmp_path / "nope.yaml", "sea_monitor")


def test_bad_yaml(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("sea_monitor: [unclosed\n")
    with pytest.raises(ParameterError, match=r"bad\.yaml: not valid YAML"):
        load_node_parameters(f, "sea_monitor")


def test_not_a_mapping(tmp_path):
    f = tmp_path / "list.yaml"
    f.write_text("- 1\n- 2\n")
    with pytest.raises(ParameterError, match=r"expected a mapping of node names"):
        load_node_parameters(f, "sea_monitor")


def test_no_section_for_node(tmp_path):
    f = tmp_path / "other.yaml"
    f.write_text("other_node:\n  ros__parameters:\n    a: 1\n")
    with pytest.raises(ParameterError, match=r"no section for node 'sea_monitor' \(have: "
                                             r"other_node\)"):
        load_node_parameters(f, "sea_monitor")


def test_section_without_ros_parameters(tmp_path):
    f = tmp_path / "flat.yaml"
    f.write_text("sea_monitor:\n  joints: [a]\n")
    with pytest.raises(ParameterError, match=r"section 'sea_monitor' has no ros__parameters"):
        load_node_parameters(f, "sea_monitor")
