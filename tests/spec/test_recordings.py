"""Recordings files: the three kinds, the paper's Table 2, and malformed files."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from chutecli.errors import CaseError
from chutecli.spec.model import Recording
from chutecli.spec.recordings import LoadedRecording, check_diagnosable, read_recording, read_recording_csv
from chutecli.tables import Envelope, Tracks, VelocityTable
from tests.conftest import CASES


def test_table2_5tph_as_printed():
    t = read_recording_csv(CASES / "recordings/uow_hood_2mps_5tph.csv", "hood")
    assert isinstance(t, VelocityTable)
    assert t.theta_deg.tolist() == [45, 40, 35, 30, 25, 20, 15, 10, 5, 0]
    # Table 2, 5 t/h: the exit row and the missing 5 deg row
    assert t.v_avg_mps[-1] == 3.09 and t.v_min_mps[-1] == 2.55 and t.v_max_mps[-1] == 3.83 and t.n[-1] == 29
    assert np.isnan(t.v_avg_mps[8]) and not t.valid[8]
    assert np.nansum(t.n) == 169


def test_table2_28tph_exit():
    t = read_recording_csv(CASES / "recordings/uow_hood_2mps_28tph.csv", "hood")
    assert t.v_avg_mps[-1] == 2.95 and np.nansum(t.n) == 198


def test_envelope_and_tracks(tmp_path):
    env = tmp_path / "env.csv"
    env.write_text("x_m,z_lower_m,z_upper_m\n0.2,-0.1,0.0\n0.1,0.0,0.1\n")
    e = read_recording_csv(env, "trajectory")
    assert isinstance(e, Envelope) and e.x_m.tolist() == [0.1, 0.2]
    tr = tmp_path / "tracks.csv"
    tr.write_text("track_id,t_s,x_m,z_m\n1,0,0,0\n1,0.001,0.002,0\n")
    assert isinstance(read_recording_csv(tr, "hood"), Tracks)


@pytest.mark.parametrize(
    "text,zone,where,words",
    [
        ("theta,v\n1,2\n", "hood", "line 1 (header)", "expected the columns"),
        ("theta_deg,v_avg_mps,v_min_mps,v_max_mps,n\n45,fast,1,3,4\n", "hood", "line 2, column v_avg_mps", "expected a number, got 'fast'"),
        ("theta_deg,v_avg_mps,v_min_mps,v_max_mps,n\n45,2,1,3\n", "hood", "line 2", "expected 5 cells"),
        ("theta_deg,v_avg_mps,v_min_mps,v_max_mps,n\n45,0.5,1,3,4\n", "hood", "line 2", "v_min_mps <= v_avg_mps"),
        ("theta_deg,v_avg_mps,v_min_mps,v_max_mps,n\n45,-2,1,3,4\n", "hood", "line 2, column v_avg_mps", "speed >= 0"),
        ("theta_deg,v_avg_mps,v_min_mps,v_max_mps,n\n45,2,1,3,4.5\n", "hood", "line 2, column n", "whole count"),
        ("theta_deg,v_avg_mps,v_min_mps,v_max_mps,n\n", "hood", "", "no data rows"),
        ("x_m,z_lower_m,z_upper_m\n0,1,0\n", "trajectory", "line 2", "z_lower_m <= z_upper_m"),
        ("x_m,z_lower_m,z_upper_m\n0,0,1\n", "hood", "header", "zone 'trajectory'"),
        ("# only a comment\n", "hood", "header", "empty file"),
    ],
)
def test_malformed(tmp_path, text, zone, where, words):
    path = tmp_path / "rec.csv"
    path.write_text(text)
    with pytest.raises(CaseError) as info:
        read_recording_csv(path, zone)
    assert info.value.file == str(path)
    assert info.value.key == where
    assert words in info.value.message


HEADER = "theta_deg,v_avg_mps,v_min_mps,v_max_mps,n\n"


def test_bins_with_n_zero_are_dropped_with_a_note(tmp_path, caplog):
    path = tmp_path / "rec.csv"
    path.write_text(HEADER + "45,2.2,1.6,2.6,14\n40,9.9,9.9,9.9,0\n35,2.4,2.1,2.9,8\n")
    data, notes = read_recording(path, "hood", (0, 70))
    assert data.theta_deg.tolist() == [45, 35]  # the n = 0 bin weighs nothing: it is gone
    assert len(notes) == 1 and "n = 0 dropped (theta 40 deg)" in notes[0]
    assert notes[0] in caplog.text


def test_only_empty_bins_is_refused(tmp_path):
    path = tmp_path / "rec.csv"
    path.write_text(HEADER + "45,2.2,1.6,2.6,0\n")
    with pytest.raises(CaseError, match="every bin has n = 0"):
        read_recording(path, "hood", (0, 70))


def test_a_repeated_angle_is_refused_naming_both_lines(tmp_path):
    path = tmp_path / "rec.csv"
    path.write_text("# a comment line\n" + HEADER + "45,2.2,1.6,2.6,14\n40,2.3,2,2.5,5\n45,2.2,1.6,2.6,14\n")
    with pytest.raises(CaseError) as info:
        read_recording(path, "hood", (0, 70))
    assert info.value.key == "line 5, column theta_deg"
    assert "first on line 3" in info.value.message and "\n" not in str(info.value)


@pytest.mark.parametrize("theta", [71, -0.5, 180])
def test_an_angle_outside_the_arc_is_refused(tmp_path, theta):
    path = tmp_path / "rec.csv"
    path.write_text(HEADER + f"45,2.2,1.6,2.6,14\n{theta},2.3,2,2.5,5\n")
    with pytest.raises(CaseError) as info:
        read_recording(path, "hood", (0, 70))
    assert info.value.key == "line 3, column theta_deg" and "on the hood's arc (0..70 deg)" in info.value.message


def test_a_zone_needs_three_usable_bins_for_a_diagnosis(tmp_path):
    path = tmp_path / "rec.csv"
    path.write_text(HEADER + "45,2.2,1.6,2.6,14\n40,,,,\n35,2.4,2.1,2.9,8\n")
    data, notes = read_recording(path, "hood", (0, 70))
    rec = LoadedRecording(0, Recording(zone="hood", file="rec.csv"), path, data, notes)
    with pytest.raises(CaseError, match="zone hood: 2 usable bin"):
        check_diagnosable([rec])
    table2 = read_recording_csv(CASES / "recordings/uow_hood_2mps_5tph.csv", "hood")
    check_diagnosable([LoadedRecording(0, Recording(zone="hood", file="x.csv"), path, table2)])  # 9 usable bins


@pytest.mark.parametrize("case_file", sorted(CASES.glob("uow_trajectory_*mps.yaml")), ids=lambda p: p.stem)
def test_trajectory_cases_describe_the_rigs_photographs_as_a_valid_method(case_file):
    """Figure 7 is printed only as a plot, so no trajectory case ships recordings; each says, in a
    commented ``recordings`` entry, how the rig's photographs were read.  That entry must stay a
    valid ``grid_envelope`` method with section 4.1's grid (100 mm), so uncommenting it with a
    digitised file works as written."""
    from pydantic import TypeAdapter

    from chutecli.spec.model import GridEnvelope, RecordingMethod

    lines = case_file.read_text().splitlines()
    start = lines.index("# recordings:")
    block = []
    for line in lines[start:]:
        if not line.startswith("#"):
            break
        block.append(line[2:] if line.startswith("# ") else line[1:])
    entry = yaml.safe_load("\n".join(block))["recordings"][0]
    method = TypeAdapter(RecordingMethod).validate_python(entry["method"])
    assert isinstance(method, GridEnvelope) and entry["zone"] == "trajectory"
    assert method.grid_spacing_m == pytest.approx(0.1) and method.reads == "edge"
    assert "Figure 7" in entry["label"]
