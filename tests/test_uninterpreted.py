"""The rule that replaces "kept without interpreting" (issue 16 item 6).

A component footms does not interpret and that changes what a command
computes stops that command with an error naming the component, its path in
the model and what to do (``--ignore-component NAME``); components that
cannot change the result are only listed. Models of the opensim-models
collection: BouncingBlock (PointOnLineConstraints; its forces and contact
geometry are interpreted), arm26 with a WrapTorus (read, not computed), Gait10dof18musc
subject01_metabolics_spring (its CoordinateLimitForce is interpreted; a force
type footms does not interpret is added to it) and subject01_metabolics (a
probe only).
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from conftest import OPENSIM_MODELS, need_shared

pytestmark = [pytest.mark.shared]

MODELS = OPENSIM_MODELS / "Models"
BLOCK = MODELS / "BouncingBlock" / "bouncing_block.osim"
ARM26 = MODELS / "Arm26" / "arm26.osim"
SPRING = MODELS / "Gait10dof18musc" / "subject01_metabolics_spring.osim"
PROBE = MODELS / "Gait10dof18musc" / "subject01_metabolics.osim"


def _read(path):
    from footms.io.osim import read_osim

    need_shared(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_osim(path)


def test_reader_lists_each_component_with_its_path_and_effect():
    from footms.io.osim import OsimWarning, read_osim

    need_shared(BLOCK)
    with pytest.warns(OsimWarning) as rec:
        m = read_osim(BLOCK)
    text = str(rec[0].message)
    assert "2 constraints (PointOnLineConstraint)" in text
    # its force elements are model data now (footms.model.forces, applied by id/so/forward): not listed
    assert "force element" not in text
    assert {"BushingForce", "CoordinateLimitForce", "HuntCrossleyForce", "PointToPointSpring"} <= {
        type(f).__name__ for f in m.forces}
    by_name = {u.name: u for u in m.uninterpreted()}
    assert "foot_contact_force" not in by_name
    assert by_name["lock_block_to_y_axis"].path == "/constraintset/lock_block_to_y_axis"
    assert {u.name for u in m.uninterpreted("ik")} == {"lock_block_to_y_axis", "lock_foot_to_y_axis"}
    assert m.uninterpreted("id") == []
    assert m.uninterpreted("lengths") == []


def test_actuators_static_optimization_reads_are_not_listed_as_changing_it():
    """Rajagopal2016's 17 CoordinateActuators: kept uninterpreted by the model, read by static
    optimization itself (it runs, tests/test_millard_muscle.py), so the reader's line names forward
    dynamics only, and SO's check does not stop on them."""
    from footms.io.osim import OsimWarning, read_osim
    from footms.model.uninterpreted import summary, uninterpreted_for

    path = MODELS / "Rajagopal" / "Rajagopal2016.osim"
    need_shared(path)
    with pytest.warns(OsimWarning) as rec:
        m = read_osim(path)
    assert "17 actuators (CoordinateActuator): changes forward dynamics" in str(rec[0].message)
    assert summary(m) == ["17 actuators (CoordinateActuator): changes forward dynamics"]
    assert len(uninterpreted_for(m, "so")) == 17  # the generic rule still sees them; SO reads them itself
    assert "static optimization" not in str(rec[0].message)


def test_id_stops_naming_the_force_and_proceeds_when_told(tmp_path):
    from footms.analyses.inverse_dynamics import inverse_dynamics
    from footms.io.errors import FootmsInputError

    m = _read(SPRING)
    # its CoordinateLimitForce is model data (applied by ID: tests/test_forces_id.py); a force type
    # footms does not interpret, added to its ForceSet, stops ID
    assert "CoordinateLimitForce" in {type(f).__name__ for f in m.forces} and m.uninterpreted("id") == []
    m.other_xml.setdefault("ForceSet", []).append(
        '<ExpressionBasedBushingForce name="knee_bush"><appliesForce>true</appliesForce>'
        '</ExpressionBasedBushingForce>')
    (u,) = m.uninterpreted("id")
    assert u.kind == "ExpressionBasedBushingForce"
    with pytest.raises(FootmsInputError) as err:
        inverse_dynamics(m, tmp_path / "no_motion_needed_to_refuse.mot")
    msg = str(err.value)
    assert f"'{u.name}' (ExpressionBasedBushingForce) at /forceset/{u.name}" in msg
    assert f"--ignore-component {u.name}" in msg and "footms id stops" in msg
    # excluded forces (OpenSim's forces_to_exclude) or ignored ones do not stop it: then it reads the motion
    for kw in ({"forces_to_exclude": ("muscles", u.name)}, {"forces_to_exclude": ("all",)}):
        with pytest.raises(FootmsInputError, match="not found|does not exist|no such"):
            inverse_dynamics(m, tmp_path / "missing.mot", **kw)
    m.ignored_components = {u.name}
    with pytest.raises(FootmsInputError, match="not found|does not exist|no such"):
        inverse_dynamics(m, tmp_path / "missing.mot")


def _arm26_with_torus():
    """arm26 with a WrapTorus (read and written by footms, not computed) added to TRIlong's wrap set."""
    from footms.model import PathWrap, WrapTorus

    m = _read(ARM26)
    m.wrap_objects["ring"] = WrapTorus("ring", "r_humerus", translation=[0.0, -0.1, 0.0],
                                       inner_radius=0.01, outer_radius=0.05)
    m.muscles["TRIlong"].path.wraps.append(PathWrap("ring", "TRIlong-ring"))
    m.validate()
    return m


def test_moment_arms_stop_naming_a_wrap_object_footms_does_not_compute():
    """arm26's cylinders and ellipsoid are computed (not refused); a WrapTorus on a path stops the command."""
    from footms.analyses.moment_arms import sweep_moment_arms
    from footms.model import UninterpretedComponentError

    plain = _read(ARM26)
    assert plain.wrap_objects and plain.uninterpreted("moment_arms") == []
    expected = sweep_moment_arms(plain, "r_elbow_flex", points=3)
    m = _arm26_with_torus()
    wraps = m.uninterpreted("moment_arms")
    assert [(u.name, u.kind) for u in wraps] == [("ring", "WrapTorus"), ("ring", "PathWrap")]
    assert wraps[0].path == "/bodyset/r_humerus/WrapObjectSet/ring"
    assert wraps[1].path.startswith("/forceset/TRIlong/GeometryPath/PathWrapSet/TRIlong-ring")
    with pytest.raises(UninterpretedComponentError) as err:
        sweep_moment_arms(m, "r_elbow_flex", points=3)
    for u in wraps:
        assert u.path in str(err.value)
    assert "--ignore-component ring" in str(err.value)
    # knowingly without the torus: the path wraps over arm26's own objects only, as if it were not there
    m.ignored_components = {"ring"}
    table = sweep_moment_arms(m, "r_elbow_flex", points=3)
    assert table.shape == expected.shape
    np.testing.assert_array_equal(table.to_numpy(), expected.to_numpy())


def test_an_unused_wrap_object_changes_nothing():
    from footms.model import WrapTorus

    m = _read(ARM26)
    m.wrap_objects["ring"] = WrapTorus("ring", "r_humerus", inner_radius=0.01, outer_radius=0.05)
    (u,) = m.uninterpreted()
    assert (u.kind, u.category) == ("WrapTorus", "unused_wrap")
    for q in ("lengths", "moment_arms", "ik", "id", "so", "scale"):
        assert m.uninterpreted(q) == []


def test_ik_stops_on_an_uninterpreted_constraint():
    import numpy as np

    from footms.analyses.ik import run_ik
    from footms.io.errors import FootmsInputError
    from footms.io.trc import MarkerTrial

    m = _read(BLOCK)
    trial = MarkerTrial(time=np.zeros(1), frames=np.ones(1, int), marker_names=[], positions=np.zeros((1, 0, 3)),
                        rate=100.0)
    with pytest.raises(FootmsInputError, match=r"PointOnLineConstraint\) at /constraintset/lock_block_to_y_axis"):
        run_ik(m, trial)


def test_probe_changes_nothing_and_model_info_lists_it():
    from footms.model.summary import model_summary

    m = _read(PROBE)
    assert [u.kind for u in m.uninterpreted()] == ["Umberger2010MuscleMetabolicsProbe"]
    for q in ("lengths", "moment_arms", "ik", "id", "so", "scale"):
        assert m.uninterpreted(q) == []
    text = model_summary(m)
    assert "Umberger2010MuscleMetabolicsProbe" in text and "changes: nothing footms computes" in text


def test_cli_moment_arms_refuses_then_ignores(tmp_path):
    from click.testing import CliRunner

    from cli.main import main
    from footms.io.osim import write_osim

    src = write_osim(_arm26_with_torus(), tmp_path / "arm26_torus.osim")
    runner = CliRunner()
    res = runner.invoke(main, ["moment-arms", str(src), "-c", "r_elbow_flex", "-n", "3", "--out", str(tmp_path)])
    assert res.exit_code != 0
    assert "WrapTorus" in res.output and "--ignore-component ring" in res.output and "Traceback" not in res.output
    res = runner.invoke(main, ["moment-arms", str(src), "-c", "r_elbow_flex", "-n", "3", "--out", str(tmp_path),
                               "--ignore-component", "ring"])
    assert res.exit_code == 0, res.output
