"""The runner's pgrf and export stages on a demo subject.

Independent facts used: the partial loads must add up to the plate's own GRF, low-passed as
documented (contact threshold, 6 Hz second-order Butterworth forward and backward, here with
scipy) - an analytic identity, checked on the force and on the moment about two points; inverse
dynamics is linear in the external loads and the ankle (talocrural) and subtalar moments only see
the resultant of the loads distal to them (issue 7): the id stage's moments with the partial
loads must equal those of an ID run with their resultant (built here from the pgrf .mot) on the
calcaneus, the foot segments' inertial terms being the same in both runs; OpenSim (oracle
subprocess) reads the exported model and computes the same identity with its own
InverseDynamicsTool.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.signal import butter, filtfilt

from footms.io.osim import read_osim
from footms.io.storage import read_storage
from oracle import need_opensim, run_oracle

OVER = {"attach": {"max_registration_residual_mm": 30.0}, "gait": {"trials": 1},
        "build_foot": {"png": False}, "axes": {"png": False}, "moment_arms": {"png": False, "points": 11},
        "so": {"png": False},
        "stages": ["build-foot", "attach", "torsion", "export", "scale", "ik", "pgrf", "id"]}
SEGMENTS = ("calcaneus", "midfoot", "forefoot", "toes")


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    from footms.study import demo
    from footms.study.runner import run_subject

    tmp = tmp_path_factory.mktemp("pgrf_study")
    (sub,) = demo.make_demo_cohort(tmp / "cohort", [demo.default_cohort()[0]])
    cfg = tmp / "cfg.yaml"
    cfg.write_text(yaml.safe_dump(OVER))
    tic = time.perf_counter()
    rep = run_subject(sub, cfg)
    seconds = time.perf_counter() - tic
    assert rep.ran == OVER["stages"], rep.table()
    print(rep.table(), f"\n{seconds:.1f} s")
    return {"sub": sub, "deriv": rep.derivatives, "tmp": tmp, "report": rep}


def _sets(tab, prefix):
    F = np.column_stack([tab.column(f"{prefix}ground_force_v{a}") for a in "xyz"])
    P = np.column_stack([tab.column(f"{prefix}ground_force_p{a}") for a in "xyz"])
    T = np.column_stack([tab.column(f"{prefix}ground_torque_{a}") for a in "xyz"])
    return F, P, T


def test_partial_forces_sum_to_the_plate_grf(demo_run):
    sub, deriv = demo_run["sub"], demo_run["deriv"]
    part = read_storage(deriv / "pgrf" / "walk1_pgrf.mot")
    raw = read_storage(sub / "walk1_grf.mot")
    # the plate GRF as documented: below 20 N normal force zeroed, force and moment (about a fixed
    # point, here the lab origin) through a 6 Hz 2nd-order Butterworth both ways, zeroed again
    F, P, T = _sets(raw, "")
    M = np.cross(P, F) + T
    off = F[:, 1] <= 20.0
    F[off], M[off] = 0.0, 0.0
    fs = 1.0 / np.median(np.diff(raw.time))
    b, a = butter(2, 6.0 / (fs / 2.0))
    F, M = filtfilt(b, a, F, axis=0, padlen=9), filtfilt(b, a, M, axis=0, padlen=9)
    off = F[:, 1] <= 20.0
    F[off], M[off] = 0.0, 0.0
    rows = np.searchsorted(raw.time, part.time - 1e-9)
    assert np.allclose(raw.time[rows], part.time, atol=1e-6)
    F, M = F[rows], M[rows]
    # sums over the segments
    Fs = sum(_sets(part, f"{s}_")[0] for s in SEGMENTS)
    fmag = np.linalg.norm(F, axis=1)
    loaded = fmag > 0
    assert loaded.sum() > 100
    ferr = np.linalg.norm(Fs - F, axis=1)
    assert np.all(ferr[~loaded] == 0.0)
    rel_f = float(np.max(ferr[loaded] / fmag[loaded]))
    worst_m = 0.0
    for o in (np.zeros(3), np.array([1.0, 0.5, -0.3])):
        Ms = sum(np.cross(Pi - o, Fi) + Ti for Fi, Pi, Ti in (_sets(part, f"{s}_") for s in SEGMENTS))
        Mo = M - np.cross(o, F)
        den = np.linalg.norm(Mo, axis=1) + fmag * 1.0
        worst_m = max(worst_m, float(np.max(np.linalg.norm(Ms - Mo, axis=1)[loaded] / den[loaded])))
    print(f"partial GRF sums: force {rel_f:.2e}, moment {worst_m:.2e} (relative, max over {loaded.sum()} frames)")
    assert rel_f < 1e-9 and worst_m < 1e-9
    # more than one segment carries load over the stance (the split is not a relabelled total)
    impulse = [float(_sets(part, f"{s}_")[0][:, 1].sum()) for s in SEGMENTS]
    assert sum(i > 0.05 * sum(impulse) for i in impulse) >= 2, impulse
    assert (deriv / "pgrf" / "walk1_pgrf.xml").is_file()


def _whole_on_calcaneus(deriv: Path, out: Path):
    """The resultant of the partial loads, at the calcaneus load's point, applied to calcaneus_r."""
    from footms.io.external_loads import ExternalForce, ExternalLoads, write_external_loads
    from footms.io.storage import Table, write_mot

    part = read_storage(deriv / "pgrf" / "walk1_pgrf.mot")
    sets = [_sets(part, f"{s}_") for s in SEGMENTS]
    F = sum(s[0] for s in sets)
    M = sum(np.cross(Pi, Fi) + Ti for Fi, Pi, Ti in sets)
    P = sets[0][1]
    T = M - np.cross(P, F)
    cols = ["time"] + [f"ground_force_v{a}" for a in "xyz"] + [f"ground_force_p{a}" for a in "xyz"] + \
        [f"ground_torque_{a}" for a in "xyz"]
    tab = Table(cols, np.column_stack([part.time, F, P, T]), "whole", False)
    mot = write_mot(out / "whole_grf.mot", tab)
    loads = ExternalLoads(name="whole", forces=[ExternalForce(
        name="whole_r", applied_to_body="calcaneus_r", force_identifier="ground_force_v",
        point_identifier="ground_force_p", torque_identifier="ground_torque_")], datafile=mot)
    return write_external_loads(out / "whole_grf.xml", loads), tab


def test_id_ankle_and_subtalar_moments_equal_whole_load_on_calcaneus(demo_run, tmp_path):
    from footms.analyses.inverse_dynamics import inverse_dynamics
    from footms.io.external_loads import read_external_loads

    deriv = demo_run["deriv"]
    model = read_osim(deriv / "scale" / "sub-01_scaled.osim")
    xml, tab = _whole_on_calcaneus(deriv, tmp_path)
    whole = inverse_dynamics(model, deriv / "ik" / "walk1_ik.mot", external_loads=read_external_loads(xml),
                             loads_data=tab, cutoff=6.0)
    part = read_storage(deriv / "id" / "walk1_id.sto")
    assert np.allclose(part.time, whole.time)
    diffs = {}
    for c in ("ankle_angle_r_moment", "subtalar_angle_r_moment", "chopart_angle_r_moment",
              "lisfranc_angle_r_moment"):
        diffs[c] = (float(np.max(np.abs(part.column(c) - whole.column(c)))), float(np.max(np.abs(part.column(c)))))
    print("max |partial - whole on calcaneus| (N m), peak partial:", diffs)
    assert diffs["ankle_angle_r_moment"][0] < 1e-6 and diffs["subtalar_angle_r_moment"][0] < 1e-6
    assert diffs["ankle_angle_r_moment"][1] > 10.0
    # distal of the Chopart joint the partial loads matter (the test can fail)
    assert diffs["chopart_angle_r_moment"][0] > 1.0


def test_export_reads_back_with_the_same_bodies_and_joints(demo_run):
    deriv = demo_run["deriv"]
    exp = read_osim(deriv / "export" / "sub-01.osim")
    tor = read_osim(deriv / "torsion" / "sub-01_torsion.osim")
    assert set(exp.bodies) == set(tor.bodies)
    assert [(j.name, j.type, j.parent_frame.parent, j.child_frame.parent) for j in exp.joints] == \
        [(j.name, j.type, j.parent_frame.parent, j.child_frame.parent) for j in tor.joints]
    assert exp.coordinate_names == tor.coordinate_names
    for b in tor.bodies:
        assert exp.bodies[b].mass == pytest.approx(tor.bodies[b].mass, rel=1e-12)
    geo = deriv / "export" / "Geometry"
    foot_meshes = [g.mesh_file for s in SEGMENTS + ("talus",) for g in exp.bodies[f"{s}_r"].geometry]
    assert foot_meshes and all((geo / m).is_file() for m in foot_meshes)


@pytest.mark.oracle
def test_opensim_loads_the_export_and_the_partial_loads(demo_run, tmp_path):
    """OpenSim reads the exported model (bodies, masses, coordinates) and, with the pgrf .xml, its ID
    gives the same ankle/subtalar moments as with the resultant on the calcaneus, and footms' id stage's."""
    need_opensim()
    deriv = demo_run["deriv"]
    exp = read_osim(deriv / "export" / "sub-01.osim")
    res = run_oracle("opensim_foot.py", [deriv / "export" / "sub-01.osim"])
    assert set(res["bodies"]) == set(exp.bodies)
    for b, v in res["bodies"].items():
        assert v["mass"] == pytest.approx(exp.bodies[b].mass, rel=1e-9)
    assert set(res["coordinates"]) == set(exp.coordinate_names)

    model = deriv / "scale" / "sub-01_scaled.osim"
    motion = deriv / "ik" / "walk1_ik.mot"
    xml, _ = _whole_on_calcaneus(deriv, tmp_path)
    runs = {}
    for name, loads in (("partial", deriv / "pgrf" / "walk1_pgrf.xml"), ("whole", xml)):
        out = run_oracle("opensim_id.py", ["id", model, motion, tmp_path / name, "--loads", loads,
                                           "--cutoff", "6.0", "--exclude", "muscles"])
        runs[name] = read_storage(out["sto"])
    mine = read_storage(deriv / "id" / "walk1_id.sto")
    # OpenSim with no time range also reports the frames the filter padded beyond the motion file;
    # footms reports the file's own span: compare there
    t_all = runs["partial"].time
    inside = (t_all >= mine.time[0] - 1e-9) & (t_all <= mine.time[-1] + 1e-9)
    assert inside.sum() > 0.9 * mine.time.shape[0]
    for c in ("ankle_angle_r_moment", "subtalar_angle_r_moment"):
        p, w = runs["partial"].column(c)[inside], runs["whole"].column(c)[inside]
        peak = float(np.max(np.abs(p)))
        d_ow = float(np.max(np.abs(p - w)))
        t = t_all[inside]
        d_fo = float(np.max(np.abs(np.interp(t, mine.time, mine.column(c)) - p)))
        print(f"{c}: OpenSim partial vs whole {d_ow:.2e} N m; footms vs OpenSim {d_fo:.3f} N m (peak {peak:.1f})")
        assert d_ow < 1e-6 * max(peak, 1.0)
        assert d_fo < max(0.01 * peak, 0.5)
    c = "chopart_angle_r_moment"
    assert float(np.max(np.abs(runs["partial"].column(c) - runs["whole"].column(c)))) > 1.0
