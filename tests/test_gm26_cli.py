"""`footms build-foot --model gm26` and `footms ik` with the gm26 foot, end to end on files.

The real right foot of ../shared/data as a subject with ``foot: {model: gm26}``;
the built gm26.osim (free root, ``dense`` markers) and gm26_constraints.yaml
drive synthetic marker trials (.trc) made from known motions:

* with every rhythm (the arch heights solved exactly): ``footms ik --constraints``
  recovers the motion from the .trc (analytic check, dependent coordinates included);
* with the linear rhythms only (couplers; the arch coordinates then move freely):
  footms' IK equals OpenSim 4.6's InverseKinematicsTool on the same .osim and .trc
  within 0.05 deg.
"""
from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import main
from conftest import GEOMETRY, need_shared
from foot_support import write_real_subject
from footms.engine import KinematicModel
from footms.engine.constrained_ik import ConstrainedIK
from footms.io.osim import read_osim
from footms.io.rhythm_constraints import read_constraints
from footms.io.storage import read_storage
from footms.io.trc import MarkerTrial, write_trc

pytestmark = pytest.mark.shared


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    need_shared(GEOMETRY)
    tmp = tmp_path_factory.mktemp("gm26cli")
    folder = write_real_subject(tmp / "sub-01", GEOMETRY, "right", extra={"foot": {"model": "gm26"}})
    res = CliRunner().invoke(main, ["build-foot", str(folder), "--markers", "dense"])
    assert res.exit_code == 0, res.output
    out = tmp / "derivatives" / "footms" / "sub-01" / "foot"
    assert "26-bone foot (gm26)" in res.output and "34 independent" in res.output and "linearised" in res.output
    for f in ("gm26.osim", "gm26_linearized.osim", "gm26.yaml", "gm26_joints.csv", "gm26_constraints.yaml"):
        assert (out / f).is_file(), f
    assert len(list((out / "Geometry").glob("*.vtp"))) == 26
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = read_osim(out / "gm26.osim")
    return tmp, out, model, read_constraints(out / "gm26_constraints.yaml")


def _motion(model, free, n, seed, duration=0.1):
    """1 Hz sines of the ``free`` coordinates sampled at n frames over ``duration`` s (100 Hz for n = 11)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, duration, n)
    Q = np.zeros((n, len(model.coordinates)))
    for i in free:
        c = model.coordinates[i]
        amp = 0.02 if c.motion_type == "translational" else 0.1 * min(-c.range[0], c.range[1])
        Q[:, i] = amp * np.sin(2 * np.pi * t + rng.uniform(0, 6))
    return t, Q


def _trc(path, model, km, t, Q):
    X = km.marker_positions(Q)
    trial = MarkerTrial(time=t, frames=np.arange(1, len(t) + 1), marker_names=list(km.marker_names),
                        positions=X, rate=float((len(t) - 1) / (t[-1] - t[0])), units="m")
    return write_trc(path, trial, units="m")


def _mot(path, names):
    table = read_storage(path)
    Q = np.column_stack([table.column(n) for n in names])
    return table, Q


def test_subject_yaml_foot_model_is_validated(tmp_path):
    need_shared(GEOMETRY)
    folder = write_real_subject(tmp_path / "sub-01", GEOMETRY, "right", extra={"foot": {"model": "gm27"}})
    res = CliRunner().invoke(main, ["build-foot", str(folder)])
    assert res.exit_code != 0 and "foot.model 'gm27'" in res.output and "Traceback" not in res.output
    folder = write_real_subject(tmp_path / "sub-02", GEOMETRY, "right",
                                extra={"foot": {"model": "gm26", "rhythms": {"ip_flexion": {"ratio": "x"}}}})
    res = CliRunner().invoke(main, ["build-foot", str(folder)])
    assert res.exit_code != 0 and "ip_flexion.ratio" in res.output and "Traceback" not in res.output
    folder = write_real_subject(tmp_path / "sub-03", GEOMETRY, "right", with_phalanges=False)
    res = CliRunner().invoke(main, ["build-foot", str(folder), "--model", "gm26"])
    assert res.exit_code != 0 and "missing phalanges: prox_phalanx1" in res.output and "subject.yaml" in res.output
    assert not (tmp_path / "derivatives" / "footms" / "sub-03" / "foot").exists()  # nothing half-written


def test_ik_with_the_constraints_file_recovers_the_motion(built):
    tmp, out, model, cons = built
    assert len(cons.heights) == 4 and len(cons.contacts) == 8 and not cons.soft_couplers
    km = KinematicModel(model)
    cik = ConstrainedIK(model, list(model.markers), np.ones(len(model.markers)), height_constraints=cons.heights,
                        kinematic_model=km)
    t, Q = _motion(model, cik.free, 11, seed=5, duration=0.5)
    Qt = np.array([cik.complete(q) for q in Q])
    trc = _trc(tmp / "full.trc", model, km, t, Qt)
    res = CliRunner().invoke(main, ["ik", str(out / "gm26.osim"), str(trc), "--out", str(tmp / "ik_full"),
                                    "--constraints", str(out / "gm26_constraints.yaml"), "-q"])
    assert res.exit_code == 0, res.output
    table, Qs = _mot(tmp / "ik_full" / "full_ik.mot", model.coordinate_names)
    rot = np.array([c.motion_type != "translational" for c in model.coordinates])
    Qs[:, rot] = np.radians(Qs[:, rot])
    err = np.abs(Qs - Qt)
    # every coordinate, the rhythm-driven ones included; the .trc/.mot round trip limits the digits
    assert err[:, rot].max() < np.radians(1e-3) and err[:, ~rot].max() < 1e-6, err.max()
    for name in ("tmt2_flex_r", "tmt4_flex_r", "cuneonavicular3_flex_r", "calcaneocuboid_inv_r"):
        k = model.coordinate_names.index(name)
        assert np.ptp(Qt[:, k]) > np.radians(1.0)  # the arch rhythms really drive them


@pytest.mark.oracle
def test_linear_rhythms_ik_equals_opensim(built):
    from oracle import need_opensim, run_oracle

    need_opensim()
    tmp, out, model, _ = built
    km = KinematicModel(model)
    ind = [i for i, n in enumerate(model.coordinate_names) if n in model.independent_coordinate_names]
    t, Q = _motion(model, ind, 11, seed=7)
    Qt = km.complete(Q)
    trc = _trc(tmp / "linear.trc", model, km, t, Qt)
    res = CliRunner().invoke(main, ["ik", str(out / "gm26.osim"), str(trc), "--out", str(tmp / "ik_lin"), "-q"])
    assert res.exit_code == 0, res.output
    names = model.coordinate_names
    _, Qf = _mot(tmp / "ik_lin" / "linear_ik.mot", names)
    tasks = "".join(f'<IKMarkerTask name="{m}"><apply>true</apply><weight>1</weight></IKMarkerTask>'
                    for m in model.markers)
    setup = tmp / "setup_ik.xml"
    setup.write_text(
        '<?xml version="1.0" encoding="UTF-8" ?>\n<OpenSimDocument Version="40000">'
        '<InverseKinematicsTool name="gm26"><accuracy>1e-08</accuracy><constraint_weight>Inf</constraint_weight>'
        f"<IKTaskSet><objects>{tasks}</objects></IKTaskSet><time_range>-inf inf</time_range>"
        "</InverseKinematicsTool></OpenSimDocument>\n")
    o = run_oracle("opensim_ik.py", [setup, out / "gm26.osim", trc, tmp / "opensim"], timeout=900)
    _, Qo = _mot(Path(o["mot"]), names)
    rot = np.array([c.motion_type != "translational" for c in model.coordinates])
    d = np.abs(Qf - Qo)
    rot_names = [n for n, r in zip(names, rot) if r]
    worst = rot_names[int(np.argmax(d[:, rot].max(axis=0)))]
    print(f"\ngm26 IK (linear rhythms) vs OpenSim: max {d[:, rot].max():.2e} deg ({worst}), "
          f"translations {d[:, ~rot].max() * 1e3:.2e} mm; vs truth {np.degrees(np.abs(np.radians(Qf[:, rot]) - Qt[:, rot])).max():.2e} deg")
    assert d[:, rot].max() < 0.05
    assert d[:, ~rot].max() < 0.05e-3
    assert math.isfinite(d.max())


def test_run_attaches_the_gm26_foot_to_the_leg(built):
    tmp = built[0]
    res = CliRunner().invoke(main, ["run", str(tmp / "sub-01"), "--until", "axes"])
    assert res.exit_code == 0, res.output
    lines = {ln.split()[0]: ln for ln in res.output.splitlines() if ln.startswith("  ") and ln.split()}
    assert " ran " in lines["attach"] and "gm26 foot on 3DGaitModel2392: 33 muscle points" in lines["attach"]
    # the five-segment foot's axes report does not apply to the 26 bones, and says so
    assert "not-applicable" in lines["axes"] and "five-segment" in lines["axes"]
    att = tmp / "derivatives" / "footms" / "sub-01" / "attach"
    for f in ("sub-01_attached.osim", "sub-01_attached_linearized.osim", "sub-01_constraints.yaml",
              "muscle_points.csv", "attach.yaml"):
        assert (att / f).is_file(), f
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = read_osim(att / "sub-01_attached.osim")
    assert model.joint_of_child("talus_r").parent_body == "tibia_r" and "metatarsal1_r" in model.bodies
    assert not any(m.body in ("calcn_r", "toes_r", "talus_r") for m in model.markers.values())
