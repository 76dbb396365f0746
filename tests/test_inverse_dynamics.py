"""footms ID against OpenSim 4.6's InverseDynamicsTool run inside the test.

subject01_simbody.osim, q = OutputReference/subject01_walk1_ik.mot, loads =
subject01_walk1_grf.xml (+ .mot), settings of
subject01_Setup_InverseDynamics.xml (6 Hz coordinate filter, 0.4-1.6 s,
muscles excluded). Every generalized force must be within 1 % of that
coordinate's peak magnitude (or 0.5 N·m / 2 N, whichever is larger) of
OpenSim's; ``pytest -s`` prints the measured differences, and a comparison
with the shipped OutputReference/ResultsInverseDynamics (made by an older
OpenSim from other inputs, so a report only). Also: bad inputs (GRF columns
missing, time ranges that do not overlap), the setup reader and the CLI.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from conftest import PIPELINE, SUBJECT01, need_shared
from footms.analyses.inverse_dynamics import inverse_dynamics, opensim_motion_type, tree_order
from footms.io.errors import FootmsInputError
from footms.io.osim import read_osim
from footms.io.setup_xml import read_id_setup
from footms.io.storage import format_storage, read_storage
from oracle import need_opensim, run_oracle

MOTION = PIPELINE / "OutputReference" / "subject01_walk1_ik.mot"
GRF_XML = PIPELINE / "subject01_walk1_grf.xml"
GRF_MOT = PIPELINE / "subject01_walk1_grf.mot"
SETUP = PIPELINE / "subject01_Setup_InverseDynamics.xml"
SHIPPED = PIPELINE / "OutputReference" / "ResultsInverseDynamics" / "InverseDynamicsOutput.sto"

REL_TOL = 0.01  # of the coordinate's peak |generalized force|
ABS_MOMENT = 0.5  # N·m
ABS_FORCE = 2.0  # N


def _need_inputs():
    for p in (SUBJECT01, MOTION, GRF_XML, GRF_MOT, SETUP):
        need_shared(p)


@pytest.fixture(scope="module")
def model():
    _need_inputs()
    return read_osim(SUBJECT01)


@pytest.fixture(scope="module")
def setup():
    _need_inputs()
    return read_id_setup(SETUP)


@pytest.fixture(scope="module")
def footms_id(model, setup):
    return inverse_dynamics(model, MOTION, external_loads=GRF_XML,
                            cutoff=setup.lowpass_cutoff_frequency_for_coordinates,
                            start=setup.time_range[0], end=setup.time_range[1],
                            forces_to_exclude=setup.forces_to_exclude)


@pytest.fixture(scope="module")
def opensim_id(setup, tmp_path_factory):
    _need_inputs()
    need_opensim()
    out = tmp_path_factory.mktemp("opensim_id")
    res = run_oracle("opensim_id.py", [
        "id", SUBJECT01, MOTION, out, "--loads", GRF_XML,
        "--cutoff", repr(setup.lowpass_cutoff_frequency_for_coordinates),
        "--start", repr(setup.time_range[0]), "--end", repr(setup.time_range[1]),
        "--exclude", ",".join(setup.forces_to_exclude),
    ])
    return read_storage(res["sto"])


def _tolerance(label: str, peak: float) -> float:
    floor = ABS_MOMENT if label.endswith("_moment") else ABS_FORCE
    return max(REL_TOL * peak, floor)


def test_read_id_setup(setup):
    assert setup.name == "subject01_walk1"
    assert setup.time_range == (0.4, 1.6)
    assert setup.lowpass_cutoff_frequency_for_coordinates == 6.0
    assert setup.forces_to_exclude == ["muscles"]
    assert setup.external_loads_file == (PIPELINE / "subject01_walk1_grf.xml").resolve()
    assert setup.output_gen_force_file == "InverseDynamicsOutput.sto"
    assert setup.results_directory.name == "ResultsInverseDynamics"


def test_labels_and_order(model, footms_id):
    # OpenSim's ID columns are in multibody tree order, the knee angle is rotational
    assert footms_id.labels[:7] == ["pelvis_tilt_moment", "pelvis_list_moment", "pelvis_rotation_moment",
                                    "pelvis_tx_force", "pelvis_ty_force", "pelvis_tz_force",
                                    "hip_flexion_r_moment"]
    assert opensim_motion_type(model, "knee_angle_r") == "rotational"
    assert set(tree_order(model)) == set(model.coordinate_names)


@pytest.mark.oracle
def test_id_matches_opensim(footms_id, opensim_id):
    ref = opensim_id
    assert ref.columns[1:] == footms_id.labels, "columns or their order differ from OpenSim's"
    assert ref.n_rows == footms_id.time.shape[0]
    np.testing.assert_allclose(footms_id.time, ref.time, atol=1e-7)
    lines, failures = [], []
    for label in footms_id.labels:
        mine, theirs = footms_id.column(label), ref.column(label)
        peak = float(np.abs(theirs).max())
        diff = float(np.abs(mine - theirs).max())
        tol = _tolerance(label, peak)
        lines.append(f"  {label:26s} max|diff| {diff:9.2e}  peak {peak:8.2f}  {100 * diff / max(peak, 1e-12):7.4f} %")
        if diff > tol:
            failures.append(f"{label}: {diff:.4g} > {tol:.4g}")
    print("\n[footms vs OpenSim 4.6 ID] per coordinate (OpenSim prints 8 decimals):\n" + "\n".join(lines))
    assert not failures, "; ".join(failures)


@pytest.mark.oracle
def test_loads_in_body_frames_and_on_several_bodies_match_opensim(model, tmp_path):
    """Three forces on three bodies, force/point expressed in bodies, one without a point.

    The GRF numbers are reused as they are, only their meaning changes (force
    in tibia_r, point in calcn_r; a third force on toes_l at its origin with a
    torque, both in femur_l): both programs must read the file the same way.
    """
    need_opensim()
    from footms.io.external_loads import ExternalForce, ExternalLoads, write_external_loads

    loads = ExternalLoads(name="frames", datafile=GRF_MOT, forces=[
        ExternalForce("f1", "calcn_r", "tibia_r", "calcn_r", "ground_force_v", "ground_force_p",
                      "ground_torque_"),
        ExternalForce("f2", "calcn_l", "ground", "ground", "1_ground_force_v", "1_ground_force_p",
                      "1_ground_torque_"),
        ExternalForce("f3", "toes_l", "femur_l", "ground", "1_ground_force_v", "", "ground_torque_"),
    ])
    xml = write_external_loads(tmp_path / "frames.xml", loads)
    mine = inverse_dynamics(model, MOTION, external_loads=xml, cutoff=6, start=0.6, end=1.2)
    res = run_oracle("opensim_id.py", ["id", SUBJECT01, MOTION, tmp_path / "osim", "--loads", xml,
                                       "--cutoff", "6", "--start", "0.6", "--end", "1.2"])
    ref = read_storage(res["sto"])
    assert ref.columns[1:] == mine.labels
    worst = []
    for label in mine.labels:
        theirs = ref.column(label)
        diff = float(np.abs(mine.column(label) - theirs).max())
        worst.append((diff, label))
        assert diff <= _tolerance(label, float(np.abs(theirs).max())), label
    d, lab = max(worst)
    print(f"\n[footms vs OpenSim, loads in body frames on 3 bodies] worst {lab}: {d:.2e}")


def test_report_vs_shipped_reference(footms_id):
    """The shipped ID output came from other IK inputs (1/60 s grid): report only."""
    need_shared(SHIPPED)
    ref = read_storage(SHIPPED)
    t = ref.time
    inside = (t >= footms_id.time[0]) & (t <= footms_id.time[-1])
    lines = []
    for label in footms_id.labels:
        if label not in ref.columns:
            continue
        mine = np.interp(t[inside], footms_id.time, footms_id.column(label))
        theirs = ref.column(label)[inside]
        peak = float(np.abs(theirs).max())
        lines.append(f"  {label:26s} {100 * np.abs(mine - theirs).max() / max(peak, 1e-9):7.2f} % of peak {peak:8.2f}")
    print("\n[footms vs shipped ResultsInverseDynamics] (different inputs; report only):\n" + "\n".join(lines))
    assert lines


# ------------------------------------------------------------------ bad input
def _copy_loads(tmp_path: Path, edit_mot) -> Path:
    text = GRF_MOT.read_text()
    (tmp_path / "grf.mot").write_text(edit_mot(text))
    xml = GRF_XML.read_text()
    xml = re.sub(r"<datafile>.*?</datafile>", "<datafile> grf.mot </datafile>", xml, flags=re.S)
    path = tmp_path / "grf.xml"
    path.write_text(xml)
    return path


def test_missing_grf_columns_are_named(model, tmp_path):
    def drop(text: str) -> str:
        return text.replace("1_ground_force_vy", "1_ground_force_VY").replace("ground_torque_z", "torque_zz")
    xml = _copy_loads(tmp_path, drop)
    with pytest.raises(FootmsInputError) as e:
        inverse_dynamics(model, MOTION, external_loads=xml, cutoff=6, start=0.4, end=1.6)
    msg = str(e.value)
    assert "grf.mot" in msg
    assert "ground_torque_z" in msg or "1_ground_force_vy" in msg


def test_non_overlapping_time_ranges(model, tmp_path):
    def shift(text: str) -> str:
        src = tmp_path / "orig.mot"
        src.write_text(text)
        table = read_storage(src)
        table.data[:, table.columns.index("time")] += 100.0
        return format_storage(table)

    xml = _copy_loads(tmp_path, shift)
    with pytest.raises(FootmsInputError) as e:
        inverse_dynamics(model, MOTION, external_loads=xml, cutoff=6, start=0.4, end=1.6)
    msg = str(e.value)
    assert "do not overlap" in msg
    assert "grf.mot" in msg and "subject01_walk1_ik.mot" in msg
    assert "100" in msg and "0.398" in msg


def test_time_range_outside_the_motion(model):
    with pytest.raises(FootmsInputError, match="does not overlap"):
        inverse_dynamics(model, MOTION, cutoff=-1, start=50.0, end=60.0)


def test_no_filter_no_loads_runs(model):
    res = inverse_dynamics(model, MOTION, cutoff=-1, start=1.0, end=1.1)
    with pytest.warns(UserWarning, match="repeat"):
        raw = read_storage(MOTION).time
    assert res.time[0] == raw[raw <= 1.0][-1]
    assert np.all(np.isfinite(res.forces))


def test_default_time_range_is_the_motion_not_the_filter_padding(model):
    """With a low-pass filter the coordinates are padded before filtering; without a time range ID covers
    the motion file's own frames (the padded ones are not data), as the docstring says."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        raw = read_storage(MOTION).time
        res = inverse_dynamics(model, MOTION, cutoff=6.0)
    # OpenSim's findIndex: the grid time at or before each end (the filter's grid is uniform, not the file's)
    dt = float(np.median(np.diff(res.time)))
    assert raw[0] - dt - 1e-9 <= res.time[0] <= raw[0] + 1e-9
    assert raw[-1] - dt - 1e-9 <= res.time[-1] <= raw[-1] + 1e-9


def test_cli_id(tmp_path):
    _need_inputs()
    from click.testing import CliRunner

    from cli.main import main

    out = tmp_path / "id.sto"
    r = CliRunner().invoke(main, ["id", str(SUBJECT01), str(MOTION), "--setup", str(SETUP),
                                  "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "wrote" in r.output
    table = read_storage(out)
    assert table.columns[1] == "pelvis_tilt_moment" and table.n_rows == 76
    # bad input becomes a click error naming the problem
    r = CliRunner().invoke(main, ["id", str(SUBJECT01), str(MOTION), "--start", "50", "--end", "60",
                                  "--out", str(tmp_path / "x.sto")])
    assert r.exit_code != 0 and "does not overlap" in r.output
