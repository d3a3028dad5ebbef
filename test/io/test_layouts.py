"""CSV logs in a robot's own column layout, and the real-data path through the CLI."""
import csv

import numpy as np
import pytest
import yaml

from conftest import CONFIG
from sea_diagnostics.app.cli import main
from sea_diagnostics.core.validation import ParameterError
from sea_diagnostics.io.layouts import Layout, load_layout, read_with_layout
from sea_diagnostics.io.recording import RecordingError

DATA = CONFIG.parent / "test" / "data"
KINOVA = DATA / "kinova_gen3_joint_4.csv"
LAYOUT = CONFIG / "kinova_gen3_layout.yaml"


def columns(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return {h: np.array([float(r[k]) for r in rows[1:]]) for k, h in enumerate(rows[0])}


def test_the_kinova_layout_reads_joint_4_in_si_units():
    rec = read_with_layout(KINOVA, load_layout(LAYOUT))
    raw = columns(KINOVA)
    j = rec.joints["joint_4"]
    assert list(rec.joints) == ["joint_4"] and set(j.signals) == {"theta_l", "tau_sea", "i_m"}
    np.testing.assert_allclose(j.t, raw["Time"] * 0.001)  # a 1 kHz sample counter
    np.testing.assert_array_equal(j.signals["theta_l"], raw["Position4"])
    np.testing.assert_array_equal(j.signals["tau_sea"], raw["Torque4"])
    np.testing.assert_array_equal(j.signals["i_m"], raw["Cur4"])


def write(tmp_path, rows, name="log.csv"):
    path = tmp_path / name
    path.write_text("\n".join(",".join(map(str, r)) for r in rows) + "\n")
    return path


def test_scale_offset_and_empty_cells(tmp_path):
    log = write(tmp_path, [["ms", "pos_deg", "amps"], [10, 90, 1.5], [11, 180, ""]])
    layout = Layout.from_mapping({"time": {"column": "ms", "scale": 1e-3},
                                  "joints": {"a": {"theta_l": {"column": "pos_deg",
                                                               "scale": np.pi / 180},
                                                   "i_m": {"column": "amps", "offset": -0.5}}}})
    j = read_with_layout(log, layout).joints["a"]
    np.testing.assert_allclose(j.t, [0.010, 0.011])
    np.testing.assert_allclose(j.signals["theta_l"], [np.pi / 2, np.pi])
    assert j.signals["i_m"][0] == 1.0 and np.isnan(j.signals["i_m"][1])


@pytest.mark.parametrize("content, match", [
    ({"time": {"column": "t"}}, r"must give time and joints"),
    ({"time": {"column": "t"}, "joints": {"a": {"torque": {"column": "x"}}}},
     r"joints\.a\.torque is not a signal; allowed: theta_m, "),
    ({"time": {"column": "t", "scale": 0}, "joints": {"a": {"i_m": {"column": "x"}}}},
     r"time\.scale must be a finite non-zero number, got 0"),
    ({"time": {"column": "t"}, "joints": {"a": {"i_m": {"column": "x", "gain": 2}}}},
     r"joints\.a\.i_m\.gain is not a column setting; allowed: column, scale, offset"),
    ({"time": "t", "joints": {"a": {"i_m": {"column": "x"}}}},
     r"time must be a mapping with a column name"),
    ({"time": {"column": "t"}, "joints": {}, "units": "SI"}, r"units is not a layout key"),
])
def test_a_bad_layout_is_refused_naming_the_entry(content, match):
    with pytest.raises(ParameterError, match=match):
        Layout.from_mapping(content, "lay.yaml")


@pytest.mark.parametrize("rows, match", [
    ([["t", "x"], [1, 2]], r"no column 'y' \(the layout reads t, y\); the header has t, x"),
    ([["t", "y"], [1, "abc"]], r"log\.csv:2: a cell of t, y is not a number"),
    ([["t", "y"], [1, 2], [1, 3]], r"log\.csv:3: stamps must increase"),
])
def test_a_log_that_does_not_fit_its_layout_is_refused(tmp_path, rows, match):
    layout = Layout.from_mapping({"time": {"column": "t"},
                                  "joints": {"a": {"i_m": {"column": "y"}}}})
    with pytest.raises(RecordingError, match=match):
        read_with_layout(write(tmp_path, rows), layout)


def test_load_layout_errors(tmp_path):
    with pytest.raises(ParameterError, match=r"nope\.yaml: cannot read the layout"):
        load_layout(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("time: [unclosed")
    with pytest.raises(ParameterError, match=r"bad\.yaml: not YAML"):
        load_layout(bad)


def test_calibrate_and_analyze_a_real_rigid_joint_from_its_own_log(tmp_path, capsys):
    # The real-data path: a Kinova Gen3 log as it is, a rigid joint with joint dynamics only.
    out = tmp_path / "joint_4.yaml"
    assert main(["calibrate", str(KINOVA), "--layout", str(LAYOUT), "--params",
                 str(CONFIG / "kinova_gen3_monitor.yaml"), "--out", str(out),
                 "--holdout-fraction", "0.4", "--min-fit-s", "2", "--min-heldout-s", "1"]) == 0
    table = capsys.readouterr().out
    assert "| joint_4 | joint_dynamics |" in table and "| joint_4 | k_t [N·m/A] |" in table
    joint = yaml.safe_load(out.read_text())["sea_monitor"]["ros__parameters"]["joint_4"]
    assert joint["transmission"] == "rigid" and joint["constraints"] == ["joint_dynamics"]
    assert "k_sea" not in joint and "k_eq" not in joint
    # The drive's K_T G_r is 9.13 N·m/A; the log's model torque asks for more (10.7 by an
    # unfiltered fit, docs/calibration.md): the estimate lies between.
    assert 0.08 < joint["k_t"] < 0.11
    assert main(["analyze", str(KINOVA), "--layout", str(LAYOUT), "--params", str(out)]) == 0
    assert main(["analyze", str(KINOVA), "--layout", str(tmp_path / "missing.yaml"),
                 "--params", str(out)]) == 2
    assert "missing.yaml: cannot read the layout" in capsys.readouterr().err


def test_the_log_in_blocks_is_the_log_and_stamps_are_checked_across_blocks(tmp_path):
    from sea_diagnostics.io.layouts import iter_with_layout
    from sea_diagnostics.io.recording import concatenate
    layout = load_layout(LAYOUT)
    blocks = list(iter_with_layout(KINOVA, layout, block_rows=97))
    whole = read_with_layout(KINOVA, layout).joints["joint_4"]
    assert len(blocks) > 2 and all(b.joints["joint_4"].t.size == 97 for b in blocks[:-1])
    joined = concatenate(blocks).joints["joint_4"]
    np.testing.assert_array_equal(joined.t, whole.t)
    for s, v in whole.signals.items():
        np.testing.assert_array_equal(joined.signals[s], v)
    # a stamp going back on the first row of the second block, and a blank line before it:
    # the line named is that row's
    mapping = {"time": {"column": "t"}, "joints": {"j": {"tau_sea": {"column": "x"}}}}
    rows = [["t", "x"]] + [[k, 0.5] for k in range(4)] + [[], [2, 0.5], [9, 0.5]]
    log = write(tmp_path, rows)
    got = iter_with_layout(log, Layout.from_mapping(mapping), block_rows=4)
    assert next(got).joints["j"].t.tolist() == [0.0, 1.0, 2.0, 3.0]
    with pytest.raises(RecordingError, match=r"log\.csv:7: stamps must increase"):
        next(got)


def test_a_bad_stamp_inside_a_block_hands_out_the_rows_before_it(tmp_path):
    from sea_diagnostics.io.layouts import iter_with_layout
    from sea_diagnostics.io.recording import RecordingDamage
    mapping = {"time": {"column": "t"}, "joints": {"j": {"tau_sea": {"column": "x"}}}}
    rows = [["t", "x"]] + [[k, 0.5] for k in range(7)] + [[3, 0.5], [9, 0.5]]
    got = iter_with_layout(write(tmp_path, rows), Layout.from_mapping(mapping), block_rows=5)
    assert next(got).joints["j"].t.tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert next(got).joints["j"].t.tolist() == [5.0, 6.0]
    with pytest.raises(RecordingDamage, match=r"log\.csv:9: stamps must increase"):
        next(got)
